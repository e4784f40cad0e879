"""Stiffness identification from sweep recordings: the paper's two-run approach (secs. 3.1-3.4)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import differential_evolution, minimize
from scipy.stats import norm

from ..errors import InputError
from ..io.preprocess import (
    DEFAULT_GRID_STEP_DEG,
    PreprocessError,
    SweepApproximation,
    approximate_sweep,
)
from ..io.recording import Recording
from ..io.sensors import noise_levels, with_plate_weight
from ..model import sim
from ..names import INCL_CHANNELS, PARAM_NAMES, SENSOR_CHANNELS

__all__ = [
    "ALL_AT_ONCE_PARAMS",
    "DEFAULT_BOUND_FACTORS",
    "DEFAULT_SEED",
    "METHODS",
    "RUN1_PARAMS",
    "RUN2_PARAMS",
    "IdentificationError",
    "IdentificationResult",
    "Problem",
    "identify",
    "parse_bounds",
    "plot_identification",
]

#: Run 1 (global, differential evolution): the parameters the sensitivity analysis ranks
#: strongest; kT and kB stay at the vehicle file's FEM values, kG at its hard-ground value.
RUN1_PARAMS = ("kL", "kWR", "kWF")
#: Run 2 (local, Nelder-Mead from Run 1's result); kL stays at Run 1's value.
RUN2_PARAMS = ("kT1", "kT2", "kT3", "kB1", "kB2", "kB3", "kWR", "kWF")
#: The one-shot comparison: every parameter but kG (weakest by far) in one global run.
ALL_AT_ONCE_PARAMS = tuple(n for n in PARAM_NAMES if n != "kG")
METHODS = ("two-run", "all-at-once")
#: Default search range around the vehicle file's nominal value: 0.2x .. 5x.
DEFAULT_BOUND_FACTORS = (0.2, 5.0)
#: The seed of differential evolution when none is given: runs are reproducible by default.
DEFAULT_SEED = 0
#: A parameter closer than this to a bound (share of its log-range) is pinned there.
PIN_TOLERANCE = 2e-3
_Z95 = 1.959963984540054
_BAD_COST = 1e12

#: progress(run name, iteration, total iterations or None, best cost so far)
ProgressCallback = Callable[[str, int, "int | None", float], None]


class IdentificationError(InputError):
    """Bad input for an identification (recordings, bounds, options), or an optimum pinned at a
    bound; the message names the recording, parameter or option."""


# ---------------------------------------------------------------------------------------------
# Bounds


def parse_bounds(
    vehicle: sim.Vehicle,
    bounds: Mapping[str, Sequence[float]] | None = None,
    source: str = "bounds",
) -> dict[str, tuple[float, float]]:
    """Search bounds per parameter: DEFAULT_BOUND_FACTORS x nominal, overridden by `bounds`
    ({name: [low, high]} in N/m or N m/rad). Raises IdentificationError naming the key."""
    nominal = dict(zip(PARAM_NAMES, vehicle.nominal_p.tolist(), strict=True))
    lo_f, hi_f = DEFAULT_BOUND_FACTORS
    out = {name: (value * lo_f, value * hi_f) for name, value in nominal.items()}
    if bounds is None:
        return out
    if not isinstance(bounds, Mapping):
        raise IdentificationError(f"{source}: expected an object {{name: [low, high]}}")
    for name, pair in bounds.items():
        if name not in PARAM_NAMES:
            raise IdentificationError(
                f"{source}: key '{name}': unknown parameter (expected one of "
                f"{', '.join(PARAM_NAMES)})"
            )
        ok = isinstance(pair, Sequence) and not isinstance(pair, str) and len(pair) == 2
        if ok:
            ok = all(isinstance(v, int | float) and not isinstance(v, bool) for v in pair)
        if not ok:
            raise IdentificationError(
                f"{source}: key '{name}': expected [low, high] (two numbers), got {pair!r}"
            )
        low, high = float(pair[0]), float(pair[1])
        if not (math.isfinite(low) and math.isfinite(high) and 0 < low < high):
            raise IdentificationError(
                f"{source}: key '{name}': bounds must be finite with 0 < low < high, got "
                f"[{low:g}, {high:g}]"
            )
        out[name] = (low, high)
    return out


# ---------------------------------------------------------------------------------------------
# The problem: recordings, their approximations, the cost


@dataclass
class _Sweep:
    rec: Recording
    approx: SweepApproximation
    grid_poses: np.ndarray  # (m, 4)
    sigma: np.ndarray  # (16,) noise level per channel (sensor model)
    scale: np.ndarray  # (16,) normalisation of the grid cost
    weights: np.ndarray  # (ndir, 16) weight of each direction and channel per grid point
    rows: np.ndarray  # (n,) recording rows holding a sample
    poses: np.ndarray  # (n, 4) their poses
    measured: np.ndarray  # (n, 16) readings (NaN = no sample)
    mask: np.ndarray  # (n, 16) cells holding a reading
    plate: float


class Problem:
    """The identification problem of eqs. 29-30 over one or more sweep recordings.

    The grid cost of parameter sets P (k, 10) is
        J(p) = sum over recordings, turn directions d, channels i, grid angles theta_k of
               w_di (yhat_di(theta_k) - ysim_i(theta_k; p))^2
    with yhat the periodic approximation of the measurement and ysim the static outputs as the
    sensors see them (outrigger forces plus the plate weight). Normalisation `"noise"` (the
    default): w_di = n_di / (N m sigma_i^2), sigma_i the channel's noise level of the sensor
    model, n_di its samples in that direction, N all samples, m the grid size; so J is the mean
    over all samples of the squared residual in noise units (a channel counts by how much it
    measured, and J's curvature is the Fisher information of the samples). `"range"`: sigma_i
    is replaced by the channel's range over the sweep, every channel counting alike (the
    scaling of eq. 40).
    """

    def __init__(
        self,
        vehicle: sim.Vehicle,
        recordings: Sequence[Recording],
        *,
        order: int | None = None,
        grid_step_deg: float = DEFAULT_GRID_STEP_DEG,
        normalise: str = "noise",
        estimate_offsets: bool = False,
        workers: int | None = None,
    ):
        if not recordings:
            raise IdentificationError("identify needs at least one sweep recording")
        if normalise not in ("noise", "range"):
            raise IdentificationError(f"normalise must be 'noise' or 'range', got {normalise!r}")
        self.vehicle = vehicle
        self.workers = workers
        self.normalise = normalise
        self.estimate_offsets = estimate_offsets
        self.sweeps: list[_Sweep] = []
        self.notes: list[str] = []
        total = 0
        approximations = []
        for rec in recordings:
            if rec.vehicle != vehicle.name:
                self.notes.append(
                    f"{rec.name}: recorded on vehicle {rec.vehicle!r}, identified with "
                    f"{vehicle.name!r}"
                )
            sensors = rec.sensors.with_vehicle_noise(vehicle.sensors)
            sigma = noise_levels(sensors)
            approx = approximate_sweep(rec, order=order, grid_step_deg=grid_step_deg, noise=sigma)
            self.notes += [f"{rec.name}: {note}" for note in approx.notes]
            approximations.append((rec, approx, sigma))
            total += int(approx.n_samples.sum())
        for rec, approx, sigma in approximations:
            if normalise == "noise":
                scale = sigma
            else:
                scale = np.ptp(approx.values.reshape(-1, len(SENSOR_CHANNELS)), axis=0)
                scale = np.where(scale > 0, scale, sigma)
            m = len(approx.theta)
            weights = approx.n_samples / (total * m * scale[None, :] ** 2)
            measured = np.asarray(rec.y, dtype=np.float64)
            mask = ~np.isnan(measured)
            rows = np.flatnonzero(mask.any(axis=1))
            self.sweeps.append(
                _Sweep(
                    rec=rec,
                    approx=approx,
                    grid_poses=approx.poses(),
                    sigma=sigma,
                    scale=scale,
                    weights=weights,
                    rows=rows,
                    poses=np.column_stack([rec.theta, rec.alpha, rec.L, rec.payload])[rows],
                    measured=measured[rows],
                    mask=mask[rows],
                    plate=float(rec.sensors.plate_weight),
                )
            )
        self.n_samples = total
        self.evaluations = 0
        incl = [SENSOR_CHANNELS.index(c) for c in INCL_CHANNELS]
        self._incl = np.array(incl)

    @property
    def approximations(self) -> list[SweepApproximation]:
        return [s.approx for s in self.sweeps]

    # -- grid cost (eqs. 29-30) ---------------------------------------------------------------

    def grid_cost(self, p_sets: np.ndarray) -> np.ndarray:
        """(k,) cost J of k parameter sets (k, 10): one batched static-path call per recording.
        A set whose static path fails gets a large cost (it is a poor set, not an error)."""
        p_sets = np.atleast_2d(np.asarray(p_sets, dtype=np.float64))
        cost = np.zeros(len(p_sets))
        bad = np.zeros(len(p_sets), dtype=bool)
        for s in self.sweeps:
            y, ok, _ = sim.static_outputs_batch(
                self.vehicle, s.grid_poses, p_sets, workers=self.workers
            )
            view = with_plate_weight(y, s.plate)
            # residual (k, ndir, m, 16)
            r = s.approx.values[None, :, :, :] - view[:, None, :, :]
            if self.estimate_offsets:
                r[..., self._incl] -= _weighted_offsets(r, s.weights, self._incl)[:, None, None, :]
            cost += np.einsum("kdmi,di->k", r * r, s.weights)
            bad |= ~np.asarray(ok, dtype=bool) | ~np.isfinite(cost)
        self.evaluations += len(p_sets)
        cost[bad] = _BAD_COST
        return cost

    def grid_offsets(self, p: np.ndarray) -> list[dict[str, float]]:
        """The inclinometer offsets (per recording) that the grid cost profiles out at p."""
        out = []
        for s in self.sweeps:
            y, _, _ = sim.static_outputs_batch(self.vehicle, s.grid_poses, p[None, :])
            view = with_plate_weight(y[0], s.plate)
            r = s.approx.values[None, :, :, :] - view[None, None, :, :]
            o = _weighted_offsets(r, s.weights, self._incl)[0]
            out.append(dict(zip(INCL_CHANNELS, o.tolist(), strict=True)))
        return out

    # -- samples: residuals, Jacobian, MAE ----------------------------------------------------

    def sample_residuals(
        self, p: np.ndarray, offsets: np.ndarray | None = None, jacobian: bool = False
    ) -> tuple[np.ndarray, np.ndarray | None, list[np.ndarray]]:
        """Residuals of every reading in noise units, (reading - offset - model view) / sigma,
        at the poses of the samples; with `jacobian`, d r / d ln p (N, 10) from the exact
        static sensitivities. offsets: (n_rec, 8) inclinometer offsets (rad) or None.
        Also returns the simulated outputs y (n, 16) of each recording."""
        res, jac, ys = [], [], []
        for j, s in enumerate(self.sweeps):
            if jacobian:
                sens = sim.static_sensitivity(self.vehicle, s.poses, p)
                y, dy = np.asarray(sens.y), np.asarray(sens.dy_dp)
            else:
                y, dy = np.asarray(sim.simulate_static(self.vehicle, s.poses, p).y), None
            ys.append(y)
            view = with_plate_weight(y, s.plate)
            meas = s.measured.copy()
            if offsets is not None:
                meas[:, self._incl] -= offsets[j][None, :]
            r = (meas - view) / s.sigma[None, :]
            res.append(r[s.mask])
            if dy is not None:
                d = -(dy * p[None, None, :]) / s.sigma[None, :, None]
                jac.append(d[s.mask])
        self.evaluations += len(self.sweeps)
        return np.concatenate(res), (np.concatenate(jac) if jacobian else None), ys

    def offset_jacobian(self) -> np.ndarray:
        """d r / d (offset / sigma) (N, 8 n_rec): -1 on the cells of each inclinometer."""
        blocks = []
        n_rec = len(self.sweeps)
        for j, s in enumerate(self.sweeps):
            cols = np.zeros((*s.mask.shape, 8 * n_rec))
            for c, i in enumerate(self._incl):
                cols[:, i, 8 * j + c] = -1.0
            blocks.append(cols[s.mask])
        return np.concatenate(blocks)

    def mae(self, ys: list[np.ndarray], offsets: np.ndarray | None = None) -> dict[str, float]:
        """The paper's mean absolute error per channel between readings and the simulation at
        the samples' poses (N for forces, rad for angles), over all recordings."""
        total = np.zeros(len(SENSOR_CHANNELS))
        count = np.zeros(len(SENSOR_CHANNELS))
        for j, (s, y) in enumerate(zip(self.sweeps, ys, strict=True)):
            view = with_plate_weight(y, s.plate)
            meas = s.measured.copy()
            if offsets is not None:
                meas[:, self._incl] -= offsets[j][None, :]
            err = np.where(s.mask, np.abs(meas - view), 0.0)
            total += err.sum(axis=0)
            count += s.mask.sum(axis=0)
        return {
            c: (float(total[i] / count[i]) if count[i] else math.nan)
            for i, c in enumerate(SENSOR_CHANNELS)
        }


def _weighted_offsets(r: np.ndarray, weights: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Least-squares constant per inclinometer channel of residuals r (k, ndir, m, 16)."""
    w = weights[:, cols]  # (ndir, 8)
    num = np.einsum("kdmi,di->ki", r[..., cols], w)
    den = w.sum(axis=0) * r.shape[2]
    offsets: np.ndarray = num / den[None, :]
    return offsets


# ---------------------------------------------------------------------------------------------
# Result


@dataclass
class IdentificationResult:
    """What `identify` found.

    p: all 10 parameters (identified and fixed) by name; ci95: {name: (low, high)} for the
    identified ones, from the Fisher information of the samples at the optimum, simultaneous
    (Bonferroni, z_interval) unless interval="marginal"; ci95_marginal: each on its own
    (z = 1.96); fixed: names
    held fixed; mae: per channel, the paper's mean absolute error of the fit (N, rad); cost:
    the grid cost J (eqs. 29-30) at p; runs: one dict per stage {name, method, params
    ({name: value at its end}), evaluations (parameter sets simulated), wall_s, cost}.
    std_rel: standard deviation of ln p (~ relative standard deviation); covariance of ln p in
    the order of `identified`; chi2_reduced: mean squared residual of the samples in noise units
    (about 1 when the model fits to the noise; much larger means the intervals are too narrow);
    offsets: the estimated inclinometer offsets (rad) per recording, when asked for.
    seed: the seed differential evolution ran with (the same seed gives the same numbers).
    Stiffnesses (p, ci95, bounds, runs' params) in N m/rad (kL, kT*, kB*) and N/m (kG, kWR,
    kWF); mae in N (forces) and rad (inclinations); wall_s in s.
    """

    p: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    ci95_marginal: dict[str, tuple[float, float]]
    interval: str
    z_interval: float
    fixed: list[str]
    mae: dict[str, float]
    cost: float
    runs: list[dict[str, Any]]
    method: str
    identified: list[str]
    std_rel: dict[str, float]
    covariance: np.ndarray
    chi2_reduced: float
    n_samples: int
    evaluations: int
    wall_s: float
    offsets: list[dict[str, float]] | None = None
    warnings: list[str] = field(default_factory=list)
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)
    simulated: list[np.ndarray] = field(default_factory=list, repr=False)
    approximations: list[SweepApproximation] = field(default_factory=list, repr=False)
    seed: int = DEFAULT_SEED

    @property
    def p_vector(self) -> np.ndarray:
        return np.array([self.p[n] for n in PARAM_NAMES])

    def to_json(self) -> dict[str, Any]:
        """The keys of INTERFACE.md (p, ci95, fixed, mae, cost, runs) and a few more."""
        return {
            "method": self.method,
            "seed": self.seed,
            "p": dict(self.p),
            "ci95": {k: [lo, hi] for k, (lo, hi) in self.ci95.items()},
            "ci95_marginal": {k: [lo, hi] for k, (lo, hi) in self.ci95_marginal.items()},
            "interval": self.interval,
            "z_interval": self.z_interval,
            "fixed": list(self.fixed),
            "mae": dict(self.mae),
            "cost": self.cost,
            "runs": [dict(r) for r in self.runs],
            "std_rel": dict(self.std_rel),
            "chi2_reduced": self.chi2_reduced,
            "n_samples": self.n_samples,
            "evaluations": self.evaluations,
            "offsets": self.offsets,
            "bounds": {k: [lo, hi] for k, (lo, hi) in self.bounds.items()},
            "warnings": list(self.warnings),
        }

    def table(self, nominal: np.ndarray | None = None) -> str:
        """The identified stiffness with intervals, as text."""
        lines = [
            f"{'param':<6} {'nominal':>11} {'identified':>11} {'ci95 low':>11} {'ci95 high':>11} "
            f"{'+-%':>7}"
        ]
        for i, name in enumerate(PARAM_NAMES):
            nom = f"{nominal[i]:11.4g}" if nominal is not None else " " * 11
            if name in self.ci95:
                lo, hi = self.ci95[name]
                pct = 100 * (hi - lo) / 2 / self.p[name]
                lines.append(
                    f"{name:<6} {nom} {self.p[name]:11.5g} {lo:11.5g} {hi:11.5g} {pct:7.3f}"
                )
            else:
                lines.append(f"{name:<6} {nom} {self.p[name]:11.5g} {'(fixed)':>11}")
        return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# The runs


class _Space:
    """Log-scaled coordinates x = ln(p / p_ref) of a subset of the parameters."""

    def __init__(
        self, names: Sequence[str], base: np.ndarray, ref: np.ndarray, bounds: dict[str, Any]
    ):
        self.names = list(names)
        self.idx = np.array([PARAM_NAMES.index(n) for n in names])
        self.base = base.copy()
        self.ref = ref[self.idx]
        self.lower = np.log(np.array([bounds[n][0] for n in names]) / self.ref)
        self.upper = np.log(np.array([bounds[n][1] for n in names]) / self.ref)

    def p_sets(self, x: np.ndarray) -> np.ndarray:
        """(k, 10) parameter sets for x (k, n)."""
        x = np.atleast_2d(x)
        out = np.tile(self.base, (len(x), 1))
        out[:, self.idx] = self.ref[None, :] * np.exp(x)
        return out

    def x_of(self, p: np.ndarray) -> np.ndarray:
        x: np.ndarray = np.clip(np.log(p[self.idx] / self.ref), self.lower, self.upper)
        return x

    def pinned(self, x: np.ndarray) -> list[tuple[str, str, float]]:
        width = self.upper - self.lower
        out = []
        for j, name in enumerate(self.names):
            if x[j] - self.lower[j] < PIN_TOLERANCE * width[j]:
                out.append((name, "lower", float(self.ref[j] * math.exp(self.lower[j]))))
            elif self.upper[j] - x[j] < PIN_TOLERANCE * width[j]:
                out.append((name, "upper", float(self.ref[j] * math.exp(self.upper[j]))))
        return out


def _run_record(
    name: str, method: str, space: _Space, p: np.ndarray, evals: int, wall: float, cost: float
) -> dict[str, Any]:
    return {
        "name": name,
        "method": method,
        "params": {n: float(p[PARAM_NAMES.index(n)]) for n in space.names},
        "evaluations": int(evals),
        "wall_s": round(wall, 4),
        "cost": float(cost),
    }


def _run_de(
    problem: Problem,
    name: str,
    space: _Space,
    *,
    seed: int | np.random.Generator | None,
    popsize: int,
    maxiter: int,
    tol: float,
    progress: ProgressCallback | None,
) -> tuple[np.ndarray, dict[str, Any]]:
    started, evals0 = time.perf_counter(), problem.evaluations
    generation = [0]

    def cost(x: np.ndarray) -> np.ndarray:  # x (n, S): the whole population at once
        return problem.grid_cost(space.p_sets(x.T))

    def callback(intermediate_result: Any) -> None:
        generation[0] += 1
        if progress is not None:
            progress(name, generation[0], maxiter, float(intermediate_result.fun))

    res = differential_evolution(
        cost,
        bounds=list(zip(space.lower, space.upper, strict=True)),
        vectorized=True,
        updating="deferred",
        popsize=popsize,
        maxiter=maxiter,
        tol=tol,
        atol=0.0,
        mutation=(0.5, 1.0),
        recombination=0.7,
        init="latinhypercube",
        polish=False,
        rng=seed,
        callback=callback,
    )
    p = space.p_sets(res.x)[0]
    wall = time.perf_counter() - started
    rec = _run_record(
        name, "differential_evolution", space, p, problem.evaluations - evals0, wall, res.fun
    )
    rec["generations"] = int(res.nit)
    return p, rec


def _run_nelder_mead(
    problem: Problem,
    name: str,
    space: _Space,
    p0: np.ndarray,
    *,
    maxfev: int,
    step: float,
    xatol: float,
    fatol: float,
    progress: ProgressCallback | None,
) -> tuple[np.ndarray, dict[str, Any]]:
    started, evals0 = time.perf_counter(), problem.evaluations
    x0 = space.x_of(p0)
    n = len(x0)
    # an initial simplex of +-step in ln p (scipy's default 5 % of x would be 0 at x = 0)
    simplex = np.vstack([x0] + [x0 + step * np.eye(n)[j] for j in range(n)])
    simplex = np.clip(simplex, space.lower, space.upper)
    iteration = [0]

    def cost(x: np.ndarray) -> float:
        return float(problem.grid_cost(space.p_sets(x))[0])

    def callback(intermediate_result: Any) -> None:
        iteration[0] += 1
        if progress is not None:
            progress(name, iteration[0], None, float(intermediate_result.fun))

    res = minimize(
        cost,
        x0,
        method="Nelder-Mead",
        bounds=list(zip(space.lower, space.upper, strict=True)),
        callback=callback,
        options={
            "initial_simplex": simplex,
            "xatol": xatol,
            "fatol": fatol,
            "maxfev": maxfev,
            "adaptive": True,
        },
    )
    p = space.p_sets(res.x)[0]
    wall = time.perf_counter() - started
    rec = _run_record(name, "nelder-mead", space, p, problem.evaluations - evals0, wall, res.fun)
    rec["iterations"] = int(res.nit)
    return p, rec


@dataclass
class _Refined:
    p: np.ndarray
    offsets: np.ndarray | None
    jac: np.ndarray  # (N, n) at the optimum, in ln p (and offset / sigma) columns
    residual: np.ndarray
    ys: list[np.ndarray]
    record: dict[str, Any] | None


def _refine(
    problem: Problem,
    space: _Space,
    p0: np.ndarray,
    *,
    offsets0: np.ndarray | None,
    max_iterations: int,
    progress: ProgressCallback | None,
    run: bool = True,
) -> _Refined:
    """Gauss-Newton (Levenberg-Marquardt damped, bounds by projection) on the samples
    themselves with the exact sensitivities: the maximum-likelihood estimate for the sensor
    noise model, and the Jacobian of the Fisher information at the optimum.

    Why: the grid cost compares with the periodic approximations, whose truncation error near
    the lift-off kinks biases p by several standard deviations (and Run 2 keeps Run 1's kL,
    found with the FEM kT, kB). It stops when every step is below 1 % of the parameter's
    standard deviation, typically after 2-3 solves. With run=False only the Jacobian at p0."""
    started, evals0 = time.perf_counter(), problem.evaluations
    n_p = len(space.names)
    n_rec = len(problem.sweeps)
    with_off = problem.estimate_offsets
    sig_incl = np.array([s.sigma[problem._incl] for s in problem.sweeps])  # (n_rec, 8)
    off_jac = problem.offset_jacobian() if with_off else None

    def unpack(z: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        p = space.p_sets(z[:n_p])[0]
        off = (z[n_p:].reshape(n_rec, 8) * sig_incl) if with_off else None
        return p, off

    def evaluate(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
        p, off = unpack(z)
        r, jac, ys = problem.sample_residuals(p, off, jacobian=True)
        assert jac is not None  # asked for
        jac = jac[:, space.idx]
        if off_jac is not None:  # with_off
            jac = np.hstack([jac, off_jac])
        return r, jac, ys

    z = space.x_of(p0)
    lower, upper = space.lower.copy(), space.upper.copy()
    if with_off:
        o0 = np.zeros(8 * n_rec) if offsets0 is None else (offsets0 / sig_incl).ravel()
        z = np.r_[z, o0]
        lower = np.r_[lower, np.full(8 * n_rec, -np.inf)]
        upper = np.r_[upper, np.full(8 * n_rec, np.inf)]
    r, jac, ys = evaluate(z)
    cost = float(r @ r)
    iterations = 0
    while run and iterations < max_iterations:
        iterations += 1
        if progress is not None:
            progress("refine", iterations, max_iterations, cost / len(r))
        fim = jac.T @ jac
        grad = jac.T @ r
        # active set: a parameter on a bound that the descent direction pushes outward stays
        free = ~(((z <= lower) & (grad > 0)) | ((z >= upper) & (grad < 0)))
        if not free.any():
            break
        f_free = fim[np.ix_(free, free)]
        sd = np.sqrt(np.maximum(np.diag(np.linalg.pinv(f_free)), 1e-300))
        lam = 0.0
        accepted = False
        while lam <= 1e4:
            step = np.zeros_like(z)
            damped = f_free + lam * np.diag(np.diag(f_free))
            step[free] = -np.linalg.lstsq(damped, grad[free], rcond=None)[0]
            z_new = np.clip(z + step, lower, upper)
            if np.all(np.abs(z_new - z)[free] < 0.01 * sd):
                break  # converged: the step is far inside the statistical uncertainty
            r_new, jac_new, ys_new = evaluate(z_new)
            cost_new = float(r_new @ r_new)
            if cost_new <= cost:
                z, r, jac, ys, cost = z_new, r_new, jac_new, ys_new, cost_new
                accepted = True
                break
            lam = max(10.0 * lam, 1e-2)
        if not accepted:
            break
    p, off = unpack(z)
    record = None
    if run:
        record = _run_record(
            "refine",
            "gauss-newton on the samples (exact sensitivities)",
            space,
            p,
            problem.evaluations - evals0,
            time.perf_counter() - started,
            float(problem.grid_cost(p[None, :])[0]),
        )
        problem.evaluations -= 1  # the cost shown is bookkeeping, not part of the search
        record["iterations"] = iterations
    return _Refined(p=p, offsets=off, jac=jac, residual=r, ys=ys, record=record)


def _noise_sandwich(problem: Problem, jac: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """J' S J over the samples, S the noise covariance of each channel's residual as a
    spectrum in the cosine domain (estimated from the residual itself, the declared noise
    where it is not significantly louder; diagnose.residuals.noise_spectrum, without a prior
    wander)."""
    from scipy.fft import dct

    from ..diagnose.residuals import noise_spectrum

    out = np.zeros((jac.shape[1], jac.shape[1]))
    start = 0
    for s in problem.sweeps:
        pos = np.full(s.mask.shape, -1)
        count = int(s.mask.sum())
        pos[s.mask] = start + np.arange(count)
        for i in range(s.mask.shape[1]):
            idx = pos[s.mask[:, i], i]
            if len(idx) < 2:
                continue
            spec = noise_spectrum(residual[idx], wander_allow=0.0)
            dj = dct(jac[idx], type=2, norm="ortho", axis=0)
            out += dj.T @ (dj * spec[:, None])
        start += count
    return out


def _check_pinned(space: _Space, p: np.ndarray, stage: str) -> list[str]:
    x = np.log(p[space.idx] / space.ref)
    return [
        f"{name} = {p[PARAM_NAMES.index(name)]:.6g} is pinned at its {side} bound {bound:.6g} "
        f"after {stage}: the bounds exclude the optimum; widen the bounds of {name}"
        for name, side, bound in space.pinned(x)
    ]


# ---------------------------------------------------------------------------------------------
# Entry point


def _resolve_seed(seed: int | np.random.Generator | None) -> int:
    """The int seed a run uses and records: `seed` itself, DEFAULT_SEED for None, or one drawn
    from a Generator (so that the recorded seed reproduces the run)."""
    if seed is None:
        return DEFAULT_SEED
    if isinstance(seed, np.random.Generator):
        return int(seed.integers(2**32))
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise IdentificationError(f"seed must be a non-negative integer, got {seed!r}")
    if not 0 <= int(seed) < 2**63:
        raise IdentificationError(f"seed must be a non-negative integer below 2**63, got {seed}")
    return int(seed)


def identify(
    recordings: Recording | Sequence[Recording],
    vehicle: sim.Vehicle,
    *,
    method: str = "two-run",
    bounds: Mapping[str, Sequence[float]] | None = None,
    seed: int | np.random.Generator | None = DEFAULT_SEED,
    workers: int | None = None,
    progress: ProgressCallback | None = None,
    refine: bool = True,
    estimate_offsets: bool = False,
    order: int | None = None,
    grid_step_deg: float = DEFAULT_GRID_STEP_DEG,
    normalise: str = "noise",
    popsize: int = 10,
    maxiter: int | None = None,
    de_tol: float = 1e-2,
    nm_maxfev: int | None = None,
    nm_xatol: float = 1e-4,
    nm_fatol: float = 1e-6,
    on_bound: str = "error",
    fixed: Mapping[str, float] | None = None,
    interval: str = "simultaneous",
) -> IdentificationResult:
    """Identify the stiffness p from quasi-static sweep recordings.

    method "two-run" (the paper's): Run 1, differential evolution on ln kL, ln kWR, ln kWF
    (the whole population simulated in one batched call per generation) with kT, kB at the
    vehicle file's FEM values and kG fixed; Run 2, Nelder-Mead on kT1..3, kB1..3, kWR, kWF from
    Run 1's result (kL kept). "all-at-once": one differential evolution over every parameter
    but kG. Both minimise the grid cost of `Problem` against the periodic approximations.
    With `refine` (default) a last stage fits all the method's parameters together on the
    samples themselves (Gauss-Newton with the exact sensitivities, see `_refine`).

    Uncertainty: the Fisher information F = J^T J of the samples at the optimum (J = d r/d ln p
    with r the residuals in noise units, from `sim.static_sensitivity`); cov(ln p) = F^-1 for
    the identified parameters (with the offsets, when estimated, as nuisance parameters);
    ci95 = p exp(+-z std) with, by default (interval="simultaneous"), z = the Bonferroni
    quantile 1 - 0.025/n for the n identified parameters (2.77 for 9): the intervals then hold
    for all parameters at once with >= 95 %. Marginal intervals (z = 1.96, each parameter on
    its own) are in `ci95_marginal`; with 9 parameters all nine cover the truth together only
    about 0.95^9 = 63 % of the time (measured on synthetic sweeps: 10 of 16).
    bounds: {name: [low, high]} (N m/rad or N/m, default 0.2x..5x nominal); an optimum pinned
    at a bound raises IdentificationError (on_bound="warn": a warning in the result instead).
    fixed: values (N m/rad or N/m) for parameters held fixed (default: the vehicle file's).
    estimate_offsets: a constant offset per inclinometer channel and recording is estimated
    with p (off by default so that real sensor offsets stay visible to the diagnosis).
    seed: differential evolution's seed, a non-negative int (default DEFAULT_SEED = 0; None
    means the default too, so that every run is reproducible); a numpy Generator draws the int
    seed from itself. The seed used is recorded in the result (`seed`, and its JSON).
    progress(run, iteration, total, cost)
    is called per generation / iteration. popsize, maxiter (default 60 for two-run, 150 for
    all-at-once), de_tol, nm_maxfev: optimiser settings. order: Fourier order of the sweep
    approximations (default chosen per recording); grid_step_deg (deg): spacing of their grid
    in the swing angle theta; workers: cores for the batched simulations (default all).
    """
    started = time.perf_counter()
    seed = _resolve_seed(seed)
    if isinstance(recordings, Recording):
        recordings = [recordings]
    if method not in METHODS:
        raise IdentificationError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if interval not in ("simultaneous", "marginal"):
        raise IdentificationError(
            f"interval must be 'simultaneous' or 'marginal', got {interval!r}"
        )
    if on_bound not in ("error", "warn"):
        raise IdentificationError(f"on_bound must be 'error' or 'warn', got {on_bound!r}")
    try:
        problem = Problem(
            vehicle,
            list(recordings),
            order=order,
            grid_step_deg=grid_step_deg,
            normalise=normalise,
            estimate_offsets=estimate_offsets,
            workers=workers,
        )
    except PreprocessError as exc:
        raise IdentificationError(str(exc)) from None
    box = parse_bounds(vehicle, bounds)
    nominal = vehicle.nominal_p.copy()
    base = nominal.copy()
    for name, value in (fixed or {}).items():
        if name not in PARAM_NAMES:
            raise IdentificationError(f"fixed: unknown parameter {name!r}")
        base[PARAM_NAMES.index(name)] = float(value)
    notes: list[str] = list(problem.notes)
    runs: list[dict[str, Any]] = []

    if method == "two-run":
        space1 = _Space(RUN1_PARAMS, base, nominal, box)
        p1, rec1 = _run_de(
            problem,
            "run1",
            space1,
            seed=seed,
            popsize=popsize,
            maxiter=maxiter or 60,
            tol=de_tol,
            progress=progress,
        )
        runs.append(rec1)
        notes += _check_pinned(space1, p1, "run 1")
        space2 = _Space(RUN2_PARAMS, p1, nominal, box)
        p_opt, rec2 = _run_nelder_mead(
            problem,
            "run2",
            space2,
            p1,
            maxfev=nm_maxfev or 1500,
            step=0.1,
            xatol=nm_xatol,
            fatol=nm_fatol,
            progress=progress,
        )
        runs.append(rec2)
        notes += _check_pinned(space2, p_opt, "run 2")
        identified = [n for n in PARAM_NAMES if n in RUN1_PARAMS or n in RUN2_PARAMS]
    else:
        space_all = _Space(ALL_AT_ONCE_PARAMS, base, nominal, box)
        p_opt, rec = _run_de(
            problem,
            "all-at-once",
            space_all,
            seed=seed,
            popsize=popsize,
            maxiter=maxiter or 150,
            tol=de_tol,
            progress=progress,
        )
        runs.append(rec)
        notes += _check_pinned(space_all, p_opt, "the global run")
        identified = list(ALL_AT_ONCE_PARAMS)

    final_space = _Space(identified, p_opt, nominal, box)
    offsets0 = None
    if estimate_offsets:
        offsets0 = np.array([list(o.values()) for o in problem.grid_offsets(p_opt)])
    refined = _refine(
        problem,
        final_space,
        p_opt,
        offsets0=offsets0,
        max_iterations=30,
        progress=progress,
        run=refine,
    )
    if refined.record is not None:
        runs.append(refined.record)
    p_final = refined.p
    pinned = _check_pinned(final_space, p_final, "the identification")
    if pinned:
        if on_bound == "error":
            raise IdentificationError("; ".join(pinned))
        notes += pinned
    # Fisher information of the samples and the covariance of ln p (and offsets)
    fim = refined.jac.T @ refined.jac
    try:
        cov_all = np.linalg.inv(fim)
    except np.linalg.LinAlgError:
        cov_all = np.linalg.pinv(fim)
        notes.append("the Fisher information is singular: the intervals are not meaningful")
    n_p = len(identified)
    # the noise as the residual shows it (level, correlation): the sandwich F^-1 J' S J F^-1
    # with S the per-channel noise spectrum estimated from the residual (white noise of the
    # declared level: S = 1, cov = F^-1)
    inflate = _noise_sandwich(problem, refined.jac, refined.residual)
    cov_all = cov_all @ inflate @ cov_all
    cov = cov_all[:n_p, :n_p]
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    p_dict = dict(zip(PARAM_NAMES, p_final.tolist(), strict=True))
    z_joint = float(norm.ppf(1.0 - 0.025 / n_p))  # Bonferroni over the identified parameters

    def intervals(z: float) -> dict[str, tuple[float, float]]:
        return {
            name: (p_dict[name] * math.exp(-z * std[j]), p_dict[name] * math.exp(z * std[j]))
            for j, name in enumerate(identified)
        }

    ci95_marginal = intervals(_Z95)
    ci95 = intervals(z_joint) if interval == "simultaneous" else ci95_marginal
    n_res = len(refined.residual)
    chi2 = float(refined.residual @ refined.residual / max(n_res - fim.shape[0], 1))
    if chi2 > 2.0:
        notes.append(
            f"the samples scatter {math.sqrt(chi2):.2f} times the sensor noise about the fit "
            f"(reduced chi^2 = {chi2:.2f}): the model misses something and the intervals, "
            "which assume sensor noise only, are too narrow"
        )
    offsets_out = None
    if refined.offsets is not None:
        offsets_out = [dict(zip(INCL_CHANNELS, o.tolist(), strict=True)) for o in refined.offsets]
    cost = float(problem.grid_cost(p_final[None, :])[0])
    problem.evaluations -= 1
    return IdentificationResult(
        p=p_dict,
        ci95=ci95,
        ci95_marginal=ci95_marginal,
        interval=interval,
        z_interval=z_joint if interval == "simultaneous" else _Z95,
        fixed=[n for n in PARAM_NAMES if n not in identified],
        mae=problem.mae(refined.ys, refined.offsets),
        cost=cost,
        runs=runs,
        method=method,
        identified=identified,
        std_rel=dict(zip(identified, std.tolist(), strict=True)),
        covariance=cov,
        chi2_reduced=chi2,
        n_samples=n_res,
        evaluations=problem.evaluations,
        wall_s=time.perf_counter() - started,
        offsets=offsets_out,
        warnings=notes,
        bounds=box,
        simulated=refined.ys,
        approximations=problem.approximations,
        seed=seed,
    )


def plot_identification(
    outdir: str | Path,
    recs: Sequence[Recording],
    result: IdentificationResult,
    vehicle: sim.Vehicle,
) -> list[Path]:
    """Per sweep, NAME_identified_*.png: each channel measured vs simulated with the identified
    stiffness (as the sensors see it) against the swing angle, with the periodic approximation
    of each turn direction that the cost fits (a gap between the two is hysteresis)."""
    from ..io.sensors import sensor_view
    from ..plots.channels import plot_channels

    plots: list[Path] = []
    fine = np.radians(np.linspace(0.0, 360.0, 361))
    for rec, sweep_y, approx in zip(recs, result.simulated, result.approximations, strict=True):
        rows = np.flatnonzero(~np.isnan(rec.y).all(axis=1))
        sigma = noise_levels(rec.sensors.with_vehicle_noise(vehicle.sensors))
        # the cost's targets: the periodic approximation of each turn direction (a gap
        # between the two is hysteresis), in the same figures as the fit
        overlays = [
            (f"approximation, theta {'up' if d > 0 else 'down'}", np.degrees(fine),
             approx.evaluate(fine, d))
            for d in approx.directions
        ]  # fmt: skip
        plots += plot_channels(
            outdir,
            f"{rec.name}_identified",
            np.degrees(np.mod(rec.theta[rows], 2 * np.pi)),
            "swing angle theta (deg)",
            sensor_view(sweep_y, rec.sensors),
            rec.y[rows],
            sigma=sigma,
            overlays=overlays,
            title=f"{rec.name}: measured vs simulated, identified stiffness",
        )
    return plots
