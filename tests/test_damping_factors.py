"""Per-location damping factors (e[28..40], docs/CONTRACT.md): they act in motion only, in the
generalised force and in the force outputs, and a tyre's factor scales its own damping force."""

from __future__ import annotations

import numpy as np
import pytest
from ladder_fast import _core
from ladder_fast.model import sim


@pytest.fixture(scope="module")
def vehicle(shared_dir):
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


def _free_decay(vehicle, ext):
    """The chassis released from a static equilibrium under a load step: the tyres and plates
    move, so the dampings act (an elevation stop in a few lines)."""
    t = np.linspace(0.0, 5.0, 501)
    poses = np.tile([0.5, np.radians(50.0), 24.0, 180.0], (len(t), 1))
    load = np.tile(sim.pose_loads(vehicle, poses[:1])[0], (len(t), 1))
    load[t >= 0.5, 0] += 2.0e4  # 2 t more on the chassis at 0.5 s: a step, then ringing
    return sim.simulate_dynamic(vehicle, t, poses, t_out=t, ext=ext, load=load, h_max=0.01)


def test_layout_and_nominal_values():
    ext = sim.Extensions()
    e = ext.vector()
    assert _core.NE == 40 and e.shape == (40,)
    np.testing.assert_array_equal(e[28:40], 1.0)
    ext = sim.Extensions(
        hinge_damping_factor=np.array([2.0, 1, 1, 1]),
        ground_damping_factor=np.array([1, 3.0, 1, 1]),
        tyre_damping_factor=np.array([1, 1, 4.0, 1]),
    )
    e = ext.vector()
    assert e[28] == 2.0 and e[33] == 3.0 and e[38] == 4.0


@pytest.mark.parametrize(
    "field", ["hinge_damping_factor", "ground_damping_factor", "tyre_damping_factor"]
)
def test_dampings_do_not_act_in_statics(vehicle, field):
    poses = np.column_stack(
        [
            np.radians(np.arange(0, 361, 30.0)),
            np.full(13, np.radians(55.0)),
            np.full(13, 29.0),
            np.full(13, 180.0),
        ]
    )
    base = sim.simulate_static(vehicle, poses)
    changed = sim.simulate_static(vehicle, poses, ext=sim.Extensions(**{field: np.full(4, 7.0)}))
    np.testing.assert_array_equal(base.y, changed.y)


def test_tyre_damping_factor_damps_the_ringing(vehicle):
    """More damping at every tyre: the wheel forces ring less after the load step (the
    oscillation's energy after the step falls), and the mean force is the same."""
    ring = {}
    for factor in (1.0, 4.0):
        res = _free_decay(vehicle, sim.Extensions(tyre_damping_factor=np.full(4, factor)))
        y = np.asarray(res.y)
        fw = y[np.asarray(res.t) >= 1.0, 4:8]
        ring[factor] = float(np.sum((fw - fw.mean(axis=0)) ** 2))
        if factor == 1.0:
            mean1 = fw.mean(axis=0)
        else:  # the same equilibrium about which it rings (the damping does no static work)
            np.testing.assert_allclose(fw.mean(axis=0), mean1, rtol=0.03)
    assert ring[4.0] < 0.5 * ring[1.0], ring


def test_damping_candidates_are_outside_the_default_search():
    """The damping factors are modelled and offered as candidates on request, not searched by
    default (see diagnose.candidates.library)."""
    from ladder_fast.diagnose.candidates import CATALOGUE, DAMPING_CANDIDATES, library

    names = {c.effect for c in (cls() for cls in DAMPING_CANDIDATES)}
    assert names == {"hinge_damping", "ground_damping", "tyre_damping"}
    assert not names & {c.effect for c in library()} and not names & set(CATALOGUE)
    for cls in DAMPING_CANDIDATES:
        c = cls()
        assert c.names == ("factor",) and c.field in sim.Extensions().__dataclass_fields__
