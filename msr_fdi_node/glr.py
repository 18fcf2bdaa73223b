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
``[min_excess_fraction, 1]``, ψ in ``[0, 1]``; :meth:`GlrScheme._likelihoods`). A fault is declared
when ``max_{h,θ} ℓ`` reaches ``threshold`` once armed. The best hypothesis, leading every other by
``isolation_margin`` for ``confirmation_samples`` consecutive samples, is isolated: its thruster and
onset θ̂ (replaced later by any onset of the window that explains the data better), its magnitude
(refining), and, once settled, its kind (stuck open if ``ĉ ≥ KIND_BOUNDARY`` else stuck at ĉ; stuck
closed if ``ψ̂ ≥ KIND_BOUNDARY`` else loss of efficiency ψ̂; :meth:`GlrScheme._estimate`).

Opposite thrusters (``d_{i+4} = -d_i``) predict the same direction; the two families still differ: an
excess is a constant force of at least ``min_excess_fraction`` of full thrust, a deficit follows the
commanded pulses of its thruster in time and is bounded by them, which the likelihood weighs.

Gaps
----
The input model needs every command, and a scheme sees only the command of each admitted sample:
a gap re-initialises the filter and the tests (and re-arms), keeping a declaration already made.

Cost
----
One step is a 6-state Kalman update (constant gains once at the DARE solution) and 16 hypotheses ×
the grid's onsets (32 for the defaults) 6-state track updates, vectorised: about 0.25-0.35 ms per
sample here; ``msr-bench`` measures it in the node.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from msr_common import cw
from msr_common.samples import DETECTED_BY_SEQUENTIAL, CommandSample, FdiSample, NavSample
from msr_common.scenario import FaultType, GlrSettings
from msr_common.wire import FAULT_TYPE_CODES, to_ns
from msr_dynamics_node.pulses import PulseTrain
from msr_fdi_node.gate import Admitted, SampleGate
from msr_fdi_node.schemes import SchemeInputs
from msr_fdi_node.validity import Validity

Array = NDArray[np.float64]

ONSET_GRID_FACTOR = 5
"""Each level of the onset grid is this many times coarser than the one before (module doc)."""

STEADY_TOLERANCE = 1e-6
"""Relative distance of the predicted covariance to the DARE solution at which the gains become constants
(reached about 250 s into a run at the reference noise; the gains then differ from the exact ones by
less than this, far below what the statistics resolve)."""

LOCKED = -1
"""Track slot of the isolated onset (the last one), kept out of the ring of onsets."""

KIND_SIGMA = 0.05
"""Standard error of ĉ or ψ̂ at which the kind is stated: the boundary is then 5 of them from 0.5 and 1."""

KIND_SPREAD = 0.1
"""Largest distance, in c or ψ, from the stated magnitude to that of any onset not yet ruled out, at which the
kind is stated (two :data:`KIND_SIGMA`): the magnitude's error from the onset's, which its standard error
does not hold. Chosen beforehand and checked on the selection seeds only."""

KIND_BOUNDARY = 0.75
"""Estimated c (excess) or ψ (deficit) at and above which a fault reads as stuck open / stuck closed:
half-way between the campaign's 0.5 faults and the full ones (chosen)."""


@dataclass(frozen=True)
class _Gains:
    """The filter's gains for one predicted covariance, and the track recursion they make.

    With ``E`` the position rows, a unit-fault track ``φ`` (6,) goes to ``φ⁻ = Φ φ + drive``, gives the
    whitened innovation signature ``Lᵀ E φ⁻`` (``V⁻¹ = L Lᵀ``) and is left at ``φ⁻ - K E φ⁻``; as row
    vectors these are the products ``φ to_rho`` and ``φ to_next`` (plus the drive's share).
    """

    K: Array
    """(6, 3) Kalman gain."""
    L: Array
    """(3, 3) lower Cholesky factor of V⁻¹, the inverse innovation covariance."""
    absorb: Array
    """(6, 6) ``(I - K E)ᵀ``: what the update leaves of a track."""
    to_next: Array
    """(6, 6) ``Φᵀ absorb``."""
    to_rho: Array
    """(6, 3) ``Φᵀ Eᵀ L``."""
    IKC: Array
    """(6, 6) ``I - K E``."""

    @classmethod
    def of(cls, P_pred: Array, phi: Array, noise_var: float) -> _Gains:
        V_inv = np.linalg.inv(P_pred[:3, :3] + noise_var * np.eye(3))
        K = P_pred[:, :3] @ V_inv
        L = np.linalg.cholesky(V_inv)
        IKC = np.eye(6)
        IKC[:, :3] -= K
        absorb = np.ascontiguousarray(IKC.T)
        return cls(K, L, absorb, phi.T @ absorb, phi.T[:, :3] @ L, IKC)


class GlrScheme:
    """The GLR scheme of the module doc, stepped once per NAV sample (an :class:`~msr_fdi_node.scheme.FdiScheme`).

    Parameters
    ----------
    inputs : SchemeInputs
        Uses ``settings.glr``, the model's period, mass, thrust, directions and mean motion, and the
        LIDAR noise.
    """

    VELOCITY_PRIOR_MPS = 0.05
    """Prior standard deviation of the initial relative velocity per axis, m/s: 2.5 times the approach's
    fastest closing speed (2 cm/s), so the filter does not assume the initial state it estimates."""

    def __init__(self, inputs: SchemeInputs) -> None:
        settings: GlrSettings = inputs.settings.glr
        model = inputs.model
        self.settings = settings
        self.ts = float(model.ts_s)
        self.n_thr = len(model.directions_body)
        self.phi, self.gamma = cw.cw_discrete(model.mean_motion_radps, self.ts)
        self.accel_per_thruster = float(model.thrust_n) / float(model.mass_kg) * np.array(model.directions_body).T
        """(3, n_thr) body-frame acceleration of each fully open thruster, m/s²."""
        q = float(settings.process_noise_mps2) ** 2
        self.process_cov = q * self.gamma @ self.gamma.T
        self.noise_var = float(inputs.lidar_noise_m) ** 2 / 3.0
        self.n_hyp = 2 * self.n_thr
        horizon = max(1, round(settings.horizon_s / self.ts))
        per_level = settings.onsets_per_level
        ends, spacings = [], []
        while not ends or ends[-1] < horizon:
            spacings.append(ONSET_GRID_FACTOR ** len(ends))
            ends.append(min(horizon, per_level * spacings[-1]))
        self._level_ends = np.array(ends)
        """Onset ages (samples) up to which each spacing of the grid applies; the last is the horizon."""
        self._spacings = np.array(spacings)
        """Onset spacing (samples) of each level: 1, 5, 25, ..."""
        self.n_tracks = sum(
            -(-(end - start) // sp) + 1 for start, end, sp in zip([0, *ends[:-1]], ends, spacings, strict=True)
        )  # most onsets alive at once
        self.gate = SampleGate(self.ts, self.n_thr)
        self._ts_ns = to_ns(self.ts)
        self._no_pulse = np.zeros(self.n_thr)
        position = np.zeros((3, 6))
        position[:, :3] = np.eye(3)
        self._P_inf = scipy.linalg.solve_discrete_are(
            self.phi.T, position.T, self.process_cov, self.noise_var * np.eye(3)
        )
        """Steady-state predicted covariance (DARE): once the filter's reaches it, the gains are constants."""
        self._gains_inf = _Gains.of(self._P_inf, self.phi, self.noise_var)
        self.reset()

    @property
    def threshold(self) -> float:
        """h, the log-likelihood ratio at which a fault is declared."""
        return float(self.settings.threshold)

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
    def reset(self) -> None:
        """Forget every sample seen (as constructed)."""
        self.gate.reset()
        self._restart()
        self.detected = False
        self.detection_time_s = math.nan
        self.isolated = 0
        self.isolation_time_s = math.nan
        self._best = -1
        self._held = 0
        self._isolated_h = -1
        self._kind = 0
        self._kind_candidate = 0
        self._kind_held = 0

    def _restart(self) -> None:
        """A new filter and empty tests (at the first sample and after a gap)."""
        self.x = np.zeros(6)
        self.P = np.zeros((6, 6))
        self._steady: _Gains | None = None
        self._started = False
        self.t_start = math.nan
        self._booked: dict[int, Array] = {}
        """Open time (n_thr,) s booked by the commands seen on each period, by the period's start stamp, ns."""
        self._R_prev = np.eye(3)
        self._t_prev = math.nan
        self._k = 0
        slots = self.n_tracks + 1  # the ring of onsets, and the isolated onset (LOCKED), which stays
        self.track_phi = np.zeros((self.n_hyp, slots, 6))
        self.track_d = np.zeros((self.n_hyp, slots))
        self.track_S = np.zeros((self.n_hyp, slots))
        self.track_x = np.zeros((self.n_thr, slots))
        """Per thruster and track, the cross sum Σ ρ_excessᵀ V⁻¹ ρ_deficit of the stuck-at likelihood."""
        self.track_onset = np.full(slots, np.nan)
        self.track_onset_k = np.zeros(slots, dtype=np.int64)
        self._empty = np.ones(slots, dtype=bool)
        self._any_empty = True

    def armed(self, t_s: float) -> bool:
        """The test is active at ``t_s`` (``arming_s`` after the filter started)."""
        return self._started and t_s - self.t_start >= self.settings.arming_s - 1e-9

    # ------------------------------------------------------------------ step
    def step(self, nav: NavSample, command: CommandSample | None) -> FdiSample:
        """Process one NAV sample and the command stamped at its measurement instant (module doc)."""
        if not self._pulses_readable(command):
            t = float(nav.measurement_t_s) if isinstance(nav.measurement_t_s, (int, float)) else math.nan
            return self._status(t, None, math.nan, Validity.REJECTED_NONFINITE, np.zeros((2, self.n_thr)), None)
        sample = self.gate.admit(nav, command)
        if not isinstance(sample, Admitted):
            return self._status(sample.t_s, None, math.nan, sample.validity, np.zeros((2, self.n_thr)), None)
        code = Validity.VALID
        if self._started and sample.t_s - self._t_prev > 1.5 * self.ts:
            code = Validity.MISSING_PREVIOUS
            self._restart()
        self._add_pulses(sample.command)
        y = -np.asarray(sample.lidar_position_m, dtype=float)
        if not self._started:
            self._initialise(sample.t_s, y, sample.body_to_lvlh)
            return self._status(sample.t_s, None, math.nan, code, np.zeros((2, self.n_thr)), None)
        innovation = self._update(sample.t_s, y)
        self._R_prev = sample.body_to_lvlh
        self._t_prev = sample.t_s
        llr, nu = self._likelihoods()
        scores = llr.max(axis=1).reshape(2, self.n_thr)
        statistic = float(scores.max()) if self.armed(sample.t_s) else math.nan  # no test before armed
        if not self.detected and statistic >= self.threshold:
            self.declare(sample.t_s)
        best = self._isolate(sample.t_s, llr, nu)
        self._new_track(sample.t_s)
        return self._status(sample.t_s, innovation, statistic, code, scores, (*best, llr, nu))

    def declare(self, t_s: float) -> None:
        """Declare a fault at ``t_s`` (this test's own alarm, or another's that this scheme isolates)."""
        if not self.detected:
            self.detected = True
            self.detection_time_s = t_s

    # ------------------------------------------------------------------ parts
    def _initialise(self, t: float, y: Array, R: Array) -> None:
        self.x[:3] = y
        self.P = np.diag([self.noise_var] * 3 + [self.VELOCITY_PRIOR_MPS**2] * 3)
        self._started = True
        self.t_start = t
        self._t_prev = t
        self._R_prev = R
        self._new_track(t)

    def _add_pulses(self, command: CommandSample) -> None:
        """Book the open time of ``command``'s pulses on the periods they fall in (the pulse model, exactly)."""
        on = np.asarray(command.on_times_s, dtype=float)
        if not np.any(on > 0.0):  # most periods fire nothing
            return
        delay = float(command.delay_s)
        rise = np.asarray(command.rise_times_s, dtype=float)
        periods = math.ceil((delay + float(np.max(on + rise))) / self.ts) + 1
        t_c = float(command.t_s)
        train = PulseTrain(np.full((1, self.n_thr), t_c + delay), on[None, :], rise[None, :])
        shares = train.integrals_on_grid(t_c + self.ts * np.arange(periods + 1))
        k0 = to_ns(t_c)
        for j in range(periods):
            key = k0 + j * self._ts_ns
            if key in self._booked:
                self._booked[key] += shares[j]
            else:
                self._booked[key] = shares[j].copy()

    def _pulses_readable(self, command: CommandSample | None) -> bool:
        """The command's on-times, rise times and delay are what the pulse model reads (or there is no command)."""
        if command is None:
            return True
        try:
            on = np.asarray(command.on_times_s, dtype=float)
            rise = np.asarray(command.rise_times_s, dtype=float)
            delay = float(command.delay_s)
        except (TypeError, ValueError):
            return False
        shapes = on.shape == (self.n_thr,) and rise.shape == (self.n_thr,)
        return bool(
            shapes and np.all(np.isfinite(on)) and np.all(np.isfinite(rise)) and math.isfinite(delay)
            and np.all(on >= 0) and np.all(rise >= 0) and delay >= 0
        )  # fmt: skip

    def _delivered(self, t0: float) -> Array:
        """(n_thr,) mean open fraction delivered over the period starting at ``t0`` (bookings up to it dropped)."""
        key = to_ns(t0)
        for old in [k for k in self._booked if k < key]:
            del self._booked[old]
        return self._booked.pop(key, self._no_pulse) / self.ts

    def _update(self, t: float, y: Array) -> Array:
        u_bar = self._delivered(self._t_prev)
        accel_lvlh = self._R_prev @ (self.accel_per_thruster * u_bar)  # (3, n_thr): each thruster's share
        x_pred = self.phi @ self.x + self.gamma @ accel_lvlh.sum(axis=1)
        if self._steady is None:
            P_pred = self.phi @ self.P @ self.phi.T + self.process_cov
            g = _Gains.of(P_pred, self.phi, self.noise_var)
            self.P = g.IKC @ P_pred @ g.IKC.T + self.noise_var * g.K @ g.K.T  # Joseph form: stays positive
            if np.max(np.abs(P_pred - self._P_inf)) <= STEADY_TOLERANCE * np.max(np.abs(self._P_inf)):
                self._steady = self._gains_inf
        else:
            g = self._steady
        innovation = y - x_pred[:3]
        full = self._R_prev @ self.accel_per_thruster  # (3, n_thr) fully open, LVLH
        drive = np.concatenate([full.T, -accel_lvlh.T]) @ self.gamma.T  # (16, 6): excess, then deficit
        flat = self.track_phi.reshape(-1, 6)
        rho_w = (flat @ g.to_rho).reshape((*self.track_d.shape, 3)) + (drive[:, :3] @ g.L)[:, None, :]
        nxt = (flat @ g.to_next).reshape(self.track_phi.shape) + (drive @ g.absorb)[:, None, :]
        if self._any_empty:
            rho_w[:, self._empty, :] = 0.0
            nxt[:, self._empty, :] = 0.0
        self.track_phi = nxt
        self.track_d += rho_w @ (g.L.T @ innovation)
        self.track_S += np.einsum("hmi,hmi->hm", rho_w, rho_w)
        self.track_x += np.einsum("hmi,hmi->hm", rho_w[: self.n_thr], rho_w[self.n_thr :])
        self.x = x_pred + g.K @ innovation
        return innovation

    def _likelihoods(self) -> tuple[Array, Array]:
        """(16, M) log-likelihood ratio and magnitude of every hypothesis and onset (0 for empty tracks).

        Rows 0..7, stuck at c (c = 1: stuck open): the fault adds ``c`` full thrust and removes the
        commanded pulses, so the innovation mean is ``c ρ_e + ρ_d`` and
        ``ℓ(c) = c d_e + d_d - c S_ed - (c² S_e + S_d) / 2``, ``c* = clip((d_e - S_ed) / S_e, c_lo, 1)``.
        Rows 8..15, loss of efficiency ψ (ψ = 1: stuck closed): mean ``ψ ρ_d``,
        ``ℓ(ψ) = ψ d_d - ψ² S_d / 2``, ``ψ* = clip(d_d / S_d, 0, 1)``.
        """
        n = self.n_thr
        d, S = self.track_d, self.track_S
        d_e, d_d, S_e, S_d, S_ed = d[:n], d[n:], S[:n], S[n:], self.track_x
        c = np.clip((d_e - S_ed) / np.where(S_e > 0, S_e, 1.0), self.settings.min_excess_fraction, 1.0)
        psi = np.clip(d_d / np.where(S_d > 0, S_d, 1.0), 0.0, 1.0)
        stuck_at = c * d_e + d_d - c * S_ed - 0.5 * (c * c * S_e + S_d)
        lossy = psi * d_d - 0.5 * psi * psi * S_d
        llr = np.where(S > 0, np.concatenate([stuck_at, lossy]), 0.0)
        return np.maximum(llr, 0.0), np.concatenate([c, psi])

    def _isolate(self, t: float, llr: Array, nu: Array) -> tuple[int, int]:
        """The best (hypothesis, track); once a fault is declared, counts it towards the confirmation while
        its log-likelihood ratio leads every other hypothesis's by ``isolation_margin``."""
        per_hypothesis = llr.max(axis=1)
        flat = int(np.argmax(llr))
        h, m = divmod(flat, llr.shape[1])
        if self.detected and self.isolated == 0:
            lead = per_hypothesis[h] - np.max(np.delete(per_hypothesis, h))
            if lead < self.settings.isolation_margin:
                self._held = 0
            else:
                self._held = self._held + 1 if h == self._best else 1
            self._best = h
            if self._held >= self.settings.confirmation_samples:
                self.isolated = h % self.n_thr + 1
                self.isolation_time_s = t
                self._isolated_h = h
                self._lock(m, llr, nu)
        elif self._isolated_h >= 0:
            # the isolated hypothesis's onset stays the likeliest one seen: a ring onset that explains the
            # data better (its pulses since the confirmation have told the onsets apart) replaces it
            ring = int(np.argmax(llr[self._isolated_h, :LOCKED]))
            if llr[self._isolated_h, ring] > llr[self._isolated_h, LOCKED]:
                self._lock(ring, llr, nu)
        return h, m

    def _lock(self, m: int, llr: Array, nu: Array) -> None:
        """Keep track ``m`` (the isolated onset) out of the ring, so its estimates go on refining past the horizon."""
        for a in (self.track_phi, self.track_d, self.track_S, self.track_x, llr, nu):
            a[:, LOCKED] = a[:, m]
        for a in (self.track_onset, self.track_onset_k, self._empty):
            a[LOCKED] = a[m]
        self._any_empty = bool(self._empty.any())

    def _new_track(self, t: float) -> None:
        """Start the onset ``t`` (sample index k) and drop the onsets the geometric grid no longer keeps."""
        k = self._k
        live = ~self._empty[:LOCKED]
        age = k - self.track_onset_k[:LOCKED]
        level = np.searchsorted(self._level_ends, age, side="right")  # which spacing applies at this age
        spacing = np.take(self._spacings, level, mode="clip")
        gone = live & ((level >= len(self._level_ends)) | (self.track_onset_k[:LOCKED] % spacing != 0))
        self._empty[:LOCKED][gone] = True
        slot = int(np.argmax(self._empty[:LOCKED]))
        for a in (self.track_phi, self.track_d, self.track_S, self.track_x):
            a[:, slot] = 0.0
        self.track_onset[slot] = t
        self.track_onset_k[slot] = k
        self._empty[slot] = False
        self._any_empty = bool(self._empty.any())
        self._k += 1

    def _estimate(self, h: int, m: int, llr: Array, nu: Array) -> tuple[int, float, float]:
        """Kind code, magnitude (c or ψ) and onset of hypothesis ``h`` on track ``m``.

        The kind is a candidate (non-zero) only when the magnitude is settled: its standard error
        ``1 / sqrt(S)`` is at most :data:`KIND_SIGMA`, and over the onsets the data cannot yet rule out
        (log-likelihood ratio within ``isolation_margin`` of the best, as for the thrusters) the magnitude
        stays within :data:`KIND_SPREAD` of it and on the same side of :data:`KIND_BOUNDARY`. An onset a few
        seconds early biases ψ̂ low (it spreads the missing thrust over pulses that were whole) until the
        thruster's later pulses tell the onsets apart.
        """
        magnitude = float(nu[h, m])
        onset = float(self.track_onset[m])
        S = self.track_S[h, m]
        plausible = nu[h, (llr[h] >= llr[h, m] - self.settings.isolation_margin) & ~self._empty]
        sides = plausible >= KIND_BOUNDARY
        settled = S > 0 and 1.0 / math.sqrt(S) <= KIND_SIGMA and np.max(np.abs(plausible - magnitude)) <= KIND_SPREAD
        if not settled or sides.any() != sides.all():
            return 0, magnitude, onset
        full = magnitude >= KIND_BOUNDARY
        if h < self.n_thr:
            kind = FaultType.STUCK_OPEN if full else FaultType.STUCK_AT
        else:
            kind = FaultType.STUCK_CLOSED if full else FaultType.LOSS_OF_EFFICIENCY
        return FAULT_TYPE_CODES[kind], magnitude, onset

    def _status(
        self,
        t: float,
        innovation: Array | None,
        statistic: float,
        code: Validity,
        scores: Array,
        found: tuple[int, int, Array, Array] | None,
    ) -> FdiSample:
        magnitude, onset = math.nan, math.nan
        if found is not None and self.detected:
            h, m, llr, nu = found
            if self._isolated_h >= 0:  # the isolated hypothesis and onset stay; the magnitude refines
                h, m = self._isolated_h, LOCKED
            candidate, magnitude, onset = self._estimate(h, m, llr, nu)
            if self._isolated_h >= 0 and not self._kind:
                # like the thruster, the kind is stated once the same one held for confirmation_samples
                self._kind_held = self._kind_held + 1 if candidate and candidate == self._kind_candidate else 1
                self._kind_candidate = candidate
                if candidate and self._kind_held >= self.settings.confirmation_samples:
                    self._kind = candidate
        kind = self._kind
        r = np.full(3, np.nan) if innovation is None else innovation
        return FdiSample(
            t_s=t,
            residual=r.copy(),
            residual_norm=float(np.linalg.norm(r)) if innovation is not None else math.nan,
            threshold=math.nan,
            detected=self.detected,
            sigma=(0, 0, 0),
            isolated_thruster=self.isolated,
            confirmed=self.isolated != 0,
            correlations=np.zeros(self.n_thr),
            validity=int(code),
            candidate=(self._best % self.n_thr + 1) if self._best >= 0 else 0,
            armed=self.armed(t),
            detection_time_s=self.detection_time_s,
            isolation_time_s=self.isolation_time_s,
            statistic=statistic,
            statistic_threshold=self.threshold,
            detected_by=DETECTED_BY_SEQUENTIAL if self.detected else 0,
            fault_kind=kind,
            magnitude=magnitude,
            onset_estimate_s=onset,
            excess_scores=scores[0].copy(),
            deficit_scores=scores[1].copy(),
        )
