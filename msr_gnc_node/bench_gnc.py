"""Timing of the allocation, of one GNC step and of one NAV sample (prints figures; not a test).

Run: ``.venv/bin/python -m msr_gnc_node.bench_gnc [scenario.yaml]``. Each figure is the best of three
passes (the first call of a pass, which may load compiled code, is not timed).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from msr_common import rotations
from msr_common.samples import Truth
from msr_common.scenario import load_scenario

from .allocation import ThrusterAllocator
from .gnc import Gnc
from .nav_model import NavModel


def _per_call_us(fn: Callable[[np.ndarray], object], args: list, repeat: int = 3) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for a in args:
            fn(a)
        best = min(best, (time.perf_counter() - t0) / len(args))
    return best * 1e6


def _per_step_us(make: Callable[[], Callable[[Any], object]], inputs: list, repeat: int = 3) -> float:
    """Mean time per call of a fresh stateful ``make()`` over ``inputs`` in order, best of ``repeat`` passes."""
    best = np.inf
    for _ in range(repeat):
        fn = make()
        fn(inputs[0])
        t0 = time.perf_counter()
        for a in inputs[1:]:
            fn(a)
        best = min(best, (time.perf_counter() - t0) / (len(inputs) - 1))
    return best * 1e6


def main() -> None:
    path = sys.argv[1] if len(sys.argv) > 1 else str(Path(__file__).resolve().parents[1] / "scenarios/fault_free.yaml")
    s = load_scenario(path)
    al = ThrusterAllocator.of(s.thrusters)
    rng = np.random.default_rng(0)
    small = [np.concatenate([rng.normal(0, 0.1, 3), rng.normal(0, 1.0, 3)]) for _ in range(5000)]
    inside = [al.wrench(rng.uniform(0, 1, 8) * (rng.uniform(size=8) < 0.6)) for _ in range(5000)]
    outside = [rng.normal(0, 1, 6) * np.array([40, 40, 40, 80, 80, 80.0]) for _ in range(1000)]
    print(f"allocation, approach-size wrenches : {_per_call_us(al.allocate_wrench, small):7.1f} us/call")
    print(f"allocation, random feasible        : {_per_call_us(al.allocate_wrench, inside):7.1f} us/call")
    print(f"allocation, mostly infeasible      : {_per_call_us(al.allocate_wrench, outside):7.1f} us/call")
    truths = []
    for k in range(3000):
        t = k * s.time.control_period_s
        truths.append(
            Truth(
                t_s=t,
                position_lvlh_m=np.array([-20.0 + 0.02 * t, 0.0, 0.0]),
                velocity_lvlh_mps=np.array([0.02, 0.0, 0.0]),
                q_lvlh_body=np.array([0.0, 0.0, 0.0, 1.0]),
                rate_body_radps=np.zeros(3),
                q_inertial_lvlh=rotations.from_rotation_vector(np.array([0.0, -8.5e-4 * t, 0.0])),
                target_position_inertial_m=np.zeros(3),
                target_velocity_inertial_mps=np.zeros(3),
            )
        )
    nav = NavModel.from_scenario(s)
    samples = [nav.sample(tr) for tr in truths]
    step_us = _per_step_us(lambda: Gnc.from_scenario(s).step, samples)
    sample_us = _per_step_us(lambda: NavModel.from_scenario(s).sample, truths)
    print(f"Gnc.step                           : {step_us:7.1f} us/call")
    print(f"NavModel.sample                    : {sample_us:7.1f} us/call")


if __name__ == "__main__":
    main()
