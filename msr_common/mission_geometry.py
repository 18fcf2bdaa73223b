"""Where the chaser is relative to the mission's corridor and capture box: the geometry the run's outcome
(:mod:`msr_orchestrator.outcomes`, on the truth) and the on-board recovery (:mod:`msr_fdi_node.recovery`, on
the NAV solution) both measure with.

The corridor is a cone with its apex at the target (the LVLH origin); the capture box is centred on the
capture point, its axial direction along the approach line (:class:`~msr_common.scenario.Mission`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def capture_errors(position_lvlh_m: Array, capture_lvlh_m: Array, axis: Array) -> tuple[Array, Array]:
    """Lateral (K+1,) and signed axial (K+1,) offsets from the capture point, m (axial > 0: beyond it).

    ``position_lvlh_m`` (K+1, 3) chaser relative to the target and ``capture_lvlh_m`` (3,) the capture point,
    LVLH, m; ``axis`` (3,) the unit approach direction (towards the capture point).
    """
    offset = position_lvlh_m - capture_lvlh_m
    axial = offset @ axis
    lateral = np.linalg.norm(offset - np.outer(axial, axis), axis=1)
    return lateral, axial


def corridor_excess(position_lvlh_m: Array, corridor_axis: Array, half_angle_deg: float) -> tuple[Array, Array]:
    """How far each sample is outside the corridor cone whose apex is the target (the LVLH origin).

    Parameters
    ----------
    position_lvlh_m : (K+1, 3) ndarray
        Chaser relative to the target, LVLH, m.
    corridor_axis : (3,) ndarray
        Unit axis of the cone, from the apex into the corridor, LVLH.
    half_angle_deg : float
        Half-angle of the cone, deg.

    Returns
    -------
    (K+1,) ndarray, (K+1,) ndarray
        The angle beyond the half-angle, deg, and the distance to the cone's surface, m (r sin of that
        angle, or r once the apex is the nearest point of the cone); both 0 inside the cone.
    """
    r = np.linalg.norm(position_lvlh_m, axis=1)
    axial = position_lvlh_m @ corridor_axis
    lateral = np.linalg.norm(position_lvlh_m - np.outer(axial, corridor_axis), axis=1)
    excess_deg = np.maximum(np.degrees(np.arctan2(lateral, axial)) - half_angle_deg, 0.0)
    excess_m = np.where(excess_deg < 90.0, r * np.sin(np.radians(np.minimum(excess_deg, 90.0))), r)
    return excess_deg, excess_m
