"""Timing of :class:`~msr_dynamics_node.world.World` per control period; prints figures, asserts nothing.

Run ``python -m msr_dynamics_node.bench_world [scenario.yaml] [periods]``. Reports the best and
median of 5 repeats, in µs per call, for ``apply()`` + ``advance()`` while firing (two overlapping
commands in flight each period), the same with the scenario's fault active throughout, ``apply()`` +
``advance()`` while coasting, and ``truth()``. The first call of each compiled core
(its compilation or cache load) is made before the timing.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

from msr_common.samples import CommandSample
from msr_common.scenario import load_scenario
from msr_dynamics_node.pulses import idle_command
from msr_dynamics_node.world import World

DEFAULT_SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "stuck_open.yaml"


def _firing_command(t_s: float) -> CommandSample:
    on = np.array([0.02, 0.0, 0.031, 0.0, 0.05, 0.012, 0.0, 0.017])
    return CommandSample(t_s, on / 0.1, on, 0.1, np.full(8, 0.005), np.zeros(3), np.zeros(3))


def _time(label: str, fn, periods: int, repeats: int = 5) -> None:
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(periods)
        runs.append((time.perf_counter() - t0) / periods * 1e6)
    print(f"{label:<40s} best {min(runs):9.2f} µs   median {statistics.median(runs):9.2f} µs")


def main(argv: list[str] | None = None) -> None:
    args = sys.argv[1:] if argv is None else argv
    path = args[0] if args else DEFAULT_SCENARIO
    scenario = load_scenario(path)
    periods = int(args[1]) if len(args) > 1 else 2000
    ts = scenario.time.control_period_s
    cmds = [_firing_command(k * ts) for k in range(5 * periods + 1)]
    idles = [idle_command(k * ts) for k in range(20 * periods + 1)]
    world = World.from_scenario(scenario)

    def firing_apply_advance(n: int) -> None:
        for _ in range(n):
            world.apply(cmds[world.step_index])
            world.advance()

    def coast_apply_advance(n: int) -> None:
        for _ in range(n):
            world.apply(idles[world.step_index])
            world.advance()

    def truth(n: int) -> None:
        for _ in range(n):
            world.truth()

    print(f"scenario {scenario.name}: {scenario.substeps} RK4 steps of {scenario.time.integration_step_s} s per period")
    firing_apply_advance(1)  # compile or load the compiled cores
    world.truth()
    world = World.from_scenario(scenario)
    _time("apply()+advance(), firing", firing_apply_advance, periods)
    if scenario.fault is not None:
        world = World.from_scenario(
            load_scenario(path, overrides=["fault.onset_s=0.05", f"fault.duration_s={10.0 * periods * ts}"])
        )
        _time("apply()+advance(), firing, fault active", firing_apply_advance, periods)
    world = World.from_scenario(scenario)
    _time("apply()+advance(), coasting", coast_apply_advance, periods)
    _time("truth()", truth, periods)
    n_run = scenario.n_steps
    world = World.from_scenario(scenario)
    t0 = time.perf_counter()
    firing_apply_advance(n_run // 5)
    per = (time.perf_counter() - t0) / (n_run // 5)
    print(f"whole run estimate ({n_run} periods, firing): {per * n_run:.3f} s CPU for {scenario.time.duration_s} s")


if __name__ == "__main__":
    main()
