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

import numpy as np

from msr_common import topics
from msr_common.scenario import load_scenario
from msr_orchestrator.graph import GraphRun
from msr_ros.timing import read_timing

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


def fdi_timing(scenario_path: Path, overrides: list[str], speed: float, work: Path) -> dict[str, float]:
    """FDI per-sample time and NAV-publish to FDI-publish latency, paced at ``speed``, µs."""
    s = load_scenario(scenario_path, overrides=overrides)
    nav_file, fdi_file = work / "nav_timing.txt", work / "fdi_timing.txt"
    g = GraphRun(
        s,
        work / "paced",
        speed=speed,
        extra_params={topics.NAV: {"run.timing_file": str(nav_file)}, topics.FDI: {"run.timing_file": str(fdi_file)}},
    )
    g.run()
    nav, fdi = read_timing(nav_file), read_timing(fdi_file)
    callback = np.array([d for _, d, _ in fdi.values()]) / 1e3
    core = np.array([c for _, _, c in fdi.values()]) / 1e3
    latency = np.array([w - nav[t][0] for t, (w, _, _) in fdi.items() if t in nav]) / 1e3
    return {
        "samples": float(len(callback)),
        "callback_p50_us": float(np.percentile(callback, 50)),
        "callback_p99_us": float(np.percentile(callback, 99)),
        "core_p50_us": float(np.percentile(core, 50)),
        "core_p99_us": float(np.percentile(core, 99)),
        "latency_p50_us": float(np.percentile(latency, 50)),
        "latency_p99_us": float(np.percentile(latency, 99)),
        "speed": speed,
        "sim_s": s.time.duration_s,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="msr-bench", description=__doc__.split("\n")[0])
    p.add_argument(
        "what",
        choices=["graph", "fdi"],
        help="graph: node graph vs bare message chain; fdi: FDI callback time and NAV-to-FDI latency",
    )
    p.add_argument("--scenario", type=Path, default=Path("scenarios/stuck_open.yaml"))
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--repeat", type=int, default=1, help="runs of each, the best is kept")
    p.add_argument("--json", action="store_true")
    p.add_argument("--speed", type=float, default=10.0, help="fdi: pacing factor (default 10)")
    args = p.parse_args(argv)
    if args.what == "fdi":
        overrides = args.overrides or ["time.duration_s=300", "fault.onset_s=200"]
        with tempfile.TemporaryDirectory(prefix="msr-bench-") as tmp:
            r = fdi_timing(args.scenario, overrides, args.speed, Path(tmp))
        if args.json:
            print(json.dumps(r))
        else:
            print(
                f"msr-bench fdi ({platform.machine()}, {args.scenario} {' '.join(overrides)}, "
                f"paced at {args.speed:g}x, "
                f"{r['samples']:.0f} samples)"
            )
            print(
                f"  Fdi.step (the pure core):                         p50 {r['core_p50_us']:.0f} us, "
                f"p99 {r['core_p99_us']:.0f} us"
            )
            print(
                f"  FDI per-sample time (Fdi.step + message + publish): p50 {r['callback_p50_us']:.0f} us, "
                f"p99 {r['callback_p99_us']:.0f} us"
            )
            print(
                f"  NAV publish -> FDI status publish latency:       p50 {r['latency_p50_us']:.0f} us, "
                f"p99 {r['latency_p99_us']:.0f} us"
            )
        return 0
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
