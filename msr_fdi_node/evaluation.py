"""What an FDI status sequence achieved against the injected fault: the ``fdi`` result of a run.

One function serves the graph (statuses read back from the bag), the in-process runner and
the campaigns, so a detection time means the same thing everywhere.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from msr_common.scenario import Fault


def evaluate(
    t_s: ArrayLike,
    residual_norm: ArrayLike,
    armed: ArrayLike,
    detected: ArrayLike,
    isolated_thruster: ArrayLike,
    threshold: float,
    fault: Fault | None,
) -> dict[str, Any]:
    """Detection, isolation and false alarm of one run.

    Parameters
    ----------
    t_s : (K,) status times (the NAV publication instants t_k), s.
    residual_norm : (K,) ‖r(k)‖, m; NaN for rejected samples.
    armed : (K,) the decision test was active (start-up transient over).
    detected : (K,) latched declaration of (32).
    isolated_thruster : (K,) latched confirmed thruster, 0 none.
    threshold : J_T, m.
    fault : the injected fault, or None.

    Returns
    -------
    dict with ``detected``, ``detection_time_s`` and ``isolation_time_s`` (from the onset, None when
    none), ``isolated_thruster`` (1..8 or None), ``correct`` (None without a fault), ``false_alarm``
    (a declaration before the onset, or any in a fault-free run), ``threshold`` and
    ``max_fault_free_norm`` (largest armed ‖r‖ before the onset, the whole run without a fault).
    """
    t = np.asarray(t_s, dtype=float)
    norm = np.asarray(residual_norm, dtype=float)
    arm = np.asarray(armed, dtype=bool)
    det = np.asarray(detected, dtype=bool)
    iso = np.asarray(isolated_thruster, dtype=int)
    onset = math.inf if fault is None else fault.onset_s
    before = (t < onset - 1e-9) & arm & np.isfinite(norm)
    max_ff = float(norm[before].max()) if before.any() else None
    first_det = int(np.argmax(det)) if det.any() else None
    false_alarm = first_det is not None and t[first_det] < onset - 1e-9
    detection_time = None
    isolation_time = None
    isolated = None
    if first_det is not None and not false_alarm:
        detection_time = round(float(t[first_det] - onset), 9)  # stamps are whole nanoseconds
    if iso.any():
        first_iso = int(np.argmax(iso != 0))
        isolated = int(iso[first_iso])
        if not false_alarm:
            isolation_time = round(float(t[first_iso] - onset), 9)
    correct = None if fault is None else (isolated == fault.thruster and not false_alarm)
    return {
        "detected": first_det is not None,
        "detection_time_s": detection_time,
        "isolation_time_s": isolation_time,
        "isolated_thruster": isolated,
        "correct": correct,
        "false_alarm": bool(false_alarm),
        "threshold": float(threshold),
        "max_fault_free_norm": max_ff,
    }
