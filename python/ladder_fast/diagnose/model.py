"""The extended model the diagnosis fits: stiffness + model extensions + sensor chain, with
Jacobians (exact static sensitivities where the core has them, finite differences elsewhere)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.signal import lfilter

from ..model import sim
from ..names import EXT_LAYOUT, JOINT_LAYOUT
from .data import N_CH, STRAIN, RecordingData

__all__ = [
    "Effects",
    "Plant",
    "ext_layout",
    "lag_filter",
    "sensor_jacobian",
    "sensor_view",
]

_N_OUT = 4
_N_SCALE = 8


def ext_layout() -> dict[str, slice]:
    """Fields of sim.Extensions in the core's extension vector e (dy_de's columns)."""
    return dict(EXT_LAYOUT)


def joint_layout() -> dict[str, slice]:
    """Fields of sim.Extensions in the core's joint array (dy_dj's columns)."""
    return dict(JOINT_LAYOUT)


def _ext_defaults() -> dict[str, np.ndarray]:
    base = sim.Extensions()
    return {
        f.name: np.atleast_1d(np.asarray(getattr(base, f.name), dtype=np.float64)).copy()
        for f in dataclasses.fields(sim.Extensions)
    }


_SCALAR_FIELDS = {
    f.name: np.ndim(getattr(sim.Extensions(), f.name)) == 0
    for f in dataclasses.fields(sim.Extensions)
}

#: fields of sim.Extensions that make the static path depend on its history (hysteresis)
PATH_DEPENDENT_FIELDS = ("friction_torque", "play")


@dataclass
class Effects:
    """Everything beyond the stiffness p that the extended model carries (neutral by default).

    ext: the core's model extensions by sim.Extensions field (ground heights, kG factors,
    cubic k3, and friction / play when the core has them); payload: kg added to the logged
    payload; offset, gain, drift (per second from the recording's first row), tau (first-order
    lag, s): the sensor chain per channel (CHANNELS order); ladder_mode: (freq_hz, zeta) of a
    ladder-mode load, or None; mode: (freq_hz, zeta, amplitudes (17, 2)) of an unmodelled
    oscillation, or None.
    """

    ext: dict[str, np.ndarray] = field(default_factory=_ext_defaults)
    payload: float = 0.0
    offset: np.ndarray = field(default_factory=lambda: np.zeros(N_CH))
    gain: np.ndarray = field(default_factory=lambda: np.ones(N_CH))
    drift: np.ndarray = field(default_factory=lambda: np.zeros(N_CH))
    tau: np.ndarray = field(default_factory=lambda: np.zeros(N_CH))
    ladder_mode: tuple[float, float] | None = None
    #: an unmodelled oscillation: (freq_hz, zeta, aFz, aMx, aMy) of dynamics.ladder_load
    mode: tuple[Any, ...] | None = None
    #: per recording (by name): how long before its logger tick a scale took its sample (s);
    #: a nuisance of the sensor model (the sampling phase differs between recordings)
    delay: dict[str, float] = field(default_factory=dict)
    #: logger faults (logger_faults.py): transforms of the logged table after the sensor chain,
    #: each with view(v, data) and jacobian(dv, data); immutable, applied in order
    logger: tuple[Any, ...] = ()
    #: extensions that change during a test, each (field, index, kind, a, b) with the time s
    #: from the recording's first row: added to that sim.Extensions entry as
    #: `profile_value(kind, s, a, b)` (a plate that settles, creeps or slips: ground_outrigger)
    ext_time: tuple[Any, ...] = ()

    def copy(self) -> Effects:
        return Effects(
            ext={k: v.copy() for k, v in self.ext.items()},
            payload=self.payload,
            offset=self.offset.copy(),
            gain=self.gain.copy(),
            drift=self.drift.copy(),
            tau=self.tau.copy(),
            ladder_mode=self.ladder_mode,
            mode=self.mode,
            delay=dict(self.delay),
            logger=self.logger,
            ext_time=self.ext_time,
        )

    def extensions(self) -> sim.Extensions:
        kw: dict[str, Any] = {}  # a float or an array, by field
        for k, v in self.ext.items():
            kw[k] = float(v[0]) if _SCALAR_FIELDS.get(k) else v.copy()
        return sim.Extensions(**kw)

    def joint_vector(self) -> np.ndarray:
        ext = self.extensions()
        return ext.joint_vector() if hasattr(ext, "joint_vector") else np.zeros(0)

    def e_vector(self) -> np.ndarray:
        return self.extensions().vector()

    @property
    def time_varying(self) -> bool:
        """Some extension changes during the test (the static path then needs every row)."""
        return any(a != 0.0 for _, _, _, a, _ in self.ext_time)

    def e_rows(self, t: np.ndarray) -> np.ndarray | None:
        """(n, NE) e at each row of times t (from t[0]), or None when nothing changes."""
        if not self.time_varying:
            return None
        rows = np.repeat(self.e_vector()[None, :], len(t), axis=0)
        layout = ext_layout()
        s = t - t[0]
        for name, index, kind, a, b in self.ext_time:
            rows[:, layout[name].start + index] += profile_value(kind, s, a, b)
        return rows

    @property
    def path_dependent(self) -> bool:
        return any(k in self.ext and np.any(self.ext[k] != 0.0) for k in PATH_DEPENDENT_FIELDS)

    def plant_key(self) -> bytes:
        lm = self.ladder_mode or (0.0, 0.0)
        um = self.mode or (0.0,) * 5
        timed = repr(self.ext_time).encode() if self.time_varying else b""
        return (
            self.e_vector().tobytes()
            + timed
            + self.joint_vector().tobytes()
            + np.array([self.payload, *lm, *um]).tobytes()
        )


#: time profiles of an extension that changes during a test (s: seconds from the first row)
PROFILES = ("linear", "exp", "step")


def step_width(b: float) -> float:
    """Width (s) of the smooth step at time b: sharp against the logger's 0.1 s (the time is
    found by a scan, `SetupSlip.start`, and only refined by the refit)."""
    return 0.02


def profile_value(kind: str, s: np.ndarray, a: float, b: float) -> np.ndarray:
    """The change of an extension at times s: linear a s (a per second); exp a (1 - e^-s/b)
    (settles to a with time constant b); step a / (1 + e^-(s - b)/w) (a at time b)."""
    # np.asarray: numpy's stubs type the products as Any (the array itself, not a copy)
    if kind == "linear":
        return np.asarray(a * s)
    if kind == "exp":
        return np.asarray(a * -np.expm1(-s / b))
    if kind == "step":
        return np.asarray(a * _sigmoid((s - b) / step_width(b)))
    raise ValueError(f"unknown time profile {kind!r} (one of {', '.join(PROFILES)})")


def profile_derivatives(kind: str, s: np.ndarray, a: float, b: float) -> list[np.ndarray]:
    """d profile_value / d a and, for two-parameter kinds, d / d b."""
    if kind == "linear":
        return [s]
    if kind == "exp":
        e = np.exp(-s / b)
        return [1.0 - e, -a * s / b**2 * e]
    if kind == "step":
        w = step_width(b)
        g = _sigmoid((s - b) / w)
        return [g, -a * g * (1.0 - g) / w]
    raise ValueError(f"unknown time profile {kind!r}")


def _sigmoid(x: np.ndarray) -> np.ndarray:
    s: np.ndarray = 0.5 * (1.0 + np.tanh(0.5 * x))
    return s


# ---------------------------------------------------------------------------------------------
# Sensor chain: lag, gain, offset, drift (what the channel reads of the plant output)


def lag_filter(x: np.ndarray, t: np.ndarray, tau: float, axis: int = 0) -> np.ndarray:
    """First-order lag tau (s) of signals x (n, ...) along the rows at times t, exact for a
    signal linear between rows, starting at rest on the first value (a sensor settled before
    the test), along `axis`. tau <= 0 returns x."""
    if tau <= 0:
        return x
    x = np.asarray(x, dtype=np.float64)
    if axis != 0:
        return np.moveaxis(lag_filter(np.moveaxis(x, axis, 0), t, tau), 0, axis)
    h = np.diff(t)
    flat = x.reshape(len(x), -1)
    if len(t) > 1 and np.allclose(h, h[0], rtol=1e-6, atol=1e-9):
        hh = float(h[0])
        a = np.exp(-hh / tau)
        b0 = 1.0 - tau / hh * (1.0 - a)
        b1 = tau / hh * (1.0 - a) - a
        # initial state for y[-1] = x[-1] = x[0]: z = b1 x0 + a y0 (direct form II transposed)
        zi = (b1 * flat[0] + a * flat[0])[None, :]
        out, _ = lfilter([b0, b1], [1.0, -a], flat, axis=0, zi=zi)
        lag: np.ndarray = out.reshape(x.shape)
        return lag
    out = np.empty_like(flat)
    out[0] = flat[0]
    for k in range(1, len(t)):
        hk = t[k] - t[k - 1]
        a = np.exp(-hk / tau)
        b0 = 1.0 - tau / hk * (1.0 - a)
        b1 = tau / hk * (1.0 - a) - a
        out[k] = a * out[k - 1] + b0 * flat[k] + b1 * flat[k - 1]
    return out.reshape(x.shape)


def backward_rate(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """d x / d t between each row and the one before (the first row takes the next step's)."""
    out = np.empty_like(x)
    if len(t) < 2:
        out[:] = 0.0
        return out
    h = np.diff(t).reshape((-1,) + (1,) * (x.ndim - 1))
    out[1:] = (x[1:] - x[:-1]) / h
    out[0] = out[1]
    return out


def sensor_input(y: np.ndarray, data: RecordingData, eff: Effects | None = None) -> np.ndarray:
    """Plant outputs (n, 17) as the sensors take them in: the plate weight on the outrigger
    scales, and each scale's sample taken `delay` before its logger tick (linear between the
    ticks)."""
    x = np.array(y, dtype=np.float64)
    x[:, :_N_OUT] += data.plate
    d = eff.delay.get(data.name, 0.0) if eff is not None else 0.0
    if d:
        x[:, :_N_SCALE] -= d * backward_rate(x[:, :_N_SCALE], data.t)
    return x


def lagged(x: np.ndarray, data: RecordingData, tau: np.ndarray) -> np.ndarray:
    if not np.any(tau > 0):
        return x
    out = x.copy()
    for value in np.unique(tau[tau > 0]):
        cols = np.flatnonzero(tau == value)
        out[:, cols] = lag_filter(x[:, cols], data.t, float(value))
    return out


def sensor_view(y: np.ndarray, eff: Effects, data: RecordingData) -> np.ndarray:
    """(n, 17) what each channel reads of plant outputs y (n, 17), without noise or rounding."""
    x = lagged(sensor_input(y, data, eff), data, eff.tau)
    v = (
        eff.gain[None, :] * x
        + eff.offset[None, :]
        + eff.drift[None, :] * (data.t - data.t[0])[:, None]
    )
    v[:, :_N_SCALE] = np.maximum(v[:, :_N_SCALE], 0.0)
    for fault in eff.logger:  # what the logger wrote of the sensors' readings
        v = fault.view(v, data)
    view: np.ndarray = v
    return view


def sensor_jacobian(dy: np.ndarray, eff: Effects, data: RecordingData) -> np.ndarray:
    """Plant-output derivatives carried through the sensor chain (sampling delay, lag, gain).
    Column-major: dy (k, 17, n) -> (k, 17, n)."""
    d = eff.delay.get(data.name, 0.0)
    out = dy
    if d:
        out = out.copy()
        scale = out[:, :_N_SCALE]
        rate = np.empty_like(scale)
        h = np.diff(data.t)[None, None, :]
        rate[:, :, 1:] = (scale[:, :, 1:] - scale[:, :, :-1]) / h
        rate[:, :, 0] = rate[:, :, 1]
        out[:, :_N_SCALE] = scale - d * rate
    if np.any(eff.tau > 0):
        out = out.copy() if out is dy else out
        for value in np.unique(eff.tau[eff.tau > 0]):
            cols = np.flatnonzero(eff.tau == value)
            out[:, cols] = lag_filter(out[:, cols], data.t, float(value), axis=2)
    if np.any(eff.gain != 1.0):
        out = out * eff.gain[None, :, None]
    return out


# ---------------------------------------------------------------------------------------------
# Plant: the simulator along a recording's poses


class Plant:
    """The simulator along one recording: static path (quasi-static tests) or dynamic run.

    outputs(p, eff) -> (n, 17) plant outputs at every row (forces without plate weight, angles,
    strain); sensitivities(p, eff) -> outputs, dY/dp (n, 17, 10), dY/de (n, 17, NE) (static
    only, exact); fd(...) -> a finite-difference column. Results are cached by (p, plant part
    of eff), so the many candidates that share the plant of the nominal fit cost nothing.
    """

    def __init__(self, vehicle: sim.Vehicle, data: RecordingData, workers: int | None = None):
        self.vehicle = vehicle
        self.data = data
        self.workers = workers
        self.calls = 0
        self._cache: dict[bytes, np.ndarray] = {}
        self._sens_cache: dict[bytes, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.dynamic_runner: Callable[..., np.ndarray] | None = None

    # -- helpers -------------------------------------------------------------------------

    def poses(self, eff: Effects) -> np.ndarray:
        poses = self.data.poses.copy()
        if eff.payload != 0.0:
            poses[:, 3] = np.maximum(poses[:, 3] + eff.payload, 0.0)
        return poses

    def _expand(self, y_u: np.ndarray) -> np.ndarray:
        y: np.ndarray = y_u[self.data.inverse]
        return y

    def _with_strain(self, y16: np.ndarray, strain: np.ndarray | None = None) -> np.ndarray:
        out = np.zeros((len(y16), N_CH))
        out[:, :16] = y16
        if strain is not None:
            out[:, STRAIN] = strain
        return out

    def _key(self, p: np.ndarray, eff: Effects) -> bytes:
        return np.asarray(p, dtype=np.float64).tobytes() + eff.plant_key()

    # -- evaluation ----------------------------------------------------------------------

    def outputs(self, p: np.ndarray, eff: Effects) -> np.ndarray:
        key = self._key(p, eff)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        self.calls += 1
        if not self.data.quasi_static:
            y = self._dynamic(p, eff)
        elif eff.path_dependent or eff.time_varying:
            y = self._with_strain(
                np.asarray(
                    sim.simulate_static(
                        self.vehicle,
                        self.poses(eff),
                        p,
                        eff.extensions(),
                        ext_rows=eff.e_rows(self.data.t),
                    ).y
                )
            )
        else:
            poses = self.poses(eff)[self.data.uniq]
            y_u = np.asarray(sim.simulate_static(self.vehicle, poses, p, eff.extensions()).y)
            y = self._with_strain(self._expand(y_u))
        if len(self._cache) > 64:
            self._cache.clear()
        self._cache[key] = y
        return y

    def _dynamic(self, p: np.ndarray, eff: Effects) -> np.ndarray:
        if self.dynamic_runner is None:
            from .dynamics import run_dynamic

            self.dynamic_runner = run_dynamic
        return self.dynamic_runner(self.vehicle, self.data, p, eff)

    def sensitivities(
        self, p: np.ndarray, eff: Effects, joints: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Outputs (n, 17) and exact dY/dp (10, 17, n), dY/de (NE, 17, n), column-major, of
        the static path (contact flags held)."""
        joints = bool(joints and self.data.quasi_static and joint_layout())
        key = self._key(p, eff) + (b"J" if joints else b"")
        hit = self._sens_cache.get(key)
        if hit is not None:
            return hit
        self.calls += 1
        dj = None
        if not self.data.quasi_static:
            # a dynamic test: the derivatives of its quasi-static part (the static path at the
            # driven elevation) stand in for the exact ones; the residuals stay exact
            from .dynamics import static_poses

            poses = static_poses(self.vehicle, self.data, eff.payload)
            s = sim.static_sensitivity(self.vehicle, poses, p, eff.extensions())
            y, dp, de = np.asarray(s.y), np.asarray(s.dy_dp), np.asarray(s.dy_de)
        elif eff.path_dependent or joints or eff.time_varying:
            # joint friction carries its slip along the path, a settling set-up changes from
            # row to row: no pose may be skipped
            kw = {"joint_derivatives": True} if joints else {}
            s = sim.static_sensitivity(
                self.vehicle,
                self.poses(eff),
                p,
                eff.extensions(),
                ext_rows=eff.e_rows(self.data.t),
                **kw,
            )
            y, dp, de = np.asarray(s.y), np.asarray(s.dy_dp), np.asarray(s.dy_de)
            if joints:
                dj = np.asarray(s.dy_dj)
        else:
            poses = self.poses(eff)[self.data.uniq]
            s = sim.static_sensitivity(self.vehicle, poses, p, eff.extensions())
            inv = self.data.inverse
            y, dp, de = np.asarray(s.y)[inv], np.asarray(s.dy_dp)[inv], np.asarray(s.dy_de)[inv]
        n = len(y)
        y17 = self._with_strain(y) if self.data.quasi_static else self.outputs(p, eff)
        # column-major (k, 17, n): each parameter's block is contiguous
        dp17 = np.zeros((dp.shape[2], N_CH, n))
        dp17[:, :16] = dp.transpose(2, 1, 0)
        de17 = np.zeros((de.shape[2], N_CH, n))
        de17[:, :16] = de.transpose(2, 1, 0)
        if dj is not None:
            # joint columns appended after e's: the "j" columns index from de17.shape[0] - nj
            dj17 = np.zeros((dj.shape[2], N_CH, n))
            dj17[:, :16] = dj.transpose(2, 1, 0)
            de17 = np.concatenate([de17, dj17], axis=0)
        if len(self._sens_cache) > 8:
            self._sens_cache.clear()
        out = (y17, dp17, de17)  # de17: (NE [+ NJ], 17, n)
        self._sens_cache[key] = out
        self._cache.setdefault(key, y17)
        return out

    def fd(
        self,
        p: np.ndarray,
        eff: Effects,
        perturb: Callable[[np.ndarray, Effects, float], tuple[np.ndarray, Effects]],
        h: float,
        central: bool = False,
    ) -> np.ndarray:
        """d outputs / d theta by finite differences: perturb(p, eff, delta) -> (p', eff')."""
        y0 = self.outputs(p, eff)
        p1, e1 = perturb(p.copy(), eff.copy(), h)
        y1 = self.outputs(p1, e1)
        if central:
            pm, em = perturb(p.copy(), eff.copy(), -h)
            central_diff: np.ndarray = (y1 - self.outputs(pm, em)) / (2 * h)
            return central_diff
        forward: np.ndarray = (y1 - y0) / h
        return forward
