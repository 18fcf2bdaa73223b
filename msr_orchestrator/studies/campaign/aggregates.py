"""A campaign's statistics from its ``results.csv`` rows: detection, false alarms, isolation, and the ROC.

The rows are taken as read back from the file (every cell a string), so the statistics of a finished
campaign, of an interrupted one and of a report on its folder are the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msr_common.scenario import FaultType

ROC_FACTORS = (0.5, 0.7, 0.8, 0.9, 1.0, 1.1, 1.25, 1.5, 2.0, 3.0)
"""Thresholds of the sweep, as multiples of the campaign's J_T."""


def optional_float(x: str) -> float | None:
    """A results.csv cell as a number, None for an empty one."""
    return None if x in ("", "None") else float(x)


def stats(xs: list[float]) -> str:
    """Median, 95th percentile and worst of ``xs`` as three markdown cells (dashes when there are none)."""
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
    kinds = [k.value for k in FaultType]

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
            f"{stats(det)} | {stats(iso)} |"
        )
    lines += roc_lines(faulty, free, hours)
    return "\n".join(lines) + "\n"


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
