"""The effect library: every candidate is a model extension (physics evaluated by the simulator,
or a sensor effect in the sensor chain) with its parameters and its possible locations.

A candidate never fits the residual directly: `apply` puts its parameters into the extended
model (`Effects`), which the simulator and the sensor chain then evaluate; `columns` says how
the readings change with each parameter (exact static sensitivities dy/de where the core has
them, otherwise a finite difference through the simulator, or the sensor chain's analytic
derivative).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..model import sim
from ..names import CORNERS
from .data import CHANNELS, N_CH, RecordingData, channel_groups
from .model import Effects, ext_layout, joint_layout, lag_filter, lagged, sensor_input

if TYPE_CHECKING:
    from .refit import Trial

__all__ = [
    "CATALOGUE",
    "Candidate",
    "Column",
    "Context",
    "Location",
    "library",
]

_Z95 = 1.959963984540054


@dataclass
class Column:
    """How the readings change with one parameter.

    kind "e": along de (NE,) in the core's extension vector (exact dy/de on the static path);
    "fd": a finite difference through the simulator, perturb(p, eff, h) -> (p', eff');
    "sensor": the sensor chain's own derivative, fn(data, y_plant, eff) -> (n, 17).
    """

    kind: str
    de: np.ndarray | None = None
    joints: bool = False  # de reaches into the joint array (friction, play): dy_dj needed
    perturb: Callable[[np.ndarray, Effects, float], tuple[np.ndarray, Effects]] | None = None
    h: float = 0.0
    fn: Callable[[RecordingData, np.ndarray, Effects], np.ndarray] | None = None
    central: bool = False
    #: fn's column is already what the logger wrote (a logger fault's own parameter): the
    #: logger faults' transforms are not applied to it again
    after_logger: bool = False
    #: kind "e" only: e changes along de by shape(s) at s seconds from the recording's first row
    #: (a time profile, Effects.ext_time)
    shape: Callable[[np.ndarray], np.ndarray] | None = None


@dataclass
class Context:
    """What candidates need to know of the problem: the vehicle, the recordings, the layout of
    the core's extension vector, typical magnitudes of the nominal solution."""

    vehicle: sim.Vehicle
    datas: list[RecordingData]
    layout: dict[str, slice]
    ne: int
    contacts: np.ndarray
    jlayout: dict[str, slice] = field(default_factory=dict)
    nj: int = 0
    joint_torque: float = 2.0e4  # typical joint torque kL |dbeta| (N m), for FD steps
    dbeta: float = 1.0e-3  # typical |dbeta| (rad)

    @classmethod
    def build(cls, vehicle: sim.Vehicle, datas: list[RecordingData]) -> Context:
        layout = ext_layout()
        ne = max(s.stop for s in layout.values())
        jlayout = joint_layout()
        nj = max((s.stop for s in jlayout.values()), default=0)
        ctx = cls(
            vehicle=vehicle,
            datas=datas,
            layout=layout,
            ne=ne,
            contacts=np.asarray(vehicle.contact_points(), dtype=np.float64),
            jlayout=jlayout,
            nj=nj,
        )
        ctx.dbeta, ctx.dz_tyre = _deflections(vehicle, datas)
        return ctx

    dz_tyre: float = 5.0e-3  # largest tyre deflection |dz_W| of the test (m)

    def has(self, ext_field: str) -> bool:
        return ext_field in self.layout or ext_field in self.jlayout

    def dj(self, joint_field: str, index: int) -> np.ndarray:
        """A direction in [e, joint array] (length ne + nj) along one joint entry."""
        out = np.zeros(self.ne + self.nj)
        out[self.ne + self.jlayout[joint_field].start + index] = 1.0
        return out

    def de(self, ext_field: str, index: int | list[int], values: Any = 1.0) -> np.ndarray:
        out = np.zeros(self.ne)
        sl = self.layout[ext_field]
        idx = np.atleast_1d(np.asarray(index, dtype=int))
        out[sl.start + idx] = values
        return out

    @property
    def channels_with_data(self) -> list[int]:
        have = set()
        for d in self.datas:
            have |= set(d.channels_with_data)
        return sorted(have)

    @property
    def quasi_static(self) -> bool:
        return all(d.quasi_static for d in self.datas)


def _deflections(vehicle: sim.Vehicle, datas: list[RecordingData]) -> tuple[float, float]:
    """The largest joint deflection |dbeta| of the nominal model along the tests' poses, and the
    largest tyre deflection |dz_W| the tyre readings show ((reading - preload) / kW): the
    scales on which a cubic stiffening term is physically bounded."""
    dbeta, dz = 1.0e-3, 5.0e-3
    try:
        poses = np.vstack([d.poses[:: max(1, len(d.poses) // 200)] for d in datas])
        q = np.asarray(sim.simulate_static(vehicle, poses, vehicle.nominal_p).q)
        dbeta = max(float(np.max(np.abs(q[:, :4]))), 1.0e-5)
    except (RuntimeError, ValueError):
        pass
    if vehicle.path is None:  # no vehicle file: no preloads to read
        return dbeta, dz
    try:
        import tomllib

        with open(vehicle.path, "rb") as fh:
            wheels = tomllib.load(fh)["wheel"]
        p = vehicle.nominal_p
        k_w = [float(p[8] if w.get("axle") == "rear" else p[9]) for w in wheels]
        pre = [float(w["preload"]) for w in wheels]
        best = 0.0
        for d in datas:
            for j in range(4):
                col = d.meas[:, 4 + j][d.mask[:, 4 + j]]
                if len(col):
                    best = max(best, float(np.max(np.abs(col - pre[j]))) / k_w[j])
        if best > 0:
            dz = max(best, 1.0e-4)
    except (OSError, KeyError, TypeError, ValueError, IndexError):
        pass
    return dbeta, dz


Location = Any  # str, tuple of channel names, or None


class Candidate:
    """One effect family of INTERFACE.md's catalogue.

    names: its parameters (catalogue names, SI); theta is the internal vector (same units
    unless `to_params` says otherwise, e.g. ln of a stiffness factor)."""

    effect: str = ""
    family: str = ""
    names: tuple[str, ...] = ()
    description: str = ""

    def applicable(self, ctx: Context) -> bool:
        return True

    @property
    def n_theta(self) -> int:
        """Length of the internal vector theta (the catalogue parameters, plus any nuisance
        amplitudes)."""
        return len(self.names)

    def locations(self, ctx: Context) -> list[Location]:
        return [None]

    def neutral(self, loc: Location) -> np.ndarray:
        return np.zeros(len(self.names))

    def bounds(self, loc: Location, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        n = len(self.names)
        return np.full(n, -np.inf), np.full(n, np.inf)

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        raise NotImplementedError

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        raise NotImplementedError

    def to_params(self, loc: Location, theta: np.ndarray) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.names, theta, strict=True)}

    def ci95(self, loc: Location, theta: np.ndarray, sd: np.ndarray) -> dict[str, list[float]]:
        lo = self.to_params(loc, theta - _Z95 * sd)
        hi = self.to_params(loc, theta + _Z95 * sd)
        return {n: sorted([lo[n], hi[n]]) for n in self.names}

    def extra(self, loc: Location, theta: np.ndarray) -> dict[str, Any]:
        """Nuisance parameters of theta beyond the catalogue's, for the evidence."""
        return {}

    def max_step(self, loc: Location, theta: np.ndarray) -> np.ndarray:
        """Largest change of each theta entry in one refit iteration (a trust region where the
        cost is far from quadratic, e.g. in a frequency); inf = unlimited."""
        return np.full(self.n_theta, np.inf)

    def location_json(self, loc: Location) -> Any:
        if isinstance(loc, tuple):
            return list(loc)
        return loc

    def label(self, loc: Location) -> str:
        if loc is None:
            return self.effect
        if isinstance(loc, tuple):
            groups = {v: k for k, v in channel_groups().items()}
            name = groups.get(loc, ",".join(loc))
            return f"{self.effect}@{name}"
        return f"{self.effect}@{loc}"


# ---------------------------------------------------------------------------------------------
# Sensor effects


def _channel_locations(ctx: Context) -> list[str]:
    return [CHANNELS[i] for i in ctx.channels_with_data]


class SensorOffset(Candidate):
    effect = "sensor_offset"
    family = "sensor"
    names = ("value",)
    description = "the channel reads a constant more (zero error or mounting misalignment)"

    def locations(self, ctx: Context) -> list[Location]:
        return _channel_locations(ctx)

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.offset[CHANNELS.index(loc)] += theta[0]

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        c = CHANNELS.index(loc)

        def fn(data: RecordingData, y: np.ndarray, e: Effects) -> np.ndarray:
            out = np.zeros((len(y), N_CH))
            out[:, c] = 1.0
            return out

        return [Column("sensor", fn=fn)]


class SensorGain(Candidate):
    effect = "sensor_gain"
    family = "sensor"
    names = ("value",)
    description = "the channel reads a multiple of the true value (calibration error)"

    def locations(self, ctx: Context) -> list[Location]:
        return _channel_locations(ctx)

    def bounds(self, loc: Location, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        return np.array([-0.5]), np.array([1.0])

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.gain[CHANNELS.index(loc)] *= 1.0 + theta[0]

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        c = CHANNELS.index(loc)

        def fn(data: RecordingData, y: np.ndarray, e: Effects) -> np.ndarray:
            x = lagged(sensor_input(y, data, e), data, e.tau)
            out = np.zeros((len(y), N_CH))
            out[:, c] = x[:, c] * e.gain[c] / (1.0 + theta[0])
            return out

        return [Column("sensor", fn=fn)]

    def to_params(self, loc: Location, theta: np.ndarray) -> dict[str, float]:
        return {"value": 1.0 + float(theta[0])}


class SensorDrift(Candidate):
    effect = "sensor_drift"
    family = "sensor"
    names = ("rate",)
    description = "the channel's zero drifts linearly in time"

    def locations(self, ctx: Context) -> list[Location]:
        return _channel_locations(ctx)

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.drift[CHANNELS.index(loc)] += theta[0]

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        c = CHANNELS.index(loc)

        def fn(data: RecordingData, y: np.ndarray, e: Effects) -> np.ndarray:
            out = np.zeros((len(y), N_CH))
            out[:, c] = data.t - data.t[0]
            return out

        return [Column("sensor", fn=fn)]


class SensorLag(Candidate):
    effect = "sensor_lag"
    family = "sensor"
    names = ("tau",)
    description = "the channels read the signal through a first-order lag (averaging, filter)"

    def locations(self, ctx: Context) -> list[Location]:
        have = set(_channel_locations(ctx))
        out: list[Location] = []
        for chans in channel_groups().values():
            chans = tuple(c for c in chans if c in have)
            if len(chans) > 1 and chans not in out:
                out.append(chans)
        out += [(c,) for c in CHANNELS if c in have]
        return out

    def bounds(self, loc: Location, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        return np.array([0.0]), np.array([60.0])

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        for c in loc:
            eff.tau[CHANNELS.index(c)] = max(float(theta[0]), 0.0)

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        cols = [CHANNELS.index(c) for c in loc]
        tau = max(float(theta[0]), 0.0)

        def fn(data: RecordingData, y: np.ndarray, e: Effects) -> np.ndarray:
            x = sensor_input(y, data, e)[:, cols]
            step = float(np.median(np.diff(data.t))) if len(data.t) > 1 else 0.1
            h = max(0.05 * tau, 0.25 * step)
            if tau > h:
                d = (lag_filter(x, data.t, tau + h) - lag_filter(x, data.t, tau - h)) / (2 * h)
            else:
                d = (lag_filter(x, data.t, tau + h) - lag_filter(x, data.t, tau)) / h
            out = np.zeros((len(y), N_CH))
            out[:, cols] = d * e.gain[cols][None, :]
            return out

        return [Column("sensor", fn=fn)]

    def to_params(self, loc: Location, theta: np.ndarray) -> dict[str, float]:
        return {"tau": max(float(theta[0]), 0.0)}

    def ci95(self, loc: Location, theta: np.ndarray, sd: np.ndarray) -> dict[str, list[float]]:
        t = float(theta[0])
        return {"tau": [max(t - _Z95 * sd[0], 0.0), t + _Z95 * sd[0]]}


# ---------------------------------------------------------------------------------------------
# Ground and set-up


class SetupOffset(Candidate):
    effect = "setup_offset"
    family = "ground"
    names = ("value",)
    description = "the plate was set lower (pressed harder, + ) or higher than the others"

    def locations(self, ctx: Context) -> list[Location]:
        return list(CORNERS)

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.ext["ground_outrigger"][CORNERS.index(loc)] += theta[0]

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        return [Column("e", de=ctx.de("ground_outrigger", CORNERS.index(loc)))]


class SetupSettling(Candidate):
    effect = "setup_settling"
    family = "ground"
    names = ("rate",)
    description = "the plate sinks (+) or rises steadily during the test: dz_O shifted by -rate t"

    def applicable(self, ctx: Context) -> bool:
        # the static path carries the change from row to row; dynamic runs hold e fixed
        return ctx.quasi_static

    def locations(self, ctx: Context) -> list[Location]:
        return list(CORNERS)

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        m = CORNERS.index(loc)
        eff.ext_time += (("ground_outrigger", m, "linear", float(theta[0]), 0.0),)

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        de = ctx.de("ground_outrigger", CORNERS.index(loc))
        return [Column("e", de=de, shape=lambda s: s)]


def _duration(ctx: Context) -> float:
    return max(float(d.t[-1] - d.t[0]) for d in ctx.datas)


class _TimedSetup(Candidate):
    """A plate's set-up that changes during the test with a two-parameter time profile; the
    location is (outrigger, start of the profile's second parameter), several starts per
    outrigger scored in the one linearised pass, reported as the outrigger alone."""

    kind = ""
    names: tuple[str, ...] = ("value", "")

    def applicable(self, ctx: Context) -> bool:
        return ctx.quasi_static

    def starts(self, ctx: Context) -> list[float]:
        raise NotImplementedError

    def locations(self, ctx: Context) -> list[Location]:
        return [(c, b) for c in CORNERS for b in self.starts(ctx)]

    def neutral(self, loc: Location) -> np.ndarray:
        return np.array([0.0, loc[1]])

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        m = CORNERS.index(loc[0])
        eff.ext_time += (("ground_outrigger", m, self.kind, float(theta[0]), float(theta[1])),)

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        from .model import profile_derivatives

        de = ctx.de("ground_outrigger", CORNERS.index(loc[0]))
        a, b = float(theta[0]), float(theta[1])

        def shape(i: int) -> Callable[[np.ndarray], np.ndarray]:
            return lambda s: profile_derivatives(self.kind, s, a, b)[i]

        return [Column("e", de=de, shape=shape(i)) for i in range(2)]

    def location_json(self, loc: Location) -> Any:
        return loc[0]

    def label(self, loc: Location) -> str:
        return f"{self.effect}@{loc[0]}"

    def simpler(
        self, loc: Location, theta: np.ndarray
    ) -> list[tuple[Candidate, Location, np.ndarray]]:
        """The nested one-parameter effects this profile reduces to at its limits: a constant
        set-up offset (a creep far faster, a slip at the very start) and a steady settling (a
        creep far slower than the test)."""
        out: list[tuple[Candidate, Location, np.ndarray]] = [
            (SetupOffset(), loc[0], np.array([theta[0]]))
        ]
        if self.kind == "exp":
            out.append((SetupSettling(), loc[0], np.array([theta[0] / max(theta[1], 1e-9)])))
        return out


class SetupCreep(_TimedSetup):
    effect = "setup_creep"
    family = "ground"
    kind = "exp"
    names = ("value", "tau")
    description = (
        "the plate settles towards value (m, + = pressed harder) with time constant tau (s): "
        "dz_O shifted by -value (1 - exp(-t / tau))"
    )

    def starts(self, ctx: Context) -> list[float]:
        return [_duration(ctx) / 20.0, _duration(ctx) / 5.0]

    def bounds(self, loc: Location, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        return np.array([-np.inf, 0.5]), np.array([np.inf, 10.0 * _duration(ctx)])

    def max_step(self, loc: Location, theta: np.ndarray) -> np.ndarray:
        return np.array([np.inf, 0.5 * abs(theta[1]) + 1.0])


class SetupSlip(_TimedSetup):
    effect = "setup_slip"
    family = "ground"
    kind = "step"
    names = ("value", "time")
    description = "the plate slips by value (m, + = lower) at one time (s from the first row)"

    def starts(self, ctx: Context) -> list[float]:
        return [0.0]  # one location per outrigger: the time comes from `start`

    def neutral(self, loc: Location) -> np.ndarray:
        return np.array([np.nan, np.nan])  # no useful linearisation: `start` finds the time

    def start(self, loc: Location, ctx: Context, current: Trial) -> list[np.ndarray]:
        """The step's time and size from the current residual: the readings' sensitivity to
        that plate's set-up, switched on from time ts, fitted for every ts at once by cumulative
        sums over the rows (the best one-column least-squares fit, linearised)."""
        from .refit import column_block

        p, eff = current.model.unpack(current.fit.z)
        col = Column("e", de=ctx.de("ground_outrigger", CORNERS.index(loc[0])))
        best = None
        for pl in current.model.plants:
            d = pl.data
            try:
                res, jac = column_block(pl, p, eff, [col])
            except (RuntimeError, ValueError):
                continue
            n = len(d.t)
            rows = np.asarray(d.cells) % n
            c = -jac[:, 0]
            a = np.cumsum(np.bincount(rows, res * c, minlength=n)[::-1])[::-1]
            b = np.cumsum(np.bincount(rows, c * c, minlength=n)[::-1])[::-1]
            gain = np.where(b > 0, a * a / np.maximum(b, 1e-300), 0.0)
            # a step at the first row is a set-up offset: a slip must fit better than one, at
            # a time inside the test (not in its first or last 5 %)
            offset = float(gain[0])
            s = d.t - d.t[0]
            inside = (s > 0.05 * s[-1]) & (s < 0.95 * s[-1])
            gain = np.where(inside, gain, 0.0)
            k = int(np.argmax(gain))
            if gain[k] > offset and (best is None or gain[k] > best[0]):
                best = (gain[k], a[k] / b[k], 0.5 * float(d.t[k - 1] + d.t[k]) - float(d.t[0]))
        return [] if best is None else [np.array([best[1], best[2]])]

    def bounds(self, loc: Location, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        return np.array([-np.inf, 0.0]), np.array([np.inf, _duration(ctx)])

    def max_step(self, loc: Location, theta: np.ndarray) -> np.ndarray:
        return np.array([np.inf, 0.2])


class GroundStep(Candidate):
    effect = "ground_step"
    family = "ground"
    names = ("value",)
    description = "the ground under that tyre is higher than under the others"

    def locations(self, ctx: Context) -> list[Location]:
        return list(CORNERS)

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.ext["ground_wheel"][CORNERS.index(loc)] += theta[0]

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        return [Column("e", de=ctx.de("ground_wheel", CORNERS.index(loc)))]


class GroundSlope(Candidate):
    effect = "ground_slope"
    family = "ground"
    names = ("slope_x", "slope_y")
    description = "the vehicle stands on a sloping plane"

    def _heights(self, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        return ctx.contacts[:, 0], ctx.contacts[:, 1]

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        x, y = self._heights(ctx)
        h = theta[0] * x + theta[1] * y
        eff.ext["ground_outrigger"][:] += h[:4]
        eff.ext["ground_wheel"][:] += h[4:8]

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        x, y = self._heights(ctx)
        cols = []
        for coord in (x, y):
            de = ctx.de("ground_outrigger", [0, 1, 2, 3], coord[:4])
            de += ctx.de("ground_wheel", [0, 1, 2, 3], coord[4:8])
            cols.append(Column("e", de=de))
        return cols


class SoftGround(Candidate):
    effect = "soft_ground"
    family = "ground"
    names = ("stiffness_factor",)
    description = "the ground under that plate is softer (factor on kG)"

    def locations(self, ctx: Context) -> list[Location]:
        return list(CORNERS)

    def bounds(self, loc: Location, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        return np.array([math.log(1e-3)]), np.array([math.log(10.0)])

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.ext["kG_factor"][CORNERS.index(loc)] *= math.exp(theta[0])

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        m = CORNERS.index(loc)
        return [Column("e", de=ctx.de("kG_factor", m, eff.ext["kG_factor"][m]))]

    def to_params(self, loc: Location, theta: np.ndarray) -> dict[str, float]:
        return {"stiffness_factor": math.exp(float(theta[0]))}


# ---------------------------------------------------------------------------------------------
# Structure


class HingeStiffness(Candidate):
    effect = "hinge_stiffness"
    family = "structure"
    names = ("factor",)
    description = "that outrigger's hinge spring is factor x kL (the other three keep kL)"

    def applicable(self, ctx: Context) -> bool:
        return ctx.has("hinge_factor")

    def locations(self, ctx: Context) -> list[Location]:
        return list(CORNERS)

    def bounds(self, loc: Location, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        return np.array([math.log(0.05)]), np.array([math.log(20.0)])

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.ext["hinge_factor"][CORNERS.index(loc)] *= math.exp(theta[0])

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        m = CORNERS.index(loc)
        return [Column("e", de=ctx.de("hinge_factor", m, eff.ext["hinge_factor"][m]))]

    def to_params(self, loc: Location, theta: np.ndarray) -> dict[str, float]:
        return {"factor": math.exp(float(theta[0]))}


class TyreStiffness(Candidate):
    effect = "tyre_stiffness"
    family = "structure"
    names = ("factor",)
    description = "that tyre's spring is factor x its axle's kWR or kWF (FW0 unchanged)"

    def applicable(self, ctx: Context) -> bool:
        return ctx.has("tyre_factor")

    def locations(self, ctx: Context) -> list[Location]:
        return list(CORNERS)

    def bounds(self, loc: Location, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        return np.array([math.log(0.05)]), np.array([math.log(20.0)])

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.ext["tyre_factor"][CORNERS.index(loc)] *= math.exp(theta[0])

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        j = CORNERS.index(loc)
        return [Column("e", de=ctx.de("tyre_factor", j, eff.ext["tyre_factor"][j]))]

    def to_params(self, loc: Location, theta: np.ndarray) -> dict[str, float]:
        return {"factor": math.exp(float(theta[0]))}


class _DampingFactor(Candidate):
    """A factor on one of the model's dampings at one location, or at all of them (the vehicle
    file's value is off). Dampings act only in motion: dynamic tests only. The dynamic run has
    no exact sensitivities: the column is a finite difference of the log factor."""

    family = "dynamics"
    names = ("factor",)
    field = ""

    def applicable(self, ctx: Context) -> bool:
        return ctx.has(self.field) and not ctx.quasi_static

    def locations(self, ctx: Context) -> list[Location]:
        return list(CORNERS) + ["all"]

    def _idx(self, loc: Location) -> list[int]:
        return [0, 1, 2, 3] if loc == "all" else [CORNERS.index(loc)]

    def bounds(self, loc: Location, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        return np.array([math.log(0.05)]), np.array([math.log(20.0)])

    def max_step(self, loc: Location, theta: np.ndarray) -> np.ndarray:
        return np.array([0.7])  # a factor of two per step: the decay is nonlinear in it

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.ext[self.field][self._idx(loc)] *= math.exp(theta[0])

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        idx = self._idx(loc)

        def perturb(p: np.ndarray, e: Effects, d: float) -> tuple[np.ndarray, Effects]:
            e.ext[self.field][idx] *= math.exp(d)
            return p, e

        return [Column("fd", perturb=perturb, h=0.05, central=True)]

    def to_params(self, loc: Location, theta: np.ndarray) -> dict[str, float]:
        return {"factor": math.exp(float(theta[0]))}


class HingeDamping(_DampingFactor):
    effect = "hinge_damping"
    field = "hinge_damping_factor"
    description = "that outrigger's hinge damping is factor x dL (all: dL itself is off)"


class GroundDamping(_DampingFactor):
    effect = "ground_damping"
    field = "ground_damping_factor"
    description = "the ground under that plate damps factor x dG (all: dG itself is off)"


class TyreDamping(_DampingFactor):
    effect = "tyre_damping"
    field = "tyre_damping_factor"
    description = "that tyre damps factor x its axle's dWR or dWF (all: every tyre)"


class JointStiffening(Candidate):
    effect = "joint_stiffening"
    family = "structure"
    names = ("k3",)
    description = "the outrigger joint stiffens (or softens) with deflection: -k3 dbeta^3"

    def locations(self, ctx: Context) -> list[Location]:
        return list(CORNERS) + ["all"]

    def _idx(self, loc: Location) -> list[int]:
        return [0, 1, 2, 3] if loc == "all" else [CORNERS.index(loc)]

    def bounds(self, loc: Location, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        # the joint keeps a positive tangent stiffness at the test's largest deflection
        # (softening), and the cubic stays below 1e4 x the linear torque there (stiffening):
        # guards against absurd linearised steps (a softening of -3e17 stalls the integrator)
        k_l = float(ctx.vehicle.nominal_p[0]) / ctx.dbeta**2
        return np.array([-0.3 * k_l]), np.array([1.0e4 * k_l])

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.ext["joint_k3"][self._idx(loc)] += theta[0]

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        return [Column("e", de=ctx.de("joint_k3", self._idx(loc)))]


class TyreProgressive(Candidate):
    effect = "tyre_progressive"
    family = "structure"
    names = ("k3",)
    description = "the tyre stiffens with compression: extra force k3 dz^3"

    _AXLES = {"rear": [0, 1], "front": [2, 3]}

    def locations(self, ctx: Context) -> list[Location]:
        return list(CORNERS) + ["rear", "front"]

    def _idx(self, loc: Location) -> list[int]:
        return self._AXLES.get(loc, [CORNERS.index(loc)] if loc in CORNERS else [])

    def bounds(self, loc: Location, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        # as for the joints: positive tangent stiffness, cubic below 1e4 x the linear force
        k_w = float(min(ctx.vehicle.nominal_p[8], ctx.vehicle.nominal_p[9])) / ctx.dz_tyre**2
        return np.array([-0.3 * k_w]), np.array([1.0e4 * k_w])

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.ext["tyre_k3"][self._idx(loc)] += theta[0]

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        return [Column("e", de=ctx.de("tyre_k3", self._idx(loc)))]


class JointFriction(Candidate):
    effect = "joint_friction"
    family = "structure"
    names = ("friction_torque",)
    description = "Coulomb friction in the outrigger joint (hysteresis between turn directions)"

    def applicable(self, ctx: Context) -> bool:
        # static paths carry the slip history, dynamic runs the stick-slip events
        return ctx.has("friction_torque")

    def locations(self, ctx: Context) -> list[Location]:
        return list(CORNERS)

    def bounds(self, loc: Location, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        return np.array([0.0]), np.array([np.inf])

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.ext["friction_torque"][CORNERS.index(loc)] += max(float(theta[0]), 0.0)

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        m = CORNERS.index(loc)
        if "friction_torque" in ctx.jlayout and theta[0] > 0 and ctx.quasi_static:
            # exact, through the slip history; at zero friction the core's one-sided
            # derivative can vanish, so the screening takes a step through the simulator
            return [Column("e", de=ctx.dj("friction_torque", m), joints=True)]
        h = max(0.05 * float(theta[0]), 0.02 * ctx.joint_torque)

        def perturb(p: np.ndarray, e: Effects, d: float) -> tuple[np.ndarray, Effects]:
            e.ext["friction_torque"][m] = max(e.ext["friction_torque"][m] + d, 0.0)
            return p, e

        return [Column("fd", perturb=perturb, h=h)]

    def to_params(self, loc: Location, theta: np.ndarray) -> dict[str, float]:
        return {"friction_torque": max(float(theta[0]), 0.0)}


class JointPlay(Candidate):
    effect = "joint_play"
    family = "structure"
    names = ("play",)
    description = "the joint's spring acts only beyond a play |dbeta| > play"

    def applicable(self, ctx: Context) -> bool:
        return ctx.has("play")

    def locations(self, ctx: Context) -> list[Location]:
        return list(CORNERS)

    def bounds(self, loc: Location, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        return np.array([0.0]), np.array([0.05])

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.ext["play"][CORNERS.index(loc)] += max(float(theta[0]), 0.0)

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        m = CORNERS.index(loc)
        if "play" in ctx.jlayout and theta[0] > 0 and ctx.quasi_static:
            return [Column("e", de=ctx.dj("play", m), joints=True)]
        h = max(0.05 * float(theta[0]), 0.02 * ctx.dbeta)

        def perturb(p: np.ndarray, e: Effects, d: float) -> tuple[np.ndarray, Effects]:
            e.ext["play"][m] = max(e.ext["play"][m] + d, 0.0)
            return p, e

        return [Column("fd", perturb=perturb, h=h)]

    def to_params(self, loc: Location, theta: np.ndarray) -> dict[str, float]:
        return {"play": max(float(theta[0]), 0.0)}


# ---------------------------------------------------------------------------------------------
# Load


class PayloadError(Candidate):
    effect = "payload_error"
    family = "load"
    names = ("value",)
    description = "the cage carried more (or less) than the log says"

    def bounds(self, loc: Location, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        low = -min(float(np.min(d.poses[:, 3])) for d in ctx.datas)
        return np.array([low]), np.array([3000.0])

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.payload += float(theta[0])

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        def perturb(p: np.ndarray, e: Effects, d: float) -> tuple[np.ndarray, Effects]:
            e.payload += d
            return p, e

        return [Column("fd", perturb=perturb, h=1.0, central=True)]


# ---------------------------------------------------------------------------------------------
# Dynamics


class LadderMode(Candidate):
    effect = "ladder_mode"
    family = "dynamics"
    names = ("freq_hz", "damping_ratio")
    description = "the load carries the ladder set's first bending mode (MODEL.md sec. 7)"

    def applicable(self, ctx: Context) -> bool:
        return not ctx.quasi_static

    def neutral(self, loc: Location) -> np.ndarray:
        return np.array([np.nan, np.nan])

    def bounds(self, loc: Location, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        return np.array([0.05, 0.001]), np.array([10.0, 0.5])

    def start(self, loc: Location, ctx: Context, current: Trial) -> list[np.ndarray]:
        """Starting values: the vehicle file's mode at the test's length, and the strongest
        peak of the current residual's spectrum."""
        lad = ctx.vehicle.ladder
        length = float(np.median(ctx.datas[0].poses[:, 2]))
        f_file = float(lad["mode_freq_ref"]) * (float(lad["mode_length_ref"]) / length) ** float(
            lad["mode_freq_exponent"]
        )
        z_file = float(lad["mode_damping_ratio"])
        out = [np.array([f_file, z_file])]
        f_peak = residual_peak_hz(current.model.residual_maps(current.fit.z), ctx.datas)
        if f_peak is not None and abs(f_peak - f_file) > 0.05 * f_file:
            out.append(np.array([f_peak, 0.03]))
        return out

    def max_step(self, loc: Location, theta: np.ndarray) -> np.ndarray:
        # an oscillation's fit has a basin a fraction of a line width wide in frequency
        return np.array([0.03 * abs(theta[0]) + 1e-3, 0.5 * abs(theta[1]) + 0.005])

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.ladder_mode = (float(theta[0]), float(theta[1]))

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        def pf(p: np.ndarray, e: Effects, d: float) -> tuple[np.ndarray, Effects]:
            assert e.ladder_mode is not None  # apply() set it
            f, z = e.ladder_mode
            e.ladder_mode = (f + d, z)
            return p, e

        def pz(p: np.ndarray, e: Effects, d: float) -> tuple[np.ndarray, Effects]:
            assert e.ladder_mode is not None
            f, z = e.ladder_mode
            e.ladder_mode = (f, z + d)
            return p, e

        return [
            Column("fd", perturb=pf, h=max(1e-3 * theta[0], 1e-4)),
            Column("fd", perturb=pz, h=max(0.02 * theta[1], 2e-4)),
        ]


class UnmodelledMode(Candidate):
    effect = "unmodelled_mode"
    family = "dynamics"
    names = ("freq_hz", "damping_ratio")
    description = (
        "an oscillation the model does not contain: an oscillator excited by the elevation "
        "acceleration that loads the swing bearing (its load direction aFz, aMx, aMy fitted)"
    )

    @property
    def n_theta(self) -> int:
        return 5

    def applicable(self, ctx: Context) -> bool:
        return not ctx.quasi_static

    def neutral(self, loc: Location) -> np.ndarray:
        return np.full(5, np.nan)

    def bounds(self, loc: Location, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        return (
            np.array([0.1, 0.001, -np.inf, -np.inf, -np.inf]),
            np.array([20.0, 0.3, np.inf, np.inf, np.inf]),
        )

    def start(self, loc: Location, ctx: Context, current: Trial) -> list[np.ndarray]:
        f_peak = residual_peak_hz(current.model.residual_maps(current.fit.z), ctx.datas)
        if f_peak is None:
            return []
        return [np.array([f_peak, 0.03, 0.0, 0.0, 0.0])]

    def max_step(self, loc: Location, theta: np.ndarray) -> np.ndarray:
        return np.array(
            [0.03 * abs(theta[0]) + 1e-3, 0.5 * abs(theta[1]) + 0.005, np.inf, np.inf, np.inf]
        )

    def apply(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> None:
        eff.mode = tuple(float(v) for v in theta[:5])

    def columns(self, eff: Effects, loc: Location, theta: np.ndarray, ctx: Context) -> list[Column]:
        def make(i: int, h: float) -> Column:
            def perturb(p: np.ndarray, e: Effects, d: float) -> tuple[np.ndarray, Effects]:
                assert e.mode is not None  # apply() set it
                m = list(e.mode)
                m[i] += d
                e.mode = tuple(m)
                return p, e

            return Column("fd", perturb=perturb, h=h)

        scale = max(float(np.max(np.abs(theta[2:5]))), 1e3)
        return [
            make(0, max(1e-3 * theta[0], 1e-4)),
            make(1, max(0.02 * theta[1], 2e-4)),
            make(2, 1e-2 * scale),
            make(3, 1e-2 * scale),
            make(4, 1e-2 * scale),
        ]

    def to_params(self, loc: Location, theta: np.ndarray) -> dict[str, float]:
        return {"freq_hz": float(theta[0]), "damping_ratio": float(theta[1])}

    def ci95(self, loc: Location, theta: np.ndarray, sd: np.ndarray) -> dict[str, list[float]]:
        return {
            n: [float(theta[i] - _Z95 * sd[i]), float(theta[i] + _Z95 * sd[i])]
            for i, n in enumerate(self.names)
        }

    def extra(self, loc: Location, theta: np.ndarray) -> dict[str, Any]:
        return {
            "load_amplitude": {
                "Fz_N_per_rad_s2": float(theta[2]),
                "Mx_Nm_per_rad_s2": float(theta[3]),
                "My_Nm_per_rad_s2": float(theta[4]),
            }
        }


def residual_peak_hz(r_maps: list[np.ndarray], datas: list[RecordingData]) -> float | None:
    """Frequency (Hz) of the largest peak of the summed periodograms of the densely sampled
    channels of the residual (noise units), or None."""
    best: tuple[float, float] | None = None
    for r, d in zip(r_maps, datas, strict=True):
        if d.quasi_static:
            continue
        total: np.ndarray | None = None
        freqs: np.ndarray | None = None
        for i in d.channels_with_data:
            have = d.mask[:, i]
            if have.sum() < 64 or not np.all(have):
                continue
            x = r[:, i] - np.nanmean(r[:, i])
            spec = np.abs(np.fft.rfft(x)) ** 2
            total = spec if total is None else total + spec
            freqs = np.fft.rfftfreq(len(x), float(np.median(np.diff(d.t))))
        if total is None or freqs is None:
            continue
        # an oscillation shows several cycles in the record: slower content is drift or offset
        f_min = max(3.0 / max(float(d.t[-1] - d.t[0]), 1e-9), 0.1)
        total = np.where(freqs >= f_min, total, 0.0)
        k = int(np.argmax(total))
        if best is None or total[k] > best[1]:
            best = (float(freqs[k]), float(total[k]))
    return best[0] if best else None


def library() -> list[Candidate]:
    """Every candidate of the catalogue that is implemented here (the modes are in
    modes.py and join through `CATALOGUE`); the logger faults of logger_faults.py first."""
    from .logger_faults import logger_library

    return logger_library() + [
        SensorOffset(),
        SensorGain(),
        SensorDrift(),
        SensorLag(),
        SetupOffset(),
        SetupSettling(),
        SetupCreep(),
        SetupSlip(),
        GroundStep(),
        GroundSlope(),
        SoftGround(),
        JointFriction(),
        JointPlay(),
        JointStiffening(),
        TyreProgressive(),
        HingeStiffness(),
        TyreStiffness(),
        # HingeDamping, GroundDamping, TyreDamping are not searched: on generated impulse tests
        # they are barely observable, and where a plate lifts and lands the ground damping
        # took up a small model difference (a random case named ground_damping x1.9 on a
        # clean ladder-mode test). Listed in DAMPING_CANDIDATES for a caller who asks.
        PayloadError(),
        LadderMode(),
        UnmodelledMode(),
    ]


#: The per-location damping factors as candidates, outside the default search (see library).
DAMPING_CANDIDATES = (HingeDamping, GroundDamping, TyreDamping)

#: effect name -> candidate class (INTERFACE.md's table)
CATALOGUE: dict[str, type[Candidate]] = {c.effect: type(c) for c in library()}
