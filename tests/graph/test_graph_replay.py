"""``msr-replay --rerun-fdi``: the recorded parameters reproduce the recorded FDI status exactly."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import run_msr
from rosbags.highlevel import AnyReader

from msr_common import topics

pytestmark = pytest.mark.graph


def _replay(*args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.run(
        [sys.executable, "-m", "msr_orchestrator.graph.replay", *args],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )


def _statuses(bag: Path) -> tuple[list[bytes], dict[str, int]]:
    with AnyReader([bag]) as reader:
        raw = [bytes(r) for c, _, r in reader.messages() if c.topic == topics.FDI_STATUS]
        return raw, {c.topic: c.msgcount for c in reader.connections}


def test_rerun_reproduces_and_a_new_threshold_changes_the_fdi(tmp_path: Path) -> None:
    run = run_msr(
        "stuck_open.yaml",
        tmp_path / "run",
        *("--set", "time.duration_s=60", "--set", "fault.onset_s=40"),
        *("--set", "fdi.scheme=paper"),  # J_T alone declares (paper+glr would declare by its GLR as well)
        "--json",
    )
    assert run.returncode == 0, run.stderr
    recorded, counts = _statuses(tmp_path / "run" / "bag")
    same = _replay(str(tmp_path / "run" / "bag"), "--rerun-fdi", "--out", str(tmp_path / "same"), "--json")
    assert same.returncode == 0, same.stderr
    rerun, rerun_counts = _statuses(tmp_path / "same" / "bag")
    assert rerun == recorded and len(rerun) == 601
    assert rerun_counts == counts  # every recorded topic is in the new bag, once
    changed = _replay(
        str(tmp_path / "run" / "bag"),
        "--rerun-fdi",
        "--param",
        "fdi.threshold_m=0.03",
        "--out",
        str(tmp_path / "changed"),
        "--json",
    )
    assert changed.returncode == 0, changed.stderr
    assert _statuses(tmp_path / "changed" / "bag")[0] != recorded
    before, after = json.loads(same.stdout)["fdi"], json.loads(changed.stdout)["fdi"]
    assert before == run.json["fdi"]
    assert after["threshold"] == 0.03 and after["detection_time_s"] > before["detection_time_s"]


def test_replay_refuses_what_is_not_a_bag(tmp_path: Path) -> None:
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "metadata.yaml").write_text("not: a bag\n")
    res = _replay(str(tmp_path / "bag"), "--rerun-fdi")
    assert res.returncode == 2 and str(tmp_path / "bag") in res.stderr and "Traceback" not in res.stderr
    missing = _replay(str(tmp_path / "nothing"), "--rerun-fdi")
    assert missing.returncode == 2 and "Traceback" not in missing.stderr
