"""Periodic approximations of sweep recordings: floor, directions, offsets, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ladder_fast.io.preprocess import (
    DEFAULT_ORDER,
    PreprocessError,
    approximate_sweep,
    estimate_offsets,
    fourier_basis,
    sweep_directions,
)
from ladder_fast.io.recording import Recording, SensorSettings, read_recording
from ladder_fast.io.sensors import noise_levels, sensor_view
from ladder_fast.model import sim
from ladder_fast.names import SENSOR_CHANNELS

PLATE = 490.0


def settings(**kw) -> SensorSettings:
    base = dict(
        scale_period=1.2,
        scale_resolution_kg=10.0,
        plate_weight=PLATE,
        incl_period=0.1,
        incl_resolution=4e-5,
        scale_noise=20.0,
        incl_noise=2e-5,
    )
    base.update(kw)
    return SensorSettings(**base)


def sweep_columns(rate_deg: float = 2.0, dt: float = 0.1, turns_back: bool = True) -> dict:
    """Pose columns of a sweep 0 -> 360 (-> 0) deg at rate_deg deg/s, logged every dt s."""
    t_half = 360.0 / rate_deg
    t = np.arange(0.0, (2 if turns_back else 1) * t_half + dt / 2, dt)
    deg = np.where(t <= t_half, rate_deg * t, 360.0 - rate_deg * (t - t_half))
    return {
        "t": t,
        "theta": np.radians(deg),
        "alpha": np.full(len(t), math.radians(55)),
        "L": np.full(len(t), 29.0),
        "payload": np.full(len(t), 180.0),
        "alpha_rate_cmd": np.zeros(len(t)),
    }


def made_up_recording(noise: bool = True, seed: int = 0, **kw) -> tuple[Recording, dict]:
    """A sweep whose channels are known functions of theta: FO_RR lifts off over a third of the
    turn, the rest are smooth; the scales sample every 12th row, as the real ones do."""
    cols = sweep_columns(**kw)
    th = cols["theta"]
    rng = np.random.default_rng(seed)
    truth = {}
    for i, key in enumerate(SENSOR_CHANNELS):
        if key.startswith("FO"):
            force = np.maximum(0.0, 8000.0 + 30000.0 * np.cos(th + i))
            truth[key] = force + PLATE  # as the scale reads it
        elif key.startswith("FW"):
            truth[key] = 15000.0 + 3000.0 * np.sin(th + i) + 500.0 * np.cos(2 * th)
        else:
            truth[key] = 3e-3 * np.sin(th + 0.3 * i) + 4e-4 * np.cos(3 * th)
    columns = dict(cols)
    scale_rows = np.zeros(len(th), dtype=bool)
    scale_rows[3::12] = True
    for key, value in truth.items():
        sd, res = (20.0, 98.1) if key.startswith("F") else (2e-5, 4e-5)
        v = value + (rng.normal(0.0, sd, len(th)) if noise else 0.0)
        v = np.round(v / res) * res
        if key.startswith("F"):
            v = np.where(scale_rows, np.maximum(v, 0.0), np.nan)
        columns[key] = v
    rec = Recording.from_columns("made_up", columns, settings(), vehicle="alpha", test="sweep")
    return rec, truth


@pytest.fixture(scope="module")
def clean(shared_dir):
    return read_recording(shared_dir / "recordings" / "alpha_sweep_clean.json")


@pytest.fixture(scope="module")
def vehicle(shared_dir):
    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


def test_fourier_basis_columns():
    th = np.array([0.0, 0.5, 2.0])
    a = fourier_basis(th, 2)
    assert a.shape == (3, 5)
    np.testing.assert_allclose(a[:, 0], 1.0)
    np.testing.assert_allclose(a[:, 3], np.cos(2 * th))
    np.testing.assert_allclose(a[:, 4], np.sin(2 * th))


def test_directions_of_a_sweep_there_and_back():
    rec, _ = made_up_recording(noise=False)
    d = sweep_directions(rec)
    half = len(rec) // 2
    assert np.all(d[: half - 1] == 1) and np.all(d[half + 1 :] == -1)


def test_made_up_sweep_is_recovered_to_the_noise():
    rec, truth = made_up_recording(noise=True)
    approx = approximate_sweep(rec, order=8)
    assert approx.directions == (1, -1)
    assert approx.values.shape == (2, 36, 16)  # both turn directions kept apart, 10 deg grid
    grid = approx.theta
    for key, value in truth.items():
        i = SENSOR_CHANNELS.index(key)
        exact = np.interp(grid, rec.theta[: len(rec) // 2], value[: len(rec) // 2])
        sd = 34.6 if key.startswith("F") else 2.3e-5
        err = approx.values[:, :, i] - exact[None, :]
        # the approximation averages the noise: well below one sample's noise
        assert np.sqrt(np.mean(err**2)) < 0.5 * sd, key


def test_plate_weight_floor_is_exact_and_unbiased():
    rec, truth = made_up_recording(noise=False)
    approx = approximate_sweep(rec, order=8)
    i = 0  # FO_RR: unloaded over about a third of the turn
    exact = np.interp(approx.theta, rec.theta[: len(rec) // 2], truth["FO_RR"][: len(rec) // 2])
    on_floor = exact <= PLATE + 1e-9
    assert on_floor.sum() >= 8
    np.testing.assert_array_equal(approx.values[0, on_floor, i], PLATE)  # reads the plate
    loaded = exact > PLATE + 2000.0
    # with the floor handled the series follows the loaded part (rounding to 98.1 N only)
    assert np.max(np.abs(approx.values[0, loaded, i] - exact[loaded])) < 60.0
    # unloaded where 8000 + 30000 cos < 0: 1 - 2 arccos(-0.267) / 2 pi = 0.414 of the turn
    assert approx.floor_fraction[0, i] == pytest.approx(0.414, abs=0.02)
    # a plain fit through the floor samples would be far off near the lift-off
    th = rec.theta[~np.isnan(rec["FO_RR"])]
    yv = rec["FO_RR"][~np.isnan(rec["FO_RR"])]
    a = fourier_basis(th, 8)
    naive = fourier_basis(approx.theta, 8) @ np.linalg.lstsq(a, yv, rcond=None)[0]
    assert np.max(np.abs(naive[loaded] - exact[loaded])) > 300.0


def test_clean_recording_fit_quality(clean, vehicle, keys):
    sensors = clean.sensors.with_vehicle_noise(vehicle.sensors)
    sigma = noise_levels(sensors)
    approx = approximate_sweep(clean, noise=sigma)
    assert approx.order == DEFAULT_ORDER
    assert approx.n_samples[:, :8].min() == 150 and approx.n_samples[:, 8:].min() >= 1800
    # residual of the samples about the approximation: the noise plus truncation near kinks
    ratio = approx.rms_residual / sigma[None, :]
    assert np.all(ratio < 2.5) and np.median(ratio) < 1.6
    # the floor share agrees with the model's contact pattern at the true stiffness
    p_true = np.array(keys["alpha_sweep_clean"]["p_true"])
    contact = sim.simulate_static(vehicle, approx.poses(), p_true).contact
    for m in range(4):
        assert abs(approx.floor_fraction[:, m].mean() - (1 - contact[:, m].mean())) < 0.06


def test_offsets_default_off_and_estimated_against_a_model(shared_dir, vehicle, keys):
    rec = read_recording(shared_dir / "recordings" / "alpha_sweep_incl_offset.json")
    approx = approximate_sweep(rec)
    assert np.all(approx.offsets == 0.0)  # a real offset stays in the data by default
    p_true = np.array(keys["alpha_sweep_incl_offset"]["p_true"])
    view = sensor_view(sim.simulate_static(vehicle, approx.poses(), p_true).y, rec.sensors)
    est = estimate_offsets(approx, view)
    effect = keys["alpha_sweep_incl_offset"]["effects"][0]
    assert est[effect["channel"]] == pytest.approx(effect["value"], abs=1.5e-5)
    others = [abs(v) for k, v in est.items() if k != effect["channel"]]
    assert max(others) < 1.5e-5
    corrected = approx.with_offsets({effect["channel"]: est[effect["channel"]]})
    i = SENSOR_CHANNELS.index(effect["channel"])
    assert corrected.offsets[i] == pytest.approx(est[effect["channel"]])
    np.testing.assert_allclose(
        corrected.values[:, :, i], approx.values[:, :, i] - est[effect["channel"]]
    )


def _sub(rec: Recording, keep: np.ndarray, name: str, test: str = "sweep") -> Recording:
    return Recording(
        name=name, vehicle="alpha", test=test, sensors=rec.sensors, data=rec.data[keep]
    )


def test_bad_input_table(clean, shared_dir):
    n = len(clean)
    alpha_varies = clean.data.copy()
    alpha_varies[:, 2] += np.linspace(0.0, 0.05, n)
    still = clean.data.copy()
    still[:, 1] = 0.3
    cases = [
        (
            "not a sweep",
            read_recording(shared_dir / "recordings" / "alpha_liftoff_p120.json"),
            {},
            "not a sweep recording (test = 'liftoff')",
        ),
        ("not a full turn", _sub(clean, clean.theta < np.radians(270), "part"), {}, "full turn"),
        (
            "one direction short",
            _sub(clean, (np.arange(n) < n // 2) | (clean.theta > np.radians(200)), "short"),
            {},
            "theta decreasing covers only",
        ),
        (
            "too few samples",  # 20 deg/s: 15 samples of each scale per direction
            made_up_recording(rate_deg=20.0)[0],
            {},
            "too few samples in channel FO_RR: 15 with theta increasing",
        ),
        ("order too high", clean, {"order": 40}, "order 40 needs at least 243"),
        (
            "alpha varies",
            Recording(
                name="a", vehicle="alpha", test="sweep", sensors=clean.sensors, data=alpha_varies
            ),
            {},
            "alpha varies",
        ),
        (
            "theta still",
            Recording(name="s", vehicle="alpha", test="sweep", sensors=clean.sensors, data=still),
            {},
            "theta does not move",
        ),
        ("bad grid", clean, {"grid_step_deg": 0.0}, "grid step"),
    ]
    for label, rec, kw, expected in cases:
        with pytest.raises(PreprocessError) as err:
            approximate_sweep(rec, **kw)
        assert expected in str(err.value), (label, str(err.value))
        assert "\n" not in str(err.value)


def test_error_names_the_file(shared_dir):
    rec = read_recording(shared_dir / "recordings" / "alpha_liftoff_p120.json")
    with pytest.raises(PreprocessError, match="alpha_liftoff_p120.csv"):
        approximate_sweep(rec)
