"""The extended model the diagnosis fits: stiffness + model extensions + sensor chain, with
Jacobians (exact static sensitivities where the core has them, finite differences elsewhere)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import lfilter

from .. import sim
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
    """Where each field of sim.Extensions sits in its vector (and so in dy_de's columns)."""
    out: dict[str, slice] = {}
    start = 0
    base = sim.Extensions()
    for f in dataclasses.fields(sim.Extensions):
        value = np.atleast_1d(np.asarray(getattr(base, f.name), dtype=np.float64))
        out[f.name] = slice(start, start + value.size)
        start += value.size
    return out


def _ext_defaults() -> dict[str, np.ndarray]:
    base = sim.Extensions()
    return {
        f.name: np.atleast_1d(np.asarray(getattr(base, f.name), dtype=np.float64)).copy()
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

    def copy(self) -> Effects:
        return Effects(
            ext={k: v.copy() for k, v in self.ext.items()},
            payload=self.payload,
            offset=self.offset.copy(),
            gain=self.gain.copy(),
            drift=self.drift.copy(),
            tau=self.tau.copy(),
            ladder_mode=self.ladder_mode,
        )

    def extensions(self) -> sim.Extensions:
        return sim.Extensions(**{k: v.copy() for k, v in self.ext.items()})

    def e_vector(self) -> np.ndarray:
        return self.extensions().vector()

    @property
    def path_dependent(self) -> bool:
        return any(
            k in self.ext and np.any(self.ext[k] != 0.0) for k in PATH_DEPENDENT_FIELDS
        )

    def plant_key(self) -> bytes:
        lm = self.ladder_mode or (0.0, 0.0)
        return self.e_vector().tobytes() + np.array([self.payload, *lm]).tobytes()


# ---------------------------------------------------------------------------------------------
# Sensor chain: lag, gain, offset, drift (what the channel reads of the plant output)


def lag_filter(x: np.ndarray, t: np.ndarray, tau: float) -> np.ndarray:
    """First-order lag tau (s) of signals x (n, ...) along the rows at times t, exact for a
    signal linear between rows, starting at rest on the first value (a sensor settled before
    the test). tau <= 0 returns x."""
    if tau <= 0:
        return x
    x = np.asarray(x, dtype=np.float64)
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
        return out.reshape(x.shape)
    out = np.empty_like(flat)
    out[0] = flat[0]
    for k in range(1, len(t)):
        hk = t[k] - t[k - 1]
        a = np.exp(-hk / tau)
        b0 = 1.0 - tau / hk * (1.0 - a)
        b1 = tau / hk * (1.0 - a) - a
        out[k] = a * out[k - 1] + b0 * flat[k] + b1 * flat[k - 1]
    return out.reshape(x.shape)


def _sensor_input(y: np.ndarray, data: RecordingData) -> np.ndarray:
    """Plant outputs (n, 17) as the sensors take them in: the plate weight on the outrigger
    scales."""
    x = np.array(y, dtype=np.float64)
    x[:, :_N_OUT] += data.plate
    return x


def _lagged(x: np.ndarray, data: RecordingData, tau: np.ndarray) -> np.ndarray:
    if not np.any(tau > 0):
        return x
    out = x.copy()
    for value in np.unique(tau[tau > 0]):
        cols = np.flatnonzero(tau == value)
        out[:, cols] = lag_filter(x[:, cols], data.t, float(value))
    return out


def sensor_view(y: np.ndarray, eff: Effects, data: RecordingData) -> np.ndarray:
    """(n, 17) what each channel reads of plant outputs y (n, 17), without noise or rounding."""
    x = _lagged(_sensor_input(y, data), data, eff.tau)
    v = eff.gain[None, :] * x + eff.offset[None, :] + eff.drift[None, :] * (data.t - data.t[0])[:, None]
    v[:, :_N_SCALE] = np.maximum(v[:, :_N_SCALE], 0.0)
    return v


def sensor_jacobian(dy: np.ndarray, eff: Effects, data: RecordingData) -> np.ndarray:
    """Plant-output derivatives dy (n, 17, k) carried through the sensor chain (lag, gain)."""
    if np.any(eff.tau > 0):
        dy = dy.copy()
        for value in np.unique(eff.tau[eff.tau > 0]):
            cols = np.flatnonzero(eff.tau == value)
            dy[:, cols, :] = lag_filter(dy[:, cols, :], data.t, float(value))
    return dy * eff.gain[None, :, None]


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
        self.dynamic_runner: Callable | None = None

    # -- helpers -------------------------------------------------------------------------

    def _poses(self, eff: Effects) -> np.ndarray:
        poses = self.data.poses.copy()
        if eff.payload != 0.0:
            poses[:, 3] = np.maximum(poses[:, 3] + eff.payload, 0.0)
        return poses

    def _expand(self, y_u: np.ndarray) -> np.ndarray:
        return y_u[self.data.inverse]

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
        elif eff.path_dependent:
            y = self._with_strain(
                np.asarray(sim.simulate_static(self.vehicle, self._poses(eff), p, eff.extensions()).y)
            )
        else:
            poses = self._poses(eff)[self.data.uniq]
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

    def sensitivities(self, p: np.ndarray, eff: Effects) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Outputs and exact dY/dp, dY/de of the static path (contact flags held)."""
        if not self.data.quasi_static:
            raise NotImplementedError("exact sensitivities exist for the static path only")
        key = self._key(p, eff)
        hit = self._sens_cache.get(key)
        if hit is not None:
            return hit
        self.calls += 1
        if eff.path_dependent:
            s = sim.static_sensitivity(self.vehicle, self._poses(eff), p, eff.extensions())
            y, dp, de = np.asarray(s.y), np.asarray(s.dy_dp), np.asarray(s.dy_de)
        else:
            poses = self._poses(eff)[self.data.uniq]
            s = sim.static_sensitivity(self.vehicle, poses, p, eff.extensions())
            inv = self.data.inverse
            y, dp, de = np.asarray(s.y)[inv], np.asarray(s.dy_dp)[inv], np.asarray(s.dy_de)[inv]
        n = len(y)
        y17 = self._with_strain(y)
        dp17 = np.zeros((n, N_CH, dp.shape[2]))
        dp17[:, :16] = dp
        de17 = np.zeros((n, N_CH, de.shape[2]))
        de17[:, :16] = de
        if len(self._sens_cache) > 8:
            self._sens_cache.clear()
        out = (y17, dp17, de17)
        self._sens_cache[key] = out
        self._cache[key] = y17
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
            return (y1 - self.outputs(pm, em)) / (2 * h)
        return (y1 - y0) / h
