"""Python face of the Rust core: vehicles, static paths and dynamic simulations of the model."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import _core

PARAM_NAMES: list[str] = list(_core.PARAM_NAMES)
Q_NAMES: list[str] = list(_core.Q_NAMES)
Y_NAMES: list[str] = list(_core.Y_NAMES)
CORNERS = ("RR", "RL", "FR", "FL")


class Vehicle:
    """A parsed, validated vehicle file (MODEL.md sec. 1), ready for the core."""

    def __init__(self, core: _core.Vehicle, path: Path | None = None):
        self.core = core
        self.path = path
        self.name: str = core.name
        self.description: str = core.description
        self.nominal_p: np.ndarray = np.asarray(core.nominal_p, dtype=np.float64)
        self.ladder: dict = dict(core.ladder)
        self.sensors: dict = dict(core.sensors)
        self.damping: dict = dict(core.damping)

    def contact_points(self) -> np.ndarray:
        """(8, 3) contact points at q = 0: outrigger feet RR RL FR FL, then the four tyres."""
        return np.asarray(self.core.contact_points())

    def __repr__(self) -> str:
        return f"Vehicle({self.name!r}, path={str(self.path)!r})"


def load_vehicle(path: str | os.PathLike) -> Vehicle:
    """Read and validate a vehicle TOML file; errors name the file and the key."""
    p = Path(path)
    return Vehicle(_core.Vehicle.from_path(str(p)), p)


@dataclass
class Extensions:
    """Model extensions beyond MODEL.md (all neutral by default), the core's vector e.

    ground_outrigger/ground_wheel: ground height (m) under each plate / tyre, which shifts the
    compression (setup offset, ground step, slope); kG_factor: ground stiffness factor under
    each plate; joint_k3 (N m/rad^3) and tyre_k3 (N/m^3): cubic stiffening.

    Joint effects of the outriggers RR RL FR FL (static paths only; the core's joint array
    `joint_vector()`): friction_torque (N m, Coulomb friction of each joint, an elastoplastic
    element with stick stiffness stick_stiffness (N m/rad) in parallel with kL, whose slip is
    carried along a static path, so the two turn directions of a sweep differ) and play (rad:
    the joint spring acts only beyond |dbeta| > play).
    """

    ground_outrigger: np.ndarray = field(default_factory=lambda: np.zeros(4))
    ground_wheel: np.ndarray = field(default_factory=lambda: np.zeros(4))
    kG_factor: np.ndarray = field(default_factory=lambda: np.ones(4))
    joint_k3: np.ndarray = field(default_factory=lambda: np.zeros(4))
    tyre_k3: np.ndarray = field(default_factory=lambda: np.zeros(4))
    friction_torque: np.ndarray = field(default_factory=lambda: np.zeros(4))
    stick_stiffness: float = 2e8
    play: np.ndarray = field(default_factory=lambda: np.zeros(4))

    def vector(self) -> np.ndarray:
        e = np.concatenate(
            [
                self.ground_outrigger,
                self.ground_wheel,
                self.kG_factor,
                self.joint_k3,
                self.tyre_k3,
            ]
        ).astype(np.float64)
        if e.shape != (_core.NE,):
            raise ValueError(f"extensions must give 4 values per field, got {e.shape[0]} in all")
        return e

    def joint_vector(self) -> np.ndarray:
        """(9,) joint array of the core: friction_torque x4, stick_stiffness, play x4."""
        j = np.concatenate(
            [
                np.asarray(self.friction_torque, dtype=np.float64).reshape(-1),
                [float(self.stick_stiffness)],
                np.asarray(self.play, dtype=np.float64).reshape(-1),
            ]
        )
        if j.shape != (_core.NJ,):
            raise ValueError("friction_torque and play must give 4 values each")
        return j

    def has_joint_effects(self) -> bool:
        """Any joint friction or play set (the statics then carry the slip history)."""
        return bool(np.any(np.asarray(self.friction_torque) != 0.0)) or bool(
            np.any(np.asarray(self.play) != 0.0)
        )


def _p_vector(vehicle: Vehicle, p) -> np.ndarray:
    if p is None:
        return vehicle.nominal_p.copy()
    if isinstance(p, dict):
        out = vehicle.nominal_p.copy()
        for k, v in p.items():
            if k not in PARAM_NAMES:
                raise ValueError(f"unknown parameter {k!r} (expected one of {PARAM_NAMES})")
            out[PARAM_NAMES.index(k)] = float(v)
        return out
    out = np.ascontiguousarray(p, dtype=np.float64)
    if out.shape != (10,):
        raise ValueError(f"p must have shape (10,), got {out.shape}")
    return out


def _e_vector(ext) -> np.ndarray | None:
    if ext is None:
        return None
    if isinstance(ext, Extensions):
        return ext.vector()
    return np.ascontiguousarray(ext, dtype=np.float64)


def _j_vector(ext) -> np.ndarray | None:
    """Joint array (9,) of an Extensions with joint effects, else None."""
    if isinstance(ext, Extensions) and ext.has_joint_effects():
        return ext.joint_vector()
    return None


def poses_from_recording(rec) -> np.ndarray:
    """(n, 5) pose history of a recording: theta, alpha, L, payload, alpha_rate_cmd."""
    return np.column_stack([rec.theta, rec.alpha, rec.L, rec.payload, rec.alpha_rate_cmd]).astype(
        np.float64
    )


def pose_loads(vehicle: Vehicle, poses: np.ndarray) -> np.ndarray:
    """Loads u = [Fz, Mx, My] (n, 3) of poses (n, >=4) by the load model of MODEL.md sec. 6."""
    poses = np.ascontiguousarray(np.asarray(poses, dtype=np.float64)[:, :4])
    return np.asarray(_core.pose_loads(vehicle.core, poses))


@dataclass
class StaticResult:
    """Static equilibria along a path: q (n, 13), y (n, 16), contact (n, 4) bool; slip (n, 4)
    (rad) of the joint friction elements after each pose and friction_torque (n, 4) (N m, the
    torque T each friction element carries, |T| <= Tf, acting as -T on dbeta; 0 without)."""

    q: np.ndarray
    y: np.ndarray
    contact: np.ndarray
    slip: np.ndarray | None = None
    friction_torque: np.ndarray | None = None


def simulate_static(vehicle: Vehicle, poses: np.ndarray, p=None, ext=None) -> StaticResult:
    """Static equilibrium at every pose (n, >=4), warm-started along the path; joint friction
    (Extensions.friction_torque) carries its slip from one pose to the next (path order
    matters: poses are a history, starting with unstressed joints)."""
    loads = pose_loads(vehicle, poses)
    q, y, c, z, t = _core.static_path_joints(
        vehicle.core, loads, _p_vector(vehicle, p), _e_vector(ext), _j_vector(ext)
    )
    return StaticResult(np.asarray(q), np.asarray(y), np.asarray(c), np.asarray(z), np.asarray(t))


def static_outputs_batch(
    vehicle: Vehicle,
    poses: np.ndarray,
    p_sets: np.ndarray,
    e_sets: np.ndarray | None = None,
    workers: int | None = None,
    j_sets: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Outputs y (k, n, 16) of the static path for k stiffness sets, in parallel on `workers`
    cores (default all). e_sets (k, 20): extensions per set; j_sets (k, 9): joint friction and
    play per set (rows of Extensions.joint_vector()). Returns y (NaN where a set failed), ok
    (k,), messages (k,)."""
    loads = pose_loads(vehicle, poses)
    p_sets = np.ascontiguousarray(p_sets, dtype=np.float64)
    if e_sets is not None:
        e_sets = np.ascontiguousarray(e_sets, dtype=np.float64)
    if j_sets is not None:
        j_sets = np.ascontiguousarray(j_sets, dtype=np.float64)
    y, ok, msgs = _core.static_path_batch_y(
        vehicle.core, loads, p_sets, e_sets, workers, j_sets=j_sets
    )
    return np.asarray(y), np.asarray(ok), list(msgs)


@dataclass
class StaticSensitivity:
    """Static path with total output derivatives: y (n, 16), dy_dp (n, 16, 10),
    dy_de (n, 16, 20) (e in the order of Extensions.vector), contact (n, 4); dy_dj
    (n, 16, 9) w.r.t. the joint array (Extensions.joint_vector order) when requested or when
    ext has joint effects, else None."""

    y: np.ndarray
    dy_dp: np.ndarray
    dy_de: np.ndarray
    contact: np.ndarray
    dy_dj: np.ndarray | None = None


def static_sensitivity(
    vehicle: Vehicle, poses: np.ndarray, p=None, ext=None, joint_derivatives: bool = False
) -> StaticSensitivity:
    """Static path and dy/dp, dy/de by the implicit-function theorem (flags held). With joint
    effects in ext, or joint_derivatives=True, also dy/dj, differentiated through the slip
    history of the friction (analytic; at zero friction or play the one-sided derivative, so a
    refit can start from zero)."""
    loads = pose_loads(vehicle, poses)
    j = _j_vector(ext)
    if j is None and not joint_derivatives:
        y, dp, de, c = _core.static_path_sensitivity(
            vehicle.core, loads, _p_vector(vehicle, p), _e_vector(ext)
        )
        return StaticSensitivity(np.asarray(y), np.asarray(dp), np.asarray(de), np.asarray(c))
    y, dp, de, dj, c = _core.static_path_joint_sensitivity(
        vehicle.core, loads, _p_vector(vehicle, p), _e_vector(ext), j
    )
    return StaticSensitivity(
        np.asarray(y), np.asarray(dp), np.asarray(de), np.asarray(c), np.asarray(dj)
    )


@dataclass
class DynamicResult:
    """A dynamic simulation at the output times: t (m,), x (m, 26), q (m, 13), y (m, 16),
    contact (m, 4), events (list of {"t", "outrigger", "kind"}), stats (integrator counters)."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    contact: np.ndarray
    events: list[dict]
    stats: dict

    @property
    def q(self) -> np.ndarray:
        return self.x[:, :13]


def simulate_dynamic(
    vehicle: Vehicle,
    t: np.ndarray,
    poses: np.ndarray,
    t_out: np.ndarray | None = None,
    p=None,
    ext=None,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    h_max: float = 1.0,
    load: np.ndarray | None = None,
) -> DynamicResult:
    """Integrate the equations of motion along a logged pose history (t (n,), poses (n, >=4)),
    starting from the static equilibrium at rest at t[0], with every outrigger lift-off and
    touch-down located as an event. `load` (n, 3) replaces the static load model by a
    tabulated u(t) (e.g. with the ladder mode). Outputs at t_out (default: t). Joint friction
    and play are static-only: an ext with them raises InputError."""
    t = np.ascontiguousarray(t, dtype=np.float64)
    poses = np.ascontiguousarray(np.asarray(poses, dtype=np.float64)[:, :4])
    t_out = t.copy() if t_out is None else np.ascontiguousarray(t_out, dtype=np.float64)
    if load is not None:
        load = np.ascontiguousarray(load, dtype=np.float64)
    x, y, c, events, stats = _core.simulate_dynamic(
        vehicle.core,
        t,
        poses,
        t_out,
        _p_vector(vehicle, p),
        _e_vector(ext),
        rtol,
        atol,
        h_max,
        load,
        joints=_j_vector(ext),
    )
    ev = [
        {"t": float(te), "outrigger": CORNERS[m], "kind": "liftoff" if lift else "touchdown"}
        for te, m, lift in events
    ]
    return DynamicResult(t_out, np.asarray(x), np.asarray(y), np.asarray(c), ev, dict(stats))
