"""Units of the Python API: radians for pose angles (degrees refused by the recording reader's
rule), poses outside the vehicle's ranges refused with the range named, on every path."""

from __future__ import annotations

import inspect
import math

import ladder_fast as lf
import ladder_fast.cli as cli
import numpy as np
import pytest
from ladder_fast.dynamics import modes
from ladder_fast.io import recording
from ladder_fast.model import sim


@pytest.fixture(scope="module")
def vehicle():
    return lf.load_vehicle(lf.bundled_vehicle("alpha"))


def _t(n: int) -> np.ndarray:
    return np.arange(n, dtype=np.float64) * 0.5


# Every path of the package that takes poses (n, >= 4): theta, alpha (rad), L (m), payload (kg).
PATHS = {
    "static": lambda v, poses: lf.simulate_static(v, poses),
    "dynamic": lambda v, poses: lf.simulate_dynamic(v, _t(len(poses)), poses),
    "sensitivity": lambda v, poses: lf.static_sensitivity(v, poses),
    "batch": lambda v, poses: lf.static_outputs_batch(v, poses, v.nominal_p[None, :]),
    "loads": lambda v, poses: lf.pose_loads(v, poses),
    "modes": lambda v, poses: lf.modal_analysis(v, poses[0]),
    "linearise": lambda v, poses: lf.linearise(v, poses[0]),
}

# (pose in the API's units, what the message must say); alpha's range is -15..75 deg, L's
# 12..32 m in alpha.toml.
BAD_POSES = {
    "degrees": ([90.0, 45.0, 28.0, 180.0], ["look like degrees", "np.radians"]),
    "theta_degrees": ([180.0, 0.5, 28.0, 0.0], ["theta = 180", "look like degrees"]),
    "alpha_degrees": ([1.0, 45.0, 28.0, 0.0], ["alpha = 45", "look like degrees"]),
    "length_long": (
        [math.pi / 2, math.pi / 4, 99.0, 180.0],
        [
            "L = 99 m outside the vehicle's range 12-32 m",
            "alpha.toml [ladder] length_min/length_max",
        ],
    ),
    "length_short": ([0.0, 0.5, 11.0, 0.0], ["L = 11 m", "12-32 m"]),
    "alpha_high": (
        [0.0, math.radians(80.0), 20.0, 0.0],
        ["alpha = 80 deg", "-15 to 75 deg", "elevation_min_deg/elevation_max_deg"],
    ),
    "alpha_low": ([0.0, math.radians(-20.0), 20.0, 0.0], ["alpha = -20 deg", "-15 to 75 deg"]),
    "payload_negative": ([0.0, 0.5, 20.0, -10.0], ["payload = -10 kg must be >= 0"]),
    "not_finite": ([0.0, float("nan"), 20.0, 0.0], ["not finite"]),
}


@pytest.mark.parametrize("path", list(PATHS))
@pytest.mark.parametrize("case", list(BAD_POSES))
def test_bad_pose_refused_on_every_path(vehicle, path, case):
    pose, phrases = BAD_POSES[case]
    poses = np.array([pose, pose])
    with pytest.raises(lf.PoseError) as info:
        PATHS[path](vehicle, poses)
    msg = str(info.value)
    for phrase in phrases:
        assert phrase in msg, msg
    assert isinstance(info.value, lf.InputError) and isinstance(info.value, ValueError)


def test_the_issue_example_names_the_fix(vehicle):
    with pytest.raises(lf.InputError, match=r"look like degrees.*np\.radians"):
        lf.simulate_static(vehicle, [[90, 45, 28, 180]])
    y = lf.simulate_static(vehicle, np.radians([[90, 45, 0, 0]]) + [0, 0, 28, 180]).y
    assert np.all(np.isfinite(y)) and y.shape == (1, 16)


def test_row_named_in_a_path(vehicle):
    poses = np.tile([0.0, 0.5, 20.0, 0.0], (5, 1))
    poses[3, 2] = 40.0
    with pytest.raises(lf.PoseError, match=r"^poses\[3\]: L = 40 m"):
        lf.simulate_static(vehicle, poses)


def test_the_degree_rule_is_the_recording_readers(vehicle):
    """Just inside the reader's limits passes the degree test (then the range decides), just
    beyond is refused as degrees, as the reader refuses it."""
    ok = np.array([[recording.THETA_LIMIT - 1e-6, 0.5, 20.0, 0.0]])
    assert lf.check_poses(vehicle, ok).shape == (1, 4)
    with pytest.raises(lf.PoseError, match="look like degrees"):
        lf.check_poses(vehicle, [[recording.THETA_LIMIT + 1e-6, 0.5, 20.0, 0.0]])
    with pytest.raises(lf.PoseError, match="look like degrees"):
        lf.check_poses(vehicle, [[0.0, -(recording.ALPHA_LIMIT + 1e-6), 20.0, 0.0]])


def test_range_ends_pass_as_a_recording_logs_them(vehicle):
    """Poses at the ends of the ranges, rounded as a recording logs them (alpha to 1e-6 rad,
    L to 1e-4 m), are accepted and give forces that sum to the weight's order."""
    lad = vehicle.ladder
    a_hi = round(lad["elevation_max"], 6) + 5e-7
    a_lo = round(lad["elevation_min"], 6) - 5e-7
    poses = np.array(
        [
            [0.0, a_hi, lad["length_max"] + 5e-5, 0.0],
            [math.pi, a_lo, lad["length_min"] - 5e-5, 0.0],
            [-2.1, a_hi, lad["length_min"], 270.0],
        ]
    )
    for path in ("static", "dynamic", "sensitivity", "batch", "loads"):
        PATHS[path](vehicle, poses)
    y = lf.simulate_static(vehicle, poses).y
    assert np.all(np.isfinite(y))
    assert np.all(y[:, :8].sum(axis=1) > 1e5)  # the whole vehicle stands on plates and tyres


def test_every_bundled_recording_passes_the_pose_check(vehicle, shared_recording_path):
    rec = lf.read_recording(shared_recording_path)
    checked = lf.check_poses(vehicle, rec.pose)
    np.testing.assert_array_equal(checked, rec.pose[:, :4])


def test_modes_uses_the_one_pose_check(vehicle):
    assert modes.PoseError is sim.PoseError is lf.PoseError
    with pytest.raises(lf.PoseError, match="length_min/length_max"):
        modes.check_pose(vehicle, (0.0, 0.5, 40.0, 0.0))
    modes.check_pose(vehicle, modes.default_pose(vehicle))


def test_cli_pose_outside_the_range_exits_2(tmp_path, capsys):
    out = tmp_path / "pose.csv"
    code = cli.main(["simulate", "--vehicle", "alpha", "--pose", "90,45,99,180", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert "L = 99 m outside the vehicle's range 12-32 m" in err and "length_max" in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()
    # the same pose inside the range runs: the CLI's degrees reach the API as radians
    args = ["simulate", "--vehicle", "alpha", "--pose", "90,45,28,180", "--out", str(out)]
    assert cli.main(args) == 0
    assert out.is_file()


UNIT_WORDS = ("rad", "(m)", "(kg)")


@pytest.mark.parametrize(
    "name",
    [
        "simulate_static",
        "simulate_dynamic",
        "static_sensitivity",
        "static_outputs_batch",
        "pose_loads",
        "check_poses",
        "poses_from_recording",
        "linearise",
        "modal_analysis",
    ],
)
def test_pose_taking_docstrings_state_the_units(name):
    doc = inspect.getdoc(getattr(lf, name)) or ""
    for word in UNIT_WORDS:
        assert word in doc, (name, word)


@pytest.mark.parametrize("case", ["degrees", "alpha_degrees", "alpha_high", "payload_negative"])
def test_liftoff_and_ladder_mode_use_the_one_pose_check(vehicle, case):
    from ladder_fast.dynamics.ladder_mode import LadderPose, simulate_ladder_mode

    (theta, alpha, length, payload), phrases = BAD_POSES[case]
    calls = {
        "critical_load": lambda: lf.critical_load(vehicle, theta, alpha, payload),
        "ladder_mode": lambda: simulate_ladder_mode(
            vehicle,
            LadderPose(theta, 24.0, payload),
            np.array([0.0, 1.0]),
            np.array([0.0, 0.0]),
            alpha,
            np.linspace(0.0, 1.0, 11),
        ),
    }
    for where, call in calls.items():
        with pytest.raises(lf.PoseError) as info:
            call()
        msg = str(info.value)
        assert msg.startswith(where.replace("_", " ") if where == "ladder_mode" else where), msg
        for phrase in phrases:
            assert phrase in msg, msg
