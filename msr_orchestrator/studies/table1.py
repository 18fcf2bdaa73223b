"""``msr-table1``: the paper's Table 1 on this project's public parameter set, judged on held-out seeds.

Three disjoint seed sets (the command refuses sets that overlap):

1. *Selection* (``--seeds``, default 1-20): the reference scenario flown fault-free. For each FDI
   design (the paper's, the improved one of Remark 1, a plain observer without the Padé
   augmentation) J_T = margin x the largest armed fault-free ‖r‖ over these flights (decision 32).
   Nothing else is computed from them.
2. *Validation, fault-free* (``--validation-seeds``, default 101-130): the same scenario fault-free,
   replayed at each J_T: false alarms, and the false-alarm rate per hour of armed flight with its
   95 % one-sided Poisson upper bound.
3. *Validation, faults* (``--fault-seeds``, default 201-201): each thruster stuck fully open at
   1200 s for 60 s, on every seed of the set: the detection and isolation times of Table 1. The
   part of these flights before the onset is fault-free flight too, so it adds to the false-alarm
   count and exposure (once per seed: it does not depend on which thruster fails later).

The FDI does not act on the flight, so replaying it on recorded flights is exact (see
:mod:`msr_orchestrator.studies.fast_path`); each worker flies one flight and replays every design on
it, and sends back only the figures. Prints markdown; ``--out`` also writes it with the raw numbers.
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import math
import re
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from msr_common.cli_args import (
    MAX_SEED,
    Parser,
    choices_list,
    existing_file,
    float_in,
    output_dir,
    override,
    thruster_list,
    workers,
)
from msr_common.samples import FdiTrace
from msr_common.scenario import (
    Scenario,
    ScenarioError,
    apply_overrides,
    read_scenario_mapping,
    scenario_from_mapping,
)
from msr_fdi_node.decision import threshold_from_max
from msr_fdi_node.design import Design, cached_design, design_inputs
from msr_fdi_node.evaluation import EPS_S
from msr_fdi_node.fdi import fdi_from_scenario
from msr_fdi_node.rates import false_alarm_rate
from msr_orchestrator.studies.fast_path import fly, replay_fdi

PAPER_DETECTION_S = [1.1, 0.7, 0.5, 0.4, 0.4, 0.5, 0.7, 1.1]
PAPER_ISOLATION_S = [2.8, 1.8, 2.1, 2.1, 1.3, 4.0, 2.1, 2.1]
DESIGNS = ("paper", "improved", "plain")
ISOLATIONS = ("correlation", "direction")
ONSET_S = 1200.0
"""Fault onset of Table 1, s (the paper's case)."""
CONFIDENCE = 0.95
"""Level of the one-sided upper bound on the false-alarm rate."""
MAX_SET_SEEDS = 10_000
"""Largest seed set one option may name (each seed is a 1400 s flight, about 14 s of CPU with its replays)."""
NO_DECLARATION_M = 1e9
"""J_T of the selection replays: no declaration can happen, so every armed ‖r‖ is seen."""
_ITEM = re.compile(r"(\d+)(?:-(\d+))?")


def seed_set(text: str) -> tuple[int, ...]:
    """A set of scenario seeds: comma-separated seeds and inclusive ranges, e.g. ``1-20`` or ``101,105,110-112``.

    A bare number is refused: ``--seeds`` and ``--validation-seeds`` used to take a count, and reading
    ``20`` as the one seed 20 would silently change a study; one seed is written ``7-7``.

    Returns
    -------
    tuple of int
        The seeds, ascending, each in 0..MAX_SEED, none twice.
    """
    bare = text.strip()
    if re.fullmatch(r"\d+", bare):
        raise argparse.ArgumentTypeError(
            f"{text!r} is a bare number: give a seed set such as 1-20 or 3,5,9 (one seed: {bare}-{bare})"
        )
    seeds: list[int] = []
    for item in text.split(","):
        m = _ITEM.fullmatch(item.strip())
        if m is None:
            where = "" if item == text else f"{text!r}: "
            raise argparse.ArgumentTypeError(f"{where}{item!r} is not a seed or a range A-B")
        lo = int(m.group(1))
        hi = lo if m.group(2) is None else int(m.group(2))
        if hi > MAX_SEED:
            raise argparse.ArgumentTypeError(f"{text!r}: {hi} is not a seed in 0..{MAX_SEED}")
        if hi < lo:
            raise argparse.ArgumentTypeError(f"{text!r}: the range {item!r} is empty")
        if len(seeds) + hi - lo + 1 > MAX_SET_SEEDS:
            raise argparse.ArgumentTypeError(f"{text!r}: more than {MAX_SET_SEEDS} seeds")
        seeds += range(lo, hi + 1)
    ordered = sorted(seeds)
    twice = [a for a, b in itertools.pairwise(ordered) if a == b]
    if twice:
        raise argparse.ArgumentTypeError(f"{text!r}: seed {twice[0]} is given twice")
    return tuple(ordered)


def seed_set_or_none(text: str) -> tuple[int, ...]:
    """:func:`seed_set`, or ``none`` for no flight (the fault flights' pre-onset parts remain to judge false alarms)."""
    return () if text.strip() == "none" else seed_set(text)


def format_seeds(seeds: tuple[int, ...] | list[int]) -> str:
    """``seeds`` as the shortest ranges: (1, 2, 3, 7) -> ``1-3,7``; ``none`` for no seed."""
    if not seeds:
        return "none"
    out: list[str] = []
    for s in sorted(seeds):
        if out and int(out[-1].split("-")[-1]) == s - 1:
            out[-1] = f"{out[-1].split('-')[0]}-{s}"
        else:
            out.append(str(s))
    return ",".join(out)


def alarm_exposure(
    trace: FdiTrace, threshold_m: float, period_s: float, until_s: float = math.inf
) -> tuple[bool, float, float]:
    """Whether decision (32) declares before ``until_s``, the armed time at risk until then, and the largest ‖r‖.

    The time at risk is the armed samples with a finite ‖r‖ before ``until_s``, up to and including the
    first with ‖r‖ >= J_T (the decision latches, so a flight can raise at most one alarm; counting its
    time only up to that alarm keeps events / time an unbiased Poisson rate).

    Returns
    -------
    alarm : bool
    at_risk_s : float
        Seconds.
    max_norm_m : float
        Largest armed ‖r‖ before ``until_s`` (0 when none), m.
    """
    norm = trace.residual_norm
    idx = np.flatnonzero(trace.armed & np.isfinite(norm) & (trace.t_s < until_s - EPS_S))
    hits = idx[norm[idx] >= threshold_m]
    n_at_risk = int(np.searchsorted(idx, hits[0]) + 1) if hits.size else idx.size
    return bool(hits.size), n_at_risk * period_s, float(norm[idx].max()) if idx.size else 0.0


def _design(scenario: Scenario, name: str) -> Design:
    return cached_design(design_inputs(scenario, kind=name))


def _scenario(data: dict[str, Any], source: str, thruster: int | None, seed: int, overrides: list[str]) -> Scenario:
    """The scenario file's mapping ``data`` with the overrides, fault-free or ``thruster`` stuck open, at ``seed``.

    The steps of :func:`~msr_common.scenario.load_scenario`, on a mapping read once for the whole study.
    """
    fault = (
        [
            f"fault.thruster={thruster}",
            "fault.type=stuck_open",
            f"fault.onset_s={ONSET_S:g}",
            "fault.duration_s=60",
            "fault.value=null",
        ]
        if thruster
        else ["fault=null"]
    )
    mapping = apply_overrides(data, [*overrides, *fault])
    mapping["seed"] = seed
    return scenario_from_mapping(mapping, source=source)


def _with_isolation(s: Scenario, isolation: str) -> Scenario:
    return s.model_copy(update={"fdi": s.fdi.model_copy(update={"isolation": isolation})})


@dataclass(frozen=True)
class Job:
    """One flight for a worker: the resolved scenario to fly (seed and fault set) and the replays to run on it.

    The scenarios are all loaded and validated before the first flight, from one reading of the file.
    ``thresholds`` None: a selection flight (replays at :data:`NO_DECLARATION_M`); otherwise the J_T of
    each design, chosen on the selection flights.
    """

    scenario: Scenario
    designs: tuple[str, ...]
    isolations: tuple[str, ...]
    thresholds: dict[str, float] | None = None


def max_armed_norm(trace: FdiTrace) -> float:
    """Largest ‖r‖ while the decision test is armed."""
    return float(trace.residual_norm[trace.armed & np.isfinite(trace.residual_norm)].max())


def run_job(job: Job) -> dict[str, Any]:
    """Fly ``job`` and replay every design on it; only figures come back (a flight pickles to ~9 MB).

    Returns, per design: ``max_norm_m`` for a selection flight; ``alarm``, ``at_risk_s`` and
    ``max_norm_m`` (:func:`alarm_exposure`) for a fault-free validation flight; for a fault flight
    the same over its pre-onset part plus ``pre_onset_digest`` (equal digests are one noise
    realisation) and ``rows``, the ``fdi`` result of each isolation rule.
    """
    scenario = job.scenario
    thruster = None if scenario.fault is None else scenario.fault.thruster
    flight = fly(scenario)
    period = scenario.time.control_period_s
    out: dict[str, Any] = {"seed": scenario.seed, "thruster": thruster}
    for name in job.designs:
        design = _design(scenario, name)
        if job.thresholds is None:
            trace = replay_fdi(flight, fdi_from_scenario(scenario, design=design, threshold_m=NO_DECLARATION_M)).trace
            out[name] = {"max_norm_m": max_armed_norm(trace)}
            continue
        j_t = job.thresholds[name]
        res: dict[str, Any] = {"rows": {}}
        for isolation in job.isolations if thruster else job.isolations[:1]:
            # the isolation rule does not act on ‖r‖ or on decision (32): any replay gives the false alarms
            run = replay_fdi(
                flight, fdi_from_scenario(_with_isolation(scenario, isolation), design=design, threshold_m=j_t)
            )
            if not res["rows"]:
                until = ONSET_S if thruster else math.inf
                res["alarm"], res["at_risk_s"], res["max_norm_m"] = alarm_exposure(run.trace, j_t, period, until)
                if thruster:
                    before = run.trace.t_s < ONSET_S - EPS_S
                    data = np.concatenate([run.trace.residual_norm[before], run.trace.armed[before].astype(float)])
                    res["pre_onset_digest"] = hashlib.sha256(data.tobytes()).hexdigest()
            if thruster:
                res["rows"][isolation] = {"thruster": thruster, "seed": scenario.seed, **run.fdi_result().as_dict()}
        out[name] = res
    return out


def _false_alarms(validation: list[dict[str, Any]], faults: list[dict[str, Any]]) -> dict[str, Any]:
    """False alarms over the fault-free validation flights and the distinct pre-onset parts of the fault flights."""
    pre: dict[str, dict[str, Any]] = {}
    for f in faults:
        pre.setdefault(f["pre_onset_digest"], f)  # one realisation per seed: count it once
    parts = [*validation, *pre.values()]
    events = sum(bool(p["alarm"]) for p in parts)
    hours = sum(p["at_risk_s"] for p in parts) / 3600.0
    rate, upper = false_alarm_rate(events, hours, CONFIDENCE)  # exact Poisson bound χ²_c(2(k+1)) / (2T)
    return {
        "false_alarm_runs": sum(bool(v["alarm"]) for v in validation),
        "fault_free_runs": len(validation),
        "pre_onset_alarms": sum(bool(p["alarm"]) for p in pre.values()),
        "pre_onset_parts": len(pre),
        "false_alarm_events": events,
        "exposure_h": hours,
        "false_alarm_rate_per_h": rate,
        "false_alarm_rate_upper_per_h": upper,
        "pre_onset_max_norm_m": [p["max_norm_m"] for p in pre.values()],
    }


def evaluate_variants(
    design_name: str,
    isolations: list[str],
    selection: list[dict[str, Any]],
    validation: list[dict[str, Any]],
    faults: list[dict[str, Any]],
    margin: float,
) -> list[dict[str, Any]]:
    """One result per isolation rule for ``design_name``, from the workers' figures (:func:`run_job`).

    J_T comes from ``selection`` only; false alarms from ``validation`` and the pre-onset parts of
    ``faults``; the Table 1 rows from ``faults``.
    """
    selection_max = [s[design_name]["max_norm_m"] for s in selection]
    choice = threshold_from_max([np.array([m]) for m in selection_max], margin=margin)
    fa = _false_alarms([v[design_name] for v in validation], [f[design_name] for f in faults])
    return [
        {
            "design": design_name,
            "isolation": isolation,
            "threshold_m": choice.value,
            "threshold_text": choice.text(),
            "selection_seeds": [s["seed"] for s in selection],
            "selection_max_norm_m": selection_max,
            "validation_seeds": [v["seed"] for v in validation],
            "validation_max_norm_m": [v[design_name]["max_norm_m"] for v in validation],
            "fault_seeds": sorted({f["seed"] for f in faults}),
            **fa,
            "rows": [f[design_name]["rows"][isolation] for f in faults],
        }
        for isolation in isolations
    ]


def _worst(xs: list[float | None]) -> str:
    return "-" if any(x is None for x in xs) else f"{max(x for x in xs if x is not None):.1f}"


def _flights(n: int) -> str:
    return f"{n} flight" + ("" if n == 1 else "s")


def _cell(rows: list[dict[str, Any]], key: str) -> str:
    """A thruster's cell over its fault seeds: the worst time, and any wrong isolation as (Tn)."""
    text = _worst([r[key] for r in rows])
    if key == "isolation_time_s":
        wrong = sorted({r["isolated_thruster"] for r in rows if not r["correct"]}, key=lambda t: t or 0)
        text += "".join(f" (T{t})" for t in wrong)
    return text


def markdown(results: list[dict[str, Any]], meta: dict[str, Any]) -> str:
    """Table 1 beside the paper's, then per design and rule J_T, false alarms and the worst times."""
    thrusters = meta["thrusters"]
    n_fault_seeds = len(meta["fault_seeds"])
    head = "| thruster | " + " | ".join(str(i) for i in thrusters) + " |"
    rule = "|---|" + "---|" * len(thrusters)
    worst = "" if n_fault_seeds == 1 else f", worst over {n_fault_seeds} seeds"
    lines = [
        f"Stuck-open thruster at {ONSET_S:g} s for 60 s, `{meta['scenario']}`, N = {meta['window']}, "
        f"N_c = {meta['confirmation']}; J_T = {meta['margin']} x the largest armed fault-free ‖r‖ over the "
        "selection seeds.",
        "",
        f"- selection seeds (J_T only): {format_seeds(meta['selection_seeds'])} "
        f"({_flights(len(meta['selection_seeds']))}, fault-free)",
        f"- validation seeds (every figure below): fault-free {format_seeds(meta['validation_seeds'])} "
        f"({_flights(len(meta['validation_seeds']))}); faults {format_seeds(meta['fault_seeds'])} "
        f"(each thruster on each seed; their pre-onset parts count as fault-free flight)",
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
        per = [[row for row in r["rows"] if row["thruster"] == t] for t in thrusters]
        if r["design"] not in shown:  # detection does not depend on the isolation rule
            shown.add(r["design"])
            det = [_cell(rows, "detection_time_s") for rows in per]
            lines.append(f"| {r['design']}: detection (s){worst} | " + " | ".join(det) + " |")
        iso = [_cell(rows, "isolation_time_s") for rows in per]
        lines.append(f"| {r['design']}, {r['isolation']}: isolation (s){worst} | " + " | ".join(iso) + " |")
    lines += [
        "",
        "| design | isolation | J_T (m) | max ‖r‖, selection (m) | max ‖r‖, validation (m) | "
        "false-alarm flights, validation | false alarms / armed hours | false alarms per hour (95 % upper) | "
        "correct isolations | worst detection (s) | worst isolation (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        det = [row["detection_time_s"] for row in r["rows"]]
        iso = [row["isolation_time_s"] for row in r["rows"]]
        lines.append(
            f"| {r['design']} | {r['isolation']} | {r['threshold_m']:.4g} | {max(r['selection_max_norm_m']):.4g} | "
            f"{max([*r['validation_max_norm_m'], *r['pre_onset_max_norm_m']]):.4g} | "
            f"{r['false_alarm_runs']}/{r['fault_free_runs']} | "
            f"{r['false_alarm_events']} / {r['exposure_h']:.2f} h | "
            f"{r['false_alarm_rate_per_h']:.2g} (< {r['false_alarm_rate_upper_per_h']:.2g}) | "
            f"{sum(bool(x['correct']) for x in r['rows'])}/{len(r['rows'])} | "
            f"{_worst(det)} | {_worst(iso)} |"
        )
    lines += [
        "",
        "False alarms per hour: events over the armed time at risk of the validation flights (fault-free, "
        "and before the onset once per fault seed), with the exact one-sided Poisson upper bound "
        f"χ²_{CONFIDENCE:g}(2(k+1))/(2T) (3.0/T for no event).",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="msr-table1", description=__doc__.split("\n")[0])
    p.add_argument("--scenario", type=existing_file, default=Path("scenarios/stuck_open.yaml"))
    p.add_argument(
        "--seeds",
        "--selection-seeds",
        dest="selection_seeds",
        type=seed_set,
        default=seed_set("1-20"),
        metavar="SET",
        help="selection seeds, fault-free, J_T is chosen from these only (default 1-20; e.g. 1-20 or 1,4,7-9)",
    )
    p.add_argument(
        "--validation-seeds",
        type=seed_set_or_none,
        default=seed_set("101-130"),
        metavar="SET",
        help="fault-free validation seeds: false alarms and their rate per hour (default 101-130; none: only the "
        "fault flights' pre-onset parts)",
    )
    p.add_argument(
        "--fault-seeds",
        type=seed_set,
        default=seed_set("201-201"),
        metavar="SET",
        help="validation seeds of the fault flights, each thruster on each (default 201-201: one seed)",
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
    named = {
        "--seeds": args.selection_seeds,
        "--validation-seeds": args.validation_seeds,
        "--fault-seeds": args.fault_seeds,
    }
    options = list(named)
    for i, later in enumerate(options):
        for earlier in options[:i]:
            # a held-out figure from a seed J_T was chosen on is not held out; a fault flight on a
            # fault-free validation seed repeats that flight before its onset (same noise)
            common = sorted(set(named[later]) & set(named[earlier]))
            if common:
                which = f"seed {common[0]} is" if len(common) == 1 else f"seeds {format_seeds(common)} are"
                p.error(
                    f"argument {later}: {which} also in {earlier}; "
                    "the selection (--seeds), validation (--validation-seeds) and fault (--fault-seeds) seed sets "
                    "must be disjoint"
                )
    designs, isolations, thrusters = args.designs, args.isolations, args.thrusters
    t0 = time.monotonic()
    try:
        # one reading of the file for every flight, and any scenario error before the first one
        data, src, extra = read_scenario_mapping(args.scenario), str(args.scenario), args.overrides
        selection_s = [_scenario(data, src, None, s, extra) for s in args.selection_seeds]
        validation_s = [_scenario(data, src, None, s, extra) for s in args.validation_seeds]
        fault_s = [_scenario(data, src, t, s, extra) for s in args.fault_seeds for t in thrusters]
    except ScenarioError as err:
        print(f"msr-table1: {err}", file=sys.stderr)
        return 2
    base = selection_s[0]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        selection = list(pool.map(run_job, [Job(s, tuple(designs), ()) for s in selection_s]))
        thresholds = {
            d: threshold_from_max([np.array([s[d]["max_norm_m"]]) for s in selection], margin=args.margin).value
            for d in designs
        }
        jobs = [Job(s, tuple(designs), tuple(isolations), thresholds) for s in [*validation_s, *fault_s]]
        done = list(pool.map(run_job, jobs))
    validation, faults = done[: len(args.validation_seeds)], done[len(args.validation_seeds) :]
    results = [r for d in designs for r in evaluate_variants(d, isolations, selection, validation, faults, args.margin)]
    meta = {
        "scenario": str(args.scenario),
        "window": base.fdi.window_samples,
        "confirmation": base.fdi.confirmation_samples,
        "margin": args.margin,
        "selection_seeds": list(args.selection_seeds),
        "validation_seeds": list(args.validation_seeds),
        "fault_seeds": list(args.fault_seeds),
        "thrusters": thrusters,
        "overrides": args.overrides,
        "confidence": CONFIDENCE,
        "wall_s": time.monotonic() - t0,
    }
    text = markdown(results, meta)
    print(text)
    for r in results[:: len(isolations)]:
        print(
            f"\n{r['design']}: {r['threshold_text']} (selection seeds {format_seeds(meta['selection_seeds'])})",
            file=sys.stderr,
        )
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "table1.md").write_text(text + "\n")
        (args.out / "table1.json").write_text(json.dumps({"meta": meta, "results": results}, indent=2) + "\n")
    return 0


def cli() -> None:
    sys.exit(main())


if __name__ == "__main__":
    cli()
