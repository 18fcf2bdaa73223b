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

One step is one call of the compiled :func:`gnc_step`, which runs the stages' own compiled
cores in turn on their state arrays; :meth:`Gnc.step` draws the modulator's random numbers,
checks the sample's times and builds the CommandSample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from msr_common import rotations
from msr_common.jit import njit
from msr_common.samples import CommandSample, NavSample
from msr_common.scenario import Scenario

from . import allocation, modulator
from .allocation import ThrusterAllocator, allocate_wrench
from .control import Controller, wrench
from .estimation import (
    EMPTY_PERIOD,
    AttitudeEstimator,
    TranslationEstimator,
    attitude_propagate,
    attitude_update,
    has_room,
    store_input,
    translation_propagate,
    translation_update,
)
from .guidance import ApproachGuidance, attitude_reference, reference
from .modulator import PulseModulator, modulate

Array = NDArray[np.float64]
Ints = NDArray[np.int64]

TRANSLATION_ESTIMATOR_BANDWIDTH_FACTOR = 8.0
"""Default translation estimator bandwidth, in units of the translation control bandwidth."""
ATTITUDE_ESTIMATOR_BANDWIDTH_FACTOR = 5.0
"""Default attitude estimator bandwidth, in units of the attitude control bandwidth."""

_STEP_OK = 0
_NO_ROOM = 1
_ALLOCATION_FAILED = 2
_MODULATION_FAILED = 3
_INPUT_NOT_FINITE = 4
"""Outcomes of :func:`gnc_step` (for a failed stage, its own status says why). On ``_NO_ROOM`` nothing
was done: an input history must grow before the step (:meth:`_InputHistory.reserve`)."""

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
    normals_force: Array,
    normals_torque: Array,
    support: Array,
    applied_scale: Array,
    # allocator (its scale is the controller's)
    matrix: Array,
    facet_normals: Array,
    facet_offsets: Array,
    exact: bool,
    u0: Array,
    u_map: Array,
    cand0: Array,
    cand_map: Array,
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
    the kernels called here take them (:class:`Gnc` gathers them once). Returns the delay τ s, an outcome
    (``_STEP_OK``, ...) and the failing stage's own status.
    """
    j = k + input_delay_steps
    oldest = k_meas if update else EMPTY_PERIOD  # the update forgets the inputs before the measurement
    if not (has_room(translation_periods, j, oldest) and has_room(attitude_periods, j, oldest)):
        return np.nan, _NO_ROOM, 0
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
        full_rank, scale, normals_force, normals_torque, support, applied_scale,
    )  # fmt: skip
    n = carry.shape[0]
    out[2 * n : 2 * n + 3] = force
    out[2 * n + 3 :] = torque
    estimate[0:3], estimate[3:6], estimate[6:10], estimate[10:13] = p, v, q, w
    estimate[13:16], estimate[16:19] = p_ref, v_ref
    u, status = allocate_wrench(
        np.concatenate((force, torque)),
        scale, facet_normals, facet_offsets, exact, u0, u_map, cand0, cand_map, an, h, rho_lambda,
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
    delivered = matrix @ (on / ts)
    if not (
        store_input(translation_values, translation_periods, j, rotations.dcm(q) @ delivered[:3] / mass_kg)
        and store_input(attitude_values, attitude_periods, j, delivered[3:] / inertia)
    ):
        return delay, _INPUT_NOT_FINITE, 0
    return delay, _STEP_OK, 0


class Gnc:
    """One run's GNC: ``step(nav) -> CommandSample`` (deterministic for a given seed).

    Parameters
    ----------
    guidance, controller, modulator : the chain's stages (the controller holds the allocator).
    translation, attitude : the estimators, run at the modulator's period.
    input_delay_steps : d, the nominal modulator delay in control periods (see the module notes).
    """

    def __init__(
        self,
        guidance: ApproachGuidance,
        controller: Controller,
        modulator: PulseModulator,
        translation: TranslationEstimator,
        attitude: AttitudeEstimator,
        input_delay_steps: int,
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
        self._last_k: int | None = None
        self._n = modulator.n_thrusters
        self._estimate = np.zeros(_ESTIMATE_SIZE)
        self._estimate_t: float | None = None
        self._estimate_record: GncEstimate | None = None
        self._index_tol = 1e-6 * self.ts + 1e-9
        g, c, d = guidance, controller, modulator.delay
        # The arguments of gnc_step that follow each estimator's state period and input history, fixed
        # for the run: the state arrays among them are only ever written in place.
        self._translation_settings = (translation.phi, translation.gamma, translation.gain, translation.state)
        self._rest_settings = (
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
            int(input_delay_steps),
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
        )

    @property
    def estimate(self) -> GncEstimate | None:
        """The estimate behind the last command (None until the first valid NAV sample)."""
        if self._estimate_t is None:
            return None
        if self._estimate_record is None:
            e = self._estimate.copy()
            self._estimate_record = GncEstimate(self._estimate_t, e[0:3], e[3:6], e[6:10], e[10:13], e[13:16], e[16:19])
        return self._estimate_record

    def _index(self, t_s: float, what: str) -> int:
        k = round(t_s / self.ts)
        if abs(k * self.ts - t_s) > self._index_tol:
            raise ValueError(f"{what}={t_s} s is not a whole number of control periods ({self.ts} s)")
        return k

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
        k = self._index(nav.t_s, "nav.t_s")
        if self._last_k is not None and k <= self._last_k:
            raise ValueError(f"nav.t_s={nav.t_s} s does not follow the previous step at period {self._last_k}")
        self._last_k = k
        if not nav.valid:
            return self.coast(nav.t_s)
        km = self._index(nav.measurement_t_s, "nav.measurement_t_s")
        if km > k:
            raise ValueError(f"nav.measurement_t_s={nav.measurement_t_s} is after nav.t_s={nav.t_s}")
        tr, at = self.translation, self.attitude
        lidar = np.asarray(nav.lidar_position_m, dtype=float)
        q_target, q_chaser = np.asarray(nav.q_target, dtype=float), np.asarray(nav.q_chaser, dtype=float)
        update = tr.state_period is not None
        if update:
            if at.state_period is None or km < tr.state_period or km < at.state_period:
                tr.check_update(km)  # raises
                at.check_update(km)
        else:
            _, v0, _ = self.guidance.reference(nav.measurement_t_s)
            tr.initialize(km, -lidar, v0)
            at.initialize(km, rotations.relative(q_target, q_chaser), np.zeros(3))
        xi, rise = self.modulator.delay.draw(), self.modulator.draw_rise_noise()
        n = self._n
        out = np.empty(2 * n + 6)
        t_s = float(nav.t_s)
        while True:
            ti, ai = tr.inputs, at.inputs
            delay, outcome, status = gnc_step(
                lidar, q_target, q_chaser, km, k, t_s, update, xi, rise, out, self._estimate,
                tr.state_period, ti.values, ti.periods, *self._translation_settings,
                at.state_period, ai.values, ai.periods, *self._rest_settings,
            )  # fmt: skip
            if outcome != _NO_ROOM:
                break
            j, oldest = k + self.input_delay_steps, km if update else EMPTY_PERIOD
            ti.reserve(j, oldest)
            ai.reserve(j, oldest)
        tr.state_period = at.state_period = km
        self._estimate_t, self._estimate_record = t_s, None
        if outcome != _STEP_OK:
            self._raise(outcome, status, out)
        return CommandSample(
            t_s=t_s,
            open_rates=out[:n],
            on_times_s=out[n : 2 * n],
            delay_s=delay,
            rise_times_s=rise,
            force_body_n=out[2 * n : 2 * n + 3],
            torque_body_nm=out[2 * n + 3 :],
        )

    def _raise(self, outcome: int, status: int, out: Array) -> None:
        n = self._n
        if outcome == _ALLOCATION_FAILED:
            allocation.raise_for_status(status, out[2 * n :])
        if outcome == _MODULATION_FAILED:
            modulator.raise_for_status(status, out[:n])
        raise ValueError(f"the impulse delivered over period {self._last_k} is not finite")
