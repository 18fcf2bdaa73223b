"""Latch valves and thruster branch B in the world: what a recovery's decision does to the thrust.

A valve commanded closed at t_k stops every thruster it feeds from t_k + closing_time_s exactly (split
inside the integration substep it falls in); a branch switch routes the next commands' 8 channels to
thrusters 9..16 while the pulses in flight finish where they started; with branch A alone and every
valve open the world is the one that never hears of a decision, bit for bit.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from msr_common.dispersions import drawn_dispersions
from msr_common.samples import ACTION_NONE, BRANCH_A, BRANCH_B, MODE_NOMINAL, CommandSample, FdirDecision
from msr_common.scenario import FaultType, Scenario, load_scenario
from msr_dynamics_node.pulses import cut_at_valves, idle_command, pulse_integrals
from msr_dynamics_node.thrusters import ThrusterFault, ThrusterGeometry
from msr_dynamics_node.world import World

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
TS = 0.1
CLOSING_S = 0.0337
"""A closing time whose cut falls inside an integration substep (0.01 s), not on its boundary."""
ON = np.array([0.04, 0.01, 0.03, 0.0, 0.05, 0.03, 0.02, 0.05])
"""On-times, s: each pulse ends within the period it starts in when the delay is 0 or 0.15 s."""


def scenario(name: str = "fault_free", overrides: tuple[str, ...] = ()) -> Scenario:
    # branch A alone unless the test gives branch B (stuck_open.yaml carries one)
    return load_scenario(
        SCENARIOS / f"{name}.yaml", overrides=["time.duration_s=5", "thrusters.branch_b=null", *overrides]
    )


def branch_b_override() -> str:
    """A branch B whose thrusters point as branch A's next one does: its wrench differs from A's."""
    directions = scenario().thrusters.directions_body
    return "thrusters.branch_b=" + json.dumps({"directions_body": [directions[(i + 1) % 8] for i in range(8)]})


def command(t: float, on: np.ndarray = ON, delay: float = 0.1) -> CommandSample:
    return CommandSample(t, on / TS, on, delay, np.zeros(8), np.zeros(3), np.zeros(3))


def decision(t: float, n_valves: int, closed: tuple[int, ...] = (), branch: int = BRANCH_A) -> FdirDecision:
    valve_closed = np.zeros(n_valves, dtype=bool)
    valve_closed[list(closed)] = True
    return FdirDecision(t, MODE_NOMINAL, ACTION_NONE, branch, np.ones(8, dtype=bool), valve_closed)


def fly(world: World, commands: list[CommandSample], decisions: dict[int, FdirDecision]) -> np.ndarray:
    """Step ``world`` through ``commands``, acting on ``decisions[k]`` at step k; the delivered fractions (K, n)."""
    delivered = []
    for k, c in enumerate(commands):
        if k in decisions:
            world.apply_fdir(decisions[k])
        world.apply(c)
        world.advance()
        delivered.append(world.delivered_fractions)
    return np.array(delivered)


def test_the_cut_substep_delivers_the_open_time_before_the_cut_exactly() -> None:
    # thruster 3 stuck open (no pulse: eq. 30 gives 1 whatever the command), thruster 5 fired across the cut
    fault = ThrusterFault(3, FaultType.STUCK_OPEN, 0.0, 10.0).parameters()
    b = 0.5 + 0.01 * np.arange(11)
    table = np.zeros((4, 1, 8))
    table[0, 0], table[3, 0] = 0.5 + 0.012, 0.5  # start; 1/(2r) of r = 0
    table[1, 0, 4] = 0.05  # thruster 5 open over [0.512, 0.562)
    cut_s = np.full(8, math.inf)
    cut_s[[2, 4]] = 0.5 + CLOSING_S
    integ = pulse_integrals(b, table, 1, fault)
    uncut = integ.copy()
    cut_at_valves(integ, b, table, 1, fault, cut_s)
    j = 3  # the substep [0.53, 0.54) holds the cut at 0.5337
    np.testing.assert_array_equal(integ[:j], uncut[:j])
    assert integ[j, 2] == (0.5 + CLOSING_S) - b[j]  # stuck open: 1 x the open stretch
    np.testing.assert_allclose(integ[j, 4], (0.5 + CLOSING_S) - b[j], rtol=0, atol=1e-15)
    assert np.all(integ[j + 1 :, [2, 4]] == 0.0)
    others = [0, 1, 3, 5, 6, 7]
    np.testing.assert_array_equal(integ[:, others], uncut[:, others])
    assert uncut[j + 1, 2] > 0.0 and uncut[j + 1, 4] > 0.0  # what the cut took away


def test_a_closed_valve_stops_a_stuck_open_thruster_at_the_closing_time() -> None:
    s = scenario("stuck_open", ("fault.onset_s=0.0", f"thrusters.valves.closing_time_s={CLOSING_S}"))
    world = World.from_scenario(s)
    i = s.fault.thruster - 1
    k_close = 3
    delivered = fly(world, [idle_command(k * TS) for k in range(6)], {k_close: decision((k_close - 1) * TS, 8, (i,))})
    np.testing.assert_allclose(delivered[:k_close, i], 1.0, rtol=1e-12)
    np.testing.assert_allclose(delivered[k_close, i], CLOSING_S / TS, rtol=1e-12)
    np.testing.assert_array_equal(delivered[k_close + 1 :, i], 0.0)
    assert not world.valve_open[i] and world.valve_open.sum() == 7


def test_valve_open_turns_false_at_its_cut_time() -> None:
    world = World.from_scenario(scenario(overrides=("thrusters.valves.closing_time_s=0.15",)))
    fly(world, [idle_command(0.0)], {})
    world.apply_fdir(decision(0.0, 8, (2,)))  # at t_1: cut at 0.25
    opened = []
    for k in range(1, 4):
        opened.append(bool(world.valve_open[2]))
        world.apply(idle_command(k * TS))
        world.advance()
    assert opened == [True, True, False]  # t = 0.1, 0.2 before the cut; 0.3 after


def test_a_valve_feeding_several_thrusters_stops_all_of_them() -> None:
    feeds = "thrusters.valves.valve_of_thruster=[1, 1, 2, 3, 1, 4, 5, 6]"
    s = scenario(overrides=(feeds, "thrusters.valves.closing_time_s=0.025"))
    commands = [command(k * TS, delay=0.0) for k in range(4)]
    closed = fly(World.from_scenario(s), commands, {1: decision(0.0, 6, (0,))})
    open_ = fly(World.from_scenario(s), commands, {})
    fed = [0, 1, 4]
    others = [2, 3, 5, 6, 7]
    np.testing.assert_array_equal(closed[:, others], open_[:, others])
    np.testing.assert_array_equal(closed[0], open_[0])
    # cut at 0.125: the pulses commanded at t_1 = 0.1 deliver min(on, 0.025) of period 1, nothing after
    np.testing.assert_allclose(closed[1, fed], np.minimum(ON[fed], 0.025) / TS, rtol=1e-12)
    np.testing.assert_array_equal(closed[2:, fed], 0.0)
    assert np.all(open_[2:, fed] > 0.0)


def test_closing_a_closed_valve_again_changes_nothing() -> None:
    s = scenario("stuck_open", ("fault.onset_s=0.0",))
    commands = [command(k * TS) for k in range(6)]
    once = World.from_scenario(s)
    fly(once, commands, {2: decision(TS, 8, (1,))})
    again = World.from_scenario(s)
    fly(again, commands, {2: decision(TS, 8, (1,)), 4: decision(3 * TS, 8, (1,))})
    assert once.kernel_state[0].tobytes() == again.kernel_state[0].tobytes()


def test_a_branch_switch_flies_the_next_command_with_branch_b_s_wrench() -> None:
    s = scenario(overrides=(branch_b_override(),))
    world = World.from_scenario(s)
    assert world.geometry.n_physical == 16 and world.branch == BRANCH_A
    commands = [idle_command(0.0), *(command(k * TS) for k in range(1, 5))]
    fly(world, commands, {1: decision(0.0, 16, branch=BRANCH_B)})
    assert world.branch == BRANCH_B
    # the same flight on a chaser whose branch A is laid out as this branch B
    t = s.thrusters
    b_positions, b_directions = t.branch_layout(1)
    as_b = s.model_copy(update={"thrusters": t.model_copy(update={"branch_b": None, "directions_body": b_directions})})
    assert b_positions == as_b.thrusters.positions_body_m
    reference = World.from_scenario(as_b)
    fly(reference, commands, {})
    assert world.kernel_state[0].tobytes() == reference.kernel_state[0].tobytes()
    np.testing.assert_array_equal(world.delivered_fractions[8:], reference.delivered_fractions)
    np.testing.assert_array_equal(world.delivered_fractions[:8], 0.0)
    # and not branch A's
    on_a = World.from_scenario(scenario())
    fly(on_a, commands, {})
    assert np.abs(on_a.kernel_state[0][9:12] - world.kernel_state[0][9:12]).max() > 1e-9


def test_pulses_in_flight_finish_on_the_branch_they_started_on() -> None:
    world = World.from_scenario(scenario(overrides=("thrusters.branch_b={}",)))
    delay = 0.15  # each command's pulses act in the next period: [t_k + 0.15, t_k + 0.15 + on)
    commands = [command(k * TS, delay=delay) for k in range(3)]
    delivered = fly(world, commands, {1: decision(0.0, 16, branch=BRANCH_B)})
    np.testing.assert_array_equal(delivered[0], 0.0)
    np.testing.assert_allclose(delivered[1, :8], ON / TS, rtol=1e-12)  # command 0, booked on A
    np.testing.assert_array_equal(delivered[1, 8:], 0.0)
    np.testing.assert_array_equal(delivered[2, :8], 0.0)
    np.testing.assert_allclose(delivered[2, 8:], ON / TS, rtol=1e-12)  # command 1, routed to B


def test_without_branch_b_or_a_closed_valve_the_world_is_the_one_without_decisions() -> None:
    s = scenario("stuck_open", ("fault.onset_s=0.5", "fault.duration_s=2.0", "seed=3"))
    commands = [command(k * TS, on=ON * (1 + 0.1 * k)) for k in range(30)]
    plain = World.from_scenario(s)
    plain_delivered = fly(plain, commands, {})
    decided = World.from_scenario(s)
    decided_delivered = fly(decided, commands, {k: decision((k - 1) * TS, 8) for k in range(1, 30)})
    assert plain_delivered.shape == (30, 8)
    assert plain_delivered.tobytes() == decided_delivered.tobytes()
    assert plain.kernel_state[0].tobytes() == decided.kernel_state[0].tobytes()
    assert decided.valve_open.all() and decided.branch == BRANCH_A


def test_branch_b_defaults_to_branch_a_s_layout_and_is_not_dispersed() -> None:
    a_only = ThrusterGeometry.of(scenario().thrusters)
    geometry = ThrusterGeometry.of(scenario(overrides=("thrusters.branch_b={}",)).thrusters)
    assert geometry.n_physical == 16
    np.testing.assert_array_equal(geometry.force_torque_matrix()[:, :8], a_only.force_torque_matrix())
    np.testing.assert_array_equal(geometry.force_torque_matrix()[:, 8:], a_only.force_torque_matrix())
    drawn = drawn_dispersions(scenario(overrides=("dispersions=dispersions/realistic.yaml",)))
    flown, flown_a = geometry.dispersed(drawn), a_only.dispersed(drawn)
    np.testing.assert_array_equal(flown.force_torque_matrix()[:, :8], flown_a.force_torque_matrix())
    np.testing.assert_array_equal(flown.thrust_scale[8:], 1.0)
    np.testing.assert_array_equal(flown.directions_body[8:], geometry.directions_body[8:])
    com = np.asarray(drawn.com_offset_m)  # every thruster acts about the flown centre of mass
    np.testing.assert_array_equal(flown.positions_body_m[8:], geometry.positions_body_m[8:] - com)


@pytest.mark.parametrize(
    ("branch", "n_valves", "message"),
    [
        (BRANCH_B, 8, "branch=1 must be in 0..0 (the chaser's branches)"),
        (BRANCH_A, 7, "valve_closed must have shape (8,), got (7,)"),
    ],
)
def test_a_decision_the_chaser_cannot_act_on_is_refused(branch: int, n_valves: int, message: str) -> None:
    world = World.from_scenario(scenario())
    with pytest.raises(ValueError) as error:
        world.apply_fdir(decision(0.0, n_valves, branch=branch))
    assert str(error.value) == message


def test_carrying_branch_b_changes_no_bit_until_the_switch() -> None:
    s = scenario("stuck_open", ("fault.onset_s=0.5", "fault.duration_s=2.0"))
    with_b = scenario("stuck_open", ("fault.onset_s=0.5", "fault.duration_s=2.0", "thrusters.branch_b={}"))
    commands = [command(k * TS, on=ON * (1 + 0.1 * k)) for k in range(30)]
    a_only, carrying = World.from_scenario(s), World.from_scenario(with_b)
    delivered_a, delivered_ab = fly(a_only, commands, {}), fly(carrying, commands, {})
    assert a_only.kernel_state[0].tobytes() == carrying.kernel_state[0].tobytes()
    assert delivered_a.tobytes() == delivered_ab[:, :8].tobytes()
    np.testing.assert_array_equal(delivered_ab[:, 8:], 0.0)
