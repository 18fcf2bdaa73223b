"""numpy's floats from compiled code: the few numpy functions whose numba versions round differently.

The per-step cores are compiled (:mod:`msr_common.jit`) and must give the floats the numpy code before them
gave (tests/common/test_reference_numbers.py), so they call these instead of numba's ``np.linalg.norm`` and
``np.clip`` on scalars.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from msr_common.jit import njit


@njit
def norm(v: NDArray[np.float64]) -> float:
    """‖v‖₂ of a vector (n,) as ``numpy.linalg.norm`` computes it: the square root of a BLAS dot."""
    return float(np.sqrt(np.dot(v, v)))


@njit
def clip(x: float, lo: float, hi: float) -> float:
    """``numpy.clip`` of one float, bit for bit (NaN stays NaN; a bound equal to ``x`` keeps ``x``, so -0.0 stays)."""
    x = lo if x < lo else x
    return hi if x > hi else x
