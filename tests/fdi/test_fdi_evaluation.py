"""The ``fdi`` result of a run, on hand-made status sequences."""

from __future__ import annotations

import math

import numpy as np

from msr_common.samples import FdiTrace
from msr_common.scenario import Fault, FaultType
from msr_fdi_node.evaluation import evaluate, max_active_norm

FAULT = Fault(thruster=3, type=FaultType.STUCK_OPEN, onset_s=10.0, duration_s=5.0)
T = np.round(np.arange(0, 200) * 0.1, 9)


def _trace(declare_at: float | None, isolate_at: float | None, thruster: int = 3) -> FdiTrace:
    k = T.size
    norm = np.where(T < 10.0, 0.004, 0.02)
    norm[T == 9.5] = 0.006  # largest armed fault-free sample
    norm[T < 3.0] = 0.5  # start-up transient, not armed
    isolated = np.zeros(k, int) if isolate_at is None else np.where(T >= isolate_at - 1e-9, thruster, 0)
    return FdiTrace(
        t_s=T,
        residual=np.zeros((k, 3)),
        residual_norm=norm,
        threshold=np.full(k, 0.01),
        armed=T >= 3.0,
        detected=np.zeros(k, bool) if declare_at is None else T >= declare_at - 1e-9,
        sigma=np.zeros((k, 3), int),
        candidate=None,
        isolated_thruster=isolated,
        confirmed=isolated != 0,
        correlations=np.zeros((k, 8)),
        validity=np.zeros(k, int),
    )


def _run(declare_at: float | None, isolate_at: float | None, thruster: int = 3, fault: Fault | None = FAULT):
    return evaluate(_trace(declare_at, isolate_at, thruster), fault).as_dict()


def test_detection_and_isolation_times_are_counted_from_the_onset() -> None:
    r = _run(11.1, 12.3)
    assert r == {
        "detected": True,
        "detection_time_s": 1.1,
        "isolation_time_s": 2.3,
        "isolated_thruster": 3,
        "correct": True,
        "false_alarm": False,
        "threshold": 0.01,
        "max_fault_free_norm": 0.006,
    }


def test_wrong_thruster_and_missed_fault() -> None:
    assert _run(11.0, 12.0, thruster=5)["correct"] is False
    missed = _run(None, None)
    assert missed["detected"] is False and missed["correct"] is False
    assert missed["detection_time_s"] is None and missed["isolated_thruster"] is None


def test_a_declaration_before_the_onset_is_a_false_alarm_and_no_detection() -> None:
    r = _run(8.0, 9.0)
    assert r["false_alarm"] is True and r["detection_time_s"] is None and r["correct"] is False


def test_fault_free_runs_have_no_correctness_and_any_declaration_is_false() -> None:
    quiet = _run(None, None, fault=None)
    assert quiet["correct"] is None and quiet["false_alarm"] is False
    assert math.isclose(quiet["max_fault_free_norm"], 0.02)  # the whole run counts without a fault
    assert _run(15.0, None, fault=None)["false_alarm"] is True


def test_the_largest_armed_norm_while_the_fault_is_active() -> None:
    trace = _trace(11.1, 12.3)
    trace.residual_norm[T == 14.9] = 0.03  # the last sample before the end at 15 s
    trace.residual_norm[T == 15.0] = 0.05  # the fault is over
    assert max_active_norm(trace, FAULT) == 0.03
    assert max_active_norm(trace, None) is None
