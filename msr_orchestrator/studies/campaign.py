"""``msr-campaign SPEC.yaml --out DIR``: many fault scenarios on the in-process fast path.

The spec enumerates thrusters x fault types x onsets x seeds, plus fault-free runs, over a base
scenario. Each run flies the scenario with the graph's cores (:mod:`msr_orchestrator.studies.fast_path`)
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
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from msr_common.cli_args import Parser, existing_file, output_dir, workers
from msr_common.scenario import (
    ScenarioError,
    describe_validation_error,
    given_repr,
    load_scenario,
    parse_override,
    read_yaml_file,
)
from msr_orchestrator.studies.fast_path import run_inprocess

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


MAX_RUNS = 100_000
"""Largest campaign: about 5 days of the fast path on 2 workers (15 runs per minute). Every run is
validated before the first starts, so the bound also keeps that check short."""
FAULT_KINDS_WITH_VALUE = ("stuck_at", "loss_of_efficiency")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, use_attribute_docstrings=True)


def _unique(name: str, items: list[Any], id_of: Any = repr) -> None:
    """Refuse two items with the same id text (the run ids are built from ``:g`` formatted numbers)."""
    seen: dict[str, Any] = {}
    for i, x in enumerate(items):
        key = id_of(x)
        if key in seen:
            raise ValueError(
                f"{name}.{i}={given_repr(x)} is given twice: it and {given_repr(seen[key])} make the same run id "
                f"({key})"
            )
        seen[key] = x


class FaultKind(_Strict):
    type: Literal["stuck_open", "stuck_closed", "stuck_at", "loss_of_efficiency"]
    """Fault kind of eq. (30), as in a scenario's ``fault.type``."""
    value: Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)] | None = None
    """c for stuck_at, psi for loss_of_efficiency, a fraction in [0, 1]; absent for the other kinds."""

    @model_validator(mode="after")
    def _value_matches_type(self) -> FaultKind:
        needs = self.type in FAULT_KINDS_WITH_VALUE
        if needs and self.value is None:
            raise ValueError(f"value=None: a value is required for type={self.type}")
        if not needs and self.value is not None:
            raise ValueError(
                f"value={self.value} is only meaningful for stuck_at and loss_of_efficiency, not type={self.type}"
            )
        return self


class SeedRange(_Strict):
    first: Annotated[int, Field(ge=0, le=2**32 - 1)]
    """First seed, a scenario seed 0..2^32-1."""
    count: Annotated[int, Field(ge=1, le=MAX_RUNS)]
    """Number of consecutive seeds, at most MAX_RUNS; the last, first + count - 1, is a scenario seed too."""

    @model_validator(mode="after")
    def _last_seed(self) -> SeedRange:
        if self.first + self.count - 1 > 2**32 - 1:
            raise ValueError(f"count={self.count} from first={self.first} goes past the largest seed 2^32-1")
        return self

    def seeds(self) -> list[int]:
        return list(range(self.first, self.first + self.count))


class Faults(_Strict):
    thrusters: Annotated[list[Annotated[int, Field(ge=1, le=8)]], Field(min_length=1, max_length=8)]
    """Faulty thrusters, 1..8, each once."""
    kinds: Annotated[list[FaultKind], Field(min_length=1)]
    """Fault kinds, each once."""
    onsets_s: Annotated[list[Annotated[float, Field(ge=0.0, allow_inf_nan=False)]], Field(min_length=1)]
    """Fault onsets, s, each once (each must be before the base scenario's end: checked run by run)."""
    duration_s: Annotated[float, Field(ge=1e-3, le=1e6, allow_inf_nan=False)]
    """How long each fault lasts, s (the scenario's fault.duration_s bounds)."""
    seeds: SeedRange
    """Seeds of each fault case."""

    @model_validator(mode="after")
    def _distinct(self) -> Faults:
        _unique("thrusters", self.thrusters)
        _unique("kinds", self.kinds, lambda k: k.type + ("" if k.value is None else f"-v{k.value:g}"))
        _unique("onsets_s", self.onsets_s, lambda x: f"on{x:g}")
        return self


class CampaignSpec(_Strict):
    base: Annotated[str, Field(min_length=1)]
    """Base scenario file, relative to the spec file."""
    overrides: list[str] = []
    """KEY=VALUE applied to every run (validated like ``msr-run --set``)."""
    faults: Faults | None = None
    """The fault cases: thrusters x kinds x onsets x seeds."""
    fault_free_seeds: SeedRange | None = None
    """Seeds of the fault-free runs."""

    @model_validator(mode="after")
    def _size(self) -> CampaignSpec:
        f, free = self.faults, self.fault_free_seeds
        terms = []
        if f is not None:
            terms.append(
                f"faults.thrusters ({len(f.thrusters)}) x faults.kinds ({len(f.kinds)}) x faults.onsets_s "
                f"({len(f.onsets_s)}) x faults.seeds.count ({f.seeds.count})"
            )
        if free is not None:
            terms.append(f"fault_free_seeds.count ({free.count})")
        n = 0 if f is None else len(f.thrusters) * len(f.kinds) * len(f.onsets_s) * f.seeds.count
        n += 0 if free is None else free.count
        if n > MAX_RUNS:
            raise ValueError(f"{' + '.join(terms)} = {n} runs, more than {MAX_RUNS}")
        return self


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


def load_spec(path: Path, require_base: bool = True) -> tuple[CampaignSpec, Path]:
    """Read and validate a campaign spec; return it and its base scenario's resolved path.

    Raises :class:`CampaignError` naming the file and the dotted field (``faults.kinds.1.value``).
    ``require_base=False`` reads a campaign folder's copy of the spec, whose relative base path
    points where the original spec was.
    """
    try:
        data = read_yaml_file(path, "campaign spec")
    except ScenarioError as err:
        raise CampaignError(str(err)) from None
    if not isinstance(data, dict):
        raise CampaignError(f"{path}: the spec must be a mapping of fields, got {type(data).__name__}")
    try:
        spec = CampaignSpec.model_validate(data)
    except ValidationError as err:
        raise CampaignError(f"{path}: {describe_validation_error(err, CampaignSpec)}") from None
    for i, text in enumerate(spec.overrides):
        try:
            parse_override(text)
        except ScenarioError as err:
            raise CampaignError(f"{path}: overrides.{i}: {err}") from None
    if spec.faults is None and spec.fault_free_seeds is None:
        raise CampaignError(f"{path}: faults and fault_free_seeds are both absent: nothing to run")
    try:
        base = (path.parent / spec.base).resolve()
        is_file = base.is_file()
    except (OSError, ValueError) as err:  # a name too long, a NUL byte
        raise CampaignError(f"{path}: base: {given_repr(spec.base)} is not a usable path ({err})") from None
    if require_base and not is_file:
        raise CampaignError(f"{path}: base: {given_repr(spec.base)} is not a file ({base})")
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


def optional_float(x: str) -> float | None:
    """A results.csv cell as a number, None for an empty one."""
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
        det = [x for r in rs if (x := optional_float(r["detection_time_s"])) is not None]
        iso = [x for r in rs if (x := optional_float(r["isolation_time_s"])) is not None and r["correct"] == "True"]
        lines.append(
            f"| {name} | {len(rs)} | {len(det)} | {sum(r['correct'] == 'True' for r in rs)} | "
            f"{_stats(det)} | {_stats(iso)} |"
        )
    lines += roc_lines(faulty, free, hours)
    return "\n".join(lines) + "\n"


ROC_FACTORS = (0.5, 0.7, 0.8, 0.9, 1.0, 1.1, 1.25, 1.5, 2.0, 3.0)
"""Thresholds of the sweep, as multiples of the campaign's J_T."""


@dataclass(frozen=True)
class RocPoint:
    factor: float
    """J_T over the scenario's J_T."""
    threshold_m: float
    detection_rate: float
    false_alarm_runs: int
    fault_free_runs: int
    false_alarms_per_hour: float


def roc_points(
    faulty: list[dict[str, str]], free: list[dict[str, str]], hours: float, factors: tuple[float, ...] = ROC_FACTORS
) -> list[RocPoint]:
    """Detection rate against false alarms for other thresholds, from the runs' largest norms.

    A fault run is detected at J when its largest armed ‖r‖ while the fault is active reaches J and
    none before the onset did; a fault-free run raises a false alarm when its largest armed ‖r‖ does.
    Empty when there are no fault or no fault-free runs, or the rows predate ``max_fault_norm``.
    """
    if (
        not faulty
        or not free
        or any(optional_float(r.get("max_fault_norm", "")) is None and r["detected"] == "True" for r in faulty)
    ):
        return []
    j_t = float(faulty[0]["threshold"])
    before = np.array([optional_float(r["max_fault_free_norm"]) or 0.0 for r in faulty])
    during = np.array([optional_float(r.get("max_fault_norm", "")) or 0.0 for r in faulty])
    ff = np.array([optional_float(r["max_fault_free_norm"]) or 0.0 for r in free])
    points = []
    for factor in factors:
        j = factor * j_t
        fa = int(np.sum(ff >= j))
        det = float(np.mean((during >= j) & (before < j)))
        points.append(RocPoint(factor, j, det, fa, int(ff.size), fa / hours if hours else float("nan")))
    return points


def roc_lines(faulty: list[dict[str, str]], free: list[dict[str, str]], hours: float) -> list[str]:
    """:func:`roc_points` as a markdown table (no lines when there are none)."""
    points = roc_points(faulty, free, hours)
    if not points:
        return []
    return [
        "",
        "Threshold sweep (ROC) from the same runs:",
        "",
        "| J_T / scenario J_T | J_T (m) | detection rate | false-alarm runs (fault-free) | false alarms per hour |",
        "|---|---|---|---|---|",
        *(
            f"| {p.factor:g} | {p.threshold_m:.4g} | {p.detection_rate:.3f} | {p.false_alarm_runs}/{p.fault_free_runs} "
            f"| {p.false_alarms_per_hour:.3f} |"
            for p in points
        ),
    ]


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
