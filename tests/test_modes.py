"""Modal analysis: eigenfrequencies vs a Rust free-decay simulation, shapes, ratio, bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from ladder_fast import _core, cli
from ladder_fast.dynamics.modes import (
    PoseError,
    check_pose,
    coupled_modes,
    fixed_base_frequency,
    modal_analysis,
    mode_initial_state,
)
from ladder_fast.model import sim
from ladder_fast.names import Q_NAMES
from scipy.optimize import curve_fit

IMPULSE_POSE = (math.pi / 2, math.pi / 4, 24.0, 90.0)  # alpha_impulse_mode: RL lifted


@pytest.fixture(scope="module")
def vehicle(shared_dir: Path) -> sim.Vehicle:
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


@pytest.fixture(scope="module")
def result(vehicle):
    return modal_analysis(vehicle, IMPULSE_POSE)


def decay_frequency(t: np.ndarray, v: np.ndarray, guess: float) -> float:
    """Frequency (Hz) of a free decay: the zero-padded FFT's peak near `guess`, refined by a
    least-squares fit of a exp(-s t) cos(2 pi f t + phase) + c."""
    v = v - v.mean()
    n = 16 * len(v)
    spec = np.abs(np.fft.rfft(v * np.hanning(len(v)), n))
    f = np.fft.rfftfreq(n, t[1] - t[0])
    band = (f > 0.5 * guess) & (f < 1.5 * guess)
    f0 = float(f[band][np.argmax(spec[band])])

    def model(tt, a, s, ff, ph, c):
        return a * np.exp(-s * tt) * np.cos(2 * np.pi * ff * tt + ph) + c

    best = None
    for ph in np.linspace(-3.0, 3.0, 7):
        try:
            popt, _ = curve_fit(model, t, v, p0=[np.abs(v).max(), 1.0, f0, ph, 0.0], maxfev=20000)
        except RuntimeError:
            continue
        r = float(np.sum((model(t, *popt) - v) ** 2))
        if best is None or r < best[0]:
            best = (r, popt)
    assert best is not None
    return float(best[1][2])


def test_modes_are_ordered_damped_and_normalised(result):
    f = [m.freq_hz for m in result.modes]
    assert f == sorted(f) and len(f) == 13 and not result.overdamped
    assert result.contact == [True, False, True, True]
    for m in result.modes:
        assert 0 < m.damping_ratio < 0.2
        assert max(abs(v) for v in m.shape.values()) == pytest.approx(1.0)
        assert list(m.shape) == list(Q_NAMES)
        assert m.natural_freq_hz >= m.freq_hz


def test_ladder_frequency_and_ratio(result):
    assert result.ladder_freq_hz == pytest.approx(0.55 * (30 / 24) ** 1.6, rel=1e-12)
    assert result.ratio_lowest_chassis_to_ladder == pytest.approx(
        result.modes[0].freq_hz / result.ladder_freq_hz
    )
    assert result.ratio_lowest_chassis_to_ladder > 3  # the chassis is much stiffer


@pytest.mark.parametrize("index", [0, 1, 2])
def test_free_decay_matches_the_eigenfrequency(vehicle, result, index):
    """Released in mode `index` (equilibrium + a small real mode motion), the Rust integrator's
    free decay oscillates at the eigenfrequency, whatever its tolerances and step limit."""
    mode = result.modes[index]
    x0 = mode_initial_state(result, index, amplitude=2e-5)
    u = sim.pose_loads(vehicle, np.array([IMPULSE_POSE]))[0]
    periods = 10
    t = np.arange(0.0, periods / mode.freq_hz, 1.0 / (40 * mode.freq_hz))
    k = Q_NAMES.index(mode.dominant(1)[0])
    found = []
    for rtol, atol, h_max in ((1e-6, 1e-9, 1.0), (1e-9, 1e-12, 1e-3)):
        run = _core.simulate_free(
            vehicle.core, x0, np.ascontiguousarray(u), t, None, None, rtol, atol, h_max
        )
        assert not run.events and np.all(run.contact == result.contact)
        found.append(decay_frequency(t, run.x[:, k], mode.freq_hz))
    print(f"mode {index + 1}: eigen {mode.freq_hz:.5f} Hz, free decay {found}")
    for f in found:
        assert f == pytest.approx(mode.freq_hz, rel=1e-2)
    assert found[0] == pytest.approx(found[1], rel=1e-3)


def test_coupled_ladder_mode_and_calibration(vehicle):
    pose = IMPULSE_POSE
    modes, f_coupled = coupled_modes(vehicle, pose)
    f_file = modal_analysis(vehicle, pose).ladder_freq_hz
    assert 0.8 * f_file < f_coupled < f_file  # the chassis' compliance in series
    assert len(modes) == 14
    f_fb = fixed_base_frequency(vehicle, pose)
    assert coupled_modes(vehicle, pose, ladder_hz=f_fb)[1] == pytest.approx(f_file, rel=1e-8)


def test_pose_outside_the_ladder_range(vehicle, capsys):
    with pytest.raises(PoseError, match="length_max"):
        check_pose(vehicle, (0.0, 0.5, 40.0, 0.0))
    with pytest.raises(PoseError, match="elevation_max_deg"):
        modal_analysis(vehicle, (0.0, math.radians(80), 20.0, 0.0))
    assert cli.main(["modes", "--vehicle", "alpha", "--pose", "90,45,40,0", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "length_max" in err and "Traceback" not in err
    assert cli.main(["modes", "--quiet"]) == 2
    assert "--vehicle" in capsys.readouterr().err


def test_cli_modes_json(capsys):
    code = cli.main(["modes", "--vehicle", "alpha", "--pose", "90,45,24,90", "--json", "-"])
    out = capsys.readouterr()
    assert code == 0, out.err
    res = json.loads(out.out)
    assert res["command"] == "modes" and res["vehicle"] == "alpha"
    f = [m["freq_hz"] for m in res["modes"]]
    assert f == sorted(f) and set(res["modes"][0]["shape"]) == set(Q_NAMES)
    assert res["ladder_freq_hz"] == pytest.approx(0.786, rel=1e-3)
    assert res["ratio_lowest_chassis_to_ladder"] == pytest.approx(f[0] / res["ladder_freq_hz"])
    assert res["contact"] == {"RR": True, "RL": False, "FR": True, "FL": True}
