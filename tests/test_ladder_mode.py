"""The ladder mode through the real core: exact history, load increments, routes, bad input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from ladder_fast import _core
from ladder_fast.dynamics.ladder_mode import (
    LadderPose,
    command_changes,
    ladder_history,
    mode_frequency_hz,
    recording_pose,
    simulate_ladder_mode,
    simulate_recording,
)
from ladder_fast.io.recording import Recording, RecordingError, read_recording
from ladder_fast.model import sim
from scipy.integrate import solve_ivp

POSE = LadderPose(theta=math.pi / 2, length=24.0, payload=90.0)
ALPHA0 = math.pi / 4


@pytest.fixture(scope="module")
def vehicle(shared_dir: Path) -> sim.Vehicle:
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


@pytest.fixture(scope="module")
def impulse_rec(shared_dir: Path) -> Recording:
    return read_recording(shared_dir / "recordings" / "alpha_impulse_mode.json")


def pulse(vehicle, start=2.0, width=0.5):
    rate = vehicle.ladder["elevation_rate_max"]
    return np.array([0.0, start, start + width]), np.array([0.0, rate, 0.0])


def test_mode_frequency_follows_the_length_law(vehicle):
    lad = vehicle.ladder
    for length in (12.0, 24.0, 32.0):
        expect = (
            lad["mode_freq_ref"] * (lad["mode_length_ref"] / length) ** lad["mode_freq_exponent"]
        )
        assert mode_frequency_hz(vehicle, length) == pytest.approx(expect, rel=1e-14)
    assert mode_frequency_hz(vehicle, 24.0) == pytest.approx(0.7859930580000922, rel=1e-12)


def test_history_matches_an_independent_ode_solution(vehicle):
    """The piecewise matrix exponential against scipy's Radau on the same ODEs, segment by
    segment (the command is piecewise constant)."""
    lad = vehicle.ladder
    tau, zeta = lad["elevation_time_constant"], lad["mode_damping_ratio"]
    w = 2 * math.pi * mode_frequency_hz(vehicle, POSE.length)
    t_cmd, rate = pulse(vehicle)
    t = np.linspace(0.0, 10.0, 501)
    h = ladder_history(vehicle, POSE, t_cmd, rate, ALPHA0, t)

    def f(_t, z, r):
        add = (r - z[1]) / tau
        return [z[1], add, z[3], -(w**2) * z[2] - 2 * zeta * w * z[3] - POSE.length * add]

    z = np.array([ALPHA0, 0.0, 0.0, 0.0])
    ref = np.zeros((len(t), 4))
    bounds = [0.0, 2.0, 2.5, 10.0]
    for a, b, r in zip(bounds[:-1], bounds[1:], (0.0, rate[1], 0.0), strict=True):
        sel = (t >= a) & ((t < b) | (b == bounds[-1]))
        sol = solve_ivp(
            f,
            (a, b),
            z,
            args=(r,),
            method="Radau",
            rtol=1e-11,
            atol=1e-13,
            t_eval=t[sel],
            dense_output=True,
        )
        ref[sel] = sol.y.T
        z = sol.sol(b)
    got = np.column_stack([h.alpha, h.alphadot, h.eta, h.etadot])
    scale = np.abs(ref).max(axis=0)
    assert np.all(np.abs(got - ref).max(axis=0) <= 1e-8 * scale)
    # the drive integrates the command exactly: 0.5 s at the maximum rate
    assert h.alpha[-1] == pytest.approx(ALPHA0 + 0.5 * rate[1], abs=1e-10)
    # the mode is excited: tip deflection of order L * delta(alphadot) / omega
    assert 0.1 < np.abs(h.eta).max() < POSE.length * rate[1] / w * 1.5


def test_load_is_the_static_load_plus_the_sec7_increments(vehicle):
    t_cmd, rate = pulse(vehicle)
    t = np.linspace(0.0, 8.0, 801)
    h = ladder_history(vehicle, POSE, t_cmd, rate, ALPHA0, t)
    lad = vehicle.ladder
    m_m, p0 = lad["mode_mass"], lad["pivot_offset"]
    poses = np.column_stack(
        [
            np.full(len(t), POSE.theta),
            h.alpha,
            np.full(len(t), POSE.length),
            np.full(len(t), POSE.payload),
        ]
    )
    u_static = sim.pose_loads(vehicle, poses)
    # a_perp = L alphaddot + etaddot, etaddot from the modal equation
    w = 2 * math.pi * h.freq_hz
    etaddot = (
        -(w**2) * h.eta - 2 * lad["mode_damping_ratio"] * w * h.etadot - POSE.length * h.alphaddot
    )
    a_perp = POSE.length * h.alphaddot + etaddot
    np.testing.assert_allclose(h.a_perp, a_perp, rtol=1e-12, atol=1e-12)
    d_fz = -m_m * a_perp * np.cos(h.alpha)
    d_mabs = m_m * a_perp * (POSE.length + p0 * np.cos(h.alpha))
    expect = u_static + np.column_stack(
        [d_fz, d_mabs * math.sin(POSE.theta), d_mabs * math.cos(POSE.theta)]
    )
    np.testing.assert_allclose(h.u, expect, rtol=1e-12, atol=1e-6)
    np.testing.assert_allclose(h.strain, vehicle.sensors["strain_per_deflection"] * h.eta)
    no = ladder_history(vehicle, POSE, t_cmd, rate, ALPHA0, t, with_mode=False)
    assert np.all(no.eta == 0) and np.allclose(no.u, u_static, rtol=1e-13)


def test_one_way_routes_agree(vehicle):
    """The tabulated load through the Rust chassis integrator (the paper's route) and the
    30-state ODE with the coupling switched off integrate the same equations."""
    t_cmd, rate = pulse(vehicle, start=0.5)
    t_out = np.linspace(0.0, 6.0, 301)
    table = simulate_ladder_mode(vehicle, POSE, t_cmd, rate, ALPHA0, t_out)
    run = _core.simulate_ladder(
        vehicle.core, POSE.theta, POSE.length, POSE.payload, t_cmd, rate, ALPHA0, t_out, "one-way"
    )
    x, y = run.x, run.y
    for i in (0, 8, 12):  # FO_RR, phi1, psi1
        span = np.ptp(y[:, i])
        assert np.abs(table.y[:, i] - y[:, i]).max() <= 2e-3 * span
    np.testing.assert_allclose(table.eta, x[:, 28], atol=1e-7)


def test_two_way_feeds_the_chassis_back_into_the_mode(vehicle):
    """Two-way coupling with the vehicle file's frequency as the fixed-base one makes the
    ladder oscillate slower (the chassis' compliance is in series); calibrated, the free
    oscillation after the pulse has the vehicle file's frequency again."""
    pose = LadderPose(theta=math.pi, length=22.0, payload=0.0)  # over the rear: no lift-off
    t_cmd, rate = pulse(vehicle, start=0.5)
    t_out = np.arange(0.0, 12.0 + 1e-9, 0.01)
    f_file = mode_frequency_hz(vehicle, pose.length)

    def fitted_freq(run) -> float:
        from scipy.optimize import curve_fit

        sel = t_out >= 1.5
        tt, e = t_out[sel] - 1.5, run.eta[sel]

        def model(tt, a, s, f, ph, c):
            return a * np.exp(-s * tt) * np.cos(2 * np.pi * f * tt + ph) + c

        p0 = [np.abs(e).max(), 0.1, f_file, 0.0, 0.0]
        best = None
        for ph in np.linspace(-3, 3, 7):
            p0[3] = ph
            try:
                popt, _ = curve_fit(model, tt, e, p0=p0, maxfev=20000)
            except RuntimeError:
                continue
            r = np.sum((model(tt, *popt) - e) ** 2)
            if best is None or r < best[0]:
                best = (r, popt)
        assert best is not None
        return float(best[1][2])

    one = simulate_ladder_mode(vehicle, pose, t_cmd, rate, ALPHA0, t_out)
    assert not one.events  # one contact branch throughout: one coupled frequency
    assert fitted_freq(one) == pytest.approx(f_file, rel=2e-3)
    raw = simulate_ladder_mode(
        vehicle, pose, t_cmd, rate, ALPHA0, t_out, coupling="two-way", fixed_base_hz=f_file
    )
    assert fitted_freq(raw) < 0.97 * f_file
    cal = simulate_ladder_mode(vehicle, pose, t_cmd, rate, ALPHA0, t_out, coupling="two-way")
    assert not cal.events and cal.freq_hz > f_file
    assert fitted_freq(cal) == pytest.approx(f_file, rel=1e-2)


def test_recording_pose_and_command(impulse_rec):
    pose = recording_pose(impulse_rec)
    assert pose.theta == pytest.approx(math.pi / 2, abs=1e-6) and pose.length == 24.0
    changes = command_changes(impulse_rec.t, impulse_rec.alpha_rate_cmd)
    np.testing.assert_allclose(changes, [2.0, 2.5])


def test_bad_input(vehicle, impulse_rec):
    t_cmd, rate = pulse(vehicle)
    with pytest.raises(ValueError, match="ladder.length_max"):
        ladder_history(vehicle, LadderPose(0.0, 40.0, 0.0), t_cmd, rate, ALPHA0, [0.0, 1.0])
    with pytest.raises(ValueError, match="strictly increasing"):
        ladder_history(vehicle, POSE, [0.0, 2.0, 1.0], [0.0, 0.1, 0.0], ALPHA0, [0.0, 1.0])
    with pytest.raises(ValueError, match="coupling"):
        simulate_ladder_mode(vehicle, POSE, t_cmd, rate, ALPHA0, [0.0, 1.0], coupling="three-way")
    cols = dict(impulse_rec.columns)
    cols["L"] = cols["L"].copy()
    cols["L"][500:] = 25.0
    changed = Recording.from_columns(
        "changing_L", cols, impulse_rec.sensors, vehicle="alpha", test="impulse"
    )
    with pytest.raises(RecordingError, match=r"row 501, column 'L'"):
        simulate_recording(vehicle, changed)
