"""The paper scheme's compiled replay (Fdi.replay) equals Fdi.step called once per sample, bit for bit.

Each case runs one Fdi through ``replay`` and another, built alike, through ``step`` sample by sample as the
FDI node does (the records of the same columns, each with its matched command), and compares every column of
the two traces byte for byte, then the state they leave (the next statuses and the internal state).
"""

from __future__ import annotations

import dataclasses
import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from fdi_state import snapshot

from msr_common.columns import CommandColumns, NavColumns
from msr_common.samples import FdiTrace
from msr_common.scenario import Scenario, load_scenario
from msr_fdi_node.design import cached_design, design_inputs
from msr_fdi_node.fdi import Fdi
from msr_fdi_node.gate import COMMAND_HISTORY, match_stamps, stamps_ns
from msr_fdi_node.isolation import KEY_EPOCH
from msr_fdi_node.validity import Validity
from msr_orchestrator.studies.fast_path import Flight, fly, replay_fdi

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
SHORT = ["time.duration_s=300", "fault.onset_s=150"]

RULES = {
    "vote": {"isolation": "correlation", "combination": "vote"},
    "smallest": {"isolation": "correlation", "combination": "smallest"},
    "single_3": {"isolation": "correlation", "combination": "single", "single_residual": 3},
    "direction": {"isolation": "direction"},
}
"""Every isolation rule of ``fdi.isolation`` and every combination of the correlation rule (33)."""


@cache
def _flight(name: str) -> Flight:
    overrides = SHORT[:1] if name == "fault_free" else SHORT
    return fly(load_scenario(SCENARIOS / f"{name}.yaml", overrides=overrides))


def _fdi(scenario: Scenario, settings: dict[str, object], **options: object) -> Fdi:
    return Fdi(scenario.fdi.model_copy(update=settings), cached_design(design_inputs(scenario)), **options)


def _pairs(nav: NavColumns, command: CommandColumns) -> np.ndarray:
    return match_stamps(stamps_ns(nav.measurement_t_s), stamps_ns(command.t_s), COMMAND_HISTORY)


def _stepped(fdi: Fdi, nav: NavColumns, command: CommandColumns, matched: np.ndarray) -> FdiTrace:
    """The trace of ``fdi.step`` on each record, as the FDI node and the fast path's fallback call it."""
    statuses = [fdi.step(nav.sample(i), None if j < 0 else command.sample(j)) for i, j in enumerate(matched)]
    return FdiTrace.from_samples(statuses, nav.t_s[: len(matched)])


def _assert_identical(got: FdiTrace, expected: FdiTrace) -> None:
    """Every column, including the record-only ones, with the same dtype, shape and bytes."""
    for field in dataclasses.fields(FdiTrace):
        a, b = getattr(got, field.name), getattr(expected, field.name)
        assert a is not None and b is not None, field.name
        assert (a.dtype, a.shape) == (b.dtype, b.shape), field.name
        assert a.tobytes() == b.tobytes(), f"{field.name} differs first at row {np.flatnonzero(a != b)[:1]}"


def _assert_same_state(replayed: Fdi, stepped: Fdi) -> None:
    """The same internal state, the isolation rule's arrays included."""
    for x, y in zip(snapshot(replayed), snapshot(stepped), strict=True):
        assert np.array_equal(x, y, equal_nan=True)
    for x, y in zip(replayed.rule.arguments, stepped.rule.arguments, strict=True):
        if isinstance(x, np.ndarray) and x.dtype == np.int64:  # the direction rule's key: which window, then state
            x, y = x[KEY_EPOCH:], y[KEY_EPOCH:]
        assert np.array_equal(x, y, equal_nan=True)
    assert np.array_equal(replayed.correlations, stepped.correlations)
    assert np.array_equal(replayed.isolation_time_s, stepped.isolation_time_s, equal_nan=True)


def _compare(make: object, nav: NavColumns, command: CommandColumns, matched: np.ndarray) -> FdiTrace:
    """Replay and step all pairs but the last, compare; then both step the last pair, compare. The replay's trace."""
    replayed, stepped = make(), make()
    head = matched[:-1]
    got = replayed.replay(nav, command, head)
    _assert_identical(got, _stepped(stepped, nav, command, head))
    _assert_same_state(replayed, stepped)
    k, j = len(head), matched[-1]
    last = [fdi.step(nav.sample(k), None if j < 0 else command.sample(j)) for fdi in (replayed, stepped)]
    assert vars(last[0]).keys() == vars(last[1]).keys()
    for name, value in vars(last[0]).items():
        assert np.array_equal(value, vars(last[1])[name], equal_nan=True), name
    _assert_same_state(replayed, stepped)
    return got


@pytest.mark.parametrize("rule", list(RULES))
@pytest.mark.parametrize("name", ["fault_free", "stuck_open", "stuck_closed", "loss_of_efficiency"])
def test_replay_of_a_flight_is_the_stepped_trace_bit_for_bit(name: str, rule: str) -> None:
    flight = _flight(name)
    sc = flight.scenario
    # (32) does not see this loss (ψ = 0.5 of thruster 6) in 150 s (max ‖r‖ 0.010 m < J_T): a lower J_T, so
    # that isolation runs in this flight too
    threshold = 0.0095 if name == "loss_of_efficiency" else None
    make = lambda: _fdi(sc, RULES[rule], threshold_m=threshold)  # noqa: E731
    trace = _compare(make, flight.nav, flight.command, _pairs(flight.nav, flight.command))
    assert len(trace) == len(flight.nav) - 1  # all but the last, which both then step
    assert trace.validity[0] == int(Validity.REJECTED_NAV_INVALID) and (trace.validity[1:] == 0).all()  # latency
    if sc.fault is None:
        assert not trace.detected.any()
        return
    assert trace.detected[-1] and (trace.candidate[trace.detected] != 0).any()  # isolation ran
    if threshold is None:
        assert sc.fault.onset_s < trace.detection_time_s[-1] < 300.0


@pytest.mark.parametrize(
    ("settings", "options"),
    [
        ({"window_samples": 5, "confirmation_samples": 1, "min_rate": 0.05}, {}),
        ({"combination": "vote", "min_rate": 0.02}, {"window_from_detection": True, "recompute_every": 7}),
        ({"isolation": "direction"}, {"window_from_detection": True, "recompute_every": 3}),
        ({"isolation": "direction", "window_samples": 60, "min_rate": 0.01}, {"arming_s": 1.0}),
    ],
)
def test_replay_honours_every_option(settings: dict[str, object], options: dict[str, object]) -> None:
    flight = _flight("stuck_open")
    make = lambda: _fdi(flight.scenario, settings, **options)  # noqa: E731
    trace = _compare(make, flight.nav, flight.command, _pairs(flight.nav, flight.command))
    assert trace.isolated_thruster[-1] != 0  # confirmation (34) ran


def test_replay_with_a_false_alarm_threshold_isolates_in_a_fault_free_flight() -> None:
    flight = _flight("fault_free")
    sc = flight.scenario
    make = lambda: _fdi(sc, {}, threshold_m=0.1 * sc.fdi.threshold_m)  # noqa: E731
    trace = _compare(make, flight.nav, flight.command, _pairs(flight.nav, flight.command))
    assert trace.detected[-1] and (trace.sigma[-1] != 0).all()


def _rows(columns: object, order: np.ndarray) -> object:
    """``columns`` (a dataclass of arrays) with its rows in ``order`` (copies, so they can be spoilt)."""
    return type(columns)(**{f.name: getattr(columns, f.name)[order].copy() for f in dataclasses.fields(columns)})


def _spoilt_sequence() -> tuple[NavColumns, CommandColumns, np.ndarray, dict[int, Validity]]:
    """400 NAV samples of the stuck-open flight around its declaration, spoilt by hand; each spoilt row's code.

    The commands are the flight's; each NAV sample is paired with the one stamped at its measurement instant.
    """
    flight = _flight("stuck_open")
    first = int(np.searchsorted(flight.nav.t_s, flight.scenario.fault.onset_s)) - 200
    order = np.arange(first, first + 400)
    # row 150 twice, then row 140 (a duplicate, then out of order), rows 151-157 and 300-369 never come
    order = np.concatenate([order[:151], order[150:151], order[140:141], order[158:300], order[370:]])
    nav, command = _rows(flight.nav, order), _rows(flight.command, np.arange(len(flight.command)))
    by_stamp = {int(s): j for j, s in enumerate(stamps_ns(command.t_s))}
    matched = np.array([by_stamp.get(int(s), -1) for s in stamps_ns(nav.measurement_t_s)], dtype=np.int64)
    nan3 = np.array([np.nan, 0.0, 0.0])
    expected = {}

    def spoil(k: int, code: Validity) -> None:
        expected[k] = code

    nav.lidar_position_m[20] = nan3
    spoil(20, Validity.REJECTED_NONFINITE)
    nav.q_chaser[30, 2] = np.inf
    spoil(30, Validity.REJECTED_NONFINITE)
    nav.q_target[40] = 0.0
    spoil(40, Validity.REJECTED_NONFINITE)
    nav.measurement_t_s[50] = np.nan
    spoil(50, Validity.REJECTED_NONFINITE)
    nav.valid[60] = False
    nav.lidar_position_m[60] = nan3  # the flag is checked first
    spoil(60, Validity.REJECTED_NAV_INVALID)
    matched[70] = -1
    spoil(70, Validity.NO_COMMAND)
    matched[80] = matched[79]  # a command stamped at another instant
    spoil(80, Validity.NO_COMMAND)
    command.open_rates[matched[90], 4] = np.nan
    spoil(90, Validity.REJECTED_NONFINITE)
    nav.t_s[95] = np.inf
    spoil(95, Validity.REJECTED_NONFINITE)
    spoil(151, Validity.REJECTED_DUPLICATE)  # the rows 150, 150 again, then 140: the order of arrival
    spoil(152, Validity.REJECTED_OUT_OF_ORDER)
    spoil(153, Validity.MISSING_PREVIOUS)  # rows 151..157 never came: propagated open loop
    spoil(153 + 142, Validity.MISSING_PREVIOUS)  # 70 rows missing: more than max_gap_samples, re-initialised
    return nav, command, matched, expected


@pytest.mark.parametrize("rule", ["vote", "direction"])
def test_replay_of_rejected_and_missing_samples_is_the_stepped_trace(rule: str) -> None:
    nav, command, matched, expected = _spoilt_sequence()
    sc = _flight("stuck_open").scenario
    trace = _compare(lambda: _fdi(sc, RULES[rule], arming_s=2.0), nav, command, matched)
    for k, code in expected.items():
        assert trace.validity[k] == int(code), k
    rejected = [k for k, code in expected.items() if code != Validity.MISSING_PREVIOUS]
    assert np.isnan(trace.residual_norm[rejected]).all() and np.isnan(trace.residual[rejected]).all()
    assert trace.detected[-1] and trace.isolated_thruster[-1] != 0


def test_stepping_after_a_replay_continues_the_stepped_run() -> None:
    flight = _flight("stuck_open")
    nav, command = flight.nav, flight.command
    matched = _pairs(nav, command)
    onset = int(np.searchsorted(nav.t_s, flight.scenario.fault.onset_s))
    whole = _stepped(_fdi(flight.scenario, {}), nav, command, matched)
    for half in (onset, onset + 15, onset + 300):  # before the declaration, while confirming, after
        fdi = _fdi(flight.scenario, {})
        head = fdi.replay(nav, command, matched[:half])
        for i in range(half, len(matched)):
            j = matched[i]
            status = fdi.step(nav.sample(i), None if j < 0 else command.sample(j))
            expected = whole.sample(i)
            for name, value in vars(status).items():
                assert np.array_equal(value, getattr(expected, name), equal_nan=True), (i, name)
        assert np.array_equal(head.residual, whole.residual[:half], equal_nan=True)


def test_the_fast_path_replays_the_paper_scheme_through_its_compiled_loop() -> None:
    flight = _flight("stuck_open")
    fdi = _fdi(flight.scenario, {})
    run = replay_fdi(flight, fdi)
    expected = _stepped(_fdi(flight.scenario, {}), flight.nav, flight.command, _pairs(flight.nav, flight.command))
    _assert_identical(run.trace, expected)
    assert not math.isnan(fdi.isolation_time_s) and fdi.isolated == flight.scenario.fault.thruster


def test_replay_refuses_columns_the_records_could_not_be_made_of() -> None:
    flight = _flight("stuck_open")
    nav, command = flight.nav, flight.command
    matched = _pairs(nav, command)
    fdi = _fdi(flight.scenario, {})
    narrow = dataclasses.replace(command, open_rates=command.open_rates[:, :7])
    with pytest.raises(ValueError, match="open rates have shapes"):
        fdi.replay(nav, narrow, matched)
    with pytest.raises(ValueError, match="pairs for"):
        fdi.replay(_rows(nav, np.arange(10)), command, matched)
    beyond = matched.copy()
    beyond[5] = len(command)
    with pytest.raises(IndexError, match="outside"):
        fdi.replay(nav, command, beyond)
    assert math.isnan(fdi.gate.last_t_s)  # refused before any sample was processed
