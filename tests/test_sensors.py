"""The sensor model (MODEL.md sec. 8): plate weight, rounding, floor, sampling, noise levels."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ladder_fast.io.recording import (
    SENSOR_CHANNELS,
    RecordingError,
    SensorSettings,
    read_recording,
    write_recording,
)
from ladder_fast.io.sensors import (
    noise_by_channel,
    noise_level,
    noise_levels,
    quantize,
    read_sensors,
    residuals,
    rms_by_channel,
    sample_and_hold,
    sample_mask,
    sensor_view,
    synthesize_recording,
)
from ladder_fast.io.vehicles import bundled_recording, bundled_vehicle

SCALE_RES = 98.1  # 10 kg x 9.81 m/s^2
INCL_RES = 4e-5


def settings(**kw) -> SensorSettings:
    base = dict(
        scale_period=1.2,
        scale_resolution_kg=10.0,
        plate_weight=490.0,
        incl_period=0.1,
        incl_resolution=INCL_RES,
        scale_noise=20.0,
        incl_noise=2e-5,
    )
    base.update(kw)
    return SensorSettings(**base)


def y_rows(fo=(0.0, 0.0, 0.0, 0.0), fw=(0.0,) * 4, angles=(0.0,) * 8, n=1) -> np.ndarray:
    return np.tile(np.r_[fo, fw, angles], (n, 1)).astype(float)


def is_multiple(values: np.ndarray, step: float) -> bool:
    values = values[~np.isnan(values)]
    return bool(np.all(np.abs(values / step - np.round(values / step)) < 1e-9))


def test_scale_resolution_is_resolution_kg_times_g():
    assert settings().scale_resolution == pytest.approx(SCALE_RES, abs=1e-12)


def test_unloaded_outrigger_reads_the_plate_weight_not_zero():
    reading = read_sensors(y_rows(), settings(), noise=False)
    # 490 N rounds to 5 x 98.1 = 490.5 N on every outrigger scale; tyres read 0.
    np.testing.assert_allclose(reading[0, :4], 5 * SCALE_RES)
    np.testing.assert_allclose(reading[0, 4:8], 0.0)


def test_scales_are_floored_at_zero():
    y = y_rows(fo=(-600.0, -400.0, -44.0, 1000.0), fw=(-500.0, -48.0, 48.0, 12000.0))
    reading = read_sensors(y, settings(), noise=False)
    # FO: -600 + 490 = -110 -> rounds to -98.1 -> floor 0; -400 + 490 = 90 -> 98.1;
    # -44 + 490 = 446 -> 490.5 (446 / 98.1 = 4.55); 1490 -> 15 x 98.1 = 1471.5.
    np.testing.assert_allclose(reading[0, :4], [0.0, SCALE_RES, 5 * SCALE_RES, 15 * SCALE_RES])
    # FW: -500 -> 0; -48 rounds to -0 -> 0; 48 -> 0 (48 < 49.05); 12000 -> 122 x 98.1.
    np.testing.assert_allclose(reading[0, 4:8], [0.0, 0.0, 0.0, 122 * SCALE_RES])
    assert np.all(reading[:, :8] >= 0)


def test_readings_are_multiples_of_the_resolutions():
    rng = np.random.default_rng(3)
    y = np.column_stack([rng.uniform(-2e3, 6e4, (500, 8)), rng.normal(0, 5e-3, (500, 8))])
    reading = read_sensors(y, settings(), rng=rng)
    assert is_multiple(reading[:, :8], SCALE_RES)
    assert is_multiple(reading[:, 8:], INCL_RES)


def test_quantize_rounds_to_nearest_multiple():
    np.testing.assert_allclose(
        quantize([49.0, 49.1, 147.0, -49.1], SCALE_RES), [0, 98.1, 98.1, -98.1]
    )


def test_noise_level_formula():
    s = settings()
    expected_scale = math.sqrt(20.0**2 + SCALE_RES**2 / 12)
    expected_incl = math.sqrt(2e-5**2 + INCL_RES**2 / 12)
    assert expected_scale == pytest.approx(34.669, abs=1e-3)
    levels = noise_levels(s)
    np.testing.assert_allclose(levels[:8], expected_scale)
    np.testing.assert_allclose(levels[8:], expected_incl)
    assert noise_level(0.0, 1.0) == pytest.approx(1 / math.sqrt(12))
    by_name = noise_by_channel(s)
    assert list(by_name) == list(SENSOR_CHANNELS)
    assert by_name["FO_RR"] == pytest.approx(expected_scale)
    assert by_name["psi4"] == pytest.approx(expected_incl)


def test_noise_levels_need_the_noise():
    with pytest.raises(ValueError, match="noise levels unknown"):
        noise_levels(settings(scale_noise=None))


def test_noise_level_matches_simulated_readings():
    """The spread of readings about the true value is what noise_levels says (within 3 %)."""
    rng = np.random.default_rng(7)
    n = 40000
    y = np.column_stack([rng.uniform(2e3, 5e4, (n, 8)), rng.uniform(-5e-3, 5e-3, (n, 8))])
    s = settings()
    err = read_sensors(y, s, rng=rng) - sensor_view(y, s)
    np.testing.assert_allclose(err.std(axis=0), noise_levels(s), rtol=0.03)
    np.testing.assert_allclose(err.mean(axis=0) / noise_levels(s), 0.0, atol=0.03)


def test_noise_is_reproducible_with_a_seed():
    y = y_rows(fo=(1e4,) * 4, fw=(1e4,) * 4, n=50)
    a = read_sensors(y, settings(), rng=12)
    b = read_sensors(y, settings(), rng=np.random.default_rng(12))
    c = read_sensors(y, settings(), rng=13)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_sensor_view_adds_plate_and_floors():
    y = y_rows(fo=(-1000.0, 0.0, 100.0, 2e4), fw=(-5.0, 0.0, 1e4, 2e4), angles=(-1e-3,) * 8)
    view = sensor_view(y, settings())
    np.testing.assert_allclose(view[0, :4], [0.0, 490.0, 590.0, 20490.0])
    np.testing.assert_allclose(view[0, 4:8], [0.0, 0.0, 1e4, 2e4])
    np.testing.assert_allclose(view[0, 8:], -1e-3)  # angles untouched, negative allowed
    np.testing.assert_allclose(sensor_view(y, 490.0), view)


def test_sample_mask_matches_the_shared_pattern():
    t = np.round(np.arange(0, 360.05, 0.1), 3)
    mask = sample_mask(t, 1.2, phase=0.2)
    rows = np.flatnonzero(mask)
    assert rows[:3].tolist() == [2, 14, 26]
    assert np.all(np.diff(rows) == 12)
    assert sample_mask(t, 0.02).all()  # a sensor faster than the logger fills every tick
    assert sample_mask(t, 0.1).all()


def test_sample_and_hold_holds_the_last_value():
    t_src = np.array([0.0, 1.0, 2.0])
    v = np.array([[10.0], [20.0], [30.0]])
    out = sample_and_hold(t_src, v, np.array([0.0, 0.5, 1.0, 1.999, 2.0, 5.0]))
    assert out[:, 0].tolist() == [10, 10, 20, 20, 30, 30]
    with pytest.raises(ValueError, match="before the first"):
        sample_and_hold(t_src, v, np.array([-1.0]))


def _sweep_inputs(n=361, dt=0.1):
    t = np.round(np.arange(n) * dt, 6)
    theta = np.radians(2.0) * t
    poses = np.column_stack([theta, np.full(n, 0.96), np.full(n, 29.0), np.full(n, 180.0)])
    y = np.zeros((n, 16))
    y[:, :4] = np.maximum(0.0, 2e4 + 3e4 * np.cos(theta[:, None] + [2.4, -2.4, 0.8, -0.8]))
    # Readings spread as noise_levels says when the true value moves across the rounding grid.
    y[:, 4:8] = 1.5e4 + 3e3 * np.sin(theta[:, None] + np.arange(4))
    y[:, 8:] = 2e-3 * np.sin(theta)[:, None]
    return t, poses, y


def test_synthesize_recording_cells_and_values(tmp_path):
    t, poses, y = _sweep_inputs()
    s = settings()
    rec = synthesize_recording("synth", t, poses, y, s, scale_phase=0.2, noise=False)
    scale_rows = np.flatnonzero(rec.has_value[:, 0])
    assert scale_rows[:3].tolist() == [2, 14, 26]
    assert rec.has_value[:, 8:].all()
    assert np.isnan(rec.ladder_strain).all()
    assert is_multiple(rec.y[:, :8], SCALE_RES) and is_multiple(rec.y[:, 8:], INCL_RES)
    # Without noise a reading is the sensor view rounded: off by at most half a step.
    res = residuals(rec, y)
    assert np.nanmax(np.abs(res[:, :8])) <= SCALE_RES / 2 + 1e-9
    assert np.nanmax(np.abs(res[:, 8:])) <= INCL_RES / 2 + 1e-12
    # Unloaded outriggers read the plate weight.
    unloaded = (y[:, :4] == 0) & rec.has_value[:, :4]
    assert unloaded.any()
    np.testing.assert_allclose(rec.y[:, :4][unloaded], 5 * SCALE_RES)
    # It is a valid recording: it writes and reads back.
    path, _ = write_recording(rec, tmp_path / "synth.csv.gz")
    back = read_recording(path)
    np.testing.assert_allclose(back.data, rec.data, rtol=1e-6, atol=5e-7)


def test_synthesize_with_noise_gives_rms_at_the_noise_level():
    t, poses, y = _sweep_inputs(n=6001)
    s = settings()
    rec = synthesize_recording("noisy", t, poses, y, s, rng=5)
    rms = rms_by_channel(residuals(rec, y))
    level = noise_by_channel(s)
    for key in SENSOR_CHANNELS:
        # FO channels sit at the floor while unloaded; their spread there is smaller.
        low = 0.6 if key.startswith("FO") else 0.85
        assert low * level[key] < rms[key] < 1.15 * level[key], key
    again = synthesize_recording("noisy", t, poses, y, s, rng=5)
    np.testing.assert_array_equal(rec.data, again.data)


def test_synthesize_samples_and_holds_a_finer_model_grid():
    t_y = np.round(np.arange(0, 4.0001, 0.001), 6)
    y = np.zeros((len(t_y), 16))
    y[:, 4] = 1000.0 * t_y  # a ramp on FW_RR
    y[:, 8] = 1e-3 * t_y
    t = np.round(np.arange(0, 4.0001, 0.1), 6)
    poses = np.column_stack([np.zeros(len(t)), np.full(len(t), 0.5), np.full(len(t), 20.0),
                             np.zeros(len(t))])  # fmt: skip
    s = settings(scale_noise=0.0, incl_noise=0.0, scale_period=1.0, incl_period=0.1)
    rec = synthesize_recording(
        "fine", t, poses, y, s, t_y=t_y, scale_phase=0.05, incl_sample_period=0.02, noise=False
    )
    rows = np.flatnonzero(rec.has_value[:, 4])
    # Samples at 0.05, 1.05, 2.05, 3.05 s land on the next ticks 0.1, 1.1, 2.1, 3.1 s and hold
    # the value at the sample instant (50, 1050, ... N rounded to 98.1).
    np.testing.assert_allclose(rec.t[rows], [0.1, 1.1, 2.1, 3.1])
    np.testing.assert_allclose(rec.y[rows, 4], quantize(1000.0 * (rec.t[rows] - 0.05), SCALE_RES))
    np.testing.assert_allclose(rec.y[:, 8], quantize(1e-3 * rec.t, INCL_RES), atol=1e-12)


def test_synthesize_logs_the_strain_with_the_inclinometers():
    t, poses, y = _sweep_inputs(n=50)
    strain = 10.0 * np.sin(t)
    s = settings(scale_noise=0.0, incl_noise=0.0, incl_period=0.1)
    rec = synthesize_recording("s", t, poses, y, s, test="impulse", strain=strain, noise=False)
    np.testing.assert_allclose(rec.ladder_strain, np.round(strain, 2), atol=1e-9)


def test_shared_readings_follow_the_sensor_model(shared_recording_path):
    """Every reading in the shared files is a multiple of its resolution; scales never < 0."""
    rec = read_recording(shared_recording_path)
    assert is_multiple(rec.y[:, :8], rec.sensors.scale_resolution)
    assert is_multiple(rec.y[:, 8:], rec.sensors.incl_resolution)
    assert np.nanmin(rec.y[:, :8]) >= 0
    # An outrigger scale always carries its plate (~490 N): never below 490 - 3 sigma - step.
    assert np.nanmin(rec.y[:, :4]) >= rec.sensors.plate_weight - 3 * 20.0 - SCALE_RES


def test_settings_from_vehicle_and_sidecar():
    import tomllib

    doc = tomllib.loads(bundled_vehicle("alpha").read_text())
    s = SensorSettings.from_vehicle(doc["sensors"], incl_log_period=0.1)
    assert (s.scale_noise, s.incl_noise, s.incl_period, s.plate_weight) == (20.0, 2e-5, 0.1, 490.0)
    rec = read_recording(bundled_recording("alpha_sweep_clean"))
    merged = rec.sensors.with_vehicle_noise(doc["sensors"])
    assert merged.scale_period == rec.sensors.scale_period and merged.scale_noise == 20.0
    with pytest.raises(RecordingError, match="sensors.incl_noise"):
        rec.sensors.with_vehicle_noise({"scale_noise": 20.0})
