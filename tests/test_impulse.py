"""Impulse test on alpha_impulse_mode: with the mode it fits, without it the residual oscillates."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from ladder_fast import cli
from ladder_fast.dynamics.impulse import aliased_frequency, impulse_test, steady_state_fit
from ladder_fast.io.recording import RecordingError, read_recording
from ladder_fast.model import sim


@pytest.fixture(scope="module")
def vehicle(shared_dir: Path) -> sim.Vehicle:
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


@pytest.fixture(scope="module")
def rec(shared_dir: Path):
    return read_recording(shared_dir / "recordings" / "alpha_impulse_mode.json")


@pytest.fixture(scope="module")
def p_true(keys) -> np.ndarray:
    """The recording's own stiffness (tests only)."""
    return np.asarray(keys["alpha_impulse_mode"]["p_true"], dtype=np.float64)


@pytest.fixture(scope="module")
def with_mode(vehicle, rec, p_true):
    return impulse_test(vehicle, rec, p_true, with_mode=True)


@pytest.fixture(scope="module")
def without_mode(vehicle, rec, p_true):
    return impulse_test(vehicle, rec, p_true, with_mode=False)


def test_with_the_mode_phi1_and_fo_rr_follow_the_recording(with_mode):
    m = with_mode.metrics
    report = {ch: (m[ch].offset_err_pct, m[ch].amplitude_err_pct) for ch in ("phi1", "FO_RR")}
    print("with mode (offset %, amplitude %):", report)
    for ch in ("phi1", "FO_RR"):
        assert abs(m[ch].offset_err_pct) < 0.5, ch
        assert abs(m[ch].amplitude_err_pct) < 3.0, ch
    # and to the noise: the residual is the sensors' noise and rounding, nothing else
    for ch in ("phi1", "psi1", "FO_RR", "FO_FL", "ladder_strain"):
        assert m[ch].rms_residual < 1.5 * m[ch].noise, (ch, m[ch].rms_residual, m[ch].noise)


def test_without_the_mode_the_residual_shows_the_oscillation(with_mode, without_mode):
    f_l = with_mode.ladder_freq_hz
    no, yes = without_mode.metrics, with_mode.metrics
    for ch in ("phi1", "FO_RR", "ladder_strain"):
        assert no[ch].amplitude_err_pct < -80.0, ch
    for ch in ("phi1", "psi1", "ladder_strain"):
        assert no[ch].residual_peak_hz == pytest.approx(f_l, rel=0.02), ch
        assert no[ch].residual_at_ladder > 20 * no[ch].noise
        assert yes[ch].residual_at_ladder < 0.02 * no[ch].residual_at_ladder, ch
    # the static level is right either way: the mode changes the dynamics, not the statics
    assert abs(no["phi1"].offset_err_pct) < 1.0


def test_sampling_is_respected(with_mode, rec):
    """The scales (1.2 s) cannot resolve the ladder frequency: compared at their samples the
    largest amplitude is the sampled one, below the simulated signal's true peak."""
    fo = with_mode.metrics["FO_RR"]
    assert fo.period_s == pytest.approx(1.2)
    assert fo.samples == int(np.count_nonzero(~np.isnan(rec.y[:, 0])))
    assert fo.ladder_alias_hz == pytest.approx(abs(with_mode.ladder_freq_hz - 1 / 1.2), rel=1e-9)
    assert fo.amp_sim < fo.amp_sim_continuous
    assert any("1.2 s" in n and "aliased" in n for n in with_mode.notes)
    assert with_mode.metrics["phi1"].period_s == pytest.approx(0.02)


def test_steady_state_fit_removes_a_sampled_decaying_oscillation():
    t = np.arange(0.0, 20.0, 1.2) + 0.6
    f, z = 0.786, 0.025
    w = 2 * np.pi * f
    s = t - 2.5
    v = 3.0 + 2.0 * np.exp(-z * w * s) * np.cos(w * np.sqrt(1 - z * z) * s + 0.4)
    assert steady_state_fit(t, v, 2.5, f, z) == pytest.approx(3.0, abs=1e-9)
    assert abs(np.mean(v[t > 2.5]) - 3.0) > 0.05  # what a plain mean would give
    assert aliased_frequency(0.786, 1.2) == pytest.approx(0.8333333 - 0.786, rel=1e-5)


def test_cli_impulse_json(tmp_path, capsys, shared_dir):
    path = shared_dir / "recordings" / "alpha_impulse_mode.json"
    code = cli.main(["impulse", str(path), "--json", "-", "--quiet", "--plots", str(tmp_path)])
    out = capsys.readouterr()
    assert code == 0, out.err
    res = json.loads(out.out)
    assert res["command"] == "impulse" and res["vehicle"] == "alpha" and res["with_mode"] is True
    for key in ("offset_err_pct", "amplitude_err_pct"):
        assert {"phi1", "FO_RR"} <= set(res[key])
    assert res["alternative"]["with_mode"] is False
    assert "aliased" in " ".join(res["notes"])
    assert sorted(Path(p).name for p in res["plots"]) == [
        "alpha_impulse_mode_impulse.png",
        "alpha_impulse_mode_impulse_residual.png",
    ]
    code = cli.main(["impulse", str(path), "--no-mode", "--json", "-", "--quiet"])
    res = json.loads(capsys.readouterr().out)
    assert code == 0 and res["with_mode"] is False
    assert res["amplitude_err_pct"]["phi1"] < -80


def test_cli_impulse_bad_input(tmp_path, capsys, shared_dir):
    sweep = shared_dir / "recordings" / "alpha_sweep_clean.json"
    assert cli.main(["impulse", str(sweep), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "key 'test'" in err and "alpha_sweep_clean" in err
    assert "Traceback" not in err
    assert cli.main(["impulse", str(tmp_path / "nothing.csv"), "--quiet"]) == 2
    capsys.readouterr()
    with pytest.raises(RecordingError, match="key 'test'"):
        impulse_test(
            sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml"), read_recording(sweep)
        )
