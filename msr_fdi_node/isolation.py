"""Isolation of the faulty thruster: the rules (cross-correlation (33) with its combinations, direction) and (34).

Sliding sums: every window quantity is a running sum over a ring buffer of the last N
samples (add the new term, subtract the one leaving), O(1) per step. Floating-point drift
of the running sums is removed by an exact recomputation from the ring every
``recompute_every`` steps (amortised O(1)); the tests check the sums against a brute-force
recomputation after 10 000 random steps. The window also keeps the last ``history``
commanded open rates and residuals (beyond N) for the direction rule's deficit hypotheses.

Compiled kernels
----------------
The window's push, the correlation rule and the direction rule are kernels compiled with
:func:`msr_common.jit.njit` (:func:`window_push`, :func:`correlation_isolate`,
:func:`direction_isolate`, ...), on arrays that the classes hold and that the compiled step of
:class:`~msr_fdi_node.fdi.Fdi` passes to them as well. One row of the window's ring holds a
sample's products r_j u_i, its open rates and its residual, so one running sum covers the three
means of (33).

The deficit prediction φ_i(l) = -Σ_n h_n R M̄_i u_i(l-n) (below) is computed as -Y_i(l) R M̄_i with
Y_i(l) = Σ_n h_n u_i(l-n), a 3 × 3 matrix per thruster that does not depend on the rotation. The
Y of a sample does not change while the sample is in the fit span (its memory is in the window's
history, which holds M + L - 1 samples by default), so :meth:`DirectionRule.isolate` computes it
once, for the newest sample, and keeps it: 9 n_thr L multiply-adds per sample instead of the
3 n_thr M L of the whole span. The sums are therefore associated differently from a product
with R M̄ first; ψ̂ and ρ agree with that order to rounding (≈ 1e-15 relative).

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

import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

from msr_common.jit import njit
from msr_fdi_node.gate import all_finite

if TYPE_CHECKING:
    from msr_fdi_node.design import Design

Array = NDArray[np.float64]
Ints = NDArray[np.int64]
Flags = NDArray[np.bool_]

EXCESS = "excess"
"""Isolation kind: more force than commanded (stuck open, stuck at c > u)."""
DEFICIT = "deficit"
"""Isolation kind: less force than commanded (stuck closed, loss of efficiency)."""
KINDS = ("", EXCESS, DEFICIT)
"""The kinds by the code the direction kernels return: 0 none, 1 excess, 2 deficit."""
_NO_KIND, _EXCESS, _DEFICIT = 0, 1, 2


def _floats(a: Array) -> Array:
    return np.asarray(a, dtype=np.float64)


# ------------------------------------------------------------------------------------ sliding window
# SlidingWindow.ints: its integer state, which the kernels advance
HEAD = 0
"""Ring slot of the next sample."""
COUNT = 1
"""Samples in the window (≤ N)."""
SINCE = 2
"""Pushes since the last exact recomputation of the sums."""
HIST_HEAD = 3
"""History slot of the next sample."""
HIST_COUNT = 4
"""Samples in the history (≤ ``history``)."""
PUSHED = 5
"""Pushes since the last clear (the push index of the next sample)."""
LAST_NONFINITE = 6
"""Push index of the last sample whose open rates were not all finite, -1 if none since the clear."""
WINDOW_ID = 7
"""A number no other window has, so that what a rule keeps of one window is not taken for another's."""
EPOCH = 8
"""Clears since construction."""
N_INTS = 9

_WINDOW_IDS = itertools.count()


@njit
def window_recompute(ring: Array, sums: Array, ints: Ints) -> None:
    """Exact recomputation of the running sums from the ring (empty slots are zero), oldest slot first."""
    sums[:] = ring[0]
    for slot in range(1, ring.shape[0]):
        sums += ring[slot]
    ints[SINCE] = 0


@njit
def window_clear(ring: Array, sums: Array, hist: Array, ints: Ints) -> None:
    """Empty the window and the history (a new epoch: what a rule kept of the window is stale)."""
    ring[:] = 0.0
    sums[:] = 0.0
    hist[:] = 0.0
    for k in (HEAD, COUNT, SINCE, HIST_HEAD, HIST_COUNT, PUSHED):
        ints[k] = 0
    ints[LAST_NONFINITE] = -1
    ints[EPOCH] += 1


@njit
def window_push(
    ring: Array, sums: Array, hist: Array, ints: Ints, r: Array, u_thr: Array, recompute_every: int
) -> None:
    """Add the sample (r (n_r,), u_thr (n_thr,)) to the window and the history; the oldest leaves a full one.

    A ring row is [r_j u_i (j major, n_r n_thr) | u_thr (n_thr) | r (n_r)], so that the running sum of the
    rows, ``sums``, holds Σ r_j u_i, Σ u_i and Σ r_j of eq. (33); a history row is [u_thr | r], written
    twice (:func:`history_end`).
    """
    n_r, n_thr = r.shape[0], u_thr.shape[0]
    n_p = n_r * n_thr
    head = ints[HEAD]
    row = ring[head]
    sums -= row
    for j in range(n_r):
        for i in range(n_thr):
            row[j * n_thr + i] = r[j] * u_thr[i]
    row[n_p : n_p + n_thr] = u_thr
    row[n_p + n_thr :] = r
    sums += row
    ints[HEAD] = (head + 1) % ring.shape[0]
    ints[COUNT] = min(ints[COUNT] + 1, ring.shape[0])
    history = hist.shape[0] // 2
    slot = ints[HIST_HEAD]
    for copy in (slot, slot + history):
        hist[copy, :n_thr] = u_thr
        hist[copy, n_thr:] = r
    ints[HIST_HEAD] = (slot + 1) % history
    ints[HIST_COUNT] = min(ints[HIST_COUNT] + 1, history)
    if not all_finite(u_thr):
        ints[LAST_NONFINITE] = ints[PUSHED]
    ints[PUSHED] += 1
    ints[SINCE] += 1
    if ints[SINCE] >= recompute_every:
        window_recompute(ring, sums, ints)


@njit
def history_end(ints: Ints, history: int) -> int:
    """The row after the newest sample of a window's history (``SlidingWindow.hist``, 2 ``history`` rows).

    Each sample is written at its slot and ``history`` rows further, so the newest k ≤ ``history``
    samples are the rows [end - k, end), oldest first: a view, which the kernels read without a copy.
    """
    return (ints[HIST_HEAD] - 1) % history + history + 1


class SlidingWindow:
    """Windowed means of r_j(l) u_i(l), u_i(l) and r_j(l) over the last N samples (eq. 33).

    A thin holder of the arrays the kernels :func:`window_push`, :func:`window_clear` and
    :func:`window_recompute` work on (and the isolation rules read).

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

    Attributes
    ----------
    ring : (N, n_r n_thr + n_thr + n_r) ndarray
        The window's samples, one row each (:func:`window_push`); empty slots are zero.
    sums : (n_r n_thr + n_thr + n_r,) ndarray
        The running sum of the ring's rows.
    hist : (2 history, n_thr + n_r) ndarray
        Ring of the last ``history`` samples, [u_thr | r] per row, each written twice (:func:`history_end`).
    ints : (N_INTS,) int64 ndarray
        The integer state (:data:`HEAD`, :data:`COUNT`, ... :data:`EPOCH`).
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
        self.n_r, self.n_thr = int(n_r), int(n_thr)
        width = self.n_r * self.n_thr + self.n_thr + self.n_r
        self.ring = np.zeros((self.window, width))
        self.sums = np.zeros(width)
        self.hist = np.zeros((2 * history, self.n_thr + self.n_r))
        self.ints = np.zeros(N_INTS, dtype=np.int64)
        self.ints[WINDOW_ID] = next(_WINDOW_IDS)
        self.clear()

    @property
    def count(self) -> int:
        """Samples in the window (N once full)."""
        return int(self.ints[COUNT])

    @property
    def history_count(self) -> int:
        """Samples in the history (``history`` once full)."""
        return int(self.ints[HIST_COUNT])

    def clear(self) -> None:
        """Empty the window and the histories."""
        window_clear(self.ring, self.sums, self.hist, self.ints)

    def push(self, r: Array, u_thr: Array) -> None:
        """Add the sample (r (n_r,), u_thr (n_thr,)); the oldest leaves when the window is full."""
        window_push(self.ring, self.sums, self.hist, self.ints, _floats(r), _floats(u_thr), self.recompute_every)

    def recompute(self) -> None:
        """Exact recomputation of the running sums from the ring (empty slots are zero)."""
        window_recompute(self.ring, self.sums, self.ints)

    def _sum_parts(self) -> tuple[Array, Array, Array]:
        n_p = self.n_r * self.n_thr
        s = self.sums
        return s[:n_p].reshape(self.n_r, self.n_thr), s[n_p : n_p + self.n_thr], s[n_p + self.n_thr :]

    def correlations(self) -> Array:
        """(n_r, n_thr) (1/N) Σ r_j(l) u_thr_i(l) over the samples held (N once full), eq. (33)."""
        return self._sum_parts()[0] / max(self.count, 1)

    def mean_rates(self) -> Array:
        """(n_thr,) windowed mean open rate of each thruster (Remark 3)."""
        return self._sum_parts()[1] / max(self.count, 1)

    def mean_residual(self) -> Array:
        """(n_r,) windowed mean residual, m."""
        return self._sum_parts()[2] / max(self.count, 1)

    def raw_sums(self) -> tuple[Array, Array, Array]:
        """Copies of the running sums (products, rates, residuals), for checks."""
        prod, rates, res = self._sum_parts()
        return prod.copy(), rates.copy(), res.copy()

    def residuals(self) -> Array:
        """(count, n_r) the residuals r(l) held, oldest first, m (a copy)."""
        slots = (int(self.ints[HEAD]) - self.count + np.arange(self.count)) % self.window
        return self.ring[slots, self.n_r * self.n_thr + self.n_thr :]

    def _history(self) -> Array:
        end = history_end(self.ints, self.history)
        return self.hist[end - self.history_count : end]

    def command_history(self) -> Array:
        """(history_count, n_thr) the commanded open rates u_thr(l) of the last ``history`` samples, oldest first.

        Its last ``count`` rows are the window's own samples (a copy).
        """
        return self._history()[:, : self.n_thr].copy()

    def residual_history(self) -> Array:
        """(history_count, n_r) the residuals r(l) of the same samples as :meth:`command_history`, m (a copy)."""
        return self._history()[:, self.n_thr :].copy()


# ------------------------------------------------------------------------------------ correlation rule (33)
@njit
def eligible_thrusters(mean_rates: Array, min_rate: float) -> Flags:
    """Boolean mask (n_thr,) of thrusters taken into account: windowed mean rate ≥ ``min_rate`` (Remark 3).

    ``min_rate = 0`` keeps every thruster (the paper's simulations).
    """
    if min_rate <= 0.0:
        return np.ones(mean_rates.shape[0], dtype=np.bool_)
    return mean_rates >= min_rate


@njit
def _argmin_abs(values: Array, eligible: Flags) -> int:
    """numpy's argmin of where(eligible, |values|, inf): the first smallest, or the first NaN."""
    best, k = np.inf, 0
    for i in range(values.shape[0]):
        v = abs(values[i]) if eligible[i] else np.inf
        if np.isnan(v):
            return i
        if v < best:
            best, k = v, i
    return k


@njit
def per_residual_sigma(corr: Array, eligible: Flags) -> Ints:
    """σ_j = 1 + argmin_i |corr[j, i]| over eligible thrusters, eq. (33); (n_r,) ints, 0 if none eligible.

    Ties go to the lowest thruster index (as numpy's argmin).
    """
    sigma = np.zeros(corr.shape[0], dtype=np.int64)
    if not eligible.any():
        return sigma
    for j in range(corr.shape[0]):
        sigma[j] = _argmin_abs(corr[j], eligible) + 1
    return sigma


@njit
def combine_smallest(corr: Array, eligible: Flags) -> int:
    """Mode 1: the thruster of the smallest |correlation| over all residuals and eligible thrusters (0 if none).

    Ties go to the first in row-major order (residual, then thruster), as numpy's argmin of the matrix.
    """
    if not eligible.any():
        return 0
    best, k = np.inf, 0
    for j in range(corr.shape[0]):
        for i in range(corr.shape[1]):
            v = abs(corr[j, i]) if eligible[i] else np.inf
            if np.isnan(v):
                return i + 1
            if v < best:
                best, k = v, i
    return k + 1


@njit
def combine_single(sigma: Ints, residual: int) -> int:
    """Mode 2: σ = σ_j of the one residual ``residual`` (1-based)."""
    return int(sigma[residual - 1])


@njit
def combine_vote(sigma: Ints, corr: Array) -> int:
    """Mode 3: majority vote of the σ_j (0 = no vote).

    The index named by the most residuals wins. Tie rule (e.g. three different σ_j, or one
    vote each for two indices): among the tied indices, the one whose own smallest
    |correlation| (over the residuals that voted for it) is smallest; remaining exact ties go to
    the lowest index. Returns 0 when no residual votes.
    """
    votes = np.zeros(max(sigma.max(), 0) + 1, dtype=np.int64)
    for s in sigma:
        if s > 0:
            votes[s] += 1
    top = votes[1:].max() if votes.shape[0] > 1 else 0
    if top == 0:
        return 0
    chosen, chosen_strength, tied = 0, np.inf, 0
    for i in range(1, votes.shape[0]):  # lowest index first: it keeps exact ties
        if votes[i] != top:
            continue
        tied += 1
        strength = np.inf
        first = True
        for j in range(sigma.shape[0]):
            if sigma[j] == i:
                v = abs(corr[j, i - 1])
                if first or v < strength:  # Python's min: the first, replaced only by a smaller value
                    strength, first = v, False
        if tied == 1 or strength < chosen_strength:
            chosen, chosen_strength = i, strength
    return chosen


@njit
def combined_correlations(corr: Array) -> Array:
    """(n_thr,) per thruster, the signed correlation of smallest magnitude over the residuals."""
    out = np.empty(corr.shape[1])
    every = np.ones(corr.shape[0], dtype=np.bool_)
    for i in range(corr.shape[1]):
        out[i] = corr[_argmin_abs(corr[:, i], every), i]
    return out


SMALLEST, SINGLE, VOTE = 0, 1, 2
"""Codes of the combinations of (33) for :func:`correlation_isolate`."""
COMBINATIONS = {"smallest": SMALLEST, "single": SINGLE, "vote": VOTE}


@njit
def correlation_isolate(
    sums: Array,
    count: int,
    n_r: int,
    combination: int,
    single_residual: int,
    min_rate: float,
    sigma: Ints,
    scores: Array,
) -> int:
    """σ(k) of the correlation rule from a window's running sums (:func:`window_push`); writes σ_j and the scores.

    Parameters
    ----------
    sums : (n_r n_thr + n_thr + n_r,) ndarray
        ``SlidingWindow.sums``; ``count`` the samples they hold.
    combination : int
        :data:`SMALLEST`, :data:`SINGLE` or :data:`VOTE`; ``single_residual`` 1..n_r for SINGLE.
    min_rate : float
        Remark 3.
    sigma : (n_r,) int64 ndarray
        Output: σ_j (33).
    scores : (n_thr,) ndarray
        Output: what the combination ranked (``FdiSample.correlations``).
    """
    n_thr = scores.shape[0]
    n_p = n_r * n_thr
    d = float(max(count, 1))
    corr = np.empty((n_r, n_thr))
    for j in range(n_r):
        for i in range(n_thr):
            corr[j, i] = sums[j * n_thr + i] / d
    elig = eligible_thrusters(sums[n_p : n_p + n_thr] / d, min_rate)
    sigma[:] = per_residual_sigma(corr, elig)
    if combination == SINGLE:
        scores[:] = corr[single_residual - 1]
        return combine_single(sigma, single_residual)
    scores[:] = combined_correlations(corr)
    if combination == SMALLEST:
        return combine_smallest(corr, elig)
    return combine_vote(sigma, corr)


# ------------------------------------------------------------------------------------ confirmation (34)
LAST, RUN = 0, 1
"""Indices in a confirmation state array: the last σ fed, and how many times in a row it came."""


@njit
def confirm(state: Ints, n_c: int, sigma: int) -> bool:
    """Feed σ(k) to the confirmation (34) of state ``state`` (2,) (:data:`LAST`, :data:`RUN`), in place.

    True when the last ``n_c`` values are equal and non-zero.
    """
    if sigma != 0 and sigma == state[LAST]:
        state[RUN] += 1
    else:
        state[RUN] = 1 if sigma != 0 else 0
    state[LAST] = sigma
    return state[RUN] >= n_c


class ConfirmationWindow:
    """Confirmation (34): σ(k) = σ(k-1) = ... = σ(k-N_c+1) ≠ 0 confirms σ(k).

    A thin holder of the state array :func:`confirm` advances (the compiled step of
    :class:`~msr_fdi_node.fdi.Fdi` advances the same array).

    Parameters
    ----------
    n_c : int
        N_c, samples (N_c = 1 confirms at once).
    """

    def __init__(self, n_c: int) -> None:
        if n_c < 1:
            raise ValueError(f"ConfirmationWindow: n_c must be >= 1, got {n_c}")
        self.n_c = int(n_c)
        self.state = np.zeros(2, dtype=np.int64)
        """(2,) the last σ fed and its run length (:data:`LAST`, :data:`RUN`)."""

    @property
    def last(self) -> int:
        """The last σ fed (0 none)."""
        return int(self.state[LAST])

    @property
    def run(self) -> int:
        """How many times in a row :attr:`last` came (0 when it is 0)."""
        return int(self.state[RUN])

    def reset(self) -> None:
        self.state[:] = 0

    def update(self, sigma: int) -> bool:
        """Feed σ(k); True when the last N_c values are equal and non-zero."""
        return confirm(self.state, self.n_c, int(sigma))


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
        if combination not in COMBINATIONS:
            raise ValueError(f"CorrelationRule: combination must be one of {sorted(COMBINATIONS)}, got {combination!r}")
        self.combination = combination
        self._code = COMBINATIONS[combination]
        self.single_residual = int(single_residual)
        self.min_rate = float(min_rate)
        self._sigma = np.zeros(3, dtype=np.int64)
        self.arguments = (CORRELATION, self._code, self.single_residual, self.min_rate, *_NO_DIRECTION)
        """The arguments of :func:`rule_isolate` that name this rule (those before the window's)."""

    def isolate(self, window: SlidingWindow, body_to_lvlh: Array) -> Isolation:
        scores = np.empty(window.n_thr)
        sig = self._sigma
        cand = correlation_isolate(
            window.sums, window.count, window.n_r, self._code, self.single_residual, self.min_rate, sig, scores
        )
        return Isolation(cand, (int(sig[0]), int(sig[1]), int(sig[2])), scores)


# ------------------------------------------------------------------------------------ direction rule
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
    from scipy.signal import cont2discrete  # once per design: 0.7 s of every FDI node's start otherwise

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


# rows of the numbers table the direction kernels fill (DirectionAssessment's per-thruster arrays)
MEAN_RATES, THRUST, COSINE, EXCESS_MAX, PSI, MATCH, SCORES = range(7)
N_NUMBERS = 7
EXCESS_OK, DEFICIT_OK = 0, 1
# DirectionRule cache key: the window (WINDOW_ID, EPOCH) and the push index up to which Y is kept
KEY_WINDOW, KEY_EPOCH, KEY_CACHED_TO = 0, 1, 2


@njit
def _command_response(taps: Array, commands: Array, row: int, available: int, out: Array) -> None:
    """Y_i(l) = Σ_{n < min(L, available)} h_n u_i(l - n) of each thruster, into ``out`` (n_thr, 9), m per unit rate.

    ``taps`` (L, 9) are the Markov parameters h_n (3 × 3, row major); ``commands`` (h, ≥ n_thr) holds
    u_i(l) at ``row`` and the earlier samples above it; ``available`` of them (``row`` included) are real,
    the fault error state is zero before. Zero rates are skipped: they add nothing (exactly).
    """
    acc = np.empty(9)  # one thruster's sums, local so that they can stay in registers
    for i in range(out.shape[0]):
        acc[:] = 0.0
        for n in range(min(taps.shape[0], available)):
            c = commands[row - n, i]
            if c != 0.0:
                for ab in range(9):
                    acc[ab] += taps[n, ab] * c
        out[i] = acc


@njit
def _phi(Y: Array, g: Array, out: Array) -> None:
    """φ_i(l) = -Y_i(l) g_i (n_thr, 3): the residual, m, of the complete loss of each thruster (module doc)."""
    for i in range(out.shape[0]):
        for a in range(3):
            out[i, a] = -(Y[i, 3 * a] * g[0, i] + Y[i, 3 * a + 1] * g[1, i] + Y[i, 3 * a + 2] * g[2, i])


@njit
def _rotated_thrusters(body_to_lvlh: Array, thruster_matrix: Array, thrust: Array) -> Array:
    """g = R M̄ (3, n_thr), each thruster's LVLH force fully open, N; its norms T_i into ``thrust``."""
    g = np.dot(body_to_lvlh, thruster_matrix)
    for i in range(g.shape[1]):
        thrust[i] = np.sqrt(g[0, i] * g[0, i] + g[1, i] * g[1, i] + g[2, i] * g[2, i])
    return g


@njit
def _mean_rows(a: Array, n: int) -> Array:
    """Mean of the last ``n`` rows of ``a`` (m, c) (all if fewer), summed oldest first as numpy's mean(axis=0)."""
    n = min(n, a.shape[0])
    first = a.shape[0] - n
    s = a[first].copy() if n > 0 else np.zeros(a.shape[1])
    for k in range(first + 1, a.shape[0]):
        s += a[k]
    return s / n


@njit
def _nan_to_num(x: float, nan: float) -> float:
    """np.nan_to_num of one value: NaN -> ``nan``, ±inf -> ± the largest float."""
    if np.isnan(x):
        return nan
    if np.isinf(x):
        return np.finfo(np.float64).max if x > 0 else -np.finfo(np.float64).max
    return x


@njit
def direction_scores(deficit_ok: Flags, match: Array, cosine: Array, out: Array) -> None:
    """(n_thr,) signed scores into ``out``: -ρ_i where the deficit of i is accepted, else the excess cosine."""
    for i in range(out.shape[0]):
        out[i] = -match[i] if deficit_ok[i] else cosine[i]


@njit
def direction_fitted(candidate: int, kind: int, psi: Array, mean_rates: Array, f_norm: float, thrust: Array) -> float:
    """ψ̂ of a deficit, c = ū + ‖f̂‖/T of an excess, NaN for no candidate (``kind`` a :data:`KINDS` code)."""
    i = candidate - 1
    if kind == _DEFICIT:
        return psi[i]
    if kind == _EXCESS:
        return mean_rates[i] + f_norm / thrust[i]
    return math.nan


@njit
def _direction(
    dc_gain_pinv: Array,
    thruster_matrix: Array,
    taps: Array,
    body_to_lvlh: Array,
    residuals: Array,
    commands: Array,
    window: int,
    commands_finite: bool,
    newest: int,
    cache: Array,
    key: Ints,
    min_rate: float,
    margin: float,
    min_match: float,
    min_cosine: float,
    f_hat: Array,
    numbers: Array,
    flags: Flags,
) -> tuple[int, int, float]:
    """Both hypotheses of every thruster (:meth:`DirectionRule.assess`); returns (candidate, kind code, fitted).

    ``residuals`` (m, 3) and ``commands`` (h, n_thr) end at the same sample, whose index in the stream is
    ``newest``. The deficit fit spans the last M = min(len(cache), m) samples; ``cache`` (≥ M, n_thr, 9)
    holds Y of stream index p at row p % len(cache), for p from ``key[KEY_CACHED_TO] - len(cache)`` to
    ``key[KEY_CACHED_TO] - 1``; the rows of the span not among them are computed and ``key[KEY_CACHED_TO]``
    advanced. Outputs: f̂ (3,), ``numbers`` (N_NUMBERS, n_thr) and ``flags`` (2, n_thr).
    """
    n_thr = thruster_matrix.shape[1]
    mean_rates, thrust, cosine, excess_max = numbers[MEAN_RATES], numbers[THRUST], numbers[COSINE], numbers[EXCESS_MAX]
    psi, match = numbers[PSI], numbers[MATCH]
    excess_ok, deficit_ok = flags[EXCESS_OK], flags[DEFICIT_OK]
    mean_rates[:] = _mean_rows(commands, window)
    f_hat[:] = np.dot(dc_gain_pinv, _mean_rows(residuals, window))
    nf = np.sqrt(np.dot(f_hat, f_hat))  # np.linalg.norm
    g = _rotated_thrusters(body_to_lvlh, thruster_matrix, thrust)
    excess_max[:] = (1.0 - mean_rates) * thrust
    flags[:] = False
    psi[:] = np.nan
    match[:] = np.nan
    if not (np.isfinite(nf) and nf > 0.0 and commands_finite):
        cosine[:] = 0.0
        numbers[SCORES] = cosine
        return 0, _NO_KIND, math.nan
    cosine[:] = np.dot(f_hat, g) / (nf * thrust)
    # the upper bound only: the windowed estimate lags a fresh fault, so a small ‖f̂‖ says
    # nothing against an excess (module doc)
    bound = 1.0 + margin
    for i in range(n_thr):
        excess_ok[i] = mean_rates[i] < 1.0 and nf <= bound * excess_max[i] and cosine[i] >= min_cosine
    # the deficit fit over the last M samples: Y of the samples not kept yet, then φ = -Y g
    size = cache.shape[0]
    m = min(size, residuals.shape[0])
    first = newest - m + 1
    start = max(key[KEY_CACHED_TO], first)
    for p in range(start, newest + 1):
        row = commands.shape[0] - 1 - (newest - p)
        _command_response(taps, commands, row, row + 1, cache[p % size])
    key[KEY_CACHED_TO] = newest + 1
    pp = np.zeros(n_thr)
    rp = np.zeros(n_thr)
    rr = 0.0
    phi = np.empty((n_thr, 3))
    offset = residuals.shape[0] - m
    for k in range(m):
        _phi(cache[(first + k) % size], g, phi)
        r = residuals[offset + k]
        rr += r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
        for i in range(n_thr):
            pp[i] += phi[i, 0] * phi[i, 0] + phi[i, 1] * phi[i, 1] + phi[i, 2] * phi[i, 2]
            rp[i] += r[0] * phi[i, 0] + r[1] * phi[i, 1] + r[2] * phi[i, 2]
    eligible = eligible_thrusters(mean_rates, min_rate)
    for i in range(n_thr):
        if pp[i] > 0.0:  # commanded at all over the span and its memory
            psi[i] = rp[i] / pp[i]
            if rr > 0.0:
                match[i] = rp[i] / np.sqrt(pp[i] * rr)
            fit = _nan_to_num(psi[i], 0.0)
            deficit_ok[i] = eligible[i] and 0.0 < fit <= bound and _nan_to_num(match[i], -np.inf) >= min_match
    candidate, kind, best = 0, _NO_KIND, -np.inf
    for i in range(n_thr):
        if deficit_ok[i] and (kind != _DEFICIT or match[i] > best):  # the largest ρ; ties to the lowest index
            candidate, kind, best = i + 1, _DEFICIT, match[i]
    if kind == _NO_KIND:
        for i in range(n_thr):
            if excess_ok[i] and (kind != _EXCESS or cosine[i] > best):
                candidate, kind, best = i + 1, _EXCESS, cosine[i]
    direction_scores(deficit_ok, match, cosine, numbers[SCORES])
    return candidate, kind, direction_fitted(candidate, kind, psi, mean_rates, nf, thrust)


@njit
def direction_isolate(
    dc_gain_pinv: Array,
    thruster_matrix: Array,
    taps: Array,
    body_to_lvlh: Array,
    hist: Array,
    ints: Ints,
    count: int,
    cache: Array,
    key: Ints,
    min_rate: float,
    margin: float,
    min_match: float,
    min_cosine: float,
    f_hat: Array,
    numbers: Array,
    flags: Flags,
) -> tuple[int, int, float]:
    """:func:`_direction` on a window's history (``SlidingWindow.hist`` and ``.ints``, ``count`` its N), in place.

    Y is kept in ``cache`` for the window and epoch ``key`` names, when the history holds the fit span and
    the memory (M + L - 1 samples): a sample's Y then does not change while it is in the span.
    """
    n_thr = thruster_matrix.shape[1]
    history = hist.shape[0] // 2
    held = ints[HIST_COUNT]
    end = history_end(ints, history)
    commands, residuals = hist[end - held : end, :n_thr], hist[end - held : end, n_thr:]
    span = cache.shape[0] + taps.shape[0] - 1
    if key[KEY_WINDOW] != ints[WINDOW_ID] or key[KEY_EPOCH] != ints[EPOCH] or history < span:
        key[KEY_WINDOW], key[KEY_EPOCH], key[KEY_CACHED_TO] = ints[WINDOW_ID], ints[EPOCH], 0  # nothing kept
    finite = ints[LAST_NONFINITE] < ints[PUSHED] - held  # no non-finite rates left in the history
    return _direction(
        dc_gain_pinv,
        thruster_matrix,
        taps,
        body_to_lvlh,
        residuals,
        commands,
        count,
        finite,
        ints[PUSHED] - 1,
        cache,
        key,
        min_rate,
        margin,
        min_match,
        min_cosine,
        f_hat,
        numbers,
        flags,
    )


@njit
def direction_assess(
    dc_gain_pinv: Array,
    thruster_matrix: Array,
    taps: Array,
    body_to_lvlh: Array,
    residuals: Array,
    commands: Array,
    window: int,
    fit_samples: int,
    min_rate: float,
    margin: float,
    min_match: float,
    min_cosine: float,
    f_hat: Array,
    numbers: Array,
    flags: Flags,
) -> tuple[int, int, float]:
    """:func:`_direction` on arrays given in full (nothing kept between calls)."""
    cache = np.empty((max(1, min(fit_samples, residuals.shape[0])), thruster_matrix.shape[1], 9))
    key = np.zeros(3, dtype=np.int64)
    return _direction(
        dc_gain_pinv,
        thruster_matrix,
        taps,
        body_to_lvlh,
        residuals,
        commands,
        window,
        all_finite(commands),
        residuals.shape[0] - 1,
        cache,
        key,
        min_rate,
        margin,
        min_match,
        min_cosine,
        f_hat,
        numbers,
        flags,
    )


@njit
def predict_deficits(taps: Array, thruster_matrix: Array, body_to_lvlh: Array, commands: Array, n: int) -> Array:
    """(n_thr, n, 3) φ_i(l) of the last n samples of ``commands`` (h, n_thr), m (see ``DirectionRule``).

    ``taps`` (L, 9) are h_n row major, ``thruster_matrix`` M̄ (3, n_thr), ``body_to_lvlh`` R (3, 3).
    """
    n_thr = thruster_matrix.shape[1]
    g = _rotated_thrusters(body_to_lvlh, thruster_matrix, np.empty(n_thr))
    out = np.empty((n_thr, n, 3))
    Y = np.empty((n_thr, 9))
    phi = np.empty((n_thr, 3))
    for k in range(n):
        row = commands.shape[0] - n + k
        _command_response(taps, commands, row, row + 1, Y)
        _phi(Y, g, phi)
        out[:, k, :] = phi
    return out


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
        f_norm = math.sqrt(float(np.dot(self.f_hat, self.f_hat)))
        code = KINDS.index(self.kind)
        return direction_fitted(self.candidate, code, self.psi, self.mean_rates, f_norm, self.thrust_n)

    @property
    def scores(self) -> Array:
        """(n_thr,) signed scores: -ρ_i where the deficit of i is accepted, else the excess cosine."""
        out = np.empty(self.cosine.shape[0])
        direction_scores(self.deficit_accepted, self.match, self.cosine, out)
        return out


class DirectionRule:
    """Isolation by the fault force's direction, magnitude and time course (an alternative to (33)).

    Each thruster has an excess and a deficit hypothesis; the module doc gives the tests,
    the choice between them and their limits. The candidate is the accepted deficit of
    largest match ρ, else the feasible excess of largest cosine, else 0; exact ties go to the
    lowest index. The rule keeps, between calls of :meth:`isolate` on one window, the part of the
    deficit prediction that does not depend on the rotation (module doc, "Compiled kernels").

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
        self.dc_gain_pinv = np.ascontiguousarray(dc_gain_pinv, dtype=float)
        self.thruster_matrix = np.ascontiguousarray(thruster_matrix, dtype=float)
        self.min_rate = float(min_rate)
        if fault_response is None:
            fault_response = np.linalg.pinv(self.dc_gain_pinv)[None]
        self.fault_response = np.ascontiguousarray(fault_response, dtype=float)
        if self.fault_response.ndim != 3 or self.fault_response.shape[1:] != (3, 3):
            raise ValueError(f"DirectionRule: fault_response must be (L, 3, 3), got {self.fault_response.shape}")
        if fit_samples < 1:
            raise ValueError(f"DirectionRule: fit_samples must be >= 1, got {fit_samples}")
        self._taps = self.fault_response.reshape(self.fault_response.shape[0], 9)  # h_n row major, as the kernels
        self.magnitude_margin = float(magnitude_margin)
        self.min_match = float(min_match)
        self.min_cosine = float(min_cosine)
        self.fit_samples = int(fit_samples)
        n_thr = self.thruster_matrix.shape[1]
        self._cache = np.zeros((self.fit_samples, n_thr, 9))
        self._key = np.full(3, -1, dtype=np.int64)
        self._f_hat = np.zeros(3)
        self._numbers = np.zeros((N_NUMBERS, n_thr))
        self._flags = np.zeros((2, n_thr), dtype=np.bool_)
        self.arguments = (
            DIRECTION,
            SMALLEST,
            1,
            self.min_rate,
            self.dc_gain_pinv,
            self.thruster_matrix,
            self._taps,
            self._cache,
            self._key,
            self.magnitude_margin,
            self.min_match,
            self.min_cosine,
            self._f_hat,
            self._numbers,
            self._flags,
        )
        """The arguments of :func:`rule_isolate` that name this rule (those before the window's): its arrays,
        which it advances in place (never replaced)."""

    @classmethod
    def from_design(cls, design: Design, min_rate: float = 0.0) -> DirectionRule:
        """The rule for ``design``: its G_rf(0)⁺, its M̄ and the impulse response of its fault error system (16)."""
        Ac = design.cont[0]
        H = design.W @ design.C_model
        dc = H @ np.linalg.solve(-Ac, design.Ef)
        return cls(np.linalg.pinv(dc), design.thruster_matrix, min_rate, design.fault_response)

    @property
    def memory(self) -> int:
        """L, samples of command history the deficit prediction of one sample uses."""
        return int(self.fault_response.shape[0])

    def isolate(self, window: SlidingWindow, body_to_lvlh: Array) -> Isolation:
        candidate, kind, fitted = direction_isolate(
            self.dc_gain_pinv,
            self.thruster_matrix,
            self._taps,
            _floats(body_to_lvlh),
            window.hist,
            window.ints,
            window.count,
            self._cache,
            self._key,
            self.min_rate,
            self.magnitude_margin,
            self.min_match,
            self.min_cosine,
            self._f_hat,
            self._numbers,
            self._flags,
        )
        c = candidate
        return Isolation(c, (c, c, c), self._numbers[SCORES].copy(), KINDS[kind], fitted)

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
        u = np.ascontiguousarray(commands, dtype=float)
        return predict_deficits(self._taps, self.thruster_matrix, _floats(body_to_lvlh), u, int(n))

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
        n_thr = self.thruster_matrix.shape[1]
        f_hat, numbers, flags = np.empty(3), np.empty((N_NUMBERS, n_thr)), np.zeros((2, n_thr), dtype=np.bool_)
        candidate, kind, _ = direction_assess(
            self.dc_gain_pinv,
            self.thruster_matrix,
            self._taps,
            _floats(body_to_lvlh),
            np.ascontiguousarray(residuals, dtype=float),
            np.ascontiguousarray(commands, dtype=float),
            int(window),
            self.fit_samples,
            self.min_rate,
            self.magnitude_margin,
            self.min_match,
            self.min_cosine,
            f_hat,
            numbers,
            flags,
        )
        return DirectionAssessment(
            candidate,
            KINDS[kind],
            f_hat,
            numbers[MEAN_RATES],
            numbers[THRUST],
            numbers[COSINE],
            numbers[EXCESS_MAX],
            flags[EXCESS_OK],
            numbers[PSI],
            numbers[MATCH],
            flags[DEFICIT_OK],
        )


# ------------------------------------------------------------------------------------ the rule by its code
CORRELATION, DIRECTION = 0, 1
"""Codes of the isolation rules for :func:`rule_isolate` (:class:`CorrelationRule`, :class:`DirectionRule`)."""

_NO_DIRECTION = (
    np.zeros((0, 0)),
    np.zeros((0, 0)),
    np.zeros((0, 0)),
    np.zeros((0, 0, 0)),
    np.zeros(0, dtype=np.int64),
    0.0,
    0.0,
    0.0,
    np.zeros(0),
    np.zeros((0, 0)),
    np.zeros((0, 0), dtype=np.bool_),
)
"""The direction rule's arguments of :func:`rule_isolate` for a correlation rule, which has none: empty arrays
of the kernel's types, never read."""


@njit
def rule_isolate(
    rule: int,
    combination: int,
    single_residual: int,
    min_rate: float,
    dc_gain_pinv: Array,
    thruster_matrix: Array,
    taps: Array,
    cache: Array,
    key: Ints,
    margin: float,
    min_match: float,
    min_cosine: float,
    f_hat: Array,
    numbers: Array,
    flags: Flags,
    sums: Array,
    hist: Array,
    ints: Ints,
    n_r: int,
    body_to_lvlh: Array,
    sigma: Ints,
    scores: Array,
) -> int:
    """σ(k) of the rule coded ``rule`` (:data:`CORRELATION`, :data:`DIRECTION`) from a window; writes σ_j, scores.

    The arguments up to ``flags`` are a rule's ``arguments`` (:func:`correlation_isolate`'s, then
    :func:`direction_isolate`'s; the other rule's are not read); then the window's arrays
    (:class:`SlidingWindow` ``sums``, ``hist``, ``ints``, its residuals ``n_r``) and the current body -> LVLH
    rotation R (3, 3). Outputs: ``sigma`` (n_r,) the σ_j of (33) (the direction rule repeats its candidate) and
    ``scores`` (n_thr,) what the rule ranked, as :meth:`CorrelationRule.isolate` and :meth:`DirectionRule.isolate`.
    """
    if rule == DIRECTION:
        candidate, _, _ = direction_isolate(
            dc_gain_pinv,
            thruster_matrix,
            taps,
            body_to_lvlh,
            hist,
            ints,
            ints[COUNT],
            cache,
            key,
            min_rate,
            margin,
            min_match,
            min_cosine,
            f_hat,
            numbers,
            flags,
        )
        sigma[:] = candidate
        scores[:] = numbers[SCORES]
        return candidate
    return correlation_isolate(sums, ints[COUNT], n_r, combination, single_residual, min_rate, sigma, scores)
