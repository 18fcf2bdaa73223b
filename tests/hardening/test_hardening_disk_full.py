"""Recording when the disk fills: a 1 MiB tmpfs as ``--out`` (the bag needs about 1.6 MB for 60 s).

The run must stop with exit 1 naming the recorder and 'No space left on device', stop every node,
and leave the part of the bag already written readable (the recorder cuts the file back to its
last complete chunk; the recovery reader reads those). Mounting a tmpfs needs root: without it the
test is skipped (a loop-mounted image needs root too).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import warnings
from collections.abc import Iterator
from pathlib import Path

import pytest
from hardening_helpers import leftovers, run_msr

from msr_common import topics
from msr_orchestrator.bag.reader import PartialBagWarning, check, raw_messages

pytestmark = pytest.mark.graph


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    mnt = tmp_path / "small"
    mnt.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a small tmpfs needs root")
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip(f"mount -t tmpfs failed: {mounted.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=True)


def test_a_full_disk_stops_the_run_naming_the_recorder_and_keeps_what_was_written(small_disk: Path) -> None:
    run_dir = small_disk / "run"
    res = run_msr("stuck_open.yaml", run_dir, "--set", "time.duration_s=60", "--set", "fault.onset_s=30")
    assert res.returncode == 1, res.stderr
    assert f"node {topics.RECORDER} exited with code 1" in res.stderr, res.stderr
    assert "No space left on device" in res.stderr and "Traceback" not in res.stderr
    assert "its file system is full" in res.stderr
    procs, left, _ = leftovers(run_dir)
    assert procs == [] and left == []
    checked = check(run_dir / "bag")
    assert checked.problems == (checked.problems[0],) and checked.problems[0].startswith("no summary")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        clocks = [t for _, t, _ in raw_messages(run_dir / "bag", [topics.CLOCK])]
    assert [type(w.message) for w in caught] == [PartialBagWarning]
    print(f"disk full: {checked.messages} messages recovered ({len(clocks)} steps of 601)")
    assert clocks == [k * 100_000_000 for k in range(len(clocks))]
    assert 250 < len(clocks) < 400  # about 2.7 kB a step: most of 1 MiB, not the whole run
