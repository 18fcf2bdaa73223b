"""msr-campaign: one row per run, failures recorded, resumable, aggregates that match the rows."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from msr_orchestrator.studies.campaign import engines, runner

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "stuck_open.yaml"


def _spec(tmp_path: Path, thrusters: str = "[1, 5]", free: int = 1) -> Path:
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        f"base: {SCENARIO}\n"
        "overrides: [time.duration_s=80]\n"
        "faults:\n"
        f"  thrusters: {thrusters}\n"
        "  kinds: [{type: stuck_open}]\n"
        "  onsets_s: [50.0]\n"
        "  duration_s: 20.0\n"
        "  seeds: {first: 1, count: 1}\n"
        f"fault_free_seeds: {{first: 101, count: {free}}}\n"
    )
    return spec


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def test_a_small_campaign_writes_one_row_per_run_and_its_aggregates(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert runner.main([str(_spec(tmp_path)), "--out", str(out), "--workers", "2"]) == 0
    rows = {r["run_id"]: r for r in _rows(out)}
    assert set(rows) == {"stuck_open-t1-on50-s1", "stuck_open-t5-on50-s1", "fault_free-s101"}
    for t in (1, 5):
        r = rows[f"stuck_open-t{t}-on50-s1"]
        assert r["status"] == "ok" and r["correct"] == "True" and r["isolated_thruster"] == str(t)
        assert 0.0 < float(r["detection_time_s"]) <= 1.1
    assert rows["fault_free-s101"]["false_alarm"] == "False" and rows["fault_free-s101"]["correct"] == ""
    text = (out / "aggregates.md").read_text()
    assert "| detection rate | 2/2 = 1.000 |" in text and "| false alarms, fault-free runs | 0/1 runs" in text
    # the sweep at the scenario's own J_T agrees with what the FDI did; far above it, nothing is detected
    assert "| 1 | 0.0135 | 1.000 | 0/1 |" in text
    assert all(float(r["max_fault_norm"]) > 0.0135 for k, r in rows.items() if k.startswith("stuck_open"))
    assert (out / "spec.yaml").read_text() == (tmp_path / "spec.yaml").read_text()


def test_a_failing_run_is_recorded_and_does_not_stop_the_campaign(tmp_path: Path, monkeypatch) -> None:
    real = engines.run_inprocess

    def flaky(scenario):
        if scenario.fault is not None and scenario.fault.thruster == 5:
            raise RuntimeError("injected failure")
        return real(scenario)

    monkeypatch.setattr(engines, "run_inprocess", flaky)
    out = tmp_path / "out"
    assert runner.main([str(_spec(tmp_path)), "--out", str(out)]) == 0
    rows = {r["run_id"]: r for r in _rows(out)}
    assert rows["stuck_open-t5-on50-s1"]["status"] == "failed"
    assert "injected failure" in rows["stuck_open-t5-on50-s1"]["error"]
    assert rows["stuck_open-t1-on50-s1"]["status"] == "ok" and len(rows) == 3


def test_an_interrupted_campaign_resumes_without_redoing_finished_runs(tmp_path: Path) -> None:
    spec = _spec(tmp_path, thrusters="[1, 2, 3, 4, 5, 6, 7, 8]", free=2)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "msr_orchestrator.studies.campaign", str(spec), "--out", str(out), "--workers", "2"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        end = time.monotonic() + 120
        while time.monotonic() < end and (not (out / "results.csv").exists() or len(_rows(out)) < 2):
            time.sleep(0.2)
        p.send_signal(signal.SIGINT)
        p.communicate(timeout=60)
    finally:
        if p.poll() is None:  # a campaign that ignored the interrupt is not left behind
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == 130
    first = {r["run_id"]: r for r in _rows(out)}
    assert 2 <= len(first) < 10
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert again.returncode == 0, again.stderr
    rows = _rows(out)
    ids = [r["run_id"] for r in rows]
    assert len(ids) == len(set(ids)) == 10  # every run once: none redone, none missing
    assert all(rows[i] == r for i, r in enumerate(first.values()))  # the first session's rows untouched


@pytest.mark.parametrize(
    ("text", "named"),
    [
        (
            "base: x.yaml\nfaults: {thrusters: [9], kinds: [{type: stuck_open}], onsets_s: [1], duration_s: 1, "
            "seeds: {first: 1, count: 1}}\n",
            "faults.thrusters.0",
        ),
        ("base: x.yaml\nfault_free_seeds: {first: 1, count: 0}\n", "fault_free_seeds.count"),
        ("base: x.yaml\nbogus: 1\nfault_free_seeds: {first: 1, count: 1}\n", "bogus"),
        ("base: x.yaml\n", "nothing to run"),
    ],
)
def test_invalid_specs_exit_2_naming_the_field(tmp_path: Path, text: str, named: str, capsys) -> None:
    spec = tmp_path / "bad.yaml"
    spec.write_text(text)
    if named == "nothing to run":
        (tmp_path / "out").mkdir()
        (tmp_path / "out" / "results.csv").write_text("run_id,status\n")
    assert runner.main([str(spec), "--out", str(tmp_path / "out")]) == 2
    assert named in capsys.readouterr().err


def test_the_dask_engine_on_a_local_cluster_gives_the_local_rows(tmp_path: Path) -> None:
    spec = _spec(tmp_path)
    assert runner.main([str(spec), "--out", str(tmp_path / "local"), "--workers", "2"]) == 0
    assert runner.main([str(spec), "--out", str(tmp_path / "dask"), "--engine", "dask", "--workers", "2"]) == 0

    def comparable(out: Path) -> dict[str, dict[str, str]]:
        return {r["run_id"]: {k: v for k, v in r.items() if k != "wall_s"} for r in _rows(out)}

    local, dask = comparable(tmp_path / "local"), comparable(tmp_path / "dask")
    assert len(local) == 3 and local == dask  # row for row, every field but the wall time
    assert (tmp_path / "local" / "aggregates.md").read_text() == (tmp_path / "dask" / "aggregates.md").read_text()
