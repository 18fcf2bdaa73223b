"""The GNC chain of one run: estimation → guidance → control → allocation → modulation.

:class:`Gnc` turns the NAV sample published at ``t_k`` into the CommandSample for the
period ``[t_k, t_k + Ts)``. The estimators are corrected with the measurement of
``t_k - L Ts`` and propagated over the latency with the impulses the modulator delivered;
the impulse commanded at ``t_j`` is taken to act over period ``j + d``, with
``d = round(τ0 / Ts)`` the nominal modulator delay in periods (1 for the reference set).

Start-up: the first valid sample initialises the position from the LIDAR and the velocity
from the guidance reference at the measurement time (the chaser is handed over on the
profile; two LIDAR samples 0.1 s apart would give a velocity with ±3 cm/s noise), the
attitude from the quaternions and the relative rate at zero. Invalid samples (NAV not yet
available) give a coasting command: zero rates and on-times, stamped ``t_k``; the delay and
rise-time streams still advance so the random draws do not depend on NAV validity.

One step is one call of the compiled :func:`gnc_period`: the checks of the sample's times, the coast
on an invalid sample, the estimators' initialisation on the first valid one, then :func:`gnc_step`,
which runs the stages' own compiled cores in turn on their state arrays. :meth:`Gnc.step` draws the
modulator's random numbers, grows an input history when the kernel asks for room, raises what a refused
sample stands for and builds the CommandSample; the in-process fast path's compiled flight loop calls
the same kernel on the same arrays (:attr:`Gnc.kernel_settings`, :attr:`Gnc.clock`).

Recovery (:meth:`Gnc.apply_fdir`, before the step of the NAV sample published at ``t_k``, with the decision
stamped ``t_{k-1}``): thruster management allocates over the decision's branch and available channels, and
once the mode is CAM the guidance is the retreat of ``recovery.cam`` from the position estimate to the hold
point on the approach line, at the retreat speed, then hold. Both swap entries of :attr:`Gnc.kernel_settings`;
the kernels are the same.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from msr_common import rotations
from msr_common.jit import njit
from msr_common.samples import BRANCH_A, BRANCH_B, MODE_CAM, MODE_NOMINAL, CommandSample, FdirDecision, NavSample
from msr_common.scenario import Recovery, Scenario, Thrusters

from . import allocation, modulator
from .allocation import ThrusterAllocator, allocate_wrench
from .control import Controller, wrench
from .estimation import (
    EMPTY_PERIOD,
    AttitudeEstimator,
    TranslationEstimator,
    attitude_initialize,
    attitude_propagate,
    attitude_update,
    has_room,
    store_input,
    translation_initialize,
    translation_propagate,
    translation_update,
)
from .guidance import ApproachGuidance, attitude_reference, reference
from .modulator import PulseModulator, modulate
from .small_linalg import matvec

Array = NDArray[np.float64]
Ints = NDArray[np.int64]

TRANSLATION_ESTIMATOR_BANDWIDTH_FACTOR = 8.0
"""Default translation estimator bandwidth, in units of the translation control bandwidth."""
ATTITUDE_ESTIMATOR_BANDWIDTH_FACTOR = 5.0
"""Default attitude estimator bandwidth, in units of the attitude control bandwidth."""

STEP_OK = 0
NO_ROOM = 1
_ALLOCATION_FAILED = 2
_MODULATION_FAILED = 3
_INPUT_NOT_FINITE = 4
COASTED = 5
_NAV_OFF_GRID = 6
_NAV_NOT_FOLLOWING = 7
_MEASUREMENT_OFF_GRID = 8
_MEASUREMENT_AFTER_NAV = 9
_MEASUREMENT_TOO_OLD = 10
"""Outcomes of :func:`gnc_period` (:data:`STEP_OK` to ``_INPUT_NOT_FINITE`` also of :func:`gnc_step`; for
a failed stage, its own status says why). :data:`STEP_OK` and :data:`COASTED` give a command; on
:data:`NO_ROOM` nothing was done: an input history must grow before the step (:meth:`Gnc.make_room`)."""
_STEPPED = (STEP_OK, _ALLOCATION_FAILED, _MODULATION_FAILED, _INPUT_NOT_FINITE)
"""The outcomes after which the estimate is that of the sample."""

CLOCK_SIZE = 6
_LAST_K, _TRANSLATION_PERIOD, _ATTITUDE_PERIOD, _MEASURED, _ROOM_PERIOD, _ROOM_OLDEST = range(CLOCK_SIZE)
"""Entries of the clock (:data:`CLOCK_SIZE`,) int64 of :func:`gnc_period`, :data:`EMPTY_PERIOD` for none: the
period of the last sample stepped, the estimators' state periods, the measurement period of the sample,
and on :data:`NO_ROOM` the period to record and the oldest period still needed (:func:`has_room`)."""

_ESTIMATE_SIZE = 19
"""Length of the estimate buffer: position, velocity, q_lvlh_body, rate, reference position and velocity."""


@dataclass(frozen=True)
class GncEstimate:
    """What the GNC believed at ``t_s`` when it computed its command (diagnostics)."""

    t_s: float
    position_lvlh_m: Array
    velocity_lvlh_mps: Array
    q_lvlh_body: Array
    rate_rel_body_radps: Array
    """(3,) body rate relative to LVLH, body frame."""
    position_ref_lvlh_m: Array
    velocity_ref_lvlh_mps: Array


@njit
def gnc_step(
    lidar_position_m: Array,
    q_target: Array,
    q_chaser: Array,
    k_meas: int,
    k: int,
    t_s: float,
    update: bool,
    xi: float,
    rise_noise: Array,
    out: Array,
    estimate: Array,
    # translation estimator: its state period, input history, model and state
    translation_period: int,
    translation_values: Array,
    translation_periods: Ints,
    phi: Array,
    gamma: Array,
    translation_gain: Array,
    translation_state: Array,
    # attitude estimator
    attitude_period: int,
    attitude_values: Array,
    attitude_periods: Ints,
    ts: float,
    gain_angle: float,
    gain_rate: float,
    attitude_state: Array,
    rate_state: Array,
    # guidance
    start_position: Array,
    axis: Array,
    start_time_s: float,
    capture_time_s: float,
    distance_m: float,
    v_far: float,
    k_slope: float,
    # controller
    kp_t: float,
    kd_t: float,
    kp_a: float,
    kd_a: float,
    mass_kg: float,
    inertia: Array,
    cw: Array,
    w_lvlh: Array,
    full_rank: bool,
    scale: Array,
    normals_force_t: Array,
    normals_torque_t: Array,
    support: Array,
    applied_scale: Array,
    # allocator (its scale is the controller's)
    matrix: Array,
    facet_normals_t: Array,
    facet_offsets: Array,
    exact: bool,
    u0: Array,
    u_map_t: Array,
    cand0: Array,
    cand_map_t: Array,
    an: Array,
    h: Array,
    rho_lambda: float,
    # modulator (its period is the estimators')
    carry: Array,
    min_on_time_s: float,
    rise_time_s: float,
    delay_state: Array,
    delay_phi: float,
    delay_sq: float,
    delay_nominal_s: float,
    delay_bound_s: float,
    # commanded impulse to the period it acts over
    input_delay_steps: int,
) -> tuple[float, int, int]:
    """One GNC period from the NAV sample published at period ``k`` (measured at ``k_meas``).

    NAV: ``lidar_position_m`` y_m (3,) m, ``q_target`` Q_tgt and ``q_chaser`` Q_chs (4,); ``update`` False
    when the estimators were just initialised at ``k_meas`` (nothing to correct). ``xi`` and ``rise_noise``
    (k_thr,) are the modulator's draws for this period; ``rise_noise`` becomes the rise times s in place
    (:func:`msr_gnc_node.modulator.modulate`).

    Writes the command into ``out`` (2 k_thr + 6,): open rates, on-times s, force N and torque N m (body),
    and into ``estimate`` (19,) the estimate behind it (:class:`GncEstimate`, in field order); updates the
    stages' states in place. The other arguments are the stages' settings and state arrays, in the order
    the kernels called here take them (:class:`Gnc` gathers them once). The input histories must have room
    for period ``k + input_delay_steps`` (:func:`gnc_period` checks it). Returns the delay τ s, an outcome
    (:data:`STEP_OK`, ...) and the failing stage's own status.
    """
    j = k + input_delay_steps
    if update:
        translation_update(
            phi,
            gamma,
            translation_gain,
            translation_state,
            translation_period,
            k_meas,
            -lidar_position_m,
            translation_values,
            translation_periods,
        )
        attitude_update(
            ts,
            gain_angle,
            gain_rate,
            attitude_state,
            rate_state,
            attitude_period,
            k_meas,
            rotations.relative(q_target, q_chaser),
            attitude_values,
            attitude_periods,
        )
    x = translation_propagate(phi, gamma, translation_state, k_meas, k, translation_values, translation_periods)
    p, v = x[:3], x[3:]
    q, w = attitude_propagate(ts, attitude_state, rate_state, k_meas, k, attitude_values, attitude_periods)
    p_ref, v_ref, a_ref = reference(t_s, start_position, axis, start_time_s, capture_time_s, distance_m, v_far, k_slope)
    q_ref, w_ref = attitude_reference(t_s)
    force, torque = wrench(
        p, v, q, w, p_ref, v_ref, a_ref, q_ref, w_ref,
        kp_t, kd_t, kp_a, kd_a, mass_kg, inertia, cw, w_lvlh,
        full_rank, scale, normals_force_t, normals_torque_t, support, applied_scale,
    )  # fmt: skip
    n = carry.shape[0]
    out[2 * n : 2 * n + 3] = force
    out[2 * n + 3 :] = torque
    estimate[0:3], estimate[3:6], estimate[6:10], estimate[10:13] = p, v, q, w
    estimate[13:16], estimate[16:19] = p_ref, v_ref
    u, status = allocate_wrench(
        np.concatenate((force, torque)),
        scale, facet_normals_t, facet_offsets, exact, u0, u_map_t, cand0, cand_map_t, an, h, rho_lambda,
    )  # fmt: skip
    if status != allocation.ALLOCATED:
        return np.nan, _ALLOCATION_FAILED, status
    out[:n] = u
    clipped, on, delay, status = modulate(
        u, rise_noise, xi, carry, ts, min_on_time_s, rise_time_s,
        delay_state, delay_phi, delay_sq, delay_nominal_s, delay_bound_s,
    )  # fmt: skip
    if status != modulator.MODULATED:
        return np.nan, _MODULATION_FAILED, status
    out[:n] = clipped
    out[n : 2 * n] = on
    delivered = matvec(matrix, on / ts)
    if not (
        store_input(translation_values, translation_periods, j, matvec(rotations.dcm(q), delivered[:3]) / mass_kg)
        and store_input(attitude_values, attitude_periods, j, delivered[3:] / inertia)
    ):
        return delay, _INPUT_NOT_FINITE, 0
    return delay, STEP_OK, 0


@njit
def gnc_period(
    t_s: float,
    measurement_t_s: float,
    valid: bool,
    lidar_position_m: Array,
    q_target: Array,
    q_chaser: Array,
    xi: float,
    rise_noise: Array,
    out: Array,
    estimate: Array,
    clock: Ints,
    translation_values: Array,
    translation_periods: Ints,
    attitude_values: Array,
    attitude_periods: Ints,
    index_tol: float,
    # translation estimator
    phi: Array,
    gamma: Array,
    translation_gain: Array,
    translation_state: Array,
    # attitude estimator (its period is the GNC's)
    ts: float,
    gain_angle: float,
    gain_rate: float,
    attitude_state: Array,
    rate_state: Array,
    # guidance
    start_position: Array,
    axis: Array,
    start_time_s: float,
    capture_time_s: float,
    distance_m: float,
    v_far: float,
    k_slope: float,
    # controller
    kp_t: float,
    kd_t: float,
    kp_a: float,
    kd_a: float,
    mass_kg: float,
    inertia: Array,
    cw: Array,
    w_lvlh: Array,
    full_rank: bool,
    scale: Array,
    normals_force_t: Array,
    normals_torque_t: Array,
    support: Array,
    applied_scale: Array,
    # allocator
    matrix: Array,
    facet_normals_t: Array,
    facet_offsets: Array,
    exact: bool,
    u0: Array,
    u_map_t: Array,
    cand0: Array,
    cand_map_t: Array,
    an: Array,
    h: Array,
    rho_lambda: float,
    # modulator
    carry: Array,
    min_on_time_s: float,
    rise_time_s: float,
    delay_state: Array,
    delay_phi: float,
    delay_sq: float,
    delay_nominal_s: float,
    delay_bound_s: float,
    input_delay_steps: int,
) -> tuple[float, int, int]:
    """One GNC period from the NAV sample published at ``t_s`` (s), as received: the whole of :meth:`Gnc.step`.

    NAV: publication and measurement instants s, ``valid``, y_m (3,) m, Q_tgt and Q_chs (4,). The times
    must lie on the grid of ``ts`` (within ``index_tol`` s), increase from one sample to the next, and the
    measurement must not be after the publication nor older than the estimators' states. An invalid
    sample gives the coasting command (zero open rates through the modulator, whose state and streams
    advance); the first valid one initialises the estimators (position from the LIDAR, velocity from the
    guidance reference at the measurement instant, attitude from the quaternions, zero relative rate),
    then :func:`gnc_step` runs. ``clock`` (:data:`CLOCK_SIZE`,) holds the periods the step reads and writes
    (see there); the other arguments are those of :func:`gnc_step`. Returns the delay τ s, the outcome
    (:data:`STEP_OK`, :data:`COASTED`, :data:`NO_ROOM`, ...) and the failing stage's own status.
    """
    k = round(t_s / ts)
    if not abs(k * ts - t_s) <= index_tol:  # NaN is off the grid too
        return np.nan, _NAV_OFF_GRID, 0
    if clock[_LAST_K] != EMPTY_PERIOD and k <= clock[_LAST_K]:
        return np.nan, _NAV_NOT_FOLLOWING, 0
    n = carry.shape[0]
    if not valid:
        clock[_LAST_K] = k
        clipped, on, delay, _ = modulate(  # zero open rates are always modulated
            np.zeros(n), rise_noise, xi, carry, ts, min_on_time_s, rise_time_s,
            delay_state, delay_phi, delay_sq, delay_nominal_s, delay_bound_s,
        )  # fmt: skip
        out[:n] = clipped
        out[n : 2 * n] = on
        out[2 * n :] = 0.0
        return delay, COASTED, 0
    k_meas = round(measurement_t_s / ts)
    clock[_MEASURED] = k_meas
    if not abs(k_meas * ts - measurement_t_s) <= index_tol:
        clock[_LAST_K] = k
        return np.nan, _MEASUREMENT_OFF_GRID, 0
    if k_meas > k:
        clock[_LAST_K] = k
        return np.nan, _MEASUREMENT_AFTER_NAV, 0
    translation_period, attitude_period = clock[_TRANSLATION_PERIOD], clock[_ATTITUDE_PERIOD]
    update = translation_period != EMPTY_PERIOD
    if update and (attitude_period == EMPTY_PERIOD or k_meas < translation_period or k_meas < attitude_period):
        clock[_LAST_K] = k
        return np.nan, _MEASUREMENT_TOO_OLD, 0
    j = k + input_delay_steps
    oldest = k_meas if update else EMPTY_PERIOD  # the update forgets the inputs before the measurement
    if not (has_room(translation_periods, j, oldest) and has_room(attitude_periods, j, oldest)):
        clock[_ROOM_PERIOD], clock[_ROOM_OLDEST] = j, oldest
        return np.nan, NO_ROOM, 0
    clock[_LAST_K] = k
    if not update:
        _, v0, _ = reference(
            measurement_t_s, start_position, axis, start_time_s, capture_time_s, distance_m, v_far, k_slope
        )
        translation_initialize(translation_state, -lidar_position_m, v0)
        attitude_initialize(attitude_state, rate_state, rotations.relative(q_target, q_chaser), np.zeros(3))
        translation_period = attitude_period = k_meas
    result = gnc_step(
        lidar_position_m, q_target, q_chaser, k_meas, k, t_s, update, xi, rise_noise, out, estimate,
        translation_period, translation_values, translation_periods, phi, gamma, translation_gain, translation_state,
        attitude_period, attitude_values, attitude_periods, ts, gain_angle, gain_rate, attitude_state, rate_state,
        start_position, axis, start_time_s, capture_time_s, distance_m, v_far, k_slope,
        kp_t, kd_t, kp_a, kd_a, mass_kg, inertia, cw, w_lvlh,
        full_rank, scale, normals_force_t, normals_torque_t, support, applied_scale,
        matrix, facet_normals_t, facet_offsets, exact, u0, u_map_t, cand0, cand_map_t, an, h, rho_lambda,
        carry, min_on_time_s, rise_time_s, delay_state, delay_phi, delay_sq, delay_nominal_s, delay_bound_s,
        input_delay_steps,
    )  # fmt: skip
    clock[_TRANSLATION_PERIOD] = clock[_ATTITUDE_PERIOD] = k_meas
    return result


class Gnc:
    """One run's GNC: ``step(nav) -> CommandSample`` (deterministic for a given seed).

    Parameters
    ----------
    guidance, controller, modulator : the chain's stages (the controller holds the allocator).
    translation, attitude : the estimators, run at the modulator's period.
    input_delay_steps : d, the nominal modulator delay in control periods (see the module notes).
    thrusters, recovery : the scenario's sections :meth:`apply_fdir` needs to switch branch or leave channels
        out (the layouts) and to fly a CAM; None for a GNC that never acts on a recovery's decision.
    """

    def __init__(
        self,
        guidance: ApproachGuidance,
        controller: Controller,
        modulator: PulseModulator,
        translation: TranslationEstimator,
        attitude: AttitudeEstimator,
        input_delay_steps: int,
        thrusters: Thrusters | None = None,
        recovery: Recovery | None = None,
    ) -> None:
        self.ts = modulator.ts
        if not translation.ts == attitude.ts == self.ts:
            raise ValueError(
                f"estimator periods {translation.ts} s and {attitude.ts} s differ from the modulator's {self.ts} s"
            )
        self.guidance = guidance
        self.controller = controller
        self.allocator = controller.allocator
        self.modulator = modulator
        self.translation = translation
        self.attitude = attitude
        self.input_delay_steps = input_delay_steps
        self.thrusters = thrusters
        self.recovery = recovery
        self._approach_axis = guidance.axis
        self._mode = MODE_NOMINAL
        self._branch = BRANCH_A
        self._available = tuple(bool(a) for a in self.allocator.available)
        self._n = modulator.n_thrusters
        self.estimate_buffer = np.zeros(_ESTIMATE_SIZE)
        """(19,) the estimate behind the last command, as :func:`gnc_period` writes it (in place)."""
        self._estimate_t: float | None = None
        self._estimate_record: GncEstimate | None = None
        self.clock = np.full(CLOCK_SIZE, EMPTY_PERIOD, dtype=np.int64)
        """(:data:`CLOCK_SIZE`,) the periods :func:`gnc_period` reads and writes (in place)."""
        self.kernel_settings = self._kernel_settings()
        """The arguments of :func:`gnc_period` after the input histories: the state arrays among them are only
        ever written in place; :meth:`apply_fdir` rebuilds the tuple when the allocation or guidance changes."""

    def _kernel_settings(self) -> tuple:
        """The arguments of :func:`gnc_period` after the input histories, from the stages as they are now."""
        g, c, d = self.guidance, self.controller, self.modulator.delay
        translation, attitude, modulator = self.translation, self.attitude, self.modulator
        return (
            1e-6 * self.ts + 1e-9,
            translation.phi,
            translation.gamma,
            translation.gain,
            translation.state,
            attitude.ts,
            attitude.gain_angle,
            attitude.gain_rate,
            attitude.attitude,
            attitude.rate,
            g.start_position,
            g.axis,
            g.start_time_s,
            g.capture_time_s,
            g.distance_m,
            g.v_far,
            g.k,
            *c.kernel_settings,
            self.allocator.matrix,
            *self.allocator.kernel_settings[1:],  # its first, the scale, is among the controller's
            modulator.carry,
            modulator.min_on_time_s,
            modulator.rise_time_s,
            d.state,
            d.phi,
            d.sq,
            d.nominal_s,
            d.bound_s,
            int(self.input_delay_steps),
        )

    @classmethod
    def from_scenario(cls, scenario: Scenario, seed: int | None = None) -> Gnc:
        """The GNC of ``scenario``; ``seed`` (default ``scenario.seed``) seeds the modulator's random streams.

        Estimator bandwidths: 8× and 5× the control bandwidths; relative attitude noise from both
        quaternions' uniform errors.
        """
        s = scenario
        ts = float(s.time.control_period_s)
        n = s.mean_motion_radps
        c = s.control
        bw_t = TRANSLATION_ESTIMATOR_BANDWIDTH_FACTOR * c.translation_bandwidth_radps
        bw_a = ATTITUDE_ESTIMATOR_BANDWIDTH_FACTOR * c.attitude_bandwidth_radps
        h_q = float(np.deg2rad(s.nav.quaternion_noise_deg))
        # relative attitude = conj(Q_tgt) ⊗ Q_chs: two independent uniform errors per axis
        angle_sigma = float(np.sqrt(2.0 * h_q**2 / 3.0))
        allocator = ThrusterAllocator.of(s.thrusters)
        return cls(
            ApproachGuidance.of(s.guidance, np.array(s.chaser.initial.position_lvlh_m)),
            Controller(c, s.chaser.mass_kg, s.chaser.inertia_kgm2, allocator, n),
            PulseModulator(s.thrusters, ts, s.seed if seed is None else seed),
            TranslationEstimator(n, ts, s.nav.lidar_noise_m, bw_t),
            AttitudeEstimator(ts, angle_sigma, bw_a),
            max(0, round(s.thrusters.delay.nominal_s / ts)),
            s.thrusters,
            s.recovery,
        )

    @property
    def mode(self) -> int:
        """The recovery's mode thruster management and guidance fly (:data:`msr_common.samples.MODE_NOMINAL`, ...)."""
        return self._mode

    @property
    def branch(self) -> int:
        """The thruster branch allocated to (:data:`msr_common.samples.BRANCH_A` or ``BRANCH_B``)."""
        return self._branch

    @property
    def channel_available(self) -> NDArray[np.bool_]:
        """(8,) the channels the allocator may fire (read-only)."""
        return self.allocator.available

    def apply_fdir(self, decision: FdirDecision) -> None:
        """Act on the recovery's decision stamped ``t_{k-1}`` before stepping the NAV sample published at
        ``t_k = decision.t_s + Ts``.

        A new branch or set of available channels: the allocator of that branch's layout over those channels
        (:meth:`ThrusterAllocator.of`), the controller's limit (:meth:`Controller.use_allocator`) and the matrix
        of the estimators' delivered input. The first decision in :data:`~msr_common.samples.MODE_CAM`: the
        guidance becomes the retreat of ``recovery.cam`` (:meth:`_cam_guidance`) from ``t_k``. A decision equal
        to the current state changes nothing.

        Raises
        ------
        ValueError : for a branch other than A or B, a channel mask not of 8 flags, or a change this GNC
            was built without the sections for (``thrusters``, ``recovery``).
        """
        branch = int(decision.branch)
        available = tuple(bool(a) for a in decision.channel_available)
        changed = False
        if branch != self._branch or available != self._available:
            if branch not in (BRANCH_A, BRANCH_B):
                raise ValueError(f"decision.branch={branch} must be {BRANCH_A} (A) or {BRANCH_B} (B)")
            if self.thrusters is None:
                raise ValueError("this GNC was built without the scenario's thrusters: it cannot change branch")
            self.allocator = ThrusterAllocator.of(self.thrusters, self.allocator.fuel_weight, branch, available)
            self.controller.use_allocator(self.allocator)
            self._branch, self._available = branch, available
            changed = True
        if decision.mode == MODE_CAM and self._mode != MODE_CAM:
            self.guidance = self._cam_guidance(float(decision.t_s) + self.ts)
            changed = True
        self._mode = max(self._mode, int(decision.mode))
        if changed:
            self.kernel_settings = self._kernel_settings()

    def _cam_guidance(self, t_s: float) -> ApproachGuidance:
        """The CAM retreat from ``t_s``: the straight line from the translation estimator's position (the
        reference's at ``t_s`` before the estimator starts) to the hold point ``cam.hold_range_m`` back along
        the approach axis from the target (the LVLH origin), at ``cam.retreat_speed_mps``, then hold."""
        if self.recovery is None:
            raise ValueError("this GNC was built without the scenario's recovery section: it cannot fly a CAM")
        cam = self.recovery.cam
        # the clock, not translation.initialized: the compiled flight loop updates the arrays only
        if self.clock[_TRANSLATION_PERIOD] != EMPTY_PERIOD:
            start = self.translation.state[:3].copy()
        else:
            start = self.guidance.reference(t_s)[0]
        hold = -cam.hold_range_m * self._approach_axis
        return ApproachGuidance(start, hold, cam.retreat_speed_mps, cam.retreat_speed_mps, start_time_s=t_s)

    @property
    def estimate(self) -> GncEstimate | None:
        """The estimate behind the last command (None until the first valid NAV sample)."""
        if self._estimate_t is None:
            return None
        if self._estimate_record is None:
            e = self.estimate_buffer.copy()
            self._estimate_record = GncEstimate(self._estimate_t, e[0:3], e[3:6], e[6:10], e[10:13], e[13:16], e[16:19])
        return self._estimate_record

    @property
    def histories(self) -> tuple[Array, Ints, Array, Ints]:
        """The input histories' arrays as :func:`gnc_period` takes them (:meth:`make_room` may replace them)."""
        ti, ai = self.translation.inputs, self.attitude.inputs
        return ti.values, ti.periods, ai.values, ai.periods

    def make_room(self) -> None:
        """Grow the input histories as the clock's room request says (after :data:`NO_ROOM`)."""
        j, oldest = int(self.clock[_ROOM_PERIOD]), int(self.clock[_ROOM_OLDEST])
        self.translation.inputs.reserve(j, oldest)
        self.attitude.inputs.reserve(j, oldest)

    def coast(self, t_s: float) -> CommandSample:
        """Zero command for the period starting at ``t_s`` (delay and rise-time streams advance)."""
        zero3 = np.zeros(3)
        return self.modulator.command(t_s, np.zeros(self.modulator.n_thrusters), zero3, zero3)

    def step(self, nav: NavSample) -> CommandSample:
        """CommandSample for ``[nav.t_s, nav.t_s + Ts)`` from the NAV sample published at ``nav.t_s``.

        Raises
        ------
        ValueError : if the sample's times are not on the control grid, do not increase, or
            the measurement is later than the publication.
        """
        xi, rise = self.modulator.delay.draw(), self.modulator.draw_rise_noise()
        lidar = np.asarray(nav.lidar_position_m, dtype=float)
        q_target, q_chaser = np.asarray(nav.q_target, dtype=float), np.asarray(nav.q_chaser, dtype=float)
        out = np.empty(2 * self._n + 6)
        t_s = float(nav.t_s)
        clock = self.load_clock()
        while True:
            delay, outcome, status = gnc_period(
                t_s, float(nav.measurement_t_s), bool(nav.valid), lidar, q_target, q_chaser, xi, rise, out,
                self.estimate_buffer, clock, *self.histories, *self.kernel_settings,
            )  # fmt: skip
            if outcome != NO_ROOM:
                break
            self.make_room()
        self.settle(outcome, status, nav, out)
        n = self._n
        return CommandSample(
            t_s=t_s,
            open_rates=out[:n],
            on_times_s=out[n : 2 * n],
            delay_s=delay,
            rise_times_s=rise,
            force_body_n=out[2 * n : 2 * n + 3],
            torque_body_nm=out[2 * n + 3 :],
        )

    def load_clock(self) -> Ints:
        """:attr:`clock` with the estimators' state periods (either may have been set directly), for
        :func:`gnc_period`."""
        self.clock[_TRANSLATION_PERIOD] = _period(self.translation.state_period)
        self.clock[_ATTITUDE_PERIOD] = _period(self.attitude.state_period)
        return self.clock

    def settle(self, outcome: int, status: int, nav: NavSample, out: Array) -> None:
        """After :func:`gnc_period` stepped ``nav`` into ``out``: the estimators' periods and the estimate's
        time from the clock, and the error a refused sample stands for raised."""
        tr, at = self.translation, self.attitude
        tr.state_period = _optional(self.clock[_TRANSLATION_PERIOD])
        at.state_period = _optional(self.clock[_ATTITUDE_PERIOD])
        if outcome in _STEPPED:
            self._estimate_t, self._estimate_record = float(nav.t_s), None
        if outcome not in (STEP_OK, COASTED):
            self._raise(outcome, status, nav, out)

    def _raise(self, outcome: int, status: int, nav: NavSample, out: Array) -> None:
        n, last_k = self._n, _optional(self.clock[_LAST_K])
        if outcome == _NAV_OFF_GRID:
            self._raise_off_grid(nav.t_s, "nav.t_s")
        if outcome == _NAV_NOT_FOLLOWING:
            raise ValueError(f"nav.t_s={nav.t_s} s does not follow the previous step at period {last_k}")
        if outcome == _MEASUREMENT_OFF_GRID:
            self._raise_off_grid(nav.measurement_t_s, "nav.measurement_t_s")
        if outcome == _MEASUREMENT_AFTER_NAV:
            raise ValueError(f"nav.measurement_t_s={nav.measurement_t_s} is after nav.t_s={nav.t_s}")
        if outcome == _MEASUREMENT_TOO_OLD:
            k_meas = int(self.clock[_MEASURED])
            self.translation.check_update(k_meas)  # raises
            self.attitude.check_update(k_meas)
        if outcome == _ALLOCATION_FAILED:
            allocation.raise_for_status(status, out[2 * n :])
        if outcome == _MODULATION_FAILED:
            modulator.raise_for_status(status, out[:n])
        raise ValueError(f"the impulse delivered over period {last_k} is not finite")

    def _raise_off_grid(self, t_s: float, what: str) -> None:
        round(t_s / self.ts)  # raises for inf and NaN, as a period index of them would
        raise ValueError(f"{what}={t_s} s is not a whole number of control periods ({self.ts} s)")


def _period(k: int | None) -> int:
    return EMPTY_PERIOD if k is None else k


def _optional(k: np.int64) -> int | None:
    return None if k == EMPTY_PERIOD else int(k)
