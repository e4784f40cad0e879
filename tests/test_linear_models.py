"""Linear models (issue 15): eigenvalues vs modes, DC gain vs the static solver, steps vs the
nonlinear simulations, file round trips, python-control, the grazing flag, bad CLI input."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import ladder_fast as lf
import numpy as np
import pytest
from ladder_fast import _core, names
from ladder_fast.dynamics.ladder_mode import LadderPose, simulate_ladder_mode
from ladder_fast.dynamics.linear_models import GRAZING_N, load_linear_model, state_names
from ladder_fast.dynamics.modes import coupled_modes, modal_analysis
from ladder_fast.model import sim
from scipy.io import loadmat
from scipy.signal import lsim

REPO = Path(__file__).resolve().parents[1]
IMPULSE_POSE = (math.pi / 2, math.pi / 4, 24.0, 90.0)  # RL lifted
TWO_LIFTED_POSE = (0.3, 0.5, 20.0, 0.0)  # RR and RL lifted


@pytest.fixture(scope="module")
def vehicle(shared_dir: Path) -> sim.Vehicle:
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


@pytest.fixture(scope="module")
def plain(vehicle) -> lf.LinearModel:
    return lf.linearize(vehicle, IMPULSE_POSE)


def _pairs(eigs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(damped frequency Hz, damping ratio) of the eigenvalues with Im > 0, ascending."""
    lam = eigs[eigs.imag > 1e-9 * max(1.0, float(np.abs(eigs).max()))]
    lam = lam[np.argsort(lam.imag)]
    return lam.imag / (2 * math.pi), -lam.real / np.abs(lam)


def _close(a, b, rtol: float) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= rtol * np.abs(b)))


# ---------------------------------------------------------------------------------------------
# the model and its modes


def test_names_shapes_and_operating_point(vehicle, plain):
    assert (
        plain.states == state_names() == list(names.Q_NAMES) + [f"{n}_dot" for n in names.Q_NAMES]
    )
    assert plain.inputs == ["Fz", "Mx", "My"] and plain.outputs == list(names.Y_NAMES)
    assert plain.A.shape == (26, 26) and plain.B.shape == (26, 3)
    assert plain.C.shape == (16, 26) and plain.D.shape == (16, 3) and not plain.D.any()
    # the equilibrium of the pose (the static solver's) with RL lifted
    st = sim.simulate_static(vehicle, np.asarray([IMPULSE_POSE]))
    assert plain.contact == [True, False, True, True] == st.contact[0].tolist()
    np.testing.assert_allclose(plain.x0[:13], st.q[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(plain.y0, st.y[0], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(plain.u0, sim.pose_loads(vehicle, np.asarray([IMPULSE_POSE]))[0])
    assert plain.notes == []


def test_a_b_c_are_the_derivatives_of_the_equations(vehicle, plain):
    """Central differences of xdot(x, u) and y(x) (the core's evaluate_state on the branch of
    the equilibrium) reproduce A, B and C: the generated Jacobians are the model's own."""
    x0, u0, flags = plain.x0, plain.u0, plain.contact

    def f(x, u):
        d = _core.evaluate_state(vehicle.core, x, u, flags, vehicle.nominal_p, None)
        return d.xdot, d.y

    a_fd, c_fd = np.zeros_like(plain.A), np.zeros_like(plain.C)
    for k in range(26):
        h = 1e-7 if k < 13 else 1e-5  # m or rad; m/s or rad/s
        e = np.zeros(26)
        e[k] = h
        (xp, yp), (xm, ym) = f(x0 + e, u0), f(x0 - e, u0)
        a_fd[:, k], c_fd[:, k] = (xp - xm) / (2 * h), (yp - ym) / (2 * h)
    b_fd = np.zeros_like(plain.B)
    for k in range(3):
        h = 1.0  # N, N m (xdot is affine in u)
        e = np.zeros(3)
        e[k] = h
        b_fd[:, k] = (f(x0, u0 + e)[0] - f(x0, u0 - e)[0]) / (2 * h)
    for exact, fd in ((plain.A, a_fd), (plain.B, b_fd), (plain.C, c_fd)):
        assert np.abs(exact - fd).max() <= 1e-6 * np.abs(exact).max()


@pytest.mark.parametrize("pose", [IMPULSE_POSE, TWO_LIFTED_POSE], ids=["RL-lifted", "two-lifted"])
def test_eigenvalues_of_a_are_the_modes(vehicle, pose):
    model = lf.linearize(vehicle, pose)
    ref = modal_analysis(vehicle, pose)
    f, zeta = _pairs(np.linalg.eigvals(model.A))
    assert len(f) == len(ref.modes) == 13
    assert _close(f, [m.freq_hz for m in ref.modes], 1e-9)
    assert _close(zeta, [m.damping_ratio for m in ref.modes], 1e-9)
    assert [m.freq_hz for m in model.modes] == [m.freq_hz for m in ref.modes]


def test_with_mode_one_way_adds_the_ladder_mode_drive_and_integrator(vehicle):
    model = lf.linearize(vehicle, IMPULSE_POSE, with_mode=True)
    assert model.states == state_names(True)[:26] + ["alpha", "alpha_dot", "eta", "eta_dot"]
    assert model.inputs == ["alpha_rate_cmd"] and model.outputs[-1] == "ladder_strain"
    assert model.A.shape == (30, 30) and model.B.shape == (30, 1) and model.C.shape == (17, 30)
    lad = vehicle.ladder
    tau = lad["elevation_time_constant"]
    f_l = lad["mode_freq_ref"] * (lad["mode_length_ref"] / 24.0) ** lad["mode_freq_exponent"]
    zeta_l = lad["mode_damping_ratio"]
    # one-way: the chassis' own modes, the ladder mode (natural f_l, zeta_l), alpha's 0, -1/tau
    chassis = modal_analysis(vehicle, IMPULSE_POSE).modes
    f_ref = [f_l * math.sqrt(1 - zeta_l**2)] + [m.freq_hz for m in chassis]
    z_ref = [zeta_l] + [m.damping_ratio for m in chassis]
    f, zeta = _pairs(np.linalg.eigvals(model.A))
    assert _close(f, f_ref, 1e-9) and _close(zeta, z_ref, 1e-9)
    assert np.allclose(sorted(model.overdamped), [-1 / tau, 0.0], rtol=1e-9, atol=1e-9)
    # B: the command drives alpha_dot (1/tau) and the mode through -L alphaddot
    b = model.B[:, 0]
    assert b[27] == pytest.approx(1 / tau, rel=1e-12)
    assert b[29] == pytest.approx(-24.0 / tau, rel=1e-12)
    assert not np.delete(b, [27, 29]).any()
    # the strain gauge reads strain_per_deflection eta
    assert model.C[16, 28] == vehicle.sensors["strain_per_deflection"]
    assert np.count_nonzero(model.C[16]) == 1


def test_with_mode_two_way_is_the_coupled_modal_analysis(vehicle):
    model = lf.linearize(vehicle, IMPULSE_POSE, with_mode=True, coupling="two-way")
    modes, ladder_hz = coupled_modes(vehicle, IMPULSE_POSE, ladder_hz=model.ladder_freq_hz)
    f, zeta = _pairs(np.linalg.eigvals(model.A))
    assert _close(f, [m.freq_hz for m in modes], 1e-9)
    assert _close(zeta, [m.damping_ratio for m in modes], 1e-9)
    # the fixed-base frequency is calibrated: the coupled ladder mode is the vehicle file's
    f_file = float(_core.ladder_mode_frequency(vehicle.core, 24.0))
    assert ladder_hz == pytest.approx(f_file, rel=1e-8)
    assert any("fixed-base" in n for n in model.notes)


# ---------------------------------------------------------------------------------------------
# static gain and step responses


@pytest.mark.parametrize("pose", [IMPULSE_POSE, TWO_LIFTED_POSE], ids=["RL-lifted", "two-lifted"])
def test_dc_gain_is_the_static_solvers_load_sensitivity(vehicle, pose):
    model = lf.linearize(vehicle, pose)
    u0 = model.u0
    fd = np.zeros((16, 3))
    for k in range(3):
        # central differences of the static solver, a step of 1e-3 of the load's size
        h = 1e-3 * (abs(u0[0]) if k == 0 else math.hypot(u0[1], u0[2]))
        loads = np.ascontiguousarray([u0 + h * np.eye(3)[k], u0 - h * np.eye(3)[k]])
        path = _core.static_path(vehicle.core, loads, vehicle.nominal_p)
        assert path.contact.tolist() == [model.contact] * 2  # the same branch
        y = path.y
        fd[:, k] = (y[0] - y[1]) / (2 * h)
    gain = model.dc_gain()
    err = np.abs(gain - fd).max(axis=0) / np.abs(fd).max(axis=0)
    assert err.max() <= 1e-6, err
    # a lifted outrigger's force does not respond
    for m, c in enumerate(model.contact):
        if not c:
            assert not gain[m].any()


def _rel_errors(y_lin: np.ndarray, y_nl: np.ndarray) -> np.ndarray:
    """Per output: max |linear - nonlinear| over the run / max |nonlinear response|, for the
    outputs that respond (a lifted outrigger's force stays 0 in both)."""
    scale = np.abs(y_nl).max(axis=0)
    moving = scale > 0
    assert not np.abs(y_lin[:, ~moving]).any()
    return np.abs(y_lin - y_nl).max(axis=0)[moving] / scale[moving]


def test_load_step_agrees_with_the_nonlinear_dynamic_model(vehicle, plain):
    t = np.linspace(0.0, 5.0, 2501)
    du = np.array([-500.0, 2000.0, 300.0])  # N, N m, N m: about 1 % of the load
    ramp = np.clip(t / 0.05, 0.0, 1.0)  # a 50 ms ramp, tabulated (linear between rows)
    load = plain.u0 + ramp[:, None] * du
    poses = np.tile(IMPULSE_POSE, (len(t), 1))
    nl = sim.simulate_dynamic(vehicle, t, poses, load=load, rtol=1e-9, atol=1e-12, h_max=0.01)
    assert nl.events == [] and (nl.contact == plain.contact).all()  # the same contact branch
    # lsim's default first-order hold is the table's linear interpolation
    _, y_lin, _ = lsim((plain.A, plain.B, plain.C, plain.D), ramp[:, None] * du, t)
    err = _rel_errors(y_lin, nl.y - plain.y0)
    assert err.max() <= 0.01, err
    assert err.max() <= 1e-3  # in fact: about 1e-4


@pytest.mark.parametrize("coupling", ["one-way", "two-way"])
def test_drive_step_agrees_with_the_ladder_mode_simulation(vehicle, coupling):
    model = lf.linearize(vehicle, IMPULSE_POSE, with_mode=True, coupling=coupling)
    t = np.linspace(0.0, 5.0, 2501)
    rate = 0.002  # rad/s for 0.5 s: the elevation moves by 1 mrad
    theta, alpha, length, payload = IMPULSE_POSE
    run = simulate_ladder_mode(
        vehicle,
        LadderPose(theta, length, payload),
        np.array([0.0, 0.5]),
        np.array([rate, 0.0]),
        alpha,
        t,
        coupling=coupling,
        fixed_base_hz=model.ladder_freq_hz if coupling == "two-way" else None,
        rtol=1e-9,
        atol=1e-12,
        h_max=0.01,
    )
    assert run.events == [] and (run.contact == model.contact).all()
    u = np.where(t < 0.5, rate, 0.0)[:, None]  # the held command: zero-order hold
    _, y_lin, x_lin = lsim((model.A, model.B, model.C, model.D), u, t, interp=False)
    y_nl = np.column_stack([run.y, run.strain]) - model.y0
    err = _rel_errors(y_lin, y_nl)
    assert err.max() <= 0.01, err
    np.testing.assert_allclose(x_lin[:, 26] + alpha, run.alpha, rtol=0, atol=1e-12)


def test_discretize_matches_the_continuous_response(plain):
    dt = 0.01
    disc = plain.discretize(dt)
    assert disc.sample_time == dt and plain.sample_time is None
    # a held input: the discrete model is exact at the samples
    n = 200
    u = np.tile([[-500.0, 2000.0, 300.0]], (n, 1))
    t = dt * np.arange(n)
    _, y_c, _ = lsim((plain.A, plain.B, plain.C, plain.D), u, t, interp=False)
    x = np.zeros(26)
    y_d = np.empty((n, 16))
    for k in range(n):
        y_d[k] = disc.C @ x + disc.D @ u[k]
        x = disc.A @ x + disc.B @ u[k]
    assert np.abs(y_d - y_c).max() <= 1e-8 * np.abs(y_c).max()
    # the discrete poles are e^(lambda dt)
    lam = np.linalg.eigvals(plain.A)
    z = np.linalg.eigvals(disc.A)
    assert max(np.abs(z - e).min() for e in np.exp(lam * dt)) <= 1e-9
    np.testing.assert_allclose(disc.dc_gain(), plain.dc_gain(), rtol=1e-7, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# frequency response and zeros


def test_frequency_response_at_dc_is_the_static_gain(plain):
    h = plain.frequency_response([1e-7])[0]
    gain = plain.dc_gain()
    assert np.abs(h - gain).max() <= 1e-6 * np.abs(gain).max()


def test_frequency_response_is_the_nonlinear_steady_oscillation(vehicle, plain):
    """A 2 Hz moment Mx through the nonlinear dynamic model: after the transients, the
    oscillation of every responding output has the amplitude and phase of H(j 2 pi 2 Hz)."""
    f, amp = 2.0, 2000.0  # Hz, N m
    t = np.arange(0.0, 12.0 + 1e-9, 0.002)
    load = plain.u0 + np.outer(np.sin(2 * math.pi * f * t), [0.0, amp, 0.0])
    poses = np.tile(IMPULSE_POSE, (len(t), 1))
    nl = sim.simulate_dynamic(vehicle, t, poses, load=load, rtol=1e-9, atol=1e-12, h_max=0.01)
    assert nl.events == []
    last = t >= 8.0  # 8 whole periods; the slowest mode (3.6 Hz, zeta ~5 %) has decayed
    w = 2 * math.pi * f
    basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones(len(t))])
    coef, *_ = np.linalg.lstsq(basis[last], nl.y[last] - plain.y0, rcond=None)
    measured = coef[0] + 1j * coef[1]  # y ~ Im(H e^{jwt}) amp = amp (Re H sin + Im H cos)
    h = plain.frequency_response([f])[0][:, 1] * amp
    moving = np.abs(h) > 0
    assert not np.abs(measured[~moving]).any()
    err = np.abs(measured[moving] - h[moving]) / np.abs(h[moving])
    assert err.max() <= 0.01, err


def test_zeros_are_where_the_channel_vanishes(vehicle, plain):
    n = plain.A.shape[0]
    for out in ("FO_RR", "phi1", "psi3"):
        i, j = plain.outputs.index(out), plain.inputs.index("Mx")

        def h(s: complex, i=i, j=j) -> complex:
            return complex(plain.C[i] @ np.linalg.solve(s * np.eye(n) - plain.A, plain.B[:, j]))

        z = plain.zeros(out, "Mx")
        assert len(z) >= 20
        for zk in z:
            # within the controller's band (below ~50 Hz) to 1e-6; above, where |H| is 1e-10
            # of its DC value, the evaluation's rounding leaves 1e-3
            tol = 1e-6 if abs(zk) < 300.0 else 1e-2
            assert abs(h(zk)) <= tol * abs(h(zk * 1.01)), (out, zk)
    assert len(plain.zeros("FO_RL", "Mx")) == 0  # RL lifted: the channel does not respond
    with_mode = lf.linearize(vehicle, IMPULSE_POSE, with_mode=True)
    # the strain sees the drive through -L alphaddot: a zero at s = 0
    assert np.abs(with_mode.zeros("ladder_strain", "alpha_rate_cmd")).min() <= 1e-9


def test_cli_plots_bode(shared_dir, tmp_path):
    veh = str(shared_dir / "vehicles" / "alpha.toml")
    res = _cli("linearize", "--vehicle", veh, "--pose", "90,45,24,90", "--with-mode", "--plots",
               str(tmp_path / "figs"), "--json", str(tmp_path / "r.json"), "--quiet")  # fmt: skip
    assert res.returncode == 0, res.stderr
    d = json.loads((tmp_path / "r.json").read_text())
    names = sorted(Path(p).name for p in d["plots"])
    assert names == ["bode_alpha_rate_cmd.csv", "bode_alpha_rate_cmd.png"]
    assert (tmp_path / "figs" / "bode_alpha_rate_cmd.png").stat().st_size > 10_000
    table = np.genfromtxt(tmp_path / "figs" / "bode_alpha_rate_cmd.csv", delimiter=",", names=True)
    f = table["freq_hz"]
    # the strain gauge's gain peaks at the ladder mode (0.786 Hz at L = 24 m)
    peak = f[np.argmax(table["ladder_strain_gain"])]
    assert peak == pytest.approx(d["ladder_freq_hz"], rel=0.02)
    zs = d["zeros"]["alpha_rate_cmd"]["ladder_strain"]
    assert min(math.hypot(*z) for z in zs) <= 1e-9


# ---------------------------------------------------------------------------------------------
# files and python-control


@pytest.mark.parametrize("suffix", [".npz", ".mat"])
@pytest.mark.parametrize("with_mode", [False, True], ids=["plain", "with-mode"])
def test_file_round_trip(vehicle, tmp_path, suffix, with_mode):
    model = lf.linearize(vehicle, IMPULSE_POSE, with_mode=with_mode)
    path = model.save(tmp_path / f"model{suffix}")
    back = load_linear_model(path)
    for k in ("A", "B", "C", "D", "x0", "u0", "y0"):
        assert np.array_equal(getattr(back, k), getattr(model, k)), k
    assert (back.states, back.inputs, back.outputs) == (model.states, model.inputs, model.outputs)
    assert back.contact == model.contact and back.pose == model.pose
    assert back.sample_time is None and back.with_mode == with_mode
    assert _close([m.freq_hz for m in back.modes], [m.freq_hz for m in model.modes], 1e-12)
    if suffix == ".mat":  # what MATLAB sees: matrices and cell arrays of names
        raw = loadmat(path)
        assert raw["A"].shape == model.A.shape and raw["Ts"].item() == 0.0
        assert [str(c[0][0]) for c in raw["states"]] == model.states


def test_discrete_model_round_trip(plain, tmp_path):
    disc = plain.discretize(0.02)
    back = load_linear_model(disc.save(tmp_path / "d.npz"))
    assert back.sample_time == 0.02 and np.array_equal(back.A, disc.A)


def test_python_control_gives_the_same_poles(plain):
    control = pytest.importorskip(
        "control", reason="python-control is not installed (optional extra 'control')"
    )
    ss = plain.to_control()
    poles = np.sort_complex(np.asarray(control.poles(ss)))
    ref = np.sort_complex(np.linalg.eigvals(plain.A))
    assert np.abs(poles - ref).max() <= 1e-9 * np.abs(ref).max()
    assert list(ss.input_labels) == plain.inputs and list(ss.output_labels) == plain.outputs
    np.testing.assert_allclose(control.dcgain(ss), plain.dc_gain(), rtol=1e-9, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# grazing contact


def _grazing_length(vehicle, theta, alpha, payload, corner: int) -> tuple[float, float]:
    """Bisection on L (static solver) for the length at which outrigger `corner` lifts off:
    (longest L still in contact, shortest L lifted)."""
    lo, hi = vehicle.ladder["length_min"], vehicle.ladder["length_max"]

    def lifted(length: float) -> bool:
        st = sim.simulate_static(vehicle, np.asarray([[theta, alpha, length, payload]]))
        return not bool(st.contact[0, corner])

    assert not lifted(lo) and lifted(hi)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if lifted(mid):
            hi = mid
        else:
            lo = mid
        if hi - lo <= 1e-13 * hi:
            break
    return lo, hi


def test_grazing_contact_is_flagged(vehicle):
    theta, alpha, payload = IMPULSE_POSE[0], IMPULSE_POSE[1], IMPULSE_POSE[3]
    rl = names.CORNERS.index("RL")
    loaded, lifted = _grazing_length(vehicle, theta, alpha, payload, rl)
    for length in (loaded, lifted):
        pose = (theta, alpha, length, payload)
        st = sim.simulate_static(vehicle, np.asarray([pose]))
        assert abs(st.y[0, rl]) <= GRAZING_N
        model = lf.linearize(vehicle, pose)
        assert model.notes == ["grazing contact at RL: the linear model holds on one side only"]
        assert model.contact[rl] == (length == loaded)
    # a millimetre away it is an ordinary equilibrium (the force there is ~N, not mN)
    away = lf.linearize(vehicle, (theta, alpha, loaded - 1e-3, payload))
    assert away.notes == [] and away.y0[rl] > 100 * GRAZING_N


# ---------------------------------------------------------------------------------------------
# the command line


def _cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    # the package the tests import (installed, or the source tree with its built module)
    parent = Path(os.path.abspath(lf.__file__)).parent.parent
    env = dict(os.environ, PYTHONPATH=str(parent))
    return subprocess.run(
        [sys.executable, "-m", "ladder_fast", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=120,
    )


def test_cli_json_and_files(vehicle, shared_dir, tmp_path, plain):
    veh = str(shared_dir / "vehicles" / "alpha.toml")
    out = tmp_path / "chassis.mat"
    res = _cli("linearize", "--vehicle", veh, "--pose", "90,45,24,90", "--out", str(out),
               "--json", "-")  # fmt: skip
    assert res.returncode == 0, res.stderr
    d = json.loads(res.stdout)
    assert d["command"] == "linearize" and d["vehicle"] == vehicle.name
    np.testing.assert_allclose(np.asarray(d["A"]), plain.A, rtol=1e-12, atol=0)
    np.testing.assert_allclose(np.asarray(d["B"]), plain.B, rtol=1e-12, atol=0)
    assert np.asarray(d["C"]).shape == (16, 26) and np.asarray(d["D"]).shape == (16, 3)
    assert d["states"] == plain.states and d["inputs"] == ["Fz", "Mx", "My"]
    assert d["outputs"] == list(names.Y_NAMES)
    assert d["contact"] == {"RR": True, "RL": False, "FR": True, "FL": True}
    ref = modal_analysis(vehicle, IMPULSE_POSE).modes
    assert [m["freq_hz"] for m in d["modes"]] == pytest.approx([m.freq_hz for m in ref], 1e-12)
    assert set(d["modes"][0]) == {"freq_hz", "damping_ratio", "natural_freq_hz", "shape"}
    assert d["notes"] == []
    assert np.array_equal(load_linear_model(out).A, np.asarray(d["A"]))
    # with the mode, discretised, to .npz
    out2 = tmp_path / "ladder.npz"
    res = _cli("linearize", "--vehicle", veh, "--pose", "90,45,24,90", "--with-mode", "--dt",
               "0.01", "--out", str(out2), "--json", "-")  # fmt: skip
    assert res.returncode == 0, res.stderr
    d = json.loads(res.stdout)
    assert d["inputs"] == ["alpha_rate_cmd"] and len(d["states"]) == 30
    assert d["sample_time"] == 0.01 and load_linear_model(out2).sample_time == 0.01


def test_cli_flags_a_grazing_contact(vehicle, shared_dir):
    theta, alpha = math.radians(90.0), math.radians(45.0)  # what --pose 90,45,.. gives
    loaded, _ = _grazing_length(vehicle, theta, alpha, 90.0, names.CORNERS.index("RL"))
    veh = str(shared_dir / "vehicles" / "alpha.toml")
    res = _cli("linearize", "--vehicle", veh, "--pose", f"90,45,{loaded!r},90", "--json", "-")
    assert res.returncode == 0, res.stderr
    d = json.loads(res.stdout)
    assert d["notes"] == ["grazing contact at RL: the linear model holds on one side only"]
    assert d["contact"]["RL"] is True and abs(d["y0"][1]) <= GRAZING_N
    assert "note: grazing contact at RL" in res.stderr  # the summary goes to stderr with --json -


def test_cli_help_documents_the_command():
    res = _cli("linearize", "--help")
    assert res.returncode == 0
    for word in ("--with-mode", "--out", "MODEL.mat", "alpha_rate_cmd", "grazing", "JSON keys"):
        assert word in res.stdout, word


BAD = [
    # (arguments after --vehicle V, what the one stderr line must name)
    (["--pose", "90,45,99,0"], "--pose"),  # L beyond the vehicle's length_max
    (["--pose", "90,80,24,0"], "--pose"),  # alpha beyond elevation_max (75 deg)
    (["--pose", "90,-30,24,0", "--with-mode"], "--pose"),  # below elevation_min
    (["--pose", "90,4x5,24,0"], "--pose"),  # degrees malformed
    (["--pose", "90,45,24"], "--pose"),  # three numbers
    (["--pose", "90,45,24,-5"], "--pose"),  # negative payload
    ([], "--pose"),  # missing
    (["--pose", "90,45,24,0", "--out", "MODEL.txt"], "--out"),  # unknown suffix
    (["--pose", "90,45,24,0", "--out", "MODEL"], "--out"),  # no suffix
    (["--pose", "90,45,24,0", "--out", "VEHICLE"], "--out"),  # the vehicle file itself
    (["--pose", "90,45,24,0", "--out", "missing_dir/m.npz"], "--out"),
    (["--pose", "90,45,24,0", "--dt", "0"], "--dt"),
    (["--pose", "90,45,24,0", "--coupling", "three-way"], "--coupling"),
]


@pytest.mark.parametrize(("args", "names"), BAD, ids=[" ".join(a) or "no-pose" for a, _ in BAD])
def test_cli_bad_input(shared_dir, tmp_path, args, names):
    veh = tmp_path / "alpha.toml"
    veh.write_bytes((shared_dir / "vehicles" / "alpha.toml").read_bytes())
    before = veh.read_bytes()
    args = [str(veh) if a == "VEHICLE" else a for a in args]
    res = _cli("linearize", "--vehicle", str(veh), *args, cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    assert names in lines[0], lines[0]
    assert res.stdout == ""
    assert veh.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["alpha.toml"]  # nothing written


BAD_API_POSES = [
    ((90.0, 45.0, 24.0, 90.0), "look like degrees"),
    ((math.pi / 2, math.pi / 4, 40.0, 90.0), "L = 40 m outside the vehicle's range"),
    ((math.pi / 2, math.radians(80.0), 24.0, 0.0), "alpha = 80 deg"),
    ((math.pi / 2, math.pi / 4, 24.0, -1.0), "payload = -1 kg"),
]


@pytest.mark.parametrize("with_mode", [False, True], ids=["plain", "with-mode"])
@pytest.mark.parametrize(("pose", "says"), BAD_API_POSES, ids=[s for _, s in BAD_API_POSES])
def test_api_refuses_bad_poses(vehicle, pose, says, with_mode):
    with pytest.raises(lf.PoseError, match=says):
        lf.linearize(vehicle, pose, with_mode=with_mode)


def test_api_refuses_a_bad_file_suffix_and_sample_time(plain, tmp_path):
    with pytest.raises(lf.InputError, match="model.txt: unknown suffix '.txt'"):
        plain.save(tmp_path / "model.txt")
    with pytest.raises(ValueError, match="must be a finite number > 0"):
        plain.discretize(0.0)
    assert list(tmp_path.iterdir()) == []
