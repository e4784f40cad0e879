"""Slewing on the chassis: the slew drive with its ramp, the ladder set's first horizontal bending
mode and the slewing inertia loads (docs/LADDER_MODES.md), beside the elevation drive and the
vertical mode of MODEL.md sec. 7, as one one-way load history (rust/ladder-core/src/slewing.rs)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import _core
from ..model.sim import (
    ExtensionsArg,
    Stiffness,
    Vehicle,
    check_poses,
    e_vector,
    event_dicts,
    j_vector,
    p_vector,
    stats_dict,
)
from .ladder_mode import TABLE_DT, LadderPose

__all__ = [
    "ManeuverHistory",
    "SlewRun",
    "horizontal_mode_frequency_hz",
    "maneuver_history",
    "simulate_maneuver",
]


def _c(a: npt.ArrayLike) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def horizontal_mode_frequency_hz(vehicle: Vehicle, length: float) -> float:
    """First horizontal bending frequency of the ladder set (Hz) at length L (m):
    horizontal_mode_freq_ref (mode_length_ref / L)^horizontal_mode_freq_exponent."""
    return float(_core.horizontal_mode_frequency(vehicle.core, float(length)))


@dataclass
class ManeuverHistory:
    """The ladder side of a maneuver at the times t: elevation alpha (rad) and its rates, the
    vertical tip deflection eta (m), the swing angle theta (rad) and its rates, the horizontal
    tip deflection xi (m, along increasing theta) and its rates; the slewing moments (N m):
    tangential (rigid set, about the horizontal axis along the ladder), mode (horizontal mode,
    same axis), centrifugal (along the overturning moment); u (n, 3) the whole load [Fz, Mx, My];
    kinks (s, where the slew drive's acceleration jumps); the horizontal mode's frequency (Hz)."""

    t: np.ndarray
    alpha: np.ndarray
    alphadot: np.ndarray
    eta: np.ndarray
    theta: np.ndarray
    thetadot: np.ndarray
    thetaddot: np.ndarray
    xi: np.ndarray
    xidot: np.ndarray
    xiddot: np.ndarray
    tangential_moment: np.ndarray
    mode_moment: np.ndarray
    centrifugal_moment: np.ndarray
    u: np.ndarray
    kinks: np.ndarray
    horizontal_freq_hz: float

    @classmethod
    def from_core(cls, t: np.ndarray, h: _core.ManeuverHistory) -> ManeuverHistory:
        """The core's history at the times t."""
        return cls(
            t=t,
            alpha=h.alpha,
            alphadot=h.alphadot,
            eta=h.eta,
            theta=h.theta,
            thetadot=h.thetadot,
            thetaddot=h.thetaddot,
            xi=h.xi,
            xidot=h.xidot,
            xiddot=h.xiddot,
            tangential_moment=h.tangential_moment,
            mode_moment=h.mode_moment,
            centrifugal_moment=h.centrifugal_moment,
            u=h.u,
            kinks=np.asarray(h.kinks, dtype=np.float64),
            horizontal_freq_hz=h.horizontal_freq_hz,
        )


def _commands(
    elevation: tuple[npt.ArrayLike, npt.ArrayLike] | None,
    slew: tuple[npt.ArrayLike, npt.ArrayLike, npt.ArrayLike] | None,
) -> tuple[np.ndarray, ...]:
    """The core's five command arrays; a missing command is the drive at rest."""
    t_cmd, rate_cmd = elevation if elevation is not None else ([0.0], [0.0])
    st, sr, sa = slew if slew is not None else ([0.0], [0.0], [1.0])
    return _c(t_cmd), _c(rate_cmd), _c(st), _c(sr), _c(sa)


def maneuver_history(
    vehicle: Vehicle,
    pose: LadderPose,
    alpha0: float,
    t: npt.ArrayLike,
    *,
    elevation: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    slew: tuple[npt.ArrayLike, npt.ArrayLike, npt.ArrayLike] | None = None,
    with_modes: bool = True,
    t0: float | None = None,
) -> ManeuverHistory:
    """The ladder side of a maneuver at the sorted times t (>= t0, default t[0]) from rest at
    (alpha0, pose.theta): `elevation` = (t_cmd, rate_cmd rad/s, each held to the next row),
    `slew` = (t, rate rad/s, accel rad/s^2: from t[i] the drive runs towards rate[i] with
    accel[i]). with_modes=False: both bending modes left out (the rigid set)."""
    t = _c(t)
    tc, rc, st, sr, sa = _commands(elevation, slew)
    h = _core.maneuver_history(
        vehicle.core, pose.theta, pose.length, pose.payload, tc, rc, st, sr, sa,
        float(alpha0), t, with_modes, t0,
    )  # fmt: skip
    return ManeuverHistory.from_core(t, h)


@dataclass
class SlewRun:
    """A chassis run under a maneuver at the output times t: x (m, 26), y (m, 16), contact
    (m, 4), events ({"t", "outrigger", "kind"}), stats (integrator counters and table_rows),
    history (the ladder side at t, with the load u)."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    contact: np.ndarray
    events: list[dict[str, Any]]
    stats: dict[str, Any]
    history: ManeuverHistory

    @property
    def u(self) -> np.ndarray:
        return self.history.u


def simulate_maneuver(
    vehicle: Vehicle,
    pose: LadderPose,
    alpha0: float,
    t_out: npt.ArrayLike,
    *,
    elevation: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    slew: tuple[npt.ArrayLike, npt.ArrayLike, npt.ArrayLike] | None = None,
    p: Stiffness = None,
    ext: ExtensionsArg = None,
    t0: float | None = None,
    table_dt: float = TABLE_DT,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    h_max: float = 1.0,
    with_modes: bool = True,
) -> SlewRun:
    """The chassis from the static equilibrium at rest at t0 (default t_out[0]) under the
    maneuver's one-way load (commands as `maneuver_history`), outputs at t_out: the load
    tabulated every table_dt s, at the elevation command's changes and on both sides of every
    slew kink (the load steps there), integrated by the Rust core stopping at each of these."""
    t_out = _c(t_out)
    if t_out.ndim != 1 or len(t_out) == 0:
        raise ValueError(f"t_out must be a non-empty 1-d array, got shape {t_out.shape}")
    check_poses(vehicle, [[pose.theta, alpha0, pose.length, pose.payload]], where="maneuver")
    tc, rc, st, sr, sa = _commands(elevation, slew)
    m = _core.simulate_maneuver(
        vehicle.core, pose.theta, pose.length, pose.payload, tc, rc, st, sr, sa, float(alpha0),
        t_out, t0, p_vector(vehicle, p), e_vector(ext), rtol, atol, h_max, table_dt, with_modes,
        j_vector(ext),
    )  # fmt: skip
    return SlewRun(
        t=t_out,
        x=m.run.x,
        y=m.run.y,
        contact=m.run.contact,
        events=event_dicts(m.run.events),
        stats={**stats_dict(m.run.stats), "table_rows": m.table_rows},
        history=ManeuverHistory.from_core(t_out, m.history),
    )
