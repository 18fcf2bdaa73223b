"""Table 1 on the reference flights: the improved design with direction isolation meets the targets."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from msr_orchestrator.studies.table1 import main

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "stuck_open.yaml"


def _table(tmp_path: Path, *args: str) -> dict:
    assert main(["--scenario", str(SCENARIO), "--out", str(tmp_path), *args]) == 0
    return json.loads((tmp_path / "table1.json").read_text())


def _check_targets(result: dict, thrusters: list[int]) -> None:
    assert result["false_alarm_runs"] == 0
    assert max(result["validation_max_norm_m"], default=0.0) < result["threshold_m"]
    for thruster, row in zip(thrusters, result["rows"], strict=True):
        assert row["detected"] and row["correct"] and row["isolated_thruster"] == thruster, row
        assert 0.0 < row["detection_time_s"] <= 1.1, row  # the paper's worst detection
        assert row["detection_time_s"] < row["isolation_time_s"] <= 4.0, row  # the paper's worst isolation


def test_two_thrusters_on_a_few_seeds(tmp_path: Path) -> None:
    out = _table(
        tmp_path,
        "--seeds",
        "2",
        "--validation-seeds",
        "1",
        "--thrusters",
        "1,6",
        "--designs",
        "improved",
        "--isolations",
        "direction",
    )
    (result,) = out["results"]
    assert result["fault_free_runs"] == 3
    _check_targets(result, [1, 6])


@pytest.mark.slow
def test_table1_targets_on_20_seeds(tmp_path: Path) -> None:
    out = _table(tmp_path, "--designs", "improved", "--isolations", "direction")
    (result,) = out["results"]
    assert len(result["selection_max_norm_m"]) == 20 and result["fault_free_runs"] == 30
    _check_targets(result, list(range(1, 9)))
