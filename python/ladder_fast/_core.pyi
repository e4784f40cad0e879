"""Type stub of the native module ladder_fast._core (Rust, pyo3); checked by mypy stubtest in CI."""

from typing import final

import numpy as np
import numpy.typing as npt

# The native module raises the classes of ladder_fast.errors (no classes of its own).
from ladder_fast.errors import InputError as InputError
from ladder_fast.errors import LadderError as LadderError
from ladder_fast.errors import SimulationError as SimulationError
from ladder_fast.errors import VehicleError as VehicleError

__all__ = [
    "BisectedLiftoff",
    "CORNERS",
    "ChassisRun",
    "ContactEvent",
    "CriticalLoad",
    "CriticalLoadBatch",
    "E_FIELDS",
    "InputError",
    "IntegratorStats",
    "JOINT_PARAM_NAMES",
    "LIFTOFF_STATUS",
    "LadderError",
    "LadderHistory",
    "LadderLinearisation",
    "Linearisation",
    "ManeuverHistory",
    "ManeuverRun",
    "NE",
    "NJ",
    "NX_LADDER",
    "PARAM_NAMES",
    "PathSensitivity",
    "Q_NAMES",
    "SimulationError",
    "StateEvaluation",
    "StaticPath",
    "StaticPathBatch",
    "Vehicle",
    "VehicleError",
    "Y_NAMES",
    "__version__",
    "critical_load",
    "critical_load_batch",
    "evaluate_state",
    "horizontal_mode_frequency",
    "ladder_coupling_row",
    "ladder_history",
    "ladder_mode_frequency",
    "liftoff_bisection",
    "linearise",
    "linearise_ladder",
    "maneuver_history",
    "pose_loads",
    "simulate_dynamic",
    "simulate_dynamic_batch",
    "simulate_free",
    "simulate_ladder",
    "simulate_load_table",
    "simulate_maneuver",
    "static_path",
    "static_path_batch_y",
    "static_path_joint_sensitivity",
    "static_path_joints",
    "static_path_sensitivity",
]

__version__: str
PARAM_NAMES: list[str]
Q_NAMES: list[str]
Y_NAMES: list[str]
CORNERS: list[str]
NE: int
E_FIELDS: list[tuple[str, int, int]]
NJ: int
JOINT_PARAM_NAMES: list[str]

# A panic in the core becomes SimulationError; Ctrl-C during a call raises KeyboardInterrupt
# within ~0.1 s.

# Time axes (t, t_out, t_cmd) of every function: finite, t and t_cmd strictly increasing (t of a
# pose history or load table at least 2 samples), t_out sorted and not before the start; at most
# 1,000,000 samples each and at most 10,000 s from the start to the last time. Anything else is
# an InputError naming the argument and the limit.

@final
class Vehicle:
    @staticmethod
    def from_path(path: str) -> Vehicle: ...
    @staticmethod
    def from_toml_str(text: str, source: str) -> Vehicle: ...
    @property
    def name(self) -> str: ...
    @property
    def description(self) -> str: ...
    @property
    def source(self) -> str: ...
    @property
    def nominal_p(self) -> npt.NDArray[np.float64]: ...
    @property
    def ladder(self) -> dict[str, float]: ...
    @property
    def sensors(self) -> dict[str, float]: ...
    @property
    def damping(self) -> dict[str, float]: ...
    def contact_points(self) -> npt.NDArray[np.float64]: ...

# Result classes: frozen (every field read-only), arrays as numpy arrays.

@final
class ContactEvent:
    """An outrigger (0..3 RR RL FR FL) lifting off (liftoff True) or touching down at t (s)."""
    @property
    def t(self) -> float: ...
    @property
    def outrigger(self) -> int: ...
    @property
    def liftoff(self) -> bool: ...

@final
class IntegratorStats:
    """The counters of one integration."""
    @property
    def steps(self) -> int: ...
    @property
    def rejected(self) -> int: ...
    @property
    def rhs_evals(self) -> int: ...
    @property
    def jac_evals(self) -> int: ...
    @property
    def lu_decomps(self) -> int: ...
    @property
    def events(self) -> int: ...
    @property
    def event_steps(self) -> int: ...
    @property
    def joint_events(self) -> int: ...

@final
class ChassisRun:
    """x (m, 26) (m, 30 with the drive and the ladder mode), y (m, 16), contact (m, 4) at the
    output times, the contact events, the counters; u (m, 3) where the run computes the load."""
    @property
    def x(self) -> npt.NDArray[np.float64]: ...
    @property
    def y(self) -> npt.NDArray[np.float64]: ...
    @property
    def contact(self) -> npt.NDArray[np.bool_]: ...
    @property
    def events(self) -> list[ContactEvent]: ...
    @property
    def stats(self) -> IntegratorStats: ...
    @property
    def u(self) -> npt.NDArray[np.float64] | None: ...

@final
class StaticPath:
    """q (n, 13), y (n, 16), contact (n, 4), slip (n, 4) rad, friction_torque (n, 4) N m."""
    @property
    def q(self) -> npt.NDArray[np.float64]: ...
    @property
    def y(self) -> npt.NDArray[np.float64]: ...
    @property
    def contact(self) -> npt.NDArray[np.bool_]: ...
    @property
    def slip(self) -> npt.NDArray[np.float64]: ...
    @property
    def friction_torque(self) -> npt.NDArray[np.float64]: ...

@final
class StaticPathBatch:
    """y (k, n, 16) (NaN where a set failed), ok (k,), messages (k, "" where ok)."""
    @property
    def y(self) -> npt.NDArray[np.float64]: ...
    @property
    def ok(self) -> npt.NDArray[np.bool_]: ...
    @property
    def messages(self) -> list[str]: ...

@final
class PathSensitivity:
    """y (n, 16), dy_dp (n, 16, 10), dy_de (n, 16, NE), contact (n, 4), dy_dj (n, 16, 9) or None."""
    @property
    def y(self) -> npt.NDArray[np.float64]: ...
    @property
    def dy_dp(self) -> npt.NDArray[np.float64]: ...
    @property
    def dy_de(self) -> npt.NDArray[np.float64]: ...
    @property
    def contact(self) -> npt.NDArray[np.bool_]: ...
    @property
    def dy_dj(self) -> npt.NDArray[np.float64] | None: ...

@final
class StateEvaluation:
    """M (13, 13), xdot (26), y (16), dy_dp (16, 10), dxdot_dp (26, 10), T and V (J)."""
    @property
    def M(self) -> npt.NDArray[np.float64]: ...
    @property
    def xdot(self) -> npt.NDArray[np.float64]: ...
    @property
    def y(self) -> npt.NDArray[np.float64]: ...
    @property
    def dy_dp(self) -> npt.NDArray[np.float64]: ...
    @property
    def dxdot_dp(self) -> npt.NDArray[np.float64]: ...
    @property
    def T(self) -> float: ...
    @property
    def V(self) -> float: ...

@final
class CriticalLoad:
    """status, outrigger (0..3 or None), L_crit (m), M_crit (N m), q (13), steps,
    newton_iterations, message (None unless failed)."""
    @property
    def status(self) -> str: ...
    @property
    def outrigger(self) -> int | None: ...
    @property
    def L_crit(self) -> float: ...
    @property
    def M_crit(self) -> float: ...
    @property
    def q(self) -> npt.NDArray[np.float64]: ...
    @property
    def steps(self) -> int: ...
    @property
    def newton_iterations(self) -> int: ...
    @property
    def message(self) -> str | None: ...

@final
class CriticalLoadBatch:
    """status (n,) int8 into LIFTOFF_STATUS, outrigger (n,) int8 (-1 none), L_crit, M_crit (n,),
    failures [(index, message)]."""
    @property
    def status(self) -> npt.NDArray[np.int8]: ...
    @property
    def outrigger(self) -> npt.NDArray[np.int8]: ...
    @property
    def L_crit(self) -> npt.NDArray[np.float64]: ...
    @property
    def M_crit(self) -> npt.NDArray[np.float64]: ...
    @property
    def failures(self) -> list[tuple[int, str]]: ...

@final
class BisectedLiftoff:
    """The first lift-off on the static path by bisection: L_crit (m), outrigger (0..3)."""
    @property
    def L_crit(self) -> float: ...
    @property
    def outrigger(self) -> int: ...

@final
class LadderHistory:
    """The drive and the ladder mode at n times (alpha ... strain (n,), u (n, 3)), the mode's
    frequency and the elevation command's changes (s)."""
    @property
    def alpha(self) -> npt.NDArray[np.float64]: ...
    @property
    def alphadot(self) -> npt.NDArray[np.float64]: ...
    @property
    def alphaddot(self) -> npt.NDArray[np.float64]: ...
    @property
    def eta(self) -> npt.NDArray[np.float64]: ...
    @property
    def etadot(self) -> npt.NDArray[np.float64]: ...
    @property
    def a_perp(self) -> npt.NDArray[np.float64]: ...
    @property
    def strain(self) -> npt.NDArray[np.float64]: ...
    @property
    def u(self) -> npt.NDArray[np.float64]: ...
    @property
    def freq_hz(self) -> float: ...
    @property
    def changes(self) -> list[float]: ...

@final
class Linearisation:
    """q (13), contact (4), y (16), M, K, D (13, 13), dr_du (13, 3), dy_dq, dy_dqd (16, 13)."""
    @property
    def q(self) -> npt.NDArray[np.float64]: ...
    @property
    def contact(self) -> list[bool]: ...
    @property
    def y(self) -> npt.NDArray[np.float64]: ...
    @property
    def M(self) -> npt.NDArray[np.float64]: ...
    @property
    def K(self) -> npt.NDArray[np.float64]: ...
    @property
    def D(self) -> npt.NDArray[np.float64]: ...
    @property
    def dr_du(self) -> npt.NDArray[np.float64]: ...
    @property
    def dy_dq(self) -> npt.NDArray[np.float64]: ...
    @property
    def dy_dqd(self) -> npt.NDArray[np.float64]: ...

@final
class LadderLinearisation:
    """chassis (Linearisation), A (30, 30), B (30,), C (17, 30), freq_hz."""
    @property
    def chassis(self) -> Linearisation: ...
    @property
    def A(self) -> npt.NDArray[np.float64]: ...
    @property
    def B(self) -> npt.NDArray[np.float64]: ...
    @property
    def C(self) -> npt.NDArray[np.float64]: ...
    @property
    def freq_hz(self) -> float: ...

@final
class ManeuverHistory:
    """The ladder side of a maneuver at n times, the slewing moments, u (n, 3), kinks (s) and
    the horizontal mode's frequency (Hz)."""
    @property
    def alpha(self) -> npt.NDArray[np.float64]: ...
    @property
    def alphadot(self) -> npt.NDArray[np.float64]: ...
    @property
    def alphaddot(self) -> npt.NDArray[np.float64]: ...
    @property
    def eta(self) -> npt.NDArray[np.float64]: ...
    @property
    def etadot(self) -> npt.NDArray[np.float64]: ...
    @property
    def theta(self) -> npt.NDArray[np.float64]: ...
    @property
    def thetadot(self) -> npt.NDArray[np.float64]: ...
    @property
    def thetaddot(self) -> npt.NDArray[np.float64]: ...
    @property
    def xi(self) -> npt.NDArray[np.float64]: ...
    @property
    def xidot(self) -> npt.NDArray[np.float64]: ...
    @property
    def xiddot(self) -> npt.NDArray[np.float64]: ...
    @property
    def tangential_moment(self) -> npt.NDArray[np.float64]: ...
    @property
    def mode_moment(self) -> npt.NDArray[np.float64]: ...
    @property
    def centrifugal_moment(self) -> npt.NDArray[np.float64]: ...
    @property
    def u(self) -> npt.NDArray[np.float64]: ...
    @property
    def kinks(self) -> list[float]: ...
    @property
    def horizontal_freq_hz(self) -> float: ...

@final
class ManeuverRun:
    """run (ChassisRun at t_out), history (ManeuverHistory at t_out), table_rows."""
    @property
    def run(self) -> ChassisRun: ...
    @property
    def history(self) -> ManeuverHistory: ...
    @property
    def table_rows(self) -> int: ...

def pose_loads(vehicle: Vehicle, poses: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
def static_path(
    vehicle: Vehicle,
    loads: npt.NDArray[np.float64],
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
    joints: npt.NDArray[np.float64] | None = None,
) -> StaticPath: ...
def static_path_joints(
    vehicle: Vehicle,
    loads: npt.NDArray[np.float64],
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
    joints: npt.NDArray[np.float64] | None = None,
    e_rows: npt.NDArray[np.float64] | None = None,
) -> StaticPath: ...
def static_path_batch_y(
    vehicle: Vehicle,
    loads: npt.NDArray[np.float64],
    p_sets: npt.NDArray[np.float64],
    e_sets: npt.NDArray[np.float64] | None = None,
    workers: int | None = None,
    j_sets: npt.NDArray[np.float64] | None = None,
) -> StaticPathBatch: ...
def evaluate_state(
    vehicle: Vehicle,
    x: npt.NDArray[np.float64],
    u: npt.NDArray[np.float64],
    contact: tuple[bool, bool, bool, bool] | list[bool],
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
) -> StateEvaluation: ...
def static_path_sensitivity(
    vehicle: Vehicle,
    loads: npt.NDArray[np.float64],
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
    joints: npt.NDArray[np.float64] | None = None,
    e_rows: npt.NDArray[np.float64] | None = None,
) -> PathSensitivity: ...
def static_path_joint_sensitivity(
    vehicle: Vehicle,
    loads: npt.NDArray[np.float64],
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
    joints: npt.NDArray[np.float64] | None = None,
    e_rows: npt.NDArray[np.float64] | None = None,
) -> PathSensitivity: ...
def simulate_dynamic(
    vehicle: Vehicle,
    t: npt.NDArray[np.float64],
    poses: npt.NDArray[np.float64],
    t_out: npt.NDArray[np.float64],
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
    rtol: float = 1e-5,
    atol: float = 3e-9,
    h_max: float = 1.0,
    load: npt.NDArray[np.float64] | None = None,
    joints: npt.NDArray[np.float64] | None = None,
) -> ChassisRun: ...
def simulate_dynamic_batch(
    vehicle: Vehicle,
    t: list[npt.NDArray[np.float64]],
    poses: list[npt.NDArray[np.float64]],
    t_out: list[npt.NDArray[np.float64]],
    p: list[npt.NDArray[np.float64] | None],
    e: list[npt.NDArray[np.float64] | None],
    rtol: float = 1e-5,
    atol: float = 3e-9,
    h_max: float = 1.0,
    workers: int | None = None,
) -> list[ChassisRun | str]: ...

# Lift-off (rust/ladder-py/src/liftoff.rs)
LIFTOFF_STATUS: list[str]

def critical_load(
    vehicle: Vehicle,
    theta: float,
    alpha: float,
    payload: float,
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
    length_range: tuple[float, float] | None = None,
    joints: npt.NDArray[np.float64] | None = None,
) -> CriticalLoad: ...
def critical_load_batch(
    vehicle: Vehicle,
    poses: npt.NDArray[np.float64],
    p_sets: npt.NDArray[np.float64] | None = None,
    e_sets: npt.NDArray[np.float64] | None = None,
    length_range: tuple[float, float] | None = None,
    workers: int | None = None,
) -> CriticalLoadBatch: ...
def liftoff_bisection(
    vehicle: Vehicle,
    theta: float,
    alpha: float,
    payload: float,
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
    length_range: tuple[float, float] | None = None,
    n_grid: int = 200,
    tol: float = 1e-11,
) -> BisectedLiftoff | None: ...

# Dynamic excitation: ladder mode, tabulated loads, linearisation (ladder-py/src/dynamics.rs)
NX_LADDER: int

def ladder_mode_frequency(vehicle: Vehicle, length: float) -> float: ...
def ladder_coupling_row(
    vehicle: Vehicle, theta: float, length: float, payload: float, alpha: float
) -> npt.NDArray[np.float64]: ...
def horizontal_mode_frequency(vehicle: Vehicle, length: float) -> float: ...
def maneuver_history(
    vehicle: Vehicle,
    theta0: float,
    length: float,
    payload: float,
    t_cmd: npt.NDArray[np.float64],
    rate_cmd: npt.NDArray[np.float64],
    slew_t: npt.NDArray[np.float64],
    slew_rate: npt.NDArray[np.float64],
    slew_accel: npt.NDArray[np.float64],
    alpha0: float,
    t: npt.NDArray[np.float64],
    with_modes: bool = True,
    t0: float | None = None,
) -> ManeuverHistory: ...
def simulate_maneuver(
    vehicle: Vehicle,
    theta0: float,
    length: float,
    payload: float,
    t_cmd: npt.NDArray[np.float64],
    rate_cmd: npt.NDArray[np.float64],
    slew_t: npt.NDArray[np.float64],
    slew_rate: npt.NDArray[np.float64],
    slew_accel: npt.NDArray[np.float64],
    alpha0: float,
    t_out: npt.NDArray[np.float64],
    t0: float | None = None,
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    h_max: float = 1.0,
    table_dt: float = 0.002,
    with_modes: bool = True,
    joints: npt.NDArray[np.float64] | None = None,
) -> ManeuverRun: ...
def ladder_history(
    vehicle: Vehicle,
    theta: float,
    length: float,
    payload: float,
    t_cmd: npt.NDArray[np.float64],
    rate_cmd: npt.NDArray[np.float64],
    alpha0: float,
    t: npt.NDArray[np.float64],
    with_mode: bool = True,
    t0: float | None = None,
    freq_hz: float | None = None,
) -> LadderHistory: ...
def simulate_load_table(
    vehicle: Vehicle,
    t: npt.NDArray[np.float64],
    load: npt.NDArray[np.float64],
    t_out: npt.NDArray[np.float64],
    tstops: npt.NDArray[np.float64] | None = None,
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    h_max: float = 1.0,
    joints: npt.NDArray[np.float64] | None = None,
) -> ChassisRun: ...
def simulate_ladder(
    vehicle: Vehicle,
    theta: float,
    length: float,
    payload: float,
    t_cmd: npt.NDArray[np.float64],
    rate_cmd: npt.NDArray[np.float64],
    alpha0: float,
    t_out: npt.NDArray[np.float64],
    coupling: str = "one-way",
    t0: float | None = None,
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    h_max: float = 1.0,
    freq_hz: float | None = None,
    joints: npt.NDArray[np.float64] | None = None,
) -> ChassisRun: ...
def linearise(
    vehicle: Vehicle,
    u: npt.NDArray[np.float64],
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
) -> Linearisation: ...
def linearise_ladder(
    vehicle: Vehicle,
    theta: float,
    length: float,
    payload: float,
    alpha0: float,
    coupling: str = "one-way",
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
    freq_hz: float | None = None,
) -> LadderLinearisation: ...
def simulate_free(
    vehicle: Vehicle,
    x0: npt.NDArray[np.float64],
    u: npt.NDArray[np.float64],
    t_out: npt.NDArray[np.float64],
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    h_max: float = 1.0,
) -> ChassisRun: ...
