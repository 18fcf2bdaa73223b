"""Left eigenstructure assignment of the residual generator's observer, eqs. (20)-(25).

The observer gain L places the eigenvalues of Â_c = Â0 - L Ĉ and, as far as the model
allows, makes the rows of H = W Ĉ left eigenvectors of Â_c (Theorem 1). For the MSR model
the rows of H are *not* assignable (each lies at a distance ≈ 0.89 from its assignable
subspace), so the approximate procedure of eq. (24), the orthogonal projection, is what is
done here and G_rd(s) = 0 is not reached; :func:`assign_left_eigenstructure` returns the
distances so the caller can report them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def residual_weighting(C: Array, Ed: Array, W1: Array | None = None) -> Array:
    """Residual weighting matrix W of eq. (21), (n_p, n_y).

    W = W1 (I - Ĉ Ê_d (Ĉ Ê_d)⁺)⁺ satisfies the necessary decoupling condition W Ĉ Ê_d = 0
    of eq. (20) when rank(Ĉ Ê_d) < n_y. When Ĉ Ê_d = 0 (the MSR model) W = W1.

    Parameters
    ----------
    C : (n_y, n) ndarray
        Ĉ.
    Ed : (n, n_d) ndarray
        Ê_d.
    W1 : (n_p, n_y) ndarray, optional
        Free factor; identity by default (the paper).
    """
    C = np.asarray(C, dtype=float)
    n_y = C.shape[0]
    W1 = np.eye(n_y) if W1 is None else np.asarray(W1, dtype=float)
    CE = C @ np.asarray(Ed, dtype=float)
    if np.linalg.matrix_rank(CE) >= n_y:
        raise ValueError(
            f"residual_weighting: rank(C Ed) = {np.linalg.matrix_rank(CE)} = n_y, eq. (20) has no solution"
        )
    proj = np.eye(n_y) - CE @ np.linalg.pinv(CE)
    return W1 @ np.linalg.pinv(proj)


def assignable_basis(A0: Array, C: Array, eigenvalue: float) -> Array:
    """K_i = -Ĉ (λ_i I - Â0)⁻¹ of eq. (23), (n_y, n): l_iᵀ = m_iᵀ K_i are the assignable vectors."""
    A0 = np.asarray(A0, dtype=float)
    n = A0.shape[0]
    lam_minus_a = eigenvalue * np.eye(n) - A0
    if np.linalg.cond(lam_minus_a) > 1e14:
        raise ValueError(f"assignable_basis: λ = {eigenvalue} is (nearly) an eigenvalue of Â0; choose another")
    # K (λI - Â0) = -Ĉ  <=>  (λI - Â0)ᵀ Kᵀ = -Ĉᵀ
    return np.linalg.solve(lam_minus_a.T, -np.asarray(C, dtype=float).T).T


def project_left_eigenvector(K: Array, wanted: Array) -> tuple[Array, Array, float]:
    """Projection (24) of a wanted left eigenvector onto span{rows of K_i}.

    Parameters
    ----------
    K : (n_y, n) ndarray
        K_i of eq. (23), full row rank.
    wanted : (n,) ndarray
        l_i, the wanted left eigenvector.

    Returns
    -------
    l_proj : (n,) ndarray
        l_i° = m_i°ᵀ K_i.
    m_proj : (n_y,) ndarray
        m_i° = (K_i K_iᵀ)⁻¹ K_i l_i.
    distance : float
        ‖l_i - l_i°‖₂ / ‖l_i‖₂, 0 when l_i is assignable.
    """
    wanted = np.asarray(wanted, dtype=float)
    m_proj = np.linalg.solve(K @ K.T, K @ wanted)
    l_proj = m_proj @ K
    return l_proj, m_proj, float(np.linalg.norm(wanted - l_proj) / np.linalg.norm(wanted))


@dataclass(frozen=True)
class EigenstructureResult:
    """Outcome of :func:`assign_left_eigenstructure`.

    Attributes
    ----------
    L : (n, n_y) ndarray
        Observer gain of eq. (25).
    P : (n, n) ndarray
        Rows l_i° (first n_p) and the free l_i.
    M : (n, n_y) ndarray
        Rows m_i° and m_i.
    assigned : (n,) ndarray
        Eigenvalues asked for.
    achieved : (n,) ndarray
        Eigenvalues of Â0 - L Ĉ, matched one to one to ``assigned``.
    distances : (n_p,) ndarray
        Relative distance of each wanted left eigenvector from its assignable subspace.
    cond_p : float
        2-norm condition number of P (large when the eigenvalues are clustered).
    """

    L: Array
    P: Array
    M: Array
    assigned: Array
    achieved: Array
    distances: Array
    cond_p: float


def match_eigenvalues(assigned: Array, computed: Array) -> Array:
    """Reorder ``computed`` eigenvalues to the nearest ``assigned`` ones (greedy, one to one)."""
    left = list(computed)
    out = np.empty(len(assigned), dtype=complex)
    for k, a in enumerate(assigned):
        j = int(np.argmin([abs(c - a) for c in left]))
        out[k] = left.pop(j)
    return out


def assign_left_eigenstructure(A0: Array, C: Array, eigenvalues: Array, wanted: Array) -> EigenstructureResult:
    """Observer gain L assigning eigenvalues and (projected) left eigenvectors, eqs. (22)-(25).

    The first ``n_p = wanted.shape[0]`` eigenvalues get the projections (24) of the rows of
    ``wanted`` (H = W Ĉ in the paper). Each of the remaining ones gets the unit vector of its
    assignable subspace span{K_i} that is farthest from the span of the vectors already chosen
    (the top right singular vector of the projected basis, an SVD choice that keeps P as well
    conditioned as a greedy choice can). Then L = P⁻¹ M (25).

    Parameters
    ----------
    A0 : (n, n) ndarray
        Â0.
    C : (n_y, n) ndarray
        Ĉ; (A0, C) observable.
    eigenvalues : (n,) array_like
        Real, distinct, negative eigenvalues, rad/s; the first n_p go with ``wanted``.
    wanted : (n_p, n) ndarray
        Wanted left eigenvectors (rows).

    Returns
    -------
    EigenstructureResult
    """
    A0 = np.asarray(A0, dtype=float)
    C = np.asarray(C, dtype=float)
    lam = np.asarray(eigenvalues, dtype=float).ravel()
    wanted = np.atleast_2d(np.asarray(wanted, dtype=float))
    n = A0.shape[0]
    if A0.shape != (n, n) or C.shape[1] != n:
        raise ValueError(f"assign_left_eigenstructure: shapes A0 {A0.shape} and C {C.shape} do not match")
    if lam.shape != (n,):
        raise ValueError(f"assign_left_eigenstructure: need {n} eigenvalues, got {lam.shape[0]}")
    if not np.all(np.isfinite(lam)) or np.any(lam >= 0):
        raise ValueError(f"assign_left_eigenstructure: eigenvalues must be finite and negative, got {lam}")
    if len(np.unique(lam)) != n:
        raise ValueError(f"assign_left_eigenstructure: eigenvalues must be distinct, got {lam}")
    n_p = wanted.shape[0]
    if wanted.shape[1] != n or n_p > n:
        raise ValueError(f"assign_left_eigenstructure: wanted must be (n_p <= {n}, {n}), got {wanted.shape}")
    rows_l: list[Array] = []
    rows_m: list[Array] = []
    distances = np.empty(n_p)
    for i in range(n):
        K = assignable_basis(A0, C, lam[i])
        if i < n_p:
            l_i, m_i, distances[i] = project_left_eigenvector(K, wanted[i])  # eq. (24)
        else:
            basis = np.linalg.svd(K, full_matrices=False)[2]  # orthonormal rows spanning span{K_i}
            chosen = np.array(rows_l)
            q = np.linalg.qr(chosen.T)[0]
            residual = basis.T - q @ (q.T @ basis.T)  # part of the basis orthogonal to the chosen rows
            c = np.linalg.svd(residual)[2][0]
            l_i = c @ basis
            l_i = l_i if l_i[np.argmax(np.abs(l_i))] >= 0 else -l_i  # deterministic sign
            m_i = np.linalg.lstsq(K.T, l_i, rcond=None)[0]
        rows_l.append(l_i)
        rows_m.append(m_i)
    P = np.array(rows_l)
    M = np.array(rows_m)
    L = np.linalg.solve(P, M)  # eq. (25)
    achieved = match_eigenvalues(lam, np.linalg.eigvals(A0 - L @ C))
    if np.max(np.abs(achieved.imag)) < 1e-6 * max(1.0, np.max(np.abs(lam))):
        achieved = achieved.real
    return EigenstructureResult(
        L=L, P=P, M=M, assigned=lam.copy(), achieved=achieved, distances=distances, cond_p=float(np.linalg.cond(P))
    )
