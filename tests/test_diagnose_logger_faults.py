"""Logger faults (issue 11 item 3): a frozen reading, a sign flip, two channels of the same unit
swapped, a clock offset of a sensor group, on generated sweeps and lift-off ramps of two trucks
(tests/effects_injector.py, written apart from the diagnosis), alone and beside a catalogue
effect: the diagnosis names each (effect, location, parameter within 20 %) and explains the
residual; a clean recording gets none."""

from __future__ import annotations

import pytest
from effects_injector import make_faulty, variant_vehicle
from ladder_fast.diagnose import diagnose
from ladder_fast.model import sim

INCL = ["phi1", "phi2", "phi3", "phi4", "psi1", "psi2", "psi3", "psi4"]


@pytest.fixture(scope="module")
def trucks(shared_dir, tmp_path_factory):
    alpha = sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")
    path = variant_vehicle(
        shared_dir / "vehicles" / "alpha.toml", tmp_path_factory.mktemp("veh"), "beta"
    )
    return {"alpha": alpha, "beta": sim.load_vehicle(path)}


def _label(effect: str, loc) -> tuple:
    return (effect, tuple(sorted(loc)) if isinstance(loc, list | tuple) else loc)


def _key(e: dict) -> tuple:
    return _label(e["effect"], e.get("location", e.get("channel", e.get("channels"))))


def check(d, effects: list[dict]) -> None:
    """The verdict, the effects by name and location, each parameter within 20 % and inside its
    own 95 % interval."""
    if not effects:
        assert d.verdict == "clean", d.summary()
        return
    assert d.verdict == "explained", d.summary()
    found = {_label(f.effect, f.location): f for f in d.findings}
    assert set(found) == {_key(e) for e in effects}, d.summary()
    for e in effects:
        f = found[_key(e)]
        for k, v in e.items():
            if k in ("effect", "location", "channel", "channels"):
                continue
            assert abs(f.params[k] - v) <= 0.2 * abs(v), (k, f.params[k], v, d.summary())
            lo, hi = f.ci95[k]
            assert lo <= f.params[k] <= hi, (k, f.ci95[k])


def _stuck(ch, t):
    return {"effect": "sensor_stuck", "channel": ch, "from_t": t}


def _sign(ch):
    return {"effect": "sensor_sign", "channel": ch}


def _swap(a, b):
    return {"effect": "channel_swap", "channels": [a, b]}


def _clock(chs, delay):
    return {"effect": "clock_offset", "channels": list(chs), "delay": delay}


_SETUP = {"effect": "setup_offset", "location": "FL", "value": -0.003}
_OFFSET = {"effect": "sensor_offset", "channel": "phi4", "value": 2e-4}

# (truck, test, effects, seed): sweeps 0 -> 360 -> 0 deg in 360 s, ramps of 120 s
CASES = [
    # frozen readings at 25 %, 50 %, 75 % of the test
    ("alpha", "sweep", [_stuck("psi3", 90.0)], 101),
    ("beta", "liftoff", [_stuck("FW_RR", 60.0)], 106),
    ("alpha", "liftoff", [_stuck("phi1", 90.0)], 103),
    ("beta", "sweep", [_stuck("FO_RL", 270.0), _OFFSET], 104),
    ("alpha", "liftoff", [_stuck("psi2", 30.0), _SETUP], 105),
    # sign flips: angles and a force
    ("alpha", "sweep", [_sign("phi2")], 111),
    ("beta", "liftoff", [_sign("FO_FR")], 112),
    ("alpha", "liftoff", [_sign("psi4")], 113),
    ("beta", "sweep", [_sign("FW_FL"), _OFFSET], 114),
    ("alpha", "liftoff", [_sign("phi3"), _SETUP], 115),
    # swaps of different pairs of the same unit
    ("alpha", "sweep", [_swap("FO_FR", "FO_FL")], 121),
    ("beta", "liftoff", [_swap("phi1", "psi3")], 122),
    ("alpha", "liftoff", [_swap("FW_RR", "FO_RL")], 123),
    ("beta", "sweep", [_swap("psi1", "psi2"), _SETUP], 124),
    ("alpha", "liftoff", [_swap("FO_RR", "FO_FL"), _OFFSET], 125),
    # clock offsets of sensor groups: 0.05, 0.2, 0.5 s (on sweeps: on a lift-off ramp, where the
    # readings change at a steady rate, a delay is a first-order lag of the same time)
    ("alpha", "sweep", [_clock(INCL, 0.2)], 131),
    ("beta", "sweep", [_clock(INCL, 0.5)], 132),
    ("alpha", "sweep", [_clock(INCL[:4], 0.05)], 133),
    ("beta", "sweep", [_clock(INCL[4:], 0.5), _SETUP], 134),
    ("alpha", "sweep", [_clock(INCL, 0.2), _OFFSET], 135),
    # clean: no logger fault claimed
    ("alpha", "liftoff", [], 141),
    ("beta", "sweep", [], 142),
]


def _id(case) -> str:
    truck, test, effects, seed = case
    return f"{truck}-{test}-" + ("+".join(e["effect"] for e in effects) or "clean") + f"-{seed}"


@pytest.mark.parametrize("case", CASES, ids=[_id(c) for c in CASES])
def test_logger_fault(case, trucks):
    truck, test, effects, seed = case
    veh = trucks[truck]
    opts = {"theta_deg": -150.0 if seed % 2 else 150.0} if test == "liftoff" else {}
    rec = make_faulty(veh, test, effects, seed=seed, **opts)
    check(diagnose(rec, veh), effects)


@pytest.mark.parametrize(
    "effect, location, theta",
    [
        ("clock_offset", ("phi1", "phi2", "phi3", "phi4"), [0.23]),
        ("channel_swap", ("FO_RR", "FW_FL"), []),
        ("sensor_sign", "psi2", []),
    ],
)
def test_logger_fault_jacobian_is_the_residual_derivative(trucks, effect, location, theta):
    """The Jacobian with a logger fault on (stiffness, sampling delay and the fault's own
    parameter) matches central differences of the residual."""
    import numpy as np
    from ladder_fast.diagnose.candidates import CATALOGUE, Context
    from ladder_fast.diagnose.data import RecordingData
    from ladder_fast.diagnose.model import Plant
    from ladder_fast.diagnose.refit import Component, ExtendedModel

    veh = trucks["alpha"]
    rec = make_faulty(veh, "liftoff", [], seed=7, l_start=20.0, l_end=23.0)
    data = RecordingData.build(rec, veh.sensors)
    ctx = Context.build(veh, [data])
    comp = Component(CATALOGUE[effect](), location)
    model = ExtendedModel(ctx, [Plant(veh, data)], veh.nominal_p, ["kL", "kWR"], [comp])
    z = model.z0([np.asarray(theta, dtype=float)])
    _, jac = model.jacobian(z)
    for k in range(model.nz):
        # the delay's column is the central difference over half a logger row each way (the
        # readings are linear between rows: an exact derivative would jump at each row)
        h = 1e-4 if k < model.n_p else (1e-3 if k < model.k0 else 0.05)
        dz = np.zeros(model.nz)
        dz[k] = h
        fd = (model.residual(z + dz) - model.residual(z - dz)) / (2 * h)
        scale = max(float(np.max(np.abs(fd))), 1e-12)
        assert np.max(np.abs(jac[:, k] - fd)) < 0.05 * scale, k


def test_frozen_run_starts_where_the_readings_stop_changing(trucks):
    """sensor_stuck's location: the channel and the first row of the identical readings that end
    the recording; none on a recording without a frozen channel's run."""
    from ladder_fast.diagnose.candidates import Context
    from ladder_fast.diagnose.data import RecordingData
    from ladder_fast.diagnose.logger_faults import SensorStuck

    veh = trucks["alpha"]
    rec = make_faulty(veh, "liftoff", [_stuck("phi2", 10.0)], seed=8, l_start=20.0, l_end=23.0)
    ctx = Context.build(veh, [RecordingData.build(rec, veh.sensors)])
    # the scales of lifted plates hold one quantised reading too: the model predicts those
    locs = {loc[0]: loc for loc in SensorStuck().locations(ctx) if loc[0][0] != "F"}
    assert list(locs) == ["phi2"], locs
    assert 9.0 <= locs["phi2"][1] <= 10.0 + 1e-9 <= locs["phi2"][4]
    clean = make_faulty(veh, "liftoff", [], seed=8, l_start=20.0, l_end=23.0)
    ctx = Context.build(veh, [RecordingData.build(clean, veh.sensors)])
    assert [loc for loc in SensorStuck().locations(ctx) if loc[0][0] != "F"] == []
