"""Monte Carlo robustness of the critical ladder length: streamed, seeded, local or on an executor.

The study draws N samples of the uncertain inputs - stiffness p (log-normal, from the
identification's covariance or user-given), cage payload, ground height under each outrigger
plate (the extensions e[0..4]) and swing-angle jitter - and evaluates the critical ladder length
L_crit of every sample at every requested swing angle with the Rust event search
(`liftoff.critical_load_batch`), using the same input draws at every angle (common random
numbers, so the band over the angle is smooth).

Reproducibility: the samples come in fixed blocks of `block_size`; block b is drawn from the
generator seeded with (seed, b), and every input always takes its own column of standard normal
draws (a spread of zero still draws). A chunk (the unit of work sent to the core or an executor)
is a run of whole blocks, and the statistics are folded block by block in block order. So the
result is bit-identical for any chunking, any number of workers and any executor.

Memory is flat in N: nothing per sample is kept. The statistics are
- L_crit quantiles from a fixed histogram over the length range (bins of `resolution`, 1 mm by
  default) that also keeps the exact minimum and maximum of each bin: a quantile is interpolated
  inside its bin between those, so it is exact when the bin holds one distinct value (e.g. a
  zero-spread study) and within one bin width otherwise;
- P(lift-off at or below length x) by exact counting;
- first-order sensitivity indices S_i = Var(E[L_crit | X_i]) / Var(L_crit) by the given-data
  (correlation-ratio) estimator on the same samples: each input's range is cut into `n_bins`
  equiprobable bins of its own distribution, and per bin the count and sum of L_crit are kept;
  the estimate subtracts the expected between-bin variance of pure noise ((M - 1) within-bin
  mean square) and is clipped to [0, 1]. It is model-free (captures nonlinear, non-monotone
  effects), costs no extra evaluations, and for independent inputs sum_i S_i <= 1 (the rest is
  interaction). With correlated stiffnesses (a full identification covariance) an index also
  carries what the input shares with the parameters it is correlated with.
Censoring: a sample with no lift-off in the range counts as L_crit > length_max (it enters the
quantiles as +inf and the sensitivity as length_max); an outrigger unloaded already at
length_min counts as L_crit = length_min; a failed sample (no equilibrium) is counted and left
out.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from scipy.special import ndtr

from .. import _core
from ..errors import InputError
from ..io.io_safe import read_json
from ..model import sim
from ..names import CORNERS, PARAM_NAMES
from . import liftoff

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from matplotlib.projections.polar import PolarAxes

    from ..identify.identification import IdentificationResult

__all__ = [
    "DEFAULT_SPREAD",
    "INPUT_NAMES",
    "Dist",
    "MonteCarloResult",
    "Spread",
    "SpreadError",
    "load_spread_file",
    "parse_spread",
    "outreach_figure",
    "plot_outreach",
    "run_montecarlo",
    "spread_from_identification",
    "spread_from_params",
    "study_spread",
]

#: Every input of a study, in the order of its standard-normal columns.
INPUT_NAMES: tuple[str, ...] = (
    PARAM_NAMES + ("payload",) + tuple(f"ground_{c}" for c in CORNERS) + ("theta",)
)
_N_INPUTS = len(INPUT_NAMES)
_Z95 = 1.959963984540054


class SpreadError(InputError):
    """A spread specification that cannot be used; the message names the file and the key."""


# ---------------------------------------------------------------------------------------------
# Input distributions


@dataclass(frozen=True)
class Dist:
    """A scalar input's spread about its nominal value: kind "normal" (scale = standard
    deviation) or "uniform" (scale = half-width); scale 0 = fixed. Drawn from a standard normal
    z: normal scale z, uniform scale (2 Phi(z) - 1)."""

    kind: str = "normal"
    scale: float = 0.0

    def sample(self, z: np.ndarray) -> np.ndarray:
        if self.kind == "uniform":
            u: np.ndarray = self.scale * (2.0 * ndtr(z) - 1.0)
            return u
        n: np.ndarray = self.scale * z
        return n

    def to_json(self) -> dict[str, Any]:
        return {self.kind: self.scale}


@dataclass(frozen=True)
class Spread:
    """Distributions of the inputs. stiffness_cov (10, 10): covariance of ln p (zero rows for
    parameters held fixed); payload (kg, about the study's payload, the result clipped at 0),
    ground (4 x m, ground height under the plates RR RL FR FL, e[0..4]), theta (rad, about each
    swing angle). `sources` says where each part came from (for the report)."""

    stiffness_cov: np.ndarray = field(default_factory=lambda: np.zeros((10, 10)))
    payload: Dist = Dist()
    ground: tuple[Dist, Dist, Dist, Dist] = (Dist(), Dist(), Dist(), Dist())
    theta: Dist = Dist()
    sources: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        cov = np.asarray(self.stiffness_cov, dtype=np.float64)
        if cov.shape != (10, 10) or not np.all(np.isfinite(cov)):
            raise SpreadError(
                f"stiffness covariance must be a finite (10, 10) matrix, got {cov.shape}"
            )
        object.__setattr__(self, "stiffness_cov", cov)

    @property
    def stiffness_std(self) -> np.ndarray:
        """Standard deviation of ln p (~ relative standard deviation) per parameter."""
        sd: np.ndarray = np.sqrt(np.maximum(np.diag(self.stiffness_cov), 0.0))
        return sd

    def scalar_dists(self) -> list[Dist]:
        """payload, ground RR RL FR FL, theta."""
        return [self.payload, *self.ground, self.theta]

    def varied(self) -> list[str]:
        """Names (INPUT_NAMES) of the inputs with a nonzero spread."""
        out = [n for n, s in zip(PARAM_NAMES, self.stiffness_std, strict=True) if s > 0]
        out += [
            n for n, d in zip(INPUT_NAMES[10:], self.scalar_dists(), strict=True) if d.scale > 0
        ]
        return out

    def cholesky(self) -> np.ndarray:
        """L with L L^T = stiffness_cov (zero rows and columns where fixed; PSD-safe)."""
        cov = self.stiffness_cov
        idx = np.flatnonzero(np.diag(cov) > 0)
        out = np.zeros((10, 10))
        if len(idx):
            sub = cov[np.ix_(idx, idx)]
            try:
                c = np.linalg.cholesky(sub)
            except np.linalg.LinAlgError:
                w, v = np.linalg.eigh(sub)
                c = v * np.sqrt(np.maximum(w, 0.0))
            out[np.ix_(idx, idx)] = c
        return out

    def to_json(self) -> dict[str, Any]:
        std = self.stiffness_std
        out: dict[str, Any] = {
            "stiffness_rel_std": {n: float(s) for n, s in zip(PARAM_NAMES, std, strict=True) if s},
            "stiffness_correlated": bool(
                np.any(np.abs(self.stiffness_cov - np.diag(np.diag(self.stiffness_cov))) > 0)
            ),
            "payload_kg": self.payload.to_json(),
            "ground_height_m": {c: d.to_json() for c, d in zip(CORNERS, self.ground, strict=True)},
            "theta_deg": {self.theta.kind: math.degrees(self.theta.scale)},
            "sources": dict(self.sources),
        }
        return out


#: Used where neither --spread nor the --params file says otherwise: 5 % (standard deviation of
#: ln p) on every stiffness but the fixed hard-ground kG, 10 kg payload, 1 mm ground height
#: under each plate, 0.5 deg swing angle.
DEFAULT_SPREAD = Spread(
    stiffness_cov=np.diag([0.05**2 if n != "kG" else 0.0 for n in PARAM_NAMES]),
    payload=Dist("normal", 10.0),
    ground=(Dist("normal", 0.001),) * 4,
    theta=Dist("normal", math.radians(0.5)),
    sources={
        "stiffness": "default (5 %)",
        "payload": "default",
        "ground_height": "default",
        "theta": "default",
    },
)


def spread_from_identification(
    result: IdentificationResult, base: Spread = DEFAULT_SPREAD
) -> Spread:
    """`base` with the stiffness covariance of an `identify.IdentificationResult` (covariance
    of ln p over its identified parameters, correlations kept; the fixed ones do not vary)."""
    cov = np.zeros((10, 10))
    idx = [PARAM_NAMES.index(n) for n in result.identified]
    cov[np.ix_(idx, idx)] = np.asarray(result.covariance)[: len(idx), : len(idx)]
    return replace(
        base,
        stiffness_cov=cov,
        sources={**base.sources, "stiffness": "identification covariance"},
    )


def spread_from_params(
    obj: Mapping[str, Any], source: str, base: Spread = DEFAULT_SPREAD
) -> Spread | None:
    """`base` with the stiffness spread of an identify JSON (its `std_rel`, else its `ci95`
    with `z_interval`, default 1.96); None if the object carries neither. Correlations are not
    in the JSON: the parameters vary independently (use `spread_from_identification` on the
    Python result to keep them)."""
    std = np.zeros(10)
    std_rel = obj.get("std_rel")
    ci95 = obj.get("ci95")
    if isinstance(std_rel, Mapping) and std_rel:
        for name, v in std_rel.items():
            std[_param_index(name, f"{source}: key 'std_rel.{name}'")] = _nonneg(
                v, f"{source}: key 'std_rel.{name}'"
            )
        how = "std_rel"
    elif isinstance(ci95, Mapping) and ci95:
        z = obj.get("z_interval", _Z95)
        if isinstance(z, bool) or not isinstance(z, int | float) or not z > 0:
            raise SpreadError(f"{source}: key 'z_interval' must be a number > 0, got {z!r}")
        for name, v in ci95.items():
            std[_param_index(name, f"{source}: key 'ci95.{name}'")] = _ci_std(
                v, f"{source}: key 'ci95.{name}'", float(z)
            )
        how = "ci95"
    else:
        return None
    return replace(
        base,
        stiffness_cov=np.diag(std**2),
        sources={**base.sources, "stiffness": f"{source} ({how}, independent)"},
    )


def _param_index(name: str, where: str) -> int:
    if name not in PARAM_NAMES:
        raise SpreadError(f"{where}: unknown parameter (expected one of {', '.join(PARAM_NAMES)})")
    return PARAM_NAMES.index(name)


def _number(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise SpreadError(f"{where}: expected a finite number, got {v!r}")
    return float(v)


def _nonneg(v: Any, where: str) -> float:
    x = _number(v, where)
    if x < 0:
        raise SpreadError(f"{where}: must be >= 0, got {v!r}")
    return x


def _ci_std(v: Any, where: str, z: float = _Z95) -> float:
    if not (isinstance(v, list | tuple) and len(v) == 2):
        raise SpreadError(f"{where}: expected [low, high], got {v!r}")
    lo, hi = (_number(x, where) for x in v)
    if not 0 < lo <= hi:
        raise SpreadError(f"{where}: expected 0 < low <= high, got {v!r}")
    return math.log(hi / lo) / (2.0 * z)


def _key(source: str, path: str) -> str:
    return f"{source}: key '{path}'"


def _dist(v: Any, source: str, path: str, unit_scale: float = 1.0) -> Dist:
    """A number (standard deviation of a normal) or {"normal": std} / {"uniform": half_width}."""
    if isinstance(v, Mapping):
        if len(v) != 1 or next(iter(v)) not in ("normal", "uniform"):
            raise SpreadError(
                f"{_key(source, path)}: expected a number (standard deviation) or one of "
                f'{{"normal": std}}, {{"uniform": half_width}}, got {json.dumps(v)}'
            )
        kind, x = next(iter(v.items()))
        return Dist(kind, _nonneg(x, _key(source, f"{path}.{kind}")) * unit_scale)
    return Dist("normal", _nonneg(v, _key(source, path)) * unit_scale)


_SPREAD_KEYS = ("stiffness", "stiffness_from_params", "payload_kg", "ground_height_m", "theta_deg")


def parse_spread(obj: Any, source: str, base: Spread = DEFAULT_SPREAD) -> tuple[Spread, bool]:
    """Apply a spread spec (keys: `ladder-fast montecarlo --help`) on `base`; returns
    (spread, stiffness_from_params). Errors name `source` and the key."""
    if not isinstance(obj, Mapping):
        raise SpreadError(f"{source}: expected a JSON object with keys {', '.join(_SPREAD_KEYS)}")
    if not obj:
        raise SpreadError(
            f"{source}: the spread spec is empty; give at least one of the keys "
            f"{', '.join(_SPREAD_KEYS)}"
        )
    unknown = [k for k in obj if k not in _SPREAD_KEYS]
    if unknown:
        raise SpreadError(
            f"{source}: key '{unknown[0]}': unknown (expected one of {', '.join(_SPREAD_KEYS)})"
        )
    sources = dict(base.sources)
    from_params = obj.get("stiffness_from_params", True)
    if not isinstance(from_params, bool):
        raise SpreadError(f"{source}: key 'stiffness_from_params': expected true or false")
    cov = base.stiffness_cov.copy()
    if "stiffness" in obj:
        st = obj["stiffness"]
        if not isinstance(st, Mapping):
            raise SpreadError(f"{source}: key 'stiffness': expected an object {{name: spread}}")
        for name, v in st.items():
            where = _key(source, f"stiffness.{name}")
            i = _param_index(name, where)
            if isinstance(v, Mapping):
                if set(v) == {"rel_std"}:
                    s = _nonneg(v["rel_std"], _key(source, f"stiffness.{name}.rel_std"))
                elif set(v) == {"ci95"}:
                    s = _ci_std(v["ci95"], _key(source, f"stiffness.{name}.ci95"))
                else:
                    raise SpreadError(
                        f'{where}: expected a number, {{"rel_std": x}} or {{"ci95": [low, high]}}'
                    )
            else:
                s = _nonneg(v, where)
            cov[i, :] = 0.0
            cov[:, i] = 0.0
            cov[i, i] = s * s
        sources["stiffness"] = f"{source} (stiffness)"
    payload, ground, theta = base.payload, base.ground, base.theta
    if "payload_kg" in obj:
        payload = _dist(obj["payload_kg"], source, "payload_kg")
        sources["payload"] = source
    if "ground_height_m" in obj:
        g = obj["ground_height_m"]
        if isinstance(g, Mapping) and set(g) <= set(CORNERS) and g:
            per = [
                _dist(g[c], source, f"ground_height_m.{c}") if c in g else base.ground[i]
                for i, c in enumerate(CORNERS)
            ]
            ground = (per[0], per[1], per[2], per[3])
        else:
            ground = (_dist(g, source, "ground_height_m"),) * 4
        sources["ground_height"] = source
    if "theta_deg" in obj:
        theta = _dist(obj["theta_deg"], source, "theta_deg", math.radians(1.0))
        sources["theta"] = source
    spread = Spread(cov, payload, ground, theta, sources)
    return spread, from_params


def load_spread_file(path: str | os.PathLike[str]) -> Any:
    """The JSON object of --spread SPEC.json; errors name the file."""
    return read_json(path, "--spread", error=SpreadError)


def study_spread(
    spread_path: str | os.PathLike[str] | None = None,
    params_obj: Any = None,
    params_source: str = "params",
) -> Spread:
    """The input distributions of a study: DEFAULT_SPREAD, then the stiffness spread of an
    identify JSON (`params_obj`, from `params_source`) unless the spread file says
    "stiffness_from_params": false, then the spread file's own keys (SPEC.json, --spread)."""
    spread = DEFAULT_SPREAD
    from_params = True
    spec = None
    if spread_path:
        spec = load_spread_file(spread_path)
        _, from_params = parse_spread(spec, str(spread_path))  # validates, names the key
    if params_obj is not None and from_params:
        spread = spread_from_params(params_obj, params_source, spread) or spread
    if spec is not None:
        spread, _ = parse_spread(spec, str(spread_path), spread)
    return spread


# ---------------------------------------------------------------------------------------------
# The study plan and the work of one chunk (picklable: runs in any executor's workers)


@dataclass(frozen=True)
class StudyPlan:
    """Everything a worker needs to draw and evaluate blocks of samples."""

    vehicle_toml: str
    vehicle_source: str
    p0: np.ndarray
    e0: np.ndarray
    spread: Spread
    theta: np.ndarray  # (T,) rad
    alpha: float
    payload: float
    length_range: tuple[float, float]
    seed: int
    samples: int
    block_size: int
    n_bins: int
    varied: tuple[int, ...]  # indices into INPUT_NAMES

    @property
    def n_blocks(self) -> int:
        return -(-self.samples // self.block_size)

    def block_len(self, b: int) -> int:
        return min(self.block_size, self.samples - b * self.block_size)


@dataclass
class BlockResult:
    """What a worker returns for one block: L (n, T) m with +inf = no lift-off in the range and
    NaN = failed; outrigger (n, T) int8 (-1 none); bins (n, d) uint8: the sensitivity bin of
    each varied input; the first failure message, if any."""

    block: int
    L: np.ndarray
    outrigger: np.ndarray
    bins: np.ndarray
    failure: str | None = None


@lru_cache(maxsize=8)
def _vehicle(toml: str, source: str) -> sim.Vehicle:
    return sim.Vehicle(_core.Vehicle.from_toml_str(toml, source), None)


def draw_block(
    plan: StudyPlan, b: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The inputs of block b: p (n, 10), e (n, 20), payload (n,), theta jitter (n,) and the
    standard normals z (n, 16) they come from (the same for any chunking)."""
    n = plan.block_len(b)
    rng = np.random.default_rng([plan.seed, b])
    z = rng.standard_normal((n, _N_INPUTS))
    sp = plan.spread
    p = plan.p0 * np.exp(z[:, :10] @ sp.cholesky().T)
    e = np.tile(plan.e0, (n, 1))
    for k, d in enumerate(sp.ground):
        e[:, k] += d.sample(z[:, 11 + k])
    payload = np.maximum(plan.payload + sp.payload.sample(z[:, 10]), 0.0)
    jitter = sp.theta.sample(z[:, 15])
    return p, e, payload, jitter, z


def _bins(plan: StudyPlan, p: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Equiprobable bin (0..n_bins-1) of each varied input under its own marginal."""
    std = plan.spread.stiffness_std
    out = np.empty((len(z), len(plan.varied)), dtype=np.uint8)
    for j, i in enumerate(plan.varied):
        if i < 10:
            u = ndtr(np.log(p[:, i] / plan.p0[i]) / std[i])
        else:
            u = ndtr(z[:, i])
        out[:, j] = np.minimum((u * plan.n_bins).astype(np.int64), plan.n_bins - 1)
    return out


def evaluate_blocks(
    plan: StudyPlan, blocks: Sequence[int], workers: int | None = None
) -> list[Any]:
    """Draw and evaluate whole blocks (one Rust batch for all of them): a BlockResult each."""
    vehicle = _vehicle(plan.vehicle_toml, plan.vehicle_source)
    T = len(plan.theta)
    drawn = [draw_block(plan, b) for b in blocks]
    p = np.concatenate([d[0] for d in drawn])
    e = np.concatenate([d[1] for d in drawn])
    payload = np.concatenate([d[2] for d in drawn])
    jitter = np.concatenate([d[3] for d in drawn])
    n = len(p)
    # Sample-major, angle-minor: row i * T + t is sample i at angle t.
    poses = np.empty((n * T, 3))
    poses[:, 0] = (jitter[:, None] + plan.theta[None, :]).ravel()
    poses[:, 1] = plan.alpha
    poses[:, 2] = np.repeat(payload, T)
    res = liftoff.critical_load_batch(
        vehicle,
        poses,
        np.repeat(p, T, axis=0),
        np.repeat(e, T, axis=0),
        plan.length_range,
        workers,
    )
    L = res.L_crit.copy()
    L[res.status == liftoff.NO_LIFTOFF] = np.inf
    L[res.status == liftoff.FAILED] = np.nan
    L = L.reshape(n, T)
    outrigger = res.outrigger.reshape(n, T)
    failure = res.failures[0][1] if res.failures else None
    out, start = [], 0
    for b, d in zip(blocks, drawn, strict=True):
        m = len(d[0])
        out.append(
            BlockResult(
                block=b,
                L=L[start : start + m],
                outrigger=outrigger[start : start + m],
                bins=_bins(plan, d[0], d[4]),
                failure=failure,
            )
        )
        start += m
    return out


# ---------------------------------------------------------------------------------------------
# Streaming statistics (fixed size; folded block by block in block order)


class _ThetaStats:
    def __init__(self, plan: StudyPlan, lengths: np.ndarray, y_ref: float, resolution: float):
        lo, hi = plan.length_range
        self.lo, self.hi, self.w = lo, hi, resolution
        self.nb = max(1, math.ceil((hi - lo) / resolution))
        self.count = np.zeros(self.nb, dtype=np.int64)
        self.bmin = np.full(self.nb, np.inf)
        self.bmax = np.full(self.nb, -np.inf)
        self.n_valid = 0
        self.n_none = 0  # no lift-off in the range
        self.n_start = 0  # unloaded at the start of the range
        self.n_failed = 0
        self.lengths = lengths
        self.le = np.zeros(len(lengths), dtype=np.int64)
        self.outrigger = np.zeros(4, dtype=np.int64)
        d = len(plan.varied)
        self.M = plan.n_bins
        self.bin_n = np.zeros((d, self.M), dtype=np.int64)
        self.bin_s = np.zeros((d, self.M))
        self.y_ref = y_ref
        self.s = 0.0
        self.q = 0.0

    def fold(self, L: np.ndarray, outrigger: np.ndarray, bins: np.ndarray) -> None:
        ok = ~np.isnan(L)
        self.n_failed += int((~ok).sum())
        L, outrigger, bins = L[ok], outrigger[ok], bins[ok]
        self.n_valid += len(L)
        finite = np.isfinite(L)
        self.n_none += int((~finite).sum())
        self.n_start += int((L <= self.lo).sum())
        self.le += (L[None, :] <= self.lengths[:, None]).sum(axis=1)
        self.outrigger += np.bincount(outrigger[outrigger >= 0], minlength=4)[:4]
        lf = L[finite]
        j = np.clip(((lf - self.lo) / self.w).astype(np.int64), 0, self.nb - 1)
        self.count += np.bincount(j, minlength=self.nb)
        np.minimum.at(self.bmin, j, lf)
        np.maximum.at(self.bmax, j, lf)
        # Sensitivity on L censored into the range, about a fixed reference (no cancellation).
        y = np.clip(L, self.lo, self.hi) - self.y_ref
        self.s += float(y.sum())
        self.q += float(y @ y)
        d = bins.shape[1]
        if d:
            flat = (np.arange(d)[None, :] * self.M + bins.astype(np.int64)).ravel()
            self.bin_n += np.bincount(flat, minlength=d * self.M).reshape(d, self.M)
            self.bin_s += np.bincount(flat, weights=np.repeat(y, d), minlength=d * self.M).reshape(
                d, self.M
            )

    def _at_rank(self, k: int, cum: np.ndarray) -> float:
        """The k-th smallest value (0-based): exact if its bin holds one distinct value, else
        interpolated by rank between the bin's exact min and max; +inf beyond the histogram
        (samples without lift-off)."""
        if k >= cum[-1]:
            return math.inf
        j = int(np.searchsorted(cum, k, side="right"))
        before = int(cum[j - 1]) if j > 0 else 0
        nj = int(self.count[j])
        lo, hi = float(self.bmin[j]), float(self.bmax[j])
        if nj <= 1 or hi == lo:
            return lo
        return lo + (k - before) / (nj - 1) * (hi - lo)

    def quantile(self, q: float) -> float:
        """numpy's default (linear) quantile, rank q (n - 1) between the values at the two
        neighbouring ranks (see `_at_rank`); +inf among the samples without lift-off."""
        n = self.n_valid
        if n == 0:
            return math.nan
        r = q * (n - 1)
        k = math.floor(r)
        cum = np.cumsum(self.count)
        v0 = self._at_rank(k, cum)
        frac = r - k
        if frac == 0.0 or not math.isfinite(v0):
            return v0
        v1 = self._at_rank(k + 1, cum)
        return math.inf if not math.isfinite(v1) else v0 + frac * (v1 - v0)

    def sensitivity(self, names: Sequence[str]) -> dict[str, float | None]:
        n = self.n_valid
        total = self.q - self.s * self.s / n if n else 0.0
        if n < 3 or not total > 1e-18 * max(n, 1):
            return {name: None for name in names}  # L_crit does not vary
        out: dict[str, float | None] = {}
        for i, name in enumerate(names):
            nz = self.bin_n[i] > 0
            m = int(nz.sum())
            between = float((self.bin_s[i, nz] ** 2 / self.bin_n[i, nz]).sum()) - self.s**2 / n
            within = total - between
            noise = (m - 1) * within / max(n - m, 1)
            out[name] = float(min(max((between - noise) / total, 0.0), 1.0))
        return out


# ---------------------------------------------------------------------------------------------
# The study


@dataclass
class MonteCarloResult:
    """The outcome of `run_montecarlo`; `to_json()` gives the keys of INTERFACE.md."""

    samples: int
    theta_deg: list[float]
    alpha_deg: float
    payload: float
    length_range: tuple[float, float]
    per_theta: list[dict[str, Any]]
    sensitivity: dict[str, float | None]
    samples_per_s: float
    evaluations_per_s: float
    wall_s: float
    seed: int
    spread: Spread
    p0: dict[str, float]
    chunks: int
    block_size: int
    failures: list[str]

    def to_json(self) -> dict[str, Any]:
        return {
            "samples": self.samples,
            "per_theta": self.per_theta,
            "sensitivity": self.sensitivity,
            "samples_per_s": self.samples_per_s,
            "evaluations_per_s": self.evaluations_per_s,
            "theta_deg": self.theta_deg,
            "alpha_deg": self.alpha_deg,
            "payload": self.payload,
            "length_range": list(self.length_range),
            "seed": self.seed,
            "spread": self.spread.to_json(),
            "p": self.p0,
            "chunks": self.chunks,
            "block_size": self.block_size,
            "sensitivity_method": (
                "first-order index Var(E[L_crit|X_i])/Var(L_crit), given-data estimator with "
                "equiprobable bins, noise-corrected, clipped to [0, 1]; L_crit censored into "
                "the length range; 'sensitivity' is the mean over the swing angles"
            ),
            "quantile_method": "fixed 1-length-bin histogram with exact per-bin min/max",
            "failures": self.failures,
        }

    def table(self) -> str:
        """A text summary: quantiles and lift-off probabilities per swing angle."""
        lengths = list(self.per_theta[0]["p_liftoff"]) if self.per_theta else []
        head = (
            f"{'theta':>7} {'L_crit 5%':>10} {'50%':>8} {'95%':>8} {'nominal':>8} "
            + " ".join(f"{'P(L<=' + k + ')':>11}" for k in lengths)
            + "  lifts (share)"
        )
        lines = [head, f"{'(deg)':>7} {'(m)':>10} {'(m)':>8} {'(m)':>8} {'(m)':>8}"]

        def f(v: float | None) -> str:
            if v is None:
                return f"{'>' + format(self.length_range[1], 'g'):>8}"
            return f"{v:8.3f}"

        for r in self.per_theta:
            qs = r["L_crit_quantiles"]
            share = ", ".join(f"{k} {v:.0%}" for k, v in r["outrigger_share"].items() if v > 0)
            lines.append(
                f"{r['theta_deg']:7.1f} {f(qs['0.05']):>10} {f(qs['0.5'])} {f(qs['0.95'])} "
                f"{f(r['L_crit_nominal'])} "
                + " ".join(_prob(r["p_liftoff"][k]) for k in lengths)
                + f"  {share or 'none'}"
            )
        return "\n".join(lines)


def _prob(v: float | None) -> str:
    """A probability column; None (every sample failed) shows as n/a."""
    return f"{'n/a':>11}" if v is None else f"{v:11.4f}"


ProgressCallback = Callable[[int, int], None]


def _default_lengths(lo: float, hi: float) -> np.ndarray:
    return np.round(np.linspace(lo + 0.25 * (hi - lo), hi, 4), 3)


def run_montecarlo(
    vehicle: sim.Vehicle,
    theta_deg: Sequence[float],
    samples: int,
    *,
    alpha_deg: float = 45.0,
    payload: float = 0.0,
    p: sim.Stiffness = None,
    spread: Spread | None = None,
    seed: int | None = 0,
    lengths: Sequence[float] | None = None,
    executor: Any = None,
    workers: int | None = None,
    block_size: int = 1024,
    chunk_blocks: int | None = None,
    max_in_flight: int | None = None,
    length_range: tuple[float, float] | None = None,
    resolution: float = 1e-3,
    n_bins: int = 20,
    progress: ProgressCallback | None = None,
) -> MonteCarloResult:
    """Monte Carlo study of the critical ladder length over the swing angles `theta_deg`.

    vehicle: a `sim.Vehicle` read from a file (its TOML goes to the workers); p: the median
    stiffness (vector, {name: value} or None = nominal); spread: the input distributions
    (default DEFAULT_SPREAD); samples: N per angle (all angles share the draws); lengths: where
    to report P(L_crit <= length) (default four lengths over the upper range); seed: None draws
    a fresh one (reported in the result).
    executor: None runs the chunks here, one after the other, each a Rust batch on `workers`
    cores (default all). Anything with `submit(fn, *args)` returning futures with `result()`
    (concurrent.futures executors, a `distributed.Client`) runs them there instead, at most
    `max_in_flight` at a time (default 4, or twice the cluster's threads), each task's batch on
    `workers` cores of its machine. chunk_blocks: blocks of `block_size` samples per chunk
    (default 4 here, 2 on an executor). The result does not depend on executor, workers or
    chunking. progress(done, total) is called after each chunk.
    """
    if not isinstance(samples, int | np.integer) or samples < 1:
        raise ValueError(f"samples must be a positive integer, got {samples!r}")
    thetas = np.radians(np.asarray(list(theta_deg), dtype=np.float64))
    if thetas.size == 0 or not np.all(np.isfinite(thetas)):
        raise ValueError(f"theta_deg must be one or more finite angles, got {theta_deg!r}")
    if block_size < 1 or (chunk_blocks is not None and chunk_blocks < 1):
        raise ValueError("block_size and chunk_blocks must be >= 1")
    if not (math.isfinite(payload) and payload >= 0):
        raise ValueError(f"payload must be >= 0 kg, got {payload!r}")
    if vehicle.path is None:
        raise ValueError("the vehicle must come from a file (sim.load_vehicle) to reach workers")
    spread = DEFAULT_SPREAD if spread is None else spread
    if seed is None:
        seed = int(cast(int, np.random.SeedSequence().entropy) % (2**63))
    lo, hi = liftoff.ladder_length_range(vehicle, length_range)
    lengths_arr = _default_lengths(lo, hi) if lengths is None else np.asarray(lengths, float)
    p0 = sim.p_vector(vehicle, p)
    e0 = sim.Extensions().vector()
    varied = tuple(INPUT_NAMES.index(n) for n in spread.varied())
    plan = StudyPlan(
        vehicle_toml=Path(vehicle.path).read_text(encoding="utf-8"),
        vehicle_source=str(vehicle.path),
        p0=p0,
        e0=e0,
        spread=spread,
        theta=thetas,
        alpha=math.radians(alpha_deg),
        payload=float(payload),
        length_range=(lo, hi),
        seed=int(seed),
        samples=int(samples),
        block_size=int(block_size),
        n_bins=int(n_bins),
        varied=varied,
    )
    # The deterministic study: nominal inputs at every angle.
    nominal = liftoff.critical_load_batch(
        vehicle,
        np.column_stack([thetas, np.full_like(thetas, plan.alpha), np.full_like(thetas, payload)]),
        np.tile(p0, (len(thetas), 1)),
        np.tile(e0, (len(thetas), 1)),
        (lo, hi),
        workers,
    )
    nominal_L = [
        float(L) if s in (liftoff.LIFTOFF, liftoff.UNLOADED_AT_START) else None
        for s, L in zip(nominal.status, nominal.L_crit, strict=True)
    ]
    stats = [_ThetaStats(plan, lengths_arr, hi if L is None else L, resolution) for L in nominal_L]
    failures: list[str] = []

    def fold(block: BlockResult) -> None:
        for t, st in enumerate(stats):
            st.fold(block.L[:, t], block.outrigger[:, t], block.bins)
        if block.failure and len(failures) < 5 and block.failure not in failures:
            failures.append(block.failure)

    per_chunk = chunk_blocks or (2 if executor is not None else 4)
    chunks = [
        list(range(b, min(b + per_chunk, plan.n_blocks)))
        for b in range(0, plan.n_blocks, per_chunk)
    ]
    done = 0
    started = time.perf_counter()
    if executor is None:
        for blocks in chunks:
            for block in evaluate_blocks(plan, blocks, workers):
                fold(block)
            done += sum(plan.block_len(b) for b in blocks)
            if progress:
                progress(done, samples)
    else:
        window = max_in_flight or _default_in_flight(executor)
        pending: deque[Any] = deque()
        it = iter(chunks)
        for blocks in it:
            pending.append((blocks, executor.submit(evaluate_blocks, plan, blocks, workers)))
            if len(pending) >= window:
                break
        while pending:
            blocks, fut = pending.popleft()
            for block in fut.result():
                fold(block)
            del fut
            done += sum(plan.block_len(b) for b in blocks)
            if progress:
                progress(done, samples)
            nxt = next(it, None)
            if nxt is not None:
                pending.append((nxt, executor.submit(evaluate_blocks, plan, nxt, workers)))
    wall = time.perf_counter() - started

    names = [INPUT_NAMES[i] for i in varied]
    per_theta = []
    sens_all = []
    for t, st in enumerate(stats):
        sens = st.sensitivity(names)
        sens_all.append(sens)

        def q(v: float) -> float | None:
            return None if not math.isfinite(v) else float(v)

        per_theta.append(
            {
                "theta_deg": float(theta_deg[t]),
                "L_crit_quantiles": {k: q(st.quantile(float(k))) for k in ("0.05", "0.5", "0.95")},
                "p_liftoff": {
                    f"{x:g}": (float(c) / st.n_valid if st.n_valid else None)
                    for x, c in zip(lengths_arr, st.le, strict=True)
                },
                "L_crit_nominal": nominal_L[t],
                "p_no_liftoff": st.n_none / st.n_valid if st.n_valid else None,
                "p_unloaded_at_start": st.n_start / st.n_valid if st.n_valid else None,
                "outrigger_share": {
                    c: (float(n) / st.n_valid if st.n_valid else 0.0)
                    for c, n in zip(CORNERS, st.outrigger, strict=True)
                },
                "failed": st.n_failed,
                "sensitivity": sens,
            }
        )
    sensitivity: dict[str, float | None] = {}
    for name in names:
        vals = [v for s in sens_all if (v := s[name]) is not None]
        sensitivity[name] = float(np.mean(vals)) if vals else None
    return MonteCarloResult(
        samples=int(samples),
        theta_deg=[float(x) for x in theta_deg],
        alpha_deg=float(alpha_deg),
        payload=float(payload),
        length_range=(lo, hi),
        per_theta=per_theta,
        sensitivity=sensitivity,
        samples_per_s=samples / wall if wall > 0 else math.inf,
        evaluations_per_s=samples * len(thetas) / wall if wall > 0 else math.inf,
        wall_s=wall,
        seed=int(seed),
        spread=spread,
        p0=dict(zip(PARAM_NAMES, p0.tolist(), strict=True)),
        chunks=len(chunks),
        block_size=block_size,
        failures=failures,
    )


def _default_in_flight(executor: Any) -> int:
    """Twice the threads of a distributed.Client's cluster, else 4."""
    try:
        info = executor.scheduler_info()
        threads = sum(w.get("nthreads", 1) for w in info.get("workers", {}).values())
        return max(2, 2 * int(threads))
    except Exception:
        return 4


def outreach_figure(result: MonteCarloResult) -> Figure:
    """Polar plot of the outreach limit: median L_crit over the swing angle (0 = over the cab,
    clockwise seen from above) with the 5-95 % Monte Carlo band and the nominal curve; angles
    where the ladder's full length is stable are drawn at length_max. The curves are closed
    (last angle joined to the first) when the angles sample the whole circle."""
    from ..plots.figure import closes_circle, new_figure

    hi = result.length_range[1]
    rows = sorted(result.per_theta, key=lambda r: r["theta_deg"])
    th = np.radians([r["theta_deg"] for r in rows])

    def val(v: float | None) -> float:
        return hi if v is None else v

    q05 = np.array([val(r["L_crit_quantiles"]["0.05"]) for r in rows])
    q50 = np.array([val(r["L_crit_quantiles"]["0.5"]) for r in rows])
    q95 = np.array([val(r["L_crit_quantiles"]["0.95"]) for r in rows])
    nom = np.array([val(r["L_crit_nominal"]) for r in rows])
    fig = new_figure((6.5, 6.5))
    fig.subplots_adjust(left=0.1, right=0.9, bottom=0.14, top=0.84)
    ax = cast("PolarAxes", fig.add_subplot(projection="polar"))
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    closed = closes_circle([r["theta_deg"] for r in rows])

    def ring(a: np.ndarray) -> np.ndarray:
        return np.r_[a, a[:1]] if closed else a

    ax.fill_between(ring(th), ring(q05), ring(q95), color="C0", alpha=0.3, label="5-95 % band")
    ax.plot(ring(th), ring(q50), "o-", color="C0", ms=3, label="median L_crit")
    ax.plot(ring(th), ring(nom), "--", color="k", lw=1.0, label="nominal inputs")
    ax.set_rlim(result.length_range[0], hi * 1.02)
    ax.set_title(
        f"Outreach limit: critical ladder length (m) over swing angle\n"
        f"(0 deg = over the cab, clockwise seen from above)\n"
        f"alpha {result.alpha_deg:g} deg, payload {result.payload:g} kg, "
        f"N = {result.samples} per angle",
        fontsize="medium",
        pad=14,
    )
    ax.legend(loc="lower left", bbox_to_anchor=(-0.1, -0.12), fontsize="small")
    return fig


def plot_outreach(result: MonteCarloResult, path: str | Path) -> Path:
    """Write `outreach_figure` as PNG to path."""
    from ..plots.figure import save_png

    return save_png(outreach_figure(result), Path(path), dpi=110)
