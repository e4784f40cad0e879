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
    "Vehicle": "model.sim",
    "load_vehicle": "model.sim",
    "Recording": "io.recording",
    "read_recording": "io.recording",
    "write_recording": "io.recording",
    "bundled_vehicle": "io.vehicles",
    "bundled_recording": "io.vehicles",
    "find_vehicle": "io.vehicles",
    # simulations
    "Extensions": "model.sim",
    "StaticResult": "model.sim",
    "StaticSensitivity": "model.sim",
    "DynamicResult": "model.sim",
    "PARAM_NAMES": "names",
    "Q_NAMES": "names",
    "Y_NAMES": "names",
    "check_poses": "model.sim",
    "pose_loads": "model.sim",
    "poses_from_recording": "model.sim",
    "simulate_static": "model.sim",
    "simulate_dynamic": "model.sim",
    "static_sensitivity": "model.sim",
    "static_outputs_batch": "model.sim",
    # identification and sensitivity analysis
    "IdentificationResult": "identify",
    "identify": "identify",
    "SensitivityResult": "model.sensitivity",
    "sensitivity_from_recording": "model.sensitivity",
    # diagnosis
    "Diagnosis": "diagnose",
    "diagnose": "diagnose",
    # lift-off and Monte Carlo
    "CriticalLoad": "liftoff.liftoff",
    "CriticalLoadBatch": "liftoff.liftoff",
    "LiftoffComparison": "liftoff.liftoff",
    "compare_liftoff": "liftoff.liftoff",
    "critical_load": "liftoff.liftoff",
    "critical_load_batch": "liftoff.liftoff",
    "measured_critical_load": "liftoff.liftoff",
    "MonteCarloResult": "liftoff.montecarlo",
    "Spread": "liftoff.montecarlo",
    "parse_spread": "liftoff.montecarlo",
    "run_montecarlo": "liftoff.montecarlo",
    # modes, ladder mode, impulse
    "ModalResult": "dynamics.modes",
    "Mode": "dynamics.modes",
    "linearise": "dynamics.modes",
    "modal_analysis": "dynamics.modes",
    "LadderPose": "dynamics.ladder_mode",
    "LadderRun": "dynamics.ladder_mode",
    "simulate_ladder_mode": "dynamics.ladder_mode",
    "ImpulseComparison": "dynamics.impulse",
    "impulse_test": "dynamics.impulse",
    # state-space models for controllers
    "LinearModel": "dynamics.linear_models",
    "linearize": "dynamics.linear_models",
    "load_linear_model": "dynamics.linear_models",
    "ScheduleGrid": "dynamics.gain_schedule",
    "gain_schedule": "dynamics.gain_schedule",
    # the studies' errors (all InputError subclasses)
    "PoseError": "model.sim",
    "IdentificationError": "identify",
    "PreprocessError": "io.preprocess",
    "LiftoffRampError": "liftoff.liftoff",
    "SpreadError": "liftoff.montecarlo",
    "VehicleNotFoundError": "io.vehicles",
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


# Sub-packages named like the function they export: `ladder_fast.identify` and
# `ladder_fast.diagnose` are sub-packages (`from ladder_fast.identify import identify`), while
# `lf.identify` and `lf.diagnose` are the functions (as in __all__). The import system binds a
# sub-package to its name on the package once it has loaded it; the hook below binds that
# sub-package's function of the same name instead, so that the public name stays the function
# whichever is imported first. Chosen over renaming the sub-packages (`identification/`,
# `diagnosis/`): the verb is both the public call and the place of its code, one name to learn.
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
    from .dynamics.gain_schedule import ScheduleGrid, gain_schedule
    from .dynamics.impulse import ImpulseComparison, impulse_test
    from .dynamics.ladder_mode import LadderPose, LadderRun, simulate_ladder_mode
    from .dynamics.linear_models import LinearModel, linearize, load_linear_model
    from .dynamics.modes import ModalResult, Mode, linearise, modal_analysis
    from .identify import IdentificationError, IdentificationResult, identify
    from .io.preprocess import PreprocessError
    from .io.recording import Recording, read_recording, write_recording
    from .io.vehicles import VehicleNotFoundError, bundled_recording, bundled_vehicle, find_vehicle
    from .liftoff.liftoff import (
        CriticalLoad,
        CriticalLoadBatch,
        LiftoffComparison,
        LiftoffRampError,
        compare_liftoff,
        critical_load,
        critical_load_batch,
        measured_critical_load,
    )
    from .liftoff.montecarlo import (
        MonteCarloResult,
        Spread,
        SpreadError,
        parse_spread,
        run_montecarlo,
    )
    from .model.sensitivity import SensitivityResult, sensitivity_from_recording
    from .model.sim import (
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
    from .names import PARAM_NAMES, Q_NAMES, Y_NAMES
