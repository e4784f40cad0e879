"""Periodic approximations of quasi-static sweep recordings (paper sec. 3.1, eqs. 25-27)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..names import INCL_CHANNELS, OUTRIGGER_CHANNELS, SCALE_CHANNELS, SENSOR_CHANNELS
from .recording import Recording

__all__ = [
    "DEFAULT_GRID_STEP_DEG",
    "DEFAULT_ORDER",
    "MAX_GAP_DEG",
    "MIN_SAMPLES_PER_COEFFICIENT",
    "PreprocessError",
    "SweepApproximation",
    "approximate_sweep",
    "estimate_offsets",
    "fourier_basis",
    "sweep_directions",
]

#: Default (and largest automatic) order N of the Fourier series in theta (2N + 1
#: coefficients per channel).
DEFAULT_ORDER = 16
#: The automatic order is never below this: fewer samples are "too few samples".
MIN_ORDER = 4
#: Default step of the theta grid on which the approximations are evaluated (deg).
DEFAULT_GRID_STEP_DEG = 10.0
#: A direction of a sweep must sample theta with no gap larger than this (deg).
MAX_GAP_DEG = 10.0
#: A channel needs at least this many samples per Fourier coefficient in each direction.
MIN_SAMPLES_PER_COEFFICIENT = 3
#: A run of one turn direction shorter than this (deg) is settling, not part of the sweep.
MIN_TRAVEL_DEG = 30.0
# Tolerances on the quantities a sweep holds constant (rad, m, kg).
_POSE_TOLERANCE = {"alpha": 1e-3, "L": 1e-3, "payload": 0.5}
_N_OUT = len(OUTRIGGER_CHANNELS)
_N_SCALE = len(SCALE_CHANNELS)
_DIRECTION_NAMES = {1: "increasing", -1: "decreasing"}


class PreprocessError(InputError):
    """A recording that cannot be approximated; the message names the recording and channel."""


def fourier_basis(theta: np.ndarray, order: int) -> np.ndarray:
    """(n, 2 order + 1) basis [1, cos theta, sin theta, ..., cos N theta, sin N theta]."""
    theta = np.asarray(theta, dtype=np.float64)
    j = np.arange(1, order + 1)
    arg = theta[:, None] * j[None, :]
    out = np.empty((len(theta), 2 * order + 1))
    out[:, 0] = 1.0
    out[:, 1::2] = np.cos(arg)
    out[:, 2::2] = np.sin(arg)
    return out


def _smoothness_weights(order: int) -> np.ndarray:
    """Penalty weights j^2 per coefficient (0 for the constant): a faint curvature penalty."""
    j = np.repeat(np.arange(1, order + 1), 2).astype(np.float64)
    w: np.ndarray = np.r_[0.0, j**2]
    return w


def _ridge_lstsq(a: np.ndarray, b: np.ndarray, penalty: np.ndarray) -> np.ndarray:
    """argmin |a c - b|^2 + sum penalty c^2 (normal equations: the Fourier columns are nearly
    orthogonal on a sweep's samples, so their Gram matrix is well conditioned). einsum, not
    BLAS: multithreaded BLAS on such small products is slower on a busy 2-core machine."""
    gram = np.einsum("ni,nj->ij", a, a)
    gram[np.diag_indices_from(gram)] += penalty
    return np.linalg.solve(gram, np.einsum("ni,n->i", a, b))


@dataclass
class _FloorFit:
    coefficients: np.ndarray
    on_floor: np.ndarray  # (n,) bool: samples the fitted approximation puts on the floor
    iterations: int


def _fit_with_floor(
    a: np.ndarray, y: np.ndarray, floor: float, margin: float, penalty: np.ndarray
) -> _FloorFit:
    """Fit F = a c so that max(floor, F) matches y (the outrigger scales' plate-weight floor).

    A sample clearly above the floor (y > floor + margin) says F = y; any other sample says
    only that F <= y there (on the floor the series is free to go below the plate weight). So
    the objective is sum_loaded (F - y)^2 + sum_rest max(F - y, 0)^2 (+ the faint penalty):
    convex, minimised by semismooth Newton (least squares on the loaded samples and the rest
    where F exceeds y, with a backtracking line search) in a few iterations. A plain fit of all
    samples would pull F up to the plate weight and bias it near lift-off.
    """
    loaded = y > floor + margin
    if loaded.sum() < a.shape[1]:
        raise PreprocessError("too few loaded samples")

    def objective(c: np.ndarray) -> float:
        r = a @ c - y
        r = np.where(loaded, r, np.maximum(r, 0.0))
        return float(r @ r + penalty @ (c * c))

    c = _ridge_lstsq(a[loaded], y[loaded], penalty)
    value = objective(c)
    active = loaded.copy()
    full_step = False
    iteration = 0
    while iteration < 100:
        iteration += 1
        new_active = loaded | (a @ c > y)
        if full_step and np.array_equal(new_active, active):
            break  # c solves the least squares of its own active set: the minimum
        active = new_active
        target = _ridge_lstsq(a[active], y[active], penalty)
        step, t = target - c, 1.0
        while t > 1e-6:
            trial = c + t * step
            trial_value = objective(trial)
            if trial_value <= value:
                c, value = trial, trial_value
                break
            t *= 0.5
        else:
            break  # no descent left
        full_step = t == 1.0
    return _FloorFit(c, (a @ c) <= floor, iteration)


@dataclass
class SweepApproximation:
    """The periodic approximations of one sweep recording, evaluated on a theta grid.

    `values[d, k, i]` is the approximation of channel i (order of `SENSOR_CHANNELS`) in turn
    direction `directions[d]` (+1: theta increasing, -1: decreasing) at `theta[k]` (rad), in
    the units the sensors read: the outrigger channels include the plate weight and never go
    below `fo_min` (N). `coefficients[d, i]` are the Fourier coefficients (basis of
    `fourier_basis`); `offsets` (16) have been subtracted from the readings before fitting
    (zero unless given). `n_samples[d, i]` counts the samples fitted, `rms_residual[d, i]` the
    RMS of samples minus approximation, `floor_fraction[d, m]` the share of outrigger m's
    samples the fit puts on the floor. alpha (rad), L (m), payload (kg) are the sweep's pose.
    """

    recording: str
    vehicle: str
    alpha: float
    L: float  # noqa: N815 - the model's name for the ladder length
    payload: float
    order: int
    directions: tuple[int, ...]
    theta: np.ndarray
    values: np.ndarray
    coefficients: np.ndarray
    fo_min: np.ndarray
    offsets: np.ndarray
    n_samples: np.ndarray
    rms_residual: np.ndarray
    floor_fraction: np.ndarray
    notes: list[str] = field(default_factory=list)

    @property
    def direction_names(self) -> list[str]:
        return [_DIRECTION_NAMES[d] for d in self.directions]

    def poses(self, theta: np.ndarray | None = None) -> np.ndarray:
        """(m, 4) static poses theta, alpha, L, payload of the grid (or of the given theta)."""
        th = self.theta if theta is None else np.asarray(theta, dtype=np.float64)
        return np.column_stack(
            [
                th,
                np.full(len(th), self.alpha),
                np.full(len(th), self.L),
                np.full(len(th), self.payload),
            ]
        )

    def evaluate(self, theta: np.ndarray, direction: int = 1) -> np.ndarray:
        """(n, 16) approximations at any swing angles (rad) for one turn direction (+1 or -1)."""
        if direction not in self.directions:
            raise ValueError(f"{self.recording}: no {direction:+d} direction in this sweep")
        d = self.directions.index(direction)
        out = (
            fourier_basis(np.asarray(theta, dtype=np.float64), self.order) @ self.coefficients[d].T
        )
        out[:, :_N_OUT] = np.maximum(out[:, :_N_OUT], self.fo_min[None, :])
        approx: np.ndarray = out
        return approx

    def with_offsets(self, offsets: Mapping[str, float] | np.ndarray) -> SweepApproximation:
        """A copy with further channel offsets subtracted (e.g. from `estimate_offsets`)."""
        extra = _offset_vector(offsets)
        coef = self.coefficients.copy()
        coef[:, :, 0] -= extra[None, :]
        values = self.values - extra[None, None, :]
        return dataclasses.replace(
            self, coefficients=coef, values=values, offsets=self.offsets + extra
        )


def _offset_vector(offsets: Mapping[str, float] | np.ndarray | None) -> np.ndarray:
    out = np.zeros(len(SENSOR_CHANNELS))
    if offsets is None:
        return out
    if isinstance(offsets, Mapping):
        for key, value in offsets.items():
            if key not in SENSOR_CHANNELS:
                raise PreprocessError(f"offset for unknown channel {key!r}")
            out[SENSOR_CHANNELS.index(key)] = float(value)
        return out
    arr = np.asarray(offsets, dtype=np.float64)
    if arr.shape != out.shape:
        raise PreprocessError(f"offsets must have shape (16,), got {arr.shape}")
    return arr.copy()


def _where(rec: Recording) -> str:
    """The recording's file for messages (its name when built in memory)."""
    return str(rec.path) if rec.path is not None else f"recording {rec.name!r}"


def sweep_directions(rec: Recording) -> np.ndarray:
    """(n,) turn direction of every row: +1 theta increasing, -1 decreasing.

    Rows where theta stands still take the direction of the motion before them (at the start,
    of the first motion). Raises PreprocessError if theta never moves.
    """
    theta = np.asarray(rec.theta, dtype=np.float64)
    step = np.diff(theta)
    moving = np.abs(step) > 1e-9
    if not moving.any():
        raise PreprocessError(
            f"{_where(rec)}: not a sweep: the swing angle theta does not move "
            f"(it stays at {math.degrees(theta[0]):.2f} deg)"
        )
    sign = np.where(moving, np.sign(step), 0.0)
    # forward-fill the last motion over pauses, back-fill the start
    idx = np.where(moving, np.arange(len(step)), -1)
    np.maximum.accumulate(idx, out=idx)
    first = int(np.argmax(moving))
    idx[idx < 0] = first
    row_step = sign[idx]
    direction: np.ndarray = np.r_[row_step, row_step[-1]].astype(int)
    return direction


def _check_sweep(rec: Recording) -> None:
    if rec.test != "sweep":
        raise PreprocessError(
            f"{_where(rec)}: not a sweep recording (test = {rec.test!r}); the periodic "
            "approximation and the identification need a sweep of the swing angle theta "
            "(constant alpha, L, payload; theta through a full turn)"
        )
    for key, tol in _POSE_TOLERANCE.items():
        values = np.asarray(rec[key])
        spread = float(np.ptp(values))
        if spread > tol:
            unit = {"alpha": "rad", "L": "m", "payload": "kg"}[key]
            raise PreprocessError(
                f"{_where(rec)}: not a sweep: {key} varies by {spread:.4g} {unit} (at most {tol:g} "
                f"{unit}; a sweep holds alpha, L and payload constant)"
            )


def _largest_gap(theta: np.ndarray) -> tuple[float, float, float]:
    """(gap, start, end) of the largest circular gap between angles (rad, mod 2 pi)."""
    t = np.sort(np.mod(theta, 2 * np.pi))
    gaps = np.diff(np.r_[t, t[0] + 2 * np.pi])
    k = int(np.argmax(gaps))
    return float(gaps[k]), float(t[k]), float(np.mod(t[k] + gaps[k], 2 * np.pi))


def approximate_sweep(
    rec: Recording,
    *,
    order: int | None = None,
    grid_step_deg: float = DEFAULT_GRID_STEP_DEG,
    fo_min: float | np.ndarray | None = None,
    offsets: Mapping[str, float] | np.ndarray | None = None,
    noise: np.ndarray | None = None,
    max_gap_deg: float = MAX_GAP_DEG,
) -> SweepApproximation:
    """Fourier-series approximation in theta of every channel of a sweep, per turn direction.

    Each channel and direction is fitted by least squares to the cells holding a sample (a
    faint curvature penalty keeps the series tame where samples are sparse). Outrigger forces
    use the plate-weight floor: FO = max(FO_min, Fourier), fitted so that samples on the
    floor do not pull the series (see `_fit_with_floor`). The two turn directions stay
    separate so that hysteresis stays visible.

    order: the Fourier order N; default the largest up to DEFAULT_ORDER (16) that gives every
    channel MIN_SAMPLES_PER_COEFFICIENT samples per coefficient, at least MIN_ORDER (4).
    grid_step_deg: step of the theta grid (default 10 deg).
    fo_min: the floor (N), scalar or per outrigger (4,); default the sidecar's plate weight.
    offsets: known constant offsets per channel ({channel: value} or (16,)) subtracted from
    the readings; default none. A constant inclinometer offset cannot be told from the
    series' own constant without a model: estimate it against a simulation with
    `estimate_offsets` (or `identify(..., estimate_offsets=True)`). It is off by default on
    purpose: absorbing offsets silently would hide a real sensor offset from the diagnosis.
    noise: (16,) noise level per channel, used only for the floor margin: a reading counts as
    loaded above FO_min + resolution + 3 noise (default noise: the sensors' scale_noise).

    Raises PreprocessError for a recording that is not a sweep, a direction that does not
    cover a full turn (largest gap in theta over `max_gap_deg`), or a channel with fewer than
    MIN_SAMPLES_PER_COEFFICIENT (2 order + 1) samples in a direction.
    """
    if order is not None and order < 1:
        raise PreprocessError(f"Fourier order must be at least 1, got {order}")
    if not 0 < grid_step_deg <= 45:
        raise PreprocessError(f"grid step must be within (0, 45] deg, got {grid_step_deg}")
    _check_sweep(rec)
    direction = sweep_directions(rec)
    theta = np.asarray(rec.theta, dtype=np.float64)
    y = np.asarray(rec.y, dtype=np.float64) - _offset_vector(offsets)[None, :]
    floor = np.broadcast_to(
        np.asarray(rec.sensors.plate_weight if fo_min is None else fo_min, dtype=np.float64),
        (_N_OUT,),
    ).copy()
    # A reading above floor + margin is surely loaded: one rounding step (a plate can read one
    # step up with noise) plus three noise levels.
    sd = noise[:_N_OUT] if noise is not None else np.full(_N_OUT, rec.sensors.scale_noise or 0.0)
    margin = rec.sensors.scale_resolution + 3.0 * np.maximum(
        sd, 0.25 * rec.sensors.scale_resolution
    )

    dirs: list[int] = []
    notes: list[str] = []
    for d in (1, -1):
        rows = direction == d
        if not rows.any():
            continue
        travel = float(np.sum(np.abs(np.diff(theta[rows]))[np.abs(np.diff(theta[rows])) < 0.5]))
        if math.degrees(travel) < MIN_TRAVEL_DEG:
            if rows.any():
                notes.append(
                    f"{_DIRECTION_NAMES[d]} direction ignored: only {math.degrees(travel):.1f} deg "
                    "of travel"
                )
            continue
        gap, start, end = _largest_gap(theta[rows])
        if math.degrees(gap) > max_gap_deg:
            covered = 360.0 - math.degrees(gap)
            raise PreprocessError(
                f"{_where(rec)}: the sweep does not cover a full turn: theta {_DIRECTION_NAMES[d]} "
                f"covers only {covered:.1f} deg (largest gap {math.degrees(gap):.1f} deg, from "
                f"{math.degrees(start):.1f} to {math.degrees(end):.1f} deg; at most "
                f"{max_gap_deg:g} deg allowed); the periodic approximation needs theta through "
                "a full turn (0 to 360 deg)"
            )
        dirs.append(d)
    if not dirs:
        raise PreprocessError(
            f"{_where(rec)}: not a sweep: theta travels less than {MIN_TRAVEL_DEG} deg"
        )

    counts = np.array(
        [[int(np.sum((direction == d) & ~np.isnan(y[:, i]))) for i in range(16)] for d in dirs]
    )
    if order is None:
        # the largest order up to DEFAULT_ORDER that every channel's samples support
        fewest = int(counts.min())
        order = min(DEFAULT_ORDER, (fewest // MIN_SAMPLES_PER_COEFFICIENT - 1) // 2)
        order = max(order, MIN_ORDER)
    ncoef = 2 * order + 1
    need = MIN_SAMPLES_PER_COEFFICIENT * ncoef
    penalty_shape = _smoothness_weights(order)

    grid = np.radians(np.arange(0.0, 360.0 - 1e-9, grid_step_deg))
    basis_grid = fourier_basis(grid, order)
    nd = len(dirs)
    coef = np.zeros((nd, len(SENSOR_CHANNELS), ncoef))
    values = np.zeros((nd, len(grid), len(SENSOR_CHANNELS)))
    n_samples = np.zeros((nd, len(SENSOR_CHANNELS)), dtype=int)
    rms = np.zeros((nd, len(SENSOR_CHANNELS)))
    floor_fraction = np.zeros((nd, _N_OUT))
    for di, d in enumerate(dirs):
        rows = direction == d
        for i, channel in enumerate(SENSOR_CHANNELS):
            have = rows & ~np.isnan(y[:, i])
            n = int(have.sum())
            if n < need:
                raise PreprocessError(
                    f"{_where(rec)}: too few samples in channel {channel}: {n} with theta "
                    f"{_DIRECTION_NAMES[d]}, the Fourier series of order {order} needs at least "
                    f"{need} ({MIN_SAMPLES_PER_COEFFICIENT} per coefficient; lower the order or "
                    "record a slower sweep)"
                )
            gap, start, _ = _largest_gap(theta[have])
            if math.degrees(gap) > max_gap_deg:
                raise PreprocessError(
                    f"{_where(rec)}: channel {channel} has no samples over {math.degrees(gap):.1f} "
                    f"deg of theta {_DIRECTION_NAMES[d]} (from {math.degrees(start):.1f} deg); "
                    "the periodic approximation needs samples all round"
                )
            a = fourier_basis(theta[have], order)
            b = y[have, i]
            # faint penalty, relative to the data term (a's columns have norm ~ sqrt(n/2))
            penalty = 1e-6 * n * penalty_shape
            if i < _N_OUT:
                try:
                    fit = _fit_with_floor(a, b, floor[i], margin[i], penalty)
                except PreprocessError:
                    raise PreprocessError(
                        f"{_where(rec)}: too few samples in channel {channel} above the plate "
                        f"weight ({floor[i]:g} N) with theta {_DIRECTION_NAMES[d]}: the outrigger "
                        "is unloaded almost all round"
                    ) from None
                c = fit.coefficients
                approx_samples = np.maximum(floor[i], a @ c)
                floor_fraction[di, i] = float(fit.on_floor.mean())
                values[di, :, i] = np.maximum(floor[i], basis_grid @ c)
            else:
                c = _ridge_lstsq(a, b, penalty)
                approx_samples = a @ c
                values[di, :, i] = basis_grid @ c
            coef[di, i] = c
            n_samples[di, i] = n
            rms[di, i] = float(np.sqrt(np.mean((approx_samples - b) ** 2)))
    return SweepApproximation(
        recording=rec.name,
        vehicle=rec.vehicle,
        alpha=float(np.mean(rec.alpha)),
        L=float(np.mean(rec.L)),
        payload=float(np.mean(rec.payload)),
        order=order,
        directions=tuple(dirs),
        theta=grid,
        values=values,
        coefficients=coef,
        fo_min=floor,
        offsets=_offset_vector(offsets),
        n_samples=n_samples,
        rms_residual=rms,
        floor_fraction=floor_fraction,
        notes=notes,
    )


def estimate_offsets(
    approx: SweepApproximation,
    model_view: np.ndarray,
    channels: tuple[str, ...] = INCL_CHANNELS,
) -> dict[str, float]:
    """Constant offset per channel: mean over grid and directions of approximation minus the
    model as the sensors see it (model_view (m, 16) on `approx.theta`). The least-squares
    offset for a given model; only the named channels (default the inclinometers)."""
    model_view = np.asarray(model_view, dtype=np.float64)
    if model_view.shape != (len(approx.theta), len(SENSOR_CHANNELS)):
        raise ValueError(
            f"model_view must have shape ({len(approx.theta)}, 16), got {model_view.shape}"
        )
    diff = approx.values - model_view[None, :, :]
    return {c: float(diff[:, :, SENSOR_CHANNELS.index(c)].mean()) for c in channels}
