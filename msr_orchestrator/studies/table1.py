"""``msr-table1``: the paper's Table 1, reproduced on this project's public parameter set.

1. Fly the reference scenario fault-free on ``--seeds`` seeds (J_T is chosen from these) and on
   ``--validation-seeds`` further seeds (false alarms are counted on these, which J_T never saw).
2. Fly each of the 8 thrusters stuck fully open at 1200 s for 60 s (seed 1).
3. For each FDI design (the paper's, the improved one of Remark 1, and a plain observer without
   the Padé augmentation), replay the FDI on the same flights: J_T = margin x the largest armed
   fault-free ‖r‖ over the selection seeds, then detection and isolation times per thruster.

The FDI does not act on the flight, so replaying it on recorded flights is exact (see
:mod:`msr_orchestrator.studies.fast_path`). Prints markdown; ``--out`` also writes it with the raw numbers.
"""

from __future__ import annotations

import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from msr_common.cli_args import (
    Parser,
    choices_list,
    existing_file,
    float_in,
    int_in,
    output_dir,
    override,
    thruster_list,
    workers,
)
from msr_common.scenario import Scenario, ScenarioError, load_scenario
from msr_fdi_node.decision import threshold_from_max
from msr_fdi_node.design import Design, cached_design, design_inputs
from msr_fdi_node.fdi import fdi_from_scenario
from msr_orchestrator.studies.fast_path import Flight, fly, replay_fdi

PAPER_DETECTION_S = [1.1, 0.7, 0.5, 0.4, 0.4, 0.5, 0.7, 1.1]
PAPER_ISOLATION_S = [2.8, 1.8, 2.1, 2.1, 1.3, 4.0, 2.1, 2.1]
DESIGNS = ("paper", "improved", "plain")
ISOLATIONS = ("correlation", "direction")


def _design(scenario: Scenario, name: str) -> Design:
    return cached_design(design_inputs(scenario, kind=name))


def _scenario(path: Path, thruster: int | None, seed: int, overrides: list[str]) -> Scenario:
    fault = (
        [
            f"fault.thruster={thruster}",
            "fault.type=stuck_open",
            "fault.onset_s=1200",
            "fault.duration_s=60",
            "fault.value=null",
        ]
        if thruster
        else ["fault=null"]
    )
    return load_scenario(path, overrides=[*overrides, *fault], seed=seed)


def _fly(args: tuple[Path, int | None, int, list[str]]) -> Flight:
    return fly(_scenario(*args))


def max_armed_norm(flight: Flight, design: Design) -> float:
    """Largest ‖r‖ while the decision test is armed; with no declaration possible (J_T = 1e9)."""
    trace = replay_fdi(flight, fdi_from_scenario(flight.scenario, design=design, threshold_m=1e9)).trace
    return float(trace.residual_norm[trace.armed & np.isfinite(trace.residual_norm)].max())


def _with_isolation(s: Scenario, isolation: str) -> Scenario:
    return s.model_copy(update={"fdi": s.fdi.model_copy(update={"isolation": isolation})})


def evaluate_variants(
    design_name: str,
    isolations: list[str],
    selection: list[Flight],
    validation: list[Flight],
    faults: list[Flight],
    margin: float,
) -> list[dict[str, Any]]:
    """J_T from the selection flights, false alarms on all fault-free ones, Table 1 rows on the faults.

    A fault-free run raises a false alarm exactly when an armed ‖r‖ reaches J_T (decision 32), so
    the fault-free maxima give the false alarms without a replay at J_T.
    """
    design = _design(faults[0].scenario, design_name)
    selection_max = [max_armed_norm(f, design) for f in selection]
    validation_max = [max_armed_norm(f, design) for f in validation]
    choice = threshold_from_max([np.array([m]) for m in selection_max], margin=margin)
    j_t = choice.value
    out = []
    for isolation in isolations:
        rows = [
            replay_fdi(f, fdi_from_scenario(_with_isolation(f.scenario, isolation), design=design, threshold_m=j_t))
            .fdi_result()
            .as_dict()
            for f in faults
        ]
        out.append(
            {
                "design": design_name,
                "isolation": isolation,
                "threshold_m": j_t,
                "threshold_text": choice.text(),
                "selection_max_norm_m": selection_max,
                "validation_max_norm_m": validation_max,
                "false_alarm_runs": sum(m >= j_t for m in [*selection_max, *validation_max]),
                "fault_free_runs": len(selection) + len(validation),
                "rows": rows,
            }
        )
    return out


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.1f}"


def _worst(xs: list[float | None]) -> str:
    return "-" if any(x is None for x in xs) else f"{max(x for x in xs if x is not None):.1f}"


def markdown(results: list[dict[str, Any]], meta: dict[str, Any]) -> str:
    thrusters = meta["thrusters"]
    head = "| thruster | " + " | ".join(str(i) for i in thrusters) + " |"
    rule = "|---|" + "---|" * len(thrusters)
    lines = [
        f"Stuck-open thruster at 1200 s for 60 s, `{meta['scenario']}`, correlation rule with majority vote, "
        f"N = {meta['window']}, "
        f"N_c = {meta['confirmation']}; J_T = {meta['margin']} x the largest armed fault-free ‖r‖ over "
        f"{meta['seeds']} seeds; false alarms counted on those and {meta['validation_seeds']} more.",
        "",
        head,
        rule,
        "| Fonod et al. Table 1: detection (s) | "
        + " | ".join(f"{PAPER_DETECTION_S[i - 1]:.1f}" for i in thrusters)
        + " |",
        "| Fonod et al. Table 1: isolation (s) | "
        + " | ".join(f"{PAPER_ISOLATION_S[i - 1]:.1f}" for i in thrusters)
        + " |",
    ]
    shown: set[str] = set()
    for r in results:
        if r["design"] not in shown:  # detection does not depend on the isolation rule
            shown.add(r["design"])
            det = [_fmt(row["detection_time_s"]) for row in r["rows"]]
            lines.append(f"| {r['design']}: detection (s) | " + " | ".join(det) + " |")
        iso = [
            _fmt(row["isolation_time_s"]) + ("" if row["correct"] else f" (T{row['isolated_thruster']})")
            for row in r["rows"]
        ]
        lines.append(f"| {r['design']}, {r['isolation']}: isolation (s) | " + " | ".join(iso) + " |")
    lines += [
        "",
        "| design | isolation | J_T (m) | max fault-free ‖r‖, selection (m) | max, validation (m) | false-alarm runs | "
        "correct isolations | worst detection (s) | worst isolation (s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        det = [row["detection_time_s"] for row in r["rows"]]
        iso = [row["isolation_time_s"] for row in r["rows"]]
        lines.append(
            f"| {r['design']} | {r['isolation']} | {r['threshold_m']:.4g} | {max(r['selection_max_norm_m']):.4g} | "
            f"{max(r['validation_max_norm_m'], default=float('nan')):.4g} | "
            f"{r['false_alarm_runs']}/{r['fault_free_runs']} | "
            f"{sum(bool(x['correct']) for x in r['rows'])}/{len(r['rows'])} | "
            f"{_worst(det)} | {_worst(iso)} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="msr-table1", description=__doc__.split("\n")[0])
    p.add_argument("--scenario", type=existing_file, default=Path("scenarios/stuck_open.yaml"))
    p.add_argument(
        "--seeds", type=int_in(1, 10_000), default=20, help="fault-free seeds J_T is chosen from (default 20)"
    )
    p.add_argument(
        "--validation-seeds", type=int_in(0, 10_000), default=10, help="further fault-free seeds (default 10)"
    )
    p.add_argument(
        "--margin", type=float_in(1.0, 100.0), default=1.1, help="J_T = margin x max fault-free norm (default 1.1)"
    )
    p.add_argument(
        "--designs", type=choices_list(DESIGNS), default=list(DESIGNS), help=f"comma-separated, from {DESIGNS}"
    )
    p.add_argument(
        "--isolations",
        type=choices_list(ISOLATIONS),
        default=list(ISOLATIONS),
        help="comma-separated isolation rules: correlation (eq. 33, the paper's), direction",
    )
    p.add_argument("--thrusters", type=thruster_list, default=list(range(1, 9)), help="comma-separated, 1..8")
    p.add_argument("--set", dest="overrides", action="append", type=override, default=[], metavar="KEY=VALUE")
    p.add_argument("--workers", type=workers, default=2)
    p.add_argument("--out", type=output_dir, help="folder for table1.md and table1.json")
    args = p.parse_args(argv)
    designs, isolations, thrusters = args.designs, args.isolations, args.thrusters
    try:
        base = _scenario(args.scenario, None, 1, args.overrides)
    except ScenarioError as err:
        print(f"msr-table1: {err}", file=sys.stderr)
        return 2
    t0 = time.monotonic()
    jobs = [(args.scenario, None, seed, args.overrides) for seed in range(1, args.seeds + args.validation_seeds + 1)]
    jobs += [(args.scenario, t, 1, args.overrides) for t in thrusters]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        flights = list(pool.map(_fly, jobs))
    ff = flights[: args.seeds + args.validation_seeds]
    selection, validation, faults = ff[: args.seeds], ff[args.seeds :], flights[len(ff) :]
    results = [r for d in designs for r in evaluate_variants(d, isolations, selection, validation, faults, args.margin)]
    meta = {
        "scenario": str(args.scenario),
        "window": base.fdi.window_samples,
        "confirmation": base.fdi.confirmation_samples,
        "margin": args.margin,
        "seeds": args.seeds,
        "validation_seeds": args.validation_seeds,
        "thrusters": thrusters,
        "overrides": args.overrides,
        "wall_s": time.monotonic() - t0,
    }
    text = markdown(results, meta)
    print(text)
    for r in results[:: len(isolations)]:
        print(f"\n{r['design']}: {r['threshold_text']}", file=sys.stderr)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "table1.md").write_text(text + "\n")
        (args.out / "table1.json").write_text(json.dumps({"meta": meta, "results": results}, indent=2) + "\n")
    return 0


def cli() -> None:
    sys.exit(main())


if __name__ == "__main__":
    cli()
