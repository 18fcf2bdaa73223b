"""The thrusters' body-frame wrench matrix: one implementation for the dynamics and the allocation."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def wrench_matrix(
    thrust_n: float,
    positions_body_m: Sequence[Sequence[float]] | Array,
    directions_body: Sequence[Sequence[float]] | Array,
) -> Array:
    """Body-frame wrench per unit open rate, ``thrust · [d_i ; r_i × d_i]``.

    Parameters
    ----------
    thrust_n : thrust of one fully open thruster, N.
    positions_body_m : (k, 3) thruster positions r_i, body frame, m (relative to the centre of mass).
    directions_body : (k, 3) unit thrust directions d_i (force on the chaser), body frame.

    Returns
    -------
    (6, k) array: rows 0-2 force, N; rows 3-5 torque about the centre of mass, N m.
    """
    r = np.asarray(positions_body_m, dtype=float)
    d = np.asarray(directions_body, dtype=float)
    if r.ndim != 2 or r.shape[1] != 3 or d.shape != r.shape:
        raise ValueError(f"positions_body_m {r.shape} and directions_body {d.shape} must both have shape (k, 3)")
    return float(thrust_n) * np.vstack([d.T, np.cross(r, d).T])
