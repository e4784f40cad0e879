"""The sensor model of MODEL.md sec. 8: what scales and inclinometers read, and how to compare."""

from __future__ import annotations

import numpy as np

from ..names import INCL_CHANNELS, OUTRIGGER_CHANNELS, SCALE_CHANNELS, SENSOR_CHANNELS
from .recording import COLUMNS, G, Recording, SensorSettings

__all__ = [
    "DEFAULT_STRAIN_NOISE",
    "G",
    "STRAIN_RESOLUTION",
    "SensorSettings",
    "noise_by_channel",
    "noise_level",
    "noise_levels",
    "quantize",
    "read_sensors",
    "residuals",
    "rms_by_channel",
    "sample_and_hold",
    "sample_mask",
    "sensor_view",
    "with_plate_weight",
    "synthesize_recording",
]

_N_OUT = len(OUTRIGGER_CHANNELS)  # FO_* are y[:, :4]
_N_SCALE = len(SCALE_CHANNELS)  # scales are y[:, :8], inclinometers y[:, 8:16]
#: Noise of the ladder strain gauge (MODEL.md sec. 8: about 0.5 um/m) when none is given.
DEFAULT_STRAIN_NOISE = 0.5
#: The strain column is logged with two decimals (um/m).
STRAIN_RESOLUTION = 0.01


def _as_y(y: np.ndarray) -> np.ndarray:
    y = np.asarray(y, dtype=np.float64)
    if y.ndim != 2 or y.shape[1] != len(SENSOR_CHANNELS):
        raise ValueError(f"model outputs y must have shape (n, 16), got {y.shape}")
    return y


def quantize(values: np.ndarray, resolution: float) -> np.ndarray:
    """Round to the nearest multiple of `resolution`."""
    return np.round(np.asarray(values, dtype=np.float64) / resolution) * resolution


def noise_level(noise_std: float, resolution: float) -> float:
    """Standard deviation of a reading about the true value: sqrt(noise^2 + resolution^2 / 12)."""
    return float(np.sqrt(noise_std**2 + resolution**2 / 12.0))


def _noise_stds(sensors: SensorSettings) -> tuple[float, float]:
    if sensors.scale_noise is None or sensors.incl_noise is None:
        raise ValueError(
            "sensor noise levels unknown: take them from the vehicle file "
            "(SensorSettings.with_vehicle_noise(vehicle.sensors))"
        )
    return sensors.scale_noise, sensors.incl_noise


def noise_levels(sensors: SensorSettings) -> np.ndarray:
    """(16,) the spread a reading should show about the model, per channel in y order.

    Scales: sqrt(scale_noise^2 + (resolution_kg g)^2 / 12) in N; inclinometers:
    sqrt(incl_noise^2 + incl_resolution^2 / 12) in rad. Needs the noise levels set.
    """
    scale_noise, incl_noise = _noise_stds(sensors)
    out = np.empty(len(SENSOR_CHANNELS))
    out[:_N_SCALE] = noise_level(scale_noise, sensors.scale_resolution)
    out[_N_SCALE:] = noise_level(incl_noise, sensors.incl_resolution)
    return out


def noise_by_channel(sensors: SensorSettings) -> dict[str, float]:
    """`noise_levels` keyed by channel name."""
    return dict(zip(SENSOR_CHANNELS, noise_levels(sensors).tolist(), strict=True))


def with_plate_weight(y: np.ndarray, plate: float) -> np.ndarray:
    """A copy of model outputs (..., 16 or 17; any leading axes) with the plate weight (N) on the
    outrigger scales: what they weigh, the plate resting on the scale even when the outrigger
    is unloaded. No flooring or rounding (see sensor_view, read_sensors)."""
    out = np.array(y, dtype=np.float64)
    out[..., :_N_OUT] += plate
    return out


def sensor_view(y: np.ndarray, sensors: SensorSettings | float) -> np.ndarray:
    """Model outputs as the sensors see them, without noise or rounding: (n, 16).

    The plate weight is added to the outrigger forces (an unloaded outrigger reads the plate,
    not 0) and the scale channels are floored at 0. `sensors` may be the plate weight in N.
    """
    plate = sensors if isinstance(sensors, int | float) else sensors.plate_weight
    out = with_plate_weight(_as_y(y), plate)
    np.maximum(out[:, :_N_SCALE], 0.0, out=out[:, :_N_SCALE])
    return out


def read_sensors(
    y: np.ndarray,
    sensors: SensorSettings,
    *,
    noise: bool = True,
    rng: np.random.Generator | int | None = None,
) -> np.ndarray:
    """(n, 16) readings of the scales and inclinometers for model outputs y at the same instants.

    Scales: force (+ plate weight under an outrigger) + N(0, scale_noise), rounded to the nearest
    multiple of resolution_kg x g, then never below 0. Inclinometers: angle + N(0, incl_noise),
    rounded to a multiple of incl_resolution. With `noise=False`, or a noise level of None,
    only the rounding applies. `rng` is a numpy Generator or a seed.
    """
    y = _as_y(y)
    out = with_plate_weight(y, sensors.plate_weight)
    if noise:
        gen = np.random.default_rng(rng)
        if sensors.scale_noise:
            out[:, :_N_SCALE] += gen.normal(0.0, sensors.scale_noise, (len(y), _N_SCALE))
        if sensors.incl_noise:
            out[:, _N_SCALE:] += gen.normal(0.0, sensors.incl_noise, (len(y), len(INCL_CHANNELS)))
    out[:, :_N_SCALE] = np.maximum(quantize(out[:, :_N_SCALE], sensors.scale_resolution), 0.0)
    out[:, _N_SCALE:] = quantize(out[:, _N_SCALE:], sensors.incl_resolution)
    return out


def _tolerance(t: np.ndarray) -> float:
    return 1e-9 * max(1.0, float(np.max(np.abs(t)))) if len(t) else 1e-9


def _sample_ticks(t: np.ndarray, period: float, phase: float) -> tuple[np.ndarray, np.ndarray]:
    """(tick index, sample instant) of each tick that receives a sample, latest sample per tick."""
    if period <= 0:
        raise ValueError(f"sampling period must be > 0, got {period}")
    if phase < 0:
        raise ValueError(f"sampling phase must be >= 0, got {phase}")
    if len(t) == 0:
        return np.zeros(0, dtype=np.intp), np.zeros(0)
    tol = _tolerance(t)
    k = np.arange(int(np.floor((t[-1] - t[0] - phase + tol) / period)) + 1)
    instants = t[0] + phase + k * period
    idx = np.searchsorted(t, instants - tol, side="left")
    keep = idx < len(t)
    idx, instants = idx[keep], instants[keep]
    # Several samples between two ticks: the tick holds the latest one.
    last = np.r_[idx[1:] != idx[:-1], True] if len(idx) else np.zeros(0, dtype=bool)
    return idx[last], np.minimum(instants[last], t[idx[last]])


def sample_mask(t: np.ndarray, period: float, phase: float = 0.0) -> np.ndarray:
    """(n,) bool: the logger ticks t that receive a new sample of a sensor with this period.

    The sensor samples at t[0] + phase + k period (s); each sample lands on the first tick at or
    after it (so a sensor faster than the logger fills every tick).
    """
    t = np.asarray(t, dtype=np.float64)
    mask = np.zeros(len(t), dtype=bool)
    mask[_sample_ticks(t, period, phase)[0]] = True
    return mask


def sample_and_hold(t_src: np.ndarray, v_src: np.ndarray, t_query: np.ndarray) -> np.ndarray:
    """Values of v_src (rows at times t_src) held from the last source time at or before t_query."""
    t_src = np.asarray(t_src, dtype=np.float64)
    t_query = np.asarray(t_query, dtype=np.float64)
    v_src = np.asarray(v_src)
    if len(t_src) != len(v_src):
        raise ValueError(f"t_src has {len(t_src)} times but v_src has {len(v_src)} rows")
    if len(t_src) == 0:
        raise ValueError("sample_and_hold needs at least one source sample")
    idx = np.searchsorted(t_src, t_query + _tolerance(t_src), side="right") - 1
    if np.any(idx < 0):
        raise ValueError(
            f"query time {float(t_query[np.argmax(idx < 0)])} is before the first source time "
            f"{float(t_src[0])}"
        )
    held: np.ndarray = v_src[idx]
    return held


def synthesize_recording(
    name: str,
    t: np.ndarray,
    poses: np.ndarray,
    y: np.ndarray,
    sensors: SensorSettings,
    *,
    vehicle: str = "alpha",
    test: str = "sweep",
    t_y: np.ndarray | None = None,
    scale_phase: float = 0.0,
    incl_sample_period: float | None = None,
    strain: np.ndarray | None = None,
    noise: bool = True,
    rng: np.random.Generator | int | None = None,
    notes: str = "synthesised by ladder_fast.sensors.synthesize_recording",
) -> Recording:
    """A recording as the sensors would log a model run.

    t (n,): logger ticks (s). poses (n, 5) or (n, 4): theta, alpha, L, payload[, alpha_rate_cmd]
    as logged at the ticks. y (m, 16): model outputs (MODEL.md sec. 5) at times t_y (default t).
    sensors: the recording's sampling (scale_period, incl_period = logging period of the
    inclinometers, resolutions, plate weight) and the noise levels (None = no noise).

    Scales sample y every scale_period from t[0] + scale_phase (the cell of the first tick at or
    after each sample holds it, the others stay empty). Inclinometers fill the ticks of their
    logging period, each holding the last internal sample (period `incl_sample_period`, default
    the logging instant itself). `strain` (m,) in um/m, if given, is logged with the
    inclinometers (noise sensors.strain_noise, default 0.5 um/m). The model output is held
    (sample-and-hold) from the last t_y at or before each sampling instant.
    """
    t = np.asarray(t, dtype=np.float64)
    n = len(t)
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 2 or poses.shape[0] != n or poses.shape[1] not in (4, 5):
        raise ValueError(f"poses must have shape ({n}, 5) or ({n}, 4), got {poses.shape}")
    y = _as_y(y)
    t_y = t if t_y is None else np.asarray(t_y, dtype=np.float64)
    if len(t_y) != len(y):
        raise ValueError(f"t_y has {len(t_y)} times but y has {len(y)} rows")
    gen = np.random.default_rng(rng)

    readings = np.full((n, len(SENSOR_CHANNELS)), np.nan)
    scale_rows, scale_instants = _sample_ticks(t, sensors.scale_period, scale_phase)
    y_scale = sample_and_hold(t_y, y, scale_instants)
    readings[scale_rows, :_N_SCALE] = read_sensors(y_scale, sensors, noise=noise, rng=gen)[
        :, :_N_SCALE
    ]

    incl_rows, t_incl = _sample_ticks(t, sensors.incl_period, 0.0)
    if incl_sample_period:
        tol = _tolerance(t)
        t_incl = t[0] + np.floor((t_incl - t[0] + tol) / incl_sample_period) * incl_sample_period
    y_incl = sample_and_hold(t_y, y, t_incl)
    readings[incl_rows, _N_SCALE:] = read_sensors(y_incl, sensors, noise=noise, rng=gen)[
        :, _N_SCALE:
    ]

    columns: dict[str, np.ndarray] = {"t": t}
    for i, key in enumerate(("theta", "alpha", "L", "payload", "alpha_rate_cmd")):
        columns[key] = poses[:, i] if i < poses.shape[1] else np.zeros(n)
    for i, key in enumerate(SENSOR_CHANNELS):
        columns[key] = readings[:, i]
    if strain is not None:
        strain = np.asarray(strain, dtype=np.float64)
        if strain.shape != (len(t_y),):
            raise ValueError(f"strain must have shape ({len(t_y)},), got {strain.shape}")
        s = sample_and_hold(t_y, strain, t_incl)
        if noise:
            s = s + gen.normal(0.0, sensors.strain_noise or DEFAULT_STRAIN_NOISE, len(s))
        column = np.full(n, np.nan)
        column[incl_rows] = quantize(s, STRAIN_RESOLUTION)
        columns["ladder_strain"] = column
    assert set(columns) <= set(COLUMNS)
    return Recording.from_columns(name, columns, sensors, vehicle=vehicle, test=test, notes=notes)


def residuals(rec: Recording, y: np.ndarray, sensors: SensorSettings | None = None) -> np.ndarray:
    """(n, 16) measured minus the model as the sensors see it, NaN where a cell has no value.

    y (n, 16) are the model outputs at the recording's rows; `sensors` defaults to the
    recording's own (its plate weight).
    """
    y = _as_y(y)
    if len(y) != len(rec):
        raise ValueError(f"y has {len(y)} rows but recording {rec.name!r} has {len(rec)}")
    r: np.ndarray = rec.y - sensor_view(y, sensors or rec.sensors)
    return r


def rms_by_channel(res: np.ndarray) -> dict[str, float | None]:
    """Root mean square of each channel's residual over the cells holding a value (None if none)."""
    res = np.asarray(res, dtype=np.float64)
    out: dict[str, float | None] = {}
    for i, key in enumerate(SENSOR_CHANNELS):
        col = res[:, i]
        col = col[~np.isnan(col)]
        out[key] = float(np.sqrt(np.mean(col**2))) if col.size else None
    return out
