"""What the hardening tests share: the graph tests' helpers to run ``msr-run`` as a user would, and
checks of what a run left behind (processes, Fast DDS shared-memory files)."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

from msr_orchestrator.graph.processes import node_processes
from msr_orchestrator.graph.shm_cleanup import fast_dds_files, lock_is_free, segment_of

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
_spec = importlib.util.spec_from_file_location("graph_helpers", ROOT / "tests" / "graph" / "conftest.py")
assert _spec is not None and _spec.loader is not None
graph_helpers = sys.modules.setdefault("graph_helpers", importlib.util.module_from_spec(_spec))
_spec.loader.exec_module(graph_helpers)
msr_run_command = graph_helpers.msr_run_command
run_msr = graph_helpers.run_msr
wait_for_step = graph_helpers.wait_for_step
node_pid = graph_helpers.node_pid

SHORT = ("--set", "time.duration_s=40", "--set", "fault.onset_s=30")
"""A short reference case: the FDI arms at 30 s, detects at 31.0 s and isolates thruster 1 at 31.9 s."""


def env() -> dict[str, str]:
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")


def start_msr(scenario: str, run_dir: Path, *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        msr_run_command(scenario, run_dir, *args),
        env=env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def replay(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "msr_orchestrator.graph.replay", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env(),
    )


def current_step(run_dir: Path) -> int:
    return int((run_dir / "progress.txt").read_text().split()[0])


def leftovers(run_dir: Path) -> tuple[list[int], list[str], int]:
    """What the run in ``run_dir`` left: its node processes, the Fast DDS files its nodes used that are
    still there with no live owner, and how many such files it used."""
    seen: dict[str, int] = json.loads((run_dir / "logs" / "shm.json").read_text())["seen"]
    now = fast_dds_files()
    left = [n for n, inode in seen.items() if now.get(n) == inode and lock_is_free(segment_of(n))]
    return node_processes(run_dir), left, len(seen)
