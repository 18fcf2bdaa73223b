"""The ``fdi`` result of a run, on hand-made status sequences, and the rates' confidence bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from msr_common.samples import FdiTrace
from msr_common.scenario import Fault, FaultType
from msr_common.wire import FAULT_TYPE_CODES
from msr_fdi_node.evaluation import commanded_impulse_ns, evaluate, max_active_norm, max_active_statistic
from msr_fdi_node.rates import detection_rate, false_alarm_rate

FAULT = Fault(thruster=3, type=FaultType.STUCK_OPEN, onset_s=10.0, duration_s=5.0)
T = np.round(np.arange(0, 200) * 0.1, 9)


def _from(at: float | None) -> np.ndarray:
    """True from ``at`` on (never for None)."""
    return np.zeros(T.size, bool) if at is None else T >= at - 1e-9


def _trace(declare_at: float | None, isolate_at: float | None, thruster: int = 3, **columns) -> FdiTrace:
    """Statuses every 0.1 s over 20 s, armed from 3 s, ‖r‖ 0.004 m before 10 s and 0.02 m after; ``columns``
    replace the others (the sequential statistic, the kind, magnitude and onset estimates)."""
    k = T.size
    norm = np.where(T < 10.0, 0.004, 0.02)
    norm[T == 9.5] = 0.006  # largest armed fault-free sample
    norm[T < 3.0] = 0.5  # start-up transient, not armed
    isolated = np.where(_from(isolate_at), thruster, 0)
    fields = {
        "t_s": T,
        "residual": np.zeros((k, 3)),
        "residual_norm": norm,
        "threshold": np.full(k, 0.01),
        "armed": T >= 3.0,
        "detected": _from(declare_at),
        "sigma": np.zeros((k, 3), int),
        "candidate": None,
        "isolated_thruster": isolated,
        "confirmed": isolated != 0,
        "correlations": np.zeros((k, 8)),
        "validity": np.zeros(k, int),
        "statistic": np.full(k, math.nan),
        "statistic_threshold": np.full(k, math.nan),
        "detected_by": np.where(_from(declare_at), 1, 0),
        "fault_kind": np.zeros(k, int),
        "magnitude": np.full(k, math.nan),
        "onset_estimate_s": np.full(k, math.nan),
        "excess_scores": np.zeros((k, 8)),
        "deficit_scores": np.zeros((k, 8)),
    }
    return FdiTrace(**(fields | columns))


def _run(declare_at: float | None, isolate_at: float | None, thruster: int = 3, fault: Fault | None = FAULT, **columns):
    return evaluate(_trace(declare_at, isolate_at, thruster, **columns), fault).as_dict()


def _estimates(kind: FaultType, magnitude: float, onset_s: float, isolate_at: float) -> dict[str, np.ndarray]:
    """A scheme's kind, magnitude and onset estimates: these at the isolation instant, other ones after it."""
    at = np.isclose(T, isolate_at)
    after = T > isolate_at + 1e-9
    return {
        "fault_kind": np.where(at, FAULT_TYPE_CODES[kind], np.where(after, FAULT_TYPE_CODES[FaultType.STUCK_AT], 0)),
        "magnitude": np.where(at, magnitude, np.where(after, 0.123, math.nan)),
        "onset_estimate_s": np.where(at, onset_s, np.where(after, 3.0, math.nan)),
    }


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
        "detection_late": False,
        "isolation_late": False,
        "detected_by": "threshold",
        "fault_kind": None,
        "kind_correct": None,
        "magnitude": None,
        "magnitude_error": None,
        "onset_error_s": None,
        "max_fault_free_statistic": None,
        "fault_free_s": 7.0,  # armed from 3 s to the onset at 10 s
        "statistic_threshold": None,  # the paper's scheme has no sequential test
        "kind_time_s": None,
    }


def test_wrong_thruster_and_missed_fault() -> None:
    assert _run(11.0, 12.0, thruster=5)["correct"] is False
    missed = _run(None, None)
    assert missed["detected"] is False and missed["correct"] is False
    assert missed["detection_time_s"] is None and missed["isolated_thruster"] is None
    assert missed["detected_by"] is None and missed["detection_late"] is False


def test_a_declaration_before_the_onset_is_a_false_alarm_and_no_detection() -> None:
    r = _run(8.0, 9.0)
    assert r["false_alarm"] is True and r["detection_time_s"] is None and r["correct"] is False
    assert r["isolation_time_s"] is None and r["isolation_late"] is False
    assert r["fault_free_s"] == 5.0  # the exposure ends at the false alarm, 8 s, not at the onset


def test_fault_free_runs_have_no_correctness_and_any_declaration_is_false() -> None:
    quiet = _run(None, None, fault=None)
    assert quiet["correct"] is None and quiet["false_alarm"] is False and quiet["kind_correct"] is None
    assert math.isclose(quiet["max_fault_free_norm"], 0.02)  # the whole run counts without a fault
    assert quiet["fault_free_s"] == 16.9  # armed from 3 s; the last status, at 19.9 s, ends the run
    alarm = _run(15.0, None, fault=None)
    assert alarm["false_alarm"] is True and alarm["detection_late"] is False and alarm["fault_free_s"] == 12.0


@pytest.mark.parametrize(
    ("declare_at", "isolate_at", "detection", "detection_late", "isolation", "isolation_late"),
    [
        (14.9, 14.9, 4.9, False, 4.9, False),  # the last sample of the fault [10, 15) still counts
        (14.9, 15.0, 4.9, False, None, True),  # confirmed as the fault ends: no isolation
        (15.0, 16.0, None, True, None, True),  # declared at the end: a declaration, no detection
        (18.0, None, None, True, None, False),
    ],
)
def test_only_a_declaration_while_the_fault_is_active_is_a_detection(
    declare_at: float, isolate_at: float | None, detection, detection_late, isolation, isolation_late
) -> None:
    r = _run(declare_at, isolate_at)
    assert r["detected"] is True and r["false_alarm"] is False
    assert (r["detection_time_s"], r["detection_late"]) == (detection, detection_late)
    assert (r["isolation_time_s"], r["isolation_late"]) == (isolation, isolation_late)
    assert r["correct"] is (isolation is not None)
    if isolate_at is not None:
        assert r["isolated_thruster"] == 3  # the confirmation is still reported, it just does not count


def test_which_test_declared_is_read_at_the_first_declaration() -> None:
    later_threshold = np.where(_from(11.1), 2, 0) - np.where(_from(12.0), 1, 0)  # 2 at 11.1 s, 1 from 12 s
    assert _run(11.1, 12.3, detected_by=later_threshold)["detected_by"] == "sequential"
    assert _run(11.1, 12.3)["detected_by"] == "threshold"
    assert _run(11.1, 12.3, detected_by=np.zeros(T.size, int))["detected_by"] is None  # the scheme does not say


def test_kind_magnitude_and_onset_are_read_at_the_first_confirmation() -> None:
    fault = Fault(thruster=3, type=FaultType.STUCK_AT, value=0.5, onset_s=10.0, duration_s=5.0)
    r = _run(11.1, 12.3, fault=fault, **_estimates(FaultType.STUCK_AT, 0.45, 10.2, 12.3))
    assert (r["fault_kind"], r["kind_correct"], r["magnitude"]) == ("stuck_at", True, 0.45)
    assert math.isclose(r["magnitude_error"], 0.05) and r["onset_error_s"] == 0.2
    assert r["kind_time_s"] == 2.3


def test_a_kind_stated_after_the_confirmation_is_read_when_first_stated() -> None:
    """A scheme may confirm the thruster before it can tell the kind (the GLR waits for ψ̂ to settle)."""
    fault = Fault(thruster=3, type=FaultType.STUCK_CLOSED, onset_s=10.0, duration_s=5.0)
    columns = _estimates(FaultType.STUCK_CLOSED, 0.97, 10.1, 13.0)
    columns["fault_kind"] = np.where(T >= 13.0 - 1e-9, columns["fault_kind"], 0)
    columns["magnitude"] = np.where(T < 13.0 - 1e-9, 0.52, columns["magnitude"])  # ψ̂ still unsettled
    r = _run(11.1, 12.3, fault=fault, **columns)
    assert (r["isolation_time_s"], r["kind_time_s"], r["fault_kind"]) == (2.3, 3.0, "stuck_closed")
    assert r["kind_correct"] is True and math.isclose(r["magnitude_error"], 0.03)


@pytest.mark.parametrize(
    ("injected", "value", "estimated", "magnitude", "error"),
    [
        (FaultType.STUCK_OPEN, None, FaultType.STUCK_OPEN, 1.0, 0.0),
        (FaultType.STUCK_OPEN, None, FaultType.STUCK_AT, 0.95, 0.05),  # strict: nearly open is not open
        (FaultType.STUCK_CLOSED, None, FaultType.LOSS_OF_EFFICIENCY, 0.8, 0.2),  # ψ against ψ = 1
        (FaultType.LOSS_OF_EFFICIENCY, 0.5, FaultType.LOSS_OF_EFFICIENCY, 0.4, 0.1),
        (FaultType.STUCK_OPEN, None, FaultType.LOSS_OF_EFFICIENCY, 0.3, None),  # ψ against c: no error
    ],
)
def test_the_kind_is_right_only_when_equal_and_the_magnitude_is_compared_on_its_own_parameter(
    injected: FaultType, value: float | None, estimated: FaultType, magnitude: float, error: float | None
) -> None:
    fault = Fault(thruster=3, type=injected, value=value, onset_s=10.0, duration_s=5.0)
    r = _run(11.1, 12.3, fault=fault, **_estimates(estimated, magnitude, 10.0, 12.3))
    assert r["kind_correct"] is (estimated == injected)
    if error is None:
        assert r["magnitude_error"] is None
    else:
        assert r["magnitude_error"] == pytest.approx(error)


def test_a_right_kind_does_not_count_without_an_isolation_in_the_fault() -> None:
    late = _run(14.9, 15.5, **_estimates(FaultType.STUCK_OPEN, 1.0, 10.0, 15.5))
    assert late["fault_kind"] == "stuck_open" and late["kind_correct"] is False
    assert late["magnitude"] == 1.0 and late["magnitude_error"] is None and late["onset_error_s"] is None
    free = _run(15.0, 15.5, fault=None, **_estimates(FaultType.STUCK_OPEN, 1.0, 10.0, 15.5))
    assert free["fault_kind"] == "stuck_open" and free["kind_correct"] is None


def test_the_largest_sequential_statistic_is_armed_finite_and_before_the_onset() -> None:
    statistic = np.where(T < 10.0, 2.0, 30.0)
    statistic[T < 3.0] = 99.0  # not armed
    statistic[T == 7.0] = math.nan  # a rejected sample
    statistic[T == 8.0] = 4.0
    statistic[T == 14.9] = 40.0  # the last sample of the fault
    statistic[T == 15.0] = 50.0  # the fault is over
    trace = _trace(11.1, 12.3, statistic=statistic)
    assert evaluate(trace, FAULT).max_fault_free_statistic == 4.0
    assert evaluate(trace, None).max_fault_free_statistic == 50.0  # the whole armed run counts without a fault
    assert max_active_statistic(trace, FAULT) == 40.0 and max_active_statistic(trace, None) is None


def test_the_largest_armed_norm_while_the_fault_is_active() -> None:
    trace = _trace(11.1, 12.3)
    trace.residual_norm[T == 14.9] = 0.03  # the last sample before the end at 15 s
    trace.residual_norm[T == 15.0] = 0.05  # the fault is over
    assert max_active_norm(trace, FAULT) == 0.03
    assert max_active_norm(trace, None) is None


def test_the_commanded_impulse_counts_the_faulty_thrusters_on_times_while_the_fault_is_active() -> None:
    t = np.round(np.arange(90, 160) * 0.1, 9)  # commands from 9.0 s to 15.9 s
    on = np.zeros((t.size, 8))
    on[:, 2] = 0.01  # thruster 3: 10 ms every period
    on[:, 4] = 0.05  # thruster 5 is not the faulty one
    on[t == 9.9, 2] = 1.0  # before the onset
    on[t == 15.0, 2] = 1.0  # the fault is over
    assert commanded_impulse_ns(t, on, FAULT, 22.0) == pytest.approx(50 * 0.01 * 22.0)  # 50 periods in [10, 15)
    assert commanded_impulse_ns(t, on, None, 22.0) is None


@pytest.mark.parametrize(
    ("alarms", "hours", "rate", "upper"),
    [
        (0, 300.0, 0.0, 0.009986),  # chi2(0.95; 2) / 2 = 2.996 alarms: about 3 / T
        (3, 300.0, 0.01, 0.025846),  # chi2(0.95; 8) / 2 = 7.754 alarms
        (1, 1.0, 1.0, 4.7439),
    ],
)
def test_false_alarms_per_hour_have_the_exact_poisson_upper_bound(
    alarms: int, hours: float, rate: float, upper: float
) -> None:
    got = false_alarm_rate(alarms, hours)
    assert got[0] == rate and got[1] == pytest.approx(upper, rel=1e-4)
    assert false_alarm_rate(0, 300.0, confidence=0.99)[1] == pytest.approx(math.log(100) / 300.0)  # k = 0: -ln(1 - p)
    no_time = false_alarm_rate(0, 0.0)
    assert math.isnan(no_time[0]) and no_time[1] == math.inf


@pytest.mark.parametrize(
    ("detected", "runs", "lower"),
    [
        (120, 120, 0.05 ** (1 / 120)),  # every run: (1 - p)^(1/n) = 0.97534
        (0, 10, 0.0),
        (5, 10, 0.22244),
        (114, 160, 0.64786),
    ],
)
def test_detection_rates_have_the_clopper_pearson_lower_bound(detected: int, runs: int, lower: float) -> None:
    rate, got = detection_rate(detected, runs)
    assert rate == detected / runs and got == pytest.approx(lower, rel=1e-4)
