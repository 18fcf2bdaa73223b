"""Clohessy-Wiltshire relative motion in the target LVLH frame of eq. (29).

Frame: x along V-bar, y = -H-bar, z along R-bar (towards Mars). State
``x = (x, y, z, ẋ, ẏ, ż)`` in m and m/s, input the thrust acceleration ``F/m`` in m/s²:

    ẍ = 2n ż,   ÿ = -n² y,   z̈ = 3n² z - 2n ẋ   (+ F/m)

with ``n = sqrt(GM / a³)`` and ``a`` the target orbit radius (eq. 26). One implementation for the
dynamics' checks, guidance and control, and the FDI design model. Plain numbers in, arrays out: the
scenario's validator uses :func:`mean_motion` too, so nothing here reads a scenario.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

Array = NDArray[np.float64]


def mean_motion(gm_m3ps2: float, semi_major_axis_m: float) -> float:
    """Keplerian mean motion ``n = sqrt(GM / a³)``, rad/s (eq. 26).

    Parameters
    ----------
    gm_m3ps2 : float
        Gravitational parameter of the central body, m³/s².
    semi_major_axis_m : float
        Semi-major axis (the radius of a circular orbit), m.
    """
    if not (gm_m3ps2 > 0 and semi_major_axis_m > 0):
        raise ValueError(f"mean_motion needs positive GM and semi-major axis, got gm={gm_m3ps2}, a={semi_major_axis_m}")
    return math.sqrt(gm_m3ps2 / semi_major_axis_m**3)


def lvlh_rate_lvlh_radps(n: float) -> Array:
    """Angular velocity (3,) of the LVLH frame relative to inertial space, LVLH axes, rad/s.

    The frame turns about the orbit normal H; with y = -H-bar this is ``(0, -n, 0)``.
    """
    return np.array([0.0, -n, 0.0])


def cw_state_matrix(n: float) -> Array:
    """Continuous state matrix A (6, 6) of eq. (29)."""
    a = np.zeros((6, 6))
    a[0:3, 3:6] = np.eye(3)
    a[3, 5] = 2.0 * n
    a[4, 1] = -(n**2)
    a[5, 2] = 3.0 * n**2
    a[5, 3] = -2.0 * n
    return a


def cw_input_matrix() -> Array:
    """Continuous input matrix (6, 3) for a thrust-acceleration input, m/s²."""
    b = np.zeros((6, 3))
    b[3:6, :] = np.eye(3)
    return b


def cw_natural_acceleration(n: float, position: Array, velocity: Array) -> Array:
    """Unforced CW acceleration (3,), m/s², at ``position`` (3,) m and ``velocity`` (3,) m/s."""
    return np.array(
        [
            2.0 * n * velocity[2],
            -(n**2) * position[1],
            3.0 * n**2 * position[2] - 2.0 * n * velocity[0],
        ]
    )


def cw_discrete(n: float, ts: float) -> tuple[Array, Array]:
    """Zero-order-hold discretisation of the CW model over ``ts`` s.

    Returns
    -------
    phi : (6, 6) state transition matrix.
    gamma : (6, 3) input matrix for an acceleration held constant over the period, m/s².
    """
    if ts <= 0:
        raise ValueError(f"sample period ts={ts} must be positive")
    m = np.zeros((9, 9))
    m[0:6, 0:6] = cw_state_matrix(n)
    m[0:6, 6:9] = cw_input_matrix()
    e = scipy.linalg.expm(m * ts)
    return e[0:6, 0:6], e[0:6, 6:9]
