"""Monte Carlo of the dynamic outreach limit: per swing angle the quantiles of the dynamic (and the
static) critical length under sampled stiffness, set-up offsets and payload, local or on Dask.

The inputs are those of the static study (`liftoff.montecarlo`): stiffness p log-normal (from the
identification's intervals or a spread file), cage payload, the set-up offset of each outrigger
plate (its ground height, the extensions e[0..4]) and swing-angle jitter, drawn exactly as
`montecarlo.draw_block` draws them (the same seed gives the same samples as `ladder-fast
montecarlo`). Each sample's envelope is `envelope.dynamic_envelope` at all angles with that
sample's inputs; the samples are independent tasks, run on local threads (the core releases
the GIL) or on any executor with `submit` (a `distributed.Client`), and each is deterministic,
so the result does not depend on where it ran. A sample with no limit in range counts as
+inf in the quantiles (reported as null), one unloaded at length_min as length_min.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from ..liftoff import montecarlo as mc
from ..liftoff.liftoff import ladder_length_range
from ..model import sim
from .envelope import BELOW_RANGE, ENVELOPE_TOL, LIMIT, NO_LIMIT, Envelope, dynamic_envelope
from .maneuvers import Maneuver

__all__ = [
    "QUANTILES",
    "DynamicMonteCarlo",
    "EnvelopePlan",
    "evaluate_samples",
    "run_envelope_montecarlo",
]

#: The quantiles reported per angle.
QUANTILES = ("0.05", "0.5", "0.95")


@dataclass(frozen=True)
class EnvelopePlan:
    """What a worker needs for its samples (picklable): the vehicle file's text, the maneuver,
    the angles (deg), the pose and the drawn inputs of every sample."""

    vehicle_toml: str
    vehicle_source: str
    maneuver: Maneuver
    theta_deg: tuple[float, ...]
    alpha_deg: float
    tol: float
    p: np.ndarray  # (N, 10)
    e: np.ndarray  # (N, 20)
    payload: np.ndarray  # (N,)
    jitter_deg: np.ndarray  # (N,)


@lru_cache(maxsize=8)
def _vehicle(toml: str, source: str) -> sim.Vehicle:
    return sim.Vehicle(_core.Vehicle.from_toml_str(toml, source), None)


def _value(L: float | None, status: str, lo: float) -> float:
    if status == LIMIT and L is not None:
        return float(L)
    return math.inf if status == NO_LIMIT else lo if status == BELOW_RANGE else math.nan


def evaluate_samples(
    plan: EnvelopePlan, indices: Sequence[int], workers: int = 1
) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """(index, dynamic (T,), static (T,)) critical lengths of each sample (m; +inf no limit in
    range, length_min when unloaded there), its envelope on `workers` threads."""
    vehicle = _vehicle(plan.vehicle_toml, plan.vehicle_source)
    lo = float(vehicle.ladder["length_min"])
    out = []
    for i in indices:
        thetas = [th + float(plan.jitter_deg[i]) for th in plan.theta_deg]
        env = dynamic_envelope(
            vehicle,
            thetas,
            plan.maneuver,
            alpha_deg=plan.alpha_deg,
            payload=float(plan.payload[i]),
            p=plan.p[i],
            ext=plan.e[i],
            tol=plan.tol,
            workers=workers,
        )
        dyn = np.array([_value(r.L_crit_dynamic, r.dynamic_status, lo) for r in env.rows])
        sta = np.array([_value(r.L_crit_static, r.static_status, lo) for r in env.rows])
        out.append((int(i), dyn, sta))
    return out


def _quantiles(x: np.ndarray) -> dict[str, float | None]:
    """Empirical quantiles (the inverse of the empirical distribution: each one is a sample's
    value), +inf (no limit in range) kept in the ordering; an infinite quantile is null."""
    x = x[~np.isnan(x)]
    if x.size == 0:
        return {q: None for q in QUANTILES}
    out: dict[str, float | None] = {}
    for q in QUANTILES:
        v = float(np.quantile(x, float(q), method="inverted_cdf"))
        out[q] = v if math.isfinite(v) else None
    return out


@dataclass
class DynamicMonteCarlo:
    """The study's result: per angle the nominal limits and the quantiles of the samples' dynamic
    and static limits (m), the share of samples without a limit in range; the per-sample values
    (samples, T), the spread, seed, wall time."""

    theta_deg: list[float]
    maneuver: Maneuver
    samples: int
    seed: int
    spread: mc.Spread
    nominal_dynamic: list[float | None]
    nominal_static: list[float | None]
    dynamic: np.ndarray
    static: np.ndarray
    wall_s: float
    scheduler: str | None = None
    notes: list[str] = field(default_factory=list)

    def per_theta(self) -> list[dict[str, Any]]:
        rows = []
        for t, th in enumerate(self.theta_deg):
            d, s = self.dynamic[:, t], self.static[:, t]
            rows.append(
                {
                    "theta_deg": th,
                    "L_crit_dynamic_nominal": self.nominal_dynamic[t],
                    "L_crit_static_nominal": self.nominal_static[t],
                    "L_crit_dynamic_quantiles": _quantiles(d),
                    "L_crit_static_quantiles": _quantiles(s),
                    "p_no_dynamic_limit": float(np.mean(np.isinf(d))),
                    "loss_pct_median": _median_loss(d, s),
                }
            )
        return rows

    def to_json(self) -> dict[str, Any]:
        return {
            "samples": self.samples,
            "seed": self.seed,
            "spread": self.spread.to_json(),
            "wall_s": self.wall_s,
            "scheduler": self.scheduler,
            "per_theta": self.per_theta(),
            "quantiles": list(QUANTILES),
            "notes": self.notes,
            "definitions": {
                "L_crit_dynamic_quantiles": "quantiles over the samples of each sample's "
                "dynamic limit (m; null: beyond length_max)",
                "L_crit_static_quantiles": "the same for the static limit of the same samples",
                "loss_pct_median": "median over the samples of 100 (1 - dynamic / static)",
            },
        }

    def table(self) -> str:
        lines = [
            f"{'theta':>7} {'nominal':>9} {'q05':>8} {'median':>8} {'q95':>8}   (dynamic limit, "
            f"m, {self.samples} samples)"
        ]

        def f(x: float | None) -> str:
            return "-" if x is None else f"{x:.3f}"

        for row in self.per_theta():
            q = row["L_crit_dynamic_quantiles"]
            lines.append(
                f"{row['theta_deg']:7.1f} {f(row['L_crit_dynamic_nominal']):>9} "
                f"{f(q['0.05']):>8} {f(q['0.5']):>8} {f(q['0.95']):>8}"
            )
        return "\n".join(lines)


def _median_loss(d: np.ndarray, s: np.ndarray) -> float | None:
    ok = np.isfinite(d) & np.isfinite(s) & (s > 0)
    if not ok.any():
        return None
    return float(np.median(100.0 * (1.0 - d[ok] / s[ok])))


def run_envelope_montecarlo(
    vehicle: sim.Vehicle,
    theta_deg: Sequence[float],
    maneuver: Maneuver,
    samples: int,
    *,
    alpha_deg: float = 45.0,
    payload: float = 0.0,
    p: sim.Stiffness = None,
    spread: mc.Spread | None = None,
    seed: int = 0,
    tol: float = ENVELOPE_TOL,
    executor: Any = None,
    workers: int | None = None,
    progress: Callable[[int], None] | None = None,
    nominal: Envelope | None = None,
) -> DynamicMonteCarlo:
    """Quantiles of the dynamic limit per swing angle (deg) under the maneuver, over `samples`
    draws of `spread` (default montecarlo.DEFAULT_SPREAD) about the median stiffness p.

    executor None: the samples on `workers` local threads (default all cores), one envelope
    each. Else anything with submit(fn, *args) -> future.result() (a distributed.Client): one
    task per sample. progress(k) after every k finished samples. `nominal`: the envelope of the
    nominal inputs if already computed (same angles, maneuver, pose and tol), else run here."""
    if not isinstance(samples, int | np.integer) or samples < 1:
        raise ValueError(f"samples must be a positive integer, got {samples!r}")
    if vehicle.path is None:
        raise ValueError("the vehicle must come from a file (sim.load_vehicle) to reach workers")
    started = time.perf_counter()
    spread = mc.DEFAULT_SPREAD if spread is None else spread
    thetas = [float(x) for x in theta_deg]
    lo, hi = ladder_length_range(vehicle, None)
    p0 = sim.p_vector(vehicle, p)
    # the draws of the static study (montecarlo.draw_block), block by block
    draw_plan = mc.StudyPlan(
        vehicle_toml="",
        vehicle_source=str(vehicle.path),
        p0=p0,
        e0=sim.Extensions().vector(),
        spread=spread,
        theta=np.radians(thetas),
        alpha=math.radians(alpha_deg),
        payload=float(payload),
        length_range=(lo, hi),
        seed=int(seed),
        samples=int(samples),
        block_size=1024,
        n_bins=1,
        varied=(),
    )
    drawn = [mc.draw_block(draw_plan, b) for b in range(draw_plan.n_blocks)]
    plan = EnvelopePlan(
        vehicle_toml=Path(vehicle.path).read_text(encoding="utf-8"),
        vehicle_source=str(vehicle.path),
        maneuver=maneuver,
        theta_deg=tuple(thetas),
        alpha_deg=float(alpha_deg),
        tol=float(tol),
        p=np.concatenate([d[0] for d in drawn]),
        e=np.concatenate([d[1] for d in drawn]),
        payload=np.concatenate([d[2] for d in drawn]),
        jitter_deg=np.degrees(np.concatenate([d[3] for d in drawn])),
    )
    if nominal is None:
        nominal = dynamic_envelope(vehicle, thetas, maneuver, alpha_deg=alpha_deg,
                                   payload=payload, p=p0, tol=tol, workers=workers)  # fmt: skip
    dyn = np.full((samples, len(thetas)), np.nan)
    sta = np.full((samples, len(thetas)), np.nan)

    def take(results: list[tuple[int, np.ndarray, np.ndarray]]) -> None:
        for i, d, s in results:
            dyn[i], sta[i] = d, s
        if progress is not None:
            progress(len(results))

    scheduler = None
    if executor is None:
        n = workers or _cpu_count()
        with ThreadPoolExecutor(max_workers=n) as pool:
            futs = [pool.submit(evaluate_samples, plan, [i], 1) for i in range(samples)]
            try:
                for fut in futs:
                    take(fut.result())
            finally:
                for fut in futs:
                    fut.cancel()
    else:
        futs = [executor.submit(evaluate_samples, plan, [i], 1) for i in range(samples)]
        try:
            for fut in futs:
                take(fut.result())
        finally:
            for fut in futs:
                fut.cancel()
        address = getattr(getattr(executor, "scheduler", None), "address", None)
        scheduler = None if address is None else str(address)
    lo_v = float(vehicle.ladder["length_min"])
    return DynamicMonteCarlo(
        theta_deg=thetas,
        maneuver=maneuver,
        samples=int(samples),
        seed=int(seed),
        spread=spread,
        nominal_dynamic=[
            None if not math.isfinite(v := _value(r.L_crit_dynamic, r.dynamic_status, lo_v)) else v
            for r in nominal.rows
        ],  # fmt: skip
        nominal_static=[
            None if not math.isfinite(v := _value(r.L_crit_static, r.static_status, lo_v)) else v
            for r in nominal.rows
        ],  # fmt: skip
        dynamic=dyn,
        static=sta,
        wall_s=time.perf_counter() - started,
        scheduler=scheduler,
    )


def _cpu_count() -> int:
    import os

    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1
