"""A signature-matched GLR test for every thruster fault kind (Willsky & Jones 1976), as an FDI scheme.

Why another scheme
------------------
The paper's decision (32) tests ‖r(k)‖ against J_T, about 0.9 N of constant force on this chaser. A
stuck-closed thruster or a 50 % loss of efficiency removes only what the thruster was commanded to
give: in the last metres 0.3-0.5 % of the time, 0.04-0.11 N. A memoryless threshold cannot see that;
a test that accumulates evidence along the signature each fault leaves can.

Model (target LVLH frame of eq. 29)
-----------------------------------
State ``x = (p, v)`` of the chaser relative to the target, Clohessy-Wiltshire dynamics sampled at Ts
(:func:`msr_common.cw.cw_discrete`), measured ``y_k = -y_m = p + e`` with ``e`` the LIDAR noise
(uniform ± a per axis, variance a²/3). Over ``[t_{k-1}, t_k)`` the known input is the thrust the
modulator delivers, ``(T/m) R D ū_k``: ``ū_k`` (8,) the exact mean open fractions of the pulses of the
last commands (their on-times, rise times and delays, :class:`msr_dynamics_node.pulses.PulseTrain`),
``D`` (3, 8) the thruster directions (body), ``R`` body to LVLH from the NAV quaternions (eq. 28). A
fault of eq. (30) on thruster i adds, exactly, for the two hypothesis families:

* stuck at c (c = 1: stuck open): the thruster delivers c instead of its pulses,
  ``c g_e + g_d`` with ``g_e = (T/m) R d_i`` and ``g_d = -(T/m) R d_i ū_{i,k}``;
* loss of efficiency ψ (ψ = 1: stuck closed): ``ψ g_d``.

The unknown initial state is not assumed known: a Kalman filter with a diffuse prior on the velocity
(:attr:`GlrScheme.VELOCITY_PRIOR_MPS`) estimates it, and its innovations ``γ_k`` (covariance ``V_k``)
are what the test reads.

Test
----
For each hypothesis h and each onset θ of a geometric grid over the last ``horizon_s`` (every sample for
the last ``onsets_per_level`` samples, every 5 for five times as long, every 25 ...: the likelihood of an
old fault is flat in its onset, that of a recent one is not; Willsky & Jones's window, thinned), the
innovation signature of a unit fault from θ, ``ρ_k = C φ⁻_k`` with ``φ⁻_k = Φ φ_{k-1} + Γ g_{h,k}`` and
``φ_k = φ⁻_k - K_k ρ_k`` (the filter's own absorption of the fault), of ``g_e`` and of ``g_d``, give the
sufficient statistics ``d = Σ ρᵀ V⁻¹ γ``, ``S = Σ ρᵀ V⁻¹ ρ`` and the cross sum ``S_ed``. The
log-likelihood ratio is maximised over the magnitude on its physical range (c in
``[min_excess_fraction, 1]``, ψ in ``[0, 1]``; :func:`likelihoods`). A fault is declared
when ``max_{h,θ} ℓ`` reaches ``threshold`` once armed. The best hypothesis, leading every other by
``isolation_margin`` for ``confirmation_samples`` consecutive samples, is isolated: its thruster and
onset θ̂ (replaced later by any onset of the window that explains the data better), its magnitude
(refining), and, once settled, its kind (stuck open if ``ĉ ≥ KIND_BOUNDARY`` else stuck at ĉ; stuck
closed if ``ψ̂ ≥ KIND_BOUNDARY`` else loss of efficiency ψ̂; :func:`estimate`).

Opposite thrusters (``d_{i+4} = -d_i``) predict the same direction; the two families still differ: an
excess is a constant force of at least ``min_excess_fraction`` of full thrust, a deficit follows the
commanded pulses of its thruster in time and is bounded by them, which the likelihood weighs.

Gaps
----
The input model needs every command, and a scheme sees only the command of each admitted sample:
a gap re-initialises the filter and the tests (and re-arms), keeping a declaration already made.

Compiled cores
--------------
Every per-sample computation (the sample's checks, the gap restart, the pulse bookings, the Kalman and track
recursions, the likelihoods, the isolation and its lock, the onset grid, the estimate, the kind rule and the
status's fields) is a module-level kernel compiled with :func:`msr_common.jit.njit`, the one implementation
the FDI node, the fast path and the campaign run. :func:`glr_step` is one sample through all of them:
:meth:`GlrScheme.step` calls it once per NAV sample (the FDI node) and only reads the record's fields out of
it; :meth:`GlrScheme.replay` calls it for every sample of a run in one compiled loop that writes the trace's
columns (the fast path, the campaigns). The kernels take the scheme's state as a few plain arrays that
:class:`GlrScheme` holds and names (:data:`STARTED` ... for the counters, :data:`T_START` ... for the times,
:data:`NOISE_VAR` ... for the settings, :func:`model_parts` and :func:`filter_parts` for the packed model
and filter); the design (CW model, DARE solution, onset grid) is computed once, in the constructor. Sums run
in index order, so a run gives the same floats in every process; they differ from the numpy/BLAS code that
preceded the kernels in the last bits only (verdicts, times and kinds unchanged).

Cost
----
One step is a 6-state Kalman update (constant gains once at the DARE solution) and 16 hypotheses ×
the grid's onsets (32 for the defaults) 6-state track updates, which are most of it: about 18 µs of
CPU per sample in :meth:`GlrScheme.replay` (0.26 s for the 14,001 samples of a 1400 s stuck_open
flight, on a shared 2-core machine), against 44 µs per sample for :meth:`GlrScheme.step` given the
records (it reads them and builds its own); ``msr-bench`` measures a step in the node.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from msr_common import cw
from msr_common.columns import CommandColumns, NavColumns
from msr_common.jit import njit
from msr_common.samples import DETECTED_BY_SEQUENTIAL, CommandSample, FdiSample, FdiTrace, NavSample
from msr_common.scenario import FaultType, GlrSettings
from msr_common.wire import FAULT_TYPE_CODES, NS, to_ns
from msr_dynamics_node.pulses import pulse_integrals, pulse_table, validity_error
from msr_dynamics_node.thrusters import NO_FAULT
from msr_fdi_node.gate import (
    COMMAND_READ,
    COMMAND_UNREADABLE,
    NO_COMMAND_GIVEN,
    Rejected,
    SampleGate,
    sample_validity,
)
from msr_fdi_node.schemes import SchemeInputs
from msr_fdi_node.validity import Validity

Array = NDArray[np.float64]
Ints = NDArray[np.int64]
Flags = NDArray[np.bool_]

ONSET_GRID_FACTOR = 5
"""Each level of the onset grid is this many times coarser than the one before (module doc)."""

STEADY_TOLERANCE = 1e-6
"""Relative distance of the predicted covariance to the DARE solution at which the gains become constants
(reached about 250 s into a run at the reference noise; the gains then differ from the exact ones by
less than this, far below what the statistics resolve)."""

KIND_SIGMA = 0.05
"""Standard error of ĉ or ψ̂ at which the kind is stated: the boundary is then 5 of them from 0.5 and 1."""

KIND_SPREAD = 0.1
"""Largest distance, in c or ψ, from the stated magnitude to that of any onset not yet ruled out, at which the
kind is stated (two :data:`KIND_SIGMA`): the magnitude's error from the onset's, which its standard error
does not hold. Chosen beforehand and checked on the selection seeds only."""

KIND_BOUNDARY = 0.75
"""Estimated c (excess) or ψ (deficit) at and above which a fault reads as stuck open / stuck closed:
half-way between the campaign's 0.5 faults and the full ones (chosen)."""

GAP_PERIODS = 1.5
"""An admitted sample more than this many periods after the last one follows a gap (the filter restarts)."""

_VALID = int(Validity.VALID)
_NONFINITE = int(Validity.REJECTED_NONFINITE)
_MISSING_PREVIOUS = int(Validity.MISSING_PREVIOUS)
_NAV_INVALID = int(Validity.REJECTED_NAV_INVALID)
_NS = float(NS)
_STUCK_OPEN = FAULT_TYPE_CODES[FaultType.STUCK_OPEN]
_STUCK_AT = FAULT_TYPE_CODES[FaultType.STUCK_AT]
_STUCK_CLOSED = FAULT_TYPE_CODES[FaultType.STUCK_CLOSED]
_LOSS_OF_EFFICIENCY = FAULT_TYPE_CODES[FaultType.LOSS_OF_EFFICIENCY]

# ---------------------------------------------------------------------------------------------- state layout
# The compiled kernels below take the scheme's state as a few plain arrays (:class:`GlrScheme` holds them);
# these name their entries.

(
    STARTED, STEADY, NEXT_K, PREV_NS,
    DETECTED, ISOLATED, BEST, HELD, ISOLATED_H, KIND, KIND_CANDIDATE, KIND_HELD,
) = range(12)  # fmt: skip
"""Entries of the counters (int64): filter started (0/1); gains constant (0/1, at the DARE solution);
sample index k of the next onset; stamp of the last admitted sample (ns); fault declared (0/1);
isolated thruster 1..n_thr (0 none); best hypothesis (-1 none yet); samples it has led by the margin;
isolated hypothesis (-1 none); stated kind code (0 none); kind candidate and the samples it has held."""
N_COUNTERS = 12

T_START, T_PREV, T_DETECTION, T_ISOLATION = range(4)
"""Entries of the times (float64, s): filter start, last admitted sample, declaration, isolation (NaN: none)."""
N_TIMES = 4

NOISE_VAR, STEADY_BOUND, MIN_EXCESS, MARGIN, THRESHOLD, ARMING, CONFIRMATION, TS, VELOCITY_VAR = range(9)
"""Entries of the settings (float64): LIDAR noise variance a²/3 (m²); :data:`STEADY_TOLERANCE` times the
largest entry of the DARE solution; ``min_excess_fraction``; ``isolation_margin``; ``threshold`` h;
``arming_s`` less 1e-9 s; ``confirmation_samples``; Ts (s); prior velocity variance (m²/s²)."""
N_SETTINGS = 9

TRACK_PHI, TRACK_D, TRACK_S = slice(0, 6), 6, 7
"""Entries of a track (the last axis of :attr:`GlrScheme.tracks`): the unit-fault state φ (6,), the sums
d = Σ ρᵀ V⁻¹ γ and S = Σ ρᵀ V⁻¹ ρ."""
TRACK_SIZE = 8

FILTER_SIZE = 51
"""Length of the packed filter state of :func:`filter_parts`."""

NO_BOOKING = np.iinfo(np.int64).min
"""Key of a free row of the bookings (any real key, a period's start stamp in ns, is larger)."""


def model_size(n_thr: int) -> int:
    """Length of the packed model of :func:`model_parts` for ``n_thr`` thrusters."""
    return 243 + 3 * n_thr


@njit
def model_parts(model: Array, n_thr: int) -> tuple[Array, ...]:
    """Views of the packed constant model (``model_size(n_thr)``,): the one place its layout is written.

    Returns Φ (6, 6) and Γ (6, 3) of the CW model sampled at Ts; the body-frame acceleration of each
    fully open thruster (3, n_thr), m/s²; the process noise covariance (6, 6); the DARE solution P∞
    (6, 6); and the constant gains at P∞ (:func:`gains`): K (6, 3), L (3, 3), I - KE (6, 6),
    ``to_next`` (6, 6), ``to_rho`` (6, 3).
    """
    a = 6 * 6 + 6 * 3
    b = a + 3 * n_thr
    return (
        model[0:36].reshape((6, 6)),
        model[36:a].reshape((6, 3)),
        model[a:b].reshape((3, n_thr)),
        model[b : b + 36].reshape((6, 6)),
        model[b + 36 : b + 72].reshape((6, 6)),
        model[b + 72 : b + 90].reshape((6, 3)),
        model[b + 90 : b + 99].reshape((3, 3)),
        model[b + 99 : b + 135].reshape((6, 6)),
        model[b + 135 : b + 171].reshape((6, 6)),
        model[b + 171 : b + 189].reshape((6, 3)),
    )


@njit
def filter_parts(filt: Array) -> tuple[Array, Array, Array]:
    """Views of the packed filter state (51,): estimate x = (p, v) (6,), m and m/s, target LVLH; its covariance
    P (6, 6); and R (3, 3), body to LVLH at the last admitted sample (the attitude of the period that follows)."""
    return filt[0:6], filt[6:42].reshape((6, 6)), filt[42:51].reshape((3, 3))


@njit
def _matmul(a: Array, b: Array) -> Array:
    """``a @ b`` for small matrices, each entry summed in index order (the same floats in every process)."""
    out = np.empty((a.shape[0], b.shape[1]))
    for i in range(a.shape[0]):
        for j in range(b.shape[1]):
            acc = 0.0
            for k in range(a.shape[1]):
                acc += a[i, k] * b[k, j]
            out[i, j] = acc
    return out


@njit
def gains(P_pred: Array, phi: Array, noise_var: float) -> tuple[Array, Array, Array, Array, Array]:
    """The filter's gains for one predicted covariance ``P_pred`` (6, 6), and the track recursion they make.

    With ``E`` the position rows, a unit-fault track ``φ`` (6,) goes to ``φ⁻ = Φ φ + drive``, gives the
    whitened innovation signature ``Lᵀ E φ⁻`` (``V⁻¹ = L Lᵀ``, ``V = E P_pred Eᵀ + a²/3 I``) and is left at
    ``φ⁻ - K E φ⁻``; as row vectors these are the products ``φ to_rho`` and ``φ to_next`` (plus the drive's
    share). Returns K (6, 3), L (3, 3) lower Cholesky factor of V⁻¹, ``I - K E`` (6, 6),
    ``to_next = Φᵀ (I - K E)ᵀ`` (6, 6) and ``to_rho = Φᵀ Eᵀ L`` (6, 3).
    """
    V_inv = np.linalg.inv(P_pred[:3, :3] + noise_var * np.eye(3))
    K = _matmul(P_pred[:, :3], V_inv)
    L = np.linalg.cholesky(V_inv)
    IKC = np.eye(6)
    IKC[:, :3] -= K
    return K, L, IKC, _matmul(phi.T, IKC.T), _matmul(phi.T[:, :3], L)


# ---------------------------------------------------------------------------------------------- kernels
@njit
def _periods(ts: float, delay_s: float, on_s: Array, rise_s: Array) -> int:
    """Periods of Ts (s) that one command's pulses (delay, on-times and rise times (n_thr,), s) fall in; 0 when
    it fires nothing."""
    fires = False
    longest = -math.inf
    for i in range(on_s.size):
        fires = fires or on_s[i] > 0.0
        longest = max(longest, on_s[i] + rise_s[i])
    if not fires:  # most periods fire nothing
        return 0
    return math.ceil((delay_s + longest) / ts) + 1


@njit
def _rows_needed(keys: Ints, cleared: bool, periods: int) -> int:
    """0 when the bookings ``keys`` (B,) have room for ``periods`` more (all of them when ``cleared``, about to
    be), else the number of rows they need."""
    free = keys.size
    if not cleared:
        free = 0
        for key in keys:
            free += key == NO_BOOKING
    return keys.size - free + periods if free < periods else 0


@njit
def booking_rows_needed(
    pulses_read: bool, on_s: Array, rise_s: Array, delay_s: float, settings: Array, keys: Ints
) -> int:
    """0 when the bookings ``keys`` (B,) have room for a command's pulses (on-times, rise times (n_thr,) and delay,
    s; ``pulses_read`` they could be read), else the rows they need, known before the sample is processed: what
    :func:`glr_step` asks for, or more when a gap clears the bookings first, for a caller that must not repeat the
    sample's other work (the ``paper+glr`` scheme's compiled step)."""
    if not pulses_read or validity_error(on_s, rise_s, delay_s) != 0:
        return 0
    return _rows_needed(keys, False, _periods(settings[TS], delay_s, on_s, rise_s))


@njit
def _book_pulses(
    keys: Ints,
    booked: Array,
    periods: int,
    t_ns: int,
    ts_ns: int,
    t_s: float,
    ts: float,
    delay_s: float,
    on_s: Array,
    rise_s: Array,
) -> None:
    """Book the open time (n_thr,) s of one command's pulses on the ``periods`` they fall in (:func:`_periods`;
    the pulse model, exactly).

    ``keys`` (B,) and ``booked`` (B, n_thr) are the bookings by period start stamp (ns; :data:`NO_BOOKING` for a
    free row), with room for them (:func:`_rows_needed`). The command is stamped ``t_s`` (``t_ns``); its delay,
    on-times and rise times are in s.
    """
    if periods == 0:
        return
    n_thr = on_s.size
    start = np.full((1, n_thr), t_s + delay_s)
    on = np.empty((1, n_thr))
    rise = np.empty((1, n_thr))
    on[0] = on_s
    rise[0] = rise_s
    shares = pulse_integrals(t_s + ts * np.arange(periods + 1), pulse_table(start, on, rise), 1, NO_FAULT)
    for j in range(periods):
        key = t_ns + j * ts_ns
        row = -1
        for b in range(keys.size):
            if keys[b] == key:
                row = b
                break
        if row >= 0:
            booked[row] += shares[j]
        else:
            for b in range(keys.size):
                if keys[b] == NO_BOOKING:
                    row = b
                    break
            keys[row] = key
            booked[row] = shares[j]


@njit
def _delivered(keys: Ints, booked: Array, key: int, ts: float) -> Array:
    """(n_thr,) mean open fraction delivered over the period starting at stamp ``key`` (ns); bookings up to it
    are dropped."""
    u_bar = np.zeros(booked.shape[1])
    for b in range(keys.size):
        if keys[b] == key:
            u_bar = booked[b] / ts
        if keys[b] <= key:
            keys[b] = NO_BOOKING
    return u_bar


@njit
def _new_track(
    t: float, counters: Ints, tracks: Array, cross: Array, onset: Array, onset_k: Ints, empty: Flags, grid: Ints
) -> None:
    """Start the onset ``t`` (sample index k) and drop the onsets the geometric grid no longer keeps.

    ``grid`` (2, levels) holds the onset ages (samples) up to which each spacing applies (the last is the
    horizon) and the spacings 1, 5, 25, ...; the ring is every track slot but the last (the isolated onset's).
    """
    k = counters[NEXT_K]
    ring = onset.size - 1
    levels = grid.shape[1]
    for m in range(ring):
        if empty[m]:
            continue
        level = 0  # which spacing applies at this age
        while level < levels and grid[0, level] <= k - onset_k[m]:
            level += 1
        if level >= levels or onset_k[m] % grid[1, level] != 0:
            empty[m] = True
    slot = 0  # the first free one (the oldest slot if none is)
    for m in range(ring):
        if empty[m]:
            slot = m
            break
    tracks[:, slot] = 0.0
    cross[:, slot] = 0.0
    onset[slot] = t
    onset_k[slot] = k
    empty[slot] = False
    counters[NEXT_K] = k + 1


@njit
def _initialise(
    t: float,
    t_ns: int,
    lidar: Array,
    R: Array,
    settings: Array,
    filt: Array,
    counters: Ints,
    times: Array,
    tracks: Array,
    cross: Array,
    onset: Array,
    onset_k: Ints,
    empty: Flags,
    grid: Ints,
) -> None:
    """Start the filter at the first sample (of a run or after a gap): the position measured, the velocity
    unknown (its prior variance), and the first onset."""
    x, P, R_prev = filter_parts(filt)
    x[:3] = -lidar
    P[:] = 0.0
    for i in range(3):
        P[i, i] = settings[NOISE_VAR]
        P[3 + i, 3 + i] = settings[VELOCITY_VAR]
    R_prev[:] = R
    counters[STARTED] = 1
    counters[PREV_NS] = t_ns
    times[T_START] = t
    times[T_PREV] = t
    _new_track(t, counters, tracks, cross, onset, onset_k, empty, grid)


@njit
def _kalman_update(
    model: Array, settings: Array, filt: Array, counters: Ints, u_bar: Array, y: Array
) -> tuple[Array, Array, Array, Array, Array, Array, Array]:
    """One Kalman step with the delivered mean open fractions ``u_bar`` (n_thr,) and ``y = p + e`` (3,), m.

    The known input over the period is ``(T/m) R D ū`` (module doc); the gains are those of the predicted
    covariance (Joseph form update) until it reaches the DARE solution, then constants. Returns the
    innovation γ (3,), m; each thruster's LVLH acceleration over the period (3, n_thr) and fully open
    (3, n_thr), m/s²; and the gains used (:func:`gains`) but K.
    """
    n_thr = u_bar.size
    phi, gamma, accel, Q, P_inf, K, L, IKC, to_next, to_rho = model_parts(model, n_thr)
    x, P, R = filter_parts(filt)
    accel_lvlh = np.empty((3, n_thr))  # each thruster's share
    full = np.empty((3, n_thr))
    for r in range(3):
        for i in range(n_thr):
            acc = 0.0
            acc_full = 0.0
            for j in range(3):
                acc += R[r, j] * (accel[j, i] * u_bar[i])
                acc_full += R[r, j] * accel[j, i]
            accel_lvlh[r, i] = acc
            full[r, i] = acc_full
    total = np.zeros(3)
    for r in range(3):
        for i in range(n_thr):
            total[r] += accel_lvlh[r, i]
    x_pred = np.empty(6)
    for s in range(6):
        free = 0.0
        forced = 0.0
        for j in range(6):
            free += phi[s, j] * x[j]
        for c in range(3):
            forced += gamma[s, c] * total[c]
        x_pred[s] = free + forced
    if counters[STEADY] == 0:
        noise_var = settings[NOISE_VAR]
        P_pred = _matmul(_matmul(phi, P), phi.T) + Q
        K, L, IKC, to_next, to_rho = gains(P_pred, phi, noise_var)
        P[:] = _matmul(_matmul(IKC, P_pred), IKC.T) + _matmul(noise_var * K, K.T)  # Joseph form: stays positive
        if np.max(np.abs(P_pred - P_inf)) <= settings[STEADY_BOUND]:
            counters[STEADY] = 1
    innovation = np.empty(3)
    for r in range(3):
        innovation[r] = y[r] - x_pred[r]
    for s in range(6):
        acc = 0.0
        for c in range(3):
            acc += K[s, c] * innovation[c]
        x[s] = x_pred[s] + acc
    return innovation, accel_lvlh, full, L, IKC, to_next, to_rho


@njit
def _update_tracks(
    tracks: Array,
    cross: Array,
    empty: Flags,
    gamma: Array,
    accel_lvlh: Array,
    full: Array,
    innovation: Array,
    L: Array,
    IKC: Array,
    to_next: Array,
    to_rho: Array,
) -> None:
    """Every hypothesis's unit-fault track one step on (module doc), and its sufficient statistics.

    Hypothesis h < n_thr (stuck at c) is driven by thruster h's full thrust ``g_e``, h >= n_thr (loss of
    efficiency) by ``g_d``, the negative of what thruster h - n_thr delivered; ``cross`` (n_thr, slots)
    sums the product of the two whitened signatures of one thruster (the stuck-at likelihood's S_ed).
    Empty slots are left at φ = 0 and their sums as they are.
    """
    n_hyp, slots = tracks.shape[0], tracks.shape[1]
    n_thr = cross.shape[0]
    drive_rho = np.empty((n_hyp, 3))  # the drive's share of the whitened signature, drive Eᵀ L
    drive_next = np.empty((n_hyp, 6))  # and of the next track, drive (I - K E)ᵀ
    drive = np.empty(6)
    for h in range(n_hyp):
        for s in range(6):
            acc = 0.0
            for c in range(3):
                g = full[c, h] if h < n_thr else -accel_lvlh[c, h - n_thr]
                acc += g * gamma[s, c]
            drive[s] = acc
        for i in range(3):
            acc = 0.0
            for s in range(3):
                acc += drive[s] * L[s, i]
            drive_rho[h, i] = acc
        for j in range(6):
            acc = 0.0
            for s in range(6):
                acc += drive[s] * IKC[j, s]
            drive_next[h, j] = acc
    w = np.empty(3)  # Lᵀ γ: the whitened innovation
    for i in range(3):
        acc = 0.0
        for r in range(3):
            acc += L[r, i] * innovation[r]
        w[i] = acc
    rho = np.empty((n_hyp, 3))
    for m in range(slots):
        if empty[m]:
            tracks[:, m, TRACK_PHI] = 0.0
            continue
        for h in range(n_hyp):
            track = tracks[h, m]
            # ρ = φ to_rho and φ⁺ = φ to_next as nine running sums over φ's entries: scalars, so that they
            # stay in registers (this loop is most of a step's cost)
            r0 = r1 = r2 = n0 = n1 = n2 = n3 = n4 = n5 = 0.0
            for k in range(6):
                f = track[k]
                r0 += f * to_rho[k, 0]
                r1 += f * to_rho[k, 1]
                r2 += f * to_rho[k, 2]
                n0 += f * to_next[k, 0]
                n1 += f * to_next[k, 1]
                n2 += f * to_next[k, 2]
                n3 += f * to_next[k, 3]
                n4 += f * to_next[k, 4]
                n5 += f * to_next[k, 5]
            r0 += drive_rho[h, 0]
            r1 += drive_rho[h, 1]
            r2 += drive_rho[h, 2]
            track[0] = n0 + drive_next[h, 0]
            track[1] = n1 + drive_next[h, 1]
            track[2] = n2 + drive_next[h, 2]
            track[3] = n3 + drive_next[h, 3]
            track[4] = n4 + drive_next[h, 4]
            track[5] = n5 + drive_next[h, 5]
            track[TRACK_D] += r0 * w[0] + r1 * w[1] + r2 * w[2]
            track[TRACK_S] += r0 * r0 + r1 * r1 + r2 * r2
            rho[h, 0], rho[h, 1], rho[h, 2] = r0, r1, r2
        for i in range(n_thr):
            excess, deficit = rho[i], rho[n_thr + i]
            cross[i, m] += excess[0] * deficit[0] + excess[1] * deficit[1] + excess[2] * deficit[2]


@njit
def likelihoods(tracks: Array, cross: Array, min_excess: float) -> tuple[Array, Array]:
    """(n_hyp, slots) log-likelihood ratio and magnitude of every hypothesis and onset (llr 0 where S = 0).

    Rows 0..n_thr-1, stuck at c (c = 1: stuck open): the fault adds ``c`` full thrust and removes the
    commanded pulses, so the innovation mean is ``c ρ_e + ρ_d`` and
    ``ℓ(c) = c d_e + d_d - c S_ed - (c² S_e + S_d) / 2``, ``c* = clip((d_e - S_ed) / S_e, c_lo, 1)``.
    Rows n_thr.., loss of efficiency ψ (ψ = 1: stuck closed): mean ``ψ ρ_d``,
    ``ℓ(ψ) = ψ d_d - ψ² S_d / 2``, ``ψ* = clip(d_d / S_d, 0, 1)``.
    """
    n_hyp, slots = tracks.shape[0], tracks.shape[1]
    n_thr = cross.shape[0]
    llr = np.empty((n_hyp, slots))
    nu = np.empty((n_hyp, slots))
    for i in range(n_thr):
        for m in range(slots):
            d_e, S_e = tracks[i, m, TRACK_D], tracks[i, m, TRACK_S]
            d_d, S_d = tracks[n_thr + i, m, TRACK_D], tracks[n_thr + i, m, TRACK_S]
            S_ed = cross[i, m]
            c = min(max((d_e - S_ed) / (S_e if S_e > 0 else 1.0), min_excess), 1.0)
            psi = min(max(d_d / (S_d if S_d > 0 else 1.0), 0.0), 1.0)
            stuck_at = c * d_e + d_d - c * S_ed - 0.5 * (c * c * S_e + S_d)
            lossy = psi * d_d - 0.5 * psi * psi * S_d
            llr[i, m] = max(stuck_at, 0.0) if S_e > 0 else 0.0
            llr[n_thr + i, m] = max(lossy, 0.0) if S_d > 0 else 0.0
            nu[i, m] = c
            nu[n_thr + i, m] = psi
    return llr, nu


@njit
def _lock(
    m: int, tracks: Array, cross: Array, onset: Array, onset_k: Ints, empty: Flags, llr: Array, nu: Array
) -> None:
    """Keep track ``m`` (the isolated onset) in the last slot, out of the ring, so its estimates go on refining
    past the horizon."""
    locked = onset.size - 1
    tracks[:, locked] = tracks[:, m]
    cross[:, locked] = cross[:, m]
    llr[:, locked] = llr[:, m]
    nu[:, locked] = nu[:, m]
    onset[locked] = onset[m]
    onset_k[locked] = onset_k[m]
    empty[locked] = empty[m]


@njit
def _isolate(
    t: float,
    settings: Array,
    counters: Ints,
    times: Array,
    per_hypothesis: Array,
    llr: Array,
    nu: Array,
    tracks: Array,
    cross: Array,
    onset: Array,
    onset_k: Ints,
    empty: Flags,
) -> tuple[int, int]:
    """The best (hypothesis, track); once a fault is declared, counts it towards the confirmation while its
    log-likelihood ratio leads every other hypothesis's by ``isolation_margin``."""
    n_hyp, slots = llr.shape
    locked = slots - 1
    h, m = 0, 0  # the first of the largest, in row order
    for i in range(n_hyp):
        for j in range(slots):
            if llr[i, j] > llr[h, m]:
                h, m = i, j
    if counters[DETECTED] and counters[ISOLATED] == 0:
        others = -math.inf
        for j in range(n_hyp):
            if j != h:
                others = max(others, per_hypothesis[j])
        if per_hypothesis[h] - others < settings[MARGIN]:
            counters[HELD] = 0
        else:
            counters[HELD] = counters[HELD] + 1 if h == counters[BEST] else 1
        counters[BEST] = h
        if counters[HELD] >= settings[CONFIRMATION]:
            counters[ISOLATED] = h % (n_hyp // 2) + 1
            times[T_ISOLATION] = t
            counters[ISOLATED_H] = h
            _lock(m, tracks, cross, onset, onset_k, empty, llr, nu)
    elif counters[ISOLATED_H] >= 0:
        # the isolated hypothesis's onset stays the likeliest one seen: a ring onset that explains the
        # data better (its pulses since the confirmation have told the onsets apart) replaces it
        row = llr[counters[ISOLATED_H]]
        ring = 0
        for j in range(locked):
            if row[j] > row[ring]:
                ring = j
        if row[ring] > row[locked]:
            _lock(ring, tracks, cross, onset, onset_k, empty, llr, nu)
    return h, m


@njit
def estimate(
    h: int, m: int, llr: Array, nu: Array, tracks: Array, onset: Array, empty: Flags, margin: float
) -> tuple[int, float, float]:
    """Kind code, magnitude (c or ψ) and onset of hypothesis ``h`` on track ``m``.

    The kind is a candidate (non-zero) only when the magnitude is settled: its standard error
    ``1 / sqrt(S)`` is at most :data:`KIND_SIGMA`, and over the onsets the data cannot yet rule out
    (log-likelihood ratio within ``margin`` of the best, as for the thrusters) the magnitude stays
    within :data:`KIND_SPREAD` of it and on the same side of :data:`KIND_BOUNDARY`. An onset a few
    seconds early biases ψ̂ low (it spreads the missing thrust over pulses that were whole) until the
    thruster's later pulses tell the onsets apart.
    """
    magnitude = nu[h, m]
    S_hm = tracks[h, m, TRACK_S]
    plausible = 0
    full = 0
    spread = 0.0
    for j in range(onset.size):
        if llr[h, j] >= llr[h, m] - margin and not empty[j]:
            plausible += 1
            full += nu[h, j] >= KIND_BOUNDARY
            spread = max(spread, abs(nu[h, j] - magnitude))
    # no onset plausible (m a dropped slot whose sums stayed): nothing settles the magnitude
    settled = S_hm > 0 and 1.0 / math.sqrt(S_hm) <= KIND_SIGMA and plausible > 0 and spread <= KIND_SPREAD
    if not settled or 0 < full < plausible:
        return 0, magnitude, onset[m]
    if h < llr.shape[0] // 2:
        kind = _STUCK_OPEN if magnitude >= KIND_BOUNDARY else _STUCK_AT
    else:
        kind = _STUCK_CLOSED if magnitude >= KIND_BOUNDARY else _LOSS_OF_EFFICIENCY
    return kind, magnitude, onset[m]


@njit
def _is_armed(t: float, settings: Array, counters: Ints, times: Array) -> bool:
    """The test is active at ``t`` (s): ``arming_s`` after the filter started."""
    return counters[STARTED] == 1 and t - times[T_START] >= settings[ARMING]


@njit
def _step(
    t: float,
    t_ns: int,
    lidar: Array,
    R: Array,
    model: Array,
    settings: Array,
    grid: Ints,
    filt: Array,
    counters: Ints,
    times: Array,
    tracks: Array,
    cross: Array,
    onset: Array,
    onset_k: Ints,
    empty: Flags,
    keys: Ints,
    booked: Array,
    innovation: Array,
    excess: Array,
    deficit: Array,
) -> tuple[float, float, float, float, bool]:
    """One admitted sample of a started filter (module doc): filter, tracks, test, isolation, estimate.

    ``t`` (s) and ``t_ns``, its stamp (ns); ``lidar`` y_m (3,), m; ``R`` (3, 3) body to LVLH at ``t``.
    Writes the innovation (3,), m, and the excess and deficit scores (n_thr,) each. Returns the innovation's
    norm, m; the statistic (NaN before armed); the magnitude and onset, s (NaN until declared); armed.
    """
    n_thr = cross.shape[0]
    u_bar = _delivered(keys, booked, counters[PREV_NS], settings[TS])
    gamma_k, accel_lvlh, full, L, IKC, to_next, to_rho = _kalman_update(model, settings, filt, counters, u_bar, -lidar)
    innovation[:] = gamma_k
    gamma = model_parts(model, n_thr)[1]
    _update_tracks(tracks, cross, empty, gamma, accel_lvlh, full, innovation, L, IKC, to_next, to_rho)
    filter_parts(filt)[2][:] = R
    counters[PREV_NS] = t_ns
    times[T_PREV] = t

    llr, nu = likelihoods(tracks, cross, settings[MIN_EXCESS])
    n_hyp, slots = llr.shape
    per_hypothesis = np.empty(n_hyp)
    for h in range(n_hyp):
        per_hypothesis[h] = np.max(llr[h])
    armed = _is_armed(t, settings, counters, times)
    statistic = np.max(per_hypothesis) if armed else math.nan  # no test before armed
    if not counters[DETECTED] and statistic >= settings[THRESHOLD]:
        counters[DETECTED] = 1
        times[T_DETECTION] = t
    h, m = _isolate(t, settings, counters, times, per_hypothesis, llr, nu, tracks, cross, onset, onset_k, empty)
    _new_track(t, counters, tracks, cross, onset, onset_k, empty, grid)

    magnitude, onset_estimate = math.nan, math.nan
    if counters[DETECTED]:
        if counters[ISOLATED_H] >= 0:  # the isolated hypothesis and onset stay; the magnitude refines
            h, m = counters[ISOLATED_H], slots - 1
        candidate, magnitude, onset_estimate = estimate(h, m, llr, nu, tracks, onset, empty, settings[MARGIN])
        if counters[ISOLATED_H] >= 0 and not counters[KIND]:
            # like the thruster, the kind is stated once the same one held for confirmation_samples
            held = candidate != 0 and candidate == counters[KIND_CANDIDATE]
            counters[KIND_HELD] = counters[KIND_HELD] + 1 if held else 1
            counters[KIND_CANDIDATE] = candidate
            if candidate != 0 and counters[KIND_HELD] >= settings[CONFIRMATION]:
                counters[KIND] = candidate
    norm = math.sqrt(innovation[0] * innovation[0] + innovation[1] * innovation[1] + innovation[2] * innovation[2])
    excess[:] = per_hypothesis[:n_thr]
    deficit[:] = per_hypothesis[n_thr:]
    return norm, statistic, magnitude, onset_estimate, armed


@njit
def _restart(
    filt: Array,
    counters: Ints,
    times: Array,
    keys: Ints,
    tracks: Array,
    cross: Array,
    onset: Array,
    onset_k: Ints,
    empty: Flags,
) -> None:
    """A new filter and empty tests (at the first sample and after a gap), keeping the declaration and
    isolation."""
    filt[:] = 0.0
    filter_parts(filt)[2][:] = np.eye(3)
    counters[STARTED] = counters[STEADY] = counters[NEXT_K] = 0
    times[T_START] = times[T_PREV] = math.nan
    keys[:] = NO_BOOKING
    tracks[:] = 0.0
    cross[:] = 0.0
    onset[:] = math.nan
    onset_k[:] = 0
    empty[:] = True


@njit
def declare_fault(t_s: float, counters: Ints, times: Array) -> None:
    """Declare a fault at ``t_s`` (s) unless one is: :meth:`GlrScheme.declare` on the scheme's counters and
    times, for a compiled loop that combines this test with another's alarm."""
    if not counters[DETECTED]:
        counters[DETECTED] = 1
        times[T_DETECTION] = t_s


(
    OUT_VALIDITY, OUT_ARMED, OUT_DETECTED, OUT_ISOLATED, OUT_CANDIDATE, OUT_KIND, OUT_DETECTED_BY,
) = range(7)  # fmt: skip
"""Entries of a status's integers (:func:`glr_step`'s ``status_ints``): the validity code, armed (0/1),
detected (0/1), the isolated thruster (0 none), the candidate thruster (0 none), the fault kind code (0 none),
which test declared (0 or :data:`~msr_common.samples.DETECTED_BY_SEQUENTIAL`)."""
N_STATUS_INTS = 7

OUT_NORM, OUT_STATISTIC, OUT_MAGNITUDE, OUT_ONSET, OUT_DETECTION, OUT_ISOLATION = range(6)
"""Entries of a status's floats (:func:`glr_step`'s ``status_floats``): the innovation's norm, m; the statistic;
the magnitude; the onset estimate, s; the declaration and isolation times, s (NaN: none)."""
N_STATUS_FLOATS = 6


@njit
def glr_step(
    t_s: float,
    nav_t_s: float,
    lidar_m: Array,
    q_chaser: Array,
    q_target: Array,
    read_code: int,
    command: int,
    open_rates: Array,
    command_t_s: float,
    pulses_read: bool,
    on_s: Array,
    rise_s: Array,
    delay_s: float,
    ts_ns: int,
    gate_last: Array,
    model: Array,
    settings: Array,
    grid: Ints,
    filt: Array,
    counters: Ints,
    times: Array,
    tracks: Array,
    cross: Array,
    onset: Array,
    onset_k: Ints,
    empty: Flags,
    keys: Ints,
    booked: Array,
    residual: Array,
    excess: Array,
    deficit: Array,
    status_ints: Ints,
    status_floats: Array,
) -> int:
    """One NAV sample and its command through the whole scheme (module doc): checks, gap restart, bookings, the
    filter's start or step, and the status.

    Parameters
    ----------
    t_s, nav_t_s, lidar_m, q_chaser, q_target
        The NAV sample's measurement and publication times, s; y_m (3,), m; Q_chs and Q_tgt (4,), scalar last
        (:meth:`~msr_fdi_node.gate.SampleGate.read`).
    read_code : int
        The :class:`~msr_fdi_node.validity.Validity` code of reading the sample (``VALID``: read, the values
        are checked here; ``REJECTED_NAV_INVALID``, ``REJECTED_NONFINITE``: not readable, arrays ignored).
    command, open_rates, command_t_s
        :data:`~msr_fdi_node.gate.COMMAND_READ` and the command's open rates (n_thr,) and stamp, s;
        :data:`~msr_fdi_node.gate.COMMAND_UNREADABLE` or :data:`~msr_fdi_node.gate.NO_COMMAND_GIVEN`.
    pulses_read, on_s, rise_s, delay_s
        The command's on-times and rise times (n_thr,) and delay, s, could be read as such (their values are
        checked here), and they.
    ts_ns, gate_last, model ... booked
        What :class:`GlrScheme` holds (:meth:`GlrScheme.parts`): Ts in ns, the gate's last admitted time (1,),
        and the state arrays of the kernels above, advanced in place.
    residual, excess, deficit, status_ints, status_floats
        Outputs: the innovation (3,), m (NaN when no test ran); the excess and deficit scores (n_thr,) (zeros
        when none ran); the status's integers (:data:`N_STATUS_INTS`,) and floats (:data:`N_STATUS_FLOATS`,).

    Returns
    -------
    int
        0; or, when the bookings need more rows for this command's pulses, how many (nothing done: call again
        with more).
    """
    code = _VALID
    if command != NO_COMMAND_GIVEN and (not pulses_read or validity_error(on_s, rise_s, delay_s) != 0):
        code = _NONFINITE  # the pulse model cannot read the command
    elif read_code != _VALID:
        code = read_code
    R = np.empty((3, 3))
    if code == _VALID:
        code = sample_validity(
            t_s, nav_t_s, lidar_m, q_chaser, q_target, command, open_rates, command_t_s, gate_last[0],
            settings[TS], R,
        )  # fmt: skip
    tested = False
    norm = statistic = magnitude = onset_estimate = math.nan
    if code == _VALID:
        gap = counters[STARTED] == 1 and t_s - times[T_PREV] > GAP_PERIODS * settings[TS]
        periods = _periods(settings[TS], delay_s, on_s, rise_s)
        needed = _rows_needed(keys, gap, periods)
        if needed:
            return needed
        gate_last[0] = t_s
        if gap:
            code = _MISSING_PREVIOUS
            _restart(filt, counters, times, keys, tracks, cross, onset, onset_k, empty)
        t_ns = np.int64(np.rint(t_s * _NS))  # msr_common.wire.to_ns
        _book_pulses(keys, booked, periods, t_ns, ts_ns, t_s, settings[TS], delay_s, on_s, rise_s)
        if counters[STARTED]:
            tested = True
            norm, statistic, magnitude, onset_estimate, _ = _step(
                t_s, t_ns, lidar_m, R, model, settings, grid, filt, counters, times, tracks, cross, onset,
                onset_k, empty, keys, booked, residual, excess, deficit,
            )  # fmt: skip
        else:
            _initialise(
                t_s, t_ns, lidar_m, R, settings, filt, counters, times, tracks, cross, onset, onset_k, empty, grid
            )
    if not tested:
        residual[:] = math.nan
        excess[:] = 0.0
        deficit[:] = 0.0
    n_thr = cross.shape[0]
    best = counters[BEST]
    status_ints[OUT_VALIDITY] = code
    status_ints[OUT_ARMED] = 1 if _is_armed(t_s, settings, counters, times) else 0
    status_ints[OUT_DETECTED] = counters[DETECTED]
    status_ints[OUT_ISOLATED] = counters[ISOLATED]
    status_ints[OUT_CANDIDATE] = best % n_thr + 1 if best >= 0 else 0
    status_ints[OUT_KIND] = counters[KIND]
    status_ints[OUT_DETECTED_BY] = DETECTED_BY_SEQUENTIAL if counters[DETECTED] else 0
    status_floats[OUT_NORM] = norm
    status_floats[OUT_STATISTIC] = statistic
    status_floats[OUT_MAGNITUDE] = magnitude
    status_floats[OUT_ONSET] = onset_estimate
    status_floats[OUT_DETECTION] = times[T_DETECTION]
    status_floats[OUT_ISOLATION] = times[T_ISOLATION]
    return 0


@njit
def _replay(
    start: int,
    measurement_t_s: Array,
    nav_t_s: Array,
    lidar_m: Array,
    q_chaser: Array,
    q_target: Array,
    nav_valid: Flags,
    matched: Ints,
    command_t_s: Array,
    open_rates: Array,
    on_s: Array,
    rise_s: Array,
    delay_s: Array,
    rates_read: bool,
    pulses_read: bool,
    ts_ns: int,
    gate_last: Array,
    model: Array,
    settings: Array,
    grid: Ints,
    filt: Array,
    counters: Ints,
    times: Array,
    tracks: Array,
    cross: Array,
    onset: Array,
    onset_k: Ints,
    empty: Flags,
    keys: Ints,
    booked: Array,
    residual: Array,
    excess: Array,
    deficit: Array,
    status_ints: Ints,
    status_floats: Array,
) -> tuple[int, int]:
    """:func:`glr_step` on NAV samples ``start``.. of the columns (K rows), each with command ``matched[i]``
    (-1: none) of the command columns; writes row i of the outputs (P = ``matched.size`` rows).

    ``rates_read`` and ``pulses_read``: the command columns have the scheme's number of thrusters. Returns
    (P, 0) when done, or (i, rows) when sample i needs more booking rows (it and the rest not done).
    """
    n_thr = excess.shape[1]
    none = np.zeros(n_thr)  # the arrays of a missing command (not read)
    for i in range(start, matched.size):
        j = matched[i]
        read_code = _VALID if nav_valid[i] else _NAV_INVALID
        command, rates, t_cmd, on, rise, delay = NO_COMMAND_GIVEN, none, 0.0, none, none, 0.0
        if j >= 0:
            command = COMMAND_READ if rates_read else COMMAND_UNREADABLE
            rates, t_cmd, on, rise, delay = open_rates[j], command_t_s[j], on_s[j], rise_s[j], delay_s[j]
        needed = glr_step(
            measurement_t_s[i], nav_t_s[i], lidar_m[i], q_chaser[i], q_target[i],
            read_code, command, rates, t_cmd, pulses_read, on, rise, delay,
            ts_ns, gate_last, model, settings, grid, filt, counters, times, tracks, cross, onset, onset_k,
            empty, keys, booked, residual[i], excess[i], deficit[i], status_ints[i], status_floats[i],
        )  # fmt: skip
        if needed:
            return i, needed
    return matched.size, 0


# ---------------------------------------------------------------------------------------------- the scheme
class GlrScheme:
    """The GLR scheme of the module doc, stepped once per NAV sample (an :class:`~msr_fdi_node.scheme.FdiScheme`).

    The numerics are the compiled kernels of this module; the scheme holds their state as plain arrays
    (:attr:`x`, :attr:`P`, :attr:`tracks` ...) and turns samples into the arguments of :func:`glr_step` and
    its outputs into :class:`~msr_common.samples.FdiSample` records (:meth:`step`), or a run's columns into
    a trace (:meth:`replay`).

    A compiled loop that combines this test with another (the ``paper+glr`` scheme) calls :func:`glr_step`
    with :meth:`parts` for each sample, and :func:`declare_fault` on ``parts()`` counters and times where
    :meth:`declare` is called between steps; a result above 0 asks for :meth:`_grow` and the same sample
    again.

    Parameters
    ----------
    inputs : SchemeInputs
        Uses ``settings.glr``, the model's period, mass, thrust, directions and mean motion, and the
        LIDAR noise.
    """

    VELOCITY_PRIOR_MPS = 0.05
    """Prior standard deviation of the initial relative velocity per axis, m/s: 2.5 times the approach's
    fastest closing speed (2 cm/s), so the filter does not assume the initial state it estimates."""

    BOOKINGS = 16
    """Periods booked ahead at first (the table grows if a command's pulses reach further)."""

    def __init__(self, inputs: SchemeInputs) -> None:
        settings: GlrSettings = inputs.settings.glr
        model = inputs.model
        self.settings = settings
        self.ts = float(model.ts_s)
        self.n_thr = len(model.directions_body)
        self.noise_var = float(inputs.lidar_noise_m) ** 2 / 3.0
        self.n_hyp = 2 * self.n_thr
        self._model = np.zeros(model_size(self.n_thr))
        """The constant model and steady gains, packed (:func:`model_parts`)."""
        parts = model_parts(self._model, self.n_thr)
        self.phi, self.gamma, self.accel_per_thruster, self.process_cov, self._P_inf = parts[:5]
        phi, gamma = cw.cw_discrete(model.mean_motion_radps, self.ts)
        self.phi[:] = phi
        self.gamma[:] = gamma
        self.accel_per_thruster[:] = float(model.thrust_n) / float(model.mass_kg) * np.array(model.directions_body).T
        """(3, n_thr) body-frame acceleration of each fully open thruster, m/s²."""
        q = float(settings.process_noise_mps2) ** 2
        self.process_cov[:] = q * self.gamma @ self.gamma.T
        position = np.zeros((3, 6))
        position[:, :3] = np.eye(3)
        self._P_inf[:] = scipy.linalg.solve_discrete_are(
            self.phi.T, position.T, self.process_cov, self.noise_var * np.eye(3)
        )
        """Steady-state predicted covariance (DARE): once the filter's reaches it, the gains are constants."""
        for view, value in zip(parts[5:], gains(self._P_inf, self.phi, self.noise_var), strict=True):
            view[:] = value

        horizon = max(1, round(settings.horizon_s / self.ts))
        per_level = settings.onsets_per_level
        ends, spacings = [], []
        while not ends or ends[-1] < horizon:
            spacings.append(ONSET_GRID_FACTOR ** len(ends))
            ends.append(min(horizon, per_level * spacings[-1]))
        self._grid = np.array([ends, spacings], dtype=np.int64)
        """(2, levels): onset ages (samples) up to which each spacing of the grid applies (the last is the
        horizon), and the spacings 1, 5, 25, ..."""
        self.n_tracks = sum(
            -(-(end - start) // sp) + 1 for start, end, sp in zip([0, *ends[:-1]], ends, spacings, strict=True)
        )  # most onsets alive at once

        self._settings = np.zeros(N_SETTINGS)
        self._settings[NOISE_VAR] = self.noise_var
        self._settings[STEADY_BOUND] = STEADY_TOLERANCE * np.max(np.abs(self._P_inf))
        self._settings[MIN_EXCESS] = settings.min_excess_fraction
        self._settings[MARGIN] = settings.isolation_margin
        self._settings[THRESHOLD] = settings.threshold
        self._settings[ARMING] = settings.arming_s - 1e-9
        self._settings[CONFIRMATION] = settings.confirmation_samples
        self._settings[TS] = self.ts
        self._settings[VELOCITY_VAR] = self.VELOCITY_PRIOR_MPS**2
        self._threshold = float(settings.threshold)
        self._ts_ns = to_ns(self.ts)
        self.gate = SampleGate(self.ts, self.n_thr)

        slots = self.n_tracks + 1  # the ring of onsets, and the isolated onset (the last slot), which stays
        self._filter = np.zeros(FILTER_SIZE)
        self.x, self.P, self._R_prev = filter_parts(self._filter)
        self._counters = np.zeros(N_COUNTERS, dtype=np.int64)
        self._times = np.zeros(N_TIMES)
        self.tracks = np.zeros((self.n_hyp, slots, TRACK_SIZE))
        """Per hypothesis and track slot: φ, d and S (:data:`TRACK_PHI`, :data:`TRACK_D`, :data:`TRACK_S`)."""
        self.track_phi = self.tracks[..., TRACK_PHI]
        self.track_d = self.tracks[..., TRACK_D]
        self.track_S = self.tracks[..., TRACK_S]
        self.track_x = np.zeros((self.n_thr, slots))
        """Per thruster and track, the cross sum Σ ρ_excessᵀ V⁻¹ ρ_deficit of the stuck-at likelihood."""
        self.track_onset = np.full(slots, np.nan)
        self.track_onset_k = np.zeros(slots, dtype=np.int64)
        self._empty = np.ones(slots, dtype=bool)
        self._keys = np.full(self.BOOKINGS, NO_BOOKING, dtype=np.int64)
        self._booked = np.zeros((self.BOOKINGS, self.n_thr))
        """Open time (n_thr,) s booked by the commands seen on each period, by the period's start stamp
        (:attr:`_keys`, ns)."""
        self._status_ints = np.zeros(N_STATUS_INTS, dtype=np.int64)
        self._status_floats = np.zeros(N_STATUS_FLOATS)
        self._nan3, self._nan4 = np.full(3, math.nan), np.full(4, math.nan)
        """What :func:`glr_step` is given for the arrays of a sample it will not read."""
        self.reset()

    @property
    def threshold(self) -> float:
        """h, the log-likelihood ratio at which a fault is declared."""
        return self._threshold

    def describe(self) -> list[str]:
        """The test's settings and size, one line each (logged by the FDI node)."""
        g = self.settings
        return [
            f"GLR: h = {g.threshold:g}, onsets over {g.horizon_s:g} s on a geometric grid ({g.onsets_per_level} per "
            f"level, spacing x{ONSET_GRID_FACTOR}; {self.n_tracks} onsets x {self.n_hyp} hypotheses), "
            f"armed after {g.arming_s:g} s",
            f"GLR: LIDAR sigma {math.sqrt(self.noise_var) * 1e3:.3f} mm, process noise {g.process_noise_mps2:g} m/s^2, "
            f"smallest excess {g.min_excess_fraction:g} of full thrust, confirmation {g.confirmation_samples} samples",
        ]

    # ------------------------------------------------------------------ state
    @property
    def detected(self) -> bool:
        """A fault has been declared (latched)."""
        return bool(self._counters[DETECTED])

    @property
    def detection_time_s(self) -> float:
        """Time of the declaration, s (NaN: none)."""
        return float(self._times[T_DETECTION])

    @property
    def isolated(self) -> int:
        """The isolated thruster 1..n_thr (0: none yet)."""
        return int(self._counters[ISOLATED])

    @property
    def isolation_time_s(self) -> float:
        """Time of the isolation, s (NaN: none)."""
        return float(self._times[T_ISOLATION])

    @property
    def t_start(self) -> float:
        """Time the filter started, s (NaN before the first sample and after a gap)."""
        return float(self._times[T_START])

    def reset(self) -> None:
        """Forget every sample seen (as constructed)."""
        self.gate.reset()
        self._counters[:] = 0
        self._counters[BEST] = -1
        self._counters[ISOLATED_H] = -1
        self._times[:] = math.nan
        _restart(self._filter, self._counters, self._times, self._keys, *self._tracks())

    def armed(self, t_s: float) -> bool:
        """The test is active at ``t_s`` (``arming_s`` after the filter started)."""
        return bool(_is_armed(t_s, self._settings, self._counters, self._times))

    def parts(self) -> tuple[object, ...]:
        """The arguments of :func:`glr_step` after the sample's and before the outputs: Ts in ns, the gate's
        state and the kernels' arrays (advanced in place; the bookings are replaced when they grow)."""
        return (
            self._ts_ns, self.gate.state, self._model, self._settings, self._grid, self._filter, self._counters,
            self._times, *self._tracks(), self._keys, self._booked,
        )  # fmt: skip

    def _tracks(self) -> tuple[Array, Array, Array, Ints, Flags]:
        return self.tracks, self.track_x, self.track_onset, self.track_onset_k, self._empty

    def _grow(self, needed: int) -> None:
        """At least ``needed`` booking rows (a command's pulses reach further ahead than any before)."""
        rows = max(needed, 2 * self._keys.size)
        keys = np.full(rows, NO_BOOKING, dtype=np.int64)
        booked = np.zeros((rows, self.n_thr))
        keys[: self._keys.size] = self._keys
        booked[: self._keys.size] = self._booked
        self._keys, self._booked = keys, booked

    # ------------------------------------------------------------------ step
    def step(self, nav: NavSample, command: CommandSample | None) -> FdiSample:
        """Process one NAV sample and the command stamped at its measurement instant (module doc)."""
        read = self.gate.read(nav, command)
        state = NO_COMMAND_GIVEN if command is None else COMMAND_UNREADABLE
        if type(read) is Rejected:
            t, read_code, sample = read.t_s, int(read.validity), (math.nan, self._nan3, self._nan4, self._nan4)
            rates, t_cmd = self._nan3, math.nan
        else:
            t, nav_t, y_m, q_c, q_t, state, rates, t_cmd = read
            read_code, sample = _VALID, (nav_t, y_m, q_c, q_t)
        pulses_read, on, rise, delay = self._pulses(command)
        residual, excess, deficit = np.empty(3), np.empty(self.n_thr), np.empty(self.n_thr)
        outputs = (residual, excess, deficit, self._status_ints, self._status_floats)
        while needed := glr_step(
            t, *sample, read_code, state, rates, t_cmd, pulses_read, on, rise, delay, *self.parts(), *outputs
        ):
            self._grow(needed)
        ints, floats = self._status_ints.tolist(), self._status_floats.tolist()
        return FdiSample.fast(
            **{
                "t_s": t,
                "residual": residual,
                "residual_norm": floats[OUT_NORM],
                "threshold": math.nan,
                "detected": bool(ints[OUT_DETECTED]),
                "sigma": (0, 0, 0),
                "isolated_thruster": ints[OUT_ISOLATED],
                "confirmed": ints[OUT_ISOLATED] != 0,
                "correlations": np.zeros(self.n_thr),
                "validity": ints[OUT_VALIDITY],
                "candidate": ints[OUT_CANDIDATE],
                "armed": bool(ints[OUT_ARMED]),
                "detection_time_s": floats[OUT_DETECTION],
                "isolation_time_s": floats[OUT_ISOLATION],
                "statistic": floats[OUT_STATISTIC],
                "statistic_threshold": self._threshold,
                "detected_by": ints[OUT_DETECTED_BY],
                "fault_kind": ints[OUT_KIND],
                "magnitude": floats[OUT_MAGNITUDE],
                "onset_estimate_s": floats[OUT_ONSET],
                "excess_scores": excess,
                "deficit_scores": deficit,
            }
        )

    def _pulses(self, command: CommandSample | None) -> tuple[bool, Array, Array, float]:
        """Whether the command's on-times, rise times (n_thr,) and delay, s, read as such, and they (their values
        are :func:`glr_step`'s to check)."""
        if command is not None:
            try:
                on = np.asarray(command.on_times_s, dtype=np.float64)
                rise = np.asarray(command.rise_times_s, dtype=np.float64)
                delay = float(command.delay_s)
            except (TypeError, ValueError):
                pass
            else:
                if on.shape == rise.shape == (self.n_thr,):
                    return True, on, rise, delay
        return False, self._nan3, self._nan3, math.nan

    def replay(self, navs: NavColumns, commands: CommandColumns, matched: Ints) -> FdiTrace:
        """:meth:`step` on each NAV sample i of ``navs`` with command ``matched[i]`` of ``commands`` (-1: none),
        in one compiled loop: the same statuses, as a trace, and the same state after.

        ``matched`` (P,) pairs the first P NAV samples (:func:`~msr_fdi_node.gate.match_stamps`); the statuses
        are stamped with their publication times ``navs.t_s[:P]``.
        """
        P, n_thr = matched.shape[0], self.n_thr
        residual, excess, deficit = np.empty((P, 3)), np.empty((P, n_thr)), np.empty((P, n_thr))
        ints, floats = np.empty((P, N_STATUS_INTS), dtype=np.int64), np.empty((P, N_STATUS_FLOATS))
        columns = (
            navs.measurement_t_s, navs.t_s, navs.lidar_position_m, navs.q_chaser, navs.q_target, navs.valid,
            np.asarray(matched, dtype=np.int64), commands.t_s, commands.open_rates, commands.on_times_s,
            commands.rise_times_s, commands.delay_s, commands.open_rates.shape[1:] == (n_thr,),
            commands.on_times_s.shape[1:] == commands.rise_times_s.shape[1:] == (n_thr,),
        )  # fmt: skip
        done = 0
        while True:
            done, needed = _replay(done, *columns, *self.parts(), residual, excess, deficit, ints, floats)
            if not needed:
                break
            self._grow(needed)
        detected = ints[:, OUT_DETECTED].astype(bool)
        isolated = ints[:, OUT_ISOLATED].copy()
        return FdiTrace(
            t_s=np.asarray(navs.t_s[:P], dtype=np.float64),
            residual=residual,
            residual_norm=floats[:, OUT_NORM].copy(),
            threshold=np.full(P, math.nan),
            armed=ints[:, OUT_ARMED].astype(bool),
            detected=detected,
            sigma=np.zeros((P, 3), dtype=np.int64),
            candidate=ints[:, OUT_CANDIDATE].copy(),
            isolated_thruster=isolated,
            confirmed=isolated != 0,
            correlations=np.zeros((P, n_thr)),
            validity=ints[:, OUT_VALIDITY].copy(),
            statistic=floats[:, OUT_STATISTIC].copy(),
            statistic_threshold=np.full(P, self._threshold),
            detected_by=ints[:, OUT_DETECTED_BY].copy(),
            fault_kind=ints[:, OUT_KIND].copy(),
            magnitude=floats[:, OUT_MAGNITUDE].copy(),
            onset_estimate_s=floats[:, OUT_ONSET].copy(),
            excess_scores=excess,
            deficit_scores=deficit,
            measurement_t_s=np.array(navs.measurement_t_s[:P], dtype=np.float64),
            detection_time_s=floats[:, OUT_DETECTION].copy(),
            isolation_time_s=floats[:, OUT_ISOLATION].copy(),
        )

    def declare(self, t_s: float) -> None:
        """Declare a fault at ``t_s`` (this test's own alarm, or another's that this scheme isolates)."""
        declare_fault(t_s, self._counters, self._times)

    # ------------------------------------------------------------------ parts
    def _estimate(self, h: int, m: int, llr: Array, nu: Array) -> tuple[int, float, float]:
        """Kind code, magnitude (c or ψ) and onset of hypothesis ``h`` on track ``m`` (:func:`estimate`)."""
        return estimate(h, m, llr, nu, self.tracks, self.track_onset, self._empty, self._settings[MARGIN])
