"""Slewing (docs/LADDER_MODES.md): the slew drive's ramp, the first horizontal bending mode and the
slewing inertia loads against closed forms; a slow slew gives the static path; the optional
[ladder] keys and their bad values."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from ladder_fast import cli
from ladder_fast.dynamics.envelope import LIMIT, dynamic_envelope, run_maneuver
from ladder_fast.dynamics.ladder_mode import LadderPose, simulate_ladder_mode
from ladder_fast.dynamics.maneuvers import ManeuverError, get_maneuver, read_maneuver_table
from ladder_fast.dynamics.slewing import (
    horizontal_mode_frequency_hz,
    maneuver_history,
    simulate_maneuver,
)
from ladder_fast.errors import VehicleError
from ladder_fast.model import sim

G = 9.81
ALPHA = math.radians(45.0)


@pytest.fixture(scope="module")
def vehicle(shared_dir: Path) -> sim.Vehicle:
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


def _levers(lad: dict, alpha: float, length: float) -> tuple[float, float, float, float]:
    """(a_l, h_l, a_c, h_c) written out from MODEL.md sec. 6 (independently of the core)."""
    s_l = lad["com_at_min"] + lad["com_per_length"] * (length - lad["length_min"])
    return (
        lad["pivot_offset"] + s_l * math.cos(alpha),
        s_l * math.sin(alpha),
        lad["pivot_offset"] + length * math.cos(alpha),
        length * math.sin(alpha),
    )


def _trapezoid(vehicle: sim.Vehicle, rate: float | None = None, accel: float | None = None,
               run: float | None = None) -> tuple[list, list, list]:  # fmt: skip
    lad = vehicle.ladder
    rate = lad["slew_rate_max"] if rate is None else rate
    accel = lad["slew_rate_max"] / lad["slew_ramp_time"] if accel is None else accel
    run = rate / accel if run is None else run
    return [0.0, run], [rate, 0.0], [accel, accel]


def test_defaults_of_the_optional_keys(vehicle):
    lad = vehicle.ladder
    assert lad["slew_rate_max"] == pytest.approx(math.radians(6.0))
    assert (lad["slew_ramp_time"], lad["slew_emergency_ramp_time"]) == (2.0, 0.5)
    for k in ("freq_ref", "freq_exponent", "damping_ratio", "mass"):
        key = "mode_" + k
        assert lad["horizontal_" + key] == lad[key]
    assert horizontal_mode_frequency_hz(vehicle, 24.0) == pytest.approx(
        0.55 * (30.0 / 24.0) ** 1.6, rel=1e-12
    )


def test_drive_ramp_and_closed_form_loads_of_the_rigid_set(vehicle):
    # rigid set (no modes): u = static load at theta(t) + tangential + centrifugal, closed form
    lad = vehicle.ladder
    L, payload, theta0 = 24.0, 120.0, math.radians(30.0)
    st, sr, sa = _trapezoid(vehicle, run=3.0)
    t = np.linspace(0.0, 8.0, 801)
    h = maneuver_history(vehicle, LadderPose(theta0, L, payload), ALPHA, t,
                         slew=(st, sr, sa), with_modes=False)  # fmt: skip
    rm, a = lad["slew_rate_max"], lad["slew_rate_max"] / lad["slew_ramp_time"]
    # the trapezoid: ramp 2 s, full rate 1 s, ramp down 2 s (the stop command at 3 s)
    np.testing.assert_allclose(h.kinks, [0.0, 2.0, 3.0, 5.0], atol=1e-12)
    ref_rate = np.clip(np.minimum(a * t, a * (5.0 - t)), 0.0, rm)
    np.testing.assert_allclose(h.thetadot, ref_rate, atol=1e-12)
    assert h.theta[-1] - theta0 == pytest.approx(rm * 3.0, rel=1e-12)  # area of the trapezoid
    a_l, h_l, a_c, h_c = _levers(lad, ALPHA, L)
    m_l, m_c = lad["mass"], lad["cage_mass"] + payload
    j = m_l * a_l * h_l + m_c * a_c * h_c  # kg m^2
    tang = -j * h.thetaddot
    cent = j * h.thetadot**2
    np.testing.assert_allclose(h.tangential_moment, tang, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(h.centrifugal_moment, cent, rtol=1e-12, atol=1e-9)
    assert np.all(h.mode_moment == 0.0)
    mabs = G * (m_l * a_l + m_c * a_c)
    th = h.theta
    ref = np.c_[
        np.full_like(t, -G * (m_l + m_c)),
        mabs * np.sin(th) + tang * np.cos(th) + cent * np.sin(th),
        mabs * np.cos(th) - tang * np.sin(th) + cent * np.cos(th),
    ]
    np.testing.assert_allclose(h.u, ref, rtol=1e-12, atol=1e-6)
    # sizes at full rate (L 24 m, 45 deg, 120 kg): centrifugal 1.15 % of the overturning moment
    assert cent.max() / mabs == pytest.approx(0.0115, abs=1e-4)


def test_horizontal_mode_rings_at_its_frequency_after_the_stop(vehicle):
    L = 24.0
    st, sr, sa = _trapezoid(vehicle)
    t = np.linspace(0.0, 30.0, 30001)
    h = maneuver_history(vehicle, LadderPose(1.0, L, 0.0), ALPHA, t, slew=(st, sr, sa))
    f = horizontal_mode_frequency_hz(vehicle, L)
    zeta = vehicle.ladder["horizontal_mode_damping_ratio"]
    free = t > h.kinks[-1] + 0.5
    xi, tf = h.xi[free], t[free]
    # zero crossings (linear interpolation) -> damped period
    s = np.flatnonzero(np.sign(xi[:-1]) != np.sign(xi[1:]))
    tz = tf[s] - xi[s] * (tf[s + 1] - tf[s]) / (xi[s + 1] - xi[s])
    period = 2.0 * np.mean(np.diff(tz))
    f_d = f * math.sqrt(1.0 - zeta**2)
    assert 1.0 / period == pytest.approx(f_d, rel=1e-5)
    # decay of the free oscillation: log decrement 2 pi zeta / sqrt(1 - zeta^2) per period
    peaks = [np.abs(xi[a:b]).max() for a, b in zip(s[:-2:2], s[2::2], strict=True)]
    dec = np.log(peaks[0] / peaks[-1]) / (len(peaks) - 1)
    assert dec == pytest.approx(2 * math.pi * zeta / math.sqrt(1 - zeta**2), rel=0.02)
    # the mode's moment is the modal spring seen at the tip's height: -m_h h_c xiddot
    _, _, a_c, h_c = _levers(vehicle.ladder, ALPHA, L)
    np.testing.assert_allclose(
        h.mode_moment, -vehicle.ladder["horizontal_mode_mass"] * h_c * h.xiddot, rtol=1e-12
    )
    # during the ramp the deflection oscillates about the quasi-static -a_c thetaddot / omega^2
    w = 2 * math.pi * f
    ramp = (t > 0.2) & (t < h.kinks[1])
    xs = -a_c * h.thetaddot[ramp][0] / w**2
    assert xs < 0 and np.all(h.xi[ramp] <= 0.0) and h.xi[ramp].min() >= 2.05 * xs


def test_mode_is_exact_against_a_fine_rk4(vehicle):
    # the matrix exponential against an independent fixed-step RK4 of the mode equation
    L = 18.0
    st, sr, sa = _trapezoid(vehicle, run=1.3)
    t = np.linspace(0.0, 6.0, 601)
    h = maneuver_history(vehicle, LadderPose(0.0, L, 200.0), ALPHA, t, slew=(st, sr, sa))
    w = 2 * math.pi * horizontal_mode_frequency_hz(vehicle, L)
    z = vehicle.ladder["horizontal_mode_damping_ratio"]
    a_c = _levers(vehicle.ladder, ALPHA, L)[2]

    def rhs(y: np.ndarray, thdd: float) -> np.ndarray:
        return np.array([y[1], -a_c * thdd - 2 * z * w * y[1] - w * w * y[0]])

    y = np.zeros(2)
    dt = 1e-4
    out = [0.0]
    fine = np.arange(0.0, 6.0 + dt / 2, dt)
    # thetaddot is piecewise constant: taken at each step's middle
    h_fine = maneuver_history(vehicle, LadderPose(0.0, L, 200.0), ALPHA, fine[:-1] + dt / 2,
                              slew=(st, sr, sa), t0=0.0)  # fmt: skip
    for i in range(len(fine) - 1):
        a = h_fine.thetaddot[i]
        k1 = rhs(y, a)
        k2 = rhs(y + dt / 2 * k1, a)
        k3 = rhs(y + dt / 2 * k2, a)
        k4 = rhs(y + dt * k3, a)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if (i + 1) % 100 == 0:
            out.append(y[0])
    np.testing.assert_allclose(h.xi, out, atol=1e-6 * np.abs(h.xi).max())


def test_slow_slew_gives_the_static_path(vehicle):
    # 0.6 deg/s reached in 10 s (a hundredth of the drive's acceleration), 40 s: quasi-static
    L, payload = 22.0, 100.0
    rate, accel = math.radians(0.6), math.radians(0.06)
    st, sr, sa = [0.0, 30.0], [rate, 0.0], [accel, accel]
    t = np.arange(0.0, 45.0, 0.05)
    pose = LadderPose(math.radians(60.0), L, payload)
    run = simulate_maneuver(vehicle, pose, ALPHA, t, slew=(st, sr, sa), rtol=1e-6, atol=1e-9)
    assert not run.events
    static = sim.simulate_static(
        vehicle, np.c_[run.history.theta, np.full_like(t, ALPHA), np.full_like(t, L),
                       np.full_like(t, payload)],
    )  # fmt: skip
    fo_err = np.abs(run.y[:, :8] - static.y[:, :8]).max()
    # The loads beyond the static ones: tangential j thetaddot (+ the mode's quasi-static share
    # m_h h_c a_c thetaddot) and centrifugal j thetadot^2, 250 N m against an overturning
    # moment of 131 kN m (0.2 %). A moment M shifts the plate forces by about M / b, b the
    # support's half width (about 2 m): bound extra / 2 m (123 N). Measured: 46 N.
    a_l, h_l, a_c, h_c = _levers(vehicle.ladder, ALPHA, L)
    j = vehicle.ladder["mass"] * a_l * h_l + (vehicle.ladder["cage_mass"] + payload) * a_c * h_c
    extra = (j + vehicle.ladder["horizontal_mode_mass"] * h_c * a_c) * accel + j * rate**2
    assert 200.0 < extra < 300.0
    assert fo_err < extra / 2.0, fo_err
    # ... and it is the slewing load that makes it: twice as slow a ramp, half the deviation
    st2, sa2 = [0.0, 30.0], [accel / 2, accel / 2]
    run2 = simulate_maneuver(vehicle, pose, ALPHA, t, slew=(st2, sr, sa2), rtol=1e-6, atol=1e-9)
    static2 = sim.simulate_static(
        vehicle, np.c_[run2.history.theta, np.full_like(t, ALPHA), np.full_like(t, L),
                       np.full_like(t, payload)],
    )  # fmt: skip
    during = (t > 2.0) & (t < 18.0)  # in the ramp of both: the tangential load steady
    e1 = np.abs(run.y[during, :4] - static.y[during, :4]).max()
    e2 = np.abs(run2.y[during, :4] - static2.y[during, :4]).max()
    assert e2 / e1 == pytest.approx(0.5, abs=0.1)


def test_without_slewing_the_maneuver_path_is_the_ladder_mode_run(vehicle):
    # the elevation start/stop through the slewing path equals the one-way ladder-mode run
    lad = vehicle.ladder
    pose = LadderPose(math.radians(120.0), 20.0, 0.0)
    t = np.arange(0.0, 6.0, 0.01)
    tc, rc = np.array([0.0, 0.5]), np.array([lad["elevation_rate_max"], 0.0])
    a = simulate_ladder_mode(vehicle, pose, tc, rc, ALPHA, t, t0=0.0, rtol=1e-7, atol=1e-10)
    b = simulate_maneuver(vehicle, pose, ALPHA, t, elevation=(tc, rc), rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(b.u, a.u, rtol=1e-12, atol=1e-6)
    assert np.abs(b.y[:, :8] - a.y[:, :8]).max() < 0.5  # N, of plate forces ~ 30 kN
    assert np.all(b.history.theta == pose.theta) and np.all(b.history.xi == 0.0)


def test_slew_stop_loads_the_chassis_sideways(vehicle):
    # at full rate and ramp the set's loads reach the chassis: the stop rings the horizontal
    # mode, and the plate forces swing by several hundred N more than statically
    L = 24.0
    st, sr, sa = _trapezoid(vehicle)
    t = np.arange(0.0, 14.0, 0.01)
    pose = LadderPose(math.radians(150.0), L, 0.0)
    run = simulate_maneuver(vehicle, pose, ALPHA, t, slew=(st, sr, sa))
    static = sim.simulate_static(
        vehicle, np.c_[run.history.theta, np.full_like(t, ALPHA), np.full_like(t, L),
                       np.zeros_like(t)],
    )  # fmt: skip
    dev = np.abs(run.y[:, :4] - static.y[:, :4]).max()
    assert dev > 300.0
    # after the stop the plate force oscillates at the horizontal mode's frequency
    f = horizontal_mode_frequency_hz(vehicle, L)
    late = t > run.history.kinks[-1] + 1.0
    sig = run.y[late, 3] - run.y[late, 3].mean()
    spec = np.abs(np.fft.rfft(sig * np.hanning(len(sig)), n=2**16))
    freqs = np.fft.rfftfreq(2**16, d=0.01)
    assert freqs[int(np.argmax(spec))] == pytest.approx(f, rel=0.03)


def test_slew_run_carries_joint_friction(vehicle):
    """The slewing run carries the joints' stick-slip (their laws ride on the model): zero
    friction is the nominal run exactly, 3000 N m in every joint changes the plate forces."""
    L = 22.0
    st, sr, sa = _trapezoid(vehicle)
    t = np.arange(0.0, 10.0, 0.02)
    pose = LadderPose(math.radians(150.0), L, 0.0)
    nominal = simulate_maneuver(vehicle, pose, ALPHA, t, slew=(st, sr, sa))
    zero = simulate_maneuver(
        vehicle, pose, ALPHA, t, slew=(st, sr, sa), ext=sim.Extensions(friction_torque=np.zeros(4))
    )
    assert np.array_equal(zero.y, nominal.y)
    rubbing = simulate_maneuver(
        vehicle, pose, ALPHA, t, slew=(st, sr, sa),
        ext=sim.Extensions(friction_torque=np.full(4, 3000.0)),
    )  # fmt: skip
    assert np.abs(rubbing.y[:, :8] - nominal.y[:, :8]).max() > 100.0  # N


BAD_KEYS = [
    ("slew_rate_max_deg = -1.0", "ladder.slew_rate_max_deg"),
    ("slew_ramp_time = 0.0", "ladder.slew_ramp_time"),
    ('slew_emergency_ramp_time = "fast"', "ladder.slew_emergency_ramp_time"),
    ("horizontal_mode_freq_ref = 0.0", "ladder.horizontal_mode_freq_ref"),
    ("horizontal_mode_damping_ratio = -0.1", "ladder.horizontal_mode_damping_ratio"),
    ("horizontal_mode_mass = -5.0", "ladder.horizontal_mode_mass"),
    ("slew_rate_max = 6.0", "did you mean `slew_rate_max_deg`"),
]


@pytest.mark.parametrize("line,words", BAD_KEYS)
def test_bad_slew_keys(shared_dir, tmp_path, line, words):
    text = (shared_dir / "vehicles" / "alpha.toml").read_text()
    text = text.replace("[sensors]", f"{line}\n\n[sensors]", 1)
    path = tmp_path / "v.toml"
    path.write_text(text)
    with pytest.raises(VehicleError) as err:
        sim.load_vehicle(path)
    assert words in str(err.value) and "v.toml" in str(err.value)


def test_given_slew_keys_are_used(shared_dir, tmp_path):
    text = (shared_dir / "vehicles" / "alpha.toml").read_text()
    extra = (
        "slew_rate_max_deg = 4.0\nslew_ramp_time = 3.0\nslew_emergency_ramp_time = 0.8\n"
        "horizontal_mode_freq_ref = 0.8\nhorizontal_mode_freq_exponent = 1.2\n"
        "horizontal_mode_damping_ratio = 0.04\nhorizontal_mode_mass = 300.0\n"
    )
    path = tmp_path / "v.toml"
    path.write_text(text.replace("[sensors]", extra + "\n[sensors]", 1))
    v = sim.load_vehicle(path)
    lad = v.ladder
    assert lad["slew_rate_max"] == pytest.approx(math.radians(4.0))
    assert (lad["slew_ramp_time"], lad["slew_emergency_ramp_time"]) == (3.0, 0.8)
    assert (lad["horizontal_mode_damping_ratio"], lad["horizontal_mode_mass"]) == (0.04, 300.0)
    assert horizontal_mode_frequency_hz(v, 20.0) == pytest.approx(0.8 * 1.5**1.2, rel=1e-12)


# ---------------------------------------------------------------------------------------------
# Slewing maneuvers: named ones, the user table, the envelope under a slew stop


def test_named_slew_maneuvers_from_the_vehicle_limits(vehicle):
    lad = vehicle.ladder
    rm = lad["slew_rate_max"]
    a, ae = rm / lad["slew_ramp_time"], rm / lad["slew_emergency_ramp_time"]
    m = get_maneuver("slew_start_stop", vehicle)
    assert m.slews and np.all(m.rate == 0.0)
    np.testing.assert_allclose(m.slew_t, [0.0, lad["slew_ramp_time"]])
    np.testing.assert_allclose(m.slew_rate, [rm, 0.0])
    np.testing.assert_allclose(m.slew_accel, [a, a])
    e = get_maneuver("slew_emergency_stop", vehicle)
    np.testing.assert_allclose(e.slew_accel, [a, ae])
    assert e.slew_t[1] == pytest.approx(lad["slew_ramp_time"] + 1.0)
    j = e.to_json()
    assert j["slew_rate_deg_s"][0] == pytest.approx(6.0)
    assert j["slew_accel_deg_s2"] == pytest.approx([3.0, 12.0])
    # the run ends two periods of the slower mode after the drive has stopped
    assert m.settle_time(0.35, 1.0) == pytest.approx(2.0 + 2.0 + 2.0)


def test_slew_table_is_the_named_maneuver(vehicle, tmp_path):
    path = tmp_path / "my_slew.csv"
    path.write_text("t,slew_rate\n0,6\n2,0\n")
    m = read_maneuver_table(path, vehicle)
    ref = get_maneuver("slew_start_stop", vehicle)
    for k in ("slew_t", "slew_rate", "slew_accel"):
        np.testing.assert_allclose(getattr(m, k), getattr(ref, k), rtol=1e-12)
    assert np.all(m.rate == 0.0) and m.source == str(path)
    both = tmp_path / "both.csv"
    both.write_text("t,elevation_rate,slew_rate\n0,1.5,-3\n4,0,0\n")
    b = read_maneuver_table(both, vehicle)
    np.testing.assert_allclose(b.rate, np.radians([1.5, 0.0]))
    np.testing.assert_allclose(b.slew_rate, np.radians([-3.0, 0.0]))


BAD_SLEW_TABLES = [
    ("t,slew_rate\n0,7\n", ["row 2", "column 'slew_rate'", "slew_rate_max_deg"]),
    ("t,slew_rate,slew_rate\n0,1,1\n", ["row 1", "column 'slew_rate' twice"]),
    ("t,elevation_rate,slew_rate\n0,1\n", ["row 2", "2 cells, expected 3"]),
    ("t,slew\n0,1\n", ["row 1", "unknown column 'slew'", "t,slew_rate"]),
    ("slew_rate,t\n0,1\n", ["row 1", "out of order"]),
    ("t,slew_rate\n0,1\n1,x\n", ["row 3", "column 'slew_rate'", "not a number"]),
]


@pytest.mark.parametrize("text,words", BAD_SLEW_TABLES)
def test_bad_slew_table(vehicle, tmp_path, text, words):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ManeuverError) as err:
        read_maneuver_table(path, vehicle)
    for w in [str(path), *words]:
        assert w in str(err.value)


def test_unknown_maneuver_names_the_slew_ones(vehicle):
    with pytest.raises(ManeuverError) as err:
        get_maneuver("slew_stop", vehicle)
    assert "slew_start_stop" in str(err.value) and "slew_emergency_stop" in str(err.value)


@pytest.mark.parametrize("name", ["slew_start_stop", "slew_emergency_stop"])
def test_slew_stop_limit_is_below_the_static_one_and_confirmed(vehicle, name):
    m = get_maneuver(name, vehicle)
    env = dynamic_envelope(vehicle, [150.0], m, tol=0.01)
    (r,) = env.rows
    assert r.static_status == LIMIT and r.dynamic_status == LIMIT
    # measured at 150 deg: 24.47 m static; 24.25 m (start/stop), 23.61 m (emergency stop)
    assert r.L_crit_dynamic < r.L_crit_static - 0.1
    if name == "slew_emergency_stop":
        assert r.L_crit_dynamic < r.L_crit_static - 0.5
    theta = math.radians(r.theta_deg)
    below = run_maneuver(vehicle, m, theta, ALPHA, r.L_crit_dynamic - 0.1)
    above = run_maneuver(vehicle, m, theta, ALPHA, r.L_crit_dynamic + 0.1)
    assert not below.lifts and below.min_force > 0
    assert above.lifts and above.outrigger == "FL"
    # statically that length holds: it is the slew that lifts the plate
    static = sim.simulate_static(vehicle, [[theta, ALPHA, r.L_crit_dynamic + 0.1, 0.0]])
    assert static.y[0, 3] > 0.0
    # at 150 deg the static limit is least where the slew starts (the path's minimum)
    assert r.L_crit_static_path == pytest.approx(r.L_crit_static, abs=1e-9)


def test_static_limit_along_the_slew_path(vehicle):
    # at 250 deg the static limit falls steeply clockwise: the slew (12 deg) ends where it is
    # 24.49 m, not 29.26 m, and the dynamic limit lies below that path minimum
    env = dynamic_envelope(vehicle, [250.0], get_maneuver("slew_start_stop", vehicle), tol=0.02)
    (r,) = env.rows
    from ladder_fast.liftoff.liftoff import critical_load

    end = critical_load(vehicle, math.radians(262.0), ALPHA, 0.0)
    assert r.L_crit_static_path == pytest.approx(end.L_crit, abs=0.05)
    assert r.L_crit_dynamic < r.L_crit_static_path < r.L_crit_static - 4.0
    assert env.to_json()["per_theta"][0]["L_crit_static_path"] == r.L_crit_static_path


def test_cli_envelope_slew_json(tmp_path, capsys):
    out_json = tmp_path / "env.json"
    args = ["--theta-deg", "150", "--maneuver", "slew_start_stop", "--tol", "0.05"]
    code = cli.main(["envelope", "--vehicle", "alpha", *args, "--json", str(out_json), "--quiet"])
    assert code == 0, capsys.readouterr().err
    d = json.loads(out_json.read_text())
    assert d["maneuver"]["name"] == "slew_start_stop"
    assert d["maneuver"]["slew_rate_deg_s"] == pytest.approx([6.0, 0.0])
    (row,) = d["per_theta"]
    assert row["L_crit_dynamic"] < row["L_crit_static"]


def test_coriolis_while_the_elevation_moves(vehicle):
    # slewing and raising at once (rigid set): the tangential load carries 2 adot thetadot
    lad = vehicle.ladder
    L, payload = 20.0, 50.0
    elev = ([0.0, 3.0], [lad["elevation_rate_max"], 0.0])
    t = np.linspace(0.0, 6.0, 601)
    h = maneuver_history(vehicle, LadderPose(0.5, L, payload), ALPHA, t, elevation=elev,
                         slew=_trapezoid(vehicle, run=2.5), with_modes=False)  # fmt: skip
    s_l = lad["com_at_min"] + lad["com_per_length"] * (L - lad["length_min"])
    m_l, m_c = lad["mass"], lad["cage_mass"] + payload
    al, ad = h.alpha, h.alphadot
    a_l, h_l = lad["pivot_offset"] + s_l * np.cos(al), s_l * np.sin(al)
    a_c, h_c = lad["pivot_offset"] + L * np.cos(al), L * np.sin(al)
    adot_l, adot_c = -s_l * np.sin(al) * ad, -L * np.sin(al) * ad
    w, wd = h.thetadot, h.thetaddot
    ref = -(m_l * h_l * (a_l * wd + 2 * adot_l * w) + m_c * h_c * (a_c * wd + 2 * adot_c * w))
    np.testing.assert_allclose(h.tangential_moment, ref, rtol=1e-12, atol=1e-9)
    coriolis = 2 * (m_l * h_l * adot_l + m_c * h_c * adot_c) * w
    assert np.abs(coriolis).max() > 100.0  # N m: not negligible at full rates
    np.testing.assert_allclose(
        h.centrifugal_moment, w**2 * (m_l * a_l * h_l + m_c * a_c * h_c), rtol=1e-12
    )
