"""Soak and shared-memory hygiene: back-to-back runs leave nothing behind, and the stale-segment
cleanup removes only the files of the run's dead processes.

``tools/soak.py`` itself checks every figure (processes, descriptors, /dev/shm files, bags, FDI
results) and exits 1 when one fails; here it runs 3 short runs (20 full runs: ``-m slow``), and the
cleanup is checked on a folder standing for /dev/shm with real processes holding the locks.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from hardening_helpers import ROOT, SHORT, env

from msr_orchestrator.graph.shm_cleanup import ShmTracker

SOAK = ROOT / "tools" / "soak.py"


def _soak(tmp_path: Path, *args: str, timeout: float) -> tuple[int, str]:
    p = subprocess.run(
        [sys.executable, str(SOAK), "--out", str(tmp_path / "soak"), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env(),
    )
    print(p.stdout, p.stderr)
    return p.returncode, p.stdout


def _check_soak_output(out: str, runs: int) -> None:
    rows = re.findall(r"^\s+(\d+)\s+(-?\d+)\s+[\d.]+\s+(\d+)\s+(\d+)\s+(\d+)\s+(\d+)\s+(\d+)\s+(\d+)", out, re.M)
    assert len(rows) == runs
    assert all(rc == "0" and procs == "0" and left == "0" for _, rc, _, _, procs, _, _, left in rows)
    assert len({messages for _, _, messages, *_ in rows}) == 1  # the same count in every bag
    assert len({fds for _, _, _, fds, *_ in rows}) == 1  # no descriptor growth
    assert all(int(used) >= 15 for *_, used, _, _ in rows)  # 5 nodes x (data segment + 2 ports) seen
    assert re.search(r"left by these runs: 0\n", out) and "left by these runs: 0;" in out
    assert "per-topic counts equal across runs: yes" in out and "fdi results equal to run 1's: yes" in out
    assert out.rstrip().endswith("soak: OK")


@pytest.mark.graph
def test_three_short_runs_back_to_back_leave_nothing(tmp_path: Path) -> None:
    rc, out = _soak(tmp_path, "--runs", "3", *SHORT, timeout=600)
    assert rc == 0
    _check_soak_output(out, 3)
    assert "'isolated_thruster': 1" in out and "'detection_time_s': 1.0" in out


@pytest.mark.graph
@pytest.mark.slow
def test_twenty_reference_runs_back_to_back_leave_nothing(tmp_path: Path) -> None:
    rc, out = _soak(tmp_path, timeout=3600)
    assert rc == 0
    _check_soak_output(out, 20)
    assert "(126008 messages:" in out  # 14001 steps x 9 topics, less the first delivered


HOLDER = """
import fcntl, mmap, os, sys
held = []
for name in sys.argv[1:]:
    fd = os.open(name, os.O_RDWR | os.O_CREAT, 0o644)
    if name.endswith("_el"):
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    else:
        os.ftruncate(fd, 4096)
        held.append(mmap.mmap(fd, 4096))
    held.append(fd)
print("ready", flush=True)
sys.stdin.read()
"""


def _holder(*paths: Path) -> subprocess.Popen[str]:
    p = subprocess.Popen(
        [sys.executable, "-c", HOLDER, *map(str, paths)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    assert p.stdout is not None and p.stdout.readline() == "ready\n"
    return p


def test_the_cleanup_removes_only_stale_files_of_the_runs_processes(tmp_path: Path) -> None:
    shm = tmp_path
    f = {name: shm / name for name in (
        "fastrtps_dead", "fastrtps_dead_el",  # the data segment of a killed node
        "fastrtps_port1", "fastrtps_port1_el",  # a port whose owner removed its lock on a clean stop
        "fastrtps_live", "fastrtps_live_el",  # a live process's segment
        "fastrtps_port2", "fastrtps_port2_el",  # a port taken over by another process since
        "fastrtps_other", "fastrtps_other_el",  # a stale segment of another run: never seen
    )}  # fmt: skip
    (shm / "sem.fastrtps_port1_mutex").write_bytes(b"\0" * 32)
    (shm / "sem.fastrtps_live_mutex").write_bytes(b"\0" * 32)
    f["fastrtps_other"].write_bytes(b"x")
    f["fastrtps_other_el"].write_bytes(b"")
    dead = _holder(f["fastrtps_dead"], f["fastrtps_dead_el"], f["fastrtps_port1"], f["fastrtps_port1_el"])
    live = _holder(f["fastrtps_live"], f["fastrtps_live_el"])
    taken = _holder(f["fastrtps_port2"], f["fastrtps_port2_el"])
    tracker = ShmTracker(shm_dir=shm)
    tracker.observe([dead.pid, live.pid, taken.pid])
    assert set(tracker.seen) == {n for n in f if "other" not in n}
    dead.send_signal(signal.SIGKILL)
    dead.wait()
    f["fastrtps_port1_el"].unlink()
    taken.communicate("")  # exits; another process makes the port's lock anew and holds it
    f["fastrtps_port2_el"].unlink()
    newcomer = _holder(f["fastrtps_port2_el"])
    try:
        report = tracker.cleanup()
        assert sorted(report.removed) == [
            "fastrtps_dead",
            "fastrtps_dead_el",
            "fastrtps_port1",
            "fastrtps_port1_el",
            "sem.fastrtps_port1_mutex",
        ]
        assert sorted(report.in_use) == ["fastrtps_live", "fastrtps_port2"] and report.left == []
        assert sorted(p.name for p in shm.iterdir()) == [
            "fastrtps_live",
            "fastrtps_live_el",
            "fastrtps_other",
            "fastrtps_other_el",
            "fastrtps_port2",
            "fastrtps_port2_el",
            "sem.fastrtps_live_mutex",
        ]
    finally:
        for p in (live, newcomer):
            p.communicate("")
