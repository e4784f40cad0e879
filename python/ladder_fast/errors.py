"""The one error hierarchy of ladder_fast, for Python and Rust errors alike (the native module
raises these very classes). Every class is picklable, so errors cross process and Dask borders.

    LadderError (Exception)
    +-- InputError (also ValueError): bad input; the message names the file, row, column, key
    |   |                             or argument at fault
    |   +-- VehicleError:    a vehicle file that cannot be read or is physically impossible
    |   +-- RecordingError:  a malformed recording or recording path
    |   +-- (the studies' own: IdentificationError, LiftoffRampError, PoseError, SpreadError,
    |        PreprocessError, VehicleNotFoundError)
    +-- SimulationError (also RuntimeError): the integrator or the static solver failed
    +-- NativeModuleMissing (also RuntimeError): the Rust core cannot be imported
"""

from __future__ import annotations

__all__ = [
    "LadderError",
    "InputError",
    "VehicleError",
    "RecordingError",
    "SimulationError",
    "NativeModuleMissing",
]


class LadderError(Exception):
    """Base class of every ladder_fast error."""


class InputError(LadderError, ValueError):
    """Bad input to a function or command; the message names the file, row, column, key or
    argument at fault (exit code 2 on the command line)."""


class VehicleError(InputError):
    """A vehicle file that cannot be read, parsed or validated; the message names file and key."""


class RecordingError(InputError):
    """A malformed recording or recording path; the message names file, row, column or key."""


class SimulationError(LadderError, RuntimeError):
    """The integrator or the static solver failed (or was interrupted); the message says where."""


class NativeModuleMissing(LadderError, RuntimeError):
    """The simulator (ladder_fast.sim and the native module) cannot be imported."""
