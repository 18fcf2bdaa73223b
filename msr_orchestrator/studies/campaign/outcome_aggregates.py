"""What the campaign's flights came to: capture, corridor, keep-out, CAMs and Δv per variant and scheme, the
recovery's actions in fault-free flight, and the capture rate against the recovery's added latency.

From the outcome columns of results.csv (:data:`~msr_orchestrator.studies.campaign.runner.OUTCOME_COLUMNS`);
judged runs only (validation, or unsplit), as the FDI's figures. A flight ends *safely* when it is captured or
its CAM reached the hold point (the issue's target: at least 99 % captured, the rest in a completed CAM).
The recovery's actions before a fault's onset, and in fault-free runs, are the false recoveries: their rate per
hour of flight comes with its one-sided 95 % upper bound, as the false alarms' (:func:`false_alarm_rate`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from msr_fdi_node.rates import detection_rate, false_alarm_rate
from msr_orchestrator.studies.campaign.aggregates import (
    Row,
    aggregates_markdown,
    is_fault_run,
    judged_by_scheme,
    kind_label,
    optional_float,
    variant_of,
)


def _yes(r: Row, column: str) -> bool:
    return r.get(column) == "True"


def has_outcomes(rows: list[Row]) -> bool:
    """Whether the rows carry the outcome columns (a table begun before them does not)."""
    return any(r.get("captured") not in (None, "") for r in rows)


def _share(k: int, n: int) -> str:
    return f"{k}/{n}" if n else "-"


def false_recoveries(rows: list[Row]) -> tuple[int, float]:
    """Recovery actions in fault-free flight and the hours of it: fault-free runs whole, fault runs before
    their onset (from t = 0: the recovery, unlike the FDI's tests, acts from the start)."""
    actions, seconds = 0, 0.0
    for r in rows:
        t = optional_float(r.get("recovery_time_s"))
        if is_fault_run(r):
            onset = float(r["onset_s"])
            seconds += onset
            actions += t is not None and t < onset
        else:
            seconds += float(r["sim_s"])
            actions += t is not None
    return actions, seconds / 3600.0


def outcome_table(judged: dict[str, list[Row]]) -> list[str]:
    """One row per variant and scheme: the fault runs' capture, safety and Δv, and the false recoveries."""
    lines = [
        "Outcomes of the flights (judged runs; fault runs unless said):",
        "",
        "| variant | scheme | recovery | fault runs | captured | 95 % lower | captured or CAM completed | "
        "corridor left | keep-out entered | CAMs (completed) | closest approach, least (m) | Δv median (m/s) | "
        "p95 | fault-free flight (h) | recovery actions in it | 95 % upper per 100 h |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for rows in judged.values():
        faulty = [r for r in rows if is_fault_run(r)]
        n = len(faulty)
        captured = sum(_yes(r, "captured") for r in faulty)
        safe = sum(_yes(r, "captured") or _yes(r, "cam_completed") for r in faulty)
        cams = sum(_yes(r, "cam_triggered") for r in faulty)
        completed = sum(_yes(r, "cam_completed") for r in faulty)
        closest = [optional_float(r.get("closest_approach_m")) for r in faulty]
        dv = [x for r in faulty if (x := optional_float(r.get("delta_v_mps"))) is not None]
        actions, hours = false_recoveries(rows)
        _, upper = false_alarm_rate(actions, hours)
        policy = rows[0].get("recovery_policy") or "-"
        lower = f"{detection_rate(captured, n)[1]:.3f}" if n else "-"
        least = f"{min(x for x in closest if x is not None):.3f}" if any(x is not None for x in closest) else "-"
        median, p95 = (f"{np.median(dv):.3f}", f"{np.percentile(dv, 95):.3f}") if dv else ("-", "-")
        lines.append(
            f"| {variant_of(rows[0])} | {rows[0]['scheme']} | {policy} | {n} | {_share(captured, n)} | {lower} | "
            f"{_share(safe, n)} | {sum(_yes(r, 'corridor_left') for r in faulty)} | "
            f"{sum(_yes(r, 'keep_out_violated') for r in faulty)} | {cams} ({completed}) | {least} | {median} | "
            f"{p95} | {hours:.2f} | {actions} | {100.0 * upper:.3f} |"
        )
    return [*lines, ""]


def kind_table(judged: dict[str, list[Row]]) -> list[str]:
    """Per fault kind and variant/scheme: captured, corridor left, CAMs, the recovery's first action's latency."""
    lines = [
        "Per fault kind (judged fault runs):",
        "",
        "| fault kind | variant | scheme | runs | captured | corridor left | CAMs | recovery after the onset, "
        "median (s) | worst (s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    kinds = sorted({kind_label(r) for rs in judged.values() for r in rs if is_fault_run(r)})
    for kind in kinds:
        for rows in judged.values():
            rs = [r for r in rows if is_fault_run(r) and kind_label(r) == kind]
            after = [
                t - float(r["onset_s"])
                for r in rs
                if (t := optional_float(r.get("recovery_time_s"))) is not None and t >= float(r["onset_s"])
            ]
            med, worst = (f"{np.median(after):.1f}", f"{max(after):.1f}") if after else ("-", "-")
            lines.append(
                f"| {kind} | {variant_of(rows[0])} | {rows[0]['scheme']} | {len(rs)} | "
                f"{_share(sum(_yes(r, 'captured') for r in rs), len(rs))} | "
                f"{sum(_yes(r, 'corridor_left') for r in rs)} | {sum(_yes(r, 'cam_triggered') for r in rs)} | "
                f"{med} | {worst} |"
            )
    return [*lines, ""]


def latency_curves(rows: list[Row]) -> dict[str, list[tuple[float, int, int]]]:
    """Per fault kind: (added latency s, captured, runs) of the judged closed-loop fault runs, by latency;
    empty unless the rows hold at least two added latencies."""
    closed = [
        r
        for rs in judged_by_scheme(rows).values()
        for r in rs
        if is_fault_run(r) and r.get("recovery_policy") not in (None, "", "none")
    ]
    latencies = sorted({float(r["recovery_added_latency_s"]) for r in closed})
    if len(latencies) < 2:
        return {}
    out: dict[str, list[tuple[float, int, int]]] = {}
    for kind in sorted({kind_label(r) for r in closed}):
        for lat in latencies:
            rs = [r for r in closed if kind_label(r) == kind and float(r["recovery_added_latency_s"]) == lat]
            out.setdefault(kind, []).append((lat, sum(_yes(r, "captured") for r in rs), len(rs)))
    return out


def latency_table(curves: dict[str, list[tuple[float, int, int]]]) -> list[str]:
    """The capture rate per fault kind (rows) and added latency (columns), with the 95 % lower bound."""
    if not curves:
        return []
    latencies = [lat for lat, _, _ in next(iter(curves.values()))]
    lines = [
        "Captured against the recovery's added latency beyond the FDI's own (captured/runs, 95 % lower bound):",
        "",
        "| fault kind | " + " | ".join(f"+{lat:g} s" for lat in latencies) + " |",
        "|---|" + "---|" * len(latencies),
    ]
    for kind, points in curves.items():
        cells = [f"{k}/{n} ({detection_rate(k, n)[1]:.2f})" if n else "-" for _, k, n in points]
        lines.append(f"| {kind} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def outcome_lines(rows: list[Row]) -> list[str]:
    """The outcome sections of aggregates.md (none without the outcome columns)."""
    if not has_outcomes(rows):
        return []
    judged = judged_by_scheme(rows)
    if not judged:
        return []
    return [*outcome_table(judged), *kind_table(judged), *latency_table(latency_curves(rows))]


def latency_figure(rows: list[Row], path: Path) -> Path | None:
    """The capture rate against the added latency, one curve per fault kind with its 95 % lower bound as a
    band, into the PNG ``path``; None, and no file, without two latencies."""
    curves = latency_curves(rows)
    if not curves:
        return None
    from msr_orchestrator.report.figures import new_figure, save, styled

    with styled():
        fig = new_figure(4.6, 8.0)
        ax = fig.subplots()
        for n, (kind, points) in enumerate(curves.items()):
            lat = np.array([p[0] for p in points])
            rate = np.array([p[1] / p[2] if p[2] else np.nan for p in points])
            lower = np.array([detection_rate(p[1], p[2])[1] if p[2] else np.nan for p in points])
            x = np.maximum(lat, 0.5)  # 0 on a log axis: drawn at 0.5 s, labelled 0
            ax.plot(x, rate, marker="osD^v"[n % 5], color=f"C{n}", label=kind)
            ax.fill_between(x, lower, rate, color=f"C{n}", alpha=0.15, lw=0)
        ax.set_xscale("log")
        ticks = sorted({p[0] for pts in curves.values() for p in pts})
        ax.set_xticks([max(t, 0.5) for t in ticks], [f"{t:g}" for t in ticks])
        ax.set_xlabel("added latency of the recovery beyond the FDI's confirmed isolation (s)")
        ax.set_ylabel("captured (band: to the 95 % lower bound)")
        ax.set_ylim(-0.03, 1.05)
        n_runs = max(p[2] for pts in curves.values() for p in pts)
        ax.set_title(f"How late may the isolation come? (up to {n_runs} runs per kind and latency)")
        ax.legend(loc="lower left")
        return save(fig, path)


def campaign_markdown(rows: list[Row], planned: int) -> str:
    """aggregates.md: the FDI's figures (:func:`aggregates_markdown`), then the flights' outcomes."""
    text = aggregates_markdown(rows, planned)
    outcomes = outcome_lines(rows)
    return text + ("\n" + "\n".join(outcomes) + "\n" if outcomes else "")
