"""The GLR scheme's compiled replay equals the scheme stepped one sample at a time, as the FDI node steps it.

:meth:`GlrScheme.replay` runs :func:`msr_fdi_node.glr.glr_step` over a run's columns in one compiled loop;
:meth:`GlrScheme.step` calls the same kernel once per sample. Every column of the trace must be the same bit for
bit (NaN where NaN), on flights of each fault kind and on a hand-built sequence with every kind of rejected
sample, a gap and bookings that grow; and the scheme's state after the replay must be the state after the steps.
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from msr_common.columns import CommandColumns, NavColumns
from msr_common.samples import FdiTrace
from msr_common.scenario import load_scenario
from msr_common.wire import FAULT_TYPE_CODES
from msr_fdi_node.gate import COMMAND_HISTORY, match_stamps, stamps_ns
from msr_fdi_node.glr import GlrScheme
from msr_fdi_node.schemes import scheme_from_scenario
from msr_fdi_node.validity import Validity
from msr_orchestrator.studies.fast_path import Flight, fly

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
SHORT = ["time.duration_s=200", "fault.onset_s=100"]
FLIGHTS = {
    # name: (scenario file, overrides, faulty thruster (0: none))
    "fault_free": ("fault_free", ["time.duration_s=200"], 0),
    "stuck_open": ("stuck_open", SHORT, 1),
    "stuck_closed": ("stuck_closed", SHORT, 5),
    "stuck_at": ("stuck_closed", [*SHORT, "fault.type=stuck_at", "fault.value=0.5"], 5),
    "loss_of_efficiency": ("loss_of_efficiency", SHORT, 6),
}


@pytest.fixture(scope="module")
def flights() -> dict[str, Flight]:
    out = {}
    for name, (file, overrides, _) in FLIGHTS.items():
        scenario = load_scenario(SCENARIOS / f"{file}.yaml", overrides=overrides)
        out[name] = fly(scenario.model_copy(update={"fdi": scenario.fdi.model_copy(update={"scheme": "glr"})}))
    return out


def _glr(flight: Flight) -> GlrScheme:
    scheme = scheme_from_scenario(flight.scenario)
    assert isinstance(scheme, GlrScheme)
    return scheme


def _matched(navs: NavColumns, commands: CommandColumns) -> np.ndarray:
    return match_stamps(stamps_ns(navs.measurement_t_s), stamps_ns(commands.t_s), COMMAND_HISTORY)


def _stepped(scheme: GlrScheme, navs: NavColumns, commands: CommandColumns, matched: np.ndarray) -> FdiTrace:
    """The statuses of ``scheme.step`` per sample, as the FDI node (and the fast path without a replay) run it."""
    statuses = [scheme.step(navs.sample(i), None if j < 0 else commands.sample(j)) for i, j in enumerate(matched)]
    return FdiTrace.from_samples(statuses, navs.t_s[: len(matched)])


def _bits(a: np.ndarray) -> tuple[tuple[int, ...], str, bytes, bytes]:
    """Shape, dtype, where NaN, and the bytes of every other value (so 0.0 and -0.0 differ, NaN equals NaN)."""
    a = np.asarray(a)
    nan = np.isnan(a) if a.dtype.kind == "f" else np.zeros(a.shape, dtype=bool)
    return a.shape, a.dtype.str, nan.tobytes(), np.ascontiguousarray(a[~nan]).tobytes()


def assert_same_trace(replayed: FdiTrace, stepped: FdiTrace) -> None:
    for f in fields(FdiTrace):
        got, expected = getattr(replayed, f.name), getattr(stepped, f.name)
        assert expected is not None and got is not None, f.name
        assert _bits(got) == _bits(expected), f.name


def _state(scheme: GlrScheme) -> list[tuple[tuple[int, ...], str, bytes, bytes]]:
    """Every array the scheme's kernels advance (the gate's last time, filter, counters, tests, bookings)."""
    arrays = [scheme.gate.state, scheme._filter, scheme._counters, scheme._times, scheme.tracks, scheme.track_x]
    arrays += [scheme.track_onset, scheme.track_onset_k, scheme._empty, scheme._keys, scheme._booked]
    return [_bits(a) for a in arrays]


def assert_replay_is_stepping(flight: Flight, navs: NavColumns, commands: CommandColumns, matched: np.ndarray):
    """Replay and steps agree on every column, and on the state: stepping the last sample after either of
    them, over the others, gives the same status and state."""
    replayer, stepper = _glr(flight), _glr(flight)
    replayed, stepped = replayer.replay(navs, commands, matched), _stepped(stepper, navs, commands, matched)
    assert_same_trace(replayed, stepped)
    first, last = _glr(flight), _glr(flight)
    head = first.replay(navs, commands, matched[:-1])
    assert_same_trace(head, _stepped(last, navs, commands, matched[:-1]))
    assert _state(first) == _state(last)
    i, j = len(matched) - 1, matched[-1]
    pair = (navs.sample(i), None if j < 0 else commands.sample(j))
    tail = [FdiTrace.from_samples([scheme.step(*pair)], navs.t_s[i : i + 1]) for scheme in (first, last)]
    assert_same_trace(*tail)
    assert_same_trace(tail[0], FdiTrace.from_samples([stepped.sample(i)], navs.t_s[i : i + 1]))
    assert _state(first) == _state(last) == _state(replayer)
    return replayed


@pytest.mark.parametrize("name", list(FLIGHTS))
def test_the_replay_of_a_flight_is_the_scheme_stepped_bit_for_bit(flights, name):
    flight = flights[name]
    navs, commands = flight.nav, flight.command
    trace = assert_replay_is_stepping(flight, navs, commands, _matched(navs, commands))
    assert len(trace) == 2001 and np.flatnonzero(trace.validity != Validity.VALID).tolist() == [0]
    assert trace.validity[0] == Validity.REJECTED_NAV_INVALID  # the NAV's first sample
    thruster = FLIGHTS[name][2]
    assert trace.isolated_thruster[-1] == thruster  # the flights are long enough to isolate, and stated kinds
    if thruster:
        assert trace.fault_kind[-1] == FAULT_TYPE_CODES[flight.scenario.fault.type]
        assert 100.0 <= trace.detection_time_s[-1] <= 120.0 and np.isfinite(trace.magnitude[-1])
    else:
        assert not trace.detected.any() and 1.0 < np.nanmax(trace.statistic) < trace.statistic_threshold[0]


def _hostile(flight: Flight) -> tuple[NavColumns, CommandColumns, np.ndarray, dict[Validity, list[int]]]:
    """The stuck-open flight's columns with samples of every rejection, a gap, and far-reaching pulses.

    Returns the columns, the command paired with each NAV sample (-1: none), and the rows expected to have
    each validity code.
    """
    navs, commands = flight.nav, flight.command
    keep = np.r_[0:1200, 1230:2001]  # 3 s without NAV samples after the declaration: the filter restarts
    t_s, t_m = navs.t_s[keep], navs.measurement_t_s[keep]
    lidar, q_c, q_t, valid = (a[keep].copy() for a in (navs.lidar_position_m, navs.q_chaser, navs.q_target, navs.valid))
    matched = _matched(navs, commands)[keep].copy()
    on, rise, delay, rates = (
        commands.on_times_s.copy(),
        commands.rise_times_s.copy(),
        commands.delay_s.copy(),
        commands.open_rates.copy(),
    )
    lidar[300, 1] = np.nan
    valid[301] = False
    q_c[302] = 0.0  # a zero quaternion: no attitude
    matched[303] = -1  # its command never came
    matched[304] = matched[305]  # a command stamped at another instant
    rates[matched[306], 2] = np.inf
    on[matched[307], 4] = -0.01  # on-times the pulse model cannot read
    delay[matched[308]] = np.nan
    t_m[309], t_m[310] = t_m[305], t_m[304]  # a repeat of the last admitted time (305's), and one before it
    delay[matched[400] : matched[400] + 40] = 3.0  # pulses 31 periods ahead: the bookings grow
    on[matched[400] : matched[400] + 40] = 0.02
    expected = {
        Validity.REJECTED_NONFINITE: [300, 302, 306, 307, 308],
        Validity.REJECTED_NAV_INVALID: [0, 301],  # the NAV's first sample, and one marked invalid
        Validity.NO_COMMAND: [303, 304],
        Validity.REJECTED_DUPLICATE: [309],
        Validity.REJECTED_OUT_OF_ORDER: [310],
        Validity.MISSING_PREVIOUS: [305, 311, 1200],  # after the rejected ones, and the gap
    }
    return (
        NavColumns(t_s, t_m, lidar, q_c, q_t, valid),
        CommandColumns(commands.t_s, rates, on, delay, rise),
        matched,
        expected,
    )


def test_rejected_samples_a_gap_and_growing_bookings_replay_as_they_step(flights):
    flight = flights["stuck_open"]
    navs, commands, matched, expected = _hostile(flight)
    trace = assert_replay_is_stepping(flight, navs, commands, matched)
    for code, rows in expected.items():
        assert np.flatnonzero(trace.validity == code).tolist() == rows, code.name
    rejected = np.isin(trace.validity, [c for c in expected if c != Validity.MISSING_PREVIOUS])
    assert np.all(np.isnan(trace.statistic[rejected])) and np.all(np.isnan(trace.residual[rejected]))
    assert trace.detected[1199] and trace.detected[1200] and not trace.armed[1200]  # restarted, still declared
    scheme = _glr(flight)
    rows = scheme._keys.size
    scheme.replay(navs, commands, matched)
    assert scheme._keys.size > rows


def test_a_scheme_without_commands_replays_no_command_statuses(flights):
    """Every NAV sample unmatched (no command stamped at its instant): statuses ``NO_COMMAND`` (the NAV's invalid
    first sample aside), as stepped."""
    flight = flights["fault_free"]
    navs = flight.nav
    matched = np.full(50, -1, dtype=np.int64)
    trace = assert_replay_is_stepping(flight, navs, flight.command, matched)
    assert np.all(trace.validity[1:] == Validity.NO_COMMAND) and not trace.armed.any()


def test_the_replay_goes_on_from_a_declaration_made_between_samples(flights):
    """The combined scheme declares for the GLR between its steps (:meth:`GlrScheme.declare`, when the threshold
    test alarms first): replays before and after it give what the steps give, and isolate from it."""
    flight = flights["stuck_closed"]
    navs, commands = flight.nav, flight.command
    matched, head = _matched(navs, commands), 1000
    replayer, stepper = _glr(flight), _glr(flight)
    assert_same_trace(
        replayer.replay(navs, commands, matched[:head]), _stepped(stepper, navs, commands, matched[:head])
    )
    for scheme in (replayer, stepper):
        scheme.declare(99.9)
    rest = NavColumns(*(getattr(navs, f.name)[head:] for f in fields(NavColumns)))
    trace = replayer.replay(rest, commands, matched[head:])
    assert_same_trace(trace, _stepped(stepper, rest, commands, matched[head:]))
    assert _state(replayer) == _state(stepper)
    assert np.all(trace.detection_time_s == 99.9) and trace.isolated_thruster[-1] == 5
