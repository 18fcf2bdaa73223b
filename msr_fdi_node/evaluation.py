"""What an FDI status sequence achieved against the injected fault: the ``fdi`` result of a run.

One function serves the graph (statuses read back from the bag), the in-process runner and
the campaigns, so a detection time means the same thing everywhere.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from msr_common.samples import DETECTED_BY_SEQUENTIAL, DETECTED_BY_THRESHOLD, Array, FdiTrace
from msr_common.scenario import Fault, FaultType
from msr_common.wire import FAULT_TYPES

EPS_S = 1e-9
"""Slack on time comparisons, s: stamps are whole nanoseconds."""

DETECTED_BY = {DETECTED_BY_THRESHOLD: "threshold", DETECTED_BY_SEQUENTIAL: "sequential"}
""":attr:`FdiResult.detected_by` of each ``FdiSample.detected_by`` code."""

MAGNITUDE_OF = {
    FaultType.STUCK_OPEN: "c",
    FaultType.STUCK_AT: "c",
    FaultType.STUCK_CLOSED: "psi",
    FaultType.LOSS_OF_EFFICIENCY: "psi",
}
"""The parameter of eq. (30) each kind's magnitude is: c (delivered fraction) or ψ (lost fraction)."""


@dataclass(frozen=True)
class FdiResult:
    """Detection, isolation and false alarm of one run (``result.json``'s ``fdi``).

    A declaration (32, or a scheme's sequential test) counts as a detection only while the fault is
    active, at t in [onset, end) of the fault; before the onset it is a false alarm, at or after the end
    a late declaration (``detection_late``). The first confirmation counts as an isolation by the same
    rule, and only without a false alarm.

    Attributes
    ----------
    detected : bool
        A declaration happened, a false alarm or a late one included.
    detection_time_s, isolation_time_s : float or None
        First declaration and first confirmation (34), s after the onset; None when none, after a
        false alarm, or at or after the end of the fault.
    isolated_thruster : int or None
        The first confirmed thruster, 1..8.
    correct : bool or None
        The isolation counts (see above) and names the fault's thruster; None without a fault.
    false_alarm : bool
        A declaration before the onset, or any in a fault-free run.
    threshold : float or None
        J_T, m (None when the scheme has no threshold test (32)).
    max_fault_free_norm : float or None
        Largest armed ‖r‖ before the onset (the whole run without a fault), m.
    detection_late, isolation_late : bool
        The first declaration, or the first confirmation after a declaration that was no false alarm,
        came at or after the end of the fault (False without a fault).
    detected_by : str or None
        Which test made the first declaration: ``"threshold"`` (32) or ``"sequential"`` (the scheme's
        statistic); None without a declaration or when the scheme does not say.
    fault_kind : str or None
        Fault kind the scheme states first at or after the first confirmation (a :class:`FaultType`
        value); None when it states none.
    kind_correct : bool or None
        The estimated kind is the injected kind, strictly (stuck at c = 0.9 is not stuck open), and the
        isolation counts; None without a fault or without an estimated kind.
    magnitude : float or None
        Estimated c or ψ of eq. (30) when the kind is first stated (at the first confirmation when it
        never is), a fraction; None when none.
    magnitude_error : float or None
        |magnitude - true|, true = 1 for stuck open (c) and stuck closed (ψ) and the fault's value
        otherwise; None when the isolation does not count, nothing was estimated, or the estimated
        kind is of the other parameter (c against ψ: the difference would mean nothing).
    onset_error_s : float or None
        Onset estimated at the first confirmation minus the true onset, s; None when the isolation
        does not count or no onset was estimated.
    max_fault_free_statistic : float or None
        Largest armed finite sequential statistic before the onset (the whole run without a fault), in
        the statistic's unit; None when the scheme has none.
    fault_free_s : float
        Armed time before the onset, or before the first false alarm if earlier (the end of the run
        without a fault): the exposure of the run to false alarms, s.
    statistic_threshold : float or None
        The scheme's sequential threshold (the GLR's h); None when it has none.
    kind_time_s : float or None
        When the kind was first stated at or after the confirmation, s after the onset (a scheme may
        confirm the thruster before it can tell the kind); None without a counted isolation or a kind.
    """

    detected: bool
    detection_time_s: float | None
    isolation_time_s: float | None
    isolated_thruster: int | None
    correct: bool | None
    false_alarm: bool
    threshold: float | None
    max_fault_free_norm: float | None
    detection_late: bool
    isolation_late: bool
    detected_by: str | None
    fault_kind: str | None
    kind_correct: bool | None
    magnitude: float | None
    magnitude_error: float | None
    onset_error_s: float | None
    max_fault_free_statistic: float | None
    fault_free_s: float
    statistic_threshold: float | None = None
    kind_time_s: float | None = None

    def as_dict(self) -> dict[str, Any]:
        """The result as ``result.json`` and ``--json`` write it (these keys, in this order)."""
        return asdict(self)


def _finite_max(x: Array, mask: np.ndarray) -> float | None:
    """Largest finite ``x`` where ``mask``, or None when there is none."""
    keep = mask & np.isfinite(x)
    return float(x[keep].max()) if keep.any() else None


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def armed_time_s(trace: FdiTrace, until_s: float) -> float:
    """Time the decision test was armed before ``until_s``, s.

    Each armed status stands for the interval to the next status (clipped at ``until_s``); the last
    status of the trace is the end of the run and stands for none.
    """
    t = trace.t_s
    spans = np.clip(np.minimum(t[1:], until_s) - t[:-1], 0.0, None)
    return round(float(spans[trace.armed[:-1]].sum()), 9)  # stamps are whole nanoseconds


def evaluate(trace: FdiTrace, fault: Fault | None) -> FdiResult:
    """Detection, isolation and false alarm of the run whose statuses are ``trace``, against ``fault``.

    Reads ``t_s``, ``residual_norm``, ``statistic``, ``armed``, ``detected``, ``detected_by``,
    ``isolated_thruster``, ``fault_kind``, ``magnitude``, ``onset_estimate_s`` and the last
    ``threshold`` of ``trace`` (K >= 1 statuses); ``fault`` is the injected fault, or None. The
    counting rules are those of :class:`FdiResult`.
    """
    t, det, iso = trace.t_s, trace.detected, trace.isolated_thruster
    onset = math.inf if fault is None else fault.onset_s
    end = math.inf if fault is None else fault.end_s
    before = (t < onset - EPS_S) & trace.armed
    first_det = int(np.argmax(det)) if det.any() else None
    t_det = math.inf if first_det is None else float(t[first_det])
    false_alarm = t_det < onset - EPS_S
    detection_late = first_det is not None and t_det >= end - EPS_S
    detection_time = None
    if first_det is not None and not false_alarm and not detection_late:
        detection_time = round(t_det - onset, 9)  # stamps are whole nanoseconds
    first_iso = int(np.argmax(iso != 0)) if iso.any() else None
    t_iso = math.inf if first_iso is None else float(t[first_iso])
    isolation_counts = not false_alarm and onset - EPS_S <= t_iso < end - EPS_S
    isolated = kind = magnitude = None
    onset_estimate = math.nan
    kind_time = None
    if first_iso is not None:
        isolated = int(iso[first_iso])
        stated = np.flatnonzero(trace.fault_kind[first_iso:] != 0)
        at = first_iso + int(stated[0]) if stated.size else first_iso  # the kind is stated at or after it
        code = int(trace.fault_kind[at])
        kind = FAULT_TYPES[code].value if code in FAULT_TYPES else None
        magnitude = _finite(float(trace.magnitude[at]))
        onset_estimate = float(trace.onset_estimate_s[at])
        if kind is not None and isolation_counts:
            kind_time = round(float(t[at]) - onset, 9)
    kind_correct = magnitude_error = onset_error = None
    if fault is not None and kind is not None:
        kind_correct = isolation_counts and kind == fault.type
    if fault is not None and isolation_counts:
        if magnitude is not None and (kind is None or MAGNITUDE_OF[FaultType(kind)] == MAGNITUDE_OF[fault.type]):
            true = 1.0 if fault.value is None else fault.value  # stuck open: c = 1; stuck closed: ψ = 1
            magnitude_error = abs(magnitude - true)
        if math.isfinite(onset_estimate):
            onset_error = round(onset_estimate - onset, 9)
    by = None if first_det is None else DETECTED_BY.get(int(trace.detected_by[first_det]))
    return FdiResult(
        detected=first_det is not None,
        detection_time_s=detection_time,
        isolation_time_s=round(t_iso - onset, 9) if isolation_counts else None,
        isolated_thruster=isolated,
        correct=None if fault is None else (isolation_counts and isolated == fault.thruster),
        false_alarm=bool(false_alarm),
        threshold=_finite(float(trace.threshold[-1])),
        max_fault_free_norm=_finite_max(trace.residual_norm, before),
        detection_late=bool(detection_late),
        isolation_late=bool(fault is not None and not false_alarm and first_iso is not None and t_iso >= end - EPS_S),
        detected_by=by,
        fault_kind=kind,
        kind_correct=kind_correct,
        magnitude=magnitude,
        magnitude_error=magnitude_error,
        onset_error_s=onset_error,
        max_fault_free_statistic=_finite_max(trace.statistic, before),
        fault_free_s=armed_time_s(trace, min(onset, t_det)),
        statistic_threshold=_finite(float(trace.statistic_threshold[-1])),
        kind_time_s=kind_time,
    )


def _active(trace: FdiTrace, fault: Fault) -> np.ndarray:
    t = trace.t_s
    return (t >= fault.onset_s - EPS_S) & (t < fault.end_s - EPS_S) & trace.armed


def max_active_norm(trace: FdiTrace, fault: Fault | None) -> float | None:
    """Largest armed ‖r‖ while ``fault`` is active (the campaigns' ``max_fault_norm``), m; None without a fault
    or without an armed finite ‖r‖ in its window."""
    return None if fault is None else _finite_max(trace.residual_norm, _active(trace, fault))


def max_active_statistic(trace: FdiTrace, fault: Fault | None) -> float | None:
    """Largest armed sequential statistic while ``fault`` is active (the campaigns' ``max_fault_statistic``),
    in its unit; None without a fault or without an armed finite statistic in its window."""
    return None if fault is None else _finite_max(trace.statistic, _active(trace, fault))


def commanded_impulse_ns(command_t_s: Array, on_times_s: Array, fault: Fault | None, thrust_n: float) -> float | None:
    """Impulse the faulty thruster was commanded to deliver while ``fault`` was active, N s.

    What a deficit fault (stuck closed, loss of efficiency) can take away: it removes ψ times this.

    Parameters
    ----------
    command_t_s : (K,) ndarray
        Stamps of the commands, s; each acts over its control period from its stamp.
    on_times_s : (K, 8) ndarray
        Pulse on-times of each command, s.
    fault : Fault or None
        The injected fault; None gives None.
    thrust_n : float
        Thrust of a thruster fully open, N.
    """
    if fault is None:
        return None
    active = (command_t_s >= fault.onset_s - EPS_S) & (command_t_s < fault.end_s - EPS_S)
    return round(float(on_times_s[active, fault.thruster - 1].sum() * thrust_n), 9)  # no float noise in the table
