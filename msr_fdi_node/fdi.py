"""The paper's FDI scheme at run time: residual generation (14), decision (32), isolation (33)-(34).

One NAV sample per call, in parts: the :class:`~msr_fdi_node.gate.SampleGate` checks the sample
and its command, the :class:`~msr_fdi_node.residual_generator.ResidualGenerator` gives r(k), the
:class:`~msr_fdi_node.decision.Decision` tests (32), an
:class:`~msr_fdi_node.isolation.IsolationRule` chosen at construction names σ(k) and the
:class:`~msr_fdi_node.isolation.ConfirmationWindow` confirms it (34). :class:`Fdi` is one
implementation of :class:`~msr_fdi_node.scheme.FdiScheme`.

Time alignment
--------------
The residual at NAV measurement time t_m uses the thruster open rates commanded for t_m,
i.e. the :class:`~msr_common.samples.CommandSample` stamped (integer nanoseconds) at
``nav.measurement_t_s``. The caller (the ROS node or the fast path's replay) matches it with a
:class:`~msr_fdi_node.gate.CommandMatcher` and passes it, or ``None``; a missing or
mismatched command gives ``NO_COMMAND``.

Bad input
---------
A sample with nav.valid False, a non-finite value anywhere (times, LIDAR, quaternions, open
rates) or a zero quaternion, a time equal to (duplicate) or before (out of order) the last
accepted one, or no command, is answered with a status carrying its validity code, NaN
residual, and the latched detection/isolation of before: no state changes, no declaration
can come from it, and no exception is raised (:class:`~msr_fdi_node.gate.SampleGate`).

Gaps
----
When a valid sample arrives more than 1.5 Ts after the last accepted one, the
``m = round(Δt/Ts) - 1`` missing steps are propagated by running the generator open loop
(:meth:`ResidualGenerator.predict`: last input, measurement replaced by the generator's own
prediction, so the missing steps themselves contribute a zero residual); the isolation
windows skip them. The sample is then processed normally and flagged ``MISSING_PREVIOUS``.
Gaps longer than ``max_gap_samples`` re-initialise the generator and re-arm the decision.

Start-up
--------
The generator is initialised at the first accepted sample with the position y, zero
velocity and the Padé states at their steady value (τ0/2)u, and the decision test is armed
only after ``arming_s`` (default: six time constants of the slowest observer eigenvalue),
so the initial velocity error transient cannot declare a fault.

Compiled step
-------------
Everything up to the decision — the gate's checks, the rotation, the generator, the gaps, the
window and the decision (32) — is one compiled kernel, :func:`fdi_step`, on the arrays the parts
hold (each part's own kernels, called from it); after the declaration the rule's kernel names
σ(k). The Python left per sample reads the records (:meth:`SampleGate.read`), latches the
isolation and builds the :class:`~msr_common.samples.FdiSample`.

Isolation windows
-----------------
The sliding sums of (33) run from the first sample (running window), so that when the
decision test declares a fault the window already holds the last N samples, among them the
fault-affected ones preceding the declaration (the fault starts before it is detected);
isolation — σ_j, the combination and the confirmation window (34) — starts at the
declaration, as in the paper. ``window_from_detection=True`` instead clears the window at
the declaration and fills it from there.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from msr_common.jit import njit
from msr_common.samples import DETECTED_BY_THRESHOLD, CommandSample, FdiSample, NavSample
from msr_common.scenario import FdiSettings, Scenario
from msr_fdi_node.decision import DETECTION_TIME, T_START, Decision, decide, is_armed
from msr_fdi_node.design import Design, cached_design, design_inputs
from msr_fdi_node.gate import Rejected, SampleGate, sample_validity
from msr_fdi_node.isolation import (
    ConfirmationWindow,
    CorrelationRule,
    DirectionRule,
    IsolationRule,
    SlidingWindow,
    window_clear,
    window_push,
)
from msr_fdi_node.residual_generator import ResidualGenerator, residual_predict, residual_step
from msr_fdi_node.validity import Validity

Array = NDArray[np.float64]
Ints = NDArray[np.int64]

_VALID = int(Validity.VALID)
_MISSING_PREVIOUS = int(Validity.MISSING_PREVIOUS)


def isolation_rule(settings: FdiSettings, design: Design) -> IsolationRule:
    """The rule ``settings.isolation`` names: correlation (33) with ``settings.combination``, or direction.

    The direction rule uses G_rf(0)⁺ and the impulse response of the fault error system (16) of ``design``.
    """
    if settings.isolation == "direction":
        return DirectionRule.from_design(design, settings.min_rate)
    return CorrelationRule(settings.combination, settings.single_residual, settings.min_rate)


@njit
def _initialise(
    t_s: float,
    u: Array,
    y: Array,
    init_left: Array,
    init_B: Array,
    half_tau0: float,
    n_pade: int,
    z: Array,
    ring: Array,
    sums: Array,
    hist: Array,
    ints: Ints,
    decision: Array,
) -> None:
    """Generator at y, zero velocity and the Padé states at (τ0/2) u (Tustin state); empty window; re-arm."""
    x0 = np.zeros(init_left.shape[0])
    x0[0:3] = y
    if n_pade:
        x0[6:9] = half_tau0 * u
    w = np.empty(u.shape[0] + y.shape[0])
    w[: u.shape[0]] = u
    w[u.shape[0] :] = y
    z[:] = np.dot(init_left, x0) - np.dot(init_B, w)  # z = (I - Ts/2 A) x - Ts/2 B w
    window_clear(ring, sums, hist, ints)
    decision[T_START] = t_s


@njit
def fdi_step(
    t_s: float,
    nav_t_s: float,
    lidar_m: Array,
    q_chaser: Array,
    q_target: Array,
    command: int,
    open_rates: Array,
    command_t_s: float,
    gate_last: Array,
    ts_s: float,
    thruster_matrix: Array,
    body_to_lvlh: Array,
    u_last: Array,
    init_left: Array,
    init_B: Array,
    half_tau0: float,
    n_pade: int,
    Phi: Array,
    Gamma: Array,
    C_r: Array,
    D_r: Array,
    D_u: Array,
    neg_D_y_inv: Array,
    z: Array,
    r: Array,
    ring: Array,
    sums: Array,
    hist: Array,
    ints: Ints,
    decision: Array,
    max_gap_samples: int,
    window_from_detection: bool,
    recompute_every: int,
    threshold: float,
    arming_s: float,
) -> tuple[int, float, bool, bool, float]:
    """One NAV sample through the gate, the generator (14), the window and the decision (32) (module doc).

    The first eight arguments are :meth:`SampleGate.read`'s. Then what :class:`Fdi` builds once
    (``Fdi.parts``): the parts' arrays, advanced in place — ``gate_last`` (1,) the gate's last admitted
    time, ``body_to_lvlh`` (3, 3) receives R(Q_tgt, Q_chs), ``u_last`` (3,) the last LVLH force, N,
    Φ … ``neg_D_y_inv`` and ``z``, ``r`` (3,) the generator's (:mod:`~msr_fdi_node.residual_generator`),
    ``ring`` … ``ints`` the window's (:class:`~msr_fdi_node.isolation.SlidingWindow`), ``decision`` (2,)
    the decision's — and the design's constants; last the settings a caller may change between samples.

    Returns
    -------
    (validity code, ‖r(k)‖₂ (NaN if rejected), armed, detected, detection time (NaN if none))
    """
    code = sample_validity(
        t_s, nav_t_s, lidar_m, q_chaser, q_target, command, open_rates, command_t_s, gate_last[0], ts_s, body_to_lvlh
    )
    if code != _VALID:
        armed = is_armed(t_s, decision[T_START], arming_s)
        return code, math.nan, armed, not np.isnan(decision[DETECTION_TIME]), decision[DETECTION_TIME]
    t_prev = gate_last[0]
    gate_last[0] = t_s
    u = np.dot(body_to_lvlh, np.dot(thruster_matrix, open_rates))  # LVLH force, N
    y = -lidar_m  # y = -y_m (eq. 31)
    if np.isnan(t_prev):
        _initialise(t_s, u, y, init_left, init_B, half_tau0, n_pade, z, ring, sums, hist, ints, decision)
    else:
        dt = t_s - t_prev
        missing = int(np.rint(dt / ts_s)) - 1 if dt > 1.5 * ts_s else 0
        if missing > 0:
            code = _MISSING_PREVIOUS
            if missing > max_gap_samples:
                _initialise(t_s, u, y, init_left, init_B, half_tau0, n_pade, z, ring, sums, hist, ints, decision)
            else:
                for _ in range(missing):
                    residual_predict(Phi, Gamma, C_r, D_r, D_u, neg_D_y_inv, z, u_last, r)
    residual_step(Phi, Gamma, C_r, D_r, z, u, y, r)
    norm = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    window_push(ring, sums, hist, ints, r, open_rates, recompute_every)
    u_last[:] = u
    if decide(decision, t_s, norm, threshold, arming_s) and window_from_detection:
        window_clear(ring, sums, hist, ints)
        window_push(ring, sums, hist, ints, r, open_rates, recompute_every)
    detected = not np.isnan(decision[DETECTION_TIME])
    return code, norm, is_armed(t_s, decision[T_START], arming_s), detected, decision[DETECTION_TIME]


class Fdi:
    """Thruster FDI of Fonod et al., fed one NAV sample and its matched command per call.

    Parameters
    ----------
    settings : FdiSettings
        Uses threshold_m, window_samples, confirmation_samples, combination, single_residual,
        min_rate and isolation (the design fields are the ``design``'s business).
    design : Design
        The residual generator (see :func:`fdi_from_scenario` for the scenario's own).
    threshold_m : float, optional
        Overrides ``settings.threshold_m``.
    arming_s : float, optional
        Start-up time before the decision test is active; default six time constants of the
        slowest observer eigenvalue.
    max_gap_samples : int
        Longest gap propagated open loop; longer gaps re-initialise.
    window_from_detection : bool
        Clear the isolation window at the declaration (see module doc).
    recompute_every : int
        Exact recomputation period of the sliding sums.
    """

    def __init__(
        self,
        settings: FdiSettings,
        design: Design,
        threshold_m: float | None = None,
        arming_s: float | None = None,
        max_gap_samples: int = 50,
        window_from_detection: bool = False,
        recompute_every: int = 1000,
    ) -> None:
        self.settings = settings
        self.design = design
        self.ts = float(design.ts_s)
        slowest = float(np.min(np.abs(np.real(design.report.achieved))))
        self.decision = Decision(
            settings.threshold_m if threshold_m is None else threshold_m,
            6.0 / slowest if arming_s is None else arming_s,
        )
        self.max_gap_samples = int(max_gap_samples)
        self.window_from_detection = bool(window_from_detection)
        self.M_bar = np.ascontiguousarray(design.thruster_matrix)
        self.n_thr = self.M_bar.shape[1]
        self.gate = SampleGate(self.ts, self.n_thr)
        self.generator = ResidualGenerator(*design.disc)
        self.window = SlidingWindow(settings.window_samples, 3, self.n_thr, recompute_every)
        self.rule = isolation_rule(settings, design)
        self.confirmation = ConfirmationWindow(settings.confirmation_samples)
        Ac, Br, _, _ = design.cont
        self._init_left = np.eye(Ac.shape[0]) - 0.5 * self.ts * Ac  # z = (I - Ts/2 A) x - Ts/2 B w (Tustin state)
        self._init_B = 0.5 * self.ts * Br
        self._n_pade = design.A_model.shape[0] - 6
        self._half_tau0 = 0.5 * design.report.tau0_s
        self._R = np.zeros((3, 3))
        self._nan3 = np.full(3, np.nan)
        self.u_last = np.zeros(3)
        gen, win = self.generator, self.window
        self.parts = (
            self.gate.state,
            self.ts,
            self.M_bar,
            self._R,
            self.u_last,
            self._init_left,
            self._init_B,
            self._half_tau0,
            self._n_pade,
            gen.Phi,
            gen.Gamma,
            gen.C_r,
            gen.D_r,
            gen.D_u,
            gen.neg_D_y_inv,
            gen.z,
            gen.r,
            win.ring,
            win.sums,
            win.hist,
            win.ints,
            self.decision.state,
        )
        """The arguments of :func:`fdi_step` after the sample's: the parts' arrays (advanced in place, never
        replaced) and the design's constants, gathered once."""
        self.reset()

    @property
    def threshold(self) -> float:
        """J_T, m."""
        return self.decision.threshold

    def describe(self) -> list[str]:
        """The design report (:class:`~msr_fdi_node.design.Design`), then J_T: what the FDI node logs."""
        return [*self.design.report.text().splitlines(), f"threshold J_T = {self.threshold:.6g} m"]

    # ---------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget everything (as constructed)."""
        self.gate.reset()
        self.generator.reset()
        self.window.clear()
        self.decision.reset()
        self.confirmation.reset()
        self.u_last[:] = 0.0
        self.isolated = 0
        self.isolation_time_s = math.nan
        self.sigma: tuple[int, int, int] = (0, 0, 0)
        self.candidate = 0
        self.correlations = np.zeros(self.n_thr)

    # ---------------------------------------------------------------- step
    def _status(
        self, t: float, residual: Array, norm: float, code: int, armed: bool, detected: bool, detection_time_s: float
    ) -> FdiSample:
        """The status of this sample: its residual and validity, and the latched decision and isolation."""
        return FdiSample.fast(
            t_s=t,
            residual=residual.copy(),
            residual_norm=norm,
            threshold=self.decision.threshold,
            detected=detected,
            sigma=self.sigma,
            isolated_thruster=self.isolated,
            confirmed=self.isolated != 0,
            correlations=self.correlations.copy(),
            validity=code,
            candidate=self.candidate,
            armed=armed,
            detection_time_s=detection_time_s,
            isolation_time_s=self.isolation_time_s,
            detected_by=DETECTED_BY_THRESHOLD if detected else 0,
        )

    def step(self, nav: NavSample, command: CommandSample | None) -> FdiSample:
        """Process one NAV sample and the command matched to its measurement time (see module doc)."""
        read = self.gate.read(nav, command)
        d = self.decision
        if type(read) is Rejected:
            armed = d.armed(read.t_s)
            return self._status(
                read.t_s, self._nan3, math.nan, int(read.validity), armed, d.detected, d.detection_time_s
            )
        code, norm, armed, detected, detection_time_s = fdi_step(
            *read,
            *self.parts,
            self.max_gap_samples,
            self.window_from_detection,
            self.window.recompute_every,
            d.threshold,
            d.arming_s,
        )
        t = read[0]
        if code != _VALID and code != _MISSING_PREVIOUS:
            return self._status(t, self._nan3, norm, code, armed, detected, detection_time_s)
        if detected:
            self._isolate(t, self._R)
        return self._status(t, self.generator.r, norm, code, armed, detected, detection_time_s)

    def _isolate(self, t: float, R: Array) -> None:
        found = self.rule.isolate(self.window, R)
        self.sigma, self.correlations, self.candidate = found.sigma, found.scores, found.candidate
        if self.confirmation.update(found.candidate) and self.isolated == 0:  # eq. (34)
            self.isolated = found.candidate
            self.isolation_time_s = t


def fdi_from_scenario(scenario: Scenario, design: Design | None = None, threshold_m: float | None = None) -> Fdi:
    """The scenario's FDI: its ``fdi`` settings and its design (cached), or the given ``design``.

    ``threshold_m`` overrides ``scenario.fdi.threshold_m``.
    """
    chosen = cached_design(design_inputs(scenario)) if design is None else design
    return Fdi(scenario.fdi, chosen, threshold_m=threshold_m)
