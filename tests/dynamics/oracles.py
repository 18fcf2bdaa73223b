"""Test oracles of the dynamics: readable (slow) equations of motion and the instantaneous pulse profile.

:class:`ReferenceModel` is built only from :mod:`msr_dynamics_node.environment` and
:mod:`msr_common.rotations`, on the absolute state ``y`` (19,) = (r_t, v_t, r_c, v_c,
q_inertial_body, ω_body), inertial frame, m, m/s, scalar-last quaternion, rad/s. The tests
integrate it with ``scipy.integrate.solve_ivp`` and compare with the fixed-step World.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from msr_common import rotations
from msr_common.scenario import Scenario
from msr_dynamics_node.environment import BallisticCoefficients, MarsEnvironment, gravity_gradient_torque
from msr_dynamics_node.pulses import PulseTrain
from msr_dynamics_node.world import World

Array = NDArray[np.float64]


class ReferenceModel:
    """Equations of motion of target and chaser with every term written out.

    Parameters
    ----------
    scenario : Scenario
        Mars, bodies and perturbation switches.
    gravity_gradient : bool
        Whether the gravity-gradient torque acts on the chaser.
    """

    def __init__(self, scenario: Scenario, gravity_gradient: bool = True) -> None:
        self.env = MarsEnvironment.of(scenario.mars, scenario.perturbations)
        self.target = BallisticCoefficients.of(scenario.target)
        self.chaser = BallisticCoefficients.of(scenario.chaser)
        self.mass_kg = scenario.chaser.mass_kg
        self.inertia = np.array(scenario.chaser.inertia_kgm2, dtype=float)
        self.gravity_gradient = gravity_gradient

    def derivative(self, y: Array, force_body_n: Array, torque_body_nm: Array) -> Array:
        """``dy/dt`` (19,) for the absolute state ``y`` (19,) and thruster force (N) and torque (N m), body frame."""
        r_t, v_t, r_c, v_c = y[0:3], y[3:6], y[6:9], y[9:12]
        q, w = y[12:16], y[16:19]
        R_I_B = rotations.dcm(q)
        a_t = self.env.acceleration(r_t, v_t, self.target)
        a_c = self.env.acceleration(r_c, v_c, self.chaser) + R_I_B @ np.asarray(force_body_n) / self.mass_kg
        torque = np.array(torque_body_nm, dtype=float)
        if self.gravity_gradient:
            torque = torque + gravity_gradient_torque(R_I_B.T @ r_c, self.env.gm_m3ps2, self.inertia)
        inertia = self.inertia
        w_dot = (torque - np.cross(w, inertia * w)) / inertia
        q_dot = 0.5 * rotations.multiply(q, np.array([w[0], w[1], w[2], 0.0]))
        return np.concatenate((v_t, a_t, v_c, a_c, q_dot, w_dot))

    @staticmethod
    def from_world_state(s: Array) -> Array:
        """Absolute state (19,) from the World's stacked state (19,) (chaser as offset from target)."""
        s = np.asarray(s, dtype=float)
        return np.concatenate((s[0:6], s[0:3] + s[6:9], s[3:6] + s[9:12], s[12:19]))


def absolute_state(world: World) -> Array:
    """The world's absolute state (19,) at ``t_k``, as :meth:`ReferenceModel.from_world_state` orders it."""
    i = world.inertial_state()
    return np.concatenate(
        (
            i.target_position_m,
            i.target_velocity_mps,
            i.chaser_position_m,
            i.chaser_velocity_mps,
            i.q_inertial_body,
            i.rate_body_radps,
        )
    )


def open_fraction(train: PulseTrain, t_s: Array | float) -> Array:
    """Instantaneous open fraction (..., 8) of ``train`` at times ``t_s`` (...), summed over its commands."""
    x = np.asarray(t_s, dtype=float)[..., None, None] - train.start_s
    rise_safe = np.where(train.rise_s > 0, train.rise_s, 1.0)
    with np.errstate(invalid="ignore"):
        ramp = (np.clip(x, 0.0, train.rise_s) - np.clip(x - train.on_s, 0.0, train.rise_s)) / rise_safe
    step = ((x >= 0.0) & (x < train.on_s)).astype(float)
    return np.where(train.rise_s > 0, ramp, step).sum(axis=-2)
