"""ladder_fast: fast simulation, identification, lift-off prediction and mismatch diagnosis of a
turntable-ladder chassis, with a Rust core.

    import ladder_fast as lf
    vehicle = lf.load_vehicle(lf.bundled_vehicle("alpha"))
    rec = lf.read_recording(lf.bundled_recording("alpha_sweep_clean"))
    y = lf.simulate_static(vehicle, rec.pose).y

Units are SI (m, kg, N, N m, s); every angle of the Python API is in radians (the command line
takes degrees). Every error is an `lf.LadderError` (bad input an `lf.InputError`, also a
ValueError). The names of `__all__` are loaded on first use, so that `import ladder_fast` stays
cheap (the identification and the diagnosis pull in scipy).
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

from .errors import (
    InputError,
    LadderError,
    NativeModuleMissing,
    RecordingError,
    SimulationError,
    VehicleError,
)

# name -> submodule that defines it (imported on first access by __getattr__)
_LAZY: dict[str, str] = {
    # vehicles and recordings
    "Vehicle": "sim",
    "load_vehicle": "sim",
    "Recording": "recording",
    "read_recording": "recording",
    "write_recording": "recording",
    "bundled_vehicle": "vehicles",
    "bundled_recording": "vehicles",
    "find_vehicle": "vehicles",
    # simulations
    "Extensions": "sim",
    "StaticResult": "sim",
    "StaticSensitivity": "sim",
    "DynamicResult": "sim",
    "PARAM_NAMES": "sim",
    "Q_NAMES": "sim",
    "Y_NAMES": "sim",
    "check_poses": "sim",
    "pose_loads": "sim",
    "poses_from_recording": "sim",
    "simulate_static": "sim",
    "simulate_dynamic": "sim",
    "static_sensitivity": "sim",
    "static_outputs_batch": "sim",
    # identification and sensitivity analysis
    "IdentificationResult": "identify",
    "identify": "identify",
    "SensitivityResult": "sensitivity",
    "sensitivity_from_recording": "sensitivity",
    # diagnosis
    "Diagnosis": "diagnose",
    "diagnose": "diagnose",
    # lift-off and Monte Carlo
    "CriticalLoad": "liftoff",
    "CriticalLoadBatch": "liftoff",
    "LiftoffComparison": "liftoff",
    "compare_liftoff": "liftoff",
    "critical_load": "liftoff",
    "critical_load_batch": "liftoff",
    "measured_critical_load": "liftoff",
    "MonteCarloResult": "montecarlo",
    "Spread": "montecarlo",
    "parse_spread": "montecarlo",
    "run_montecarlo": "montecarlo",
    # modes, ladder mode, impulse
    "ModalResult": "modes",
    "Mode": "modes",
    "linearise": "modes",
    "modal_analysis": "modes",
    "LadderPose": "ladder_mode",
    "LadderRun": "ladder_mode",
    "simulate_ladder_mode": "ladder_mode",
    "ImpulseComparison": "impulse",
    "impulse_test": "impulse",
    # state-space models for controllers
    "LinearModel": "linear_models",
    "linearize": "linear_models",
    "load_linear_model": "linear_models",
    "ScheduleGrid": "gain_schedule",
    "gain_schedule": "gain_schedule",
    # the studies' errors (all InputError subclasses)
    "PoseError": "sim",
    "IdentificationError": "identify",
    "PreprocessError": "preprocess",
    "LiftoffRampError": "liftoff",
    "SpreadError": "montecarlo",
    "VehicleNotFoundError": "vehicles",
}

# Every public name: the version, the errors (imported above) and the lazy names of _LAZY.
__all__ = [
    "__version__",
    "LadderError",
    "InputError",
    "VehicleError",
    "RecordingError",
    "SimulationError",
    "NativeModuleMissing",
    "Vehicle",
    "load_vehicle",
    "Recording",
    "read_recording",
    "write_recording",
    "bundled_vehicle",
    "bundled_recording",
    "find_vehicle",
    "Extensions",
    "StaticResult",
    "StaticSensitivity",
    "DynamicResult",
    "PARAM_NAMES",
    "Q_NAMES",
    "Y_NAMES",
    "check_poses",
    "pose_loads",
    "poses_from_recording",
    "simulate_static",
    "simulate_dynamic",
    "static_sensitivity",
    "static_outputs_batch",
    "IdentificationResult",
    "identify",
    "SensitivityResult",
    "sensitivity_from_recording",
    "Diagnosis",
    "diagnose",
    "CriticalLoad",
    "CriticalLoadBatch",
    "LiftoffComparison",
    "compare_liftoff",
    "critical_load",
    "critical_load_batch",
    "measured_critical_load",
    "MonteCarloResult",
    "Spread",
    "parse_spread",
    "run_montecarlo",
    "ModalResult",
    "Mode",
    "linearise",
    "modal_analysis",
    "LadderPose",
    "LadderRun",
    "simulate_ladder_mode",
    "ImpulseComparison",
    "impulse_test",
    "LinearModel",
    "linearize",
    "load_linear_model",
    "ScheduleGrid",
    "gain_schedule",
    "PoseError",
    "IdentificationError",
    "PreprocessError",
    "LiftoffRampError",
    "SpreadError",
    "VehicleNotFoundError",
]


# Submodules named like the function they hold: `lf.identify` and `lf.diagnose` are the
# functions (as in __all__), also after `import ladder_fast.identify` (the module itself stays
# in sys.modules; import it with `from ladder_fast.identify import ...`).
_SHADOWED = ("identify", "diagnose")


class _Package(types.ModuleType):
    def __setattr__(self, name: str, value: Any) -> None:
        # The import system binds a submodule to its name on the package once it has loaded it.
        if name in _SHADOWED and isinstance(value, types.ModuleType):
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def _package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version  # ~0.1 s: only when asked

    try:
        return version("ladder_fast")
    except PackageNotFoundError:  # running from a source tree without installation
        return "0+unknown"


def __getattr__(name: str) -> Any:
    if name == "__version__":
        globals()[name] = value = _package_version()
        return value
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'ladder_fast' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # the next access does not come here again
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # what a type checker sees; at run time __getattr__ loads these on first use
    __version__: str
    from .diagnose import Diagnosis, diagnose
    from .gain_schedule import ScheduleGrid, gain_schedule
    from .identify import IdentificationError, IdentificationResult, identify
    from .impulse import ImpulseComparison, impulse_test
    from .ladder_mode import LadderPose, LadderRun, simulate_ladder_mode
    from .liftoff import (
        CriticalLoad,
        CriticalLoadBatch,
        LiftoffComparison,
        LiftoffRampError,
        compare_liftoff,
        critical_load,
        critical_load_batch,
        measured_critical_load,
    )
    from .linear_models import LinearModel, linearize, load_linear_model
    from .modes import ModalResult, Mode, linearise, modal_analysis
    from .montecarlo import MonteCarloResult, Spread, SpreadError, parse_spread, run_montecarlo
    from .preprocess import PreprocessError
    from .recording import Recording, read_recording, write_recording
    from .sensitivity import SensitivityResult, sensitivity_from_recording
    from .sim import (
        PARAM_NAMES,
        Q_NAMES,
        Y_NAMES,
        DynamicResult,
        Extensions,
        PoseError,
        StaticResult,
        StaticSensitivity,
        Vehicle,
        check_poses,
        load_vehicle,
        pose_loads,
        poses_from_recording,
        simulate_dynamic,
        simulate_static,
        static_outputs_batch,
        static_sensitivity,
    )
    from .vehicles import VehicleNotFoundError, bundled_recording, bundled_vehicle, find_vehicle
