"""World.apply refuses a bad command with the error of its first failing check, in the order of the checks."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from msr_common.samples import CommandSample
from msr_common.scenario import load_scenario
from msr_dynamics_node.pulses import idle_command
from msr_dynamics_node.world import World

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
IDLE = idle_command(0.0)

CASES: list[tuple[CommandSample, type[Exception], str]] = [
    (idle_command(0.5), ValueError, "command stamped t=0.5 s applied at t_k=0.0 s (step 0)"),
    (
        replace(idle_command(0.5), on_times_s=np.zeros(7)),
        ValueError,
        "command stamped t=0.5 s applied at t_k=0.0 s (step 0)",
    ),
    (replace(IDLE, on_times_s=np.zeros(7)), ValueError, "command at t=0.0: on_times_s must have shape (8,), got (7,)"),
    (
        replace(IDLE, rise_times_s=np.zeros((2, 8))),
        ValueError,
        "command at t=0.0: rise_times_s must have shape (8,), got (2, 8)",
    ),
    (
        replace(IDLE, rise_times_s=np.full(8, np.nan)),
        ValueError,
        "command at t=0.0: rise_times_s=[nan nan nan nan nan nan nan nan] must be finite and >= 0",
    ),
    (
        replace(IDLE, on_times_s=-np.ones(8), delay_s=-1.0),
        ValueError,
        "command at t=0.0: on_times_s=[-1. -1. -1. -1. -1. -1. -1. -1.] must be finite and >= 0",
    ),
    (replace(IDLE, delay_s=np.inf), ValueError, "command at t=0.0: delay_s=inf must be finite and >= 0"),
]


@pytest.mark.parametrize(("command", "error", "message"), CASES)
def test_a_bad_command_raises_its_first_failing_check(command: CommandSample, error: type, message: str) -> None:
    world = World.from_scenario(load_scenario(SCENARIOS / "fault_free.yaml"))
    with pytest.raises(error) as raised:
        world.apply(command)
    assert str(raised.value) == message
    world.apply(IDLE)  # nothing was booked: the period still takes its command
    world.advance()
    assert world.step_index == 1


def test_a_second_command_for_a_period_is_refused_after_its_stamp_is_checked() -> None:
    world = World.from_scenario(load_scenario(SCENARIOS / "fault_free.yaml"))
    world.apply(IDLE)
    with pytest.raises(RuntimeError, match=r"^a command was already applied for step 0 \(t=0\.0 s\)$"):
        world.apply(IDLE)
    with pytest.raises(ValueError, match=r"^command stamped t=0\.3 s applied at t_k=0\.0 s \(step 0\)$"):
        world.apply(idle_command(0.3))
    world.advance()
    with pytest.raises(RuntimeError, match=r"^advance\(\) at step 1 \(t=0\.1 s\) without a command"):
        world.advance()
