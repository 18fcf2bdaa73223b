"""The paper+glr scheme's replay (each scheme's compiled replay, the GLR told between) equals stepping it.

Every trace column bit for bit, on flights where the threshold test declares first (stuck open), where the GLR
does (stuck closed, loss of efficiency), where neither does (fault-free), and from the middle of a flight; and the
state after the replay is the state after the steps (the next sample gives the same status both ways). What the
FDI node publishes from the scheme's fields (``step_fields``, no record) is the record's encoding byte for byte.
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from msr_common import cdr
from msr_common.columns import CommandColumns, NavColumns
from msr_common.samples import DETECTED_BY_SEQUENTIAL, DETECTED_BY_THRESHOLD, FdiTrace
from msr_common.scenario import load_scenario
from msr_common.wire import to_ns
from msr_fdi_node.combined import I_CANDIDATE, PaperAndGlr, status_offsets
from msr_fdi_node.gate import COMMAND_HISTORY, match_stamps, stamps_ns
from msr_fdi_node.schemes import scheme_from_scenario
from msr_fdi_node.validity import Validity
from msr_orchestrator.studies.fast_path import Flight, fly

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
SHORT = ["time.duration_s=200", "fault.onset_s=100", "fdi.scheme=paper+glr"]
FLIGHTS = {
    # name: (scenario file, overrides, which test declares first: 0 none)
    "fault_free": ("fault_free", ["time.duration_s=200", "fdi.scheme=paper+glr"], 0),
    "stuck_open": ("stuck_open", SHORT, DETECTED_BY_THRESHOLD),
    "stuck_closed": ("stuck_closed", SHORT, DETECTED_BY_SEQUENTIAL),
    "loss_of_efficiency": ("loss_of_efficiency", [*SHORT, "fault.value=0.3"], DETECTED_BY_SEQUENTIAL),
}


@pytest.fixture(scope="module")
def flights() -> dict[str, Flight]:
    return {
        name: fly(load_scenario(SCENARIOS / f"{file}.yaml", overrides=overrides))
        for name, (file, overrides, _) in FLIGHTS.items()
    }


def _scheme(flight: Flight) -> PaperAndGlr:
    scheme = scheme_from_scenario(flight.scenario)
    assert isinstance(scheme, PaperAndGlr)
    return scheme


def _matched(flight: Flight) -> np.ndarray:
    return match_stamps(stamps_ns(flight.nav.measurement_t_s), stamps_ns(flight.command.t_s), COMMAND_HISTORY)


def _stepped(scheme: PaperAndGlr, navs: NavColumns, commands: CommandColumns, matched: np.ndarray) -> FdiTrace:
    statuses = [scheme.step(navs.sample(i), None if j < 0 else commands.sample(j)) for i, j in enumerate(matched)]
    return FdiTrace.from_samples(statuses, navs.t_s[: len(matched)])


def _assert_same(a: FdiTrace, b: FdiTrace) -> None:
    for f in fields(FdiTrace):
        x, y = np.asarray(getattr(a, f.name)), np.asarray(getattr(b, f.name))
        assert (x.dtype, x.shape) == (y.dtype, y.shape), f.name
        assert x.tobytes() == y.tobytes(), (
            f"{f.name} differs at rows {np.flatnonzero((x != y).reshape(len(x), -1).any(1))[:5]}"
        )


@pytest.mark.parametrize("name", FLIGHTS)
def test_the_replay_equals_the_steps_and_leaves_the_same_state(flights: dict[str, Flight], name: str) -> None:
    flight, matched = flights[name], _matched(flights[name])
    last = len(matched) - 1
    replayed, stepped = _scheme(flight), _scheme(flight)
    a = replayed.replay(flight.nav, flight.command, matched[:last])
    b = _stepped(stepped, flight.nav, flight.command, matched[:last])
    _assert_same(a, b)
    assert int(a.detected_by[-1]) == FLIGHTS[name][2], "the flight does not test the case it is named for"
    nav, command = flight.nav.sample(last), flight.command.sample(int(matched[last]))
    _assert_same(*(FdiTrace.from_samples([s.step(nav, command)], [0.0]) for s in (replayed, stepped)))


@pytest.mark.parametrize("name", ["stuck_open", "stuck_closed"])
@pytest.mark.parametrize("split", ["early", "at_declaration", "after_declaration", "late"])
def test_a_replay_from_the_middle_of_a_stepped_flight_continues_it(
    flights: dict[str, Flight], name: str, split: str
) -> None:
    """Replays after steps: split at the first declaration, the replay's first sample is where the GLR is told
    (stuck open) or declares itself; one sample later, the scheme arrives having declared."""
    flight, matched = flights[name], _matched(flights[name])
    whole = _stepped(_scheme(flight), flight.nav, flight.command, matched)
    declared = int(np.argmax(whole.detected))
    assert whole.detected[declared] and 0 < declared < len(matched) - 1
    k = {"early": len(matched) // 3, "at_declaration": declared, "after_declaration": declared + 1}.get(
        split, 9 * len(matched) // 10
    )
    mixed = _scheme(flight)
    head = _stepped(mixed, flight.nav, flight.command, matched[:k])
    tail = mixed.replay(flight.nav.rows(k, len(flight.nav)), flight.command, matched[k:])
    _assert_same(FdiTrace.concatenate([head, tail]), whole)


def test_the_nodes_fields_encode_as_the_records_on_rejected_samples_and_growing_bookings(
    flights: dict[str, Flight],
) -> None:
    """The stuck-open flight with a NaN LIDAR value, an invalid NAV sample, a missing command, a repeated time and
    pulses 31 periods ahead (the GLR's bookings grow): the bytes of every status from ``step_fields`` equal those
    of the record ``step`` gives, and the replay gives the same statuses."""
    flight = flights["stuck_open"]
    navs, commands, matched = flight.nav, flight.command, _matched(flight).copy()
    lidar, t_m, valid = navs.lidar_position_m.copy(), navs.measurement_t_s.copy(), navs.valid.copy()
    on, delay = commands.on_times_s.copy(), commands.delay_s.copy()
    lidar[300, 1] = np.nan
    valid[301] = False
    matched[303] = -1
    t_m[309] = t_m[308]
    delay[matched[400] : matched[400] + 40] = 3.0
    on[matched[400] : matched[400] + 40] = 0.02
    navs = NavColumns(navs.t_s, t_m, lidar, navs.q_chaser, navs.q_target, valid)
    commands = CommandColumns(commands.t_s, commands.open_rates, on, delay, commands.rise_times_s)
    by_fields, by_records = _scheme(flight), _scheme(flight)
    rows = by_fields.glr._keys.size
    published, encoded, statuses = [], [], []
    for i, j in enumerate(matched):
        nav, command = navs.sample(i), None if j < 0 else commands.sample(int(j))
        published.append(cdr.encode_fdi_status_fields(*by_fields.step_fields(nav, command), to_ns(nav.t_s)))
        statuses.append(by_records.step(nav, command))
        encoded.append(cdr.encode_fdi_status(statuses[-1], to_ns(nav.t_s)))
    assert published == encoded
    assert by_fields.glr._keys.size > rows
    stepped = FdiTrace.from_samples(statuses, navs.t_s[: len(matched)])
    expected = {300: Validity.REJECTED_NONFINITE, 301: Validity.REJECTED_NAV_INVALID, 303: Validity.NO_COMMAND}
    assert {k: stepped.validity[k] for k in expected} == expected
    assert stepped.validity[309] == Validity.REJECTED_DUPLICATE and stepped.detected[-1] and stepped.detected_by[-1]
    _assert_same(_scheme(flight).replay(navs, commands, matched), stepped)
    # the fields begin with the message's, for its 8 thrusters
    assert status_offsets(8)[3] == cdr.FDI_STATUS_FLOATS and I_CANDIDATE == cdr.FDI_STATUS_INTS
