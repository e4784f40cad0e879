"""The native core never panics into Python, validates every time axis, checks every batch row on
its own and stops promptly on Ctrl-C; its exceptions are the classes of ladder_fast.errors."""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from ladder_fast import _core, errors
from ladder_fast.model import sim

PACKAGE_PARENT = Path(sim.__file__).resolve().parents[2]
POSE = [0.3, 0.6, 20.0, 100.0]  # theta, alpha (rad), L (m), payload (kg)
MAX_SAMPLES = 1_000_000
MAX_DURATION = 1e4


@pytest.fixture(scope="module")
def vehicle(shared_dir):
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


def test_core_raises_the_package_classes():
    for name in ("LadderError", "InputError", "VehicleError", "SimulationError"):
        assert getattr(_core, name) is getattr(errors, name)


def test_core_errors_pickle_with_class_and_message(vehicle):
    with pytest.raises(errors.LadderError) as info:
        sim.simulate_dynamic(vehicle, np.array([]), np.zeros((0, 4)))
    err = info.value
    assert type(err) is errors.InputError
    again = pickle.loads(pickle.dumps(err))
    assert type(again) is errors.InputError and str(again) == str(err)
    with pytest.raises(errors.LadderError) as info:
        _core.Vehicle.from_toml_str("name = 1", "x.toml")
    again = pickle.loads(pickle.dumps(info.value))
    assert type(again) is errors.VehicleError and str(again) == str(info.value)


_U_TIPS = [-3e4, 1e9, 1e9]  # N, N m: no equilibrium (the vehicle tips)
_NOT_CONVERGED = (
    "static equilibrium did not converge in 60 Newton iterations for load u = "
    "[-30000.0, 1000000000.0, 1000000000.0]"
)
_T2 = np.array([0.0, 1.0])


def _zero_kl(v):
    p = v.nominal_p.copy()
    p[0] = 0.0
    return p


# (id, call of _core on the vehicle, class, the exact message): the one mapping of the core's
# errors onto ladder_fast.errors (ladder-py error.rs), each variant's text unchanged.
CORE_ERRORS = [
    (
        "input",
        lambda v: _core.simulate_load_table(v, np.array([0, np.nan]), np.zeros((2, 3)), _T2),
        errors.InputError,
        "invalid input: t[1] = NaN is not finite",
    ),
    (
        "input_coupling",
        lambda v: _core.simulate_ladder(v, 0.3, 20.0, 0.0, _T2, _T2 * 0, 0.5, _T2, "sideways"),
        errors.InputError,
        'invalid input: coupling "sideways": expected "none", "one-way" or "two-way"',
    ),
    (
        "argument",
        lambda v: _core.static_path(v, np.array([[-3e4, 0, 0]]), p=_zero_kl(v)),
        errors.InputError,
        "stiffness p[0] (kL) must be finite and > 0, got 0",
    ),
    (
        "bad_joints_in_dynamics",
        lambda v: _core.simulate_dynamic(
            v, _T2, np.zeros((2, 4)), _T2, joints=np.array([-1.0, 0, 0, 0, 1e5, 0, 0, 0, 0])
        ),
        errors.InputError,
        "joints: invalid input: joint effect friction_torque_RR must be >= 0, got -1",
    ),
    (
        "no_equilibrium",
        lambda v: _core.static_path(v, np.array([_U_TIPS])),
        errors.SimulationError,
        "load 0 of the path: " + _NOT_CONVERGED,
    ),
    (
        "no_start_equilibrium",
        lambda v: _core.simulate_load_table(v, _T2, np.array([_U_TIPS] * 2), _T2),
        errors.SimulationError,
        "static equilibrium: " + _NOT_CONVERGED,
    ),
    (
        "no_linearisation_point",
        lambda v: _core.linearise(v, np.array(_U_TIPS)),
        errors.SimulationError,
        "static equilibrium: " + _NOT_CONVERGED,
    ),
]


@pytest.mark.parametrize(
    "call, cls, message", [c[1:] for c in CORE_ERRORS], ids=[c[0] for c in CORE_ERRORS]
)
def test_core_errors_map_onto_the_hierarchy(vehicle, call, cls, message):
    with pytest.raises(errors.LadderError) as info:
        call(vehicle.core)
    assert type(info.value) is cls
    assert str(info.value) == message
    # Bad input is never a SimulationError and a failure never an InputError.
    other = errors.SimulationError if cls is errors.InputError else errors.InputError
    assert not isinstance(info.value, other)


def _t(n=5, end=4.0):
    return np.linspace(0.0, end, n)


# (id, t, message words): each must be a clean InputError naming `t` (was: PanicException for
# an empty or NaN t, a decreasing t accepted, 1e300 run for minutes, 1e7 samples killed).
BAD_T = [
    ("empty", np.array([]), ["t must have at least 2 samples, got 0"]),
    ("one_sample", np.array([0.0]), ["at least 2 samples, got 1"]),
    ("nan", np.array([0.0, np.nan, 2.0]), ["t[1] = NaN is not finite"]),
    ("inf", np.array([0.0, 1.0, np.inf]), ["t[2] = inf is not finite"]),
    ("decreasing", np.array([0.0, 2.0, 1.0]), ["strictly increasing", "t[2] = 1 after t[1] = 2"]),
    ("repeated", np.array([0.0, 1.0, 1.0]), ["strictly increasing"]),
    ("last_1e300", np.array([0.0, 1.0, 1e300]), ["spans 1e300 s", f"limit of {MAX_DURATION:g} s"]),
    (
        "too_long",
        np.array([0.0, MAX_DURATION + 1.0]),
        ["spans 10001 s", f"limit of {MAX_DURATION:g} s"],
    ),
    (
        "too_many",
        np.arange(MAX_SAMPLES + 1) * 1e-3,
        [f"t has {MAX_SAMPLES + 1} samples", f"limit of {MAX_SAMPLES}"],
    ),
]


@pytest.mark.parametrize("kind", ["poses", "load"])
@pytest.mark.parametrize("t, words", [c[1:] for c in BAD_T], ids=[c[0] for c in BAD_T])
def test_simulate_dynamic_time_axis(vehicle, kind, t, words):
    n = len(t)
    poses = np.tile(POSE, (n, 1))
    load = np.tile([-3.0e4, 1.0e5, 2.0e5], (n, 1)) if kind == "load" else None
    t_out = t[:1] if n and np.isfinite(t[0]) else np.zeros(1)
    with pytest.raises(errors.InputError) as info:
        sim.simulate_dynamic(vehicle, t, poses, t_out=t_out, load=load)
    for w in words:
        assert w in str(info.value), str(info.value)


@pytest.mark.parametrize("t, words", [c[1:] for c in BAD_T[:7]], ids=[c[0] for c in BAD_T[:7]])
def test_load_table_time_axis(vehicle, t, words):
    load = np.tile([-3.0e4, 1.0e5, 2.0e5], (len(t), 1))
    with pytest.raises(errors.InputError) as info:
        _core.simulate_load_table(vehicle.core, t, load, np.zeros(1))
    for w in words:
        assert w in str(info.value), str(info.value)


BAD_T_OUT = [
    ("empty", np.array([]), ["t_out must have at least 1 sample, got 0"]),
    ("nan", np.array([0.0, np.nan]), ["t_out[1] = NaN is not finite"]),
    ("unsorted", np.array([0.0, 2.0, 1.0]), ["t_out must be sorted"]),
    ("before_start", np.array([-1.0, 0.5]), ["before the start"]),
    ("far_end", np.array([0.0, 1e300]), ["t_out spans 1e300 s"]),
]


@pytest.mark.parametrize("t_out, words", [c[1:] for c in BAD_T_OUT], ids=[c[0] for c in BAD_T_OUT])
def test_output_times_of_every_simulation(vehicle, t_out, words):
    t = _t()
    poses = np.tile(POSE, (len(t), 1))
    load = np.tile([-3.0e4, 1.0e5, 2.0e5], (len(t), 1))
    u0 = sim.pose_loads(vehicle, poses[:1])[0]
    lin = _core.linearise(vehicle.core, u0)
    x0 = np.concatenate([lin.q, np.zeros(13)])
    calls = {
        "dynamic": lambda: sim.simulate_dynamic(vehicle, t, poses, t_out=t_out),
        "load_table": lambda: _core.simulate_load_table(vehicle.core, t, load, t_out),
        "free": lambda: _core.simulate_free(vehicle.core, x0, u0, t_out),
        "ladder": lambda: _core.simulate_ladder(
            vehicle.core, 0.3, 20.0, 0.0, np.zeros(1), np.zeros(1), 0.5, t_out, t0=0.0
        ),
    }
    for name, call in calls.items():
        if name == "free" and words[0] == "before the start":
            continue  # the free response starts at t_out[0]
        with pytest.raises(errors.InputError) as info:
            call()
        for w in words:
            assert w in str(info.value), (name, str(info.value))


def test_ladder_command_and_history_times(vehicle):
    args = (vehicle.core, 0.3, 20.0, 0.0)
    with pytest.raises(errors.InputError, match=r"t_cmd must be strictly increasing"):
        _core.ladder_history(*args, np.array([0.0, 0.0]), np.zeros(2), 0.5, _t())
    with pytest.raises(errors.InputError, match=r"t_cmd\[1\] = NaN is not finite"):
        _core.ladder_history(*args, np.array([0.0, np.nan]), np.zeros(2), 0.5, _t())
    with pytest.raises(errors.InputError, match=r"t spans 1e300 s"):
        _core.ladder_history(*args, np.zeros(1), np.zeros(1), 0.5, np.array([0.0, 1e300]))
    with pytest.raises(errors.InputError, match=r"t must be sorted"):
        _core.ladder_history(*args, np.zeros(1), np.zeros(1), 0.5, np.array([0.0, 2.0, 1.0]))


def test_good_time_axes_still_run(vehicle):
    t = _t(21, 2.0)
    res = sim.simulate_dynamic(vehicle, t, np.tile(POSE, (len(t), 1)))
    static = sim.simulate_static(vehicle, np.tile(POSE, (1, 1)))
    # Held pose from its equilibrium: the run stays at the static outputs.
    np.testing.assert_allclose(res.y[-1, :8], static.y[0, :8], rtol=0, atol=5.0)


# (id, row change, message words): each row fails alone, the others are computed.
BAD_ROWS = [
    ("kL_zero", {0: 0.0}, ["p[0] (kL)", "> 0, got 0"]),
    ("kG_zero", {1: 0.0}, ["p[1] (kG)", "> 0, got 0"]),
    ("kL_negative", {0: -2.0e7}, ["p[0] (kL)", "got -20000000"]),
    ("kT2_nan", {3: np.nan}, ["p[3] (kT2)", "got NaN"]),
    ("kWF_inf", {9: np.inf}, ["p[9] (kWF)", "got inf"]),
    ("kB3_negative", {7: -1.0}, ["p[7] (kB3)", "got -1"]),
]


def test_static_batch_rows_fail_alone(vehicle):
    poses = np.array([POSE, [1.2, 0.8, 28.0, 180.0]])
    p_sets = np.tile(vehicle.nominal_p, (len(BAD_ROWS) + 2, 1))
    for i, (_, change, _) in enumerate(BAD_ROWS, start=1):
        for k, v in change.items():
            p_sets[i, k] = v
    p_sets[-1] *= 1.1
    y, ok, msgs = sim.static_outputs_batch(vehicle, poses, p_sets)
    assert ok.tolist() == [True] + [False] * len(BAD_ROWS) + [True]
    for i, (_, _, words) in enumerate(BAD_ROWS, start=1):
        assert np.isnan(y[i]).all()
        for w in words:
            assert w in msgs[i], msgs[i]
    assert msgs[0] == msgs[-1] == ""
    for i in (0, len(p_sets) - 1):
        one = sim.simulate_static(vehicle, poses, p=p_sets[i])
        np.testing.assert_array_equal(y[i], one.y)
    # The single call refuses the same rows.
    for i in range(1, len(BAD_ROWS) + 1):
        with pytest.raises(errors.InputError):
            sim.simulate_static(vehicle, poses, p=p_sets[i])


def test_static_batch_bad_extension_and_joint_rows(vehicle):
    poses = np.array([POSE])
    p_sets = np.tile(vehicle.nominal_p, (3, 1))
    e_sets = np.tile(sim.Extensions().vector(), (3, 1))
    e_sets[1, 2] = np.nan
    j_sets = np.tile(sim.Extensions().joint_vector(), (3, 1))
    j_sets[2, 0] = -5.0
    y, ok, msgs = sim.static_outputs_batch(vehicle, poses, p_sets, e_sets, j_sets=j_sets)
    assert ok.tolist() == [True, False, False]
    assert "e[2] must be finite" in msgs[1]
    assert "friction_torque_RR" in msgs[2] and ">= 0" in msgs[2]


def test_liftoff_batch_rows_fail_alone(vehicle):
    poses = np.array([[0.5, 0.7, 0.0], [0.5, np.nan, 0.0], [0.5, 0.7, 0.0], [2.0, 0.7, 100.0]])
    p_sets = np.tile(vehicle.nominal_p, (4, 1))
    p_sets[2, 8] = -1.0
    batch = _core.critical_load_batch(vehicle.core, poses, p_sets)
    status, length, failed = batch.status, batch.L_crit, dict(batch.failures)
    assert sorted(failed) == [1, 2]
    assert status[1] == status[2] == 3
    assert "not finite" in failed[1]
    assert "p[8] (kWR)" in failed[2] and "> 0" in failed[2]
    for i in (0, 3):
        one = _core.critical_load(vehicle.core, *poses[i], p=p_sets[i])
        assert status[i] == _core.LIFTOFF_STATUS.index(one.status)
        assert (length[i] == one.L_crit) or (np.isnan(length[i]) and np.isnan(one.L_crit))


# Long calls for the Ctrl-C test: each runs for minutes unless interrupted.
_LONG_CALLS = {
    "dynamic": """
t = np.linspace(0.0, 5000.0, 5001)
poses = np.tile([0.0, 0.6, 20.0, 100.0], (len(t), 1))
poses[:, 0] = np.linspace(0.0, 6.0, len(t))  # radians (the pose check refuses degrees)
call = lambda: sim.simulate_dynamic(v, t, poses, h_max=1e-3)
""",
    "static_batch": """
poses = np.tile([0.0, 0.6, 20.0, 100.0], (400, 1))
poses[:, 0] = np.linspace(0.0, 6.0, 400)
p_sets = np.tile(v.nominal_p, (20000, 1))
call = lambda: sim.static_outputs_batch(v, poses, p_sets)
""",
    "liftoff_batch": """
poses = np.tile([0.5, 0.7, 0.0], (300000, 1))
call = lambda: _core.critical_load_batch(v.core, poses)
""",
}

_INTERRUPT_DEMO = """
import signal, sys, time
# Ctrl-C live as at a terminal: a job started in the background of a non-interactive shell
# inherits SIGINT ignored, and Python then leaves it ignored
signal.signal(signal.SIGINT, signal.default_int_handler)
import numpy as np
from ladder_fast import _core
from ladder_fast.model import sim
v = sim.load_vehicle(VEHICLE)
CALL
print("start", flush=True)
t0 = time.monotonic()
try:
    call()
except KeyboardInterrupt:
    print("interrupted", time.monotonic() - t0, flush=True)
    # The stop request is withdrawn: the next call runs normally.
    y = sim.simulate_static(v, np.array([[0.3, 0.6, 20.0, 100.0]])).y
    print("next call ok", bool(np.isfinite(y).all()), flush=True)
    sys.exit(3)
print("finished", flush=True)
"""


@pytest.mark.skipif(sys.platform == "win32", reason="needs SIGINT")
@pytest.mark.parametrize("kind", list(_LONG_CALLS))
def test_ctrl_c_stops_a_long_core_call(shared_dir, tmp_path, kind):
    code = _INTERRUPT_DEMO.replace("CALL", _LONG_CALLS[kind]).replace(
        "VEHICLE", repr(str(shared_dir / "vehicles" / "alpha.toml"))
    )
    env = dict(os.environ, PYTHONPATH=str(PACKAGE_PARENT))
    proc = subprocess.Popen(
        [sys.executable, "-c", code],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        cwd=tmp_path,
        text=True,
    )
    try:
        assert proc.stdout.readline().strip() == "start"
        time.sleep(1.0)  # well inside the call
        assert proc.poll() is None, "the call ended before the interrupt"
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
        reaction = time.monotonic() - sent
    finally:
        proc.kill()
    assert proc.returncode == 3, (out, err)
    assert "interrupted" in out and "next call ok True" in out, (out, err)
    print(f"{kind}: {reaction:.3f} s from SIGINT to exit")  # shown with pytest -s
    assert reaction < 2.0, f"{kind}: {reaction:.2f} s from SIGINT to exit"


_FORK_DEMO = """
import os, sys
import numpy as np
from ladder_fast.model import sim
v = sim.load_vehicle(VEHICLE)
pose = np.array([[0.3, 0.6, 20.0, 100.0]])
parent = sim.simulate_static(v, pose).y
pid = os.fork()
if pid == 0:
    # the child inherits the parent's core threads as memory only: it needs threads of its own
    child = sim.simulate_static(v, pose).y
    os._exit(0 if np.array_equal(child, parent) else 4)
_, status = os.waitpid(pid, 0)
print("child exit", os.waitstatus_to_exitcode(status), flush=True)
"""


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_forked_child_can_call_the_core(shared_dir, tmp_path):
    """A process forked after a core call (multiprocessing's default on Linux) gets core
    threads of its own and the same result, instead of waiting for threads it does not have."""
    code = _FORK_DEMO.replace("VEHICLE", repr(str(shared_dir / "vehicles" / "alpha.toml")))
    env = dict(os.environ, PYTHONPATH=str(PACKAGE_PARENT))
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    assert "child exit 0" in proc.stdout, (proc.stdout, proc.stderr)
