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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from msr_common import rotations
from msr_common.samples import CommandSample, NavSample
from msr_common.scenario import Scenario

from .allocation import ThrusterAllocator
from .control import Controller
from .estimation import AttitudeEstimator, TranslationEstimator
from .guidance import ApproachGuidance
from .modulator import PulseModulator

Array = NDArray[np.float64]

TRANSLATION_ESTIMATOR_BANDWIDTH_FACTOR = 8.0
"""Default translation estimator bandwidth, in units of the translation control bandwidth."""
ATTITUDE_ESTIMATOR_BANDWIDTH_FACTOR = 5.0
"""Default attitude estimator bandwidth, in units of the attitude control bandwidth."""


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
        self.estimate: GncEstimate | None = None
        """The estimate behind the last command (None until the first valid NAV sample)."""
        self._last_k: int | None = None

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

    def _index(self, t_s: float, what: str) -> int:
        k = round(t_s / self.ts)
        if abs(k * self.ts - t_s) > 1e-6 * self.ts + 1e-9:
            raise ValueError(f"{what}={t_s} s is not a whole number of control periods ({self.ts} s)")
        return k

    def coast(self, t_s: float) -> CommandSample:
        """Zero command for the period starting at ``t_s`` (delay and rise-time streams advance)."""
        zero3 = np.zeros(3)
        cmd = self.modulator.command(t_s, np.zeros(self.modulator.n_thrusters), zero3, zero3)
        return cmd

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
        z = -np.asarray(nav.lidar_position_m, dtype=float)
        q_meas = rotations.relative(np.asarray(nav.q_target, float), np.asarray(nav.q_chaser, float))
        if not self.translation.initialized:
            _, v0, _ = self.guidance.reference(nav.measurement_t_s)
            self.translation.initialize(km, z, v0)
            self.attitude.initialize(km, q_meas, np.zeros(3))
        else:
            self.translation.update(km, z)
            self.attitude.update(km, q_meas)
        p, v = self.translation.predict_to(k)
        q, w = self.attitude.predict_to(k)
        ref = self.guidance.reference(nav.t_s)
        att_ref = self.guidance.attitude_reference(nav.t_s)
        force, torque = self.controller.wrench(p, v, q, w, ref, att_ref)
        u = self.allocator.allocate(force, torque)
        cmd = self.modulator.command(nav.t_s, u, force, torque)
        delivered = self.allocator.wrench(cmd.on_times_s / self.ts)
        j = k + self.input_delay_steps
        self.translation.record_input(j, rotations.dcm(q) @ delivered[:3] / self.controller.mass_kg)
        self.attitude.record_input(j, delivered[3:] / self.controller.inertia)
        self.estimate = GncEstimate(nav.t_s, p, v, q, w, ref[0], ref[1])
        return cmd
