"""The native module's result classes: every binding returns a frozen class with the documented
fields (dtype and shape), and a run through them gives the numbers it gave as tuples and dicts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ladder_fast import _core
from ladder_fast.io.recording import read_recording
from ladder_fast.model import sim
from ladder_fast.names import CORNERS

F, B, I8 = np.float64, np.bool_, np.int8
POSE = np.array([[0.3, 0.6, 20.0, 90.0], [0.5, 0.7, 25.0, 90.0], [0.7, 0.8, 28.0, 90.0]])
T = np.linspace(0.0, 1.0, 11)
CMD_T, CMD_RATE = np.array([0.0, 0.2]), np.array([0.0, 0.05])
SLEW = (np.array([0.0, 0.3]), np.array([0.0, 0.1]), np.array([0.05, 0.05]))
NE, NJ = _core.NE, _core.NJ
#: Joint friction 50 N m at every outrigger, stick stiffness 1e7 N m/rad, no play.
JOINTS = np.array([50.0] * 4 + [1.0e7] + [0.0] * 4)

#: The events (t (s), outrigger, liftoff) and counters of simulate_dynamic on
#: alpha_sweep_clean (first pinned when the binding returned tuples and a dict, main at 99146c5;
#: re-pinned when the chassis runs began to keep Jacobians over steps and the step start's mass
#: matrix over the stages, session 8, and when they kept it over 12 steps and 1 s and the
#: stages the velocity terms of the step start too, session 9).
SWEEP_EVENTS = [
    (17.766369833154947, 0, False),
    (17.77019850584098, 0, True),
    (17.775593312667663, 0, False),
    (50.15997314705013, 1, False),
    (50.16378504516407, 1, True),
    (50.16899587851203, 1, False),
    (59.51606719859154, 3, True),
    (87.94388523630451, 3, False),
    (87.94770736830458, 3, True),
    (87.95298162737897, 3, False),
    (92.10704812042573, 2, True),
    (119.24323401186959, 2, False),
    (119.24705430289296, 2, True),
    (119.25231452991191, 2, False),
    (129.12316363441553, 0, True),
    (161.65124499520763, 1, True),
    (198.354042234761, 1, False),
    (198.35787171532843, 1, True),
    (198.36327102196805, 1, False),
    (230.8800839592304, 0, False),
    (230.8838958347014, 0, True),
    (230.88910687368806, 0, False),
    (240.75700175142055, 2, True),
    (267.89546620177265, 2, False),
    (267.89928857125415, 2, True),
    (267.9045624608356, 2, False),
    (272.05862393625887, 3, True),
    (300.48427638327377, 3, False),
    (300.48809654573733, 3, True),
    (300.4933563280955, 3, False),
    (309.84319420197886, 1, True),
    (342.2389460986372, 0, True),
]
SWEEP_STATS = {
    "steps": 3423,
    "rejected": 0,
    "rhs_evals": 28631,
    "jac_evals": 440,
    "lu_decomps": 3565,
    "events": 32,
    "event_steps": 142,
    "joint_events": 0,
}


@pytest.fixture(scope="module")
def vehicle(shared_dir):
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


def _loads(vehicle):
    return np.ascontiguousarray(sim.pose_loads(vehicle, POSE))


def _x0(vehicle):
    lin = _core.linearise(vehicle.core, _loads(vehicle)[0])
    return np.concatenate([lin.q, np.zeros(13)])


# (name, call(vehicle) -> result, class, {field: (dtype, shape) | type}); in shapes n is the
# number of loads or times and -1 any length.
n, m = len(POSE), len(T)
CASES = [
    (
        "static_path",
        lambda v: _core.static_path(v.core, _loads(v)),
        "StaticPath",
        {
            "q": (F, (n, 13)),
            "y": (F, (n, 16)),
            "contact": (B, (n, 4)),
            "slip": (F, (n, 4)),
            "friction_torque": (F, (n, 4)),
        },
    ),
    (
        "static_path_joints",
        lambda v: _core.static_path_joints(v.core, _loads(v), joints=JOINTS),
        "StaticPath",
        {"q": (F, (n, 13)), "slip": (F, (n, 4)), "friction_torque": (F, (n, 4))},
    ),
    (
        "static_path_batch_y",
        lambda v: _core.static_path_batch_y(v.core, _loads(v), np.tile(v.nominal_p, (2, 1))),
        "StaticPathBatch",
        {"y": (F, (2, n, 16)), "ok": (B, (2,)), "messages": list},
    ),
    (
        "static_path_sensitivity",
        lambda v: _core.static_path_sensitivity(v.core, _loads(v)),
        "PathSensitivity",
        {
            "y": (F, (n, 16)),
            "dy_dp": (F, (n, 16, 10)),
            "dy_de": (F, (n, 16, NE)),
            "contact": (B, (n, 4)),
            "dy_dj": type(None),
        },
    ),
    (
        "static_path_joint_sensitivity",
        lambda v: _core.static_path_joint_sensitivity(v.core, _loads(v), joints=JOINTS),
        "PathSensitivity",
        {"dy_dp": (F, (n, 16, 10)), "dy_dj": (F, (n, 16, NJ)), "contact": (B, (n, 4))},
    ),
    (
        "evaluate_state",
        lambda v: _core.evaluate_state(v.core, _x0(v), _loads(v)[0], [True] * 4),
        "StateEvaluation",
        {
            "M": (F, (13, 13)),
            "xdot": (F, (26,)),
            "y": (F, (16,)),
            "dy_dp": (F, (16, 10)),
            "dxdot_dp": (F, (26, 10)),
            "T": float,
            "V": float,
        },
    ),
    (
        "simulate_dynamic",
        lambda v: _core.simulate_dynamic(v.core, T, np.tile(POSE[0], (m, 1)), T),
        "ChassisRun",
        {
            "x": (F, (m, 26)),
            "y": (F, (m, 16)),
            "contact": (B, (m, 4)),
            "events": list,
            "stats": _core.IntegratorStats,
            "u": type(None),
        },
    ),
    (
        "simulate_load_table",
        lambda v: _core.simulate_load_table(v.core, T, np.tile(_loads(v)[0], (m, 1)), T),
        "ChassisRun",
        {"x": (F, (m, 26)), "contact": (B, (m, 4)), "u": type(None)},
    ),
    (
        "simulate_free",
        lambda v: _core.simulate_free(v.core, _x0(v), _loads(v)[0], T),
        "ChassisRun",
        {"x": (F, (m, 26)), "y": (F, (m, 16))},
    ),
    (
        "simulate_ladder",
        lambda v: _core.simulate_ladder(v.core, 0.3, 20.0, 90.0, CMD_T, CMD_RATE, 0.6, T),
        "ChassisRun",
        {"x": (F, (m, _core.NX_LADDER)), "y": (F, (m, 16)), "u": (F, (m, 3))},
    ),
    (
        "ladder_history",
        lambda v: _core.ladder_history(v.core, 0.3, 20.0, 90.0, CMD_T, CMD_RATE, 0.6, T),
        "LadderHistory",
        {
            **{k: (F, (m,)) for k in ("alpha", "alphadot", "alphaddot", "eta", "etadot")},
            "a_perp": (F, (m,)),
            "strain": (F, (m,)),
            "u": (F, (m, 3)),
            "freq_hz": float,
            "changes": list,
        },
    ),
    (
        "linearise",
        lambda v: _core.linearise(v.core, _loads(v)[0]),
        "Linearisation",
        {
            "q": (F, (13,)),
            "contact": list,
            "y": (F, (16,)),
            **{k: (F, (13, 13)) for k in ("M", "K", "D")},
            "dr_du": (F, (13, 3)),
            "dy_dq": (F, (16, 13)),
            "dy_dqd": (F, (16, 13)),
        },
    ),
    (
        "linearise_ladder",
        lambda v: _core.linearise_ladder(v.core, 0.3, 20.0, 90.0, 0.6),
        "LadderLinearisation",
        {
            "chassis": _core.Linearisation,
            "A": (F, (30, 30)),
            "B": (F, (30,)),
            "C": (F, (17, 30)),
            "freq_hz": float,
        },
    ),
    (
        "maneuver_history",
        lambda v: _core.maneuver_history(v.core, 0.3, 20.0, 90.0, CMD_T, CMD_RATE, *SLEW, 0.6, T),
        "ManeuverHistory",
        {
            **{
                k: (F, (m,))
                for k in (
                    "alpha",
                    "alphadot",
                    "alphaddot",
                    "eta",
                    "etadot",
                    "theta",
                    "thetadot",
                    "thetaddot",
                    "xi",
                    "xidot",
                    "xiddot",
                    "tangential_moment",
                    "mode_moment",
                    "centrifugal_moment",
                )
            },
            "u": (F, (m, 3)),
            "kinks": list,
            "horizontal_freq_hz": float,
        },
    ),
    (
        "simulate_maneuver",
        lambda v: _core.simulate_maneuver(v.core, 0.3, 20.0, 90.0, CMD_T, CMD_RATE, *SLEW, 0.6, T),
        "ManeuverRun",
        {"run": _core.ChassisRun, "history": _core.ManeuverHistory, "table_rows": int},
    ),
    (
        "critical_load",
        lambda v: _core.critical_load(v.core, 0.0, 0.6, 180.0),
        "CriticalLoad",
        {
            "status": str,
            "outrigger": int,
            "L_crit": float,
            "M_crit": float,
            "q": (F, (13,)),
            "steps": int,
            "newton_iterations": int,
            "message": type(None),
        },
    ),
    (
        "critical_load_batch",
        lambda v: _core.critical_load_batch(v.core, np.array([[0.0, 0.6, 180.0], [np.nan, 0, 0]])),
        "CriticalLoadBatch",
        {
            "status": (I8, (2,)),
            "outrigger": (I8, (2,)),
            "L_crit": (F, (2,)),
            "M_crit": (F, (2,)),
            "failures": list,
        },
    ),
    (
        "liftoff_bisection",
        lambda v: _core.liftoff_bisection(v.core, 0.0, 0.6, 180.0),
        "BisectedLiftoff",
        {"L_crit": float, "outrigger": int},
    ),
]


@pytest.mark.parametrize("call, cls, fields", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_result_class_fields_and_frozen(vehicle, call, cls, fields):
    r = call(vehicle)
    assert type(r) is getattr(_core, cls)
    assert type(r).__module__ == "ladder_fast._core"
    for name, want in fields.items():
        value = getattr(r, name)
        if isinstance(want, tuple):
            dtype, shape = want
            assert isinstance(value, np.ndarray), name
            assert value.dtype == dtype and value.shape == shape, (name, value.dtype, value.shape)
        else:
            assert type(value) is want, (name, type(value))
        with pytest.raises(AttributeError):
            setattr(r, name, value)
    # a repr names the class and never prints the arrays
    text = repr(r)
    assert text.startswith(cls + "(") and len(text) < 200, text


def test_shared_records(vehicle):
    """Events are ContactEvent, counters IntegratorStats, with the documented fields."""
    t = np.linspace(0.0, 2.0, 21)
    run = _core.simulate_load_table(vehicle.core, t, np.tile(_loads(vehicle)[0], (21, 1)), t)
    assert all(type(e) is _core.ContactEvent for e in run.events)
    s = run.stats
    assert [type(getattr(s, k)) for k in sim.STATS_FIELDS] == [int] * len(sim.STATS_FIELDS)
    assert s.steps > 0 and s.events == len(run.events)
    with pytest.raises(AttributeError):
        s.steps = 0  # type: ignore[misc]


def test_simulate_dynamic_round_trip(shared_dir, vehicle):
    """simulate_dynamic on alpha_sweep_clean gives the 32 events and the counters it gave
    through tuples and dicts, and the Python result carries them unchanged."""
    rec = read_recording(shared_dir / "recordings" / "alpha_sweep_clean.csv.gz")
    t = np.ascontiguousarray(rec.t)
    run = _core.simulate_dynamic(vehicle.core, t, np.ascontiguousarray(rec.pose[:, :4]), t)
    assert run.x.shape == (len(t), 26) and run.y.shape == (len(t), 16)
    got = [(e.t, e.outrigger, e.liftoff) for e in run.events]
    assert [g[1:] for g in got] == [w[1:] for w in SWEEP_EVENTS]
    for (tg, _, _), (tw, _, _) in zip(got, SWEEP_EVENTS, strict=True):
        assert math.isclose(tg, tw, rel_tol=0.0, abs_tol=1e-9), (tg, tw)
    assert {k: getattr(run.stats, k) for k in SWEEP_STATS} == SWEEP_STATS
    assert repr(run) == "ChassisRun(x (3601, 26), 32 events, 3423 steps)"
    res = sim.simulate_dynamic(vehicle, rec.t, rec.pose)
    assert res.stats == SWEEP_STATS
    assert res.events == [
        {"t": te, "outrigger": CORNERS[k], "kind": "liftoff" if lift else "touchdown"}
        for te, k, lift in got
    ]
    assert np.array_equal(res.x, run.x) and np.array_equal(res.contact, run.contact)


def test_static_paths_take_poses_and_compute_their_loads_in_the_core(vehicle):
    """The static bindings take the poses themselves (the core computes their loads: no round
    trip of the loads through Python) and give exactly the path of those loads; any other
    column count is an InputError naming both shapes."""
    loads = _core.pose_loads(vehicle.core, POSE)
    for name, call in (
        ("static_path", lambda a: _core.static_path(vehicle.core, a).y),
        (
            "static_path_joints",
            lambda a: _core.static_path_joints(vehicle.core, a, joints=JOINTS).y,
        ),
        ("static_path_sensitivity", lambda a: _core.static_path_sensitivity(vehicle.core, a).dy_dp),
        (
            "static_path_batch_y",
            lambda a: (
                _core.static_path_batch_y(vehicle.core, a, np.tile(vehicle.nominal_p, (2, 1))).y
            ),
        ),
    ):
        assert np.array_equal(call(POSE), call(loads)), name
        with pytest.raises(_core.InputError, match=r"shape \(n, 3\) or poses \(n, 4\)"):
            call(np.zeros((2, 5)))
