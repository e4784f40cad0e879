"""Dynamic tests (impulse) for the diagnosis: the elevation drive and, as a candidate, the ladder
mode's load (MODEL.md sec. 7) with its own frequency and damping, fed to the Rust integrator."""

from __future__ import annotations

import math
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.linalg import expm

from ..io.sensors import sample_and_hold
from ..model import sim
from .data import N_CH, STRAIN, RecordingData

if TYPE_CHECKING:
    from .model import Effects

__all__ = ["GRID_DT", "drive_and_mode", "ladder_load", "run_dynamic", "static_poses"]

#: Spacing (s) of the tabulated load handed to the integrator: the 0.3..3 Hz ladder mode is
#: interpolated linearly to ~1e-5 of its amplitude at this step.
GRID_DT = 0.002


@lru_cache(maxsize=64)
def _discrete(
    tau: float, omega: float, zeta: float, length: float, h: float, omega2: float, zeta2: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of x = [alpha, alphadot, eta, etadot, q, qdot]:
    tau alphaddot + alphadot = cmd (the elevation drive), etaddot + 2 zeta omega etadot +
    omega^2 eta = -L alphaddot (the ladder mode), qddot + 2 zeta2 omega2 qdot + omega2^2 q =
    -alphaddot (an unmodelled mode excited by the same elevation acceleration)."""
    a = np.zeros((6, 6))
    a[0, 1] = 1.0
    a[1, 1] = -1.0 / tau
    a[2, 3] = 1.0
    a[3, 1] = length / tau
    a[3, 2] = -(omega**2)
    a[3, 3] = -2.0 * zeta * omega
    a[4, 5] = 1.0
    a[5, 1] = 1.0 / tau
    a[5, 4] = -(omega2**2)
    a[5, 5] = -2.0 * zeta2 * omega2
    b = np.array([0.0, 1.0 / tau, 0.0, -length / tau, 0.0, -1.0 / tau])
    m = np.zeros((7, 7))
    m[:6, :6] = a * h
    m[:6, 6] = b * h
    e = expm(m)
    return e[:6, :6].copy(), e[:6, 6].copy(), a, b


def _recursion(ad: np.ndarray, bd: np.ndarray, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
    """x_0 = x0, x_k+1 = ad x_k + bd u_k for every k, vectorised: the drive with each mode is a
    4-state block whose eigenvalues are distinct (integrator, drive lag, an oscillating pair),
    so each block runs as first-order recursions in its eigenvectors (scipy's lfilter)."""
    from scipy.signal import lfilter

    n = len(u)
    out = np.zeros((n, 6))
    for idx in ([0, 1, 2, 3], [0, 1, 4, 5]):
        a4 = ad[np.ix_(idx, idx)]
        b4 = bd[idx]
        lam, vec = np.linalg.eig(a4)
        inv = np.linalg.inv(vec)
        zb = inv @ b4.astype(complex)
        z0 = inv @ x0[idx].astype(complex)
        zs = np.empty((n, 4), dtype=complex)
        zs[0] = z0
        for j in range(4):
            # z_k+1 = lam z_k + zb u_k, started from z0 through lfilter's initial state
            zs[1:, j], _ = lfilter(
                [1.0], [1.0, -lam[j]], zb[j] * u[:-1].astype(complex), zi=[lam[j] * z0[j]]
            )
        xs = (zs @ vec.T).real
        out[:, idx] = xs
    return out


def _grid(data: RecordingData, h: float = GRID_DT) -> np.ndarray:
    t0, t1 = float(data.t[0]), float(data.t[-1])
    n = max(1, int(math.ceil((t1 - t0) / h - 1e-9)))
    return t0 + (t1 - t0) * np.arange(n + 1) / n


def drive_and_mode(
    vehicle: sim.Vehicle,
    data: RecordingData,
    mode: tuple[float, float] | None,
    other: tuple[float, float] | None = None,
) -> dict[str, np.ndarray]:
    """alpha, alphaddot, eta, a_perp (ladder mode `mode` = (freq_hz, zeta)) and qddot (the
    unmodelled mode `other`) on the load grid, from rest at the first logged alpha."""
    lad = vehicle.ladder
    tau = float(lad["elevation_time_constant"])
    length = float(data.poses[0, 2])
    t = _grid(data)
    h = float(t[1] - t[0]) if len(t) > 1 else GRID_DT
    cmd = sample_and_hold(data.t, data.poses[:, 4], t)
    f, z = mode if mode is not None else (1.0, 0.05)
    f2, z2 = other if other is not None else (1.0, 0.05)
    ad, bd, a, b = _discrete(tau, 2 * math.pi * f, z, length, round(h, 12), 2 * math.pi * f2, z2)
    x0 = np.zeros(6)
    x0[0] = data.poses[0, 1]
    # the command held over [t_k, t_k+1) is the one logged at or before t_k
    x = _recursion(ad, bd, x0, cmd)
    xdot = x @ a.T + np.outer(cmd, b)
    out = {"t": t, "alpha": x[:, 0], "alphaddot": xdot[:, 1], "qddot": xdot[:, 5]}
    if mode is None:
        out["eta"] = np.zeros(len(t))
        out["a_perp"] = np.zeros(len(t))
    else:
        out["eta"] = x[:, 2]
        out["a_perp"] = length * xdot[:, 1] + xdot[:, 3]
    return out


def static_poses(vehicle: sim.Vehicle, data: RecordingData, payload: float = 0.0) -> np.ndarray:
    """(n, 4) poses at the recording's rows with the driven elevation (no logged angle noise)."""
    dm = drive_and_mode(vehicle, data, None)
    alpha = np.interp(data.t, dm["t"], dm["alpha"])
    poses = data.poses[:, :4].copy()
    poses[:, 1] = alpha
    poses[:, 3] = np.maximum(poses[:, 3] + payload, 0.0)
    return poses


_LOAD_CACHE: dict[tuple[Any, ...], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}


def ladder_load(
    vehicle: sim.Vehicle,
    data: RecordingData,
    payload: float,
    mode: tuple[float, float] | None,
    unmodelled: tuple[Any, ...] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t grid, poses on it (m, 4), load u (m, 3), strain (m,) um/m): the static load model at the
    driven elevation plus, with `mode`, the ladder mode's increments of MODEL.md sec. 7, and
    with `unmodelled` = (freq_hz, zeta, aFz, aMx, aMy) an oscillator the model does not
    contain, loading the swing bearing with (aFz, aMx, aMy) qddot (N, N m per rad/s^2)."""
    key = (id(vehicle), data.name, len(data.t), float(payload), mode, unmodelled)
    hit = _LOAD_CACHE.get(key)
    if hit is not None:
        return hit
    if len(_LOAD_CACHE) > 32:
        _LOAD_CACHE.clear()
    lad = vehicle.ladder
    other = None if unmodelled is None else (unmodelled[0], unmodelled[1])
    dm = drive_and_mode(vehicle, data, mode, other)
    t = dm["t"]
    theta, length, pay = float(data.poses[0, 0]), float(data.poses[0, 2]), float(data.poses[0, 3])
    poses = np.column_stack(
        [
            np.full(len(t), theta),
            dm["alpha"],
            np.full(len(t), length),
            np.full(len(t), max(pay + payload, 0.0)),
        ]
    )
    u = sim.pose_loads(vehicle, poses).copy()
    strain = np.zeros(len(t))
    if mode is not None:
        mm = float(lad["mode_mass"])
        ca = np.cos(dm["alpha"])
        dmabs = mm * dm["a_perp"] * (length + float(lad["pivot_offset"]) * ca)
        u[:, 0] += -mm * dm["a_perp"] * ca
        u[:, 1] += dmabs * math.sin(theta)
        u[:, 2] += dmabs * math.cos(theta)
        strain = float(vehicle.sensors.get("strain_per_deflection", 0.0)) * dm["eta"]
    if unmodelled is not None:
        amp = np.asarray(unmodelled[2:5], dtype=np.float64)
        u += dm["qddot"][:, None] * amp[None, :]
    _LOAD_CACHE[key] = (t, poses, u, strain)
    return t, poses, u, strain


def run_dynamic(
    vehicle: sim.Vehicle, data: RecordingData, p: np.ndarray, eff: Effects
) -> np.ndarray:
    """(n, 17) plant outputs of a dynamic test at the recording's rows."""
    t, poses, u, strain = ladder_load(
        vehicle, data, eff.payload, eff.ladder_mode, getattr(eff, "mode", None)
    )
    res = sim.simulate_dynamic(
        vehicle, t, poses, t_out=data.t, p=p, ext=eff.extensions(), load=u, h_max=0.05
    )
    out = np.zeros((len(data.t), N_CH))
    out[:, :16] = np.asarray(res.y)
    out[:, STRAIN] = np.interp(data.t, t, strain)
    return out
