"""The dynamic outreach limit: per swing angle, the static critical length and the longest one at
which no outrigger fully unloads during and after a maneuver (bisection over dynamic runs)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from matplotlib.projections.polar import PolarAxes

from ..errors import SimulationError
from ..liftoff.liftoff import critical_load
from ..model import sim
from ..names import CORNERS
from .ladder_mode import LadderPose, ladder_history, mode_frequency_hz, simulate_ladder_mode
from .maneuvers import Maneuver, ManeuverError
from .slewing import horizontal_mode_frequency_hz, maneuver_history, simulate_maneuver

__all__ = [
    "DT_OUT",
    "ENVELOPE_TOL",
    "Envelope",
    "EnvelopeRow",
    "ManeuverRun",
    "dynamic_envelope",
    "envelope_figure",
    "plot_envelope",
    "run_maneuver",
]

#: Width (m) of the final bracket of the bisection: L_crit_dynamic is its holding end.
ENVELOPE_TOL = 0.01
#: Spacing (s) of the outputs in which the least outrigger force is taken. The ladder mode
#: (0.3..3 Hz) moves a force extreme by at most (pi f dt)^2 / 2 ~ 5e-4 of its swing between
#: samples; a full unloading is caught exactly by the integrator's located lift-off events.
DT_OUT = 0.01
#: Integrator tolerances of the runs: the defaults of `sim.simulate_dynamic` (README decisions:
#: every output within 0.06 sensor sigma of a tight run, the same contact events).
RTOL, ATOL = 1e-5, 3e-9
_MAX_STEPS = 40

#: Status of a limit: "limit" (found inside the range), "no limit in range" (no length of the
#: vehicle's range unloads an outrigger), "unloaded at length_min" (an outrigger is unloaded
#: already at the shortest length: the limit lies below the range).
LIMIT, NO_LIMIT, BELOW_RANGE = "limit", "no limit in range", "unloaded at length_min"


@dataclass(frozen=True)
class ManeuverRun:
    """One dynamic run of a maneuver at a length: lifts (an outrigger fully unloaded at some
    time, located event or force 0), min_force (N, least FO over the run and the four
    outriggers), outrigger (the one with that least force, or the first to lift), t_min (s)."""

    length: float
    lifts: bool
    min_force: float
    outrigger: str
    t_min: float


def _check_alpha_path(vehicle: sim.Vehicle, maneuver: Maneuver, alpha0: float) -> None:
    """The drive must keep alpha within the vehicle's elevation range over the whole run."""
    tau = float(vehicle.ladder["elevation_time_constant"])
    t_end = maneuver.settle_time(tau, 0.0)
    # a first-order drive under a held command is monotone: its extremes lie at command rows
    t = np.unique(np.r_[np.linspace(0.0, t_end, 2001), maneuver.t[maneuver.t <= t_end]])
    lad = vehicle.ladder
    L = float(lad["length_min"])
    h = ladder_history(
        vehicle, LadderPose(0.0, L, 0.0), maneuver.t, maneuver.rate, alpha0, t, with_mode=False
    )
    lo, hi = float(lad["elevation_min"]), float(lad["elevation_max"])
    for a, bound, side in ((h.alpha.min(), lo, "below"), (h.alpha.max(), hi, "above")):
        if (a < bound - sim.ALPHA_TOL) if side == "below" else (a > bound + sim.ALPHA_TOL):
            raise ManeuverError(
                f"maneuver {maneuver.name}: from alpha {math.degrees(alpha0):g} deg the drive "
                f"goes to {math.degrees(a):.3g} deg, {side} the vehicle's range "
                f"{math.degrees(lo):g}..{math.degrees(hi):g} deg ([ladder] "
                "elevation_min_deg/elevation_max_deg)"
            )


def run_maneuver(
    vehicle: sim.Vehicle,
    maneuver: Maneuver,
    theta: float,
    alpha0: float,
    length: float,
    payload: float = 0.0,
    p: sim.Stiffness = None,
    ext: sim.ExtensionsArg = None,
) -> ManeuverRun:
    """The chassis under the maneuver at (theta, alpha0 rad, length m, payload kg): the load of
    MODEL.md sec. 7 with the ladder mode (one-way; a slewing maneuver: also the horizontal mode
    and the slewing loads, docs/LADDER_MODES.md), from the static equilibrium at rest, until
    the response has shown every extreme (`Maneuver.settle_time`)."""
    if maneuver.slews:
        return _run_slewing(vehicle, maneuver, theta, alpha0, length, payload, p, ext)
    tau = float(vehicle.ladder["elevation_time_constant"])
    period = 1.0 / mode_frequency_hz(vehicle, length)
    t_end = maneuver.settle_time(tau, period)
    t_out = np.unique(np.r_[np.arange(0.0, t_end, DT_OUT), t_end, maneuver.t])
    run = simulate_ladder_mode(
        vehicle,
        LadderPose(theta, length, payload),
        maneuver.t,
        maneuver.rate,
        alpha0,
        t_out,
        p=p,
        ext=ext,
        t0=0.0,
        rtol=RTOL,
        atol=ATOL,
    )
    return _outcome(length, t_out, run.y, run.contact, run.events)


def _run_slewing(
    vehicle: sim.Vehicle,
    maneuver: Maneuver,
    theta: float,
    alpha0: float,
    length: float,
    payload: float,
    p: sim.Stiffness,
    ext: sim.ExtensionsArg = None,
) -> ManeuverRun:
    """`run_maneuver` for a maneuver that slews (docs/LADDER_MODES.md): the elevation and slew
    drives, both bending modes and the slewing loads, one-way, until two periods of the slower
    mode after both drives have settled."""
    assert maneuver.slew_t is not None and maneuver.slew_rate is not None
    assert maneuver.slew_accel is not None
    tau = float(vehicle.ladder["elevation_time_constant"])
    f = min(mode_frequency_hz(vehicle, length), horizontal_mode_frequency_hz(vehicle, length))
    t_end = maneuver.settle_time(tau, 1.0 / f)
    t_out = np.unique(np.r_[np.arange(0.0, t_end, DT_OUT), t_end, maneuver.t, maneuver.slew_t])
    run = simulate_maneuver(
        vehicle,
        LadderPose(theta, length, payload),
        alpha0,
        t_out,
        elevation=(maneuver.t, maneuver.rate),
        slew=(maneuver.slew_t, maneuver.slew_rate, maneuver.slew_accel),
        p=p,
        ext=ext,
        t0=0.0,
        rtol=RTOL,
        atol=ATOL,
    )
    return _outcome(length, t_out, run.y, run.contact, run.events)


def _outcome(
    length: float,
    t_out: np.ndarray,
    y: np.ndarray,
    contact: np.ndarray,
    events: list[dict[str, Any]],
) -> ManeuverRun:
    """Whether a run lifts an outrigger, its least plate force, which one and when."""
    fo = y[:, :4]
    i, m = np.unravel_index(int(np.argmin(fo)), fo.shape)
    lifts_ev = [e for e in events if e["kind"] == "liftoff"]
    lifted = bool(lifts_ev) or not bool(contact.all()) or float(fo[i, m]) <= 0.0
    outrigger = lifts_ev[0]["outrigger"] if lifts_ev else CORNERS[int(m)]
    t_min = lifts_ev[0]["t"] if lifts_ev else float(t_out[i])
    return ManeuverRun(float(length), lifted, max(float(fo[i, m]), 0.0), outrigger, t_min)


@dataclass
class EnvelopeRow:
    """One swing angle: the static limit (liftoff.critical_load over the vehicle's range) and the
    dynamic one under the maneuver, each with its status (LIMIT, NO_LIMIT, BELOW_RANGE);
    outrigger (the one that unloads first under the maneuver, else statically), min_force_margin
    (N, the least FO over the run at L_crit_dynamic), runs (dynamic runs spent), bracket (the
    final [holds, lifts] lengths)."""

    theta_deg: float
    L_crit_static: float | None
    static_status: str
    L_crit_dynamic: float | None
    dynamic_status: str
    outrigger: str | None
    min_force_margin: float | None
    runs: int = 0
    bracket: tuple[float, float] | None = None
    notes: list[str] = field(default_factory=list)
    #: A slew: the least static limit over the angles the slew passes (m; None: none in range
    #: at any of them, or no slew).
    L_crit_static_path: float | None = None

    @property
    def loss_pct(self) -> float | None:
        """Margin lost to dynamics: 100 (1 - L_crit_dynamic / L_crit_static) (%)."""
        if self.L_crit_static is None or self.L_crit_dynamic is None:
            return None
        return 100.0 * (1.0 - self.L_crit_dynamic / self.L_crit_static)

    def to_json(self) -> dict[str, Any]:
        return {
            "theta_deg": self.theta_deg,
            "L_crit_static": self.L_crit_static,
            "L_crit_dynamic": self.L_crit_dynamic,
            "outrigger": self.outrigger,
            "min_force_margin": self.min_force_margin,
            "static_status": self.static_status,
            "dynamic_status": self.dynamic_status,
            "loss_pct": self.loss_pct,
            "bracket": None if self.bracket is None else list(self.bracket),
            "runs": self.runs,
            "notes": self.notes,
            "L_crit_static_path": self.L_crit_static_path,
        }


@dataclass
class Envelope:
    """The envelope of a maneuver: rows per angle, the pose, the range, the work done."""

    rows: list[EnvelopeRow]
    maneuver: Maneuver
    alpha_deg: float
    payload: float
    length_range: tuple[float, float]
    tol: float
    runs: int
    steps: int
    wall_s: float

    def to_json(self) -> dict[str, Any]:
        return {
            "per_theta": [r.to_json() for r in self.rows],
            "maneuver": self.maneuver.to_json(),
            "alpha_deg": self.alpha_deg,
            "payload": self.payload,
            "length_range": list(self.length_range),
            "tol_m": self.tol,
            "dynamic_runs": self.runs,
            "bisection_steps": self.steps,
            "definitions": {
                "L_crit_static": "longest length with every outrigger loaded in the static "
                "equilibrium (liftoff.critical_load, m; null: see static_status)",
                "L_crit_dynamic": "longest length (within tol_m) at which no outrigger force FO "
                "reaches 0 during and after the maneuver (m; null: see dynamic_status)",
                "min_force_margin": "least FO (N) over the run at L_crit_dynamic",
                "loss_pct": "100 (1 - L_crit_dynamic / L_crit_static)",
                "L_crit_static_path": "a slew: the least static limit over the angles it "
                "passes (every 1 deg; m)",
            },
        }

    def table(self) -> str:
        lines = [
            f"{'theta':>7} {'L_crit static':>14} {'dynamic':>14} {'lost':>7} {'outrigger':>9} "
            f"{'min FO':>9}"
        ]

        def f(x: float | None, fmt: str, none: str) -> str:
            return none if x is None else format(x, fmt)

        short = {NO_LIMIT: "none in range", BELOW_RANGE: "< length_min"}
        for r in self.rows:
            static = f(r.L_crit_static, ".3f", short.get(r.static_status, r.static_status))
            dyn = f(r.L_crit_dynamic, ".3f", short.get(r.dynamic_status, r.dynamic_status))
            loss = f(r.loss_pct, ".1f", "-")
            fmin = f(r.min_force_margin, ".1f", "-")
            lines.append(
                f"{r.theta_deg:7.1f} {static:>14} {dyn:>14} {loss:>6}% {r.outrigger or '-':>9} "
                f"{fmin:>8} N"
            )
        return "\n".join(lines)


def _static_row(
    vehicle: sim.Vehicle,
    theta_deg: float,
    alpha: float,
    payload: float,
    p: np.ndarray,
    ext: sim.ExtensionsArg = None,
) -> EnvelopeRow:
    c = critical_load(vehicle, math.radians(theta_deg), alpha, payload, p=p, ext=ext)
    if c.status == "failed":
        raise SimulationError(f"theta {theta_deg:g} deg: the static lift-off search failed: "
                              f"{c.message}")  # fmt: skip
    status = {"liftoff": LIMIT, "no_liftoff": NO_LIMIT}.get(c.status, BELOW_RANGE)
    return EnvelopeRow(
        theta_deg=float(theta_deg),
        L_crit_static=float(c.L_crit) if status == LIMIT else None,
        static_status=status,
        L_crit_dynamic=None,
        dynamic_status=BELOW_RANGE if status == BELOW_RANGE else LIMIT,
        outrigger=c.outrigger,
        min_force_margin=None,
    )


class _Search:
    """Bisection of one angle's dynamic limit over [lo (holds), hi (lifts)], two lengths per
    step: secant steps on the least force of the holding runs (one length either side of the
    predicted zero by tol/2, so that a good prediction closes the bracket at once), else the
    thirds of the bracket."""

    def __init__(self, row: EnvelopeRow, lo: float, hi: float, hi_known: bool, tol: float):
        self.row = row
        self.lo, self.hi = lo, hi
        self.lo_run: ManeuverRun | None = None  # lo = length_min is assumed to hold until run
        self.hi_run: ManeuverRun | None = None
        self.hi_known = hi_known  # the static limit lifts at t = 0: no run needed
        self.tol = tol
        self.holding: list[ManeuverRun] = []
        self.done = False

    def proposals(self) -> list[float]:
        if not self.hi_known:
            return [self.hi]  # the range's end: does the maneuver lift there at all?
        if self.hi - self.lo <= self.tol:
            if self.lo_run is None:
                return [self.lo]  # confirm the lower end (length_min) holds
            self.done = True
            return []
        a, b = self.lo, self.hi
        guess = None
        if len(self.holding) >= 2:
            r1, r2 = sorted(self.holding, key=lambda r: r.length)[-2:]
            if r2.min_force < r1.min_force:
                guess = r2.length + r2.min_force * (r2.length - r1.length) / (
                    r1.min_force - r2.min_force
                )
        if guess is not None and a + self.tol / 2 < guess < b - self.tol / 2:
            pts = [guess - self.tol / 2, guess + self.tol / 2]
        else:
            pts = [a + (b - a) / 3, a + 2 * (b - a) / 3]
        return [x for x in pts if a < x < b]

    def take(self, runs: list[ManeuverRun]) -> None:
        for r in sorted(runs, key=lambda r: r.length):
            if r.length >= self.hi and not self.hi_known:
                self.hi_known = True
                if not r.lifts:  # holds at length_max: no limit in range
                    self.lo, self.lo_run = r.length, r
                    self.done = True
                    return
                self.hi_run = r
                continue
            if r.lifts:
                if r.length <= self.lo + 1e-12:  # the lower end (length_min) lifts
                    self.lo_run = r
                    self.done = True
                    return
                if r.length < self.hi:
                    self.hi, self.hi_run = r.length, r
            else:
                self.holding.append(r)
                if r.length >= self.lo:
                    self.lo, self.lo_run = r.length, r
        if self.lo_run is not None and self.lo_run.lifts:
            self.done = True  # lifts at length_min

    def finish(self, length_min: float, length_max: float) -> None:
        row = self.row
        lo = self.lo_run
        if lo is None or lo.lifts:
            row.dynamic_status = BELOW_RANGE
            row.outrigger = lo.outrigger if lo is not None else row.outrigger
            return
        if lo.length >= length_max - 1e-12 and not lo.lifts:
            row.dynamic_status = NO_LIMIT
            row.min_force_margin = lo.min_force
            row.outrigger = lo.outrigger
            return
        row.dynamic_status = LIMIT
        row.L_crit_dynamic = lo.length
        row.min_force_margin = lo.min_force
        row.outrigger = self.hi_run.outrigger if self.hi_run is not None else lo.outrigger
        row.bracket = (lo.length, self.hi)


def dynamic_envelope(
    vehicle: sim.Vehicle,
    theta_deg: Sequence[float],
    maneuver: Maneuver,
    *,
    alpha_deg: float = 45.0,
    payload: float = 0.0,
    p: sim.Stiffness = None,
    ext: sim.ExtensionsArg = None,
    tol: float = ENVELOPE_TOL,
    workers: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> Envelope:
    """Static and dynamic limit per swing angle (deg) under the maneuver from rest at alpha_deg.

    The static limit is the lift-off of the static path (`liftoff.critical_load`); it bounds the
    dynamic one from above for every maneuver, because each run starts in the static
    equilibrium of its length, which at the static limit already has an outrigger unloaded.
    Between length_min and it, the dynamic limit is bracketed by runs (`run_maneuver`) that hold
    or lift; each step runs the next lengths of every angle together on `workers` threads (the
    core releases the GIL). An angle whose static path never lifts is first run at length_max:
    if that holds too, both limits are "no limit in range"."""
    started = time.perf_counter()
    lad = vehicle.ladder
    l_min, l_max = float(lad["length_min"]), float(lad["length_max"])
    alpha = math.radians(alpha_deg)
    sim.check_poses(vehicle, [[0.0, alpha, l_min, payload]], where="envelope")
    _check_alpha_path(vehicle, maneuver, alpha)
    if not tol > 0:
        raise ValueError(f"tol must be > 0 m, got {tol}")
    pv = sim.p_vector(vehicle, p)
    rows = [_static_row(vehicle, th, alpha, payload, pv, ext) for th in theta_deg]
    if maneuver.slews:
        _static_along_the_slew(vehicle, maneuver, rows, alpha, payload, pv, ext)
    searches: list[_Search] = []
    for row in rows:
        if row.static_status == BELOW_RANGE:
            continue
        hi = l_max if row.L_crit_static is None else row.L_crit_static
        s = _Search(row, l_min, hi, row.L_crit_static is not None, tol)
        searches.append(s)
    runs = steps = 0
    n_workers = workers or min(32, max(1, _cpu_count()))
    pool = ThreadPoolExecutor(max_workers=n_workers)
    try:
        while steps < _MAX_STEPS:
            jobs = [(s, x) for s in searches if not s.done for x in s.proposals()]
            if not jobs:
                break
            steps += 1
            futures = [
                pool.submit(
                    run_maneuver,
                    vehicle,
                    maneuver,
                    math.radians(s.row.theta_deg),
                    alpha,
                    x,
                    payload,
                    pv,
                    ext,
                )
                for s, x in jobs
            ]
            results: dict[int, list[ManeuverRun]] = {}
            for (s, _), fut in zip(jobs, futures, strict=True):
                results.setdefault(id(s), []).append(fut.result())
                if progress is not None:
                    progress(1)
            runs += len(jobs)
            for s in searches:
                if id(s) in results:
                    s.take(results[id(s)])
                    s.row.runs += len(results[id(s)])
    finally:
        # Ctrl-C (or a failed run): drop the queued runs, wait only for the running ones
        pool.shutdown(wait=True, cancel_futures=True)
    for s in searches:
        s.finish(l_min, l_max)
        if s.row.L_crit_static is not None and s.row.L_crit_dynamic is not None:
            if s.row.L_crit_dynamic > s.row.L_crit_static + 1e-9:  # cannot happen: see above
                s.row.notes.append("dynamic limit above the static one")
    return Envelope(
        rows,
        maneuver,
        float(alpha_deg),
        float(payload),
        (l_min, l_max),
        float(tol),
        runs,
        steps,
        time.perf_counter() - started,
    )


#: Spacing (deg) of the static limits along a slew's path.
PATH_STEP_DEG = 1.0


def _static_along_the_slew(
    vehicle: sim.Vehicle,
    maneuver: Maneuver,
    rows: list[EnvelopeRow],
    alpha: float,
    payload: float,
    p: np.ndarray,
    ext: sim.ExtensionsArg,
) -> None:
    """Each row's least static limit over the angles the slew passes (every PATH_STEP_DEG):
    where it falls along the path the dynamic limit holds it too (the slew ends at rest there)."""
    assert maneuver.slew_t is not None and maneuver.slew_rate is not None
    assert maneuver.slew_accel is not None
    l_min = float(vehicle.ladder["length_min"])
    t_end = maneuver.settle_time(float(vehicle.ladder["elevation_time_constant"]), 0.0)
    h = maneuver_history(
        vehicle, LadderPose(0.0, l_min, payload), alpha, np.linspace(0.0, t_end, 401),
        slew=(maneuver.slew_t, maneuver.slew_rate, maneuver.slew_accel), with_modes=False,
    )  # fmt: skip
    lo, hi = math.degrees(float(h.theta.min())), math.degrees(float(h.theta.max()))
    offsets = np.linspace(lo, hi, max(2, math.ceil((hi - lo) / PATH_STEP_DEG) + 1))
    for row in rows:
        limits = [row.L_crit_static] if row.L_crit_static is not None else []
        for d in offsets:
            c = critical_load(vehicle, math.radians(row.theta_deg + d), alpha, payload, p=p,
                              ext=ext)  # fmt: skip
            if c.status == "liftoff":
                limits.append(float(c.L_crit))
        row.L_crit_static_path = min(limits) if limits else None


def _cpu_count() -> int:
    import os

    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def envelope_figure(env: Envelope) -> Figure:
    """Polar outreach diagram (crane-chart style): static and dynamic critical length over the
    swing angle (0 deg = over the cab, clockwise seen from above; angles without a limit in
    range drawn at length_max), and beside it the margin lost to dynamics in percent."""
    from ..plots.figure import closes_circle, new_figure

    lo, hi = env.length_range
    rows = sorted(env.rows, key=lambda r: r.theta_deg)
    deg = np.array([r.theta_deg for r in rows])
    th = np.radians(deg)

    def val(x: float | None, status: str) -> float:
        if x is not None:
            return x
        return hi if status == NO_LIMIT else lo

    stat = np.array([val(r.L_crit_static, r.static_status) for r in rows])
    dyn = np.array([val(r.L_crit_dynamic, r.dynamic_status) for r in rows])
    loss = np.array([np.nan if r.loss_pct is None else r.loss_pct for r in rows])
    closed = closes_circle(deg)

    def ring(a: np.ndarray) -> np.ndarray:
        return np.r_[a, a[:1]] if closed else a

    fig = new_figure((11.0, 5.8))
    fig.subplots_adjust(left=0.05, right=0.97, bottom=0.14, top=0.82, wspace=0.3)
    ax = cast("PolarAxes", fig.add_subplot(1, 2, 1, projection="polar"))
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    ax.plot(ring(th), ring(stat), "o-", color="k", ms=3, lw=1.2, label="static limit")
    ax.plot(ring(th), ring(dyn), "o-", color="C3", ms=3, lw=1.2, label=env.maneuver.name)
    ax.fill_between(ring(th), ring(dyn), ring(stat), color="C3", alpha=0.2,
                    label="lost to dynamics")  # fmt: skip
    ax.set_rlim(lo, hi * 1.02)
    ax.set_title(
        "Outreach limit: critical ladder length (m)\n(0 deg = over the cab, clockwise seen from "
        f"above)\nalpha {env.alpha_deg:g} deg, payload {env.payload:g} kg",
        fontsize="medium",
        pad=14,
    )
    ax.legend(loc="lower left", bbox_to_anchor=(-0.1, -0.16), fontsize="small")
    bx = fig.add_subplot(1, 2, 2)
    bx.plot(deg, loss, "o-", color="C3", ms=3)
    bx.set_xlabel("swing angle theta (deg)")
    bx.set_ylabel("margin lost to dynamics: 100 (1 - L_dyn / L_static) (%)")
    bx.set_ylim(bottom=0.0)
    bx.grid(True, alpha=0.3)
    bx.set_title(f"maneuver: {env.maneuver.name}", fontsize="medium")
    return fig


def plot_envelope(env: Envelope, path: str | Path) -> Path:
    """Write `envelope_figure` as PNG to path."""
    from ..plots.figure import save_png

    return save_png(envelope_figure(env), Path(path), dpi=110)
