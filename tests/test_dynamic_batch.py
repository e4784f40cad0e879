"""The dynamic batch: many simulate_dynamic runs on all cores give exactly the single runs' results,
and a bad run reports its reason without failing the others."""

from __future__ import annotations

import numpy as np
import pytest
from ladder_fast.model import sim

T_END = 40.0  # s of the sweep per run (one lift-off and its touch-down at the stiff sets)


@pytest.fixture(scope="module")
def vehicle(shared_dir):
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


@pytest.fixture(scope="module")
def sweep(shared_dir):
    """(t, poses) of the bundled sweep recording from 70 s on, for T_END s (its first events)."""
    from ladder_fast.io.recording import read_recording

    rec = read_recording(shared_dir / "recordings" / "alpha_sweep_clean.csv.gz")
    rows = (rec.t >= 70.0) & (rec.t <= 70.0 + T_END)
    return np.ascontiguousarray(rec.t[rows]), np.asarray(rec.pose)[rows]


def _p_sets(vehicle) -> np.ndarray:
    scale = np.array([[1.0] * 10, [0.8] * 10, [1.25] * 10])
    scale[:, 1] = 1.0  # kG: the hard ground
    return vehicle.nominal_p * scale


def _same(a: sim.DynamicResult, b: sim.DynamicResult) -> None:
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.y, b.y, rtol=1e-12, atol=1e-12)
    assert (a.contact == b.contact).all()
    assert [(e["outrigger"], e["kind"]) for e in a.events] == [
        (e["outrigger"], e["kind"]) for e in b.events
    ]
    np.testing.assert_allclose(
        [e["t"] for e in a.events], [e["t"] for e in b.events], rtol=0, atol=1e-12
    )
    assert a.stats == b.stats


@pytest.mark.parametrize("workers", [1, 2])
def test_batch_equals_single_runs(vehicle, sweep, workers):
    t, poses = sweep
    p_sets = _p_sets(vehicle)
    # Runs 0-2: one pose history, three stiffness sets; run 3: another pose history (alpha
    # 5 degrees lower, outputs every 0.5 s).
    poses_low = poses.copy()
    poses_low[:, 1] -= np.radians(5.0)
    t_out_low = t[::5].copy()
    batch = sim.simulate_dynamic_batch(
        vehicle,
        [t] * 4,
        [poses, poses, poses, poses_low],
        t_out=[None, None, None, t_out_low],
        p=list(p_sets) + [None],
        workers=workers,
    )
    singles = [sim.simulate_dynamic(vehicle, t, poses, p=p) for p in p_sets]
    singles.append(sim.simulate_dynamic(vehicle, t, poses_low, t_out=t_out_low))
    assert [s for s, _ in batch] == ["ok"] * 4
    for (_, res), single in zip(batch, singles, strict=True):
        _same(res, single)
    # The runs differ (the stiffness sets and the poses matter), and the stiff set lifts off.
    # (inclinometers: the 0.8x set tilts ~3e-4 rad more, ten times their noise)
    assert np.abs(batch[0][1].y[:, 8:] - batch[1][1].y[:, 8:]).max() > 2e-4
    assert len(batch[3][1].t) == len(t_out_low)
    assert any(e["kind"] == "liftoff" for e in batch[2][1].events)


def test_a_bad_run_fails_alone(vehicle, sweep):
    t, poses = sweep
    bad_p = vehicle.nominal_p.copy()
    bad_p[0] = -1.0
    degrees = poses.copy()
    degrees[:, 0] = np.degrees(degrees[:, 0]) + 400.0
    t_back = t.copy()
    t_back[5] = t_back[4]
    batch = sim.simulate_dynamic_batch(
        vehicle,
        [t, t, t, t_back, t],
        [poses, poses, degrees, poses, poses],
        p=[None, bad_p, None, None, None],
    )
    status = [s for s, _ in batch]
    assert status[0] == "ok" and status[4] == "ok"
    assert "p[0]" in status[1] and batch[1][1] is None
    assert "poses[0]" in status[2] and "degrees" in status[2] and batch[2][1] is None
    assert "increasing" in status[3] and batch[3][1] is None
    _same(batch[0][1], batch[4][1])
    _same(batch[0][1], sim.simulate_dynamic(vehicle, t, poses))


def test_shared_arguments_and_list_lengths(vehicle, sweep):
    t, poses = sweep
    p_sets = _p_sets(vehicle)
    # One shared pose history, a (k, 10) array of stiffness sets: k runs.
    batch = sim.simulate_dynamic_batch(vehicle, t, poses, p=p_sets[:2])
    assert [s for s, _ in batch] == ["ok", "ok"]
    _same(batch[1][1], sim.simulate_dynamic(vehicle, t, poses, p=p_sets[1]))
    with pytest.raises(sim.InputError, match="different lengths"):
        sim.simulate_dynamic_batch(vehicle, [t, t], poses, p=p_sets)
