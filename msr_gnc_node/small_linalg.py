"""The small matrix-vector products of the GNC's per-step cores, as plain sums in index order.

The GNC step multiplies a handful of small fixed matrices by vectors every period (the CW model and
the Kalman gain, 6 × 6 and 6 × 3; rotations, 3 × 3; the thrusters' wrench matrix, 6 × 8; the
allocator's tables, a few hundred rows by 6). A BLAS call costs far more than such a product itself
(about 0.3-4 µs each, against tens of ns for the loops), so the cores compute them here instead.
Each entry is the sum ``a[i, 0] x[0] + a[i, 1] x[1] + ...`` taken from left to right without fused
multiply-adds (no ``fastmath``), so the floats are the same in every process; they differ from BLAS's,
which blocks and fuses the sums, in the last bits.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from msr_common.jit import njit

Array = NDArray[np.float64]


@njit
def matvec(a: Array, x: Array) -> Array:
    """``a @ x`` (m,) of ``a`` (m, n) and ``x`` (n,)."""
    m, n = a.shape
    out = np.empty(m)
    for i in range(m):
        acc = a[i, 0] * x[0]
        for j in range(1, n):
            acc += a[i, j] * x[j]
        out[i] = acc
    return out


@njit
def matvec_transposed(a: Array, x: Array) -> Array:
    """``a.T @ x`` (n,) of ``a`` (m, n) and ``x`` (m,).

    For a tall product stored transposed (``a`` = the (m, n) transpose of an (n, m) table, C-ordered),
    the loop runs along rows of ``a``, so the compiler vectorises it over the n entries.
    """
    m, n = a.shape
    out = np.empty(n)
    x0 = x[0]
    for r in range(n):
        out[r] = a[0, r] * x0
    for j in range(1, m):
        xj = x[j]
        for r in range(n):
            out[r] += a[j, r] * xj
    return out
