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
    "CORNERS",
    "E_FIELDS",
    "InputError",
    "JOINT_PARAM_NAMES",
    "LIFTOFF_STATUS",
    "LadderError",
    "NE",
    "NJ",
    "NX_LADDER",
    "PARAM_NAMES",
    "Q_NAMES",
    "SimulationError",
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

def pose_loads(vehicle: Vehicle, poses: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
def static_path(
    vehicle: Vehicle,
    loads: npt.NDArray[np.float64],
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
    joints: npt.NDArray[np.float64] | None = None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.bool_]]: ...
def static_path_joints(
    vehicle: Vehicle,
    loads: npt.NDArray[np.float64],
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
    joints: npt.NDArray[np.float64] | None = None,
    e_rows: npt.NDArray[np.float64] | None = None,
) -> tuple[
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.bool_],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
]: ...
def static_path_batch_y(
    vehicle: Vehicle,
    loads: npt.NDArray[np.float64],
    p_sets: npt.NDArray[np.float64],
    e_sets: npt.NDArray[np.float64] | None = None,
    workers: int | None = None,
    j_sets: npt.NDArray[np.float64] | None = None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_], list[str]]: ...
def evaluate_state(
    vehicle: Vehicle,
    x: npt.NDArray[np.float64],
    u: npt.NDArray[np.float64],
    contact: tuple[bool, bool, bool, bool] | list[bool],
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
) -> dict[str, object]: ...
def static_path_sensitivity(
    vehicle: Vehicle,
    loads: npt.NDArray[np.float64],
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
    joints: npt.NDArray[np.float64] | None = None,
    e_rows: npt.NDArray[np.float64] | None = None,
) -> tuple[
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.bool_],
]: ...
def static_path_joint_sensitivity(
    vehicle: Vehicle,
    loads: npt.NDArray[np.float64],
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
    joints: npt.NDArray[np.float64] | None = None,
    e_rows: npt.NDArray[np.float64] | None = None,
) -> tuple[
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.bool_],
]: ...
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
) -> tuple[
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.bool_],
    list[tuple[float, int, bool]],
    dict[str, int],
]: ...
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
) -> list[
    tuple[
        str,
        tuple[
            npt.NDArray[np.float64],
            npt.NDArray[np.float64],
            npt.NDArray[np.bool_],
            list[tuple[float, int, bool]],
            dict[str, int],
        ]
        | None,
    ]
]: ...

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
) -> dict[str, object]: ...
def critical_load_batch(
    vehicle: Vehicle,
    poses: npt.NDArray[np.float64],
    p_sets: npt.NDArray[np.float64] | None = None,
    e_sets: npt.NDArray[np.float64] | None = None,
    length_range: tuple[float, float] | None = None,
    workers: int | None = None,
) -> tuple[
    npt.NDArray[np.int8],
    npt.NDArray[np.int8],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    list[tuple[int, str]],
]: ...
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
) -> tuple[float, int] | None: ...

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
) -> dict[str, object]: ...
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
) -> tuple[
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.bool_],
    list[tuple[float, int, bool]],
    dict[str, object],
    dict[str, object],
]: ...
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
) -> dict[str, object]: ...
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
) -> tuple[
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.bool_],
    list[tuple[float, int, bool]],
    dict[str, int],
]: ...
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
) -> tuple[
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.bool_],
    npt.NDArray[np.float64],
    list[tuple[float, int, bool]],
    dict[str, int],
]: ...
def linearise(
    vehicle: Vehicle,
    u: npt.NDArray[np.float64],
    p: npt.NDArray[np.float64] | None = None,
    e: npt.NDArray[np.float64] | None = None,
) -> dict[str, object]: ...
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
) -> dict[str, object]: ...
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
) -> tuple[
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.bool_],
    list[tuple[float, int, bool]],
    dict[str, int],
]: ...
