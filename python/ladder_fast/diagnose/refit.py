"""Fitting the extended model: residuals in noise units, Jacobians, a bounded Levenberg-Marquardt,
the linearised screening of candidate/location pairs, and the information criterion."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..names import PARAM_NAMES
from .candidates import Candidate, Column, Context, Location
from .data import N_CH, RecordingData
from .model import Effects, Plant, sensor_jacobian, sensor_view

__all__ = ["Component", "ExtendedModel", "FitResult", "Trial", "bic", "lm_fit", "screen"]


@dataclass(frozen=True)
class Component:
    """One effect at one location in the extended model."""

    candidate: Candidate
    location: Location

    @property
    def label(self) -> str:
        return self.candidate.label(self.location)

    @property
    def n(self) -> int:
        return self.candidate.n_theta


class ExtendedModel:
    """The nominal model (stiffness p, some of it free) plus effect components.

    The vector z = [ln(p_j / p_ref_j) for the free stiffnesses, then each component's theta].
    residual(z): (reading - model as the sensor reads it) / sigma over every cell holding a
    reading, recordings one after another, channel-major within a recording.
    """

    def __init__(
        self,
        ctx: Context,
        plants: list[Plant],
        p_ref: np.ndarray,
        free: list[str],
        components: list[Component] | None = None,
    ):
        self.ctx = ctx
        self.plants = plants
        self.p_ref = np.asarray(p_ref, dtype=np.float64).copy()
        self.free = list(free)
        self.free_idx = np.array([PARAM_NAMES.index(n) for n in self.free], dtype=int)
        self.components = list(components or [])
        self.n_p = len(self.free)
        # the scales' sampling delay of each recording (a nuisance of the sensor model)
        self.delay_of = [d.name for d in ctx.datas if d.mask[:, :8].any() and len(d.t) > 2]
        self.delay_max = {
            d.name: float(np.median(np.diff(d.t))) for d in ctx.datas if d.name in self.delay_of
        }
        self.n_d = len(self.delay_of)
        self.k0 = self.n_p + self.n_d
        self.sizes = [c.n for c in self.components]
        self.nz = self.k0 + sum(self.sizes)
        self.n_cells = sum(d.n_cells for d in ctx.datas)

    # -- packing -------------------------------------------------------------------------

    def thetas(self, z: np.ndarray) -> list[np.ndarray]:
        out, k = [], self.k0
        for s in self.sizes:
            out.append(np.asarray(z[k : k + s], dtype=np.float64))
            k += s
        return out

    def unpack(self, z: np.ndarray) -> tuple[np.ndarray, Effects]:
        p = self.p_ref.copy()
        if self.n_p:
            p[self.free_idx] = self.p_ref[self.free_idx] * np.exp(z[: self.n_p])
        eff = Effects()
        for name, dz in zip(self.delay_of, z[self.n_p : self.k0], strict=True):
            eff.delay[name] = float(dz)
        for comp, th in zip(self.components, self.thetas(z), strict=True):
            comp.candidate.apply(eff, comp.location, th, self.ctx)
        return p, eff

    def delays(self, z: np.ndarray) -> dict[str, float]:
        return dict(zip(self.delay_of, z[self.n_p : self.k0].tolist(), strict=True))

    def z0(
        self,
        thetas: list[np.ndarray] | None = None,
        p: np.ndarray | None = None,
        delays: dict[str, float] | None = None,
    ) -> np.ndarray:
        z = np.zeros(self.nz)
        if p is not None and self.n_p:
            z[: self.n_p] = np.log(np.asarray(p)[self.free_idx] / self.p_ref[self.free_idx])
        for i, name in enumerate(self.delay_of):
            z[self.n_p + i] = (delays or {}).get(name, 0.5 * self.delay_max[name])
        k = self.k0
        for i, comp in enumerate(self.components):
            th = thetas[i] if thetas is not None else comp.candidate.neutral(comp.location)
            z[k : k + comp.n] = th
            k += comp.n
        return z

    def max_steps(self, z: np.ndarray) -> np.ndarray:
        out = [np.full(self.k0, np.inf)]
        for comp, th in zip(self.components, self.thetas(z), strict=True):
            out.append(comp.candidate.max_step(comp.location, th))
        return np.concatenate(out)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = [np.full(self.n_p, math.log(0.05)), np.zeros(self.n_d)]
        hi = [
            np.full(self.n_p, math.log(20.0)),
            np.array([self.delay_max[n] for n in self.delay_of]),
        ]
        for comp in self.components:
            a, b = comp.candidate.bounds(comp.location, self.ctx)
            lo.append(a)
            hi.append(b)
        return np.concatenate(lo), np.concatenate(hi)

    # -- evaluation ----------------------------------------------------------------------

    def views(self, z: np.ndarray) -> list[np.ndarray]:
        p, eff = self.unpack(z)
        return [sensor_view(pl.outputs(p, eff), eff, pl.data) for pl in self.plants]

    def residual(self, z: np.ndarray) -> np.ndarray:
        p, eff = self.unpack(z)
        parts = []
        for pl in self.plants:
            d = pl.data
            v = sensor_view(pl.outputs(p, eff), eff, d)
            parts.append(((d.meas - v) / d.sigma[None, :]).T[d.mask.T])  # channel-major
        return np.concatenate(parts)

    def residual_maps(self, z: np.ndarray) -> list[np.ndarray]:
        """(n, 17) residual per recording in noise units (NaN where no reading)."""
        out = []
        for pl, v in zip(self.plants, self.views(z), strict=True):
            d = pl.data
            r = (d.meas - v) / d.sigma[None, :]
            r[~d.mask] = np.nan
            out.append(r)
        return out

    def jacobian(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(r, J) with J = d r / d z (N, nz)."""
        p, eff = self.unpack(z)
        cols: list[Column | tuple[str, int]] = [("lnp", int(j)) for j in self.free_idx]
        cols += [Column("sensor", fn=_delay_column(name)) for name in self.delay_of]
        for comp, th in zip(self.components, self.thetas(z), strict=True):
            cols += comp.candidate.columns(eff, comp.location, th, self.ctx)
        rs, js = [], []
        for pl in self.plants:
            r, j = column_block(pl, p, eff, cols)
            rs.append(r)
            js.append(j)
        if len(js) == 1:
            return rs[0], js[0]
        return np.concatenate(rs), np.vstack(js)


def _delay_column(name: str) -> Callable[[RecordingData, np.ndarray, Effects], np.ndarray]:
    """d reading / d (sampling delay of the scales of recording `name`)."""
    from .model import backward_rate, lagged

    def fn(data: RecordingData, y: np.ndarray, eff: Effects) -> np.ndarray:
        out = np.zeros((len(y), N_CH))
        if data.name != name:
            return out
        x = np.array(y, dtype=np.float64)
        x[:, :4] += data.plate
        rate = np.zeros_like(x)
        rate[:, :8] = backward_rate(x[:, :8], data.t)
        out[:, :8] = -(lagged(rate, data, eff.tau) * eff.gain[None, :])[:, :8]
        return out

    return fn


def column_block(
    pl: Plant, p: np.ndarray, eff: Effects, cols: Sequence[Column | tuple[str, int]]
) -> tuple[np.ndarray, np.ndarray]:
    """Residual (cells,) and d residual / d column (cells, k) of one recording, channel-major
    like `ExtendedModel.residual`."""
    d = pl.data
    need_sens = any(isinstance(c, tuple) or (isinstance(c, Column) and c.kind == "e") for c in cols)
    joints = any(isinstance(c, Column) and c.joints for c in cols)
    if need_sens:
        y, dyp, dye = pl.sensitivities(p, eff, joints=joints)
    else:
        y, dyp, dye = pl.outputs(p, eff), None, None
    n = len(y)
    k_all = len(cols)
    dv = np.zeros((k_all, N_CH, n))
    plant_idx: list[int] = []
    lnp_k: list[int] = []
    lnp_j: list[int] = []
    e_idx: list[int] = []
    e_dirs: list[np.ndarray] = []
    for k, c in enumerate(cols):
        if isinstance(c, tuple):  # ("lnp", j)
            j = c[1]
            if dyp is not None:
                lnp_k.append(k)
                lnp_j.append(j)
            else:

                def perturb(
                    pp: np.ndarray, ee: Effects, dd: float, j: int = j
                ) -> tuple[np.ndarray, Effects]:
                    pp[j] *= math.exp(dd)
                    return pp, ee

                dv[k] = pl.fd(p, eff, perturb, 1e-3).T
            plant_idx.append(k)
        elif c.kind == "e":
            assert c.de is not None  # a column of kind "e" has its direction
            if dye is not None:
                e_idx.append(k)
                e_dirs.append(c.de)
            else:
                scale = 1.0 / max(float(np.max(np.abs(c.de))), 1e-300)

                if c.shape is not None:
                    raise ValueError("a time profile needs the static path's sensitivities")

                def perturb_e(
                    pp: np.ndarray, ee: Effects, dd: float, de: np.ndarray = c.de
                ) -> tuple[np.ndarray, Effects]:
                    _add_e(ee, de * dd)
                    return pp, ee

                dv[k] = pl.fd(p, eff, perturb_e, 1e-4 * scale).T
            plant_idx.append(k)
        elif c.kind == "fd":
            assert c.perturb is not None  # a column of kind "fd" has its perturbation
            dv[k] = pl.fd(p, eff, c.perturb, c.h, central=c.central).T
            plant_idx.append(k)
    for k, j in zip(lnp_k, lnp_j, strict=True):
        assert dyp is not None  # lnp_k holds entries only when dyp was computed
        dv[k] = dyp[j] * p[j]
    for k, de in zip(e_idx, e_dirs, strict=True):
        assert dye is not None  # e_idx holds entries only when dye was computed
        # de is sparse (one to eight entries): axpy, not a BLAS call on a busy machine
        for i_e in np.flatnonzero(de):
            if i_e < dye.shape[0]:
                dv[k] += de[i_e] * dye[i_e]
        col = cols[k]
        assert isinstance(col, Column)
        if col.shape is not None:  # e changes along de by shape(time from the first row)
            dv[k] *= col.shape(d.t - d.t[0])[None, :]
    if plant_idx:
        if len(plant_idx) == k_all:
            dv = sensor_jacobian(dv, eff, d)
        else:
            sub = np.array(plant_idx)
            dv[sub] = sensor_jacobian(dv[sub], eff, d)
    after = [k for k, c in enumerate(cols) if isinstance(c, Column) and c.after_logger]
    for k, c in enumerate(cols):
        if isinstance(c, Column) and c.kind == "sensor" and not c.after_logger:
            assert c.fn is not None  # a column of kind "sensor" has its derivative
            dv[k] = c.fn(d, y, eff).T
    if eff.logger:
        before = np.array([k for k in range(k_all) if k not in after], dtype=int)
        for fault in eff.logger:
            dv[before] = fault.jacobian(dv[before], d)
    for k in after:
        col = cols[k]
        assert isinstance(col, Column) and col.fn is not None  # `after` holds sensor columns
        dv[k] = col.fn(d, y, eff).T
    v = sensor_view(y, eff, d)
    cells = d.cells
    res = ((d.meas - v) / d.sigma[None, :]).T.reshape(-1)[cells]
    dvt = dv.transpose(1, 2, 0) * (-1.0 / d.sigma)[:, None, None]  # (17, n, k)
    jac = dvt.reshape(N_CH * n, k_all)[cells]
    return res, jac


def _add_e(eff: Effects, de: np.ndarray) -> None:
    from .model import ext_layout

    for name, sl in ext_layout().items():
        if name in eff.ext:
            eff.ext[name] = eff.ext[name] + de[sl]


# ---------------------------------------------------------------------------------------------
# Levenberg-Marquardt with bounds


@dataclass
class FitResult:
    z: np.ndarray
    r: np.ndarray
    jac: np.ndarray
    cost: float
    iterations: int
    evaluations: int
    converged: bool
    cov: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def sd(self) -> np.ndarray:
        if self.cov is None:
            return np.full(len(self.z), np.nan)
        sd: np.ndarray = np.sqrt(np.maximum(np.diag(self.cov), 0.0))
        return sd


def _covariance(jac: np.ndarray) -> np.ndarray:
    fim = jac.T @ jac
    d = np.sqrt(np.maximum(np.diag(fim), 1e-300))
    scaled = fim / np.outer(d, d)
    try:
        inv = np.linalg.inv(scaled)
    except np.linalg.LinAlgError:
        inv = np.linalg.pinv(scaled)
    cov: np.ndarray = inv / np.outer(d, d)
    return cov


def lm_fit(
    model: ExtendedModel,
    z0: np.ndarray,
    *,
    max_iterations: int = 12,
    tol_sd: float = 0.02,
    z_fallback: np.ndarray | None = None,
) -> FitResult:
    """Bounded Levenberg-Marquardt (Marquardt scaling, projection on the box) on model.residual.
    Stops when every step is below tol_sd of the parameter's standard deviation or the cost
    stalls."""
    lo, hi = model.bounds()
    z = np.clip(np.asarray(z0, dtype=np.float64), lo, hi)
    z_safe = np.clip(np.asarray(z_fallback if z_fallback is not None else z0), lo, hi)
    for attempt in range(6):
        try:
            r, jac = model.jacobian(z)
            if np.all(np.isfinite(r)):
                break
        except (RuntimeError, ValueError):
            if attempt == 5:
                raise
        # a start the simulator cannot solve (e.g. a linearised step far too large): go back
        # halfway towards the safe start
        z = z_safe + 0.5 * (z - z_safe) if attempt < 4 else z_safe.copy()
    cost = float(r @ r)
    evals = 1
    lam = 1e-4
    it = 0
    converged = False
    if model.nz == 0:
        return FitResult(z, r, jac, cost, 0, evals, True, np.zeros((0, 0)))
    while it < max_iterations:
        it += 1
        fim = jac.T @ jac
        grad = jac.T @ r
        dscale = np.sqrt(np.maximum(np.diag(fim), 1e-300))
        free = ~(((z <= lo) & (grad > 0)) | ((z >= hi) & (grad < 0)))
        if not free.any():
            converged = True
            break
        fs = fim[np.ix_(free, free)] / np.outer(dscale[free], dscale[free])
        gs = grad[free] / dscale[free]
        try:
            sd = np.sqrt(np.maximum(np.diag(np.linalg.pinv(fs)), 1e-300)) / dscale[free]
        except np.linalg.LinAlgError:
            sd = 1.0 / dscale[free]
        accepted = False
        while lam < 1e8:
            a = fs + lam * np.eye(len(fs))
            try:
                step_s = -np.linalg.solve(a, gs)
            except np.linalg.LinAlgError:
                step_s = -np.linalg.lstsq(a, gs, rcond=None)[0]
            step = np.zeros_like(z)
            step[free] = step_s / dscale[free]
            ratio = float(np.max(np.abs(step) / model.max_steps(z)))
            if ratio > 1.0:  # the trust region of a strongly nonlinear parameter
                step /= ratio
            z_new = np.clip(z + step, lo, hi)
            moved = np.abs(z_new - z)[free]
            if np.all(moved < tol_sd * sd):
                converged = True
                break
            try:
                r_new = model.residual(z_new)
            except (RuntimeError, ValueError):
                r_new = None
            evals += 1
            c_new = (
                float(r_new @ r_new) if r_new is not None and np.all(np.isfinite(r_new)) else np.inf
            )
            if c_new < cost:
                small = (cost - c_new) < 1e-6 * cost + 1e-3
                z, cost = z_new, c_new
                r, jac = model.jacobian(z)
                evals += 1
                lam = max(lam / 5.0, 1e-7)
                accepted = True
                if small and np.all(moved < 0.5 * sd):
                    converged = True
                break
            lam = max(lam * 8.0, 1e-3)
        if converged or not accepted:
            converged = converged or not accepted
            break
    cov = _covariance(jac)
    return FitResult(z, r, jac, float(r @ r), it, evals, converged, cov)


# ---------------------------------------------------------------------------------------------
# Information criterion and linearised screening


def bic(cost: float, k: int, n: int) -> float:
    """Bayesian information criterion with the noise level known from the sensor model:
    -2 ln L = chi^2 (the residuals are in noise units) plus k ln n."""
    return float(cost + k * math.log(max(n, 2)))


@dataclass
class Trial:
    """A set of accepted components, its extended model and its fit (one step of the search)."""

    components: list[Component]
    model: ExtendedModel
    fit: FitResult

    @property
    def bic(self) -> float:
        return bic(self.fit.cost, self.model.nz, self.model.n_cells)


@dataclass
class ScreenRow:
    component: Component
    delta_chi2: float
    theta_lin: np.ndarray
    delta_bic: float


def screen(
    base: ExtendedModel,
    fit: FitResult,
    pairs: list[Component],
) -> list[ScreenRow]:
    """Linearised (Gauss-Newton) score of each candidate/location on top of a fitted base:
    the chi^2 drop of one Gauss-Newton step with the base's parameters free too (the column
    space of the candidate orthogonalised against the base Jacobian)."""
    p, eff = base.unpack(fit.z)
    ctx = base.ctx
    n = base.n_cells
    r = fit.r
    q_base = None
    if fit.jac.shape[1]:
        jb = fit.jac / np.maximum(np.linalg.norm(fit.jac, axis=0), 1e-300)
        q_base, rr = np.linalg.qr(jb)
        keep = np.abs(np.diag(rr)) > 1e-10
        q_base = q_base[:, keep]
    rows: list[ScreenRow] = []
    # one Jacobian block per recording for all pairs at once
    all_cols: list[Column] = []
    spans = []
    thetas0 = []
    for comp in pairs:
        th0 = comp.candidate.neutral(comp.location)
        thetas0.append(th0)
        cols = comp.candidate.columns(eff, comp.location, th0, ctx)
        spans.append((len(all_cols), len(all_cols) + len(cols)))
        all_cols += cols
    if not all_cols:
        return rows
    blocks = [column_block(pl, p, eff, all_cols)[1] for pl in base.plants]
    jall = np.asfortranarray(np.vstack(blocks))
    raw_norm = np.sqrt(np.einsum("ij,ij->j", jall, jall))
    if q_base is not None:
        jall = jall - q_base @ (q_base.T @ jall)
    # everything per candidate from the small Gram matrix of the orthogonalised columns
    gram = jall.T @ jall
    b = jall.T @ r
    perp_norm = np.sqrt(np.maximum(np.diag(gram), 0.0))
    log_n = math.log(max(n, 2))
    for comp, (a, c), th0 in zip(pairs, spans, thetas0, strict=True):
        if not np.any(perp_norm[a:c] > 1e-7 * np.maximum(raw_norm[a:c], 1e-300)):
            rows.append(ScreenRow(comp, 0.0, th0, -np.inf))
            continue
        g = gram[a:c, a:c]
        d = np.sqrt(np.maximum(np.diag(g), 1e-300))
        gs = g / np.outer(d, d) + 1e-12 * np.eye(c - a)
        sol_s = np.linalg.lstsq(gs, -b[a:c] / d, rcond=1e-10)[0]
        sol = sol_s / d
        dchi2 = float(-(2 * b[a:c] @ sol + sol @ g @ sol))
        lo, hi = comp.candidate.bounds(comp.location, ctx)
        th = np.clip(th0 + sol, lo, hi)
        rows.append(ScreenRow(comp, dchi2, th, dchi2 - comp.n * log_n))
    return rows
