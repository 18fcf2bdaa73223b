"""Isolation of the faulty thruster: the rules (cross-correlation (33) with its combinations, direction) and (34).

Sliding sums: every window quantity is a running sum over a ring buffer of the last N
samples (add the new term, subtract the one leaving), O(1) per step. Floating-point drift
of the running sums is removed by an exact recomputation from the ring every
``recompute_every`` steps (amortised O(1)); the tests check the sums against a brute-force
recomputation after 10 000 random steps. The window also keeps the last ``history``
commanded open rates and residuals (beyond N) for the direction rule's deficit hypotheses.

Direction rule: excess and deficit hypotheses
---------------------------------------------
:class:`DirectionRule` names the thruster whose fault best explains the residual, with two
hypotheses per thruster i (d_i its body direction, g_i = R M̄_i its LVLH force when fully
open, T = ‖g_i‖ = 22 N, ū_i its windowed mean commanded open rate):

- **excess** (stuck open, stuck at c > u_i): extra force (c - u_i(t)) g_i;
- **deficit** (stuck closed, loss of efficiency ψ_i ∈ (0, 1] of (30)): missing force
  -ψ_i u_i(t) g_i, so it can only be as large as what i was commanded.

In this layout d_{i+4} = -d_i, so "i deficit" and "i+4 excess" predict the same direction and
a rule on the direction of the estimated force alone cannot tell them apart. The former rule
broke that tie towards the larger force, so it always chose "excess". In the reference
flights (seed 1) it named the opposite thruster for all 8 stuck-closed faults. The tie is
broken by **magnitude and time course**, each used where it can be trusted:

- A *lower* bound on the excess magnitude is not usable, because the windowed mean residual
  lags the force. With the improved design (DC gain G_rf(0) ≈ 0.0145 m/N per axis, slowest
  error pole -0.2 rad/s) a 22 N stuck-open thruster is declared 0.8-1.0 s after its onset.
  At that moment f̂ = G_rf(0)⁺ r̄ is only 0.1-0.3 N. So "f̂ = 0.1 N cannot be a 22 N open
  thruster" is false early on. Only the *upper* bound holds: ‖f̂‖ ≤ (1 + margin)(1 - ū_i) T.
- The deficit is bounded by the command history, and that bound can be computed exactly.
  A complete loss of i since the start of the history would give the residual
  φ_i(k) = -Σ_n h_n R M̄_i u_i(k-n). Here h_n is the impulse response (Markov parameters,
  m per N) of the fault error system (16), Tustin-discretised like the generator; its
  memory is L ≈ 350 samples for the reference design. The deficit hypothesis fits
  r(l) ≈ ψ φ_i(l) over the last M = ``fit_samples`` = 50 samples (3M numbers, one
  parameter). This gives ψ̂_i = <r, φ_i> / ‖φ_i‖² and the match
  ρ_i = <r, φ_i> / (‖r‖ ‖φ_i‖), a cosine in R^{3M}. The hypothesis is accepted when
  0 < ψ̂_i ≤ 1 + margin and ρ_i ≥ ``min_match`` = 0.7. The first condition checks the
  magnitude: at most the commanded force, plus a margin for noise, rise time and delay.
  The second checks direction and time course. M is longer than the window N = 20
  because a force that appeared within the span (a fresh stuck-open fault fills about a
  fifth of it at its declaration) must not pass for a deficit that acted all along. With
  M = N, the opposite deficit of a stuck-open thruster that the controller fires at a
  steady 0.1 (the synthetic closed loop of the tests) reached ρ = 0.75 with ψ̂ ≈ 0.5.

Choice: an accepted deficit wins (the one with the largest ρ), because it is the more
specific explanation: it predicts the whole span from the commands, with ψ bounded.
Otherwise the feasible excess with the largest cosine to f̂ wins, if that cosine is
≥ ``min_cosine``. Otherwise no thruster is named (0). In the reference flights (seed 1),
during the first 10 s after the declaration, the true stuck-closed thruster has
ψ̂ = 0.91-1.13 and ρ = 0.77-0.99. Every other deficit with a feasible ψ̂ has ρ ≤ 0.64, in
stuck-closed and stuck-open flights alike. For a stuck-open thruster, the opposite
thruster's deficit is rejected first by its time course. Within 0.6 s it is also rejected
by its magnitude (ψ̂ > 1.5), because the opposite thruster is commanded at only
0.01-0.03 against a 22 N excess.

Limits (what it still cannot separate):

- Steady state: a thruster stuck fully open while the controller holds the opposite one
  fully on is translationally identical to that opposite one stuck closed while commanded
  fully on: same commands, same residual. From about 12 s after a stuck-open declaration
  the candidate can wander, for example to the opposite deficit (ψ̂ → 1.1-1.2), or to a
  neighbouring excess as the former rule's did. Isolation has been latched at the first
  confirmation (34) long before that. But a stuck-open fault of a thruster whose opposite
  was already commanded at a comparable level, steadily for more than the fit span, is
  named "deficit of the opposite". Only the torque separates these cases: thrusters i and
  i+4 are 2.5 m apart along x, so their torques differ by ≈ 2 N·m per N about y, and this
  scheme has no attitude residual.
- The deficit prediction assumes the loss acted over the whole memory (≈ 35 s). A deficit
  declared within a few seconds of its onset, after heavy earlier commands of that
  thruster, is over-predicted (ψ̂ small, ρ low) and may fall back to the opposite excess.
  This is the same ambiguity as above: early on, a sudden partial loss and a fresh stuck-open
  fault of the opposite thruster give the same step-response shape along the same
  direction. Telling them apart needs the onset and amplitude to be estimated together
  (a GLR).
- The prediction uses the current body -> LVLH rotation for the whole memory (attitude
  errors of a few degrees), ignores samples missing from the window, and starts from zero
  fault-error state at the start of the history. The history is cleared at
  (re)initialisation, and also at the declaration with ``window_from_detection``, which
  therefore weakens deficit isolation.
- When the opposite thruster was commanded enough, an intermediate stuck value c, or a
  ψ < 1, can be explained by both members of an opposite pair; the deficit is then
  preferred.
- A deficit is observable only once the missing force has built a residual above J_T. With
  J_T = 13.5 mm that takes ≈ 0.93 N sustained. A thruster commanded at ū = 0.004 (0.09 N)
  that fails closed, and stays commanded that little, is not detected at all, whatever the
  isolation rule. In the reference flights the stuck-closed faults are declared 15-80 s
  after onset, once the controller has pushed the dead thruster hard enough.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray
from scipy.signal import cont2discrete

if TYPE_CHECKING:
    from msr_fdi_node.design import Design

Array = NDArray[np.float64]

EXCESS = "excess"
"""Isolation kind: more force than commanded (stuck open, stuck at c > u)."""
DEFICIT = "deficit"
"""Isolation kind: less force than commanded (stuck closed, loss of efficiency)."""


def _chronological(ring: Array, head: int, count: int) -> Array:
    """The ``count`` newest rows of a ring buffer whose next write is at ``head``, oldest first (a copy)."""
    n = ring.shape[0]
    return ring[(head - count + np.arange(count)) % n]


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
    history : int, optional
        Samples of commanded open rates and residuals kept (≥ N); default N + 512, which
        covers the ≈ 350-sample memory of the reference design's fault error system
        (:func:`fault_impulse_response`) before a deficit fit over the last 50 samples.
    """

    def __init__(
        self, window: int, n_r: int = 3, n_thr: int = 8, recompute_every: int = 1000, history: int | None = None
    ) -> None:
        if window < 1:
            raise ValueError(f"SlidingWindow: window must be >= 1, got {window}")
        if recompute_every < 1:
            raise ValueError(f"SlidingWindow: recompute_every must be >= 1, got {recompute_every}")
        history = int(window) + 512 if history is None else int(history)
        if history < window:
            raise ValueError(f"SlidingWindow: history must be >= window ({window}), got {history}")
        self.window = int(window)
        self.recompute_every = int(recompute_every)
        self.history = history
        self._prod = np.zeros((window, n_r, n_thr))
        self._u = np.zeros((window, n_thr))
        self._r = np.zeros((window, n_r))
        self._sum_prod = np.zeros((n_r, n_thr))
        self._sum_u = np.zeros(n_thr)
        self._sum_r = np.zeros(n_r)
        self._hist = np.zeros((history, n_thr))
        self._hist_r = np.zeros((history, n_r))
        self._head = 0
        self.count = 0
        self._since = 0
        self._hist_head = 0
        self.history_count = 0

    def clear(self) -> None:
        """Empty the window and the histories."""
        for a in (self._prod, self._u, self._r, self._sum_prod, self._sum_u, self._sum_r, self._hist, self._hist_r):
            a[...] = 0.0
        self._head = 0
        self.count = 0
        self._since = 0
        self._hist_head = 0
        self.history_count = 0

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
        self._hist[self._hist_head] = u_thr
        self._hist_r[self._hist_head] = r
        self._hist_head = (self._hist_head + 1) % self.history
        if self.history_count < self.history:
            self.history_count += 1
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

    def residuals(self) -> Array:
        """(count, n_r) the residuals r(l) held, oldest first, m (a copy)."""
        return _chronological(self._r, self._head, self.count)

    def command_history(self) -> Array:
        """(history_count, n_thr) the commanded open rates u_thr(l) of the last ``history`` samples, oldest first.

        Its last ``count`` rows are the window's own samples.
        """
        return _chronological(self._hist, self._hist_head, self.history_count)

    def residual_history(self) -> Array:
        """(history_count, n_r) the residuals r(l) of the same samples as :meth:`command_history`, m."""
        return _chronological(self._hist_r, self._hist_head, self.history_count)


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
    kind : str
        The direction rule's winning hypothesis, :data:`EXCESS` or :data:`DEFICIT`; "" for the
        correlation rule or no candidate.
    fitted : float
        The direction rule's fitted size of that fault: ψ̂ for a deficit, the implied stuck
        open rate c = ū + ‖f̂‖ / T for an excess (a lower bound while the residual still
        rises); NaN otherwise.
    """

    candidate: int
    sigma: tuple[int, int, int]
    scores: Array
    kind: str = ""
    fitted: float = math.nan


class IsolationRule(Protocol):
    """A rule naming the faulty thruster from the isolation window, called at every sample after the declaration."""

    def isolate(self, window: SlidingWindow, body_to_lvlh: Array) -> Isolation:
        """The rule's choice from the window (its sums and histories) and the current body -> LVLH rotation (3, 3)."""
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


def fault_impulse_response(
    A: Array, E: Array, H: Array, ts_s: float, rel_tol: float = 1e-3, max_len: int = 4096
) -> Array:
    """Markov parameters h_n (L, n_r, n_f) of the fault error system (16), Tustin-discretised, m per N.

    The system ė = A e + E f, r = H e is discretised at ``ts_s`` like the generator (14)
    (bilinear, so h_0 = D_d ≠ 0), and r(k) = Σ_n h_n f(k - n). The response is cut at the
    first L whose tail Σ_{n ≥ L} ‖h_n‖ is at most ``rel_tol`` of Σ_n ‖h_n‖ (sums up to
    ``max_len``): L = 354 samples (35 s) for the reference improved design, whose slowest
    error pole is -0.2 rad/s.

    Parameters
    ----------
    A : (n, n) ndarray
        Error-system matrix Â0 - L Ĉ, 1/s (stable).
    E : (n, n_f) ndarray
        Fault input matrix E_f (LVLH force, N).
    H : (n_r, n) ndarray
        Residual output W Ĉ, m.
    ts_s : float
        Sample period, s.
    rel_tol : float
        Relative tail left out.
    max_len : int
        Longest response computed, samples.
    """
    n_r, n_f = H.shape[0], E.shape[1]
    Phi, Gamma, C_d, D_d, _ = cont2discrete((A, E, H, np.zeros((n_r, n_f))), ts_s, method="bilinear")
    h = np.empty((max_len, n_r, n_f))
    h[0] = D_d
    x = Gamma.copy()  # Φ^{n-1} Γ
    for n in range(1, max_len):
        h[n] = C_d @ x
        x = Phi @ x
    norms = np.linalg.norm(h.reshape(max_len, -1), axis=1)
    tail = np.cumsum(norms[::-1])[::-1]  # tail[n] = Σ_{m ≥ n} ‖h_m‖
    keep = np.flatnonzero(tail <= rel_tol * tail[0])
    length = int(keep[0]) if keep.size else max_len
    return np.ascontiguousarray(h[: max(length, 1)])


@dataclass(frozen=True)
class DirectionAssessment:
    """Every number the direction rule weighs at one sample (see the module doc).

    Attributes
    ----------
    candidate : int
        The thruster named, 1..n_thr, 0 none.
    kind : str
        :data:`EXCESS`, :data:`DEFICIT` or "" (none).
    f_hat : (3,) ndarray
        Estimated fault force G_rf(0)⁺ r̄ over the window, LVLH, N.
    mean_rates : (n_thr,) ndarray
        ū, windowed mean commanded open rates.
    thrust_n : (n_thr,) ndarray
        T_i, each thruster's force when fully open, N.
    cosine : (n_thr,) ndarray
        Cosine between f̂ and each thruster's LVLH direction (excess score); 0 if f̂ = 0.
    excess_max_n : (n_thr,) ndarray
        (1 - ū_i) T_i, the largest excess force, N.
    excess_feasible : (n_thr,) bool ndarray
        ū_i < 1, ‖f̂‖ ≤ (1 + margin) excess_max_n and cosine ≥ ``min_cosine``.
    psi : (n_thr,) ndarray
        ψ̂_i, least-squares loss fraction of the deficit fit; NaN if never commanded.
    match : (n_thr,) ndarray
        ρ_i, cosine in R^{3M} between the fit span's residuals and the deficit prediction φ_i; NaN if undefined.
    deficit_accepted : (n_thr,) bool ndarray
        ū_i ≥ min_rate, 0 < ψ̂_i ≤ 1 + margin and ρ_i ≥ ``min_match``.
    """

    candidate: int
    kind: str
    f_hat: Array
    mean_rates: Array
    thrust_n: Array
    cosine: Array
    excess_max_n: Array
    excess_feasible: Array
    psi: Array
    match: Array
    deficit_accepted: Array

    @property
    def fitted(self) -> float:
        """ψ̂ of a deficit, c = ū + ‖f̂‖/T of an excess, NaN for no candidate."""
        i = self.candidate - 1
        if self.kind == DEFICIT:
            return float(self.psi[i])
        if self.kind == EXCESS:
            return float(self.mean_rates[i] + np.linalg.norm(self.f_hat) / self.thrust_n[i])
        return math.nan

    @property
    def scores(self) -> Array:
        """(n_thr,) signed scores: -ρ_i where the deficit of i is accepted, else the excess cosine."""
        return np.where(self.deficit_accepted, -self.match, self.cosine)


class DirectionRule:
    """Isolation by the fault force's direction, magnitude and time course (an alternative to (33)).

    Each thruster has an excess and a deficit hypothesis; the module doc gives the tests,
    the choice between them and their limits. The candidate is the accepted deficit of
    largest match ρ, else the feasible excess of largest cosine, else 0; exact ties go to the
    lowest index.

    Parameters
    ----------
    dc_gain_pinv : (3, 3) ndarray
        G_rf(0)⁺, N per m.
    thruster_matrix : (3, n_thr) ndarray
        M̄, body frame, N per unit open rate.
    min_rate : float
        Remark 3 threshold, here the least windowed mean rate for a deficit hypothesis.
    fault_response : (L, 3, 3) ndarray, optional
        Markov parameters h_n of the fault error system, m per N (:func:`fault_impulse_response`);
        default G_rf(0) as a single tap (a quasi-static prediction, no memory).
    magnitude_margin : float
        Allowance above the largest physical fault: deficits need ψ̂ ≤ 1 + margin, excesses
        ‖f̂‖ ≤ (1 + margin)(1 - ū_i) T (noise, rise time, delay, unmodelled dynamics).
    min_match : float
        Least ρ of an accepted deficit (ρ² is the share of the fit span's residual energy
        the prediction explains).
    min_cosine : float
        Least cosine between f̂ and a feasible excess direction; 0.5 (60°) lies between the
        directions of one thruster and its neighbours (cosines ±0.33-0.34 in this layout).
    fit_samples : int
        M, the span of the deficit fit, samples (the last M of the history, fewer if it holds
        fewer); longer than the window so that a force that appeared within the span does
        not pass for a deficit present all along (module doc).
    """

    def __init__(
        self,
        dc_gain_pinv: Array,
        thruster_matrix: Array,
        min_rate: float = 0.0,
        fault_response: Array | None = None,
        magnitude_margin: float = 0.5,
        min_match: float = 0.7,
        min_cosine: float = 0.5,
        fit_samples: int = 50,
    ) -> None:
        self.dc_gain_pinv = np.asarray(dc_gain_pinv, dtype=float)
        self.thruster_matrix = np.ascontiguousarray(thruster_matrix, dtype=float)
        self.min_rate = float(min_rate)
        if fault_response is None:
            fault_response = np.linalg.pinv(self.dc_gain_pinv)[None]
        self.fault_response = np.ascontiguousarray(fault_response, dtype=float)
        if self.fault_response.ndim != 3 or self.fault_response.shape[1:] != (3, 3):
            raise ValueError(f"DirectionRule: fault_response must be (L, 3, 3), got {self.fault_response.shape}")
        if fit_samples < 1:
            raise ValueError(f"DirectionRule: fit_samples must be >= 1, got {fit_samples}")
        # taps in the order of numpy's sliding windows (oldest sample first), so one batched
        # matmul gives the convolution
        self._taps_oldest_first = np.ascontiguousarray(self.fault_response[::-1])
        self.magnitude_margin = float(magnitude_margin)
        self.min_match = float(min_match)
        self.min_cosine = float(min_cosine)
        self.fit_samples = int(fit_samples)

    @classmethod
    def from_design(cls, design: Design, min_rate: float = 0.0) -> DirectionRule:
        """The rule for ``design``: its G_rf(0)⁺, its M̄ and the impulse response of its fault error system (16)."""
        Ac = design.cont[0]
        H = design.W @ design.C_model
        dc = H @ np.linalg.solve(-Ac, design.Ef)
        response = fault_impulse_response(Ac, design.Ef, H, design.ts_s)
        return cls(np.linalg.pinv(dc), design.thruster_matrix, min_rate, response)

    @property
    def memory(self) -> int:
        """L, samples of command history the deficit prediction of one sample uses."""
        return int(self.fault_response.shape[0])

    def isolate(self, window: SlidingWindow, body_to_lvlh: Array) -> Isolation:
        a = self.assess(window.residual_history(), window.command_history(), body_to_lvlh, window.count)
        c = a.candidate
        return Isolation(c, (c, c, c), a.scores, a.kind, a.fitted)

    def deficit_prediction(self, commands: Array, body_to_lvlh: Array, n: int) -> Array:
        """(n_thr, n, 3) φ_i(l), the residual a complete loss of each thruster would give at the last n samples, m.

        Parameters
        ----------
        commands : (h, n_thr) ndarray
            Commanded open rates, oldest first, ending at the last sample predicted; before
            the first row the fault error state is taken as zero.
        body_to_lvlh : (3, 3) ndarray
            Body -> LVLH rotation, applied to the whole history (the current one).
        n : int
            Samples predicted.
        """
        taps = self._taps_oldest_first
        length = taps.shape[0]
        need = n + length - 1
        u = commands[-need:]
        if u.shape[0] < need:
            u = np.concatenate([np.zeros((need - u.shape[0], u.shape[1])), u])
        g = body_to_lvlh @ self.thruster_matrix  # (3, n_thr) LVLH force of each thruster fully open, N
        hg = np.einsum("mab,bi->ima", taps, g)  # (n_thr, L, 3) response to each thruster's unit open rate
        view = sliding_window_view(u, length, axis=0)  # (n, n_thr, L): view[l, i, m] = u[l + m, i]
        return -np.matmul(view.transpose(1, 0, 2), hg)

    def assess(self, residuals: Array, commands: Array, body_to_lvlh: Array, window: int) -> DirectionAssessment:
        """Test both hypotheses of every thruster.

        Parameters
        ----------
        residuals : (m, 3) ndarray
            Residuals r(l), oldest first, m; the last ``window`` are the window's, the last
            ``fit_samples`` (or all m if fewer) the deficit fit's.
        commands : (h, n_thr) ndarray
            Commanded open rates, oldest first, h ≥ m, ending at the same sample as ``residuals``.
        body_to_lvlh : (3, 3) ndarray
            Current body -> LVLH rotation.
        window : int
            N, samples of the window (f̂ and ū), ≥ 1.
        """
        r_all = np.asarray(residuals, dtype=float)
        u = np.asarray(commands, dtype=float)
        r = r_all[-window:]
        n_thr = self.thruster_matrix.shape[1]
        mean_rates = u[-window:].mean(axis=0)
        f_hat = self.dc_gain_pinv @ r.mean(axis=0)
        nf = float(np.linalg.norm(f_hat))
        g = body_to_lvlh @ self.thruster_matrix
        thrust = np.linalg.norm(g, axis=0)
        excess_max = (1.0 - mean_rates) * thrust
        nothing = np.zeros(n_thr, dtype=bool)
        nan = np.full(n_thr, np.nan)
        if not (np.isfinite(nf) and nf > 0.0 and np.all(np.isfinite(u))):
            return DirectionAssessment(
                0, "", f_hat, mean_rates, thrust, np.zeros(n_thr), excess_max, nothing, nan, nan, nothing
            )
        cosine = (f_hat @ g) / (nf * thrust)
        # the upper bound only: the windowed estimate lags a fresh fault, so a small ‖f̂‖ says
        # nothing against an excess (module doc)
        excess_ok = (mean_rates < 1.0) & (nf <= (1.0 + self.magnitude_margin) * excess_max)
        excess_ok &= cosine >= self.min_cosine
        r_fit = r_all[-self.fit_samples :]
        phi = self.deficit_prediction(u, body_to_lvlh, r_fit.shape[0])
        pp = np.einsum("ila,ila->i", phi, phi)
        rp = np.einsum("la,ila->i", r_fit, phi)
        rr = float(np.einsum("la,la->", r_fit, r_fit))
        commanded = pp > 0.0
        psi = np.divide(rp, pp, out=nan.copy(), where=commanded)
        match = np.divide(rp, np.sqrt(pp * rr), out=nan.copy(), where=commanded & (rr > 0.0))
        deficit_ok = commanded & eligible_thrusters(mean_rates, self.min_rate)
        deficit_ok &= np.nan_to_num(psi) > 0.0
        deficit_ok &= np.nan_to_num(psi) <= 1.0 + self.magnitude_margin
        deficit_ok &= np.nan_to_num(match, nan=-np.inf) >= self.min_match
        if np.any(deficit_ok):
            candidate, kind = int(np.argmax(np.where(deficit_ok, match, -np.inf))) + 1, DEFICIT
        elif np.any(excess_ok):
            candidate, kind = int(np.argmax(np.where(excess_ok, cosine, -np.inf))) + 1, EXCESS
        else:
            candidate, kind = 0, ""
        return DirectionAssessment(
            candidate, kind, f_hat, mean_rates, thrust, cosine, excess_max, excess_ok, psi, match, deficit_ok
        )
