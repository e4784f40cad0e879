"""Mismatch diagnosis: locate where a recording and the model differ, name the missing physics
from a library of model extensions, refit it, and show the fit improve (issue 6)."""

from .candidates import CATALOGUE, Candidate, library
from .engine import DELTA_BIC_MIN, Diagnosis, Finding, diagnose

__all__ = ["CATALOGUE", "DELTA_BIC_MIN", "Candidate", "Diagnosis", "Finding", "diagnose", "library"]
