"""``msr-run SCENARIO.yaml``: run the node graph on one scenario and record every topic.

Exit codes: 0 success, 1 a run failure (the node is named), 2 an invalid scenario or
argument, 130, 143 and 129 when stopped by SIGINT, SIGTERM and SIGHUP (a closed terminal).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

from msr_common import topics
from msr_common.cli_args import Parser, existing_file, output_dir, override, parse_speed, positive_seconds, seed
from msr_common.dispersions import with_drawn
from msr_common.lifecycle import RunInterruptedError
from msr_common.progress import Progress
from msr_common.scenario import BUILTIN_SCHEMES, ScenarioError, load_scenario
from msr_orchestrator.bag.reader import BagError, topic_counts
from msr_orchestrator.graph.launch import GraphRun, RunFailureError
from msr_orchestrator.graph.run_folder import RunFolder, RunFolderError, timestamped
from msr_orchestrator.graph.summary import run_result


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="msr-run", description=__doc__.split("\n")[0])
    p.add_argument("scenario", type=existing_file, help="scenario YAML file (see scenarios/)")
    p.add_argument("--out", type=output_dir, help="run folder (default runs/<scenario>-<time>)")
    p.add_argument(
        "--speed",
        type=parse_speed,
        default=0.0,
        metavar="max|FACTOR",
        help="'max' (default): as fast as the graph allows; FACTOR: sim seconds per wall second",
    )
    p.add_argument("--seed", type=seed, help="replaces the scenario's seed (0..2^32-1)")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        type=override,
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario field by its dotted path (repeatable)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    p.add_argument("--without-fdi", action="store_true", help="run the graph without the FDI node")
    p.add_argument("--compression", choices=("none", "zstd"), default="none", help="MCAP chunk compression")
    p.add_argument(
        "--stall-timeout",
        type=positive_seconds,
        default=10.0,
        metavar="S",
        help="fail when sim time does not advance for S wall seconds (default 10)",
    )
    return p


def check_fdi_scheme(name: str) -> None:
    """Import a user's ``fdi.scheme`` as its FDI node will, so that a bad one fails before anything starts.

    Raises
    ------
    ValueError
        Naming ``fdi.scheme`` and why (:func:`msr_fdi_node.schemes.scheme_class`).
    """
    if name in BUILTIN_SCHEMES:
        return  # nothing to import; and this process need not load the FDI design's scipy for it
    from msr_fdi_node.schemes import scheme_class

    scheme_class(name)


def _human(res: dict[str, Any]) -> str:
    lines = [
        f"msr-run: {res['scenario']} (seed {res['seed']}): {res['sim_s']:.1f} s of sim time in "
        f"{res['wall_s']:.1f} s wall ({res['real_time_factor']:.0f}x real time while stepping)",
    ]
    f = res["fault"]
    if f is None:
        lines.append("fault: none")
    else:
        value = f" (value {f['value']})" if f["value"] is not None else ""
        lines.append(
            f"fault: thruster {f['thruster']} {f['type']}{value} from {f['onset_s']:.1f} s to {f['end_s']:.1f} s"
        )
    if res["dispersions"] is not None:
        dispersed = ", ".join(res["dispersions"]["source"]) or "the drawn values given"
        lines.append(f"dispersions: {dispersed} (drawn values in result.json)")
    p, v = res["final_relative_position_m"], res["final_relative_velocity_mps"]
    lines.append(
        f"final relative position (LVLH): [{p[0]:+.4f}, {p[1]:+.4f}, {p[2]:+.4f}] m, "
        f"{res['final_position_error_m']:.4f} m from the capture point"
    )
    lines.append(
        f"final relative velocity (LVLH): [{v[0]:+.5f}, {v[1]:+.5f}, {v[2]:+.5f}] m/s; "
        f"attitude error {res['final_attitude_error_deg']:.3f} deg"
    )
    lines.append(_capture_text(res["capture"]))
    lines.append(_safety_text(res["safety"]))
    if "fdi" in res:
        d = res["fdi"]
        if d["detected"]:
            when = "" if d["detection_time_s"] is None else f" {d['detection_time_s']:.1f} s after the onset"
            lines.append(
                f"fdi: fault detected{when}; isolated thruster {d['isolated_thruster']}"
                + ("" if d["isolation_time_s"] is None else f" {d['isolation_time_s']:.1f} s after the onset")
                + ("" if d["correct"] is None else (" (correct)" if d["correct"] else " (WRONG)"))
            )
            if d["detected_by"] is not None:
                lines.append(f"fdi: declared by the {d['detected_by']} test" + _estimate_text(d))
        else:
            lines.append("fdi: no fault declared")
        tests = []
        if _finite(d["threshold"]):
            ff = d["max_fault_free_norm"]
            ff_text = "n/a (no armed sample before the onset)" if ff is None else f"{ff:.4g} m"
            tests.append(f"threshold J_T {d['threshold']:.4g} m; max fault-free |r| {ff_text}")
        if _finite(d.get("statistic_threshold")):
            fs = d["max_fault_free_statistic"]
            tests.append(
                f"GLR h {d['statistic_threshold']:.4g}; max fault-free statistic {'n/a' if fs is None else f'{fs:.4g}'}"
            )
        lines.append(f"fdi: {'; '.join(tests)}; false alarm: {'yes' if d['false_alarm'] else 'no'}")
    lines += _recovery_lines(res.get("recovery"))
    lines.append(f"bag: {res['bag']} ({res['messages']} messages on {res['topics']} topics)")
    run_dir = Path(res["bag"]).parent
    lines.append(f"next: msr-report {run_dir} --out {run_dir / 'report'}   (figures and a summary of this run)")
    return "\n".join(lines)


def _capture_text(c: dict[str, Any]) -> str:
    """'capture: at 1310.4 s (7.1 s early); 0.052 m from the capture point (lateral ..., axial ...), ...'."""
    errors = (
        f"{c['position_error_m']:.3f} m from the capture point (lateral {c['lateral_error_m']:.3f} m, axial "
        f"{c['axial_error_m']:+.3f} m), {c['velocity_error_mps']:.4f} m/s, attitude {c['attitude_error_deg']:.2f} deg"
    )
    if c["achieved"]:
        lost = c["time_s"] - c["planned_time_s"]
        return f"capture: at {c['time_s']:.1f} s ({abs(lost):.1f} s {'late' if lost > 0 else 'early'}); {errors}"
    return f"capture: NOT achieved; at {c['errors_at_s']:.1f} s (planned {c['planned_time_s']:.1f} s): {errors}"


def _safety_text(s: dict[str, Any]) -> str:
    """'safety: corridor kept; closest approach 0.95 m (keep-out kept); delta-v 0.21 m/s, ...' of a ``safety``."""
    corridor = (
        f"corridor LEFT at {s['corridor_left_s']:.1f} s, by up to {s['corridor_excess_max_deg']:.2f} deg "
        f"({s['corridor_excess_max_m']:.3f} m)"
        if s["corridor_left"]
        else "corridor kept"
    )
    keep_out = "ENTERED" if s["keep_out_violated"] else "kept"
    spent = (
        "delta-v and propellant not recorded"
        if s["delta_v_mps"] is None
        else f"delta-v {s['delta_v_mps']:.4f} m/s, propellant {s['propellant_kg']:.4f} kg"
    )
    return (
        f"safety: {corridor}; closest approach {s['closest_approach_m']:.3f} m (keep-out {keep_out}); {spent}; "
        f"CAM {'triggered' if s['cam_triggered'] else 'not triggered'}"
    )


def _recovery_lines(r: dict[str, Any] | None) -> list[str]:
    """'recovery (switch_branch): at 1201.9 s, FDI isolated thruster 1: ...' per action of a ``recovery``."""
    if r is None:
        return []
    head = f"recovery ({r['policy']})"
    if not r["actions"]:
        return [f"{head}: no action"]
    lines = [f"{head}: at {a['t_s']:.1f} s, {a['reason']}" for a in r["actions"]]
    if r["cam_time_s"] is not None:
        lines.append(f"{head}: CAM {'completed (hold point reached)' if r['cam_completed'] else 'NOT completed'}")
    return lines


def _finite(x: Any) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def _estimate_text(d: dict[str, Any]) -> str:
    """'; estimated stuck_closed, psi 0.93 (error 0.07), onset error 2.5 s, kind right' from an ``fdi`` result."""
    if d["fault_kind"] is None:
        return ""
    symbol = "psi" if d["fault_kind"] in ("stuck_closed", "loss_of_efficiency") else "c"
    text = f"; estimated {d['fault_kind']}"
    if d["magnitude"] is not None:
        text += f", {symbol} {d['magnitude']:.2f}"
        if d["magnitude_error"] is not None:
            text += f" (error {d['magnitude_error']:.2f})"
    if d["onset_error_s"] is not None:
        text += f", onset {d['onset_error_s']:+.1f} s from the truth"
    if d["kind_correct"] is not None:
        text += ", kind right" if d["kind_correct"] else ", kind WRONG"
    return text


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        # The run's resolved scenario: its drawn errors written in, so that its scenario.yaml and every
        # node's parameters fly this chaser again whatever the seed; no node draws them itself.
        scenario = with_drawn(load_scenario(args.scenario, overrides=args.overrides, seed=args.seed))
        if not args.without_fdi:
            check_fdi_scheme(scenario.fdi.scheme)
        nodes = topics.graph_nodes(scenario.recovery.policy, with_fdi=not args.without_fdi)
    except (ScenarioError, ValueError) as err:
        print(f"msr-run: invalid scenario: {err}", file=sys.stderr)
        return 2
    try:
        folder = RunFolder.create(
            args.out or Path("runs") / timestamped(scenario.name, f"-seed{scenario.seed}"), scenario
        )
    except RunFolderError as err:
        print(f"msr-run: {err}", file=sys.stderr)
        return 2
    graph = GraphRun(
        scenario,
        folder.path,
        nodes=nodes,
        speed=args.speed,
        compression=args.compression,
        stall_timeout_s=args.stall_timeout,
    )
    wall0 = time.monotonic()

    def show(prog: Progress) -> None:
        if not args.json and sys.stderr.isatty():
            print(
                f"\r  t = {prog.step * scenario.time.control_period_s:7.1f} s of {scenario.time.duration_s:.1f} s",
                end="",
                file=sys.stderr,
                flush=True,
            )

    try:
        prog = graph.run(on_progress=show)
    except RunFailureError as err:
        print(f"\nmsr-run: run failed: {err}", file=sys.stderr)
        if err.log_tail:
            print(f"--- last log lines of {err.node} ---\n{err.log_tail}", file=sys.stderr)
        print(f"msr-run: what was recorded is in {folder.bag_dir}", file=sys.stderr)
        return 1
    except RunInterruptedError as err:
        print(f"\nmsr-run: {err}; nodes stopped, what was recorded is in {folder.bag_dir}", file=sys.stderr)
        return 128 + err.signum
    if not args.json and sys.stderr.isatty():
        print(file=sys.stderr)
    recorder = graph.procs[topics.RECORDER]
    if recorder.returncode != 0:
        print(
            f"msr-run: run failed: node {topics.RECORDER} exited with code {recorder.returncode}\n"
            f"{graph.log_tail(topics.RECORDER)}",
            file=sys.stderr,
        )
        return 1
    wall_s = time.monotonic() - wall0
    sim_s = prog.step * scenario.time.control_period_s
    stepping = max(prog.wall_now - prog.wall_start, 1e-9)
    try:
        counts = topic_counts(folder.bag_dir)
        res: dict[str, Any] = {
            "scenario": scenario.name,
            "seed": scenario.seed,
            "bag": str(folder.bag_dir),
            **run_result(scenario, folder.bag_dir),
            "wall_s": wall_s,
            "sim_s": sim_s,
            "real_time_factor": sim_s / stepping,
            "messages": sum(counts.values()),
            "topics": len(counts),
        }
    except (BagError, RuntimeError) as err:
        print(f"msr-run: run failed: the bag cannot be read back: {err}", file=sys.stderr)
        return 1
    folder.finish(res, args.json, _human)
    return 0


def cli() -> None:
    sys.exit(main())


if __name__ == "__main__":
    cli()
