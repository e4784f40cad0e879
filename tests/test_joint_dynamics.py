"""Joint friction and play in the dynamic runs (issue 14 item 4): a slow dynamic sweep follows
the static path with friction, a joint that never slips is a stiffer hinge (in the plain dynamic
run and in both ladder-mode routes of the impulse test), the lift-off search with them is the
event of the static path, and impulse recordings generated with them are diagnosed as such."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
from effects_injector import make_impulse
from ladder_fast.diagnose import diagnose
from ladder_fast.dynamics.ladder_mode import LadderPose, simulate_ladder_mode
from ladder_fast.liftoff.liftoff import critical_load
from ladder_fast.model import sim

FR = 2
SIGMA_SCALE = 35.0  # N: the scales' noise with their 10 kg quantisation


@pytest.fixture(scope="module")
def vehicle(shared_dir: Path) -> sim.Vehicle:
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


def sweep(rate_deg_s: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Times and poses of a 0 -> 360 -> 0 deg sweep at alpha 55 deg, L 29 m, 180 kg, 1 s rows."""
    up = np.arange(0.0, 361.0)
    th = np.concatenate([up, up[-2::-1]])
    n = th.size
    poses = np.column_stack(
        [np.radians(th), np.full(n, np.radians(55.0)), np.full(n, 29.0), np.full(n, 180.0)]
    )
    return np.arange(n) / rate_deg_s, poses


def test_slow_dynamic_sweep_follows_the_static_friction_path(vehicle):
    t, poses = sweep()
    ext = sim.Extensions(friction_torque=np.array([0.0, 0.0, 6000.0, 0.0]))
    t0 = time.perf_counter()
    nominal = sim.simulate_dynamic(vehicle, t, poses)
    wall_nom = time.perf_counter() - t0
    t0 = time.perf_counter()
    run = sim.simulate_dynamic(vehicle, t, poses, ext=ext)
    wall = time.perf_counter() - t0
    static = sim.simulate_static(vehicle, poses, ext=ext)
    static_nom = sim.simulate_static(vehicle, poses)
    events = [e["t"] for e in run.events + nominal.events]
    away = np.array([all(abs(ti - te) > 2.0 for te in events) for ti in t])
    dev = np.abs(run.y[:, :8] - static.y[:, :8])
    half = (len(t) - 1) // 2

    def hysteresis(y):
        return np.abs(y[: half + 1, FR] - y[::-1][: half + 1, FR]).max()

    h_static, h_dyn = hysteresis(static.y), hysteresis(run.y)
    print(
        f"slow sweep with 6000 N m at FR: |dynamic - static| {dev[away].max():.2f} N away from "
        f"the contact events, {dev.max():.2f} N overall; hysteresis of FO_FR static "
        f"{h_static:.1f} N, dynamic {h_dyn:.1f} N (nominal {hysteresis(static_nom.y):.2f} N); "
        f"{run.stats['joint_events']} joint events; steps {run.stats['steps']} vs "
        f"{nominal.stats['steps']}, wall {wall:.3f} s vs {wall_nom:.3f} s"
    )
    assert run.stats["joint_events"] >= 2  # the joint sticks at the reversal and slips again
    assert dev[away].max() <= 0.5 * SIGMA_SCALE
    assert dev.max() <= 2.0 * SIGMA_SCALE
    assert h_static > 300.0
    assert h_dyn == pytest.approx(h_static, rel=0.05)


def _stuck_and_stiff(vehicle):
    """Friction that never lets go, and the nominal model with the stick spring added to kL."""
    kl = float(vehicle.nominal_p[0])
    stuck = sim.Extensions(friction_torque=np.full(4, 1e9))
    stiff = sim.Extensions(hinge_factor=np.full(4, 1.0 + stuck.stick_stiffness / kl))
    return stuck, stiff


def test_stuck_joints_are_a_stiffer_hinge_in_a_dynamic_run(vehicle):
    # The joint is unstressed at q = 0 (slip 0), so a joint that always sticks carries kS dbeta
    # beside kL dbeta: exactly a hinge of kL + kS, start equilibrium included.
    stuck, stiff = _stuck_and_stiff(vehicle)
    t = np.linspace(0.0, 20.0, 201)
    th = np.radians(120.0)
    poses = np.column_stack(
        [np.full(201, th), np.full(201, np.radians(45.0)), 16.0 + 0.3 * t, np.full(201, 270.0)]
    )
    a = sim.simulate_dynamic(vehicle, t, poses, ext=stuck, rtol=1e-8, atol=1e-11)
    b = sim.simulate_dynamic(vehicle, t, poses, ext=stiff, rtol=1e-8, atol=1e-11)
    dev = np.abs(a.y[:, :8] - b.y[:, :8]).max()
    print(f"stuck joints vs hinge kL + kS: max |dFO, dFW| {dev:.2e} N")
    assert a.stats["joint_events"] == 0
    assert [e["kind"] for e in a.events] == [e["kind"] for e in b.events]
    assert dev <= 1e-3 * SIGMA_SCALE


@pytest.mark.parametrize("coupling", ["one-way", "two-way"])
def test_impulse_routes_carry_the_joint_laws(vehicle, coupling):
    stuck, stiff = _stuck_and_stiff(vehicle)
    pose = LadderPose(theta=math.pi / 2, length=24.0, payload=90.0)
    rate = vehicle.ladder["elevation_rate_max"]
    t_cmd, rate_cmd = np.array([0.0, 2.0, 2.5]), np.array([0.0, rate, 0.0])
    t_out = np.linspace(0.0, 8.0, 801)
    kw = dict(coupling=coupling, rtol=1e-10, atol=1e-13, fixed_base_hz=0.9)
    runs = {
        name: simulate_ladder_mode(
            vehicle, pose, t_cmd, rate_cmd, math.pi / 4, t_out, ext=ext, **kw
        )
        for name, ext in [
            ("stuck", stuck),
            ("stiff", stiff),
            ("nominal", None),
            ("friction", sim.Extensions(friction_torque=np.full(4, 3000.0))),
        ]
    }
    dev = np.abs(runs["stuck"].y[:, :8] - runs["stiff"].y[:, :8]).max()
    fric = runs["friction"]
    effect = np.abs(fric.y[:, :8] - runs["nominal"].y[:, :8]).max()
    print(
        f"{coupling}: stuck vs stiff hinge {dev:.2e} N; 3000 N m friction changes the forces by "
        f"up to {effect:.0f} N with {fric.stats['joint_events']} joint events"
    )
    assert runs["stuck"].stats["joint_events"] == 0
    # the same equations up to rounding and the integrator's error; the plate RL bounces here
    # (touch-down / lift-off chatter at 2.8-3.3 s), where the one-way route's event times of
    # the two runs part by ~5e-8 s at rtol 1e-10 (0.02 N; at rtol 1e-8, with the Jacobian kept
    # over steps, 1.3e-6 s and 0.5 N): 1 % of a sigma
    assert dev <= 1e-2 * SIGMA_SCALE
    assert fric.stats["joint_events"] >= 2
    assert effect > SIGMA_SCALE


# Diagnosis of impulse recordings generated with the effect (tests/effects_injector.py: the
# simulator with the sensors' noise), as the static tests' are: the effect, its outrigger, its
# size within 20 %, and a clean recording stays clean.
IMPULSE_CASES = [
    ([{"effect": "joint_friction", "location": "FR", "friction_torque": 3000.0}], 7),
    ([{"effect": "joint_play", "location": "FR", "play": 5e-4}], 11),
    ([], 13),
]


@pytest.mark.parametrize(
    "effects, seed",
    IMPULSE_CASES,
    ids=["+".join(e["effect"] for e in eff) or "clean" for eff, _ in IMPULSE_CASES],
)
def test_impulse_with_joint_effects_is_diagnosed(vehicle, effects, seed):
    rec = make_impulse(vehicle, effects, seed=seed)
    t0 = time.perf_counter()
    d = diagnose(rec, vehicle)
    print(f"{effects}: {time.perf_counter() - t0:.1f} s\n{d.summary()}")
    if not effects:
        assert d.verdict == "clean", d.summary()
        return
    assert d.verdict == "explained", d.summary()
    (truth,) = effects
    (found,) = d.findings
    assert (found.effect, found.location) == (truth["effect"], truth["location"]), d.summary()
    name = "friction_torque" if truth["effect"] == "joint_friction" else "play"
    assert found.params[name] == pytest.approx(truth[name], rel=0.2)


def test_liftoff_search_with_friction_and_play_is_the_event_of_the_static_path(vehicle):
    theta, alpha, payload = math.radians(120.0), math.radians(45.0), 270.0
    ext = sim.Extensions(friction_torque=np.full(4, 6000.0), play=np.array([0, 3e-4, 0, 0]))
    r = critical_load(vehicle, theta, alpha, payload, ext=ext)
    nominal = critical_load(vehicle, theta, alpha, payload)
    lo = vehicle.ladder["length_min"]
    lengths = np.append(np.linspace(lo, r.L_crit - 1e-7, 401), r.L_crit + 1e-7)
    n = len(lengths)
    poses = np.column_stack([np.full(n, theta), np.full(n, alpha), lengths, np.full(n, payload)])
    path = sim.simulate_static(vehicle, poses, ext=ext)
    m = ["RR", "RL", "FR", "FL"].index(r.outrigger)
    print(
        f"lift-off with joints: {r.outrigger} at {r.L_crit:.5f} m, M_crit "
        f"{r.M_crit / 1e3:.2f} kN m (nominal {nominal.outrigger} at {nominal.L_crit:.5f} m)"
    )
    assert r.status == "liftoff"
    assert path.contact[-2, m] and not path.contact[-1, m]
    assert abs(r.L_crit - nominal.L_crit) > 1e-3  # the joints shift the event
