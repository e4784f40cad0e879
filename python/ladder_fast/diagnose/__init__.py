"""Mismatch diagnosis: locate where recordings and the model differ, name the missing physics from
a library of model extensions, refit it, and show the fit improve (issue 6).

How it works (`diagnose`):

1. Nominal model. A sweep among the recordings is identified (`identify`, two-run); lift-off
   and impulse recordings take `params` or the vehicle file's stiffness. Then one
   Levenberg-Marquardt fit on the readings themselves (residual = (reading - model as the sensor
   reads it) / noise level of the sensor model) refits the stiffnesses the recordings determine
   (all but kG on a sweep; on other tests those whose relative standard deviation is < 5 %) and
   the one nuisance of the sensor model: the instant within a logger tick at which each
   recording's scales sampled (the sampling phase differs between recordings).
2. Locate (`residuals`). Per channel: chi^2 against its degrees of freedom, Ljung-Box
   whiteness, the projection on slow cosines; Bonferroni over channels and tests, and a rejection
   must be material. The structured channels, the part of the test (swing-angle ranges per turn
   direction, time window / ladder length, residual spectral peak) and the shape (projection on
   templates: offset, gain, phase lag, hysteresis, one-sided clipping, oscillation, drift).
3. Search (`candidates`, `refit.screen`). Every candidate of INTERFACE.md's catalogue at every
   location is a model extension: core extensions (ground heights, kG factors, cubic k3, joint
   friction and play) evaluated by the simulator with its exact static sensitivities dy/de,
   dy/dj; the load (payload, ladder mode, an unmodelled oscillator) by the simulator with finite
   differences; the sensor chain (offset, gain, drift, first-order lag) analytically. One
   Gauss-Newton step from the nominal fit, with the stiffnesses free too (the candidate's
   columns orthogonalised against the nominal Jacobian), scores all pairs at once.
   Logger faults (`logger_faults`: a frozen reading, a sign flip, two channels of one unit
   swapped, a clock offset of a sensor group) act on the model's view of the readings, not on
   the plant: they are scored on the cached plant outputs without re-simulating, refitted
   first, and taken before a physical mimic when they end lower with one more effect; a logger
   fault stays only when its own channels are left with noise.
4. Refit and select (`refit.lm_fit`, `engine`). The best few are refitted nonlinearly with the
   stiffnesses; BIC = chi^2 + k ln n ranks them (chi^2 in units of the known sensor noise, so
   -2 ln L = chi^2; BIC rather than AIC because with ~30 000 readings AIC's 2 per parameter
   would let effects that only fit noise in, and a location search adds many comparisons). An
   effect is accepted when BIC drops by more than 10; a second one is tried when the residual is
   still structured; a pair must also explain a real share of what is left; each accepted
   effect must still be needed with the other present. Verdicts: clean (no effect accepted and
   the nominal residual is noise), explained (the residual after is noise), unexplained.
5. Report (`report`): text, JSON (INTERFACE.md), figures.
"""

from .candidates import CATALOGUE, Candidate, library
from .engine import DELTA_BIC_MIN, Diagnosis, Finding, candidates_for, diagnose

__all__ = [
    "CATALOGUE",
    "DELTA_BIC_MIN",
    "Candidate",
    "Diagnosis",
    "Finding",
    "candidates_for",
    "diagnose",
    "library",
]
