"""6-DOF control at the control period: translation and attitude PD laws, saturation-aware.

Translation (LVLH frame), second-order error dynamics of bandwidth ω_t and damping ζ_t:

    F_lvlh / m = a_ref - ω_t² (p̂ - p_ref) - 2 ζ_t ω_t (v̂ - v_ref) - f_cw(p̂, v̂)

where ``f_cw`` is the unforced CW acceleration (feedforward that cancels the relative
dynamics); the force is rotated into the body frame with the estimated attitude,
``F_body = R(q̂_lvlh_body)ᵀ F_lvlh``.

Attitude (body frame), error ``θ = error_vector(q_ref, q̂)`` (small-angle, rad) and rate
error ``ω̂ - ω_ref`` (relative to LVLH):

    τ = I (-ω_a² θ - 2 ζ_a ω_a (ω̂ - ω_ref) - ω̂ × ω_lvlh,b) + ω × I ω

with ``ω = ω̂ + ω_lvlh,b`` the inertial body rate and ``ω_lvlh,b`` the LVLH rate in body axes.

Saturation: the wrench the thrusters can deliver is the zonotope ``Z`` of
:class:`~msr_gnc_node.allocation.ThrusterAllocator`, shrunk by ``margin``. Torque has
priority: if the torque alone is outside it, the torque is scaled down to its boundary and
the force set to zero; otherwise the force alone is scaled down (exactly, from the facets
of ``Z``) until the wrench fits. The direction of each vector is kept.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from msr_common import rotations
from msr_common.cw import cw_natural_acceleration, lvlh_rate_lvlh_radps
from msr_common.scenario import Control

from .allocation import ThrusterAllocator

Array = NDArray[np.float64]


def _cross(a: Array, b: Array) -> Array:
    """Cross product of two (3,) vectors (``np.cross`` costs ~20 µs per call at this size)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class Controller:
    """Translation and attitude PD with CW feedforward and torque-priority saturation.

    Parameters
    ----------
    control : a scenario's ``control`` section (bandwidths and damping ratios of both loops).
    mass_kg : chaser mass, kg.
    inertia_kgm2 : (3,) principal moments of inertia, kg m².
    allocator : thruster allocator whose attainable set limits the wrench.
    n : target mean motion, rad/s.
    margin : fraction of the attainable set the controller may use, in (0, 1].
    """

    def __init__(
        self,
        control: Control,
        mass_kg: float,
        inertia_kgm2: Sequence[float] | Array,
        allocator: ThrusterAllocator,
        n: float,
        margin: float = 0.95,
    ) -> None:
        if not 0 < margin <= 1:
            raise ValueError(f"margin={margin} must be in (0, 1]")
        c = control
        self.mass_kg = float(mass_kg)
        self.inertia = np.array(inertia_kgm2, dtype=float)
        """(3,) principal moments of inertia, kg m²."""
        self.kp_t = c.translation_bandwidth_radps**2
        self.kd_t = 2.0 * c.translation_damping * c.translation_bandwidth_radps
        self.kp_a = c.attitude_bandwidth_radps**2
        self.kd_a = 2.0 * c.attitude_damping * c.attitude_bandwidth_radps
        self.n = float(n)
        self.allocator = allocator
        self.margin = float(margin)
        self._w_lvlh = lvlh_rate_lvlh_radps(n)
        self.last_scale = (1.0, 1.0)
        """(force scale, torque scale) applied by the last :meth:`limit`."""

    def force_lvlh(
        self, position: Array, velocity: Array, position_ref: Array, velocity_ref: Array, accel_ref: Array
    ) -> Array:
        """Commanded force (3,) N, LVLH, from estimates and reference (m, m/s, m/s²)."""
        a = (
            accel_ref
            - self.kp_t * (position - position_ref)
            - self.kd_t * (velocity - velocity_ref)
            - cw_natural_acceleration(self.n, position, velocity)
        )
        return self.mass_kg * a

    def torque_body(self, q_lvlh_body: Array, rate_rel: Array, q_ref: Array, rate_ref: Array) -> Array:
        """Commanded torque (3,) N m, body, from the attitude/rate estimates and reference."""
        theta = rotations.error_vector(q_ref, q_lvlh_body)
        w_lvlh_b = rotations.dcm(q_lvlh_body).T @ self._w_lvlh
        alpha = -self.kp_a * theta - self.kd_a * (rate_rel - rate_ref) - _cross(rate_rel, w_lvlh_b)
        w = rate_rel + w_lvlh_b
        return self.inertia * alpha + _cross(w, self.inertia * w)

    def limit(self, force_body: Array, torque_body: Array) -> tuple[Array, Array]:
        """Scale force (3,) N and torque (3,) N m into the attainable set, torque first."""
        al = self.allocator
        if not al.full_rank:
            self.last_scale = (1.0, 1.0)
            return force_body, torque_body
        s = al.scale
        fn = force_body / s[:3]
        tn = torque_body / s[3:]
        nf = al.facet_normals[:, :3] @ fn
        nt = al.facet_normals[:, 3:] @ tn
        h = self.margin * al.facet_offsets
        pos_t = nt > 0
        a_t = float(np.min(h[pos_t] / nt[pos_t])) if pos_t.any() else np.inf
        if a_t < 1.0:
            self.last_scale = (0.0, a_t)
            return np.zeros(3), torque_body * a_t
        room = h - nt
        pos_f = nf > 0
        a_f = float(np.min(room[pos_f] / nf[pos_f])) if pos_f.any() else np.inf
        a_f = min(1.0, max(0.0, a_f))
        self.last_scale = (a_f, 1.0)
        return force_body * a_f, torque_body

    def wrench(
        self,
        position: Array,
        velocity: Array,
        q_lvlh_body: Array,
        rate_rel: Array,
        reference: tuple[Array, Array, Array],
        attitude_reference: tuple[Array, Array],
    ) -> tuple[Array, Array]:
        """Saturation-limited body force (3,) N and torque (3,) N m for the current estimates."""
        f_lvlh = self.force_lvlh(position, velocity, *reference)
        f_body = rotations.dcm(q_lvlh_body).T @ f_lvlh
        tau = self.torque_body(q_lvlh_body, rate_rel, *attitude_reference)
        return self.limit(f_body, tau)
