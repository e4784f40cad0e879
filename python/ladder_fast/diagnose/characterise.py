"""Describe a residual that nothing explained: locate the element (an outrigger, a wheel or a
channel), express the residual as an extra torque or force there, and fit its shape over a small
physical basis (a sparse forward selection by BIC, with 95 % bands) to name its nearest reading.

The element's extra is an *equivalent* generalised force: on the static path an extra hinge torque,
an extra force at a plate and a change of the ground height there all move the readings along one
direction (the core's exact sensitivity to the ground height under that plate or tyre), so the
residual is projected on that direction, scaled to the element's own quantity:
- outrigger m: extra hinge torque tau (N m, in the sense of the hinge spring kL dbeta: a stiffer
  hinge gives tau = dk dbeta) against the hinge deflection dbeta_m (rad, q of MODEL.md);
- wheel j: extra tyre force (N, up on the vehicle) against its compression beyond the preload (m);
- a channel (a sensor-only pattern): the extra reading (the channel's unit) against the channel's
  modelled value.
The basis: the element's deflection (linear: a stiffness change; cubic: stiffening; a kink or a
dead zone: play; the sign of its loading rate: friction, a loop between loading directions) and
time (a ramp, a ramp that speeds up (quadratic), an exponential: settling; a step), over a
constant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ..model import sim
from ..names import CORNERS
from .candidates import Column
from .data import CHANNELS

if TYPE_CHECKING:
    from .model import Effects, Plant
    from .refit import ExtendedModel, FitResult

__all__ = ["READINGS", "characterise", "fit_shape", "shape_of_series"]

#: The reading of each basis term (INTERFACE.md: the nearest physical reading of the shape).
READINGS = {
    "linear": "a stiffness change",
    "cubic": "stiffening",
    "kink_above": "play",
    "kink_below": "play",
    "deadzone": "play",
    "saturation": "play",
    "direction": "friction",
    "ramp": "settling",
    "ramp2": "settling",
    "step": "a step in time",
    "exp": "settling",
}
#: Which variable each term is a function of.
TERM_VARIABLE = {
    "const": None,
    "linear": "x",
    "cubic": "x",
    "kink_above": "x",
    "kink_below": "x",
    "deadzone": "x",
    "saturation": "x",
    "direction": "x",
    "ramp": "time",
    "ramp2": "time",
    "step": "time",
    "exp": "time",
}
#: A term enters when it lowers BIC (chi^2 in units of the noise + k ln n) by more than this.
DELTA_BIC = 10.0
#: At most this many terms beside the constant.
MAX_TERMS = 3
#: Below this share of what a general smooth function of the element's deflection and time
#: explains, the shape has no simple reading.
R2_MIN = 0.6
#: The general smooth function: this many cosines in time and in the deflection.
K_SMOOTH = 12
#: Grid points of the knee of a kink / dead zone, of a step's time.
GRID = 16
#: A column whose part off the fit's own Jacobian is below this share of its squared norm is
#: held by the fit already (e.g. a constant at a corner where a set-up offset was accepted).
ABSORBED = 1e-8
#: Bins of the plotted points along the variable.
BINS = 40
_Z95 = 1.959963984540054


# ---------------------------------------------------------------------------------------------
# The sparse shape fit (pure numpy: y ~ carrier * f(row) over cells, f a sum of basis terms)


@dataclass
class _Rows:
    """Row-level variables: x the element's deflection (or load), t_rel time from each
    recording's start (s), span each row's recording duration (s), rate the sign of x's rate
    in time (+1 loading, -1 unloading, 0 still)."""

    x: np.ndarray
    t_rel: np.ndarray
    span: np.ndarray
    rate: np.ndarray


def _rate_sign(x: np.ndarray, t: np.ndarray, seg: np.ndarray) -> np.ndarray:
    out = np.zeros(len(x))
    for s in np.unique(seg):
        k = np.flatnonzero(seg == s)
        if len(k) < 3:
            continue
        g = np.gradient(x[k], t[k])
        tol = 1e-3 * float(np.max(np.abs(g))) if np.any(g) else 0.0
        out[k] = np.where(np.abs(g) > tol, np.sign(g), 0.0)
    return out


def _rows(x: ArrayLike, t: ArrayLike, seg: ArrayLike | None) -> _Rows:
    x = np.asarray(x, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    seg = np.zeros(len(x), dtype=int) if seg is None else np.asarray(seg)
    t_rel = np.empty_like(t)
    span = np.empty_like(t)
    for s in np.unique(seg):
        k = seg == s
        t_rel[k] = t[k] - t[k].min()
        span[k] = max(float(np.ptp(t[k])), 1e-9)
    return _Rows(x=x, t_rel=t_rel, span=span, rate=_rate_sign(x, t, seg))


def _family_values(rows: _Rows, family: str, scale: float) -> list[tuple[float | None, np.ndarray]]:
    """(parameter, row values) of a family over its grid; x normalised by scale."""
    u = rows.x / scale
    tr = rows.t_rel / rows.span
    q = np.linspace(0.05, 0.95, GRID)
    if family == "const":
        return [(None, np.ones(len(u)))]
    if family == "linear":
        return [(None, u)]
    if family == "cubic":
        return [(None, u**3)]
    if family == "direction":
        return [(None, rows.rate)] if np.any(rows.rate > 0) and np.any(rows.rate < 0) else []
    if family in ("kink_above", "kink_below"):
        knees = np.unique(np.quantile(u, q))
        return [(float(a) * scale, _kink(u, a, family)) for a in knees]
    if family in ("deadzone", "saturation"):
        if not (np.any(u > 0) and np.any(u < 0)):
            return []  # one-signed deflection: a kink says the same
        widths = np.unique(np.quantile(np.abs(u), q))
        return [(float(a) * scale, _kink(u, a, family)) for a in widths if a > 0]
    if family == "ramp":
        return [(None, tr)]
    if family == "ramp2":
        return [(None, tr**2)]
    if family == "step":
        return [(float(a), (tr > a).astype(float)) for a in q]
    if family == "exp":
        return [(float(a), 1.0 - np.exp(-tr / a)) for a in (0.03, 0.07, 0.15, 0.3)]
    raise ValueError(family)


def _kink(u: np.ndarray, a: float, family: str) -> np.ndarray:
    """A step in the slope at u = a (above: slope beyond a; below: slope before a), or a play
    of half-width a about zero (deadzone: the spring acts only beyond |u| > a; saturation: only
    within)."""
    # np.asarray: numpy's stubs type np.maximum's result as Any (the array itself, not a copy)
    if family == "kink_above":
        return np.asarray(np.maximum(u - a, 0.0))
    if family == "kink_below":
        return np.asarray(np.maximum(a - u, 0.0))
    clip = np.clip(u, -a, a)
    out: np.ndarray = u - clip if family == "deadzone" else clip
    return out


def _refine(
    rows: _Rows, family: str, scale: float, a: float, width: float = 1.0
) -> list[tuple[float, np.ndarray]]:
    """Values of a grid family at parameters around a (a finer grid over +-width of the
    first grid's spacing)."""
    u = rows.x / scale
    if family.startswith("kink") or family in ("deadzone", "saturation"):
        ref = np.abs(u) if family in ("deadzone", "saturation") else u
        step = width * float(np.ptp(ref)) / GRID
        grid = np.linspace(a / scale - step, a / scale + step, 11)
        if family in ("deadzone", "saturation"):
            grid = grid[grid > 0]
        return [(float(g) * scale, _kink(u, g, family)) for g in grid]
    if family == "step":
        tr = rows.t_rel / rows.span
        step = width * 0.9 / (GRID - 1)
        grid = np.clip(np.linspace(a - step, a + step, 13), 0.0, 1.0)
        return [(float(g), (tr > g).astype(float)) for g in grid]
    if family == "exp":
        tr = rows.t_rel / rows.span
        f = 1.6**width
        return [(float(g), 1.0 - np.exp(-tr / g)) for g in a * np.geomspace(1 / f, f, 9)]
    return []


FAMILIES = (
    "linear",
    "cubic",
    "kink_above",
    "kink_below",
    "deadzone",
    "saturation",
    "direction",
    "ramp",
    "ramp2",
    "step",
    "exp",
)


# Products of tall matrices go through einsum, not BLAS: a threaded BLAS on a busy machine
# takes seconds for a (30000 x 40) Gram matrix that einsum forms in milliseconds.


def _gram(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a^T b for tall a (N, k), b (N, m) or (N,)."""
    out: np.ndarray = np.einsum("ij,i...->j...", a, b)
    return out


def _times(q: np.ndarray, x: np.ndarray) -> np.ndarray:
    """q x for tall q (N, k), x (k, m) or (k,)."""
    out: np.ndarray = np.einsum("ij,j...->i...", q, x)
    return out


def _orthonormal(base: np.ndarray | None) -> np.ndarray | None:
    """An orthonormal basis of the columns' span (None for none): twice through the Gram
    matrix's eigenvectors (directions below 1e-10 of the largest eigenvalue dropped)."""
    if base is None or base.ndim != 2 or not base.shape[1]:
        return None
    q: np.ndarray = base / np.maximum(np.sqrt(np.einsum("ij,ij->j", base, base)), 1e-300)
    for _ in range(2):
        lam, v = np.linalg.eigh(_gram(q, q))
        keep = lam > 1e-10 * max(float(lam.max()), 1e-300)
        if not keep.any():
            return None
        q = _times(q, v[:, keep] / np.sqrt(lam[keep]))
    return q


class _Problem:
    """y (N,) ~ carrier (N,) * f(rows[cell]) + base columns, in noise units."""

    def __init__(
        self,
        y: ArrayLike,
        carrier: ArrayLike,
        cell_rows: ArrayLike,
        rows: _Rows,
        base: np.ndarray | None = None,
        q: np.ndarray | None = None,
    ) -> None:
        self.y_raw = np.asarray(y, dtype=np.float64)
        self.carrier = np.asarray(carrier, dtype=np.float64)
        self.cell_rows = np.asarray(cell_rows, dtype=int)
        self.rows = rows
        self.base_raw = base
        self.q = q if q is not None else _orthonormal(base)
        self.y = self.proj(self.y_raw)
        self.n = len(self.y)
        self.log_n = math.log(max(self.n, 2))
        self.scale = max(float(np.max(np.abs(rows.x))), 1e-300)
        self.cands: tuple[Any, ...] | None = None  # the grid terms' projected columns (_candidates)
        self._smooth: list[np.ndarray] | None = None

    def proj(self, c: np.ndarray) -> np.ndarray:
        if self.q is None:
            return c
        out: np.ndarray = c - _times(self.q, _gram(self.q, c))
        return out

    def raw(self, values: np.ndarray) -> np.ndarray:
        out: np.ndarray = self.carrier * values[self.cell_rows]
        return out

    def col(self, values: np.ndarray) -> np.ndarray:
        return self.proj_cols(self.raw(values)[:, None])[:, 0]

    def proj_cols(self, raw: np.ndarray) -> np.ndarray:
        """Columns (N, m) projected off the base; a column the base holds (within rounding)
        becomes zero, not a unit-scaled rounding error."""
        out = self.proj(raw)
        keep = np.einsum("ij,ij->j", out, out) > ABSORBED * np.einsum("ij,ij->j", raw, raw)
        out[:, ~keep] = 0.0
        return out

    def chi2(self, cols: list[np.ndarray]) -> tuple[float, np.ndarray]:
        if not cols:
            return float(self.y @ self.y), np.zeros(0)
        # normal equations of the scaled columns (k is small, N large: an SVD of the tall
        # matrix costs fifty times more); rank deficiency through the small system's lstsq
        a = np.column_stack(cols)
        d = np.sqrt(np.maximum(np.einsum("ij,ij->j", a, a), 1e-300))
        a = a / d
        g = _gram(a, a)
        h = _gram(a, self.y)
        cs = np.linalg.lstsq(g, h, rcond=1e-12)[0]
        cost = float(self.y @ self.y - 2.0 * cs @ h + cs @ g @ cs)
        return max(cost, 0.0), cs / d

    def smooth_cols(self) -> list[np.ndarray]:
        """The general function (see _general_values) without its constant, projected."""
        if self._smooth is None:
            v = _general_values(self.rows)[:, 1:]
            self._smooth = list(self.proj_cols(self.carrier[:, None] * v[self.cell_rows]).T)
        return self._smooth


def _general_values(rows: _Rows) -> np.ndarray:
    """(rows, m) a general function of an element's variables: a constant, K_SMOOTH cosines
    in time and in the deflection, and the sign of the loading rate (a loop)."""
    tr = rows.t_rel / rows.span
    span = max(float(np.ptp(rows.x)), 1e-300)
    ux = (rows.x - float(np.min(rows.x))) / span
    k = np.arange(1, K_SMOOTH + 1)
    out = [
        np.ones((len(tr), 1)),
        np.cos(math.pi * np.outer(tr, k)),
        np.cos(math.pi * np.outer(ux, k)),
    ]
    if np.any(rows.rate > 0) and np.any(rows.rate < 0):
        out.append(rows.rate[:, None])
    return np.hstack(out)


def _general_gain(
    y_perp: np.ndarray,
    q: np.ndarray | None,
    carrier: np.ndarray,
    cell_rows: np.ndarray,
    rows: _Rows,
) -> float:
    """The chi^2 a general function of an element's variables removes from y_perp (the
    residual, orthogonal to the base q), the base free: on the cells the element reaches only
    (a channel reaches a tenth of them)."""
    nz = np.flatnonzero(carrier)
    if not len(nz):
        return 0.0
    b = carrier[nz, None] * _general_values(rows)[cell_rows[nz]]
    g = _gram(b, b)
    raw2 = np.diag(g).copy()
    if q is not None:
        qb = _gram(q[nz], b)
        g = g - _gram(qb, qb)
    keep = np.diag(g) > ABSORBED * np.maximum(raw2, 1e-300)  # not what the base holds
    if not keep.any():
        return 0.0
    g = g[np.ix_(keep, keep)]
    h = _gram(b[:, keep], y_perp[nz])
    d = np.sqrt(np.maximum(np.diag(g), 1e-300))
    sol = np.linalg.lstsq(g / np.outer(d, d), h / d, rcond=1e-10)[0]
    return float(sol @ (h / d))


@dataclass
class _Term:
    family: str
    param: float | None
    values: np.ndarray

    @property
    def k(self) -> int:
        return 1 + (self.param is not None)


def _candidates(pb: _Problem, skip: set[str]) -> tuple[list[_Term], np.ndarray, np.ndarray]:
    """Every grid term of the families not in skip, with their projected columns (N, m) and
    the squared norms of the raw columns (computed once per problem)."""
    if pb.cands is None:
        terms = [
            _Term(fam, param, v)
            for fam in FAMILIES
            for param, v in _family_values(pb.rows, fam, pb.scale)
        ]
        raw = pb.carrier[:, None] * np.column_stack([t.values for t in terms])[pb.cell_rows]
        raw2 = np.einsum("ij,ij->j", raw, raw)
        pb.cands = (terms, pb.proj_cols(raw), raw2)
    terms, cols, raw2 = pb.cands
    keep = [i for i, t in enumerate(terms) if t.family not in skip]
    return [terms[i] for i in keep], cols[:, keep], raw2[keep]


def _best_added(
    pb: _Problem,
    cols: list[np.ndarray],
    cands: tuple[list[_Term], np.ndarray, np.ndarray],
    s2: float,
) -> tuple[float, _Term] | None:
    """(chi^2 drop, term) of the candidate that lowers BIC most on top of cols (chi^2 in units
    of s2)."""
    terms, b, raw2 = cands
    if not terms:
        return None
    a = np.column_stack(cols)
    qa = _orthonormal(a)
    y_perp = pb.y
    if qa is not None:  # None: every column so far is held by the base
        y_perp = pb.y - _times(qa, _gram(qa, pb.y))
        b = b - _times(qa, _gram(qa, b))
    nb = np.einsum("ij,ij->j", b, b)
    ok = nb > ABSORBED * np.maximum(raw2, 1e-300)
    gain = np.where(ok, _gram(b, y_perp) ** 2 / np.where(ok, nb, 1.0), -np.inf)
    score = gain / s2 - np.array([t.k for t in terms]) * pb.log_n
    i = int(np.argmax(score))
    return float(gain[i]), terms[i]


def _polish(pb: _Problem, term: _Term, others: list[np.ndarray]) -> _Term:
    """A grid term at the best parameter of a finer grid around its own."""
    if term.param is None:
        return term
    best, _ = pb.chi2(others + [pb.col(term.values)])
    for width in (1.0, 1.0 / 6.0, 1.0 / 36.0):  # three ever finer grids
        for param, v in _refine(pb.rows, term.family, pb.scale, term.param, width):
            c2, _ = pb.chi2(others + [pb.col(v)])
            if c2 < best:
                best, term = c2, _Term(term.family, param, v)
    return term


def _select(pb: _Problem) -> tuple[list[_Term], float]:
    """Forward selection by BIC (chi^2 in units of s2, the noise level the general fit leaves,
    never below the declared one), then swaps (a term replaced by a better one: greedy steps
    take a proxy first, e.g. a cubic for a kink) and backward elimination; returns the terms
    (the constant first) and s2."""
    const = _Term("const", None, np.ones(len(pb.rows.x)))
    general = [pb.col(const.values)] + pb.smooth_cols()
    chi2_gen, _ = pb.chi2(general)
    s2 = max(1.0, chi2_gen / max(pb.n - len(general), 1))
    chosen = [const]

    def cols_of(terms: list[_Term]) -> list[np.ndarray]:
        return [pb.col(t.values) for t in terms]

    def bic_of(terms: list[_Term]) -> float:
        c2, _ = pb.chi2(cols_of(terms))
        return c2 / s2 + sum(t.k for t in terms) * pb.log_n

    for _ in range(MAX_TERMS):
        cols = cols_of(chosen)
        got = _best_added(pb, cols, _candidates(pb, {t.family for t in chosen}), s2)
        if got is None or got[0] / s2 - got[1].k * pb.log_n < DELTA_BIC:
            break
        chosen.append(_polish(pb, got[1], cols))
    # swaps: each term against every other candidate in its place
    for _ in range(3):
        improved = False
        for i in range(1, len(chosen)):
            rest = chosen[:i] + chosen[i + 1 :]
            got = _best_added(pb, cols_of(rest), _candidates(pb, {t.family for t in rest}), s2)
            if got is None:
                continue
            new = _polish(pb, got[1], cols_of(rest))
            trial = rest[:i] + [new] + rest[i:]
            if bic_of(trial) < bic_of(chosen) - 1e-9:
                chosen = trial
                improved = True
        if not improved:
            break
    # backward: every term must still pay for itself
    while len(chosen) > 1:
        base = bic_of(chosen)
        worst = min(range(1, len(chosen)), key=lambda i: bic_of(chosen[:i] + chosen[i + 1 :]))
        if bic_of(chosen[:worst] + chosen[worst + 1 :]) - base < DELTA_BIC:
            chosen.pop(worst)
        else:
            break
    return chosen, s2


def _term_json(
    t: _Term, c: float, sd: float, scale: float, unit: str, xunit: str, span: float
) -> dict[str, Any]:
    """A term's coefficient in physical units with its 95 % interval."""
    if t.family in ("linear", "kink_above", "kink_below", "deadzone", "saturation"):
        f, per = 1.0 / scale, f"{unit}/{xunit}"
    elif t.family == "cubic":
        f, per = 1.0 / scale**3, f"{unit}/{xunit}^3"
    else:
        f, per = 1.0, unit
    out = {
        "term": t.family,
        "coef": c * f,
        "ci95": sorted([(c - _Z95 * sd) * f, (c + _Z95 * sd) * f]),
        "unit": per,
    }
    if t.family.startswith("kink"):
        out["knee"] = t.param
        out["param_unit"] = xunit
    if t.family in ("deadzone", "saturation"):
        out["half_width"] = t.param
        out["param_unit"] = xunit
    if t.family == "step":
        out["at_fraction_of_test"] = t.param
    if t.family == "exp":
        out["tau_fraction_of_test"] = t.param
    if t.family == "ramp2":
        out["per"] = "test duration squared"
    if t.family == "ramp":
        out["per"] = "test duration"
        out["rate_per_s"] = c / span
        out["rate_unit"] = f"{unit}/s"
    return out


def fit_shape(
    pb: _Problem, unit: str = "", xunit: str = "", variable: str = "deflection"
) -> dict[str, Any]:
    """The sparse shape of pb: terms with coefficients and 95 % intervals, the reading, r2 (the
    share of the chi^2 that a general smooth function of the deflection and time removes which
    the shape removes), the chi^2 it removes (delta_chi2, the base free) and its k, and the
    points and fitted curve for the plot."""
    terms, s2 = _select(pb)
    raw0 = pb.raw(terms[0].values)
    col0 = pb.col(terms[0].values)
    first = 1
    if float(col0 @ col0) <= 1e-10 * max(float(raw0 @ raw0), 1e-300):
        # the fit's own parameters already carry a constant (e.g. a set-up offset there)
        terms, first = terms[1:], 0
    cols = [pb.col(t.values) for t in terms]
    cost0 = float(pb.y @ pb.y)
    cost, c = pb.chi2(cols)
    if cols:
        a = np.column_stack(cols)
        infl = max(s2, cost / max(pb.n - a.shape[1], 1))
        cov = np.linalg.pinv(_gram(a, a)) * infl
    else:
        cov = np.zeros((0, 0))
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    # what a general smooth function of the element's variables removes (the shape's terms in)
    general = cols + [pb.col(np.ones(len(pb.rows.x)))] + pb.smooth_cols()
    cost_gen, _ = pb.chi2(general)
    c_const, _ = pb.chi2(cols[:first])
    removable = c_const - cost_gen
    r2 = (c_const - cost) / removable if removable > 0 else 0.0
    r2 = float(min(max(r2, 0.0), 1.0))
    # the dominant term: the one whose removal costs the most
    share: dict[int, float] = {}
    for i in range(first, len(terms)):
        c_without, _ = pb.chi2(cols[:i] + cols[i + 1 :])
        share[i] = c_without - cost
    if share and r2 >= R2_MIN:
        dom = terms[max(share, key=lambda i: share[i])]
        reading = READINGS[dom.family]
        var = variable if TERM_VARIABLE[dom.family] == "x" else "time"
    else:
        dom = None
        reading = "no simple shape"
        var = variable
        if share:
            d0 = terms[max(share, key=lambda i: share[i])]
            var = variable if TERM_VARIABLE[d0.family] == "x" else "time"
    basis = [
        _term_json(t, float(ci), float(si), pb.scale, unit, xunit, float(np.median(pb.rows.span)))
        for t, ci, si in zip(terms, c, sd, strict=True)
    ]
    points, curve = _plot_data(pb, terms, c, cov, var)
    return {
        "reading": reading,
        "variable": var,
        "basis": basis,
        "r2": r2,
        "delta_chi2": float(cost0 - cost),
        "k": int(sum(t.k for t in terms)),
        "noise_scale": float(math.sqrt(s2)),
        "points": points,
        "curve": curve,
        "_terms": terms,
        "_coef": c,
        "_dominant": dom.family if dom else None,
    }


def _plot_data(
    pb: _Problem, terms: list[_Term], c: np.ndarray, cov: np.ndarray, var: str
) -> tuple[dict[str, list[float]], dict[str, list[float]]]:
    """Per-row estimates of the extra (the residual, with the base's share of the fit taken
    out, projected on the element's direction), binned along the plotted variable (and split by
    loading direction for a deflection), and the fitted shape with its 95 % band in the same
    bins."""
    n_rows = len(pb.rows.x)
    g = np.column_stack([t.values for t in terms] or [np.zeros(n_rows)])  # (rows, k)
    c = c if len(c) else np.zeros(1)
    cov = cov if cov.size else np.zeros((1, 1))
    raw = pb.carrier[:, None] * g[pb.cell_rows]
    r_adj = pb.y_raw.copy()
    if pb.q is not None:
        # the base's share of the joint fit: the projection of what the shape leaves
        rest = pb.y_raw - _times(raw, c)
        r_adj = pb.y_raw - _times(pb.q, _gram(pb.q, rest))
    w = np.bincount(pb.cell_rows, weights=pb.carrier**2, minlength=n_rows)
    s = np.bincount(pb.cell_rows, weights=pb.carrier * r_adj, minlength=n_rows)
    have = w > 1e-12 * max(float(np.max(w)), 1e-300)
    f_row = np.where(have, s / np.where(have, w, 1.0), np.nan)
    fit_row = g @ c
    band_row = _Z95 * np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", g, cov, g), 0.0))
    if var == "time":
        xv = pb.rows.t_rel
        dirs = np.zeros(n_rows)
    else:
        xv = pb.rows.x
        dirs = pb.rows.rate if any(t.family == "direction" for t in terms) else np.zeros(n_rows)
    edges = np.linspace(float(np.min(xv)), float(np.max(xv)) + 1e-12, BINS + 1)
    idx = np.clip(np.searchsorted(edges, xv, side="right") - 1, 0, BINS - 1)
    points: dict[str, list[float]] = {"x": [], "f": [], "sd": [], "direction": []}
    curve: dict[str, list[float]] = {"x": [], "f": [], "lo": [], "hi": [], "direction": []}
    for dr in np.unique(dirs):
        for b in range(BINS):
            sel = (idx == b) & (dirs == dr) & have
            if not sel.any():
                continue
            ww = w[sel]
            points["x"].append(float(np.average(xv[sel], weights=ww)))
            points["f"].append(float(np.average(f_row[sel], weights=ww)))
            points["sd"].append(float(1.0 / math.sqrt(float(ww.sum()))))
            points["direction"].append(int(dr))
            fb = float(np.average(fit_row[sel], weights=ww))
            bb = float(np.average(band_row[sel], weights=ww))
            curve["x"].append(points["x"][-1])
            curve["f"].append(fb)
            curve["lo"].append(fb - bb)
            curve["hi"].append(fb + bb)
            curve["direction"].append(int(dr))
    return points, curve


def _public(shape: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in shape.items() if not k.startswith("_")}


def shape_of_series(
    f: ArrayLike,
    x: ArrayLike,
    t: ArrayLike,
    sd: ArrayLike | None = None,
    *,
    segments: ArrayLike | None = None,
    unit: str = "",
    xunit: str = "",
    variable: str = "deflection",
) -> dict[str, Any]:
    """The shape of an equivalent-force series f (k,) at an element against its deflection (or
    load) x (k,) and time t (k,) (s, rows in time order within each segment: a recording),
    with the standard deviation sd of each value (scalar or (k,); default: estimated from what
    a general smooth function leaves). Returns evidence.shape's keys (see fit_shape)."""
    f = np.asarray(f, dtype=np.float64)
    rows = _rows(x, t, segments)
    if sd is None:
        probe = _Problem(f, np.ones(len(f)), np.arange(len(f)), rows)
        cols = [probe.col(np.ones(len(f)))] + probe.smooth_cols()
        c2, _ = probe.chi2(cols)
        sd = math.sqrt(max(c2 / max(len(f) - len(cols), 1), 1e-300))
    sd = np.broadcast_to(np.asarray(sd, dtype=np.float64), f.shape)
    pb = _Problem(f / sd, 1.0 / sd, np.arange(len(f)), rows)
    return _public(fit_shape(pb, unit, xunit, variable))


# ---------------------------------------------------------------------------------------------
# The elements of the fitted model


@dataclass
class _Element:
    location: str
    kind: str  # "outrigger", "wheel", "channel"
    quantity: str
    unit: str
    variable: str  # "deflection" or "load"
    x_label: str
    x_unit: str
    carrier: np.ndarray  # (cells,) d residual per unit of the extra, sign: r ~ carrier * f
    x: np.ndarray  # (rows,)


def _static_q(pl: Plant, p: np.ndarray, eff: Effects) -> np.ndarray | None:
    """(n, 13) q of the fitted model's static path at the recording's rows."""
    d = pl.data
    try:
        if not d.quasi_static:
            from .dynamics import static_poses

            poses = static_poses(pl.vehicle, d, eff.payload)
            return np.asarray(sim.simulate_static(pl.vehicle, poses, p, eff.extensions()).q)
        poses = pl.poses(eff)
        if eff.path_dependent:
            return np.asarray(sim.simulate_static(pl.vehicle, poses, p, eff.extensions()).q)
        q = sim.simulate_static(pl.vehicle, poses[d.uniq], p, eff.extensions()).q
        q_rows: np.ndarray = np.asarray(q)[d.inverse]
        return q_rows
    except (RuntimeError, ValueError):
        return None


def _ratio(de17: np.ndarray, a: int, b: int, sigma: np.ndarray) -> np.ndarray:
    """Per row, the ratio of two collinear sensitivity directions (a over b), channels weighted
    by their noise."""
    da = de17[a] / sigma[:, None]
    db = de17[b] / sigma[:, None]
    den = np.einsum("ij,ij->j", db, db)
    return np.where(den > 0, np.einsum("ij,ij->j", da, db) / np.where(den > 0, den, 1.0), 0.0)


def _elements(
    model: ExtendedModel, z: np.ndarray, channels: list[str]
) -> tuple[list[_Element], np.ndarray, np.ndarray]:
    """The candidate elements (outriggers, wheels, the structured channels), the rows of every
    cell (global over the recordings) and the recording index of every row."""
    from .refit import column_block

    ctx = model.ctx
    p, eff = model.unpack(z)
    lay = ctx.layout
    phys = all(k in lay for k in ("ground_outrigger", "ground_wheel", "joint_k3", "tyre_k3"))
    cols: list[Column] = []
    if phys:
        for fld in ("ground_outrigger", "joint_k3", "ground_wheel", "tyre_k3"):
            cols += [Column("e", de=ctx.de(fld, m)) for m in range(4)]
    carriers: dict[str, list[np.ndarray]] = {}
    xs: dict[str, list[np.ndarray]] = {}
    meta: dict[str, tuple[Any, ...]] = {}
    cell_rows, row_seg = [], []
    offset = 0
    k_l = float(p[0])
    k_g = float(p[1])
    k_w = [float(p[8]), float(p[8]), float(p[9]), float(p[9])]
    for s, pl in enumerate(model.plants):
        d = pl.data
        n = len(d.t)
        cells = d.cells
        cell_rows.append(cells % n + offset)
        row_seg.append(np.full(n, s))
        offset += n
        if phys:
            _, jac = column_block(pl, p, eff, cols)
            _, _, de17 = pl.sensitivities(p, eff)
            q = _static_q(pl, p, eff)
            go, jk, gw, tk = (
                lay[f].start for f in ("ground_outrigger", "joint_k3", "ground_wheel", "tyre_k3")
            )
            for m, corner in enumerate(CORNERS):
                # outrigger m: tau in the hinge ~ a ground height c tau under its plate
                # (c from the exact joint_k3 direction, which is tau = k3 dbeta^3)
                key = f"outrigger {corner}"
                if q is not None:
                    dbeta = q[:, m]
                    rho = _ratio(de17, jk + m, go + m, d.sigma)
                    w3 = dbeta**3
                    den = float(w3 @ w3)
                    c = float(rho @ w3) / den if den > 0 else 0.0
                    if c == 0.0 or not math.isfinite(c):
                        c = -1.0 / k_l
                    carriers.setdefault(key, []).append(-jac[:, m] * c)
                    xs.setdefault(key, []).append(dbeta)
                    meta[key] = ("outrigger", "extra hinge torque", "N m", "deflection",
                                 f"hinge deflection dbeta_{corner}", "rad")  # fmt: skip
                else:
                    # no q: the extra force at the plate against the plate's load
                    carriers.setdefault(key, []).append(-jac[:, m] / k_g)
                    xs.setdefault(key, []).append(pl.outputs(p, eff)[:, m])
                    meta[key] = ("outrigger", "extra plate force", "N", "load",
                                 f"plate load FO_{corner}", "N")  # fmt: skip
                # wheel j: an extra force f ~ a ground height f / kW under the tyre
                key = f"wheel {corner}"
                rho = _ratio(de17, tk + m, gw + m, d.sigma)
                carriers.setdefault(key, []).append(-jac[:, 8 + m] / k_w[m])
                xs.setdefault(key, []).append(np.cbrt(rho * k_w[m]))
                meta[key] = ("wheel", "extra tyre force", "N", "deflection",
                             f"tyre compression beyond preload at {corner}", "m")  # fmt: skip
        view = None
        for key in channels:
            name, _, ch = key.rpartition(":")
            car = np.zeros(len(cells))
            if ch in CHANNELS and (not name or name == d.name):
                i = CHANNELS.index(ch)
                car[cells // n == i] = 1.0 / d.sigma[i]
            if view is None:
                view = model.views(z)[s]
            carriers.setdefault(key, []).append(car)
            i = CHANNELS.index(ch) if ch in CHANNELS else 0
            xs.setdefault(key, []).append(view[:, i])
            unit = "N" if ch.startswith("F") else ("um/m" if ch == "ladder_strain" else "rad")
            meta[key] = ("channel", "extra reading", unit, "load", f"modelled {ch}", unit)
    out = []
    for key, parts in carriers.items():
        car = np.concatenate(parts)
        if not np.any(car):
            continue
        kind, qty, unit, var, xl, xu = meta[key]
        out.append(_Element(key, kind, qty, unit, var, xl, xu, car, np.concatenate(xs[key])))
    return out, np.concatenate(cell_rows), np.concatenate(row_seg)


def characterise(model: ExtendedModel, fit: FitResult, channels: list[str]) -> dict[str, Any]:
    """The `unexplained` finding's place and shape for the fitted model (ExtendedModel) and its
    fit (FitResult), with `channels` the structured channels left: {"location", "delta_ic",
    "evidence": {"shape", "channels"}}. The element is the one where a general smooth function
    of its deflection and time removes the most chi^2 (the fit's own parameters free); delta_ic
    is the chi^2 the shape removes minus its k ln n (k: its coefficients, knees and times)."""
    r = fit.r
    base = fit.jac
    elements, cell_rows, row_seg = _elements(model, fit.z, channels)
    t_all = np.concatenate([pl.data.t for pl in model.plants])
    best = None
    q = _orthonormal(base)
    y_perp = r - _times(q, _gram(q, r)) if q is not None else r
    for el in elements:
        rows = _rows(el.x, t_all, row_seg)
        gain = _general_gain(y_perp, q, el.carrier, cell_rows, rows)
        if best is None or gain > best[0]:
            best = (gain, el, rows)
    ev_channels = list(channels)
    if best is None:
        return {
            "location": channels[0] if channels else None,
            "delta_ic": math.nan,
            "evidence": {"shape": {"reading": "no simple shape"}, "channels": ev_channels},
        }
    _, el, rows = best
    pb = _Problem(r, el.carrier, cell_rows, rows, base, q)
    shape = fit_shape(pb, el.unit, el.x_unit, el.variable)
    delta_ic = shape["delta_chi2"] - shape["k"] * pb.log_n
    out = _public(shape)
    out = {
        "element": el.location,
        "kind": el.kind,
        "quantity": el.quantity,
        "unit": el.unit,
        "x_label": el.x_label if shape["variable"] != "time" else "time from the test's start",
        "x_unit": el.x_unit if shape["variable"] != "time" else "s",
        **out,
    }
    return {
        "location": el.location,
        "delta_ic": float(delta_ic),
        "evidence": {"shape": out, "channels": ev_channels},
    }
