"""``msr-campaign SPEC.yaml --out DIR``: many fault scenarios on the in-process fast path.

The spec enumerates thrusters x fault types x onsets x seeds, plus fault-free runs, over a base
scenario, in selection and validation seed sets. Each run flies the scenario once with the graph's cores
(:mod:`msr_orchestrator.studies.fast_path`), replays every FDI scheme of the spec on that flight, and
writes one row per scheme to ``DIR/results.csv`` as soon as it ends, so an interrupted campaign
continues where it stopped; a run that raises is recorded as failed with its error and does not
stop the others. ``DIR/spec.yaml`` and ``DIR/version.txt`` keep what produced the table,
``DIR/aggregates.md`` the detection, false-alarm and isolation statistics per scheme (from the
validation seeds) and ``DIR/roc.png`` each scheme's threshold sweep. A spec's variants fly every run once
each, on the same seeds, side by side in the aggregates; a dispersed run's rows carry the errors it flew, and
``DIR/sensitivity.png`` shows the fault-free maxima against the most influential one.

``--engine local`` (default) runs a process pool on this machine; ``--engine dask`` sends the same
runs to a dask.distributed cluster, a LocalCluster on 127.0.0.1 unless ``--scheduler`` names one.

Exit codes: 0 done (failed runs included, they are in the table), 2 an invalid spec or argument,
128 + the signal when stopped by SIGINT, SIGTERM or SIGHUP (130, 143, 129; the finished rows are kept).
"""

from __future__ import annotations

import csv
import json
import signal
import sys
import time
from dataclasses import replace
from importlib.metadata import version
from pathlib import Path
from typing import Any

from msr_common.cli_args import Parser, existing_file, output_dir, workers
from msr_common.dispersions import draw, drawn_columns
from msr_common.lifecycle import STOP_SIGNALS
from msr_common.scenario import Dispersions, ScenarioError, load_scenario
from msr_fdi_node.schemes import scheme_from_scenario
from msr_orchestrator.studies.campaign.aggregates import roc_figure, sensitivity_figure
from msr_orchestrator.studies.campaign.engines import DaskEngine, Engine, LocalEngine, with_scheme
from msr_orchestrator.studies.campaign.outcome_aggregates import campaign_markdown, latency_figure
from msr_orchestrator.studies.campaign.spec import CampaignError, RunSpec, enumerate_runs, load_spec

BASE_COLUMNS = [
    "run_id",
    "scheme",
    "seed_set",
    "status",
    "error",
    "seed",
    "thruster",
    "fault_type",
    "value",
    "onset_s",
    "duration_s",
    "detected",
    "detection_time_s",
    "isolated_thruster",
    "correct",
    "isolation_time_s",
    "false_alarm",
    "max_fault_free_norm",
    "max_fault_norm",
    "threshold",
    "detection_late",
    "isolation_late",
    "detected_by",
    "fault_kind",
    "kind_correct",
    "magnitude",
    "magnitude_error",
    "onset_error_s",
    "max_fault_free_statistic",
    "max_fault_statistic",
    "statistic_threshold",
    "fault_free_s",
    "armed_before_onset_s",
    "deficit_impulse_ns",
    "sim_s",
    "wall_s",
]
"""The columns of results.csv before variants and dispersions (a table with these alone still resumes)."""
DRAWN_COLUMNS = list(drawn_columns(draw(Dispersions(), seed=0, control_period_s=1.0, nav_latency_s=0.0)))
"""The errors a dispersed run flew, ``drawn.<parameter>[.<thruster>][.<axis>]``
(:func:`msr_common.dispersions.drawn_columns`); the names of every draw, here of a scenario that disperses
nothing."""
OUTCOME_COLUMNS = [
    "captured",
    "capture_time_lost_s",
    "corridor_left",
    "corridor_excess_max_deg",
    "closest_approach_m",
    "keep_out_violated",
    "cam_triggered",
    "cam_completed",
    "delta_v_mps",
    "recovery_policy",
    "recovery_added_latency_s",
    "recovery_action",
    "recovery_time_s",
    "recovery_thruster",
]
"""Each row's flight, as ``result.json`` gives it (:func:`~msr_orchestrator.studies.campaign.engines.flight_cells`):
the capture and the time lost, the corridor, the closest approach and the keep-out sphere, the CAM and whether it
reached its hold point, the Δv spent, the recovery's policy and added latency (s), and, closed loop, its first
action, that action's stamp (s) and the thruster it answered (empty open loop)."""
DISPERSION_COLUMNS = [*BASE_COLUMNS[:2], "variant", *BASE_COLUMNS[2:], *DRAWN_COLUMNS]
"""The columns of results.csv before the outcome columns (a table with these still resumes, without them)."""
COLUMNS = [*DISPERSION_COLUMNS, *OUTCOME_COLUMNS]
"""One row per run and scheme (:class:`msr_fdi_node.evaluation.FdiResult` gives the FDI cells).
``max_fault_free_norm`` / ``max_fault_free_statistic`` (armed, before the onset) and ``max_fault_norm`` /
``max_fault_statistic`` (armed, while the fault is active), with ``threshold`` (J_T) and
``statistic_threshold``, let any other threshold be evaluated from the rows: a threshold sweep without
rerunning. ``fault_free_s`` is the armed time before the onset or the first false alarm (the exposure to
false alarms), ``armed_before_onset_s`` the same not stopped at a false alarm (the exposure at a swept
threshold that raises none). ``deficit_impulse_ns`` is the impulse the faulty thruster was commanded to
deliver while the fault was active, N s. ``variant`` is the spec's variant (empty without variants); the
``drawn.*`` columns (:data:`DRAWN_COLUMNS`) are empty for a run without dispersions, so one header serves
every spec."""


def read_done(results: Path) -> dict[tuple[str, str], dict[str, str]]:
    """The rows of ``results`` by (run id, scheme); none when the campaign has not started."""
    if not results.exists():
        return {}
    with results.open(newline="") as f:
        return {(r["run_id"], r["scheme"]): r for r in csv.DictReader(f)}


def _is_done(run: RunSpec, done_schemes: set[str]) -> bool:
    """A run is done when each of its schemes has a row (any row, when it runs the scenario's own scheme)."""
    return bool(done_schemes) and done_schemes.issuperset(run.schemes)


def _unfinished(runs: list[RunSpec], done: dict[tuple[str, str], Any]) -> list[RunSpec]:
    """The runs of ``runs`` that some scheme's row is missing from, each with only the schemes still to replay;
    ``done`` keyed by (run id, scheme)."""
    schemes: dict[str, set[str]] = {}
    for run_id, scheme in done:
        schemes.setdefault(run_id, set()).add(scheme)
    todo = []
    for r in runs:
        have = schemes.get(r.run_id, set())
        if not _is_done(r, have):
            todo.append(replace(r, schemes=tuple(s for s in r.schemes if s not in have)) if have else r)
    return todo


class _Progress:
    def __init__(self, total: int, already: int) -> None:
        self.total, self.done, self.t0, self.start_done = total, already, time.monotonic(), already

    def tick(self, failed: int) -> None:
        self.done += 1
        rate = (self.done - self.start_done) / max(time.monotonic() - self.t0, 1e-9)
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        bar = "#" * int(30 * self.done / self.total)
        print(
            f"\r[{bar:<30}] {self.done}/{self.total} runs, {rate * 60:.1f} runs/min, ETA {eta:.0f} s"
            f"{f', {failed} failed' if failed else ''}",
            end="",
            file=sys.stderr,
            flush=True,
        )


def run_campaign(spec_path: Path, out: Path, workers: int, engine: str = "local", scheduler: str | None = None) -> int:
    """Run (or resume) the campaign of ``spec_path`` into ``out``; the exit code (0, or 128 + the stop signal).

    Raises :class:`CampaignError` for an invalid spec or run, or an ``out`` that holds another campaign.
    """
    spec, base = load_spec(spec_path)
    runs = enumerate_runs(spec)
    dispersed = False
    for run in runs:  # every run validates before the first one starts
        try:
            scenario = load_scenario(base, overrides=list(run.overrides), seed=run.seed)
        except ScenarioError as err:
            raise CampaignError(f"{spec_path}: run {run.run_id}: {err}") from None
        dispersed = dispersed or scenario.dispersions is not None
    for i, name in enumerate(spec.schemes or ()):
        # a scheme that cannot be built stops the campaign before it starts, not in every row; built here,
        # its design is in the cache the forked workers inherit
        try:
            scheme_from_scenario(with_scheme(scenario, name))
        except Exception as err:
            raise CampaignError(
                f"{spec_path}: schemes.{i}={name!r} cannot be built: {type(err).__name__}: {err}"
            ) from None
    out.mkdir(parents=True, exist_ok=True)
    spec_text = spec_path.read_text()
    stored = out / "spec.yaml"
    if stored.exists() and stored.read_text() != spec_text:
        raise CampaignError(f"{out}: holds a campaign of another spec; choose another --out")
    stored.write_text(spec_text)
    (out / "version.txt").write_text(f"msr-fdi-emulator {version('msr-fdi-emulator')}\n")
    results = out / "results.csv"
    columns = COLUMNS
    if results.exists():
        with results.open(newline="") as f:
            header = next(csv.reader(f), [])
        if header == BASE_COLUMNS and not dispersed and spec.variants is None:
            columns = BASE_COLUMNS  # a table begun before variants and dispersions: nothing it lacks is needed
        elif header == BASE_COLUMNS:
            raise CampaignError(
                f"{results}: written before variants and dispersions (no variant and drawn.* columns), which this "
                "spec has; choose another --out"
            )
        elif header == DISPERSION_COLUMNS:
            columns = DISPERSION_COLUMNS  # a table begun before the outcome columns goes on without them
        elif header != COLUMNS:
            raise CampaignError(
                f"{results}: written by another version of msr-campaign (columns differ); choose another --out"
            )
    done = read_done(results)
    todo = _unfinished(runs, done)
    progress = _Progress(len(runs), len(runs) - len(todo))
    failed = sum(1 for r in done.values() if r["status"] != "ok")
    new_file = not results.exists()
    interrupted = 0  # the stop signal received, 0 none
    lost = ""  # the run the engine lost, if it lost one

    def _interrupt(signum: int, _frame: object) -> None:
        nonlocal interrupted
        interrupted = signum

    previous = {s: signal.signal(s, _interrupt) for s in STOP_SIGNALS}
    pool: Engine = LocalEngine(workers) if engine == "local" else DaskEngine(workers, scheduler)
    try:
        with results.open("a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=columns)
            if new_file:
                writer.writeheader()
            queue = iter(todo)
            pending: dict[Any, RunSpec] = {}  # handle -> its run
            while not interrupted and not lost:
                while len(pending) < 2 * workers and (nxt := next(queue, None)) is not None:
                    pending[pool.submit(base, nxt)] = nxt
                if not pending:
                    break
                ready = [a for a in pending if pool.done(a)]
                if not ready:
                    time.sleep(0.05)
                    continue
                for a in ready:
                    run = pending.pop(a)
                    try:
                        rows = pool.result(a)
                    except Exception as err:  # execute() records a run's own errors: this is the engine's
                        lost = f"{run.run_id} ({type(err).__name__}: {err})"
                        break
                    for row in rows:
                        if (row["run_id"], row["scheme"]) in done:  # kept from a session stopped mid-run
                            continue
                        writer.writerow({k: row.get(k) for k in columns})
                        failed += row["status"] != "ok"
                    f.flush()
                    progress.tick(failed)
    finally:
        pool.close()
        for s, handler in previous.items():
            signal.signal(s, handler)
    print(file=sys.stderr)
    finished = read_done(results)
    rows = list(finished.values())
    text = campaign_markdown(rows, len(runs))
    (out / "aggregates.md").write_text(text)
    roc_figure(rows, out / "roc.png")
    sensitivity_figure(rows, out / "sensitivity.png")
    latency_figure(rows, out / "latency.png")
    complete = len(runs) - len(_unfinished(runs, finished))
    if interrupted or lost:
        # a signal to the whole process group (Ctrl-C, kill) also stops the workers, which loses their runs
        why = "interrupted" if interrupted else f"a worker process was lost while flying {lost}"
        print(
            f"msr-campaign: {why}; {complete}/{len(runs)} runs are in {results}; run the same command again to finish",
            file=sys.stderr,
        )
        return 128 + interrupted if interrupted else 1
    print(text)
    return 0


def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="msr-campaign", description=__doc__.split("\n")[0])
    p.add_argument("spec", type=existing_file, help="campaign spec YAML (see scenarios/campaigns/)")
    p.add_argument("--out", type=output_dir, required=True, help="campaign folder (resumed when it exists)")
    p.add_argument(
        "--engine",
        choices=["local", "dask"],
        default="local",
        help="local: a process pool on this machine; dask: a dask.distributed cluster",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="dask scheduler address (default: a LocalCluster on 127.0.0.1 with --workers workers)",
    )
    p.add_argument("--workers", type=workers, default=2, help="worker processes (default 2)")
    p.add_argument("--list", action="store_true", help="print the run ids and exit")
    args = p.parse_args(argv)
    try:
        if args.list:
            spec, _ = load_spec(args.spec)
            print(json.dumps([r.run_id for r in enumerate_runs(spec)], indent=0))
            return 0
        if args.scheduler and args.engine != "dask":
            raise CampaignError("--scheduler needs --engine dask")
        return run_campaign(args.spec, args.out, args.workers, args.engine, args.scheduler)
    except CampaignError as err:
        print(f"msr-campaign: {err}", file=sys.stderr)
        return 2


def cli() -> None:
    sys.exit(main())


if __name__ == "__main__":
    cli()
