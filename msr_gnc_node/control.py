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

When the thrusters left do not positively span the wrench space (7 of the reference 8, after a
recovery closed a valve), ``Z`` has facets through the origin: no scale of a demand across one of
them fits, and scaling against them would zero the whole wrench. The limit uses only the facets off
the origin (:attr:`~msr_gnc_node.allocation.ThrusterAllocator.bounding_facets`; all of them with the full
set), so it scales the demand into the slab the others bound, and the allocator's bounded least squares
delivers the attainable wrench nearest to it: a finite best effort.

The laws are compiled (:func:`force_lvlh`, :func:`torque_body`, :func:`limit`, :func:`wrench`);
the GNC step (:mod:`msr_gnc_node.gnc`) calls :func:`wrench` from its own compiled core with the
settings :class:`Controller` holds (:attr:`Controller.kernel_settings`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from msr_common import rotations
from msr_common.cw import lvlh_rate_lvlh_radps
from msr_common.jit import njit
from msr_common.scenario import Control

from .allocation import ThrusterAllocator
from .small_linalg import matvec_transposed

Array = NDArray[np.float64]


# ---------------------------------------------------------------------------------- compiled cores
@njit
def _cross(a: Array, b: Array) -> Array:
    """Cross product of two (3,) vectors."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@njit
def force_lvlh(
    position: Array,
    velocity: Array,
    position_ref: Array,
    velocity_ref: Array,
    accel_ref: Array,
    kp: float,
    kd: float,
    mass_kg: float,
    cw: Array,
) -> Array:
    """Commanded force (3,) N, LVLH, from estimates and reference (m, m/s, m/s²).

    ``kp`` = ω_t² (1/s²), ``kd`` = 2 ζ_t ω_t (1/s); ``cw`` (3,) = (2n, -n², 3n²), the coefficients of the
    unforced CW acceleration of eq. (29) (``msr_common.cw.cw_natural_acceleration``), worked out once in
    Python so that the floats are CPython's.
    """
    f_cw = np.array(
        [
            cw[0] * velocity[2],
            cw[1] * position[1],
            cw[2] * position[2] - cw[0] * velocity[0],
        ]
    )
    a = accel_ref - kp * (position - position_ref) - kd * (velocity - velocity_ref) - f_cw
    return mass_kg * a


@njit
def torque_body(
    q_lvlh_body: Array,
    rate_rel: Array,
    q_ref: Array,
    rate_ref: Array,
    kp: float,
    kd: float,
    inertia: Array,
    w_lvlh: Array,
) -> Array:
    """Commanded torque (3,) N m, body, from the attitude/rate estimates and reference.

    ``kp`` = ω_a² (1/s²), ``kd`` = 2 ζ_a ω_a (1/s), ``inertia`` (3,) kg m², ``w_lvlh`` (3,) rad/s the LVLH
    rate in LVLH axes.
    """
    theta = rotations.error_vector(q_ref, q_lvlh_body)
    w_lvlh_b = matvec_transposed(rotations.dcm(q_lvlh_body), w_lvlh)
    alpha = -kp * theta - kd * (rate_rel - rate_ref) - _cross(rate_rel, w_lvlh_b)
    w = rate_rel + w_lvlh_b
    return inertia * alpha + _cross(w, inertia * w)


@njit
def limit(
    force_body: Array,
    torque_body: Array,
    full_rank: bool,
    scale: Array,
    normals_force_t: Array,
    normals_torque_t: Array,
    support: Array,
    applied_scale: Array,
) -> tuple[Array, Array]:
    """Scale force (3,) N and torque (3,) N m into the attainable set, torque first.

    ``scale`` (6,) the allocator's normalisation; ``normals_force_t`` and ``normals_torque_t`` (3, F) the
    force and torque columns of its facet normals, transposed; ``support`` (F,) its facet offsets times the
    margin. Writes (force scale, torque scale) into ``applied_scale`` (2,).
    """
    if not full_rank:
        applied_scale[0], applied_scale[1] = 1.0, 1.0
        return force_body, torque_body
    nf = matvec_transposed(normals_force_t, force_body / scale[:3])
    nt = matvec_transposed(normals_torque_t, torque_body / scale[3:])
    # Every quotient, then selects: the facets' signs are data, and branching on them mispredicts about
    # every other facet (more than the divisions cost); the smallest quotient is the same.
    a_t = np.inf
    for i in range(nt.shape[0]):
        a = support[i] / nt[i]
        a = a if nt[i] > 0 else np.inf
        a_t = a if a < a_t else a_t
    if a_t < 1.0:
        applied_scale[0], applied_scale[1] = 0.0, a_t
        return np.zeros(3), torque_body * a_t
    a_f = np.inf
    for i in range(nf.shape[0]):
        a = (support[i] - nt[i]) / nf[i]
        a = a if nf[i] > 0 else np.inf
        a_f = a if a < a_f else a_f
    a_f = a_f if a_f > 0.0 else 0.0
    a_f = a_f if a_f < 1.0 else 1.0
    applied_scale[0], applied_scale[1] = a_f, 1.0
    return force_body * a_f, torque_body


@njit
def wrench(
    position: Array,
    velocity: Array,
    q_lvlh_body: Array,
    rate_rel: Array,
    position_ref: Array,
    velocity_ref: Array,
    accel_ref: Array,
    q_ref: Array,
    rate_ref: Array,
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
) -> tuple[Array, Array]:
    """Saturation-limited body force (3,) N and torque (3,) N m for the current estimates (see the module notes).

    Estimates: LVLH position m and velocity m/s, ``q_lvlh_body`` (4,), body rate relative to LVLH rad/s; the
    references likewise (and the reference acceleration m/s²); settings as :func:`force_lvlh`,
    :func:`torque_body` and :func:`limit`.
    """
    f_lvlh = force_lvlh(position, velocity, position_ref, velocity_ref, accel_ref, kp_t, kd_t, mass_kg, cw)
    f_body = matvec_transposed(rotations.dcm(q_lvlh_body), f_lvlh)
    tau = torque_body(q_lvlh_body, rate_rel, q_ref, rate_ref, kp_a, kd_a, inertia, w_lvlh)
    return limit(f_body, tau, full_rank, scale, normals_force_t, normals_torque_t, support, applied_scale)


# ---------------------------------------------------------------------------------- controller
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
        self.margin = float(margin)
        self._w_lvlh = lvlh_rate_lvlh_radps(n)
        self._cw = np.array([2.0 * self.n, -(self.n**2), 3.0 * self.n**2])
        self.applied_scale = np.ones(2)
        """(2,) (force scale, torque scale) applied by the last :func:`limit` (written in place)."""
        self.use_allocator(allocator)

    def use_allocator(self, allocator: ThrusterAllocator) -> None:
        """Limit the wrench to the attainable set of ``allocator`` from now on (thruster management switched
        branch or left channels out): :attr:`allocator`, the limit's settings and :attr:`kernel_settings`."""
        al = allocator
        self.allocator = al
        bounding = al.bounding_facets
        normals_t = al.facet_normals[bounding].T  # force and torque halves, each (3, F) and contiguous
        self._limit_settings = (
            al.full_rank,
            al.scale,
            np.ascontiguousarray(normals_t[:3]),
            np.ascontiguousarray(normals_t[3:]),
            self.margin * al.facet_offsets[bounding],
            self.applied_scale,
        )
        self.kernel_settings = (
            self.kp_t,
            self.kd_t,
            self.kp_a,
            self.kd_a,
            self.mass_kg,
            self.inertia,
            self._cw,
            self._w_lvlh,
            *self._limit_settings,
        )
        """The settings and state arguments of :func:`wrench` after the estimates and references, in order."""

    @property
    def last_scale(self) -> tuple[float, float]:
        """(force scale, torque scale) applied by the last :meth:`limit`."""
        return float(self.applied_scale[0]), float(self.applied_scale[1])

    def force_lvlh(
        self, position: Array, velocity: Array, position_ref: Array, velocity_ref: Array, accel_ref: Array
    ) -> Array:
        """Commanded force (3,) N, LVLH, from estimates and reference (m, m/s, m/s²)."""
        return force_lvlh(
            position, velocity, position_ref, velocity_ref, accel_ref, self.kp_t, self.kd_t, self.mass_kg, self._cw
        )

    def torque_body(self, q_lvlh_body: Array, rate_rel: Array, q_ref: Array, rate_ref: Array) -> Array:
        """Commanded torque (3,) N m, body, from the attitude/rate estimates and reference."""
        return torque_body(q_lvlh_body, rate_rel, q_ref, rate_ref, self.kp_a, self.kd_a, self.inertia, self._w_lvlh)

    def limit(self, force_body: Array, torque_body: Array) -> tuple[Array, Array]:
        """Scale force (3,) N and torque (3,) N m into the attainable set, torque first."""
        return limit(force_body, torque_body, *self._limit_settings)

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
        return wrench(position, velocity, q_lvlh_body, rate_rel, *reference, *attitude_reference, *self.kernel_settings)
