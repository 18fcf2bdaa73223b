"""``msr-replay BAG``: play a recorded bag back on sim time, or rerun the FDI on it.

Without ``--rerun-fdi`` the bag is published as recorded (for dashboards), paced at ``--speed``
(default 1). With ``--rerun-fdi`` the recorded FDI status is dropped, a fresh FDI node runs on the
recorded NAV and command topics with the recorded scenario's parameters and the ``--param``
overrides (dotted names, e.g. ``fdi.threshold_m=0.02``, or ``fdi.scheme=glr`` for another scheme),
and a new bag with every recorded topic and the new FDI status is written to ``--out`` (default
``<run>-rerun-<time>``).

A bag flown closed loop (``recovery.policy`` other than ``none``: it holds ``/msr/fdir/command``) is a
flight the recorded FDI steered: the recovery acted on its diagnosis. ``--rerun-fdi`` on it says so,
in its output and in ``result.json`` (``closed_loop_warning``): the new FDI's statuses are those it gives
on that flight, not on the flight it would itself have made; to see that, fly the scenario again with
``msr-run`` and the same ``--set`` overrides.

A damaged bag (cut short, a chunk that fails its CRC) is replayed as far as it can be read, with a
warning naming the file and how many messages were recovered; one of which nothing can be read is
refused.

Exit codes: 0 success, 1 a failure of a node (named), 2 an invalid bag, parameter or argument.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path
from typing import Any

from msr_common import cli_args, topics
from msr_common.lifecycle import RunInterruptedError
from msr_common.scenario import (
    ScenarioError,
    apply_overrides,
    read_scenario_mapping,
    scenario_from_mapping,
)
from msr_orchestrator.bag.reader import BagError, PartialBagWarning, topic_counts
from msr_orchestrator.graph.launch import GraphRun, RunFailureError
from msr_orchestrator.graph.run import check_fdi_scheme
from msr_orchestrator.graph.run_folder import RunFolder, RunFolderError, timestamped
from msr_orchestrator.graph.summary import run_result

CLOSED_LOOP_WARNING = (
    "this bag was flown closed loop (recovery.policy={policy}): the recovery acted on the recorded FDI's "
    "diagnosis, so a new FDI would have changed the flight itself. Its statuses here are those it gives on the "
    "recorded flight; to fly it, run: msr-run {scenario} --set recovery.policy={policy} {overrides}"
)
"""What ``--rerun-fdi`` says of a closed-loop bag."""


def _human(res: dict[str, Any]) -> str:
    f = res.get("fdi", {})
    det = "not detected" if f.get("detection_time_s") is None else f"detected {f['detection_time_s']:.1f} s"
    iso = (
        "not isolated"
        if f.get("isolation_time_s") is None
        else (f"thruster {f['isolated_thruster']} isolated {f['isolation_time_s']:.1f} s")
    )
    text = (
        f"msr-replay: FDI rerun on {res['source_bag']} -> {res['bag']}\n"
        f"fdi: {det} and {iso} after the onset; J_T {f.get('threshold'):.4g} m; "
        f"false alarm: {'yes' if f.get('false_alarm') else 'no'}"
    )
    if res.get("closed_loop_warning"):
        text += f"\nmsr-replay: warning: {res['closed_loop_warning']}"
    return text


def main(argv: list[str] | None = None) -> int:
    p = cli_args.Parser(prog="msr-replay", description=__doc__.split("\n")[0])
    p.add_argument("bag", type=Path, help="a bag folder written by msr-run (RUN/bag)")
    p.add_argument("--rerun-fdi", action="store_true", help="drop the recorded FDI status and run a fresh FDI node")
    p.add_argument(
        "--param",
        dest="params",
        action="append",
        type=cli_args.override,
        default=[],
        metavar="NAME=VALUE",
        help="override a parameter of the rerun (a scenario field by its dotted name)",
    )
    p.add_argument("--out", type=cli_args.output_dir, help="run folder of the rerun")
    p.add_argument(
        "--speed",
        type=cli_args.parse_speed,
        default=None,
        metavar="max|FACTOR",
        help="pacing (default 1 for a plain replay, max for --rerun-fdi)",
    )
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    bag = args.bag
    scenario_file = bag.parent / "scenario.yaml"
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", PartialBagWarning)
            counts = topic_counts(bag)
    except BagError as err:
        print(f"msr-replay: {err}", file=sys.stderr)
        return 2
    for w in caught:
        print(f"msr-replay: warning: damaged bag, replaying what can be read: {w.message}", file=sys.stderr)
    if args.params and not args.rerun_fdi:
        print("msr-replay: --param only applies with --rerun-fdi", file=sys.stderr)
        return 2
    try:
        mapping = read_scenario_mapping(scenario_file)
        scenario = scenario_from_mapping(apply_overrides(mapping, args.params), source=str(scenario_file))
        if args.rerun_fdi:
            check_fdi_scheme(scenario.fdi.scheme)
    except (ScenarioError, ValueError) as err:
        print(f"msr-replay: {err}", file=sys.stderr)
        return 2
    speed = (0.0 if args.rerun_fdi else 1.0) if args.speed is None else args.speed
    closed_loop_warning = None
    if args.rerun_fdi:
        missing = [t for t in (topics.NAV_SOLUTION, topics.THRUSTER_COMMAND) if t not in counts]
        if missing:
            print(f"msr-replay: {bag}: no {', '.join(missing)} recorded, the FDI cannot be rerun", file=sys.stderr)
            return 2
        nodes: tuple[str, ...] = (topics.PLAYER, topics.FDI, topics.RECORDER)
        record = sorted({*counts, topics.FDI_STATUS})
        if topics.FDIR_COMMAND in counts:
            closed_loop_warning = CLOSED_LOOP_WARNING.format(
                policy=scenario.recovery.policy,
                scenario=scenario_file,
                overrides=" ".join(f"--set {o}" for o in args.params),
            ).rstrip()
            print(f"msr-replay: warning: {closed_loop_warning}", file=sys.stderr)
    else:
        nodes, record = (topics.PLAYER,), []
    out = args.out or bag.parent.with_name(timestamped(f"{bag.parent.name}-{'rerun' if args.rerun_fdi else 'replay'}"))
    try:
        folder = RunFolder.create(out, scenario)
    except RunFolderError as err:
        print(f"msr-replay: {err}", file=sys.stderr)
        return 2
    graph = GraphRun(
        scenario,
        folder.path,
        nodes=nodes,
        speed=speed,
        driver=topics.PLAYER,
        extra_params={
            topics.PLAYER: {
                "run.bag_in": str(bag.resolve()),
                "run.drop_topics": [topics.FDI_STATUS] if args.rerun_fdi else [""],
            },
            topics.RECORDER: {"run.record_topics": record or [""]},
        },
    )
    try:
        graph.run()
    except RunFailureError as err:
        print(f"msr-replay: failed: {err}\n{err.log_tail}", file=sys.stderr)
        return 1
    except RunInterruptedError as err:
        print(f"msr-replay: {err}", file=sys.stderr)
        return 128 + err.signum
    if not args.rerun_fdi:
        print(f"msr-replay: played {sum(counts.values())} messages of {bag}")
        return 0
    res = {
        "bag": str(folder.bag_dir),
        "source_bag": str(bag),
        "params": args.params,
        "closed_loop_warning": closed_loop_warning,
        **run_result(scenario, folder.bag_dir),
    }
    folder.finish(res, args.json, _human)
    return 0


def cli() -> None:
    sys.exit(main())


if __name__ == "__main__":
    cli()
