"""Diagnosis of generated recordings (tests/effects_injector.py, written apart from the diagnosis):
effects, locations and sizes the shared recordings do not have, pairs, clean cases, and a variant
truck. The fast cases run here; the whole set with its confusion table is
benches/diagnose_confusion.py."""

from __future__ import annotations

import numpy as np
import pytest
from effects_injector import (
    has_extension,
    make_impulse,
    make_liftoff,
    make_sweep,
    variant_vehicle,
)
from ladder_fast.diagnose import diagnose
from ladder_fast.model import sim


@pytest.fixture(scope="module")
def alpha(shared_dir):
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


@pytest.fixture(scope="module")
def beta(shared_dir, tmp_path_factory):
    path = variant_vehicle(
        shared_dir / "vehicles" / "alpha.toml", tmp_path_factory.mktemp("veh"), "beta"
    )
    return sim.load_vehicle(path)


def _label(effect: str, loc) -> tuple:
    return (effect, tuple(sorted(loc)) if isinstance(loc, list | tuple) else loc)


def _key(e: dict) -> tuple:
    loc = e.get("location", e.get("channel", e.get("channels")))
    return _label(e["effect"], loc)


def _check(d, effects: list[dict]) -> None:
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
            assert abs(f.params[k] - v) <= 0.2 * abs(v), (k, f.params[k], v)
            lo, hi = f.ci95[k]
            assert lo <= f.params[k] <= hi


CASES = [
    ("beta", "liftoff", [], {"theta_deg": 150.0, "seed": 21}),
    (
        "beta",
        "liftoff",
        [{"effect": "setup_offset", "location": "RL", "value": -0.003}],
        {"theta_deg": -150.0, "seed": 22},
    ),
    (
        "alpha",
        "liftoff",
        [{"effect": "soft_ground", "location": "FR", "stiffness_factor": 0.15}],
        {"theta_deg": -150.0, "seed": 23},
    ),
    (
        "alpha",
        "liftoff",
        [
            {"effect": "setup_offset", "location": "FL", "value": -0.003},
            {"effect": "sensor_offset", "channel": "phi1", "value": 2e-4},
        ],
        {"theta_deg": 150.0, "seed": 24},
    ),
    (
        "alpha",
        "liftoff",
        [{"effect": "payload_error", "value": 120.0}],
        {"theta_deg": 135.0, "seed": 25},
    ),
    (
        "alpha",
        "sweep",
        [
            {"effect": "ground_step", "location": "RR", "value": 0.003},
            {"effect": "sensor_drift", "channel": "psi1", "rate": 5e-7},
        ],
        {"seed": 26},
    ),
    ("beta", "sweep", [], {"seed": 27, "alpha_deg": 45.0, "length": 26.0}),
]


@pytest.mark.parametrize(
    "vehicle_name, test, effects, opts",
    CASES,
    ids=[f"{v}-{t}-" + ("+".join(e["effect"] for e in eff) or "clean") for v, t, eff, _ in CASES],
)
def test_generated_case(vehicle_name, test, effects, opts, alpha, beta):
    veh = {"alpha": alpha, "beta": beta}[vehicle_name]
    maker = make_sweep if test == "sweep" else make_liftoff
    rec = maker(veh, effects, **opts)
    d = diagnose(rec, veh)
    _check(d, effects)


@pytest.mark.skipif(not has_extension("play"), reason="the simulator has no joint play yet (H11)")
def test_generated_joint_play_sweep(alpha):
    effects = [{"effect": "joint_play", "location": "RL", "play": 4e-4}]
    rec = make_sweep(alpha, effects, seed=28)
    _check(diagnose(rec, alpha), effects)


# Regressions found by benches/diagnose_random.py (a random campaign over trucks, tests and
# effects). The stiffness of the truth is off nominal as the campaign draws it.
_P_WIDE = [1.0911, 1.0, 1.0379, 1.1990, 1.0471, 0.9189, 0.8684, 0.9655, 1.1110, 0.8587]
_P_BETA = [0.8575, 1.0, 0.9644, 0.8976, 0.8988, 1.1282, 1.1857, 1.0321, 0.9842, 1.0285]


@pytest.fixture(scope="module")
def wide_track(shared_dir, tmp_path_factory):
    path = variant_vehicle(
        shared_dir / "vehicles" / "alpha.toml",
        tmp_path_factory.mktemp("veh"),
        "wide_track",
        length_factor=1.0,
        mass_factor=1.05,
        outrigger_length=2.4,
        pivot_y_factor=1.0,
        track_factor=1.15,
        preload_factor=1.1,
        h="0.45",
    )
    return sim.load_vehicle(path)


def test_clean_ramp_wide_track_no_false_alarm(wide_track):
    """A lifted plate's reading frozen on one quantisation step (and the sawtooth of the
    quantisation before it) once failed the whiteness test: a false alarm."""
    p = wide_track.nominal_p * np.asarray(_P_WIDE)
    rec = make_liftoff(wide_track, [], p=p, theta_deg=-144.0942819576124, seed=5023)
    _check(diagnose(rec, wide_track), [])


def test_clean_impulse_beta_fast(beta):
    """A clean impulse test: the screening's linearised step once proposed a joint softening of
    k3 ~ -3e17 that stalled the dynamic integrator for minutes (now bounded)."""
    import time

    p = beta.nominal_p * np.asarray(_P_BETA)
    rec = make_impulse(beta, [], p=p, seed=5015)
    t0 = time.perf_counter()
    d = diagnose(rec, beta)
    assert time.perf_counter() - t0 < 60.0
    assert d.verdict == "clean", d.summary()
