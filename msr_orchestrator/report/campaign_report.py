"""The report of a campaign folder written by ``msr-campaign``: Table 1 per thruster, aggregates, distributions, ROC.

The rows are read from ``results.csv`` as the campaign reads them back. Each FDI scheme replayed on the
campaign's flights is shown apart, from the runs that judge (validation seeds, or every run of a spec without
seed sets), as the aggregates count them (with variants, each scheme of each variant: ``dispersed: paper``);
the aggregates are :func:`msr_orchestrator.studies.campaign.aggregates.aggregates_markdown` (with the
sensitivity to the dispersions, and its figure) and the threshold sweep is
:func:`msr_orchestrator.studies.campaign.aggregates.scheme_sweep` (for all fault runs and for each fault kind), so
the figures show exactly the numbers of the tables. The paper's values are those of
:mod:`msr_orchestrator.studies.table1`.
"""

from __future__ import annotations

import csv
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.ticker import NullFormatter
from matplotlib.transforms import blended_transform_factory

from msr_common.scenario import FaultType
from msr_orchestrator.report import ReportError
from msr_orchestrator.report.figures import new_figure, save, styled
from msr_orchestrator.studies.campaign.aggregates import (
    SweepPoint,
    judged_by_scheme,
    optional_float,
    scheme_sweep,
    scheme_sweeps,
    sensitivity_figure,
)
from msr_orchestrator.studies.campaign.outcome_aggregates import campaign_markdown, latency_figure
from msr_orchestrator.studies.campaign.runner import BASE_COLUMNS
from msr_orchestrator.studies.campaign.spec import CampaignError, enumerate_runs, load_spec
from msr_orchestrator.studies.table1 import PAPER_DETECTION_S, PAPER_ISOLATION_S

Row = dict[str, str]
OPTIONAL_COLUMNS = ("max_fault_norm",)
"""Added to results.csv after the first campaigns; without it there is no threshold sweep (the ``variant`` and
``drawn.*`` columns, added later still, are optional too: a table without them has neither)."""
KIND_ORDER = [k.value for k in FaultType]


def is_campaign(folder: Path) -> bool:
    return folder.is_dir() and (folder / "results.csv").is_file()


def read_rows(results: Path) -> list[Row]:
    """The rows of ``results.csv``, sorted by run id (the file is in completion order)."""
    try:
        with results.open(newline="") as f:
            reader = csv.DictReader(f)
            header = list(reader.fieldnames or [])
            rows = list(reader)
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise ReportError(f"{results}: cannot read it ({err})") from None
    missing = [c for c in BASE_COLUMNS if c not in header and c not in OPTIONAL_COLUMNS]
    if missing:
        raise ReportError(f"{results}: not an msr-campaign results table (columns {missing} are missing)")
    return sorted(rows, key=lambda r: r["run_id"])


def planned_runs(spec: Path) -> int:
    """How many runs the campaign's spec enumerates."""
    if not spec.is_file():
        raise ReportError(f"{spec}: missing; a campaign folder holds the spec it was run with")
    try:
        return len(enumerate_runs(load_spec(spec, require_base=False)[0]))
    except CampaignError as err:
        raise ReportError(str(err)) from None


def kind_of(row: Row) -> str:
    """The fault kind label of a fault run, as in the aggregates (``stuck_at 0.5``)."""
    return row["fault_type"] + ("" if row["value"] in ("", "None") else f" {float(row['value']):g}")


def _kind_key(kind: str) -> tuple[int, str]:
    return (KIND_ORDER.index(kind.split()[0]), kind)


@dataclass
class Split:
    """The finished judged runs of one scheme, split as the aggregates split them."""

    rows: list[Row]
    faulty: list[Row]
    free: list[Row]
    kinds: list[str]
    thrusters: list[int]

    @classmethod
    def of(cls, rows: list[Row]) -> Split:
        """``rows``: one scheme's judged runs (:func:`.aggregates.judged_by_scheme`)."""
        faulty = [r for r in rows if r["thruster"] not in ("", "None")]
        free = [r for r in rows if r["thruster"] in ("", "None")]
        kinds = sorted({kind_of(r) for r in faulty}, key=_kind_key)
        thrusters = sorted({int(r["thruster"]) for r in faulty})
        return cls(rows, faulty, free, kinds, thrusters)

    def runs(self, kind: str | None = None, thruster: int | None = None) -> list[Row]:
        return [
            r
            for r in self.faulty
            if (kind is None or kind_of(r) == kind) and (thruster is None or int(r["thruster"]) == thruster)
        ]


def detection_times(rows: list[Row]) -> list[float]:
    """Detection times after the onset, s, of the runs that detected the fault (no false alarm)."""
    return [x for r in rows if (x := optional_float(r["detection_time_s"])) is not None]


def isolation_times(rows: list[Row]) -> list[float]:
    """Isolation times after the onset, s, of the correctly isolated runs."""
    return [x for r in rows if (x := optional_float(r["isolation_time_s"])) is not None and r["correct"] == "True"]


def _median_worst(xs: list[float]) -> str:
    return f"{np.median(xs):.2f} ({max(xs):.2f})" if xs else "-"


TABLE1_INTRO = (
    "Fonod et al. flew one simulation per thruster stuck fully open at 1200 s for 60 s. Here, per thruster "
    "and fault kind: how many runs detected the fault and how many isolated it correctly, the median and "
    "worst detection time after the onset, and the median and worst isolation time of the correct isolations."
)


def table1_markdown(split: Split) -> str:
    """Detection and isolation time per thruster and fault kind of one scheme, beside the paper's Table 1
    (stuck open)."""
    th = split.thrusters
    lines = [
        "| thruster | " + " | ".join(map(str, th)) + " |",
        "|---|" + "---|" * len(th),
        "| Fonod et al. Table 1: detection (s) | " + " | ".join(f"{PAPER_DETECTION_S[i - 1]:.1f}" for i in th) + " |",
        "| Fonod et al. Table 1: isolation (s) | " + " | ".join(f"{PAPER_ISOLATION_S[i - 1]:.1f}" for i in th) + " |",
    ]
    for kind in split.kinds:
        groups = [split.runs(kind, i) for i in th]
        det = [detection_times(g) for g in groups]
        iso = [isolation_times(g) for g in groups]
        cells = {
            "detected, correctly isolated": [
                f"{len(d)}/{len(g)}, {len(x)}/{len(g)}" for d, x, g in zip(det, iso, groups, strict=True)
            ],
            "detection median (worst) (s)": [_median_worst(d) for d in det],
            "correct isolation median (worst) (s)": [_median_worst(x) for x in iso],
        }
        lines += [f"| {kind}: {name} | " + " | ".join(values) + " |" for name, values in cells.items()]
    return "\n".join(lines)


def _strip(ax: Axes, x: float, values: list[float], color: str, width: float, label: str | None = None) -> None:
    """Values as points spread over ``width`` around ``x`` and their median as a black bar.

    The spread follows the golden-ratio sequence over the sorted values, so it is the same for the same values
    whatever the order of the rows.
    """
    if not values:
        return
    v = np.sort(np.asarray(values))
    dx = ((np.arange(v.size) * 0.6180339887) % 1.0 - 0.5) * width
    ax.plot(x + dx, v, "o", ms=4, color=color, alpha=0.75, mec="none", label=label)
    ax.plot([x - width * 0.6, x + width * 0.6], [np.median(v)] * 2, color="black", lw=2.0)


def _time_axis(ax: Axes, values: list[float]) -> None:
    """Log scale with plain-number ticks at 1-2-5 steps when ``values`` (s) span more than a factor 5, else linear."""
    if values and max(values) > 5.0 * min(values):
        ax.set_yscale("log")
        ticks = [
            t for t in (0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100, 200, 500) if min(values) / 2 <= t <= max(values) * 2
        ]
        ax.set_yticks(ticks, [f"{t:g}" for t in ticks])
        ax.yaxis.set_minor_formatter(NullFormatter())


def times_figure(splits: dict[str, Split], which: str, path: Path) -> Path:
    """Distribution of detection (``which='detection'``) or correct isolation times, per kind and per thruster,
    one row of panels per scheme."""
    times = detection_times if which == "detection" else isolation_times
    fig = new_figure(4.2 * len(splits) + 1.0)
    axes = fig.subplots(len(splits), 2, width_ratios=[1.0, 1.6], sharey=True, squeeze=False)
    every = [x for split in splits.values() for x in times(split.faulty)]
    labelled: set[str] = set()
    for row, (scheme, split) in enumerate(splits.items()):
        ax_kind, ax_thr = axes[row]
        top = blended_transform_factory(ax_kind.transData, ax_kind.transAxes)
        for k, kind in enumerate(split.kinds):
            runs = split.runs(kind)
            values = times(runs)
            _strip(ax_kind, k, values, f"C{k}", 0.5)
            ax_kind.text(k, 1.01, f"{len(values)}/{len(runs)}", transform=top, ha="center", va="bottom", fontsize=8.5)
        ax_kind.set_xticks(range(len(split.kinds)), [textwrap.fill(k.replace("_", " "), 10) for k in split.kinds])
        ax_kind.set_xlim(-0.6, len(split.kinds) - 0.4)
        _time_axis(ax_kind, every)
        ax_kind.set_ylabel(f"{'detection' if which == 'detection' else 'correct isolation'} time after the onset (s)")
        named = f"{scheme}: " if len(splits) > 1 else ""
        ax_kind.set_title(f"({chr(97 + 2 * row)}) {named}per fault kind", pad=16)
        step = 0.8 / max(len(split.kinds), 1)
        for k, kind in enumerate(split.kinds):
            for thruster in split.thrusters:
                x = thruster + (k - (len(split.kinds) - 1) / 2) * step
                values = times(split.runs(kind, thruster))
                _strip(ax_thr, x, values, f"C{k}", step * 0.7, label=None if kind in labelled or not values else kind)
                labelled.update([kind] if values else [])
        if "stuck_open" in split.kinds:
            k = split.kinds.index("stuck_open")
            paper = PAPER_DETECTION_S if which == "detection" else PAPER_ISOLATION_S
            xs = [i + (k - (len(split.kinds) - 1) / 2) * step for i in split.thrusters]
            ax_thr.plot(
                xs,
                [paper[i - 1] for i in split.thrusters],
                "x",
                color="black",
                ms=7,
                mew=1.5,
                label=None if row else "Fonod et al. Table 1 (stuck open)",
            )
        ax_thr.set_xticks(split.thrusters, [f"T{i}" for i in split.thrusters])
        ax_thr.set_xlabel("faulty thruster")
        ax_thr.set_title(f"({chr(98 + 2 * row)}) {named}per thruster and fault kind (black bar: median)", pad=16)
    fig.legend(loc="outside lower center", ncol=max(len(labelled) + 1, 1))
    counted = "runs that detected the fault" if which == "detection" else "correctly isolated runs"
    fig.suptitle(f"{which.capitalize()} times of the {counted} (numbers: counted / fault runs of the kind)")
    return save(fig, path)


def _own(points: list[SweepPoint]) -> SweepPoint | None:
    return next((p for p in points if p.factor == 1.0), None)


def roc_figure(splits: dict[str, Split], path: Path) -> Path | None:
    """(a) Detection rate against false alarms per hour over the threshold sweep of each scheme (and of each of
    its tests alone); then per scheme, the detection rate of each fault kind and the false alarms per hour
    against the threshold factor."""
    rows = [r for split in splits.values() for r in split.rows]
    curves = scheme_sweeps(rows)
    if not curves:
        return None
    swept = {scheme: split for scheme, split in splits.items() if scheme_sweep(split.rows)}
    fig = new_figure(5.2, 4.6 * (1 + len(swept)))
    ax_roc, *ax_kinds = fig.subplots(1, 1 + len(swept))
    for n, (name, points) in enumerate(curves.items()):
        style = {"color": f"C{n}", "marker": "osD^v"[n % 5], "ls": "--" if "alone" in name else "-", "ms": 5}
        ax_roc.plot([p.false_alarms_per_hour for p in points], [p.detection_rate for p in points], label=name, **style)
        own = _own(points)
        if own is not None:
            ax_roc.plot(own.false_alarms_per_hour, own.detection_rate, "*", color=f"C{n}", ms=14, mec="black")
    # most thresholds give no false alarm and a few very many: linear near zero, logarithmic beyond 0.01 per hour
    ax_roc.set_xscale("symlog", linthresh=0.01)
    ax_roc.set_xlim(left=-0.002)
    ax_roc.set_xlabel("false alarms per hour of fault-free flight")
    ax_roc.set_ylabel("detection rate, all fault kinds")
    ax_roc.set_ylim(-0.03, 1.05)
    ax_roc.set_title("(a) ROC (star: the scheme's thresholds)")
    ax_roc.legend(loc="lower right", fontsize=8)
    for n, (ax, (scheme, split)) in enumerate(zip(ax_kinds, swept.items(), strict=True)):
        for k, kind in enumerate(split.kinds):
            points = scheme_sweep(split.rows, kind=kind)
            ax.plot(
                [p.factor for p in points],
                [p.detection_rate for p in points],
                color=f"C{k}",
                marker="osD^v"[k % 5],
                ms=4,
                label=kind,
            )
        every = scheme_sweep(split.rows)
        ax.axvline(1.0, color="0.5", ls=":", lw=1.0)
        ax.set_xlabel("thresholds / the scheme's thresholds")
        ax.set_ylabel("detection rate")
        ax.set_ylim(-0.03, 1.05)
        ax.legend(loc="center right", fontsize=8)
        ax.set_title(f"({chr(98 + n)}) {scheme}: per fault kind")
        ax_fa = ax.twinx()
        ax_fa.plot([p.factor for p in every], [p.false_alarms_per_hour for p in every], color="black", ls="--", lw=1.0)
        fa_max = max(1e-3, *(p.false_alarms_per_hour for p in every))
        ax_fa.set_ylim(-0.03 * fa_max, 1.05 * fa_max)
        ax_fa.set_ylabel("false alarms per hour (dashed)")
        ax_fa.grid(False)
    return save(fig, path)


def render_campaign_report(folder: Path, out: Path) -> list[Path]:
    """Write ``report.md`` and the figures of the campaign in ``folder`` into ``out``; returns the files."""
    rows = read_rows(folder / "results.csv")
    planned = planned_runs(folder / "spec.yaml")
    splits = {scheme: Split.of(rs) for scheme, rs in judged_by_scheme(rows).items()}
    version = (folder / "version.txt").read_text().strip() if (folder / "version.txt").is_file() else "unknown"
    out.mkdir(parents=True, exist_ok=True)
    figures: list[Path] = []
    with styled():
        if any(split.faulty for split in splits.values()):
            figures += [
                times_figure(splits, "detection", out / "detection_times.png"),
                times_figure(splits, "isolation", out / "isolation_times.png"),
            ]
        roc = roc_figure(splits, out / "roc.png")
    extra = (sensitivity_figure(rows, out / "sensitivity.png"), latency_figure(rows, out / "latency.png"))
    figures += [p for p in (roc, *extra) if p is not None]
    tables = []
    for scheme, split in splits.items():
        if split.faulty:
            tables += [f"Scheme `{scheme}`:", ""] * (len(splits) > 1) + [table1_markdown(split), ""]
    lines = [
        f"# Campaign report: {folder.name}",
        "",
        f"From `{folder}` ({version}): {len(rows)} rows of {planned} planned runs.",
        "",
        "## Detection and isolation per thruster (Table 1)",
        "",
        *([TABLE1_INTRO, "", *tables] if tables else ["No fault run finished: nothing to compare with Table 1.", ""]),
        "## Aggregates",
        "",
        campaign_markdown(rows, planned).rstrip("\n"),
        "",
    ]
    if roc is None:
        lines += [
            "No threshold sweep: it needs fault and fault-free runs and the `max_fault_norm` column of results.csv "
            "(written by msr-campaign since the sweep was added).",
            "",
        ]
    captions = {
        "detection_times.png": "Detection times per fault kind and per thruster",
        "isolation_times.png": "Correct isolation times per fault kind and per thruster",
        "roc.png": "Detection rate against false alarms over the threshold sweep",
        "sensitivity.png": "Fault-free maxima against the most influential dispersed parameter",
    }
    lines += ["## Figures", ""] + [f"![{captions[p.name]}]({p.name})\n" for p in figures]
    report = out / "report.md"
    report.write_text("\n".join(lines))
    return [*figures, report]
