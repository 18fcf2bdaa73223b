"""Quaternions and direction cosine matrices.

Convention (the one of ``geometry_msgs/Quaternion`` and ``scipy.spatial.transform``):
quaternions are scalar-last ``[x, y, z, w]`` arrays of shape (4,), and ``q_A_B``
rotates vectors of frame B into frame A, ``v_A = dcm(q_A_B) @ v_B``.

Every function is compiled (:func:`msr_common.jit.njit`): the per-step cores call them from their own
compiled code and the rest of the project from Python, with the same floats. They take float64 arrays.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from msr_common.compiled_math import norm
from msr_common.jit import njit

Array = NDArray[np.float64]


@njit
def dcm(q: Array) -> Array:
    """Rotation matrix (3, 3) of the unit quaternion ``q`` (4,), scalar last."""
    x, y, z, w = q
    # nested tuples, not lists: compiled, a list of lists is built as list objects first (about 0.2 µs)
    return np.array(
        (
            (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
            (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
            (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
        )
    )


@njit
def from_dcm(r: Array) -> Array:
    """Unit quaternion (4,), scalar last and ``w >= 0``, of the rotation matrix ``r`` (3, 3)."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array([(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s])
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = np.array([0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s])
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = np.array([(r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s])
    else:
        s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = np.array([(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s, (r[1, 0] - r[0, 1]) / s])
    q /= norm(q)
    return q if q[3] >= 0 else -q


@njit
def multiply(p: Array, q: Array) -> Array:
    """Hamilton product ``p ⊗ q`` (4,), so that ``dcm(p ⊗ q) = dcm(p) @ dcm(q)``."""
    px, py, pz, pw = p
    qx, qy, qz, qw = q
    return np.array(
        [
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
            pw * qw - px * qx - py * qy - pz * qz,
        ]
    )


@njit
def conjugate(q: Array) -> Array:
    """Inverse rotation of the unit quaternion ``q`` (4,)."""
    return np.array([-q[0], -q[1], -q[2], q[3]])


@njit
def relative(q_i_a: Array, q_i_b: Array) -> Array:
    """``q_A_B = conj(q_I_A) ⊗ q_I_B`` (4,), normalised: rotates frame-B vectors into frame A.

    Both unit quaternions (4,) rotate into a common frame I; e.g. the NAV's ``q_lvlh_body`` from
    ``Q_tgt = q_I_LVLH`` and ``Q_chs = q_I_body`` (the quaternion form of :func:`relative_dcm`).
    """
    q = multiply(conjugate(q_i_a), q_i_b)
    return q / norm(q)


@njit
def from_rotation_vector(phi: Array) -> Array:
    """Unit quaternion (4,) of the rotation vector ``phi`` (3,), rad (axis times angle)."""
    angle = norm(phi)
    if angle < 1e-12:
        q = np.array([0.5 * phi[0], 0.5 * phi[1], 0.5 * phi[2], 1.0])
        return q / norm(q)
    s = np.sin(0.5 * angle) / angle
    return np.array([phi[0] * s, phi[1] * s, phi[2] * s, np.cos(0.5 * angle)])


@njit
def error_vector(q_ref: Array, q: Array) -> Array:
    """Small-angle attitude error (3,), rad: twice the vector part of ``q_ref⁻¹ ⊗ q``.

    Expressed in the frame ``q`` rotates from; the sign makes the shortest rotation.
    """
    e = multiply(conjugate(q_ref), q)
    return 2.0 * e[:3] if e[3] >= 0 else -2.0 * e[:3]


@njit
def angle_between(p: Array, q: Array) -> float:
    """Angle of the rotation taking ``p`` to ``q``, rad, in [0, π]."""
    d = abs(float(np.dot(p, q))) / (norm(p) * norm(q))
    return 2.0 * float(np.arccos(min(1.0, d)))


@njit
def unit(q: Array) -> Array | None:
    """``q / ‖q‖`` (4,), or None for a (nearly) zero quaternion (‖q‖² ≤ 1e-12), which names no rotation."""
    n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]
    if not n2 > 1e-12:
        return None
    return q / np.sqrt(n2)


@njit
def relative_dcm(q_i_a: Array, q_i_b: Array) -> Array | None:
    """``R_A_B = dcm(q_I_A)ᵀ dcm(q_I_B)`` (3, 3): rotates frame-B vectors into frame A.

    Both quaternions (4,) rotate into a common frame I and are normalised first; None when either is
    (nearly) zero. For the FDI, A is the target LVLH frame and B the chaser body: R(Q_tgt, Q_chs) of eq. (28).
    """
    u_a, u_b = unit(q_i_a), unit(q_i_b)
    if u_a is None or u_b is None:
        return None
    return dcm(u_a).T @ dcm(u_b)
