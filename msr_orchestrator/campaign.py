"""``msr-campaign SPEC.yaml --out DIR``: many fault scenarios on the in-process fast path.

The spec enumerates thrusters x fault types x onsets x seeds, plus fault-free runs, over a base
scenario. Each run flies the scenario with the graph's cores (:mod:`msr_orchestrator.inprocess`)
and writes one row to ``DIR/results.csv`` as soon as it ends, so an interrupted campaign
continues where it stopped; a run that raises is recorded as failed with its error and does not
stop the others. ``DIR/spec.yaml`` and ``DIR/version.txt`` keep what produced the table, and
``DIR/aggregates.md`` the detection, false-alarm and isolation statistics.

``--engine local`` (default) runs a process pool on this machine; ``--engine dask`` sends the same
runs to a dask.distributed cluster, a LocalCluster on 127.0.0.1 unless ``--scheduler`` names one.

Exit codes: 0 done (failed runs included, they are in the table), 2 an invalid spec or argument,
130 interrupted (the finished rows are kept).
"""

from __future__ import annotations

import argparse
import csv
import json
import multiprocessing
import signal
import sys
import time
import traceback
from dataclasses import dataclass
from importlib.metadata import version
from multiprocessing.pool import AsyncResult
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from msr_common.scenario import ScenarioError, load_scenario
from msr_orchestrator.inprocess import run_inprocess

COLUMNS = [
    "run_id",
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
    "sim_s",
    "wall_s",
]
"""``max_fault_free_norm`` (armed, before the onset) and ``max_fault_norm`` (armed, while the fault
is active) let any other threshold be evaluated from the rows: a threshold sweep without rerunning."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class FaultKind(_Strict):
    type: Literal["stuck_open", "stuck_closed", "stuck_at", "loss_of_efficiency"]
    value: Annotated[float, Field(ge=0.0, le=1.0)] | None = None


class SeedRange(_Strict):
    first: Annotated[int, Field(ge=0)]
    count: Annotated[int, Field(ge=1, le=100000)]

    def seeds(self) -> list[int]:
        return list(range(self.first, self.first + self.count))


class Faults(_Strict):
    thrusters: Annotated[list[Annotated[int, Field(ge=1, le=8)]], Field(min_length=1)]
    kinds: Annotated[list[FaultKind], Field(min_length=1)]
    onsets_s: Annotated[list[Annotated[float, Field(ge=0.0)]], Field(min_length=1)]
    duration_s: Annotated[float, Field(gt=0.0)]
    seeds: SeedRange


class CampaignSpec(_Strict):
    base: str
    """Base scenario file, relative to the spec file."""
    overrides: list[str] = []
    """KEY=VALUE applied to every run (validated like ``msr-run --set``)."""
    faults: Faults | None = None
    fault_free_seeds: SeedRange | None = None


@dataclass(frozen=True)
class RunSpec:
    run_id: str
    seed: int
    overrides: tuple[str, ...]
    thruster: int | None = None
    fault_type: str | None = None
    value: float | None = None
    onset_s: float | None = None
    duration_s: float | None = None


class CampaignError(ValueError):
    """An invalid spec; the message names the file and the field."""


def load_spec(path: Path) -> tuple[CampaignSpec, Path]:
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as err:
        raise CampaignError(f"{path}: cannot read the spec ({err.strerror})") from None
    except yaml.YAMLError as err:
        raise CampaignError(f"{path}: not valid YAML ({err})") from None
    if not isinstance(data, dict):
        raise CampaignError(f"{path}: the spec must be a mapping of fields")
    try:
        spec = CampaignSpec.model_validate(data)
    except ValidationError as err:
        fields = "; ".join(
            f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']} (given {e.get('input')!r})" for e in err.errors()
        )
        raise CampaignError(f"{path}: {fields}") from None
    base = (path.parent / spec.base).resolve()
    if spec.faults is None and spec.fault_free_seeds is None:
        raise CampaignError(f"{path}: faults and fault_free_seeds are both absent: nothing to run")
    return spec, base


def enumerate_runs(spec: CampaignSpec) -> list[RunSpec]:
    """Every run of the spec, in a fixed order, each with a stable id."""
    runs = []
    common = tuple(spec.overrides)
    if spec.faults is not None:
        f = spec.faults
        for kind in f.kinds:
            for thruster in f.thrusters:
                for onset in f.onsets_s:
                    for seed in f.seeds.seeds():
                        value = f"-v{kind.value:g}" if kind.value is not None else ""
                        run_id = f"{kind.type}{value}-t{thruster}-on{onset:g}-s{seed}"
                        over = (
                            *common,
                            f"fault.thruster={thruster}",
                            f"fault.type={kind.type}",
                            f"fault.onset_s={onset}",
                            f"fault.duration_s={f.duration_s}",
                            f"fault.value={'null' if kind.value is None else kind.value}",
                        )
                        runs.append(RunSpec(run_id, seed, over, thruster, kind.type, kind.value, onset, f.duration_s))
    if spec.fault_free_seeds is not None:
        for seed in spec.fault_free_seeds.seeds():
            runs.append(RunSpec(f"fault_free-s{seed}", seed, (*common, "fault=null")))
    return runs


def execute(base: Path, run: RunSpec) -> dict[str, Any]:
    """One run, in a worker process; never raises (a failure is a row with its error)."""
    row: dict[str, Any] = {
        "run_id": run.run_id,
        "seed": run.seed,
        "thruster": run.thruster,
        "fault_type": run.fault_type,
        "value": run.value,
        "onset_s": run.onset_s,
        "duration_s": run.duration_s,
    }
    t0 = time.monotonic()
    try:
        scenario = load_scenario(base, overrides=list(run.overrides), seed=run.seed)
        fdi_run = run_inprocess(scenario)
        row.update(fdi_run.result(), status="ok", error="", sim_s=scenario.time.duration_s)
        if scenario.fault is not None:
            a, t = fdi_run.arrays(), fdi_run.flight.t_s
            active = (t >= scenario.fault.onset_s - 1e-9) & (t < scenario.fault.end_s - 1e-9) & a["armed"]
            norms = a["residual_norm"][active & np.isfinite(a["residual_norm"])]
            row["max_fault_norm"] = float(norms.max()) if norms.size else None
    except Exception as err:  # a failed run is data, not the end of the campaign
        row.update(status="failed", error=f"{type(err).__name__}: {err}".replace("\n", " ")[:500])
        traceback.print_exc(file=sys.stderr)
    row["wall_s"] = round(time.monotonic() - t0, 3)
    return row


def _ignore_signals() -> None:
    """Workers leave Ctrl-C to the campaign, which stops them itself with SIGTERM (Pool.terminate);
    a forked worker would otherwise inherit the campaign's own handlers."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class LocalEngine:
    """A fork pool on this machine (the default)."""

    def __init__(self, workers: int) -> None:
        self.pool = multiprocessing.get_context("fork").Pool(workers, initializer=_ignore_signals)

    def submit(self, base: Path, run: RunSpec) -> AsyncResult[dict[str, Any]]:
        return self.pool.apply_async(execute, (base, run))

    @staticmethod
    def done(handle: AsyncResult[dict[str, Any]]) -> bool:
        return handle.ready()

    @staticmethod
    def result(handle: AsyncResult[dict[str, Any]]) -> dict[str, Any]:
        return handle.get()

    def close(self) -> None:
        # an unfinished run is simply redone next time; the finished ones are on disk already
        self.pool.terminate()
        self.pool.join()


class DaskEngine:
    """A dask.distributed cluster: the one at ``scheduler``, or a LocalCluster on 127.0.0.1.

    Workers must reach the same installation and the base scenario's path (a shared file system).
    """

    def __init__(self, workers: int, scheduler: str | None) -> None:
        from distributed import Client, LocalCluster

        self.cluster = None
        if scheduler is None:
            self.cluster = LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
            )
            self.client = Client(self.cluster)
        else:
            self.client = Client(scheduler)

    def submit(self, base: Path, run: RunSpec) -> Any:
        return self.client.submit(execute, base, run, key=f"msr-{run.run_id}", pure=False)

    @staticmethod
    def done(handle: Any) -> bool:
        return bool(handle.done())

    @staticmethod
    def result(handle: Any) -> dict[str, Any]:
        return handle.result()

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def read_done(results: Path) -> dict[str, dict[str, str]]:
    if not results.exists():
        return {}
    with results.open(newline="") as f:
        return {r["run_id"]: r for r in csv.DictReader(f)}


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
    spec, base = load_spec(spec_path)
    runs = enumerate_runs(spec)
    for run in runs:  # every run validates before the first one starts
        try:
            load_scenario(base, overrides=list(run.overrides), seed=run.seed)
        except ScenarioError as err:
            raise CampaignError(f"{spec_path}: run {run.run_id}: {err}") from None
    out.mkdir(parents=True, exist_ok=True)
    spec_text = spec_path.read_text()
    stored = out / "spec.yaml"
    if stored.exists() and stored.read_text() != spec_text:
        raise CampaignError(f"{out}: holds a campaign of another spec; choose another --out")
    stored.write_text(spec_text)
    (out / "version.txt").write_text(f"msr-fdi-emulator {version('msr-fdi-emulator')}\n")
    results = out / "results.csv"
    if results.exists():
        with results.open(newline="") as f:
            header = next(csv.reader(f), [])
        if header != COLUMNS:
            raise CampaignError(
                f"{results}: written by another version of msr-campaign (columns differ); choose another --out"
            )
    done = read_done(results)
    todo = [r for r in runs if r.run_id not in done]
    progress = _Progress(len(runs), len(runs) - len(todo))
    failed = sum(1 for r in done.values() if r["status"] != "ok")
    new_file = not results.exists()
    interrupted = False

    def _interrupt(_signum: int, _frame: object) -> None:
        nonlocal interrupted
        interrupted = True

    previous = signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    pool = LocalEngine(workers) if engine == "local" else DaskEngine(workers, scheduler)
    try:
        with results.open("a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=COLUMNS)
            if new_file:
                writer.writeheader()
            queue = iter(todo)
            pending: list[Any] = []
            while not interrupted:
                while len(pending) < 2 * workers and (nxt := next(queue, None)) is not None:
                    pending.append(pool.submit(base, nxt))
                if not pending:
                    break
                ready = [a for a in pending if pool.done(a)]
                if not ready:
                    time.sleep(0.05)
                    continue
                for a in ready:
                    pending.remove(a)
                    row = pool.result(a)
                    writer.writerow({k: row.get(k) for k in COLUMNS})
                    f.flush()
                    failed += row["status"] != "ok"
                    progress.tick(failed)
    finally:
        pool.close()
        signal.signal(signal.SIGINT, previous)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    print(file=sys.stderr)
    rows = list(read_done(results).values())
    (out / "aggregates.md").write_text(aggregates_markdown(rows, len(runs)))
    if interrupted:
        print(
            f"msr-campaign: interrupted; {len(rows)}/{len(runs)} runs are in {results}; "
            "run the same command again to finish",
            file=sys.stderr,
        )
        return 130
    print(aggregates_markdown(rows, len(runs)))
    return 0


def _f(x: str) -> float | None:
    return None if x in ("", "None") else float(x)


def _stats(xs: list[float]) -> str:
    if not xs:
        return "- | - | -"
    a = np.asarray(xs)
    return f"{np.median(a):.2f} | {np.percentile(a, 95):.2f} | {a.max():.2f}"


def aggregates_markdown(rows: list[dict[str, str]], planned: int) -> str:
    """The campaign's statistics from its result rows (as read back from results.csv)."""
    ok = [r for r in rows if r["status"] == "ok"]
    faulty = [r for r in ok if r["thruster"] not in ("", "None")]
    free = [r for r in ok if r["thruster"] in ("", "None")]
    detected = [r for r in faulty if r["detected"] == "True" and r["false_alarm"] == "False"]
    correct = [r for r in faulty if r["correct"] == "True"]
    fa_free = sum(r["false_alarm"] == "True" for r in free)
    fa_before = sum(r["false_alarm"] == "True" for r in faulty)
    hours = sum(float(r["sim_s"]) for r in free) / 3600.0
    lines = [
        f"runs: {len(rows)} of {planned} ({len(rows) - len(ok)} failed); {len(faulty)} with a fault, "
        f"{len(free)} fault-free ({hours:.2f} h of fault-free sim time)",
        "",
        "| figure | value |",
        "|---|---|",
        f"| detection rate | {len(detected)}/{len(faulty)} = {len(detected) / max(len(faulty), 1):.3f} |",
        f"| missed detections | {len(faulty) - len(detected)} |",
        f"| correct isolation rate | {len(correct)}/{len(faulty)} = {len(correct) / max(len(faulty), 1):.3f} |",
        f"| false alarms, fault-free runs | {fa_free}/{len(free)} runs, "
        f"{fa_free / hours if hours else float('nan'):.3f} per hour |",
        f"| false alarms before the onset, fault runs | {fa_before}/{len(faulty)} runs |",
        "",
        "| group | runs | detected | correct | detection median (s) | p95 | worst | "
        "correct isolation median (s) | p95 | worst |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    groups: dict[str, list[dict[str, str]]] = {}
    for r in faulty:
        kind = r["fault_type"] + ("" if r["value"] in ("", "None") else f" {float(r['value']):g}")
        groups.setdefault(f"type {kind}", []).append(r)
    for r in faulty:
        groups.setdefault(f"thruster {r['thruster']}", []).append(r)
    kinds = ["stuck_open", "stuck_closed", "stuck_at", "loss_of_efficiency"]

    def order(name: str) -> tuple[int, int, str]:  # the same table whatever order the runs ended in
        what, _, rest = name.partition(" ")
        if what == "type":
            return (0, kinds.index(rest.split()[0]), rest)
        return (1, int(rest), "")

    for name, rs in sorted(groups.items(), key=lambda g: order(g[0])):
        det = [x for r in rs if (x := _f(r["detection_time_s"])) is not None]
        iso = [x for r in rs if (x := _f(r["isolation_time_s"])) is not None and r["correct"] == "True"]
        lines.append(
            f"| {name} | {len(rs)} | {len(det)} | {sum(r['correct'] == 'True' for r in rs)} | "
            f"{_stats(det)} | {_stats(iso)} |"
        )
    lines += roc_lines(faulty, free, hours)
    return "\n".join(lines) + "\n"


def roc_lines(faulty: list[dict[str, str]], free: list[dict[str, str]], hours: float) -> list[str]:
    """Detection rate against false alarms for other thresholds, from the runs' largest norms.

    A fault run is detected at J when its largest armed ‖r‖ while the fault is active reaches J and
    none before the onset did; a fault-free run raises a false alarm when its largest armed ‖r‖ does.
    """
    if (
        not faulty
        or not free
        or any(_f(r.get("max_fault_norm", "")) is None and r["detected"] == "True" for r in faulty)
    ):
        return []
    j_t = float(faulty[0]["threshold"])
    before = np.array([_f(r["max_fault_free_norm"]) or 0.0 for r in faulty])
    during = np.array([_f(r.get("max_fault_norm", "")) or 0.0 for r in faulty])
    ff = np.array([_f(r["max_fault_free_norm"]) or 0.0 for r in free])
    out = [
        "",
        "Threshold sweep (ROC) from the same runs:",
        "",
        "| J_T / scenario J_T | J_T (m) | detection rate | false-alarm runs (fault-free) | false alarms per hour |",
        "|---|---|---|---|---|",
    ]
    for factor in (0.5, 0.7, 0.8, 0.9, 1.0, 1.1, 1.25, 1.5, 2.0, 3.0):
        j = factor * j_t
        det = float(np.mean((during >= j) & (before < j)))
        fa = int(np.sum(ff >= j))
        out.append(
            f"| {factor:g} | {j:.4g} | {det:.3f} | {fa}/{ff.size} | {fa / hours if hours else float('nan'):.3f} |"
        )
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="msr-campaign", description=__doc__.split("\n")[0])
    p.add_argument("spec", type=Path, help="campaign spec YAML (see scenarios/campaigns/)")
    p.add_argument("--out", type=Path, required=True, help="campaign folder (resumed when it exists)")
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
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--list", action="store_true", help="print the run ids and exit")
    args = p.parse_args(argv)
    if args.workers < 1:
        print("msr-campaign: --workers must be >= 1", file=sys.stderr)
        return 2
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
