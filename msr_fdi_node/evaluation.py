"""What an FDI status sequence achieved against the injected fault: the ``fdi`` result of a run.

One function serves the graph (statuses read back from the bag), the in-process runner and
the campaigns, so a detection time means the same thing everywhere.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from msr_common.samples import FdiTrace
from msr_common.scenario import Fault

EPS_S = 1e-9
"""Slack on time comparisons, s: stamps are whole nanoseconds."""


@dataclass(frozen=True)
class FdiResult:
    """Detection, isolation and false alarm of one run (``result.json``'s ``fdi``).

    Attributes
    ----------
    detected : bool
        A declaration (32) happened, a false alarm included.
    detection_time_s, isolation_time_s : float or None
        First declaration and first confirmation (34), s after the onset; None when none, or after
        a false alarm.
    isolated_thruster : int or None
        The first confirmed thruster, 1..8.
    correct : bool or None
        The fault's thruster was isolated without a false alarm; None without a fault.
    false_alarm : bool
        A declaration before the onset, or any in a fault-free run.
    threshold : float
        J_T, m.
    max_fault_free_norm : float or None
        Largest armed ‖r‖ before the onset (the whole run without a fault), m.
    """

    detected: bool
    detection_time_s: float | None
    isolation_time_s: float | None
    isolated_thruster: int | None
    correct: bool | None
    false_alarm: bool
    threshold: float
    max_fault_free_norm: float | None

    def as_dict(self) -> dict[str, Any]:
        """The result as ``result.json`` and ``--json`` write it (these keys, in this order)."""
        return asdict(self)


def evaluate(trace: FdiTrace, fault: Fault | None) -> FdiResult:
    """Detection, isolation and false alarm of the run whose statuses are ``trace``, against ``fault``.

    Reads ``t_s``, ``residual_norm``, ``armed``, ``detected``, ``isolated_thruster`` and the last
    ``threshold`` of ``trace`` (K >= 1 statuses); ``fault`` is the injected fault, or None.
    """
    t, norm = trace.t_s, trace.residual_norm
    det, iso = trace.detected, trace.isolated_thruster
    onset = math.inf if fault is None else fault.onset_s
    before = (t < onset - EPS_S) & trace.armed & np.isfinite(norm)
    max_ff = float(norm[before].max()) if before.any() else None
    first_det = int(np.argmax(det)) if det.any() else None
    false_alarm = first_det is not None and t[first_det] < onset - EPS_S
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
    return FdiResult(
        detected=first_det is not None,
        detection_time_s=detection_time,
        isolation_time_s=isolation_time,
        isolated_thruster=isolated,
        correct=None if fault is None else (isolated == fault.thruster and not false_alarm),
        false_alarm=bool(false_alarm),
        threshold=float(trace.threshold[-1]),
        max_fault_free_norm=max_ff,
    )


def max_active_norm(trace: FdiTrace, fault: Fault | None) -> float | None:
    """Largest armed ‖r‖ while ``fault`` is active (the campaigns' ``max_fault_norm``), m; None without a fault
    or without an armed finite ‖r‖ in its window."""
    if fault is None:
        return None
    t, norm = trace.t_s, trace.residual_norm
    active = (t >= fault.onset_s - EPS_S) & (t < fault.end_s - EPS_S) & trace.armed & np.isfinite(norm)
    return float(norm[active].max()) if active.any() else None
