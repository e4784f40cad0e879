"""Stiffness identification from test recordings (`identification`: the paper's two runs and a
Gauss-Newton refinement on the raw samples).

`identify` is exported here and as `ladder_fast.identify` (the function; see the package's
`__init__` for how the name stays the function after `import ladder_fast.identify`)."""

from .identification import IdentificationError, IdentificationResult, identify

__all__ = ["IdentificationError", "IdentificationResult", "identify"]
