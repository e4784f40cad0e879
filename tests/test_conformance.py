"""The installed package reproduces every conformance vector of shared/conformance (1e-6 rel)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from ladder_fast import _core
from ladder_fast.model import sim


def rel_err(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.fixture(scope="module")
def states(shared_dir):
    return json.loads((shared_dir / "conformance" / "states.json").read_text())


@pytest.fixture(scope="module")
def equilibria(shared_dir):
    return json.loads((shared_dir / "conformance" / "static_equilibria.json").read_text())


def test_states_json(shared_dir, states):
    vehicle = sim.load_vehicle(shared_dir / states["vehicle"])
    p = np.array(states["p"], dtype=float)
    tol = states["tolerance_rel"]
    assert len(states["states"]) >= 6
    for i, st in enumerate(states["states"]):
        got = _core.evaluate_state(
            vehicle.core,
            np.array(st["x"], dtype=float),
            np.array(st["u"], dtype=float),
            [bool(c) for c in st["contact"]],
            p,
        )
        for key, ref in (
            ("M", "M"),
            ("xdot", "xdot"),
            ("y", "y"),
            ("dy_dp", "dydp"),
            ("dxdot_dp", "dxdot_dp"),
        ):
            err = rel_err(getattr(got, key), st[ref])
            assert err <= tol, f"state {i} {key}: rel err {err:.2e}"
        assert abs(got.T - st["T"]) <= tol * abs(st["T"])
        assert abs(got.V - st["V"]) <= tol * abs(st["V"])


def test_static_equilibria_json(shared_dir, equilibria):
    vehicle = sim.load_vehicle(shared_dir / equilibria["vehicle"])
    p = np.array(equilibria["p"], dtype=float)
    tol = equilibria["tolerance_rel"]
    unloaded_cases = 0
    for i, case in enumerate(equilibria["cases"]):
        pose = case["pose"]
        poses = np.array(
            [
                [
                    np.radians(pose["theta_deg"]),
                    np.radians(pose["alpha_deg"]),
                    pose["L"],
                    pose["payload"],
                ]
            ]
        )
        assert rel_err(sim.pose_loads(vehicle, poses)[0], case["u"]) <= tol
        res = sim.simulate_static(vehicle, poses, p=p)
        assert res.contact[0].tolist() == [bool(c) for c in case["contact"]], f"case {i}"
        assert rel_err(res.q[0], case["q"]) <= tol, f"case {i} q"
        assert rel_err(res.y[0], case["y"]) <= tol, f"case {i} y"
        unloaded_cases += int(not all(case["contact"]))
    assert unloaded_cases >= 3
