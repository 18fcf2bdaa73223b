"""Approach guidance: the last metres along the approach axis to the capture point.

The reference moves on the straight line from the chaser's initial position to the
capture point (LVLH frame), with a closing speed that is linear in the remaining distance,
from ``v_far`` at the start to ``v_near`` at capture:

    ds/dt = v_far - k s,   k = (v_far - v_near) / D,   s(0) = 0,

so ``s(t) = (v_far / k)(1 - e^{-k t})``, ``ṡ = v_far e^{-k t}``, ``s̈ = -k v_far e^{-k t}``,
and the capture time is ``T = ln(v_far / v_near) / k`` (``T = D / v`` when the speeds are
equal). After ``T`` the reference holds at the capture point with zero velocity.
The attitude reference is the LVLH-aligned attitude (``q_lvlh_body = identity``) with zero
rate relative to LVLH.

The profile is evaluated by the compiled :func:`arc`, :func:`reference` and
:func:`attitude_reference`, which the GNC step (:mod:`msr_gnc_node.gnc`) calls from its own
compiled core; :class:`ApproachGuidance` holds their settings.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from msr_common.jit import njit
from msr_common.scenario import Guidance

Array = NDArray[np.float64]


@njit
def arc(
    t_s: float, start_time_s: float, capture_time_s: float, distance_m: float, v_far: float, k: float
) -> tuple[float, float, float]:
    """Distance travelled s (m), speed ṡ (m/s) and its rate s̈ (m/s²) at sim time ``t_s`` (see the module notes)."""
    tau = t_s - start_time_s
    if tau <= 0:
        return 0.0, v_far, -k * v_far
    if t_s >= capture_time_s:
        return distance_m, 0.0, 0.0
    kt = k * tau
    # s = v_far * tau * (1 - e^{-kt}) / (kt), written with expm1 to stay exact as k -> 0
    s = v_far * tau * (-math.expm1(-kt) / kt if abs(kt) > 1e-12 else 1.0 - 0.5 * kt)
    e = math.exp(-kt)
    return (distance_m if distance_m < s else s), v_far * e, -k * v_far * e


@njit
def reference(
    t_s: float,
    start_position: Array,
    axis: Array,
    start_time_s: float,
    capture_time_s: float,
    distance_m: float,
    v_far: float,
    k: float,
) -> tuple[Array, Array, Array]:
    """Reference position (3,) m, velocity (3,) m/s and acceleration (3,) m/s², LVLH, at ``t_s``.

    ``start_position`` (3,) m and the unit ``axis`` (3,), LVLH; the other settings as :func:`arc`.
    """
    s, ds, dds = arc(t_s, start_time_s, capture_time_s, distance_m, v_far, k)
    return start_position + s * axis, ds * axis, dds * axis


@njit
def attitude_reference(t_s: float) -> tuple[Array, Array]:
    """Reference ``q_lvlh_body`` (4,) and body rate relative to LVLH (3,) rad/s: LVLH-aligned at every ``t_s``."""
    return np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3)


class ApproachGuidance:
    """Straight-line approach with a closing speed linear in distance, then hold.

    Parameters
    ----------
    start_position_lvlh_m : (3,) where the approach starts, LVLH, m (at t = ``start_time_s``).
    capture_position_lvlh_m : (3,) capture point, LVLH, m.
    closing_speed_far_mps, closing_speed_near_mps : speeds at the start and at capture, m/s.
    start_time_s : sim time of the start of the profile, s.
    """

    def __init__(
        self,
        start_position_lvlh_m: Array,
        capture_position_lvlh_m: Array,
        closing_speed_far_mps: float,
        closing_speed_near_mps: float,
        start_time_s: float = 0.0,
    ) -> None:
        p0 = np.asarray(start_position_lvlh_m, dtype=float)
        pc = np.asarray(capture_position_lvlh_m, dtype=float)
        if p0.shape != (3,) or pc.shape != (3,):
            raise ValueError(f"start {p0.shape} and capture {pc.shape} positions must have shape (3,)")
        if closing_speed_far_mps <= 0 or closing_speed_near_mps <= 0:
            raise ValueError(
                f"closing speeds must be positive, got far={closing_speed_far_mps}, near={closing_speed_near_mps}"
            )
        d = float(np.linalg.norm(pc - p0))
        if d <= 0:
            raise ValueError(f"start position {p0.tolist()} coincides with the capture point")
        self.start_position = p0
        self.capture_position = pc
        self.distance_m = d
        """D: length of the approach, m."""
        self.axis = (pc - p0) / d
        """(3,) unit approach direction, LVLH."""
        self.v_far = float(closing_speed_far_mps)
        self.v_near = float(closing_speed_near_mps)
        self.k = (self.v_far - self.v_near) / d
        """Speed-profile slope k, 1/s (positive when slowing down)."""
        self.start_time_s = float(start_time_s)
        if abs(self.k) * d < 1e-12 * self.v_far:
            duration = d / self.v_far
        else:
            duration = math.log(self.v_far / self.v_near) / self.k
        self.capture_time_s = self.start_time_s + duration
        """Sim time at which the reference reaches the capture point, s."""

    @classmethod
    def of(cls, guidance: Guidance, start_position_lvlh_m: Array) -> ApproachGuidance:
        """Profile of a scenario's ``guidance`` section from ``start_position_lvlh_m`` (3,) m, LVLH, at t = 0."""
        g = guidance
        return cls(
            np.asarray(start_position_lvlh_m, dtype=float),
            np.array(g.capture_position_lvlh_m),
            g.closing_speed_far_mps,
            g.closing_speed_near_mps,
        )

    def arc(self, t_s: float) -> tuple[float, float, float]:
        """Distance travelled s (m), speed ṡ (m/s) and its rate s̈ (m/s²) at sim time ``t_s``."""
        return arc(float(t_s), self.start_time_s, self.capture_time_s, self.distance_m, self.v_far, self.k)

    def reference(self, t_s: float) -> tuple[Array, Array, Array]:
        """Reference position (3,) m, velocity (3,) m/s and acceleration (3,) m/s², LVLH, at ``t_s``.

        Before the start the reference waits at the start point moving at ``v_far``
        (a constant-velocity extrapolation backwards is not useful for a chaser that is
        handed over at the start).
        """
        return reference(
            float(t_s),
            self.start_position,
            self.axis,
            self.start_time_s,
            self.capture_time_s,
            self.distance_m,
            self.v_far,
            self.k,
        )

    @staticmethod
    def attitude_reference(t_s: float) -> tuple[Array, Array]:
        """Reference ``q_lvlh_body`` (4,) and body rate relative to LVLH (3,) rad/s: LVLH-aligned."""
        return attitude_reference(float(t_s))
