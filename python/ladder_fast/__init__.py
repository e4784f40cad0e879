"""ladder_fast: fast simulation, identification, lift-off prediction and mismatch diagnosis of a
turntable-ladder chassis, with a Rust core."""

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

try:
    __version__ = _version("ladder_fast")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0+unknown"

__all__ = ["__version__"]
