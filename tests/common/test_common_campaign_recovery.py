"""Campaigns with a recovery (issue 12): closed-loop rows per scheme, their outcome columns, and the outcome
tables and latency curve built from them (msr_orchestrator/studies/campaign/outcome_aggregates.py)."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from msr_orchestrator.studies.campaign import engines, outcome_aggregates, runner
from msr_orchestrator.studies.campaign.spec import RunSpec

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
STUCK_OPEN_AT_40 = (
    "time.duration_s=80",
    "fault.thruster=1",
    "fault.type=stuck_open",
    "fault.onset_s=40",
    "fault.duration_s=40",
    "thrusters.branch_b={}",
)


def test_a_closed_loop_run_flies_once_per_scheme_and_its_rows_say_what_the_recovery_did(monkeypatch) -> None:
    flown = []
    real = engines.fly

    def counted(scenario):
        flown.append(scenario.fdi.scheme)
        return real(scenario)

    monkeypatch.setattr(engines, "fly", counted)
    closed = RunSpec("t1", 1, (*STUCK_OPEN_AT_40, "recovery.policy=switch_branch"), 1, "stuck_open", None, 40.0, 40.0)
    paper, both = engines.execute(
        SCENARIOS / "stuck_open.yaml", RunSpec(**{**closed.__dict__, "schemes": ("paper", "paper+glr")})
    )
    assert flown == ["paper", "paper+glr"]  # each scheme steers its own flight
    for row in (paper, both):
        assert row["status"] == "ok", row["error"]
        assert (row["recovery_policy"], row["recovery_action"], row["recovery_thruster"]) == (
            "switch_branch",
            "switch_branch",
            1,
        )
        assert 41.0 < row["recovery_time_s"] < 43.0 and row["isolated_thruster"] == 1
        assert row["captured"] is False and row["cam_triggered"] is False  # 80 s of a 1307 s approach
        assert row["delta_v_mps"] > 0.0 and row["closest_approach_m"] > 15.0
    # the same run open loop: one flight, both schemes replayed on it, no recovery
    flown.clear()
    open_loop = RunSpec(**{**closed.__dict__, "overrides": STUCK_OPEN_AT_40, "schemes": ("paper", "paper+glr")})
    rows = engines.execute(SCENARIOS / "stuck_open.yaml", open_loop)
    assert len(flown) == 1 and [r["recovery_action"] for r in rows] == ["", ""]  # one flight, the scenario's own
    assert all(r["recovery_policy"] == "none" and r["recovery_time_s"] is None for r in rows)
    # the stuck thruster pushes the open-loop chaser further off its line
    assert rows[0]["corridor_excess_max_deg"] >= paper["corridor_excess_max_deg"]


def _row(**cells: object) -> dict[str, str]:
    base = {c: "" for c in runner.COLUMNS}
    base.update(status="ok", seed_set="validation", scheme="paper+glr", variant="on", sim_s="1400.0")
    base.update(recovery_policy="switch_branch", recovery_added_latency_s="0.0")
    base.update({k: str(v) for k, v in cells.items()})
    return base


def _fault(kind: str = "stuck_open", onset: float = 600.0, **cells: object) -> dict[str, str]:
    return _row(thruster="3", fault_type=kind, value="", onset_s=str(onset), **cells)


def test_the_outcome_table_counts_captures_cams_and_the_recoveries_of_fault_free_flight() -> None:
    rows = [
        _fault(captured=True, recovery_time_s=601.9, closest_approach_m=1.1, delta_v_mps=0.6),
        _fault(captured=True, recovery_time_s=300.0, closest_approach_m=1.05, delta_v_mps=0.7),  # before onset
        _fault(captured=False, cam_triggered=True, cam_completed=True, corridor_left=True, closest_approach_m=2.0),
        _fault(captured=False, keep_out_violated=True, closest_approach_m=0.3),
        _row(thruster="", fault_type="", captured=True, recovery_time_s=900.0),  # a fault-free flight that acted
        _row(thruster="", fault_type="", captured=True),
    ]
    lines = outcome_aggregates.outcome_lines(rows)
    row = next(line for line in lines if line.startswith("| on | paper+glr |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2:5] == ["switch_branch", "4", "2/4"]
    assert float(cells[5]) == pytest.approx(0.0976, abs=1e-3)  # Clopper-Pearson 95 % lower bound of 2/4
    assert cells[6:10] == ["3/4", "1", "1", "1 (1)"]  # captured or CAM completed; corridor; keep-out; CAMs
    assert cells[10] == "0.300"
    # fault-free flight: 4 x 600 s before the onsets + 2 x 1400 s = 1.444 h, with 2 actions in it
    assert cells[13:15] == ["1.44", "2"]
    assert float(cells[15]) > 100.0 * 2 / 1.444
    kinds = [line for line in lines if line.startswith("| stuck_open | on |")]
    assert kinds and "| 4 | 2/4 | 1 | 1 | 1.9 | 1.9 |" in kinds[0]  # only the after-onset action has a latency


def test_the_latency_curve_is_the_capture_rate_per_kind_and_added_latency(tmp_path: Path) -> None:
    rows = []
    for lat, captured in ((0.0, [True, True]), (5.0, [True, False]), (40.0, [False, False])):
        for c in captured:
            rows.append(_fault(captured=c, recovery_added_latency_s=lat))
            rows.append(_fault("stuck_closed", captured=True, recovery_added_latency_s=lat))
    curves = outcome_aggregates.latency_curves(rows)
    assert curves["stuck_open"] == [(0.0, 2, 2), (5.0, 1, 2), (40.0, 0, 2)]
    assert curves["stuck_closed"] == [(0.0, 2, 2), (5.0, 2, 2), (40.0, 2, 2)]
    table = outcome_aggregates.latency_table(curves)
    assert "| fault kind | +0 s | +5 s | +40 s |" in table
    assert any(line.startswith("| stuck_open | 2/2 (0.22) | 1/2 (0.03) | 0/2 (0.00) |") for line in table)
    figure = outcome_aggregates.latency_figure(rows, tmp_path / "latency.png")
    assert figure is not None and figure.read_bytes()[:4] == b"\x89PNG"
    # one latency only, or open-loop rows: no curve
    assert outcome_aggregates.latency_curves([r for r in rows if r["recovery_added_latency_s"] == "0.0"]) == {}
    assert outcome_aggregates.latency_figure([], tmp_path / "none.png") is None


def test_a_table_without_the_outcome_columns_has_no_outcome_section(tmp_path: Path) -> None:
    old = [{c: "" for c in runner.DISPERSION_COLUMNS} | {"status": "ok", "seed_set": "validation", "scheme": "paper"}]
    assert outcome_aggregates.outcome_lines(old) == []
    # and such a table still resumes: its header is accepted, the outcome cells are dropped
    results = tmp_path / "results.csv"
    with results.open("w", newline="") as f:
        csv.writer(f).writerow(runner.DISPERSION_COLUMNS)
    assert runner.read_done(results) == {}
