"""The compiled flight loop (fast_path.fly) is the objects stepped one message at a time, bit for bit.

The oracle below steps World, NavModel and Gnc as the nodes do (one call per message, times through
their stamps, commands without their wrench); the compiled loop must give every column of the Flight
with the same bits, for faults of each kind, NAV latencies 0 to 3 periods and several seeds, and must
raise what the oracle raises where a core refuses its input.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from msr_common import rotations, wire
from msr_common.columns import CommandColumns, NavColumns
from msr_common.random_streams import stream
from msr_common.samples import ACTION_SWITCH_BRANCH, BRANCH_B, MODE_RECONFIGURED, CommandSample, FdirDecision, NavSample
from msr_common.scenario import Scenario, load_scenario
from msr_dynamics_node.world import World
from msr_gnc_node.gnc import Gnc
from msr_gnc_node.nav_model import NavModel
from msr_orchestrator.studies.fast_path import Flight, fly
from msr_orchestrator.studies.flight_loop import (
    fly_columns,
    through_stamp,
)

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])
SHORT = ["time.duration_s=60", "fault.onset_s=20", "fault.duration_s=15"]
"""A minute of flight with the fault in its middle (the fault sections of every scenario take these)."""


def _objects(scenario: Scenario) -> tuple[World, NavModel, Gnc]:
    return World.from_scenario(scenario), NavModel.from_scenario(scenario), Gnc.from_scenario(scenario)


def _stepped(
    world: World,
    nav_model: NavModel,
    gnc: Gnc,
    n: int,
    period_ns: int,
    decisions: dict[int, FdirDecision] | None = None,
) -> tuple:
    """The flight's columns from the objects stepped as the nodes step them; the GNC and the world act on
    ``decisions[k]`` at step k, before the NAV sample and the command of t_k, as their nodes do in a closed loop."""
    t = np.arange(n + 1) * period_ns / wire.NS
    pos, vel, att = np.empty((n + 1, 3)), np.empty((n + 1, 3)), np.empty(n + 1)
    delivered = np.empty((n, world.kernel_state[1].size))
    navs: list[NavSample] = []
    commands: list[CommandSample] = []
    for k in range(n + 1):
        truth = replace(world.truth(), t_s=wire.to_s(k * period_ns))
        nav = wire.nav_as_received(nav_model.sample(truth))
        if decisions and k in decisions:
            gnc.apply_fdir(decisions[k])
        sent = wire.command_as_received(gnc.step(nav))
        navs.append(nav)
        commands.append(sent)
        pos[k] = truth.position_lvlh_m
        vel[k] = truth.velocity_lvlh_mps
        att[k] = np.degrees(rotations.angle_between(truth.q_lvlh_body, IDENTITY))
        if k < n:
            if decisions and k in decisions:
                world.apply_fdir(decisions[k])
            world.apply(sent)
            world.advance()
            delivered[k] = world.delivered_fractions
    return t, pos, vel, att, NavColumns.of(navs), CommandColumns.of(commands), delivered


def _stepped_flight(scenario: Scenario) -> Flight:
    period_ns = wire.to_ns(scenario.time.control_period_s)
    return Flight(scenario, *_stepped(*_objects(scenario), scenario.n_steps, period_ns))


def _assert_same_bits(a: np.ndarray, b: np.ndarray, what: str) -> None:
    assert a.dtype == b.dtype and a.shape == b.shape, what
    assert a.tobytes() == b.tobytes(), f"{what}: {np.count_nonzero(a != b)} entries differ"


def _assert_same_flight(compiled: Flight, stepped: Flight) -> None:
    for name in ("t_s", "position_lvlh_m", "velocity_lvlh_mps", "attitude_error_deg", "delivered_fractions"):
        _assert_same_bits(getattr(compiled, name), getattr(stepped, name), name)
    for part in ("nav", "command"):
        a, b = getattr(compiled, part), getattr(stepped, part)
        for name in a.__dataclass_fields__:
            _assert_same_bits(getattr(a, name), getattr(b, name), f"{part}.{name}")


CASES = [
    ("fault_free", ["time.duration_s=60"]),
    ("stuck_open", SHORT),
    ("stuck_closed", SHORT),
    ("loss_of_efficiency", SHORT),
    ("stuck_open", [*SHORT, "nav.latency_s=0.0"]),
    ("stuck_open", [*SHORT, "nav.latency_s=0.3", "seed=5"]),
    ("fault_free", ["time.duration_s=40", "nav.latency_s=0.2", "seed=11"]),
    ("loss_of_efficiency", [*SHORT, "seed=3", "chaser.initial.velocity_lvlh_mps=[0.2, -0.3, 0.1]"]),
]


@pytest.mark.parametrize(("name", "overrides"), CASES, ids=[f"{n}-{i}" for i, (n, _) in enumerate(CASES)])
def test_compiled_flight_equals_the_objects_stepped_per_message(name: str, overrides: list[str]) -> None:
    scenario = load_scenario(SCENARIOS / f"{name}.yaml", overrides=overrides)
    compiled, stepped = fly(scenario), _stepped_flight(scenario)
    _assert_same_flight(compiled, stepped)
    latency = scenario.nav_latency_steps
    assert not compiled.nav.valid[:latency].any() and compiled.nav.valid[latency:].all()
    assert np.abs(compiled.open_rates).max() > 0.0  # the GNC flies, not only coasts


def test_a_full_length_flight_equals_the_objects_stepped_per_message() -> None:
    scenario = load_scenario(SCENARIOS / "stuck_open.yaml", overrides=["time.duration_s=1400"])
    _assert_same_flight(fly(scenario), _stepped_flight(scenario))


def test_the_pulse_table_and_input_histories_grow_as_in_the_objects() -> None:
    # 30 periods of NAV latency hold more inputs than a history's first 16 slots, and a 1 s modulator
    # delay keeps about 11 commands' pulses in flight, more than the world's first table holds (8)
    scenario = load_scenario(
        SCENARIOS / "stuck_open.yaml", overrides=[*SHORT, "nav.latency_s=3.0", "thrusters.delay.nominal_s=1.0"]
    )
    world, nav_model, gnc = _objects(scenario)
    cap_pulses = world.kernel_state[2].shape[1]
    cap_history = gnc.histories[1].shape[0]
    period_ns = wire.to_ns(scenario.time.control_period_s)
    compiled = fly_columns(world, nav_model, gnc, scenario.n_steps, period_ns)
    assert world.kernel_state[2].shape[1] > cap_pulses and gnc.histories[1].shape[0] > cap_history
    stepped = _stepped(*_objects(scenario), scenario.n_steps, period_ns)
    _assert_same_flight(Flight(scenario, *compiled), Flight(scenario, *stepped))


def test_a_non_finite_truth_raises_what_the_nav_model_raises() -> None:
    scenario = load_scenario(SCENARIOS / "fault_free.yaml", overrides=["time.duration_s=5"])
    period_ns = wire.to_ns(scenario.time.control_period_s)
    errors = []
    for flight in (fly_columns, _stepped):
        world, nav_model, gnc = _objects(scenario)
        world.kernel_state[0][16] = 1e300  # a body rate the integrator takes to inf and NaN in one period
        with pytest.raises(ValueError) as error:
            flight(world, nav_model, gnc, scenario.n_steps, period_ns)
        errors.append(str(error.value))
    assert errors[0] == errors[1] == "truth at t=0.1 holds non-finite position or attitude"


def test_a_refused_measurement_raises_what_the_gnc_raises() -> None:
    # the translation estimator set ahead of the first NAV measurement: the GNC refuses it at step 1
    scenario = load_scenario(SCENARIOS / "fault_free.yaml", overrides=["time.duration_s=5"])
    period_ns = wire.to_ns(scenario.time.control_period_s)
    errors = []
    for flight in (fly_columns, _stepped):
        world, nav_model, gnc = _objects(scenario)
        gnc.translation.initialize(4, np.zeros(3), np.zeros(3))
        gnc.attitude.initialize(4, IDENTITY, np.zeros(3))
        with pytest.raises(ValueError) as error:
            flight(world, nav_model, gnc, scenario.n_steps, period_ns)
        errors.append(str(error.value))
    assert errors[0] == errors[1] == "measurement of period 0 is older than the estimator state (period 4)"


def test_bulk_draws_are_the_per_step_draws() -> None:
    scenario = load_scenario(SCENARIOS / "stuck_open.yaml")
    bulk, single = NavModel.from_scenario(scenario, seed=9), NavModel.from_scenario(scenario, seed=9)
    per_step = [single.draw_noise() for _ in range(50)]
    for i, drawn in enumerate(bulk.draw_noise(50)):
        _assert_same_bits(drawn, np.array([d[i] for d in per_step]), f"nav noise {i}")
    bulk_gnc, single_gnc = Gnc.from_scenario(scenario, seed=9), Gnc.from_scenario(scenario, seed=9)
    xi = np.array([single_gnc.modulator.delay.draw() for _ in range(50)])
    _assert_same_bits(bulk_gnc.modulator.delay.draws(50), xi, "delay draws")
    rise = np.array([single_gnc.modulator.draw_rise_noise() for _ in range(50)])
    _assert_same_bits(bulk_gnc.modulator.draw_rise_noise(50), rise, "rise draws")
    lidar = stream(9, "nav.lidar").uniform(-0.002, 0.002, 3)  # the first NAV draw is the stream's own
    _assert_same_bits(per_step[0][0], lidar, "first lidar draw")


def test_compiled_stamps_are_the_wires() -> None:
    rng = np.random.default_rng(0)
    times = np.concatenate([np.arange(20001) * 0.1, np.arange(200) * 100_000_000 / wire.NS, rng.uniform(0, 2e3, 5000)])
    compiled = np.array([through_stamp(t) for t in times])
    _assert_same_bits(compiled, np.array([wire.through_stamp(t) for t in times]), "stamps")


def test_the_compiled_loop_flies_a_valve_closed_and_a_branch_switched_as_the_objects_stepped() -> None:
    a = load_scenario(SCENARIOS / "stuck_open.yaml").thrusters.directions_body
    branch_b = {"directions_body": [a[(i + 1) % 8] for i in range(8)]}  # a wrench of its own
    scenario = load_scenario(SCENARIOS / "stuck_open.yaml", overrides=[*SHORT, f"thrusters.branch_b={branch_b}"])
    faulty = scenario.fault.thruster - 1
    closed = np.zeros(16, dtype=bool)
    closed[faulty] = True
    switch = FdirDecision(24.9, MODE_RECONFIGURED, ACTION_SWITCH_BRANCH, BRANCH_B, np.ones(8, bool), closed.copy())
    closed[8 + 2] = True  # then a valve of branch B too
    again = replace(switch, t_s=29.9, valve_closed=closed)
    decisions = {250: switch, 300: again}
    period_ns = wire.to_ns(scenario.time.control_period_s)
    compiled = Flight(scenario, *fly_columns(*_objects(scenario), scenario.n_steps, period_ns, decisions))
    stepped = Flight(scenario, *_stepped(*_objects(scenario), scenario.n_steps, period_ns, decisions))
    _assert_same_flight(compiled, stepped)
    delivered = compiled.delivered_fractions
    assert delivered.shape == (scenario.n_steps, 16)
    np.testing.assert_allclose(delivered[200:250, faulty], 1.0, rtol=1e-12)  # stuck open from 20 s ...
    assert np.all(delivered[251:, faulty] == 0.0)  # ... until its valve is shut at 25.05 s
    assert np.all(delivered[:250, 8:] == 0.0) and delivered[251:300, 8:].max() > 0.0
    assert np.all(delivered[301:, 8 + 2] == 0.0)
    assert np.all(delivered[255:, :8] == 0.0)  # the last pulses of branch A are over
