"""The `ladder-fast` command line (`ladder_fast.cli:main`, also `python -m ladder_fast`)."""

from .app import main

__all__ = ["main"]
