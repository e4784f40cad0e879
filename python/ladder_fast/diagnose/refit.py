"""Fitting the extended model: residuals in noise units, Jacobians, a bounded Levenberg-Marquardt,
the linearised screening of candidate/location pairs, and the information criterion."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import sim
from .candidates import Candidate, Column, Context, Location
from .data import N_CH
from .model import Effects, Plant, sensor_jacobian, sensor_view

__all__ = ["Component", "ExtendedModel", "FitResult", "bic", "lm_fit", "screen"]

PARAM_NAMES = tuple(sim.PARAM_NAMES)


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
        return len(self.candidate.names)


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
        self.sizes = [c.n for c in self.components]
        self.nz = self.n_p + sum(self.sizes)
        self.n_cells = sum(d.n_cells for d in ctx.datas)

    # -- packing -------------------------------------------------------------------------

    def thetas(self, z: np.ndarray) -> list[np.ndarray]:
        out, k = [], self.n_p
        for s in self.sizes:
            out.append(np.asarray(z[k : k + s], dtype=np.float64))
            k += s
        return out

    def unpack(self, z: np.ndarray) -> tuple[np.ndarray, Effects]:
        p = self.p_ref.copy()
        if self.n_p:
            p[self.free_idx] = self.p_ref[self.free_idx] * np.exp(z[: self.n_p])
        eff = Effects()
        for comp, th in zip(self.components, self.thetas(z), strict=True):
            comp.candidate.apply(eff, comp.location, th, self.ctx)
        return p, eff

    def z0(self, thetas: list[np.ndarray] | None = None, p: np.ndarray | None = None) -> np.ndarray:
        z = np.zeros(self.nz)
        if p is not None and self.n_p:
            z[: self.n_p] = np.log(np.asarray(p)[self.free_idx] / self.p_ref[self.free_idx])
        k = self.n_p
        for i, comp in enumerate(self.components):
            th = thetas[i] if thetas is not None else comp.candidate.neutral(comp.location)
            z[k : k + comp.n] = th
            k += comp.n
        return z

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = [np.full(self.n_p, math.log(0.05))]
        hi = [np.full(self.n_p, math.log(20.0))]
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
            parts.append(((d.meas - v) / d.sigma[None, :]).T[d.mask.T])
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
        for comp, th in zip(self.components, self.thetas(z), strict=True):
            cols += comp.candidate.columns(eff, comp.location, th, self.ctx)
        rs, js = [], []
        for pl in self.plants:
            r, j = column_block(pl, p, eff, cols)
            rs.append(r)
            js.append(j)
        return np.concatenate(rs), np.vstack(js)


def column_block(
    pl: Plant, p: np.ndarray, eff: Effects, cols: list
) -> tuple[np.ndarray, np.ndarray]:
    """Residual (cells,) and d residual / d column (cells, k) of one recording."""
    d = pl.data
    need_sens = pl.data.quasi_static and any(
        (isinstance(c, tuple)) or (isinstance(c, Column) and c.kind == "e") for c in cols
    )
    if need_sens:
        y, dyp, dye = pl.sensitivities(p, eff)
    else:
        y, dyp, dye = pl.outputs(p, eff), None, None
    n = len(y)
    plant_cols = np.zeros((n, N_CH, len(cols)))
    sensor_cols = np.zeros((n, N_CH, len(cols)))
    is_plant = np.zeros(len(cols), dtype=bool)
    for k, c in enumerate(cols):
        if isinstance(c, tuple):  # ("lnp", j)
            j = c[1]
            if dyp is not None:
                plant_cols[:, :, k] = dyp[:, :, j] * p[j]
            else:
                h = 1e-3

                def perturb(pp, ee, dd, j=j):
                    pp[j] *= math.exp(dd)
                    return pp, ee

                plant_cols[:, :, k] = pl.fd(p, eff, perturb, h)
            is_plant[k] = True
        elif c.kind == "e":
            if dye is not None:
                plant_cols[:, :, k] = dye @ c.de
            else:
                scale = 1.0 / max(float(np.max(np.abs(c.de))), 1e-300)
                h = 1e-4 * scale

                def perturb(pp, ee, dd, de=c.de):
                    _add_e(ee, de * dd)
                    return pp, ee

                plant_cols[:, :, k] = pl.fd(p, eff, perturb, h)
            is_plant[k] = True
        elif c.kind == "fd":
            plant_cols[:, :, k] = pl.fd(p, eff, c.perturb, c.h)
            is_plant[k] = True
        else:
            sensor_cols[:, :, k] = c.fn(d, y, eff)
    dv = sensor_cols
    if is_plant.any():
        dv[:, :, is_plant] = sensor_jacobian(plant_cols[:, :, is_plant], eff, d)
    v = sensor_view(y, eff, d)
    r = ((d.meas - v) / d.sigma[None, :]).T[d.mask.T]
    jac = -(dv / d.sigma[None, :, None]).transpose(1, 0, 2)[d.mask.T]
    return r, jac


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
        return np.sqrt(np.maximum(np.diag(self.cov), 0.0))


def _covariance(jac: np.ndarray) -> np.ndarray:
    fim = jac.T @ jac
    d = np.sqrt(np.maximum(np.diag(fim), 1e-300))
    scaled = fim / np.outer(d, d)
    try:
        inv = np.linalg.inv(scaled)
    except np.linalg.LinAlgError:
        inv = np.linalg.pinv(scaled)
    return inv / np.outer(d, d)


def lm_fit(
    model: ExtendedModel,
    z0: np.ndarray,
    *,
    max_iterations: int = 12,
    tol_sd: float = 0.02,
) -> FitResult:
    """Bounded Levenberg-Marquardt (Marquardt scaling, projection on the box) on model.residual.
    Stops when every step is below tol_sd of the parameter's standard deviation or the cost
    stalls."""
    lo, hi = model.bounds()
    z = np.clip(np.asarray(z0, dtype=np.float64), lo, hi)
    r, jac = model.jacobian(z)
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
            c_new = float(r_new @ r_new) if r_new is not None and np.all(np.isfinite(r_new)) else np.inf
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
    rows = []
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
    blocks = []
    for pl in base.plants:
        _, jb_ = column_block(pl, p, eff, all_cols)
        blocks.append(jb_)
    jall = np.vstack(blocks) if blocks else np.zeros((len(r), 0))
    for comp, (a, b), th0 in zip(pairs, spans, thetas0, strict=True):
        jc = jall[:, a:b]
        if q_base is not None:
            jc_perp = jc - q_base @ (q_base.T @ jc)
        else:
            jc_perp = jc
        norms = np.linalg.norm(jc_perp, axis=0)
        if not np.any(norms > 1e-9 * max(np.linalg.norm(jc), 1e-300)):
            rows.append(ScreenRow(comp, 0.0, th0, -np.inf))
            continue
        sol, *_ = np.linalg.lstsq(jc_perp, -r, rcond=None)
        pred = jc_perp @ sol
        dchi2 = float(2 * (-r @ pred) - pred @ pred) if False else float(-(2 * r @ pred + pred @ pred))
        th = th0 + sol
        lo, hi = comp.candidate.bounds(comp.location, ctx)
        th = np.clip(th, lo, hi)
        rows.append(ScreenRow(comp, dchi2, th, dchi2 - comp.n * math.log(max(n, 2))))
    return rows
