"""A simple plant for the GNC closed-loop tests (not the project's dynamics node).

Discrete CW translation (exact ZOH) and rigid-body attitude relative to LVLH (the LVLH
rate n ≈ 8.5e-4 rad/s and the gyroscopic terms are neglected), driven by the wrench of the
command issued one period earlier: either the commanded open rates (``use_on_times=False``)
or the modulated on-times divided by Ts.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from msr_common import rotations
from msr_common.cw import cw_discrete
from msr_common.samples import CommandSample, Truth
from msr_common.scenario import Scenario
from msr_common.thruster_layout import wrench_matrix


@dataclass
class SimplePlant:
    scenario: Scenario
    use_on_times: bool = True
    disturbance_lvlh_mps2: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        s = self.scenario
        self.ts = s.time.control_period_s
        self.n = s.mean_motion_radps
        self.phi, self.gamma = cw_discrete(self.n, self.ts)
        self.a = wrench_matrix(s.thrusters.thrust_n, s.thrusters.positions_body_m, s.thrusters.directions_body)
        self.mass = s.chaser.mass_kg
        self.inertia = np.array(s.chaser.inertia_kgm2)
        ini = s.chaser.initial
        self.x = np.array(ini.position_lvlh_m + ini.velocity_lvlh_mps, dtype=float)
        self.q = rotations.from_rotation_vector(np.deg2rad(np.array(ini.attitude_error_deg)))
        self.w = np.array(ini.rate_body_radps, dtype=float)
        self.t = 0.0
        self.k = 0
        self.pending: CommandSample | None = None
        self.fuel_s = 0.0

    def truth(self) -> Truth:
        q_il = rotations.from_rotation_vector(np.array([0.0, -self.n * self.t, 0.0]))
        w_l_b = rotations.dcm(self.q).T @ np.array([0.0, -self.n, 0.0])
        return Truth(
            t_s=self.t,
            position_lvlh_m=self.x[:3].copy(),
            velocity_lvlh_mps=self.x[3:].copy(),
            q_lvlh_body=self.q.copy(),
            rate_body_radps=self.w + w_l_b,
            q_inertial_lvlh=q_il,
            target_position_inertial_m=np.zeros(3),
            target_velocity_inertial_mps=np.zeros(3),
        )

    def advance(self, cmd: CommandSample) -> None:
        """Apply the previous command's wrench over one period, then queue ``cmd``."""
        wrench = np.zeros(6)
        if self.pending is not None:
            rates = self.pending.on_times_s / self.ts if self.use_on_times else self.pending.open_rates
            wrench = self.a @ rates
            self.fuel_s += float(np.sum(rates)) * self.ts
        acc = rotations.dcm(self.q) @ wrench[:3] / self.mass + self.disturbance_lvlh_mps2
        self.x = self.phi @ self.x + self.gamma @ acc
        alpha = wrench[3:] / self.inertia
        self.q = rotations.multiply(self.q, rotations.from_rotation_vector(self.w * self.ts + 0.5 * alpha * self.ts**2))
        self.q /= np.linalg.norm(self.q)
        self.w = self.w + alpha * self.ts
        self.pending = cmd
        self.k += 1
        self.t = self.k * self.ts
