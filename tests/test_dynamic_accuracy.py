"""The dynamic simulation at its default tolerances against a tight run (rtol 1e-9, atol 1e-12):
the same contact events in the same order, every output within 0.15 sensor sigma, on the
bundled sweep recording (32 events) and on the 20 s impulse test with the ladder mode."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest
from ladder_fast.dynamics.ladder_mode import TABLE_DT, LadderPose, ladder_history
from ladder_fast.io.recording import SensorSettings, read_recording
from ladder_fast.io.sensors import noise_levels
from ladder_fast.model import sim

TIGHT = {"rtol": 1e-9, "atol": 1e-12}
MAX_SIGMA = 0.15


@pytest.fixture(scope="module")
def vehicle(shared_dir):
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


def _sigma(vehicle) -> np.ndarray:
    return noise_levels(SensorSettings.from_vehicle(vehicle.sensors))


def _check(vehicle, run) -> dict:
    default, tight = run({}), run(TIGHT)
    kinds = [(e["outrigger"], e["kind"]) for e in default.events]
    assert kinds == [(e["outrigger"], e["kind"]) for e in tight.events]
    dt = np.abs(np.subtract([e["t"] for e in default.events], [e["t"] for e in tight.events]))
    assert dt.max(initial=0.0) < 1e-3
    dev = np.abs(default.y - tight.y) / _sigma(vehicle)
    assert dev.max() < MAX_SIGMA, (dev.max(axis=0), sim.Y_NAMES)
    return {"events": len(kinds), "dev": dev.max(), "steps": default.stats["steps"]}


def test_defaults_are_what_this_test_checks():
    par = inspect.signature(sim.simulate_dynamic).parameters
    assert (par["rtol"].default, par["atol"].default) == (1e-5, 3e-9)


def test_sweep_recording_at_the_defaults(vehicle, shared_dir):
    rec = read_recording(shared_dir / "recordings" / "alpha_sweep_clean.csv.gz")
    t, poses = np.ascontiguousarray(rec.t), np.asarray(rec.pose)
    got = _check(vehicle, lambda tol: sim.simulate_dynamic(vehicle, t, poses, **tol))
    assert got["events"] == 32


def test_impulse_at_the_defaults(vehicle):
    # The impulse test of MODEL.md sec. 9 (benches/bench_impulse.py): theta 90 deg, alpha 45 deg,
    # L 24 m, 90 kg, the elevation at its maximum rate from 2.0 to 2.5 s; the exact one-way
    # load of the ladder mode tabulated every 2 ms; outputs at 50 Hz.
    t_end, alpha0 = 20.0, math.pi / 4
    pose = LadderPose(math.pi / 2, 24.0, 90.0)
    t_cmd = np.array([0.0, 2.0, 2.5])
    rate = np.array([0.0, vehicle.ladder["elevation_rate_max"], 0.0])
    n = int(round(t_end / TABLE_DT))
    t = t_end * np.arange(n + 1) / n
    load = np.ascontiguousarray(ladder_history(vehicle, pose, t_cmd, rate, alpha0, t).u)
    poses = np.tile([pose.theta, alpha0, pose.length, pose.payload], (len(t), 1))
    t_out = np.round(np.arange(0.0, t_end + 0.01, 0.02), 9)
    got = _check(
        vehicle,
        lambda tol: sim.simulate_dynamic(vehicle, t, poses, t_out=t_out, load=load, **tol),
    )
    assert got["events"] >= 40
