"""Logger faults (INTERFACE.md: sensor_stuck, sensor_sign, channel_swap, clock_offset): what the
logger wrote differs from what the sensors read. They act on the model's view of the readings,
not on the plant (no re-simulation), and are screened and tested before the physics."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .candidates import Candidate, Column, Context, Location
from .data import CHANNELS, N_CH, RecordingData, channel_groups
from .model import Effects, Plant

if TYPE_CHECKING:
    from .refit import Component, ScreenRow, Trial
    from .residuals import NoiseTest

__all__ = [
    "ChannelSwap",
    "ClockOffset",
    "SensorSign",
    "SensorStuck",
    "is_logger",
    "logger_library",
    "removes_structure",
    "screen_logger",
]

#: a frozen channel: at least this many identical readings to the end of the recording
MIN_STUCK_RUN = 5
#: a channel can flip sign when its readings' mean or spread exceeds this many noise sigmas
SIGN_MIN_SIGMAS = 5.0
#: the clock offsets tried before the refit (s, both signs)
_DELAY_GRID = (0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.75, 1.0, 1.5, 2.0)
DELAY_MAX = 3.0
_UNITS = {"force": range(0, 8), "inclination": range(8, 16)}


def is_logger(candidate: Candidate) -> bool:
    return candidate.family == "logger"


# ---------------------------------------------------------------------------------------------
# The transforms of the logged table (Effects.logger): view (n, 17), jacobian (k, 17, n)


@dataclass(frozen=True)
class _Stuck:
    channel: int
    row: int  # first row of the frozen run
    value: float
    recording: str

    def view(self, v: np.ndarray, data: RecordingData) -> np.ndarray:
        if data.name != self.recording:
            return v
        v = v.copy()
        v[self.row :, self.channel] = self.value
        return v

    def jacobian(self, dv: np.ndarray, data: RecordingData) -> np.ndarray:
        if data.name != self.recording:
            return dv
        dv = dv.copy()
        dv[:, self.channel, self.row :] = 0.0
        return dv


@dataclass(frozen=True)
class _Sign:
    channel: int

    def view(self, v: np.ndarray, data: RecordingData) -> np.ndarray:
        v = v.copy()
        v[:, self.channel] *= -1.0
        return v

    def jacobian(self, dv: np.ndarray, data: RecordingData) -> np.ndarray:
        dv = dv.copy()
        dv[:, self.channel] *= -1.0
        return dv


@dataclass(frozen=True)
class _Swap:
    a: int
    b: int

    def view(self, v: np.ndarray, data: RecordingData) -> np.ndarray:
        v = v.copy()
        v[:, [self.a, self.b]] = v[:, [self.b, self.a]]
        return v

    def jacobian(self, dv: np.ndarray, data: RecordingData) -> np.ndarray:
        dv = dv.copy()
        dv[:, [self.a, self.b]] = dv[:, [self.b, self.a]]
        return dv


def _shift_weights(t: np.ndarray, delay: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows i and weights w with x(t - delay) = (1 - w) x[i] + w x[i + 1] (linear between
    rows; held at the ends)."""
    n = len(t)
    tq = t - delay
    i = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, max(n - 2, 0))
    h = np.where(n > 1, t[np.minimum(i + 1, n - 1)] - t[i], 1.0)
    w = np.clip((tq - t[i]) / np.where(h > 0, h, 1.0), 0.0, 1.0)
    return i, w


def shift_rows(x: np.ndarray, t: np.ndarray, delay: float, axis: int = 0) -> np.ndarray:
    """x (rows along axis) as logged delay s late: the value at t - delay."""
    if len(t) < 2 or delay == 0.0:
        return x
    i, w = _shift_weights(t, delay)
    x0 = np.take(x, i, axis=axis)
    x1 = np.take(x, i + 1, axis=axis)
    shape = [1] * x.ndim
    shape[axis] = len(t)
    w = w.reshape(shape)
    shifted: np.ndarray = (1.0 - w) * x0 + w * x1
    return shifted


@dataclass(frozen=True)
class _Clock:
    channels: tuple[int, ...]
    delay: float

    def view(self, v: np.ndarray, data: RecordingData) -> np.ndarray:
        v = v.copy()
        c = list(self.channels)
        v[:, c] = shift_rows(v[:, c], data.t, self.delay, axis=0)
        return v

    def jacobian(self, dv: np.ndarray, data: RecordingData) -> np.ndarray:
        dv = dv.copy()
        c = list(self.channels)
        dv[:, c] = shift_rows(dv[:, c], data.t, self.delay, axis=2)
        return dv


def _without(eff: Effects, kind: type) -> Effects:
    e = eff.copy()
    e.logger = tuple(f for f in eff.logger if not isinstance(f, kind))
    return e


# ---------------------------------------------------------------------------------------------
# Candidates


class _Logger(Candidate):
    family = "logger"


def _frozen_runs(data: RecordingData) -> list[tuple[int, int, int, int]]:
    """(channel, first row, latest row, row of the reading before) of each channel whose last
    readings (MIN_STUCK_RUN or more) are identical: the start of the run of identical readings
    that ends the recording, and the latest row at which the freeze can have begun (the run's
    first readings can repeat the one before by chance, as the channel's quantised readings do
    before the run: the latest start leaves a chance of 5 % to such repeats)."""
    out = []
    for c in data.channels_with_data:
        rows = np.flatnonzero(data.mask[:, c])
        if len(rows) < 2 * MIN_STUCK_RUN:
            continue
        vals = data.meas[rows, c]
        same = vals == vals[-1]
        k = len(vals)
        while k > 0 and same[k - 1]:
            k -= 1
        if len(vals) - k >= MIN_STUCK_RUN and k > 0:
            # the run begins after the last reading that differs; the held reading is that of
            # the run's first row (the logger kept writing it)
            repeats = float(np.mean(vals[1:k] == vals[: k - 1])) if k > 1 else 0.0
            extra = math.ceil(math.log(0.05) / math.log(repeats)) if 0 < repeats < 1 else 0
            latest = rows[min(k + extra, len(vals) - MIN_STUCK_RUN)]
            out.append((c, int(rows[k]), int(latest), int(rows[k - 1])))
    return out


class SensorStuck(_Logger):
    effect = "sensor_stuck"
    names = ("from_t",)
    description = "the channel holds its last reading from time from_t (s) on"

    # location: (channel, from_t, recording, first row, latest from_t, time of the reading
    # before); theta = [held value]. from_t is part of the location (found from the readings:
    # the start of the run of identical readings), counted as a fitted parameter in the
    # screening's BIC

    def locations(self, ctx: Context) -> list[Location]:
        out: list[Location] = []
        for d in ctx.datas:
            for c, row, latest, prev in _frozen_runs(d):
                t = d.t
                out.append(
                    (CHANNELS[c], float(t[row]), d.name, row, float(t[latest]), float(t[prev]))
                )
        return out

    def neutral(self, loc: Location) -> np.ndarray:
        return np.array([np.nan])

    def held(self, loc: Location, ctx: Context) -> np.ndarray:
        name, row = loc[2], loc[3]
        d = next(d for d in ctx.datas if d.name == name)
        return np.array([float(d.meas[row, CHANNELS.index(loc[0])])])

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.logger = eff.logger + (_Stuck(CHANNELS.index(loc[0]), loc[3], float(theta[0]), loc[2]),)

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        c, name, row = CHANNELS.index(loc[0]), loc[2], loc[3]

        def fn(data: RecordingData, y: np.ndarray, e: Effects) -> np.ndarray:
            out = np.zeros((len(y), N_CH))
            if data.name == name:
                out[row:, c] = 1.0
            return out

        return [Column("sensor", fn=fn, after_logger=True)]

    def to_params(self, loc: Location, theta: np.ndarray) -> dict[str, float]:
        return {"from_t": float(loc[1])}

    def ci95(self, loc: Location, theta: np.ndarray, sd: np.ndarray) -> dict[str, list[float]]:
        # the freeze began after the reading before the run, and at the run's first reading or
        # a few later (chance repeats)
        return {"from_t": [float(loc[5]), float(loc[4])]}

    def extra(self, loc: Location, theta: np.ndarray) -> dict[str, Any]:
        return {"held_reading": float(theta[0])}

    def location_json(self, loc: Location) -> Any:
        return loc[0]

    def label(self, loc: Location) -> str:
        return f"{self.effect}@{loc[0]}"


class SensorSign(_Logger):
    effect = "sensor_sign"
    names = ()
    description = "the channel reads the negative of the true value (wiring)"

    def locations(self, ctx: Context) -> list[Location]:
        out = []
        for c in ctx.channels_with_data:
            if c >= 16:
                continue
            for d in ctx.datas:
                x = d.meas[d.mask[:, c], c]
                if len(x) and max(abs(float(np.mean(x))), float(np.std(x))) > (
                    SIGN_MIN_SIGMAS * d.sigma[c]
                ):
                    out.append(CHANNELS[c])
                    break
        return out

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.logger = eff.logger + (_Sign(CHANNELS.index(loc)),)

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        return []


class ChannelSwap(_Logger):
    effect = "channel_swap"
    names = ()
    description = "the logger wrote each of the two channels into the other's column"

    def locations(self, ctx: Context) -> list[Location]:
        have = set(ctx.channels_with_data)
        out: list[Location] = []
        for idx in _UNITS.values():
            chans = [c for c in idx if c in have]
            for i, a in enumerate(chans):
                for b in chans[i + 1 :]:
                    out.append((CHANNELS[a], CHANNELS[b]))
        return out

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.logger = eff.logger + (_Swap(CHANNELS.index(loc[0]), CHANNELS.index(loc[1])),)

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        return []

    def label(self, loc: Location) -> str:
        return f"{self.effect}@{loc[0]},{loc[1]}"


class ClockOffset(_Logger):
    effect = "clock_offset"
    names = ("delay",)
    description = "those channels are logged delay (s) late against the pose columns"

    def locations(self, ctx: Context) -> list[Location]:
        have = {CHANNELS[i] for i in ctx.channels_with_data}
        out: list[Location] = []
        for chans in channel_groups().values():
            chans = tuple(c for c in chans if c in have)
            if len(chans) > 1 and chans not in out:
                out.append(chans)
        return out

    def neutral(self, loc: Location) -> np.ndarray:
        return np.array([np.nan])

    def bounds(self, loc: Location, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        return np.array([-DELAY_MAX]), np.array([DELAY_MAX])

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.logger = eff.logger + (_Clock(tuple(CHANNELS.index(c) for c in loc), float(theta[0])),)

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        cols = [CHANNELS.index(c) for c in loc]
        delay = float(theta[0])

        def fn(data: RecordingData, y: np.ndarray, e: Effects) -> np.ndarray:
            from .model import sensor_view

            base = sensor_view(y, _without(e, _Clock), data)[:, cols]
            step = float(np.median(np.diff(data.t))) if len(data.t) > 1 else 0.1
            h = 0.5 * step
            out = np.zeros((len(y), N_CH))
            out[:, cols] = (
                shift_rows(base, data.t, delay + h) - shift_rows(base, data.t, delay - h)
            ) / (2 * h)
            return out

        return [Column("sensor", fn=fn, after_logger=True)]

    def max_step(self, loc: Location, theta: np.ndarray) -> np.ndarray:
        return np.array([0.1])

    def label(self, loc: Location) -> str:
        groups = {v: k for k, v in channel_groups().items()}
        return f"{self.effect}@{groups.get(loc, ','.join(loc))}"


def logger_library() -> list[Candidate]:
    return [SensorStuck(), SensorSign(), ChannelSwap(), ClockOffset()]


# ---------------------------------------------------------------------------------------------
# Screening and acceptance


def _fault_channels(comp: Component) -> set[str]:
    loc = comp.location
    if comp.candidate.effect in ("sensor_stuck",):
        return {loc[0]}
    if isinstance(loc, tuple):
        return set(loc)
    return {loc}


def screen_logger(
    current: Trial,
    ctx: Context,
    plants: list[Plant],
    p_start: np.ndarray,
    free: list[str],
    comps: list[Component],
    delta_min: float,
) -> list[ScreenRow]:
    """Score each logger fault on top of the current fit without re-simulating: the fault's
    view of the same plant outputs (cached), and one Gauss-Newton step with the stiffnesses,
    nuisances and the fault's own parameter free. Returns ScreenRows of those that promise to
    lower BIC by delta_min, best first."""
    from .refit import ExtendedModel, ScreenRow

    p_cur, _ = current.model.unpack(current.fit.z)
    dl = current.model.delays(current.fit.z)
    thetas = current.model.thetas(current.fit.z)
    n = current.model.n_cells
    log_n = math.log(max(n, 2))
    rows: list[ScreenRow] = []
    for comp in comps:
        model = ExtendedModel(ctx, plants, p_start, free, current.components + [comp])
        cand = comp.candidate
        starts: list[np.ndarray]
        k_extra = 0
        if cand.effect == "sensor_stuck":
            assert isinstance(cand, SensorStuck)  # the one candidate of that effect
            starts = [cand.held(comp.location, ctx)]
            k_extra = 1  # from_t
        elif cand.effect == "clock_offset":
            best = None
            for d in _DELAY_GRID:
                for s in (d, -d):
                    z = model.z0(thetas + [np.array([s])], p_cur, dl)
                    try:
                        r = model.residual(z)
                    except (RuntimeError, ValueError):
                        continue
                    c = float(r @ r)
                    if best is None or c < best[0]:
                        best = (c, s)
            if best is None:
                continue
            starts = [np.array([best[1]])]
        else:
            starts = [np.zeros(0)]
        for th in starts:
            z0 = model.z0(thetas + [th], p_cur, dl)
            try:
                r, jac = model.jacobian(z0)
            except (RuntimeError, ValueError):
                continue
            if not np.all(np.isfinite(r)):
                continue
            # one Gauss-Newton step from the small Gram matrix of the scaled columns (the tall
            # least-squares solve of every fault was a third of the screening's time)
            gram = jac.T @ jac
            b = jac.T @ r
            sc = np.sqrt(np.maximum(np.diag(gram), 1e-300))
            gs = gram / np.outer(sc, sc)
            step = np.linalg.lstsq(gs, -b / sc, rcond=1e-10)[0]
            rr = float(r @ r)
            reach = min(rr + 2.0 * float(step @ (b / sc)) + float(step @ gs @ step), rr)
            reach = max(reach, 0.0)
            gain = current.fit.cost - reach - (comp.n + k_extra) * log_n
            if gain > delta_min:
                th_lin = th + (step / sc)[model.k0 + sum(model.sizes[:-1]) :][: comp.n]
                lo, hi = cand.bounds(comp.location, ctx)
                th_lin = np.clip(th_lin, lo, hi) if comp.n else th_lin
                rows.append(ScreenRow(comp, current.fit.cost - reach, th_lin, gain))
    rows.sort(key=lambda row: -row.delta_bic)
    return rows


def removes_structure(comp: Component, noise_after: NoiseTest) -> bool:
    """A logger fault is accepted only when the channels it acts on are left with noise (the
    fault explains their structure whole, not a share of it)."""
    if noise_after.consistent:
        return True
    structured = {k.split(":")[-1] for k in noise_after.structured}
    return not (_fault_channels(comp) & structured)


#: a logger fault takes precedence over a better physics trial that does not reach the noise when
#: it brings at least this share of that trial's drop in BIC and wins the look-ahead
PRECEDENCE_SHARE = 0.5


def _two_step_bic(trial: Trial, pairs: list[Component]) -> float:
    """BIC the trial would reach with one more physical effect (the linearised screening)."""
    from .refit import screen

    active = {c.label for c in trial.components}
    rows = screen(trial.model, trial.fit, [c for c in pairs if c.label not in active])
    best = max((r.delta_bic for r in rows if np.isfinite(r.delta_bic)), default=0.0)
    return trial.bic - max(best, 0.0)


def prefer_logger(
    trials: list[tuple[ScreenRow, Trial]],
    current_bic: float,
    datas: list[RecordingData],
    delta_min: float,
    pairs: list[Component],
) -> tuple[ScreenRow, Trial]:
    """The round's choice among the refitted trials (sorted by BIC, best first): logger faults
    are tested before physics. When the best trial is physics that leaves structure, a logger
    fault that lowers BIC by delta_min and by a real share of the best's drop is taken first if,
    with one more physical effect each (linearised), it ends lower: a sign flip or a swap beside
    a physical effect otherwise loses to a mimic (a drift) that absorbs part of the physics."""
    from .residuals import noise_test

    best_row, best = trials[0]
    if is_logger(best_row.component.candidate):
        return trials[0]
    nt_best = noise_test(best.model.residual_maps(best.fit.z), datas, best.model.nz)
    if nt_best.consistent:
        return trials[0]
    gain_best = current_bic - best.bic
    ahead_best = None
    for row, tr in trials[1:]:
        if not is_logger(row.component.candidate):
            continue
        gain = current_bic - tr.bic
        if gain < delta_min or gain < PRECEDENCE_SHARE * gain_best:
            continue
        if ahead_best is None:
            ahead_best = _two_step_bic(best, pairs)
        if _two_step_bic(tr, pairs) < ahead_best - delta_min:
            return row, tr
    return trials[0]
