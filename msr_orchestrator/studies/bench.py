"""``msr-bench``: one table of the project's speed figures, each beside its reference measured in the same run.

- the node graph's real-time factor at ``--speed max`` against the bare message chain of
  :mod:`msr_orchestrator.studies.bare_chain` on the same topology (same processes, topics, message sizes,
  QoS, executor and lockstep, no computation);
- the in-process fast path's real-time factor against the graph's;
- the FDI per-sample time and the NAV-to-FDI latency in the graph paced at ``--speed``;
- campaign throughput (runs of 1400 s per minute) with 1 and 2 workers;
- recording: bytes per sim second and messages per wall second written, and the bag's size
  without and with zstd chunk compression;
- compilation of the cores: once with an empty numba cache (a fresh clone), and per process afterwards.

Each figure has its target (issue 10) beside it.

Figures, not a pass/fail test: the machine is shared and noisy. ``--only`` picks some of them.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
from pathlib import Path
from typing import Any

from msr_common.cli_args import Parser, choices_list, existing_file, float_in, int_in, override
from msr_common.lifecycle import RunInterruptedError, interruptible
from msr_common.scenario import ScenarioError, load_scenario
from msr_orchestrator.studies import bench_measures as m

PARTS = ("graph", "fast", "fdi", "campaign", "recording", "compile")
FDI_OVERRIDES = ["time.duration_s=300", "fault.onset_s=200"]
"""The paced FDI timing flies 300 s (thruster 1 stuck open at 200 s): 3001 samples."""
CAMPAIGN_DURATION_S = 1400.0
"""The reference approach's length: the campaign target is in runs of 1400 s."""


def measure(args: Any, work: Path) -> dict[str, Any]:
    """Every figure of ``args.only``, as plain numbers (the ``--json`` output)."""
    out: dict[str, Any] = {
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} "
        f"{platform.python_version()}",
        "scenario": str(args.scenario),
        "overrides": args.overrides,
    }
    parts = args.only
    if {"graph", "fast", "recording"} & set(parts):
        best: dict[str, dict[str, Any]] = {}
        for i in range(args.repeat):
            for kind in ("bare", "graph") if "graph" in parts else ("graph",):
                r = m.graph_rtf(args.scenario, args.overrides, kind == "bare", work / f"{kind}{i}")
                if kind not in best or r["rtf"] > best[kind]["rtf"]:
                    best[kind] = r
        out["graph"] = best["graph"]
        if "bare" in best:
            out["bare_chain"] = best["bare"]
    if "fast" in parts:
        out["fast_path"] = max(
            (m.fast_path_rtf(args.scenario, args.overrides) for _ in range(args.repeat)), key=lambda r: r["rtf"]
        )
    if "fdi" in parts:
        out["fdi"] = m.fdi_timing(args.scenario, args.overrides or FDI_OVERRIDES, args.speed, work / "fdi")
    if "campaign" in parts:
        out["campaign"] = [
            m.campaign_throughput(args.scenario, w, args.campaign_runs, CAMPAIGN_DURATION_S, work) for w in (1, 2)
        ]
    if "recording" in parts:
        g = out["graph"]
        out["recording"] = m.recording_figures(Path(g["bag"]), g["sim_s"], g["stepping_wall_s"])
    if "compile" in parts:
        out["compile"] = m.compilation(work)
    return out


def table(r: dict[str, Any]) -> list[str]:
    """The figures as a markdown table: figure, value, the reference measured in the same run, ratio."""
    rows = ["| figure | value | reference, same run | ratio | target |", "|---|---|---|---|---|"]
    g, b = r.get("graph"), r.get("bare_chain")
    if g is not None and b is not None:
        rows.append(
            f"| node graph, `--speed max`: real-time factor ({g['ms_per_step']:.2f} ms per step) | {g['rtf']:.1f} "
            f"| bare message chain {b['rtf']:.1f} ({b['ms_per_step']:.2f} ms per step) | "
            f"bare / graph = {b['rtf'] / g['rtf']:.2f} | ≥ 100, bare / graph ≤ 1.5 |"
        )
    if (f := r.get("fast_path")) is not None and g is not None:
        rows.append(
            f"| in-process fast path, one core: real-time factor | {f['rtf']:.0f} | node graph {g['rtf']:.1f} "
            f"| fast / graph = {f['rtf'] / g['rtf']:.1f} | ≥ 2000 |"
        )
    if (d := r.get("fdi")) is not None:
        rows.append(
            f"| FDI per-sample time (`Fdi.step`, message, publish), paced {d['speed']:g}x, p50 / p99 "
            f"| {d['callback_p50_us']:.0f} / {d['callback_p99_us']:.0f} µs "
            f"| `Fdi.step` alone in the node {d['core_p50_us']:.0f} / {d['core_p99_us']:.0f} µs | | p99 ≤ 200 µs |"
        )
        rows.append(
            f"| NAV publish → FDI status publish latency, p50 / p99 "
            f"| {d['latency_p50_us']:.0f} / {d['latency_p99_us']:.0f} µs | | | p99 ≤ 5000 µs |"
        )
    if (c := r.get("campaign")) is not None:
        one, two = c
        rows.append(
            f"| campaign throughput, 2 workers ({two['runs']} runs of {CAMPAIGN_DURATION_S:g} s) "
            f"| {two['runs_per_min']:.1f} runs/min | 1 worker {one['runs_per_min']:.1f} runs/min "
            f"| {two['runs_per_min'] / one['runs_per_min']:.2f} | ≥ 300 runs/min |"
        )
    if (w := r.get("recording")) is not None and g is not None:
        rows.append(f"| recording: bytes per sim second | {w['bytes_per_sim_s'] / 1e3:.1f} kB | | | |")
        rows.append(
            f"| recording: messages written per wall second | {w['messages_per_wall_s']:.0f} "
            f"| {w['messages']} messages in {g['stepping_wall_s']:.1f} s | | |"
        )
        rows.append(
            f"| bag of the run ({g['sim_s']:.0f} s of sim time), zstd chunks | {w['zstd_bytes'] / 1e6:.2f} MB "
            f"| no compression {w['bytes'] / 1e6:.2f} MB | {w['zstd_ratio']:.2f} | |"
        )
    if (c := r.get("compile")) is not None:
        rows.append(
            f"| compiling the cores, empty cache (fresh clone) | {c['compile_s']:.1f} s "
            f"| the same short flight compiled: {c['warm_flight_s']:.2f} s; imports {c['import_s']:.1f} s | | ≤ 60 s |"
        )
        rows.append(f"| loading the compiled cores, per process afterwards | {c['load_s']:.2f} s | | | ≤ 2 s |")
    return rows


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="msr-bench", description=__doc__.split("\n")[0])
    p.add_argument("--only", type=choices_list(PARTS), default=list(PARTS), help=f"some of {','.join(PARTS)}")
    p.add_argument("--scenario", type=existing_file, default=Path("scenarios/stuck_open.yaml"))
    p.add_argument("--set", dest="overrides", action="append", type=override, default=[], metavar="KEY=VALUE")
    p.add_argument("--repeat", type=int_in(1, 100), default=1, help="runs of the graph and fast path, best kept")
    p.add_argument("--speed", type=float_in(0.0, 1e4, lo_open=True), default=10.0, help="FDI timing: pacing factor")
    p.add_argument(
        "--campaign-runs",
        type=int_in(2, 800),
        default=48,
        help="runs of the throughput campaign (thrusters 1..8 x seeds; rounded up to whole seeds)",
    )
    p.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    args = p.parse_args(argv)
    try:
        load_scenario(args.scenario, overrides=args.overrides)  # refused here, before any node starts
    except ScenarioError as err:
        print(f"msr-bench: invalid scenario: {err}", file=sys.stderr)
        return 2
    try:
        with interruptible(), tempfile.TemporaryDirectory(prefix="msr-bench-") as tmp:
            r = measure(args, Path(tmp))
    except RunInterruptedError as err:
        print(f"msr-bench: {err}; what it started is stopped", file=sys.stderr)
        return 128 + err.signum
    if args.json:
        print(json.dumps(r))
        return 0
    extra = f" {' '.join(args.overrides)}" if args.overrides else ""
    print(f"msr-bench ({r['machine']}; {args.scenario}{extra}; best of {args.repeat})\n")
    print("\n".join(table(r)))
    return 0


def cli() -> None:
    sys.exit(main())


if __name__ == "__main__":
    cli()
