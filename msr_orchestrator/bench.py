"""``msr-bench graph``: the node graph's real-time factor against the middleware's limit.

Runs the reference scenario through the real graph at ``--speed max`` and, on the same
topology (same processes, topics, message sizes, QoS, executor and lockstep), the bare chain
of :mod:`msr_orchestrator.bare_chain` that does no computation; prints both real-time
factors and their ratio. Figures, not a pass/fail test: the machine is shared and noisy.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

from msr_common import topics
from msr_common.scenario import load_scenario
from msr_orchestrator.graph import GraphRun

BARE = "msr_orchestrator.bare_chain"


def graph_rtf(scenario_path: Path, overrides: list[str], bare: bool, work: Path) -> dict[str, float]:
    s = load_scenario(scenario_path, overrides=overrides)
    run_dir = work / ("bare" if bare else "graph")
    g = GraphRun(s, run_dir)
    if bare:
        g.modules = {n: BARE for n in topics.ALL_NODES}
        # a bare node subscribes to /clock as bytes, which the sim-time clock's typed subscription forbids
        g.extra_params = {n: {"use_sim_time": False} for n in topics.ALL_NODES}
    t0 = time.monotonic()
    prog = g.run()
    wall = time.monotonic() - t0
    stepping = prog.wall_now - prog.wall_start
    sim = prog.step * s.time.control_period_s
    return {
        "sim_s": sim,
        "stepping_wall_s": stepping,
        "rtf": sim / stepping,
        "total_wall_s": wall,
        "ms_per_step": 1e3 * stepping / max(prog.step, 1),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="msr-bench", description=__doc__.split("\n")[0])
    p.add_argument("what", choices=["graph"], help="graph: node graph vs bare message chain")
    p.add_argument("--scenario", type=Path, default=Path("scenarios/stuck_open.yaml"))
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--repeat", type=int, default=1, help="runs of each, the best is kept")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="msr-bench-") as tmp:
        best: dict[str, dict[str, float]] = {}
        for i in range(args.repeat):
            for kind in ("bare", "graph"):
                r = graph_rtf(args.scenario, args.overrides, kind == "bare", Path(tmp) / f"{kind}{i}")
                if kind not in best or r["rtf"] > best[kind]["rtf"]:
                    best[kind] = r
    out = {
        "machine": f"{platform.machine()}, {platform.python_implementation()} {platform.python_version()}",
        "graph": best["graph"],
        "bare_chain": best["bare"],
        "ratio_bare_over_graph": best["bare"]["rtf"] / best["graph"]["rtf"],
    }
    if args.json:
        print(json.dumps(out))
        return 0
    g, b = best["graph"], best["bare"]
    print(f"msr-bench graph ({out['machine']}, {args.scenario}, {g['sim_s']:.0f} s of sim time, best of {args.repeat})")
    print(f"  {'':12} {'real-time factor':>17} {'ms per step':>12} {'stepping wall s':>16}")
    print(f"  {'node graph':12} {g['rtf']:17.1f} {g['ms_per_step']:12.3f} {g['stepping_wall_s']:16.2f}")
    print(f"  {'bare chain':12} {b['rtf']:17.1f} {b['ms_per_step']:12.3f} {b['stepping_wall_s']:16.2f}")
    print(f"  bare chain / node graph = {out['ratio_bare_over_graph']:.2f} (1.0: at the middleware's limit)")
    return 0


def cli() -> None:
    sys.exit(main())


if __name__ == "__main__":
    cli()
