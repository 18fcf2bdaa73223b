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

from msr_common.samples import DETECTED_BY_THRESHOLD, CommandSample, FdiSample, NavSample
from msr_common.scenario import FdiSettings, Scenario
from msr_fdi_node.decision import Decision
from msr_fdi_node.design import Design, cached_design, design_inputs
from msr_fdi_node.gate import Admitted, SampleGate
from msr_fdi_node.isolation import ConfirmationWindow, CorrelationRule, DirectionRule, IsolationRule, SlidingWindow
from msr_fdi_node.residual_generator import ResidualGenerator
from msr_fdi_node.validity import Validity

Array = NDArray[np.float64]


def isolation_rule(settings: FdiSettings, design: Design) -> IsolationRule:
    """The rule ``settings.isolation`` names: correlation (33) with ``settings.combination``, or direction.

    The direction rule uses G_rf(0)⁺ and the impulse response of the fault error system (16) of ``design``.
    """
    if settings.isolation == "direction":
        return DirectionRule.from_design(design, settings.min_rate)
    return CorrelationRule(settings.combination, settings.single_residual, settings.min_rate)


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
        self._u = np.zeros(3)
        self._y = np.zeros(3)
        self._thr_tmp = np.zeros(3)
        self._nan3 = np.full(3, np.nan)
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
        self.u_last = np.zeros(3)
        self.isolated = 0
        self.isolation_time_s = math.nan
        self.sigma: tuple[int, int, int] = (0, 0, 0)
        self.candidate = 0
        self.correlations = np.zeros(self.n_thr)

    # ---------------------------------------------------------------- step
    def _status(self, t: float, residual: Array, norm: float, code: Validity, armed: bool) -> FdiSample:
        """The status of this sample: its residual and validity, and the latched decision and isolation."""
        return FdiSample(
            t_s=t,
            residual=residual.copy(),
            residual_norm=norm,
            threshold=self.decision.threshold,
            detected=self.decision.detected,
            sigma=self.sigma,
            isolated_thruster=self.isolated,
            confirmed=self.isolated != 0,
            correlations=self.correlations.copy(),
            validity=int(code),
            candidate=self.candidate,
            armed=armed,
            detection_time_s=self.decision.detection_time_s,
            isolation_time_s=self.isolation_time_s,
            detected_by=DETECTED_BY_THRESHOLD if self.decision.detected else 0,
        )

    def _initialise(self, t: float, u: Array, y: Array) -> None:
        n = self._init_left.shape[0]
        x0 = np.zeros(n)
        x0[0:3] = y
        if self._n_pade:
            x0[6:9] = 0.5 * self.design.report.tau0_s * u
        w = np.concatenate([u, y])
        self.generator.reset(self._init_left @ x0 - self._init_B @ w)
        self.window.clear()
        self.decision.start(t)

    def step(self, nav: NavSample, command: CommandSample | None) -> FdiSample:
        """Process one NAV sample and the command matched to its measurement time (see module doc)."""
        sample = self.gate.admit(nav, command)
        if not isinstance(sample, Admitted):
            return self._status(sample.t_s, self._nan3, math.nan, sample.validity, self.decision.armed(sample.t_s))
        t, u_thr, R = sample.t_s, sample.open_rates, sample.body_to_lvlh
        u = self._u
        np.dot(self.M_bar, u_thr, out=self._thr_tmp)
        np.dot(R, self._thr_tmp, out=u)
        y = self._y
        np.negative(sample.lidar_position_m, out=y)  # y = -y_m (eq. 31)

        code = Validity.VALID
        t_prev = sample.previous_t_s
        if math.isnan(t_prev):
            self._initialise(t, u, y)
        else:
            missing = round((t - t_prev) / self.ts) - 1 if t - t_prev > 1.5 * self.ts else 0
            if missing > 0:
                code = Validity.MISSING_PREVIOUS
                if missing > self.max_gap_samples:
                    self._initialise(t, u, y)
                else:
                    for _ in range(missing):
                        self.generator.predict(self.u_last)
        r = self.generator.step(u, y)
        norm = math.sqrt(float(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]))
        self.window.push(r, u_thr)
        self.u_last[:] = u
        if self.decision.update(t, norm) and self.window_from_detection:
            self.window.clear()
            self.window.push(r, u_thr)
        if self.decision.detected:
            self._isolate(t, R)
        return self._status(t, r, norm, code, self.decision.armed(t))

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
