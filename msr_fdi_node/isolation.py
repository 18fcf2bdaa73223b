"""Isolation of the faulty thruster: the rules (cross-correlation (33) with its combinations, direction) and (34).

Sliding sums: every window quantity is a running sum over a ring buffer of the last N
samples (add the new term, subtract the one leaving), O(1) per step. Floating-point drift
of the running sums is removed by an exact recomputation from the ring every
``recompute_every`` steps (amortised O(1)); the tests check the sums against a brute-force
recomputation after 10 000 random steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


class SlidingWindow:
    """Windowed means of r_j(l) u_i(l), u_i(l) and r_j(l) over the last N samples (eq. 33).

    Parameters
    ----------
    window : int
        N, samples.
    n_r : int
        Residuals (3).
    n_thr : int
        Thrusters (8).
    recompute_every : int
        Steps between exact recomputations of the running sums from the ring.
    """

    def __init__(self, window: int, n_r: int = 3, n_thr: int = 8, recompute_every: int = 1000) -> None:
        if window < 1:
            raise ValueError(f"SlidingWindow: window must be >= 1, got {window}")
        if recompute_every < 1:
            raise ValueError(f"SlidingWindow: recompute_every must be >= 1, got {recompute_every}")
        self.window = int(window)
        self.recompute_every = int(recompute_every)
        self._prod = np.zeros((window, n_r, n_thr))
        self._u = np.zeros((window, n_thr))
        self._r = np.zeros((window, n_r))
        self._sum_prod = np.zeros((n_r, n_thr))
        self._sum_u = np.zeros(n_thr)
        self._sum_r = np.zeros(n_r)
        self._head = 0
        self.count = 0
        self._since = 0

    def clear(self) -> None:
        """Empty the window."""
        for a in (self._prod, self._u, self._r, self._sum_prod, self._sum_u, self._sum_r):
            a[...] = 0.0
        self._head = 0
        self.count = 0
        self._since = 0

    def push(self, r: Array, u_thr: Array) -> None:
        """Add the sample (r (n_r,), u_thr (n_thr,)); the oldest leaves when the window is full."""
        h = self._head
        slot_p, slot_u, slot_r = self._prod[h], self._u[h], self._r[h]
        self._sum_prod -= slot_p
        self._sum_u -= slot_u
        self._sum_r -= slot_r
        np.multiply(r[:, None], u_thr[None, :], out=slot_p)
        slot_u[:] = u_thr
        slot_r[:] = r
        self._sum_prod += slot_p
        self._sum_u += slot_u
        self._sum_r += slot_r
        self._head = (h + 1) % self.window
        if self.count < self.window:
            self.count += 1
        self._since += 1
        if self._since >= self.recompute_every:
            self.recompute()

    def recompute(self) -> None:
        """Exact recomputation of the running sums from the ring (empty slots are zero)."""
        np.sum(self._prod, axis=0, out=self._sum_prod)
        np.sum(self._u, axis=0, out=self._sum_u)
        np.sum(self._r, axis=0, out=self._sum_r)
        self._since = 0

    def correlations(self) -> Array:
        """(n_r, n_thr) (1/N) Σ r_j(l) u_thr_i(l) over the samples held (N once full), eq. (33)."""
        return self._sum_prod / max(self.count, 1)

    def mean_rates(self) -> Array:
        """(n_thr,) windowed mean open rate of each thruster (Remark 3)."""
        return self._sum_u / max(self.count, 1)

    def mean_residual(self) -> Array:
        """(n_r,) windowed mean residual, m."""
        return self._sum_r / max(self.count, 1)

    def raw_sums(self) -> tuple[Array, Array, Array]:
        """Copies of the running sums (products, rates, residuals), for checks."""
        return self._sum_prod.copy(), self._sum_u.copy(), self._sum_r.copy()


def eligible_thrusters(mean_rates: Array, min_rate: float) -> Array:
    """Boolean mask (n_thr,) of thrusters taken into account: windowed mean rate ≥ ``min_rate`` (Remark 3).

    ``min_rate = 0`` keeps every thruster (the paper's simulations).
    """
    if min_rate <= 0.0:
        return np.ones(mean_rates.shape, dtype=bool)
    return mean_rates >= min_rate


def per_residual_sigma(corr: Array, eligible: Array) -> Array:
    """σ_j = 1 + argmin_i |corr[j, i]| over eligible thrusters, eq. (33); (n_r,) ints, 0 if none eligible.

    Ties go to the lowest thruster index (numpy argmin).
    """
    n_r = corr.shape[0]
    if not np.any(eligible):
        return np.zeros(n_r, dtype=int)
    a = np.where(eligible[None, :], np.abs(corr), np.inf)
    return np.argmin(a, axis=1) + 1


def combine_smallest(corr: Array, eligible: Array) -> int:
    """Mode 1: the thruster of the smallest |correlation| over all residuals and eligible thrusters (0 if none)."""
    if not np.any(eligible):
        return 0
    a = np.where(eligible[None, :], np.abs(corr), np.inf)
    return int(np.unravel_index(np.argmin(a), a.shape)[1]) + 1


def combine_single(sigma: Array, residual: int) -> int:
    """Mode 2: σ = σ_j of the one residual ``residual`` (1-based)."""
    return int(sigma[residual - 1])


def combine_vote(sigma: Array, corr: Array) -> int:
    """Mode 3: majority vote of the σ_j (0 = no vote).

    The index named by the most residuals wins. Tie rule (e.g. three different σ_j, or one
    vote each for two indices): among the tied indices, the one whose own smallest
    |correlation| (over the residuals that voted for it) is smallest; remaining exact ties go to
    the lowest index. Returns 0 when no residual votes.
    """
    votes = [int(s) for s in sigma if s > 0]
    if not votes:
        return 0
    counts: dict[int, int] = {}
    for v in votes:
        counts[v] = counts.get(v, 0) + 1
    top = max(counts.values())
    tied = sorted(i for i, c in counts.items() if c == top)
    if len(tied) == 1:
        return tied[0]

    def strength(i: int) -> float:
        return min(abs(float(corr[j, i - 1])) for j in range(len(sigma)) if int(sigma[j]) == i)

    return min(tied, key=lambda i: (strength(i), i))


def combined_correlations(corr: Array) -> Array:
    """(n_thr,) per thruster, the signed correlation of smallest magnitude over the residuals."""
    j = np.argmin(np.abs(corr), axis=0)
    return corr[j, np.arange(corr.shape[1])]


class ConfirmationWindow:
    """Confirmation (34): σ(k) = σ(k-1) = ... = σ(k-N_c+1) ≠ 0 confirms σ(k).

    Parameters
    ----------
    n_c : int
        N_c, samples (N_c = 1 confirms at once).
    """

    def __init__(self, n_c: int) -> None:
        if n_c < 1:
            raise ValueError(f"ConfirmationWindow: n_c must be >= 1, got {n_c}")
        self.n_c = int(n_c)
        self.last = 0
        self.run = 0

    def reset(self) -> None:
        self.last = 0
        self.run = 0

    def update(self, sigma: int) -> bool:
        """Feed σ(k); True when the last N_c values are equal and non-zero."""
        if sigma != 0 and sigma == self.last:
            self.run += 1
        else:
            self.run = 1 if sigma != 0 else 0
        self.last = sigma
        return self.run >= self.n_c


@dataclass(frozen=True)
class Isolation:
    """What an isolation rule names at one sample.

    Attributes
    ----------
    candidate : int
        σ(k), the thruster 1..n_thr named before confirmation (34); 0 none.
    sigma : tuple[int, int, int]
        σ_j(k) of each residual (33); the direction rule repeats its candidate.
    scores : (n_thr,) ndarray
        Per thruster, what the rule ranked (see ``FdiSample.correlations``).
    """

    candidate: int
    sigma: tuple[int, int, int]
    scores: Array


class IsolationRule(Protocol):
    """A rule naming the faulty thruster from the isolation window, called at every sample after the declaration."""

    def isolate(self, window: SlidingWindow, body_to_lvlh: Array) -> Isolation:
        """The rule's choice from the window's sums and the current body -> LVLH rotation (3, 3)."""
        ...


class CorrelationRule:
    """Isolation by cross-correlation (33): σ_j = the eligible thruster least correlated with r_j.

    Parameters
    ----------
    combination : {"smallest", "single", "vote"}
        How the three σ_j give σ(k): :func:`combine_smallest`, :func:`combine_single`, :func:`combine_vote`.
    single_residual : int
        The residual 1..3 of ``"single"``.
    min_rate : float
        Remark 3: thrusters whose windowed mean open rate is below it are left out.
    """

    def __init__(self, combination: str, single_residual: int = 1, min_rate: float = 0.0) -> None:
        combinations = {"smallest": self._smallest, "single": self._single, "vote": self._vote}
        if combination not in combinations:
            raise ValueError(f"CorrelationRule: combination must be one of {sorted(combinations)}, got {combination!r}")
        self._combine = combinations[combination]
        self.single_residual = int(single_residual)
        self.min_rate = float(min_rate)

    def isolate(self, window: SlidingWindow, body_to_lvlh: Array) -> Isolation:
        corr = window.correlations()
        elig = eligible_thrusters(window.mean_rates(), self.min_rate)
        sig = per_residual_sigma(corr, elig)
        cand, scores = self._combine(corr, elig, sig)
        return Isolation(cand, (int(sig[0]), int(sig[1]), int(sig[2])), scores)

    @staticmethod
    def _smallest(corr: Array, elig: Array, sig: Array) -> tuple[int, Array]:
        return combine_smallest(corr, elig), combined_correlations(corr)

    def _single(self, corr: Array, elig: Array, sig: Array) -> tuple[int, Array]:
        return combine_single(sig, self.single_residual), corr[self.single_residual - 1].copy()

    @staticmethod
    def _vote(corr: Array, elig: Array, sig: Array) -> tuple[int, Array]:
        return combine_vote(sig, corr), combined_correlations(corr)


class DirectionRule:
    """Isolation by fault force direction (an alternative to (33)).

    The fault force in LVLH is estimated as f̂ = G_rf(0)⁺ r̄ (r̄ the windowed mean residual,
    G_rf(0) the DC gain of (16)). The hypotheses are: thruster i stuck open, force
    +(1 - ū_i)·thrust along d_i = R M̄_i / thrust, feasible when ū_i < 1; thruster i stuck
    closed, force -ū_i·thrust along d_i, feasible when ū_i > ``min_rate`` (ū the windowed mean
    open rates). The score of a hypothesis is the cosine between f̂ and its force; the best
    score wins, ties (opposite thrusters give opposite directions, so "i open" and "j closed"
    can coincide) go to the hypothesis with the larger expected force magnitude.

    Parameters
    ----------
    dc_gain_pinv : (3, 3) ndarray
        G_rf(0)⁺, N per m.
    thruster_matrix : (3, n_thr) ndarray
        M̄, body frame, N per unit open rate.
    min_rate : float
        Remark 3 threshold, also the least mean rate for a stuck-closed hypothesis.
    """

    def __init__(self, dc_gain_pinv: Array, thruster_matrix: Array, min_rate: float = 0.0) -> None:
        self.dc_gain_pinv = np.asarray(dc_gain_pinv, dtype=float)
        self.thruster_matrix = np.ascontiguousarray(thruster_matrix, dtype=float)
        self.min_rate = float(min_rate)

    def isolate(self, window: SlidingWindow, body_to_lvlh: Array) -> Isolation:
        idx, scores = self.scores(window.mean_residual(), body_to_lvlh, window.mean_rates())
        return Isolation(idx, (idx, idx, idx), scores)

    def scores(self, mean_residual: Array, body_to_lvlh: Array, mean_rates: Array) -> tuple[int, Array]:
        """(thruster 1..n_thr or 0, (n_thr,) signed best cosine of each thruster).

        Parameters
        ----------
        mean_residual : (3,) windowed mean residual, m.
        body_to_lvlh : (3, 3) body to LVLH rotation.
        mean_rates : (n_thr,) windowed mean open rates.
        """
        f_hat = self.dc_gain_pinv @ mean_residual
        nf = float(np.linalg.norm(f_hat))
        n_thr = self.thruster_matrix.shape[1]
        scores = np.zeros(n_thr)
        if not np.isfinite(nf) or nf == 0.0:
            return 0, scores
        dirs = body_to_lvlh @ self.thruster_matrix
        norms = np.linalg.norm(dirs, axis=0)
        cos = (f_hat @ dirs) / (nf * norms)
        best, best_key = 0, (-np.inf, -np.inf)
        for i in range(n_thr):
            ub = float(mean_rates[i])
            s_open = cos[i] if ub < 1.0 else -np.inf
            s_closed = -cos[i] if ub > max(self.min_rate, 0.0) else -np.inf
            if s_open >= s_closed:
                key, scores[i] = (s_open, (1.0 - ub)), s_open
            else:
                key, scores[i] = (s_closed, ub), -s_closed
            if key > best_key:
                best, best_key = i + 1, key
        return best, scores
