"""The ladder mode (MODEL.md sec. 7) and chassis simulations driven by it, one- or two-way."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import _core
from ..io.recording import Recording, RecordingError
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

__all__ = [
    "COUPLINGS",
    "LadderHistory",
    "LadderPose",
    "LadderRun",
    "command_changes",
    "elevation_command",
    "ladder_history",
    "mode_frequency_hz",
    "recording_pose",
    "simulate_ladder_mode",
    "simulate_recording",
]

#: How the ladder mode and the chassis interact: "one-way" (the mode driven by the elevation
#: alone, its load history fed to the chassis: the paper's model and MODEL.md sec. 7) or
#: "two-way" (the mode as extra states of the integrator, the chassis motion at the swing
#: bearing feeding back into it; see rust/ladder-core/src/ladder_mode.rs for the coupling term).
COUPLINGS = ("one-way", "two-way")

#: Spacing (s) of the tabulated one-way load: the 0.3..3 Hz ladder oscillation is linearly
#: interpolated to ~1e-5 of its amplitude at 2 ms.
TABLE_DT = 0.002

#: Relative tolerance for "constant" pose columns in a dynamic test.
_CONSTANT_RTOL = 1e-9


@dataclass(frozen=True)
class LadderPose:
    """The pose that stays fixed during an elevation test: swing angle theta (rad), ladder
    length L (m), cage payload (kg)."""

    theta: float
    length: float
    payload: float


def mode_frequency_hz(vehicle: Vehicle, length: float) -> float:
    """First vertical bending frequency of the ladder set (Hz) at length L (m):
    f = mode_freq_ref (mode_length_ref / L)^mode_freq_exponent."""
    return float(_core.ladder_mode_frequency(vehicle.core, float(length)))


def _c(a: npt.ArrayLike) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def elevation_command(rec: Recording) -> tuple[np.ndarray, np.ndarray]:
    """(t, rate) of the recording's `alpha_rate_cmd`: each row's rate (rad/s) holds from its own
    time until the next row."""
    return _c(rec.t), _c(rec.alpha_rate_cmd)


def command_changes(t_cmd: np.ndarray, rate_cmd: np.ndarray) -> np.ndarray:
    """Times where the held command changes value (the first row counts when its rate is not
    0: the drive starts at rest)."""
    t_cmd, rate_cmd = _c(t_cmd), _c(rate_cmd)
    prev = np.concatenate([[0.0], rate_cmd[:-1]])
    changes: np.ndarray = t_cmd[rate_cmd != prev]
    return changes


def recording_pose(rec: Recording) -> LadderPose:
    """theta, L and payload of a recording that holds them constant (an elevation test);
    a column that changes is bad input naming the file, row and column."""
    values = {}
    for col in ("theta", "L", "payload"):
        v = np.asarray(getattr(rec, col), dtype=np.float64)
        tol = _CONSTANT_RTOL * max(1.0, abs(float(v[0])))
        bad = np.flatnonzero(np.abs(v - v[0]) > tol)
        if bad.size:
            r = int(bad[0])
            raise RecordingError(
                f"{rec.path or rec.name}: row {r + 1}, column '{col}': {v[r]:g} differs from the "
                f"first row's {v[0]:g}; an elevation test holds theta, L and payload constant"
            )
        values[col] = float(v[0])
    return LadderPose(values["theta"], values["L"], values["payload"])


@dataclass
class LadderHistory:
    """Drive and mode at the times t: alpha (rad), alphadot, alphaddot, eta (m, tip deflection
    perpendicular to the ladder, up), etadot, a_perp (m/s^2, the modal mass's perpendicular
    acceleration), strain (um/m), u (n, 3) = [Fz, Mx, My] (static load at alpha plus the mode's
    increments), the mode frequency used (Hz) and the times where the command changes."""

    t: np.ndarray
    alpha: np.ndarray
    alphadot: np.ndarray
    alphaddot: np.ndarray
    eta: np.ndarray
    etadot: np.ndarray
    a_perp: np.ndarray
    strain: np.ndarray
    u: np.ndarray
    freq_hz: float
    changes: np.ndarray


def ladder_history(
    vehicle: Vehicle,
    pose: LadderPose,
    t_cmd: np.ndarray,
    rate_cmd: np.ndarray,
    alpha0: float,
    t: np.ndarray,
    *,
    with_mode: bool = True,
    t0: float | None = None,
    freq_hz: float | None = None,
) -> LadderHistory:
    """The exact solution of the drive tau_e alphaddot + alphadot = rate_cmd and the mode
    etaddot + 2 zeta omega etadot + omega^2 eta = -L alphaddot (piecewise matrix exponential)
    at the sorted times t, from rest at (t0 = t[0], alpha0), eta = 0. Without the mode eta = 0
    and u is the static load at the driven alpha(t). `freq_hz` replaces the vehicle file's mode
    frequency (Hz)."""
    t = _c(t)
    h = _core.ladder_history(
        vehicle.core,
        pose.theta,
        pose.length,
        pose.payload,
        _c(t_cmd),
        _c(rate_cmd),
        float(alpha0),
        t,
        with_mode,
        t0,
        freq_hz,
    )
    return LadderHistory(
        t=t,
        alpha=h.alpha,
        alphadot=h.alphadot,
        alphaddot=h.alphaddot,
        eta=h.eta,
        etadot=h.etadot,
        a_perp=h.a_perp,
        strain=h.strain,
        u=h.u,
        freq_hz=h.freq_hz,
        changes=np.asarray(h.changes, dtype=np.float64),
    )


@dataclass
class LadderRun:
    """A chassis simulation with the ladder load at the output times t: x (m, 26), y (m, 16),
    contact (m, 4), u (m, 3) the load, alpha (rad), eta (m) and strain (um/m) of the ladder,
    events ({"t", "outrigger", "kind"}), stats (integrator counters), with_mode, coupling,
    freq_hz (the mode frequency the simulation used; for two-way: the fixed-base one)."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    contact: np.ndarray
    u: np.ndarray
    alpha: np.ndarray
    eta: np.ndarray
    strain: np.ndarray
    events: list[dict[str, Any]]
    stats: dict[str, Any]
    with_mode: bool
    coupling: str
    freq_hz: float
    notes: list[str] = field(default_factory=list)

    @property
    def q(self) -> np.ndarray:
        return self.x[:, :13]


def _table_grid(t0: float, t_end: float, changes: np.ndarray, dt: float) -> np.ndarray:
    n = max(1, int(np.ceil((t_end - t0) / dt - 1e-9)))
    grid = t0 + (t_end - t0) * np.arange(n + 1) / n
    inside = changes[(changes > t0) & (changes < t_end)]
    return np.unique(np.concatenate([grid, inside]))


def simulate_ladder_mode(
    vehicle: Vehicle,
    pose: LadderPose,
    t_cmd: np.ndarray,
    rate_cmd: np.ndarray,
    alpha0: float,
    t_out: np.ndarray,
    *,
    with_mode: bool = True,
    coupling: str = "one-way",
    p: Stiffness = None,
    ext: ExtensionsArg = None,
    t0: float | None = None,
    table_dt: float = TABLE_DT,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    h_max: float = 1.0,
    fixed_base_hz: float | None = None,
) -> LadderRun:
    """The chassis under the ladder's load from the static equilibrium at rest at t0 (default
    t_out[0]), alpha = alpha0, eta = 0, outputs at t_out.

    with_mode=False: the static load at the driven alpha(t) (the `--no-mode` variant).
    coupling="one-way": the exact load history u(t) tabulated every `table_dt` s (plus the
    command changes) and fed to the Rust integrator, which stops exactly at each command change
    (du/dt has a kink there). coupling="two-way": drive and mode as extra states of the Rust
    integrator (30 states), the chassis feeding back into the mode; the mode's fixed-base
    frequency is `fixed_base_hz`, by default calibrated so that the coupled ladder mode at the
    start pose has the vehicle file's frequency (see `modes.fixed_base_frequency`). The joint
    friction and play of `ext` are carried by the integrator in both routes (stick, slip and
    play events located; `stats["joint_events"]` counts them)."""
    if coupling not in COUPLINGS:
        raise ValueError(f"coupling {coupling!r}: expected one of {', '.join(COUPLINGS)}")
    t_out = _c(t_out)
    if t_out.ndim != 1 or len(t_out) == 0:
        raise ValueError(f"t_out must be a non-empty 1-d array, got shape {t_out.shape}")
    t0 = float(t_out[0]) if t0 is None else float(t0)
    # the package's one pose check (radians, the vehicle's ranges) on the start pose
    check_poses(vehicle, [[pose.theta, alpha0, pose.length, pose.payload]], where="ladder mode")
    pv = p_vector(vehicle, p)
    ev = e_vector(ext)
    f_file = mode_frequency_hz(vehicle, pose.length)
    notes: list[str] = []
    if coupling == "two-way" and with_mode:
        if fixed_base_hz is None:
            from .modes import fixed_base_frequency

            fixed_base_hz = fixed_base_frequency(
                vehicle, (pose.theta, float(alpha0), pose.length, pose.payload), p=pv, ext=ext
            )
            notes.append(
                f"two-way: fixed-base ladder frequency {fixed_base_hz:.4f} Hz, calibrated so the "
                f"coupled ladder mode at the start pose is the vehicle file's {f_file:.4f} Hz"
            )
        run = _core.simulate_ladder(
            vehicle.core,
            pose.theta,
            pose.length,
            pose.payload,
            _c(t_cmd),
            _c(rate_cmd),
            float(alpha0),
            t_out,
            "two-way",
            t0,
            pv,
            ev,
            rtol,
            atol,
            h_max,
            float(fixed_base_hz),
            joints=j_vector(ext),
        )
        x = run.x
        assert run.u is not None  # the two-way run computes its load
        strain_per_m = vehicle.sensors["strain_per_deflection"]
        return LadderRun(
            t=t_out,
            x=x[:, :26],
            y=run.y,
            contact=run.contact,
            u=run.u,
            alpha=x[:, 26].copy(),
            eta=x[:, 28].copy(),
            strain=strain_per_m * x[:, 28],
            events=event_dicts(run.events),
            stats=stats_dict(run.stats),
            with_mode=True,
            coupling="two-way",
            freq_hz=float(fixed_base_hz),
            notes=notes,
        )
    if not table_dt > 0:
        raise ValueError(f"table_dt must be > 0 s, got {table_dt}")
    t_end = float(t_out[-1])
    changes = command_changes(t_cmd, rate_cmd)
    grid = _table_grid(t0, max(t_end, t0), changes, table_dt)
    table = ladder_history(vehicle, pose, t_cmd, rate_cmd, alpha0, grid, with_mode=with_mode, t0=t0)
    run = _core.simulate_load_table(
        vehicle.core,
        grid,
        _c(table.u),
        t_out,
        _c(changes),
        pv,
        ev,
        rtol,
        atol,
        h_max,
        joints=j_vector(ext),
    )
    at_out = ladder_history(
        vehicle, pose, t_cmd, rate_cmd, alpha0, t_out, with_mode=with_mode, t0=t0
    )
    return LadderRun(
        t=t_out,
        x=run.x,
        y=run.y,
        contact=run.contact,
        u=at_out.u,
        alpha=at_out.alpha,
        eta=at_out.eta,
        strain=at_out.strain,
        events=event_dicts(run.events),
        stats=stats_dict(run.stats),
        with_mode=with_mode,
        coupling="one-way" if with_mode else "none",
        freq_hz=f_file,
        notes=notes,
    )


def simulate_recording(
    vehicle: Vehicle,
    rec: Recording,
    t_out: np.ndarray | None = None,
    **kwargs: Any,
) -> LadderRun:
    """`simulate_ladder_mode` for a recording's elevation test: its constant pose, its
    alpha_rate_cmd, starting at rest at its first row (t, alpha); outputs at t_out (default the
    recording's rows)."""
    pose = recording_pose(rec)
    t_cmd, rate = elevation_command(rec)
    t_out = t_cmd.copy() if t_out is None else _c(t_out)
    return simulate_ladder_mode(
        vehicle, pose, t_cmd, rate, float(rec.alpha[0]), t_out, t0=float(rec.t[0]), **kwargs
    )
