"""Python face of the Rust core: vehicles, static paths and dynamic simulations of the model.

Units are SI throughout: lengths m, masses kg, forces N, moments N m, time s, stiffness N/m or
N m/rad. Every angle is in radians (the command line takes degrees, the Python API does not):
a pose is (theta (rad), alpha (rad), L (m), payload (kg)[, alpha_rate_cmd (rad/s)]). Every
function that takes poses checks them with `check_poses` (angles that look like degrees, and
poses outside the vehicle's ranges, raise PoseError).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeAlias

import numpy as np

from .. import _core
from ..errors import InputError
from ..io.recording import ALPHA_LIMIT, THETA_LIMIT, Recording
from ..names import CORNERS, EXT_LAYOUT, JOINT_LAYOUT, PARAM_NAMES

#: Slack at the ends of a vehicle's ranges: recordings log alpha to 1e-6 rad and L to 1e-4 m,
#: so a pose logged at a range end may read a rounding step beyond it.
ALPHA_TOL = 1e-5  # rad
LENGTH_TOL = 1e-3  # m


#: Stiffness as every function takes it: None (the vehicle's nominal), {name: value} over the
#: nominal, or the 10 values in PARAM_NAMES order (N m/rad, N/m).
Stiffness: TypeAlias = "np.ndarray | Sequence[float] | Mapping[str, float] | None"
#: Model extensions: an Extensions, the core's vector e itself (NE,), or None (the nominal model).
ExtensionsArg: TypeAlias = "Extensions | np.ndarray | Sequence[float] | None"
#: One pose: theta (rad), alpha (rad), L (m), payload (kg).
PoseArg: TypeAlias = "Sequence[float] | np.ndarray"
Pose4: TypeAlias = "tuple[float, float, float, float]"
#: Poses (n, >= 4) or one pose: theta (rad), alpha (rad), L (m), payload (kg)[, ...].
Poses: TypeAlias = "np.ndarray | Sequence[Sequence[float]] | Sequence[float]"


class PoseError(InputError):
    """A pose that cannot be simulated: angles in degrees where radians are expected, or a ladder
    elevation, length or payload outside the vehicle's ranges; the message names the pose row
    (poses[r]), the value and the range with the vehicle file's keys."""


class Vehicle:
    """A parsed, validated vehicle file (MODEL.md sec. 1), ready for the core.

    nominal_p: the 10 stiffnesses in PARAM_NAMES order (kL, kT, kB in N m/rad; kG, kWR, kWF in
    N/m); ladder, sensors, damping: the vehicle file's tables in SI units with angles in rad
    (keys ending _deg in the file are converted and lose the suffix: elevation_min, ... in rad;
    length_min, length_max in m; masses in kg)."""

    def __init__(self, core: _core.Vehicle, path: Path | None = None):
        self.core = core
        self.path = path
        self.name: str = core.name
        self.description: str = core.description
        self.nominal_p: np.ndarray = np.asarray(core.nominal_p, dtype=np.float64)
        self.ladder: dict[str, Any] = dict(core.ladder)
        self.sensors: dict[str, Any] = dict(core.sensors)
        self.damping: dict[str, Any] = dict(core.damping)

    def contact_points(self) -> np.ndarray:
        """(8, 3) contact points (m) at q = 0: outrigger feet RR RL FR FL, then the four tyres."""
        return np.asarray(self.core.contact_points())

    def __repr__(self) -> str:
        return f"Vehicle({self.name!r}, path={str(self.path)!r})"


def load_vehicle(path: str | os.PathLike[str]) -> Vehicle:
    """Read and validate a vehicle TOML file (SI units, angles in deg where the key ends in _deg);
    raises VehicleError naming the file and the key."""
    p = Path(path)
    return Vehicle(_core.Vehicle.from_path(str(p)), p)


@dataclass
class Extensions:
    """Model extensions beyond MODEL.md (all neutral by default), the core's vector e.

    ground_outrigger/ground_wheel: ground height (m) under each plate / tyre, which shifts the
    compression (setup offset, ground step, slope); kG_factor: ground stiffness factor under
    each plate; joint_k3 (N m/rad^3) and tyre_k3 (N/m^3): cubic stiffening; hinge_factor: each
    outrigger's factor on the hinge stiffness kL; tyre_factor: each tyre's factor on its axle's
    kWR or kWF, about the preloaded state (FW0 unchanged); hinge_damping_factor,
    ground_damping_factor: each outrigger's factor on the hinge damping dL and on the ground
    damping dG under its plate; tyre_damping_factor: each tyre's factor on its axle's dWR or dWF
    (the dampings act in dynamic runs only).

    Joint effects of the outriggers RR RL FR FL (static paths and single dynamic runs, not the
    dynamic batch; the core's joint array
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
    hinge_factor: np.ndarray = field(default_factory=lambda: np.ones(4))
    tyre_factor: np.ndarray = field(default_factory=lambda: np.ones(4))
    hinge_damping_factor: np.ndarray = field(default_factory=lambda: np.ones(4))
    ground_damping_factor: np.ndarray = field(default_factory=lambda: np.ones(4))
    tyre_damping_factor: np.ndarray = field(default_factory=lambda: np.ones(4))
    friction_torque: np.ndarray = field(default_factory=lambda: np.zeros(4))
    stick_stiffness: float = 2e8
    play: np.ndarray = field(default_factory=lambda: np.zeros(4))

    def vector(self) -> np.ndarray:
        """(40,) core vector e (docs/CONTRACT.md): ground_outrigger (m) x4, ground_wheel (m)
        x4, kG_factor x4, joint_k3 (N m/rad^3) x4, tyre_k3 (N/m^3) x4, hinge_factor x4,
        tyre_factor x4, hinge_damping_factor x4, ground_damping_factor x4,
        tyre_damping_factor x4."""
        e = np.concatenate(
            [np.asarray(getattr(self, name), dtype=np.float64).reshape(-1) for name in EXT_LAYOUT]
        )
        if e.shape != (_core.NE,):
            raise InputError(f"extensions must give 4 values per field, got {e.shape[0]} in all")
        return e

    def joint_vector(self) -> np.ndarray:
        """(9,) joint array of the core: friction_torque x4, stick_stiffness, play x4."""
        j = np.concatenate(
            [np.asarray(getattr(self, name), dtype=np.float64).reshape(-1) for name in JOINT_LAYOUT]
        )
        if j.shape != (_core.NJ,):
            raise InputError("friction_torque and play must give 4 values each")
        return j

    def has_joint_effects(self) -> bool:
        """Any joint friction or play set (the statics then carry the slip history)."""
        return bool(np.any(np.asarray(self.friction_torque) != 0.0)) or bool(
            np.any(np.asarray(self.play) != 0.0)
        )


def p_vector(vehicle: Vehicle, p: Stiffness) -> np.ndarray:
    """The stiffness vector (10,) the core takes: the nominal one for None, {name: value} over
    the nominal one, or an array in PARAM_NAMES order."""
    if p is None:
        return vehicle.nominal_p.copy()
    if isinstance(p, dict):
        out = vehicle.nominal_p.copy()
        for k, v in p.items():
            if k not in PARAM_NAMES:
                raise InputError(f"unknown parameter {k!r} (expected one of {PARAM_NAMES})")
            out[PARAM_NAMES.index(k)] = float(v)
        return out
    out = np.ascontiguousarray(p, dtype=np.float64)
    if out.shape != (10,):
        raise InputError(f"p must have shape (10,), got {out.shape}")
    return out


def e_vector(ext: ExtensionsArg) -> np.ndarray | None:
    """The core's extension vector e (NE,) of an Extensions (or an array), None for none."""
    if ext is None:
        return None
    if isinstance(ext, Extensions):
        return ext.vector()
    return np.ascontiguousarray(ext, dtype=np.float64)


def j_vector(ext: ExtensionsArg) -> np.ndarray | None:
    """Joint array (9,) of an Extensions with joint effects, else None."""
    if isinstance(ext, Extensions) and ext.has_joint_effects():
        return ext.joint_vector()
    return None


def poses_from_recording(rec: Recording) -> np.ndarray:
    """(n, 5) pose history of a recording: theta (rad), alpha (rad), L (m), payload (kg),
    alpha_rate_cmd (rad/s)."""
    return np.column_stack([rec.theta, rec.alpha, rec.L, rec.payload, rec.alpha_rate_cmd]).astype(
        np.float64
    )


def _vehicle_file(vehicle: Vehicle) -> str:
    return Path(vehicle.path).name if vehicle.path is not None else f"vehicle {vehicle.name!r}"


def _span(lo: float, hi: float) -> str:
    return f"{lo:g}-{hi:g}" if lo >= 0 else f"{lo:g} to {hi:g}"


def check_poses(vehicle: Vehicle, poses: Poses, where: str | None = None) -> np.ndarray:
    """The one pose check of the package: poses (n, >= 4) as (theta (rad), alpha (rad), L (m),
    payload (kg), ...) must be finite, in radians, and inside the vehicle's ranges (alpha within
    [ladder] elevation_min_deg .. elevation_max_deg, L within length_min .. length_max, payload
    >= 0; ALPHA_TOL, LENGTH_TOL of slack at the ends). Angles in degrees are recognised by the
    recording reader's rule (|theta| > THETA_LIMIT or |alpha| > ALPHA_LIMIT, ladder_fast.recording).
    Returns the first four columns as a contiguous float64 (n, 4) array; raises PoseError naming
    the row (poses[r], when n > 1), the value and the range. `where` prefixes the message (a
    file, an option)."""
    pre = f"{where}: " if where else ""
    try:
        arr = np.asarray(poses, dtype=np.float64)
    except (TypeError, ValueError):
        raise PoseError(f"{pre}poses must be numbers (theta, alpha, L, payload)") from None
    if arr.ndim != 2 or arr.shape[1] < 4:
        raise PoseError(
            f"{pre}poses must be an (n, >= 4) array of rows (theta rad, alpha rad, L m, "
            f"payload kg), got shape {arr.shape}"
        )
    arr = np.ascontiguousarray(arr[:, :4])
    if arr.size == 0:
        return arr

    def row(r: int) -> str:
        return f"{pre}poses[{r}]: " if len(arr) > 1 else pre

    bad = np.flatnonzero(~np.isfinite(arr).all(axis=1))
    if bad.size:
        r = int(bad[0])
        raise PoseError(f"{row(r)}{arr[r].tolist()} is not finite")
    for col, limit, name in ((0, THETA_LIMIT, "theta"), (1, ALPHA_LIMIT, "alpha")):
        bad = np.flatnonzero(np.abs(arr[:, col]) > limit)
        if bad.size:
            r = int(bad[0])
            raise PoseError(
                f"{row(r)}{name} = {arr[r, col]:g} is beyond +-{limit:.3g} rad: the angles look "
                "like degrees; the Python API takes radians (convert with np.radians)"
            )
    lad = vehicle.ladder
    src = _vehicle_file(vehicle)
    a_lo, a_hi = float(lad["elevation_min"]), float(lad["elevation_max"])
    bad = np.flatnonzero((arr[:, 1] < a_lo - ALPHA_TOL) | (arr[:, 1] > a_hi + ALPHA_TOL))
    if bad.size:
        r = int(bad[0])
        raise PoseError(
            f"{row(r)}alpha = {math.degrees(arr[r, 1]):g} deg ({arr[r, 1]:g} rad) outside the "
            f"vehicle's range {_span(math.degrees(a_lo), math.degrees(a_hi))} deg ({src} [ladder] "
            "elevation_min_deg/elevation_max_deg)"
        )
    l_lo, l_hi = float(lad["length_min"]), float(lad["length_max"])
    bad = np.flatnonzero((arr[:, 2] < l_lo - LENGTH_TOL) | (arr[:, 2] > l_hi + LENGTH_TOL))
    if bad.size:
        r = int(bad[0])
        raise PoseError(
            f"{row(r)}L = {arr[r, 2]:g} m outside the vehicle's range {_span(l_lo, l_hi)} m "
            f"({src} [ladder] length_min/length_max)"
        )
    bad = np.flatnonzero(arr[:, 3] < 0)
    if bad.size:
        r = int(bad[0])
        raise PoseError(f"{row(r)}payload = {arr[r, 3]:g} kg must be >= 0")
    return arr


def pose_loads(vehicle: Vehicle, poses: np.ndarray) -> np.ndarray:
    """Loads u = [Fz (N), Mx (N m), My (N m)] (n, 3) of poses (n, >= 4: theta (rad), alpha
    (rad), L (m), payload (kg)) by the load model of MODEL.md sec. 6; poses are checked by
    `check_poses`."""
    return np.asarray(_core.pose_loads(vehicle.core, check_poses(vehicle, poses)))


@dataclass
class StaticResult:
    """Static equilibria along a path: q (n, 13) (m and rad, Q_NAMES), y (n, 16) (forces FO_*,
    FW_* in N, inclinations phi*, psi* in rad; Y_NAMES), contact (n, 4) bool; slip (n, 4)
    (rad) of the joint friction elements after each pose and friction_torque (n, 4) (N m, the
    torque T each friction element carries, |T| <= Tf, acting as -T on dbeta; 0 without)."""

    q: np.ndarray
    y: np.ndarray
    contact: np.ndarray
    slip: np.ndarray | None = None
    friction_torque: np.ndarray | None = None


def _e_rows(ext_rows: Any, n: int) -> np.ndarray | None:
    """Per-pose extension vectors (n, NE) for the core, or None."""
    if ext_rows is None:
        return None
    rows = np.ascontiguousarray(ext_rows, dtype=np.float64)
    if rows.ndim != 2 or rows.shape != (n, _core.NE):
        raise InputError(
            f"ext_rows must have shape ({n}, {_core.NE}) (one extension vector per pose), "
            f"got {rows.shape}"
        )
    return rows


def simulate_static(
    vehicle: Vehicle,
    poses: np.ndarray,
    p: Stiffness = None,
    ext: ExtensionsArg = None,
    ext_rows: Any = None,
) -> StaticResult:
    """Static equilibrium at every pose (n, >= 4: theta (rad), alpha (rad), L (m), payload
    (kg)), warm-started along the path; joint friction (Extensions.friction_torque) carries its
    slip from one pose to the next (path order matters: poses are a history, starting with
    unstressed joints). p: 10 stiffnesses (N m/rad for kL, kT*, kB*; N/m for kG, kWR, kWF) as an
    array in PARAM_NAMES order or {name: value} over the nominal ones (default the vehicle
    file's); ext: Extensions. ext_rows (n, NE): the core vector e of each pose instead of
    ext's (a set-up that changes during the test; ext still gives the joint effects). Poses
    are checked by `check_poses` (PoseError for degrees or values outside the vehicle's
    ranges)."""
    # The core computes the poses' loads itself (no round trip of the loads).
    poses = check_poses(vehicle, poses)
    path = _core.static_path_joints(
        vehicle.core,
        poses,
        p_vector(vehicle, p),
        e_vector(ext),
        j_vector(ext),
        e_rows=_e_rows(ext_rows, len(poses)),
    )
    return StaticResult(path.q, path.y, path.contact, path.slip, path.friction_torque)


def static_outputs_batch(
    vehicle: Vehicle,
    poses: np.ndarray,
    p_sets: np.ndarray,
    e_sets: np.ndarray | None = None,
    workers: int | None = None,
    j_sets: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Outputs y (k, n, 16) (N, rad) of the static path through poses (n, >= 4: theta (rad),
    alpha (rad), L (m), payload (kg); checked by `check_poses`) for k stiffness sets p_sets
    (k, 10) (N m/rad, N/m), in parallel on `workers` cores (default all). e_sets (k, NE = 40):
    extensions per set (Extensions.vector order: m, factor, N m/rad^3, N/m^3); j_sets (k, 9):
    joint friction (N m), stick stiffness (N m/rad) and play (rad) per set (rows of
    Extensions.joint_vector()). Returns y (NaN where a set failed), ok (k,), messages (k,)."""
    # The core computes the poses' loads itself (no round trip of the loads).
    poses = check_poses(vehicle, poses)
    p_sets = np.ascontiguousarray(p_sets, dtype=np.float64)
    if e_sets is not None:
        e_sets = np.ascontiguousarray(e_sets, dtype=np.float64)
    if j_sets is not None:
        j_sets = np.ascontiguousarray(j_sets, dtype=np.float64)
    batch = _core.static_path_batch_y(vehicle.core, poses, p_sets, e_sets, workers, j_sets=j_sets)
    return batch.y, batch.ok, batch.messages


@dataclass
class StaticSensitivity:
    """Static path with total output derivatives (in the units of y, N or rad, per unit of p,
    e, j): y (n, 16), dy_dp (n, 16, 10),
    dy_de (n, 16, 40) (e in the order of Extensions.vector), contact (n, 4); dy_dj
    (n, 16, 9) w.r.t. the joint array (Extensions.joint_vector order) when requested or when
    ext has joint effects, else None."""

    y: np.ndarray
    dy_dp: np.ndarray
    dy_de: np.ndarray
    contact: np.ndarray
    dy_dj: np.ndarray | None = None


def static_sensitivity(
    vehicle: Vehicle,
    poses: np.ndarray,
    p: Stiffness = None,
    ext: ExtensionsArg = None,
    joint_derivatives: bool = False,
    ext_rows: Any = None,
) -> StaticSensitivity:
    """Static path through poses (n, >= 4: theta (rad), alpha (rad), L (m), payload (kg);
    checked by `check_poses`) and dy/dp, dy/de by the implicit-function theorem (flags held);
    p, ext as in `simulate_static`. With joint
    effects in ext, or joint_derivatives=True, also dy/dj, differentiated through the slip
    history of the friction (analytic; at zero friction or play the one-sided derivative, so a
    refit can start from zero). ext_rows as in `simulate_static` (dy/de is then per pose)."""
    # The core computes the poses' loads itself (no round trip of the loads).
    poses = check_poses(vehicle, poses)
    rows = _e_rows(ext_rows, len(poses))
    j = j_vector(ext)
    if j is None and not joint_derivatives:
        s = _core.static_path_sensitivity(
            vehicle.core, poses, p_vector(vehicle, p), e_vector(ext), e_rows=rows
        )
    else:
        s = _core.static_path_joint_sensitivity(
            vehicle.core, poses, p_vector(vehicle, p), e_vector(ext), j, e_rows=rows
        )
    return StaticSensitivity(s.y, s.dy_dp, s.dy_de, s.contact, s.dy_dj)


def event_dicts(events: Sequence[_core.ContactEvent]) -> list[dict[str, Any]]:
    """The core's contact events as {"t" (s), "outrigger" (RR RL FR FL), "kind" ("liftoff" or
    "touchdown")}, the form every result of the package carries."""
    return [
        {
            "t": e.t,
            "outrigger": CORNERS[e.outrigger],
            "kind": "liftoff" if e.liftoff else "touchdown",
        }
        for e in events
    ]


#: The integrator's counters in the order of a result's `stats` dict.
STATS_FIELDS = (
    "steps",
    "rejected",
    "rhs_evals",
    "jac_evals",
    "lu_decomps",
    "events",
    "event_steps",
    "joint_events",
)


def stats_dict(stats: _core.IntegratorStats) -> dict[str, Any]:
    """The core's counters as the `stats` dict of a result ({name: count}, STATS_FIELDS)."""
    return {name: getattr(stats, name) for name in STATS_FIELDS}


@dataclass
class DynamicResult:
    """A dynamic simulation at the output times: t (m,) (s), x (m, 26) (q in m and rad, then
    qdot in m/s and rad/s), q (m, 13), y (m, 16) (N, rad), contact (m, 4), events (list of
    {"t" (s), "outrigger", "kind"}), stats (integrator counters)."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    contact: np.ndarray
    events: list[dict[str, Any]]
    stats: dict[str, Any]

    @property
    def q(self) -> np.ndarray:
        """(m, 13) coordinates (m and rad, Q_NAMES order)."""
        return self.x[:, :13]


def simulate_dynamic(
    vehicle: Vehicle,
    t: np.ndarray,
    poses: np.ndarray,
    t_out: np.ndarray | None = None,
    p: Stiffness = None,
    ext: ExtensionsArg = None,
    rtol: float = 1e-5,
    atol: float = 3e-9,
    h_max: float = 1.0,
    load: np.ndarray | None = None,
) -> DynamicResult:
    """Integrate the equations of motion along a logged pose history (t (n,) in s, poses
    (n, >= 4): theta (rad), alpha (rad), L (m), payload (kg); checked by `check_poses`),
    starting from the static equilibrium at rest at t[0], with every outrigger lift-off and
    touch-down located as an event. `load` (n, 3) replaces the static load model by a
    tabulated u(t) = [Fz (N), Mx (N m), My (N m)] (e.g. with the ladder mode). Outputs at t_out
    (s, default: t); rtol, atol: integrator tolerances, h_max (s): largest step; p, ext as in
    `simulate_static`. Joint friction and play of `ext` are carried by the integrator: the
    stick / slip of each joint and the ends of its play are located events (the start's slip
    is that of the static path's first equilibrium; `stats["joint_events"]` counts them). The
    default tolerances keep the same contact events and every output within
    0.08 sensor sigma of a run at rtol 1e-9 on the bundled sweep and impulse
    (tests/test_dynamic_accuracy.py; README decisions and known limits)."""
    t = np.ascontiguousarray(t, dtype=np.float64)
    poses = check_poses(vehicle, poses)
    t_out = t.copy() if t_out is None else np.ascontiguousarray(t_out, dtype=np.float64)
    if load is not None:
        load = np.ascontiguousarray(load, dtype=np.float64)
    run = _core.simulate_dynamic(
        vehicle.core,
        t,
        poses,
        t_out,
        p_vector(vehicle, p),
        e_vector(ext),
        rtol,
        atol,
        h_max,
        load,
        joints=j_vector(ext),
    )
    return dynamic_result(t_out, run)


def dynamic_result(t_out: np.ndarray, run: _core.ChassisRun) -> DynamicResult:
    """The DynamicResult of a chassis run of the core at the output times t_out."""
    return DynamicResult(
        t_out, run.x, run.y, run.contact, event_dicts(run.events), stats_dict(run.stats)
    )


def simulate_dynamic_batch(
    vehicle: Vehicle,
    t: Any,
    poses: Any,
    t_out: Any = None,
    p: Any = None,
    ext: Any = None,
    rtol: float = 1e-5,
    atol: float = 3e-9,
    h_max: float = 1.0,
    workers: int | None = None,
) -> list[tuple[str, DynamicResult | None]]:
    """Many `simulate_dynamic` runs at once, in parallel on all cores (`workers` threads if
    given) with the GIL released. Each of t, poses, t_out, p and ext is either one value shared by
    every run (as `simulate_dynamic` takes it) or a list with one entry per run (p also an (k, 10)
    array, one stiffness set a row; poses also an (k, n, >= 4) array); the lists must have the
    same length k, the number of runs. Returns one (status, result) per run, in order: ("ok",
    DynamicResult) as `simulate_dynamic` returns it, or (the error message, None): a bad run
    (its poses, p or ext, no start equilibrium, an integrator failure) fails alone."""
    per_run = {
        "t": isinstance(t, list | tuple),
        "poses": isinstance(poses, list | tuple) or np.ndim(poses) == 3,
        "t_out": isinstance(t_out, list | tuple),
        "p": isinstance(p, list | tuple) or (p is not None and np.ndim(p) == 2),
        "ext": isinstance(ext, list | tuple),
    }
    args = {"t": t, "poses": poses, "t_out": t_out, "p": p, "ext": ext}
    sizes = {k: len(args[k]) for k, many in per_run.items() if many}
    if len(set(sizes.values())) > 1:
        raise InputError(f"per-run lists of different lengths: {sizes}")
    k = next(iter(sizes.values()), 1)

    def entry(name: str, i: int) -> Any:
        return args[name][i] if per_run[name] else args[name]

    runs: list[tuple[Any, ...] | str] = []
    for i in range(k):
        try:
            ti = np.ascontiguousarray(entry("t", i), dtype=np.float64)
            to = entry("t_out", i)
            e = entry("ext", i)
            if j_vector(e) is not None:
                raise InputError(
                    "joint friction and play are not supported in the dynamic batch (ext of this "
                    "run): use simulate_dynamic"
                )
            runs.append(
                (
                    ti,
                    check_poses(vehicle, entry("poses", i)),
                    ti.copy() if to is None else np.ascontiguousarray(to, dtype=np.float64),
                    p_vector(vehicle, entry("p", i)),
                    e_vector(e),
                )
            )
        except (InputError, ValueError, TypeError) as err:
            runs.append(str(err))
    ok = [r for r in runs if isinstance(r, tuple)]
    done = iter(
        _core.simulate_dynamic_batch(
            vehicle.core,
            [r[0] for r in ok],
            [r[1] for r in ok],
            [r[2] for r in ok],
            [r[3] for r in ok],
            [r[4] for r in ok],
            rtol,
            atol,
            h_max,
            workers,
        )
    )
    out: list[tuple[str, DynamicResult | None]] = []
    for r in runs:
        if isinstance(r, str):
            out.append((r, None))
            continue
        item = next(done)
        if isinstance(item, str):
            out.append((item, None))
        else:
            out.append(("ok", dynamic_result(r[2], item)))
    return out
