"""The FDI run-time: residual generation (14), decision (32), isolation (33)-(34), one NAV sample per call.

Time alignment
--------------
The residual at NAV measurement time t_m uses the thruster open rates commanded for t_m,
i.e. the :class:`~msr_common.samples.CommandSample` whose ``t_s`` equals
``nav.measurement_t_s`` (within a quarter of the control period). The caller (the ROS node
or the in-process runner) keeps a short history of commands by stamp and passes the one it
matched, or ``None``; a missing or mismatched command gives ``NO_COMMAND``.

Bad input
---------
A sample with nav.valid False, a non-finite value anywhere (times, LIDAR, quaternions, open
rates) or a zero quaternion, a time equal to (duplicate) or before (out of order) the last
accepted one, or no command, is answered with a status carrying its validity code, NaN
residual, and the latched detection/isolation of before: no state changes, no declaration
can come from it, and no exception is raised.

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

from msr_common.samples import CommandSample, FdiSample, NavSample
from msr_common.scenario import Scenario
from msr_fdi_node.design import Design, design_from_scenario
from msr_fdi_node.isolation import (
    ConfirmationWindow,
    DirectionIsolator,
    SlidingWindow,
    combine_single,
    combine_smallest,
    combine_vote,
    combined_correlations,
    eligible_thrusters,
    per_residual_sigma,
)
from msr_fdi_node.residual_generator import ResidualGenerator
from msr_fdi_node.validity import Validity

Array = NDArray[np.float64]


_DESIGN_CACHE: dict[str, Design] = {}


def cached_design(scenario: Scenario) -> Design:
    """``design_from_scenario`` memoised on what the design reads (the improved design takes ~2 s).

    The design depends on the FDI settings, the orbit, the chaser mass, the thrusters and the
    control period only; seeds, faults and noise levels of a campaign share one design.
    """
    s = scenario
    key = repr(
        (
            s.fdi.design,
            tuple(s.fdi.eigenvalues),
            s.time.control_period_s,
            s.chaser.mass_kg,
            s.thrusters.thrust_n,
            tuple(map(tuple, s.thrusters.directions_body)),
            s.thrusters.delay,
            s.mars.gm_m3ps2,
            s.mars.equatorial_radius_m,
            s.orbit.altitude_m,
        )
    )
    if key not in _DESIGN_CACHE:
        if len(_DESIGN_CACHE) >= 16:
            _DESIGN_CACHE.pop(next(iter(_DESIGN_CACHE)))
        _DESIGN_CACHE[key] = design_from_scenario(scenario)
    return _DESIGN_CACHE[key]


def _finite(a: Array) -> bool:
    return bool(np.all(np.isfinite(a)))


def _dcm(q: Array) -> Array | None:
    n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]
    if not n2 > 1e-12:
        return None
    x, y, z, w = q / math.sqrt(n2)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


class Fdi:
    """Thruster FDI of Fonod et al., fed one NAV sample and its matched command per call.

    Parameters
    ----------
    scenario : Scenario
        Uses ``fdi`` (design, eigenvalues, threshold_m, window_samples, confirmation_samples,
        combination, single_residual, min_rate, isolation), ``time.control_period_s``, the chaser
        mass, the thrusters (thrust, directions, nominal delay) and the orbit.
    design : Design, optional
        Overrides ``design_from_scenario(scenario)`` (e.g. the plain design).
    threshold_m : float, optional
        Overrides ``scenario.fdi.threshold_m``.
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
        scenario: Scenario,
        design: Design | None = None,
        threshold_m: float | None = None,
        arming_s: float | None = None,
        max_gap_samples: int = 50,
        window_from_detection: bool = False,
        recompute_every: int = 1000,
    ) -> None:
        cfg = scenario.fdi
        self.scenario = scenario
        self.design = design if design is not None else cached_design(scenario)
        self.ts = float(scenario.time.control_period_s)
        self.threshold = float(cfg.threshold_m if threshold_m is None else threshold_m)
        if not (math.isfinite(self.threshold) and self.threshold > 0):
            raise ValueError(f"Fdi: threshold_m must be finite and > 0, got {self.threshold}")
        slowest = float(np.min(np.abs(np.real(self.design.report.achieved))))
        self.arming_s = 6.0 / slowest if arming_s is None else float(arming_s)
        self.max_gap_samples = int(max_gap_samples)
        self.window_from_detection = bool(window_from_detection)
        self.combination = cfg.combination
        self.single_residual = cfg.single_residual
        self.min_rate = float(cfg.min_rate)
        self.isolation_mode = cfg.isolation
        self.M_bar = np.ascontiguousarray(self.design.thruster_matrix)
        self.n_thr = self.M_bar.shape[1]
        self.generator = ResidualGenerator(*self.design.disc)
        self.window = SlidingWindow(cfg.window_samples, 3, self.n_thr, recompute_every)
        self.confirmation = ConfirmationWindow(cfg.confirmation_samples)
        Ac, Br, _, _ = self.design.cont
        self._init_left = np.eye(Ac.shape[0]) - 0.5 * self.ts * Ac  # z = (I - Ts/2 A) x - Ts/2 B w (Tustin state)
        self._init_B = 0.5 * self.ts * Br
        n_model = self.design.A_model.shape[0]
        self._n_pade = n_model - 6
        Ef, H = self.design.Ef, self.design.W @ self.design.C_model
        dc = H @ np.linalg.solve(-Ac, Ef)
        self.direction = DirectionIsolator(np.linalg.pinv(dc))
        self._u = np.zeros(3)
        self._y = np.zeros(3)
        self._thr_tmp = np.zeros(3)
        self._nan3 = np.full(3, np.nan)
        self._zeros8 = np.zeros(self.n_thr)
        self.reset()

    # ---------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget everything (as constructed)."""
        self.generator.reset()
        self.window.clear()
        self.confirmation.reset()
        self.initialised = False
        self.t_last = math.nan
        self.t_init = math.nan
        self.u_last = np.zeros(3)
        self.detected = False
        self.detection_time_s = math.nan
        self.isolated = 0
        self.isolation_time_s = math.nan
        self.sigma: tuple[int, int, int] = (0, 0, 0)
        self.candidate = 0
        self.correlations = np.zeros(self.n_thr)
        self.last_residual = np.zeros(3)

    def snapshot(self) -> tuple:
        """Hashable-free copy of the whole internal state, for comparisons in tests."""
        sums = self.window.raw_sums()
        return (
            self.generator.state,
            sums[0],
            sums[1],
            sums[2],
            self.window.count,
            self.confirmation.last,
            self.confirmation.run,
            self.initialised,
            self.t_last,
            self.u_last.copy(),
            self.detected,
            self.isolated,
            self.sigma,
            self.candidate,
        )

    # ---------------------------------------------------------------- step
    def _status(self, t: float, residual: Array, norm: float, code: Validity, armed: bool) -> FdiSample:
        """The status of this sample: its residual and validity, and the latched decision and isolation."""
        return FdiSample(
            t_s=t,
            residual=residual.copy(),
            residual_norm=norm,
            threshold=self.threshold,
            detected=self.detected,
            sigma=self.sigma,
            isolated_thruster=self.isolated,
            confirmed=self.isolated != 0,
            correlations=self.correlations.copy(),
            validity=int(code),
            candidate=self.candidate,
            armed=armed,
            detection_time_s=self.detection_time_s,
            isolation_time_s=self.isolation_time_s,
        )

    def _rejected(self, t: float, code: Validity) -> FdiSample:
        return self._status(t, self._nan3, math.nan, code, self._armed(t) if math.isfinite(t) else False)

    def _armed(self, t: float) -> bool:
        return self.initialised and t - self.t_init >= self.arming_s - 1e-9

    def _initialise(self, t: float, u: Array, y: Array) -> None:
        n = self._init_left.shape[0]
        x0 = np.zeros(n)
        x0[0:3] = y
        if self._n_pade:
            x0[6:9] = 0.5 * self.design.report.tau0_s * u
        w = np.concatenate([u, y])
        self.generator.reset(self._init_left @ x0 - self._init_B @ w)
        self.window.clear()
        self.initialised = True
        self.t_init = t

    def step(self, nav: NavSample, command: CommandSample | None) -> FdiSample:
        """Process one NAV sample and the command matched to its measurement time (see module doc)."""
        try:
            t = float(nav.measurement_t_s)
        except (TypeError, ValueError):
            return self._rejected(math.nan, Validity.REJECTED_NONFINITE)
        if not nav.valid:
            return self._rejected(t, Validity.REJECTED_NAV_INVALID)
        try:
            y_m = np.asarray(nav.lidar_position_m, dtype=float)
            q_c = np.asarray(nav.q_chaser, dtype=float)
            q_t = np.asarray(nav.q_target, dtype=float)
            shapes_ok = y_m.shape == (3,) and q_c.shape == (4,) and q_t.shape == (4,)
        except (TypeError, ValueError):
            shapes_ok = False
        if not shapes_ok or not (math.isfinite(t) and math.isfinite(float(nav.t_s))):
            return self._rejected(t, Validity.REJECTED_NONFINITE)
        if not (_finite(y_m) and _finite(q_c) and _finite(q_t)):
            return self._rejected(t, Validity.REJECTED_NONFINITE)
        if self.initialised:
            dt = t - self.t_last
            if abs(dt) <= 1e-6 * self.ts:
                return self._rejected(t, Validity.REJECTED_DUPLICATE)
            if dt < 0:
                return self._rejected(t, Validity.REJECTED_OUT_OF_ORDER)
        if command is None:
            return self._rejected(t, Validity.NO_COMMAND)
        try:
            u_thr = np.asarray(command.open_rates, dtype=float)
            t_cmd = float(command.t_s)
        except (TypeError, ValueError):
            return self._rejected(t, Validity.REJECTED_NONFINITE)
        if u_thr.shape != (self.n_thr,) or not _finite(u_thr) or not math.isfinite(t_cmd):
            return self._rejected(t, Validity.REJECTED_NONFINITE)
        if abs(t_cmd - t) > 0.25 * self.ts:
            return self._rejected(t, Validity.NO_COMMAND)
        Rc, Rt = _dcm(q_c), _dcm(q_t)
        if Rc is None or Rt is None:
            return self._rejected(t, Validity.REJECTED_NONFINITE)
        R = Rt.T @ Rc  # R(Q_tgt, Q_chs): body -> LVLH
        u = self._u
        np.dot(self.M_bar, u_thr, out=self._thr_tmp)
        np.dot(R, self._thr_tmp, out=u)
        y = self._y
        np.negative(y_m, out=y)  # y = -y_m (eq. 31)

        code = Validity.VALID
        if not self.initialised:
            self._initialise(t, u, y)
        else:
            missing = round((t - self.t_last) / self.ts) - 1 if t - self.t_last > 1.5 * self.ts else 0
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
        self.t_last = t
        self.u_last[:] = u
        self.last_residual[:] = r
        armed = self._armed(t)
        if armed and not self.detected and norm >= self.threshold:  # decision (32)
            self.detected = True
            self.detection_time_s = t
            if self.window_from_detection:
                self.window.clear()
                self.window.push(r, u_thr)
        if self.detected:
            self._isolate(t, R, u_thr)
        return self._status(t, r, norm, code, armed)

    def _isolate(self, t: float, R: Array, u_thr: Array) -> None:
        rates = self.window.mean_rates()
        if self.isolation_mode == "direction":
            idx, scores = self.direction.isolate(self.window.mean_residual(), R, self.M_bar, rates, self.min_rate)
            self.sigma = (idx, idx, idx)
            self.correlations = scores
            cand = idx
        else:
            corr = self.window.correlations()
            elig = eligible_thrusters(rates, self.min_rate)
            sig = per_residual_sigma(corr, elig)
            self.sigma = (int(sig[0]), int(sig[1]), int(sig[2]))
            if self.combination == "smallest":
                cand = combine_smallest(corr, elig)
                self.correlations = combined_correlations(corr)
            elif self.combination == "single":
                cand = combine_single(sig, self.single_residual)
                self.correlations = corr[self.single_residual - 1].copy()
            else:
                cand = combine_vote(sig, corr)
                self.correlations = combined_correlations(corr)
        self.candidate = cand
        if self.confirmation.update(cand) and self.isolated == 0:  # eq. (34)
            self.isolated = cand
            self.isolation_time_s = t
