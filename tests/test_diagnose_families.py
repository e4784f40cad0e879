"""The families beyond the first catalogue on generated recordings (tests/effects_injector.py):
one outrigger's hinge spring or one tyre's spring differing from the shared stiffness, a plate
that settles during the test; on two trucks, alone and beside a catalogue effect. The whole table
(three sizes and locations each, coloured noise) is `benches/diagnose_confusion.py --families`."""

from __future__ import annotations

import numpy as np
import pytest
from effects_injector import make_liftoff, make_sweep, variant_vehicle
from ladder_fast.diagnose import diagnose
from ladder_fast.model import sim
from ladder_fast.names import NE


@pytest.fixture(scope="module")
def alpha(shared_dir):
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


@pytest.fixture(scope="module")
def beta(shared_dir, tmp_path_factory):
    path = variant_vehicle(
        shared_dir / "vehicles" / "alpha.toml", tmp_path_factory.mktemp("veh"), "beta"
    )
    return sim.load_vehicle(path)


def _loc(e: dict):
    return e.get("location", e.get("channel"))


def _check(d, effects: list[dict]) -> None:
    assert d.verdict == "explained", d.summary()
    found = {(f.effect, f.location): f for f in d.findings}
    assert set(found) == {(e["effect"], _loc(e)) for e in effects}, d.summary()
    for e in effects:
        f = found[(e["effect"], _loc(e))]
        for k, v in e.items():
            if k in ("effect", "location", "channel"):
                continue
            assert abs(f.params[k] - v) <= 0.2 * abs(v), (e["effect"], k, f.params[k], v)
            lo, hi = f.ci95[k]
            assert lo <= f.params[k] <= hi


CASES = [
    ("alpha", "sweep", [{"effect": "hinge_stiffness", "location": "FL", "factor": 1.5}], {}),
    ("beta", "sweep", [{"effect": "tyre_stiffness", "location": "RR", "factor": 0.6}], {}),
    (
        "alpha",
        "liftoff",
        [
            {"effect": "setup_settling", "location": "FL", "rate": 2e-5},
            {"effect": "sensor_offset", "channel": "psi2", "value": 3e-4},
        ],
        {"theta_deg": 150.0},
    ),
]


@pytest.mark.parametrize(
    "vehicle_name, test, effects, opts",
    CASES,
    ids=[f"{v}-{t}-" + "+".join(e["effect"] for e in eff) for v, t, eff, _ in CASES],
)
def test_new_family_is_named(vehicle_name, test, effects, opts, alpha, beta):
    veh = {"alpha": alpha, "beta": beta}[vehicle_name]
    maker = make_sweep if test == "sweep" else make_liftoff
    rec = maker(veh, effects, seed=400 + len(effects), **opts)
    d = diagnose(rec, veh)
    _check(d, effects)
    # the fit improves to the noise
    assert d.after.cost < 0.5 * d.before.cost


def test_settling_moves_the_plate_force_linearly_in_time(alpha):
    """The injector's settling (a ground height growing as rate t) seen by the simulator: at a
    fixed pose the settling plate's force changes linearly in time, the others by the
    redistribution, and zero rate reproduces the nominal path."""
    t = np.linspace(0.0, 100.0, 11)
    poses = np.tile([np.pi / 2, np.pi / 4, 24.0, 100.0], (len(t), 1))
    ext = sim.Extensions()
    rows = np.repeat(ext.vector()[None, :], len(t), axis=0)
    y0 = sim.simulate_static(alpha, poses, ext=ext, ext_rows=rows).y
    assert np.allclose(y0, sim.simulate_static(alpha, poses, ext=ext).y, rtol=0, atol=1e-6)
    rows[:, 2] += 2e-5 * t  # FR plate: 2 mm over 100 s, pressed harder
    y = sim.simulate_static(alpha, poses, ext=ext, ext_rows=rows).y
    dfr = y[:, 2] - y0[:, 2]
    assert dfr[-1] > 0.0  # pressed harder: more force on FR
    slope = np.polyfit(t, dfr, 1)
    resid = dfr - np.polyval(slope, t)
    assert np.max(np.abs(resid)) < 1e-3 * abs(dfr[-1])


@pytest.mark.parametrize(
    "rows, message",
    [
        (np.zeros((3, NE)), "ext_rows must have shape"),
        (np.zeros((11, 20)), "ext_rows must have shape"),
        (np.full((11, NE), np.nan), "e_rows row 0"),
    ],
)
def test_bad_ext_rows_are_input_errors(alpha, rows, message):
    from ladder_fast.errors import InputError

    poses = np.tile([np.pi / 2, np.pi / 4, 24.0, 100.0], (11, 1))
    with pytest.raises(InputError, match=message):
        sim.simulate_static(alpha, poses, ext_rows=rows)
