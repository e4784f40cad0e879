"""Diagnosis of every shared recording against its answer key (KEYS.json, read by the test only):
the right effect at the right location with its parameter within 20 %, clean ones clean, and the
150-degree lift-off ramps explained with the critical-moment error before and after."""

from __future__ import annotations

import math

import numpy as np
import pytest
from effects_injector import has_extension
from ladder_fast import names
from ladder_fast.diagnose import diagnose
from ladder_fast.io.recording import read_recording
from ladder_fast.model import sim

PARAM_NAMES = list(names.PARAM_NAMES)
_CACHE: dict[str, object] = {}


def _key_location(effect: dict):
    if "location" in effect:
        return effect["location"]
    if "channel" in effect:
        return effect["channel"]
    if "channels" in effect:
        return sorted(effect["channels"])
    return None


def _key_params(effect: dict) -> dict[str, float]:
    skip = {"effect", "location", "channel", "channels", "note", "stick_stiffness"}
    return {k: v for k, v in effect.items() if k not in skip}


def _same_location(found, expected) -> bool:
    if isinstance(found, list):
        return sorted(found) == expected
    return found == expected


def _within(found: float, expected: float, rel: float = 0.2) -> bool:
    return abs(found - expected) <= rel * abs(expected)


@pytest.fixture(scope="module")
def vehicle(shared_dir):
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


def _diagnosis(path, vehicle):
    if path.stem not in _CACHE:
        _CACHE[path.stem] = diagnose(read_recording(path), vehicle)
    return _CACHE[path.stem]


def test_shared_recording(shared_recording_path, keys, vehicle):
    name = shared_recording_path.stem
    key = keys[name]
    if any(e["effect"] in ("joint_friction", "joint_play") for e in key["effects"]) and not (
        has_extension("friction_torque")
    ):
        pytest.skip("the simulator has no joint friction / play yet (H11)")
    d = _diagnosis(shared_recording_path, vehicle)
    if key["clean"]:
        assert d.verdict == "clean", (name, d.summary())
        assert d.findings == []
        return
    assert d.verdict == "explained", (name, d.summary())
    expected = key["effects"]
    assert len(d.findings) >= len(expected), d.summary()
    for eff in expected:
        match = [
            f
            for f in d.findings
            if f.effect == eff["effect"] and _same_location(f.location, _key_location(eff))
        ]
        assert match, (name, eff, [(f.effect, f.location) for f in d.findings])
        for pname, value in _key_params(eff).items():
            got = match[0].params[pname]
            assert _within(got, value), (name, pname, got, value)
    # nothing beyond what the key holds
    assert len(d.findings) == len(expected), d.summary()
    # the fit improved to the noise
    assert d.after.chi2_reduced < 1.1
    assert d.after.cost < d.before.cost
    js = d.to_json()
    for k in ("verdict", "mismatch", "findings", "fit", "p_before", "p_after"):
        assert k in js
    assert set(js["fit"]) == {"before", "after"}
    assert {"cost", "rms"} <= set(js["fit"]["before"])
    assert set(js["mismatch"]) >= {"channels", "shape", "where"}
    f0 = js["findings"][0]
    assert set(f0) == {"effect", "location", "params", "ci95", "delta_ic", "evidence"}
    assert js["mismatch"]["channels"], "a non-clean recording must show where the mismatch is"


@pytest.mark.parametrize("name", ["alpha_liftoff_p150", "alpha_liftoff_n150"])
def test_liftoff_150_setup_offset_and_critical_moment(name, shared_dir, keys, vehicle):
    """The paper's outlier: named as the set-up preload of the right outrigger, and the
    critical-moment error shown before and after. With the stiffness of the clean sweep's
    truth given (as a user would give the identified one), the nominal error is the outlier."""
    path = shared_dir / "recordings" / f"{name}.json"
    p = dict(zip(PARAM_NAMES, keys["alpha_sweep_clean"]["p_true"], strict=True))
    d = diagnose(read_recording(path), vehicle, params=p)
    key = keys[name]["effects"][0]
    assert d.verdict == "explained"
    top = d.findings[0]
    assert top.effect == "setup_offset" and top.location == key["location"]
    assert _within(top.params["value"], key["value"])
    rows = d.to_json()["liftoff"]
    assert len(rows) == 1
    row = rows[0]
    lifting = [m for m, v in keys[name]["outriggers_lifting"].items() if v]
    assert row["outrigger"] == lifting[0]
    assert abs(row["err_rel_before"]) > 0.03  # the outlier
    assert abs(row["err_rel_after"]) < 0.01
    assert abs(row["err_rel_after"]) < 0.2 * abs(row["err_rel_before"])
    assert math.isfinite(row["M_crit_meas"])


def test_clean_sweep_false_alarm_statistics(shared_dir, vehicle):
    """The clean sweep: every channel's residual passes the noise test and no candidate gets
    near the acceptance threshold."""
    d = _diagnosis(shared_dir / "recordings" / "alpha_sweep_clean.json", vehicle)
    assert d.noise_before.consistent
    assert 0.9 < d.before.chi2_reduced < 1.1
    best = max((r["delta_bic"] for r in d.ranking), default=-np.inf)
    assert best < 10.0
