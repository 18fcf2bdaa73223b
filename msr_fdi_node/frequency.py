"""Frequency responses, singular values and H∞ norms of state-space models (numpy only).

python-control's ``hinfnorm``/``linfnorm`` need slycot, which the project does not install;
the peak gain here is found on a dense logarithmic grid refined by a bounded scalar search
around the best grid points, which is accurate to the search tolerance for the smooth,
stable, low-order models of the FDI.

The responses themselves equal python-control's ``StateSpace.__call__`` (tests/fdi/test_fdi_design.py,
to 1e-12 of the peak; equal bit for bit on the continuous models), but are not computed by it: it
solves point by point in Python, and the improved design, whose Nelder-Mead search evaluates some
10^5 points, took 8.9 s instead of 2.3 s with it (same design to the last bit). The design samples
its systems with ``control.c2d`` (design.py).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]


def freqresp(A: Array, B: Array, C: Array, D: Array | None, s: complex) -> CArray:
    """G(s) = C (sI - A)⁻¹ B + D at one complex point ``s``, (n_y, n_u).

    For a discrete model pass ``s = e^{jωTs}`` (z).
    """
    n = A.shape[0]
    G = C @ np.linalg.solve(s * np.eye(n) - A, B.astype(complex))
    return G if D is None else G + D


def freqresp_batch(A: Array, B: Array, C: Array, D: Array | None, points: CArray) -> CArray:
    """G evaluated at every complex point of ``points`` (n_w,), returns (n_w, n_y, n_u)."""
    points = np.asarray(points, dtype=complex).ravel()
    n = A.shape[0]
    M = points[:, None, None] * np.eye(n)[None, :, :] - A[None, :, :]
    X = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (len(points), *B.shape)))
    G = np.einsum("ij,wjk->wik", C, X)
    return G if D is None else G + D[None, :, :]


def sigma_batch(A: Array, B: Array, C: Array, D: Array | None, points: CArray) -> Array:
    """Singular values of G at each point, (n_w, min(n_y, n_u)), largest first."""
    return np.linalg.svd(freqresp_batch(A, B, C, D, points), compute_uv=False)


def sigma_max(A: Array, B: Array, C: Array, D: Array | None, s: complex) -> float:
    """Largest singular value of G(s)."""
    return float(np.linalg.svd(freqresp(A, B, C, D, s), compute_uv=False)[0])


def sigma_min(A: Array, B: Array, C: Array, D: Array | None, s: complex) -> float:
    """Smallest singular value of G(s) (of a square or tall G)."""
    return float(np.linalg.svd(freqresp(A, B, C, D, s), compute_uv=False)[-1])


def hinf_norm(
    A: Array,
    B: Array,
    C: Array,
    D: Array | None = None,
    dt: float | None = None,
    w_min: float = 1e-5,
    w_max: float = 1e4,
    n_grid: int = 1200,
) -> tuple[float, float]:
    """H∞ norm sup_ω σ_max(G(jω)) of a stable model and the frequency where it is reached.

    Parameters
    ----------
    A, B, C, D : ndarrays
        State-space matrices; D may be None (zero).
    dt : float, optional
        Sampling period, s, for a discrete model (evaluated at z = e^{jω dt}, 0 ≤ ω ≤ π/dt);
        None for a continuous model (s = jω, plus ω = 0 and the limit ω → ∞ = D).
    w_min, w_max : float
        Frequency range of the grid, rad/s (``w_max`` is capped at π/dt when discrete).
    n_grid : int
        Grid points (logarithmic), before refinement.

    Returns
    -------
    norm : float
        Peak gain.
    w_peak : float
        Frequency of the peak, rad/s (``inf`` when the peak is the feedthrough D at ω → ∞).
    """
    from scipy.optimize import minimize_scalar  # design time only: 0.6 s of every FDI node's start otherwise

    if dt is not None:
        w_max = min(w_max, np.pi / dt)

    def point(w: float) -> complex:
        return np.exp(1j * w * dt) if dt is not None else 1j * w

    def gain(w: float) -> float:
        return sigma_max(A, B, C, D, point(w))

    grid = np.concatenate([[0.0], np.logspace(np.log10(w_min), np.log10(w_max), n_grid)])
    pts = np.exp(1j * grid * dt) if dt is not None else 1j * grid
    gains = sigma_batch(A, B, C, D, pts)[:, 0]
    best_w, best = float(grid[np.argmax(gains)]), float(np.max(gains))
    for k in np.argsort(gains)[::-1][:3]:
        lo = grid[max(k - 1, 0)]
        hi = grid[min(k + 1, len(grid) - 1)]
        if hi <= lo:
            continue
        res = minimize_scalar(lambda w: -gain(w), bounds=(lo, hi), method="bounded", options={"xatol": 1e-10 * hi})
        if -res.fun > best:
            best, best_w = float(-res.fun), float(res.x)
    if dt is None and D is not None:
        d_gain = float(np.linalg.svd(D, compute_uv=False)[0]) if D.size else 0.0
        if d_gain > best:
            return d_gain, float("inf")
    return best, best_w


def band_min_sigma(
    A: Array, B: Array, C: Array, D: Array | None, w_band: float, n_grid: int = 200, dt: float | None = None
) -> tuple[float, float]:
    """min over 0 ≤ ω ≤ ``w_band`` of σ_min(G(jω)) (Varga's ‖G‖₋ on the band) and its frequency.

    Evaluated on a linear grid of ``n_grid`` points including 0 and ``w_band``.
    """
    grid = np.linspace(0.0, w_band, n_grid)
    vals = sigma_batch(A, B, C, D, np.exp(1j * grid * dt) if dt is not None else 1j * grid)[:, -1]
    k = int(np.argmin(vals))
    return float(vals[k]), float(grid[k])
