"""Target LVLH frame of the paper's eq. (29), relative states and the circular target orbit.

Frames
------
MCI
    Mars-centred inertial frame; its xy plane is Mars' equator and z the rotation pole.
LVLH
    Target local-vertical local-horizontal frame of eq. (29): ``z = -r/|r|`` (R-bar, towards
    Mars' centre), ``y = -h/|h|`` (-H-bar), ``x = y × z`` (V-bar: along the velocity on a
    circular orbit).

The LVLH frame is taken to rotate about its y axis only, with angular velocity
``ω = h/|r|²`` (i.e. ``(0, -|h|/|r|², 0)`` in LVLH). This is exact for Keplerian motion; with
J2 the true frame also rolls slowly about x (rate of order ``J2 (R/a)² n``), which the
relative velocity convention here leaves out on purpose so that it stays that of the CW
model. The inverse transform uses the same ``ω``, so the round trip is exact.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from msr_common import rotations
from msr_common.scenario import Orbit

Array = NDArray[np.float64]


def _vec3(name: str, value: object) -> Array:
    a = np.asarray(value, dtype=float)
    if a.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}={a} must be finite")
    return a


def lvlh_dcm(r_inertial_m: Array, v_inertial_mps: Array) -> Array:
    """Rotation matrix ``R_I_L`` (3, 3) taking LVLH vectors into the inertial frame.

    Parameters
    ----------
    r_inertial_m : array_like, shape (3,)
        Target position, inertial frame, m.
    v_inertial_mps : array_like, shape (3,)
        Target velocity, inertial frame, m/s.

    Returns
    -------
    ndarray, shape (3, 3)
        Columns are the LVLH x (V-bar), y (-H-bar) and z (R-bar) axes in inertial coordinates.

    Raises
    ------
    ValueError
        If ``r`` is zero or ``r`` and ``v`` are parallel (no orbital plane).
    """
    r = _vec3("r_inertial_m", r_inertial_m)
    v = _vec3("v_inertial_mps", v_inertial_mps)
    rn = np.linalg.norm(r)
    h = np.cross(r, v)
    hn = np.linalg.norm(h)
    if rn == 0.0 or hn <= 1e-12 * rn * max(np.linalg.norm(v), 1e-300):
        raise ValueError(f"LVLH frame undefined: r={r} and v={v} give no orbital plane (|r×v|={hn:g})")
    z = -r / rn
    y = -h / hn
    x = np.cross(y, z)
    return np.column_stack((x, y, z))


def q_inertial_lvlh(r_inertial_m: Array, v_inertial_mps: Array) -> Array:
    """Quaternion ``q_inertial_lvlh`` (4,), scalar last, ``w >= 0``: rotates LVLH vectors into inertial.

    Same inputs as :func:`lvlh_dcm`.
    """
    return rotations.from_dcm(lvlh_dcm(r_inertial_m, v_inertial_mps))


def lvlh_angular_velocity(r_inertial_m: Array, v_inertial_mps: Array) -> Array:
    """Angular velocity (3,) of the LVLH frame relative to inertial, LVLH components, rad/s.

    ``(0, -|r × v| / |r|², 0)``: the orbit rate about -y (the frame's y axis is -H-bar).
    """
    r = _vec3("r_inertial_m", r_inertial_m)
    v = _vec3("v_inertial_mps", v_inertial_mps)
    return np.array([0.0, -np.linalg.norm(np.cross(r, v)) / float(r @ r), 0.0])


def offset_to_lvlh(
    r_target_m: Array, v_target_mps: Array, dr_inertial_m: Array, dv_inertial_mps: Array
) -> tuple[Array, Array]:
    """Relative state in LVLH from the inertial chaser-minus-target offset.

    Parameters
    ----------
    r_target_m, v_target_mps : array_like, shape (3,)
        Target position (m) and velocity (m/s), inertial frame.
    dr_inertial_m, dv_inertial_mps : array_like, shape (3,)
        ``r_c - r_t`` (m) and ``v_c - v_t`` (m/s), inertial frame.

    Returns
    -------
    r_rel_lvlh_m : ndarray, shape (3,)
        ``R_L_I (r_c - r_t)``, m.
    v_rel_lvlh_mps : ndarray, shape (3,)
        ``R_L_I (v_c - v_t) - ω × r_rel``, the velocity seen in the rotating LVLH frame, m/s.
    """
    R_I_L = lvlh_dcm(r_target_m, v_target_mps)
    w = lvlh_angular_velocity(r_target_m, v_target_mps)
    r_rel = R_I_L.T @ _vec3("dr_inertial_m", dr_inertial_m)
    v_rel = R_I_L.T @ _vec3("dv_inertial_mps", dv_inertial_mps) - np.cross(w, r_rel)
    return r_rel, v_rel


def lvlh_to_offset(
    r_target_m: Array, v_target_mps: Array, r_rel_lvlh_m: Array, v_rel_lvlh_mps: Array
) -> tuple[Array, Array]:
    """Inverse of :func:`offset_to_lvlh`: inertial offset ``(r_c - r_t, v_c - v_t)``, m and m/s."""
    R_I_L = lvlh_dcm(r_target_m, v_target_mps)
    w = lvlh_angular_velocity(r_target_m, v_target_mps)
    r_rel = _vec3("r_rel_lvlh_m", r_rel_lvlh_m)
    v_rel = _vec3("v_rel_lvlh_mps", v_rel_lvlh_mps)
    return R_I_L @ r_rel, R_I_L @ (v_rel + np.cross(w, r_rel))


def inertial_to_lvlh(
    r_target_m: Array, v_target_mps: Array, r_chaser_m: Array, v_chaser_mps: Array
) -> tuple[Array, Array]:
    """Chaser-minus-target state in LVLH (m, m/s) from both inertial states (each (3,), m and m/s)."""
    return offset_to_lvlh(
        r_target_m,
        v_target_mps,
        _vec3("r_chaser_m", r_chaser_m) - _vec3("r_target_m", r_target_m),
        _vec3("v_chaser_mps", v_chaser_mps) - _vec3("v_target_mps", v_target_mps),
    )


def lvlh_to_inertial(
    r_target_m: Array, v_target_mps: Array, r_rel_lvlh_m: Array, v_rel_lvlh_mps: Array
) -> tuple[Array, Array]:
    """Chaser inertial state ``(r_c, v_c)`` (m, m/s) from the target state and the LVLH relative state."""
    dr, dv = lvlh_to_offset(r_target_m, v_target_mps, r_rel_lvlh_m, v_rel_lvlh_mps)
    return np.asarray(r_target_m, dtype=float) + dr, np.asarray(v_target_mps, dtype=float) + dv


def circular_orbit_state(orbit: Orbit, gm_m3ps2: float, equatorial_radius_m: float) -> tuple[Array, Array]:
    """Inertial position and velocity on the circular orbit ``orbit`` at its argument of latitude.

    Parameters
    ----------
    orbit : msr_common.scenario.Orbit
        Altitude above the equatorial radius, inclination, RAAN and argument of latitude u.
    gm_m3ps2 : float
        GM of Mars, m³/s².
    equatorial_radius_m : float
        Radius the altitude is counted from, m.

    Returns
    -------
    r_m, v_mps : ndarray, shape (3,)
        Position ``a (cos u P + sin u Q)`` and velocity ``sqrt(GM/a) (-sin u P + cos u Q)``,
        with P the ascending node direction and Q 90° ahead in the orbit plane.

    Notes
    -----
    The speed is the Keplerian circular speed; with J2 on, the orbit is then very slightly
    eccentric (of order J2 (R/a)²), which does not matter for the relative motion.
    """
    a = equatorial_radius_m + orbit.altitude_m
    i = math.radians(orbit.inclination_deg)
    raan = math.radians(orbit.raan_deg)
    u = math.radians(orbit.argument_of_latitude_deg)
    p = np.array([math.cos(raan), math.sin(raan), 0.0])
    q = np.array([-math.sin(raan) * math.cos(i), math.cos(raan) * math.cos(i), math.sin(i)])
    speed = math.sqrt(gm_m3ps2 / a)
    r = a * (math.cos(u) * p + math.sin(u) * q)
    v = speed * (-math.sin(u) * p + math.cos(u) * q)
    return r, v
