"""Time Fdi.step on synthetic samples and print p50/p99 (not a test).

Usage: ``python -m msr_fdi_node.benchmark [scenario.yaml] [n_steps]``.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

from msr_common.scenario import load_scenario
from msr_fdi_node.fdi import fdi_from_scenario
from msr_fdi_node.synthetic import simulate_linear


def main(argv: list[str] | None = None) -> None:
    args = sys.argv[1:] if argv is None else argv
    path = Path(args[0]) if args else Path(__file__).resolve().parents[1] / "scenarios" / "stuck_open.yaml"
    n = int(args[1]) if len(args) > 1 else 3000
    sc = load_scenario(path)
    for isolation in ("correlation", "direction"):
        scn = sc.model_copy(update={"fdi": sc.fdi.model_copy(update={"isolation": isolation})})
        fdi = fdi_from_scenario(scn, threshold_m=0.02)
        d = fdi.design
        run = simulate_linear(
            d.A_model[:6, :6], d.mass_kg, d.thruster_matrix, n, fault_thruster=3, fault_onset_s=n * 0.05
        )
        times = np.empty(n)
        declared = n
        for k, (nav, cmd) in enumerate(zip(run.navs, run.commands, strict=True)):
            t0 = time.perf_counter()
            status = fdi.step(nav, cmd)
            times[k] = time.perf_counter() - t0
            if status.detected and declared == n:
                declared = k
        us = times * 1e6
        print(
            f"Fdi.step [{scn.fdi.design}, {isolation}, {scn.fdi.combination}] over {n} steps: "
            f"p50 {np.percentile(us, 50):.1f} us, p99 {np.percentile(us, 99):.1f} us, max {us.max():.1f} us"
        )
        # the first call of each compiled part loads it (the max); the declaration starts the isolation
        before, after = us[1:declared], us[declared + 1 :]
        print(
            f"    p50 before the declaration {np.percentile(before, 50):.1f} us ({before.size} steps), "
            f"after it {np.percentile(after, 50) if after.size else math.nan:.1f} us ({after.size} steps)"
        )


if __name__ == "__main__":
    main()
