"""Soak test of ``msr-run``: N back-to-back runs of one scenario, and what they leave behind.

    .venv/bin/python tools/soak.py [--runs 20] [--scenario scenarios/stuck_open.yaml] [--set KEY=VALUE ...]
                                   [--seed N] [--out DIR] [--keep-bags]

Each run is ``msr_orchestrator.graph.run.main`` called in this process (so this process is the
orchestrator whose open descriptors are counted). After each run, and before/after all of them,
it counts: the project's node processes left (none may be left by these runs); this process's
open file descriptors (no growth from the first run on); the Fast DDS shared-memory files under
``/dev/shm`` that the runs' nodes used and that are still there (none); it reads every bag back
in full with ``rosbags`` (every message; the per-topic counts must be equal across runs and equal
to the bag's summary) and compares each run's FDI result (``result.json`` ``fdi``) with the first
run's. Prints one line per run and a before/after table; exits 0 when every check holds, 1 when
one fails, 2 on invalid arguments (or scenario), 128 + the signal on SIGINT, SIGTERM or SIGHUP.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import shutil
import sys
import time
from collections import Counter
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from msr_common.lifecycle import STOP_SIGNALS
from msr_orchestrator.bag.reader import BagError, check, raw_messages, topic_counts
from msr_orchestrator.graph import run as msr_run
from msr_orchestrator.graph.processes import node_processes
from msr_orchestrator.graph.run_folder import RunFolder
from msr_orchestrator.graph.shm_cleanup import fast_dds_files, lock_is_free, segment_of

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class RunRecord:
    """What one run left: exit code, wall time, per-topic counts, FDI result, fds, processes, shm files."""

    index: int
    returncode: int
    wall_s: float
    counts: dict[str, int]
    fdi: dict[str, Any] | None
    fds: int
    processes_left: list[int]
    shm_seen: dict[str, int]
    shm_removed: int
    shm_left: list[str]
    problems: list[str]


def open_fds() -> int:
    """Open file descriptors of this process."""
    return len(os.listdir("/proc/self/fd"))


def child_processes() -> list[int]:
    """Pids whose parent is this process (zombies included)."""
    me = str(os.getpid())
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if (entry / "stat").read_text().rsplit(")", 1)[1].split()[1] == me:
                    out.append(int(entry.name))
            except (OSError, IndexError):
                continue
    return out


def read_bag(bag: Path) -> tuple[dict[str, int], list[str]]:
    """Per-topic counts from reading every message with rosbags, and what is wrong with the bag."""
    problems = []
    try:
        checked = check(bag)
        if not checked.complete:
            return {}, [f"bag {bag} damaged: {'; '.join(checked.problems)}"]
        counts = dict(Counter(topic for topic, _, _ in raw_messages(bag)))
        summary = topic_counts(bag)
    except BagError as err:
        return {}, [f"bag unreadable: {err}"]
    if counts != summary:
        problems.append(f"bag {bag}: messages read {counts} differ from its summary {summary}")
    return counts, problems


def soak_one(index: int, scenario: Path, run_dir: Path, extra: list[str], keep_bag: bool) -> RunRecord:
    """One ``msr-run`` in this process, and what it left."""
    argv = [str(scenario), "--out", str(run_dir), "--json", *extra]
    out, err = io.StringIO(), io.StringIO()
    t0 = time.monotonic()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = msr_run.main(argv)
    wall = time.monotonic() - t0
    problems = [] if rc == 0 else [f"msr-run exited {rc}: {err.getvalue().strip()[-2000:]}"]
    counts: dict[str, int] = {}
    fdi = None
    if rc == 0:
        counts, bag_problems = read_bag(run_dir / "bag")
        problems += bag_problems
        fdi = json.loads(RunFolder(run_dir).result_file.read_text()).get("fdi")
    shm = json.loads((run_dir / "logs" / "shm.json").read_text()) if (run_dir / "logs" / "shm.json").exists() else {}
    # the run's files still there as the same file (same inode) the nodes used, with no live owner
    now = fast_dds_files()
    left = sorted(
        n for n, inode in shm.get("seen", {}).items() if now.get(n) == inode and lock_is_free(segment_of(n))
    )  # a segment another process took over since (its lock is held) is not left by the run
    left += [n for n in shm.get("left", []) if n not in left]
    if left:
        problems.append(f"Fast DDS files of the run left in /dev/shm: {left}")
    procs = node_processes(run_dir)
    if procs:
        problems.append(f"node processes left: {procs}")
    children = child_processes()
    if children:
        problems.append(f"child processes of the soak left: {children}")
    if not keep_bag and rc == 0:
        shutil.rmtree(run_dir / "bag")
    return RunRecord(
        index,
        rc,
        wall,
        counts,
        fdi,
        open_fds(),
        procs,
        shm.get("seen", {}),
        len(shm.get("removed", [])),
        left,
        problems,
    )


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tools/soak.py", description=__doc__.split("\n")[0])
    p.add_argument("--runs", type=int, default=20, help="number of back-to-back runs (default 20)")
    p.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "stuck_open.yaml", help="scenario YAML")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="as msr-run")
    p.add_argument("--seed", type=int, help="as msr-run")
    p.add_argument("--out", type=Path, help="folder of the run folders (default runs/soak-<time>)")
    p.add_argument("--keep-bags", action="store_true", help="keep every bag (default: removed once checked)")
    return p


STOP_EXIT_CODES = tuple(128 + s for s in STOP_SIGNALS)
"""What ``msr-run`` returns when a stop signal ended it: the soak stops there too."""


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.runs < 1:
        print(f"soak: --runs {args.runs}: expected at least 1", file=sys.stderr)
        return 2
    out = args.out or ROOT / "runs" / f"soak-{datetime.now(UTC):%Y%m%d-%H%M%S}"
    if out.exists() and any(out.iterdir()):
        print(f"soak: --out {out}: folder exists and is not empty", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    extra = [f"--set={o}" for o in args.overrides] + ([] if args.seed is None else ["--seed", str(args.seed)])
    fds_before, procs_before, shm_before = open_fds(), len(node_processes()), fast_dds_files()
    print(f"soak: {args.runs} runs of {args.scenario} {' '.join(extra)} into {out}", flush=True)
    print(
        f"{'run':>4} {'rc':>3} {'wall s':>7} {'messages':>9} {'fds':>4} {'procs':>5} {'shm used':>8} "
        f"{'removed':>7} {'left':>4}  fdi"
    )
    records: list[RunRecord] = []
    for i in range(args.runs):
        rec = soak_one(i + 1, args.scenario, out / f"run{i + 1:02d}", extra, args.keep_bags)
        records.append(rec)
        fdi = (
            "-"
            if rec.fdi is None
            else (
                f"detected {rec.fdi['detection_time_s']} s, isolated T{rec.fdi['isolated_thruster']} "
                f"{rec.fdi['isolation_time_s']} s"
            )
        )
        used = len({segment_of(n) for n in rec.shm_seen})
        print(
            f"{rec.index:>4} {rec.returncode:>3} {rec.wall_s:>7.1f} {sum(rec.counts.values()):>9} {rec.fds:>4} "
            f"{len(rec.processes_left):>5} {used:>8} {rec.shm_removed:>7} {len(rec.shm_left):>4}  {fdi}",
            flush=True,
        )
        for problem in rec.problems:
            print(f"     ! {problem}", flush=True)
        if rec.returncode == 2 or rec.returncode in STOP_EXIT_CODES:
            return rec.returncode
    failures = [f"run {r.index}: {p}" for r in records for p in r.problems]
    first = records[0]
    for r in records[1:]:
        if r.counts != first.counts:
            failures.append(f"run {r.index}: per-topic counts {r.counts} differ from run 1's {first.counts}")
        if r.fdi != first.fdi:
            failures.append(f"run {r.index}: fdi result {r.fdi} differs from run 1's {first.fdi}")
    fds_after = [r.fds for r in records]
    if max(fds_after) > fds_after[0]:
        failures.append(f"open descriptors grew: {fds_after} after each run")
    shm_after = fast_dds_files()
    seen = {segment_of(n) for r in records for n in r.shm_seen}
    new = [n for n, inode in shm_after.items() if shm_before.get(n) != inode]
    # left by these runs: a file the runs' nodes used (same inode) that no live process holds (a segment
    # another process took over since is not theirs)
    left_of_runs = sorted(
        {n for r in records for n, inode in r.shm_seen.items() if shm_after.get(n) == inode}
        - {n for n in shm_after if not lock_is_free(segment_of(n))}
    )
    if left_of_runs:
        failures.append(f"Fast DDS files created by these runs left in /dev/shm: {left_of_runs}")
    gone = [n for n in shm_before if n not in shm_after]
    print()
    print(f"{'':34} {'before':>7} {'after':>7}")
    print(
        f"{'node processes on this machine':34} {procs_before:>7} {len(node_processes()):>7}   "
        f"left by these runs: {sum(len(r.processes_left) for r in records)}"
    )
    print(
        f"{'open fds of this process':34} {fds_before:>7} {fds_after[-1]:>7}   "
        f"after run 1: {fds_after[0]}, most after any run: {max(fds_after)}"
    )
    print(
        f"{'Fast DDS files in /dev/shm':34} {len(shm_before):>7} {len(shm_after):>7}   "
        f"segments the runs' nodes used: {len(seen)}, files removed as stale: "
        f"{sum(r.shm_removed for r in records)}, left by these runs: {len(left_of_runs)}; "
        f"of other processes meanwhile: {len(set(new) - set(left_of_runs))} new, {len(gone)} gone"
    )
    counts_equal = all(r.counts == first.counts for r in records)
    print(
        f"bags: {sum(1 for r in records if r.counts)} of {len(records)} read back in full with rosbags; "
        f"per-topic counts equal across runs: {'yes' if counts_equal else 'NO'} "
        f"({sum(first.counts.values())} messages: {dict(sorted(first.counts.items()))})"
    )
    fdi_equal = all(r.fdi == first.fdi for r in records)
    print(f"fdi results equal to run 1's: {'yes' if fdi_equal else 'NO'} ({first.fdi})")
    walls = [r.wall_s for r in records]
    print(f"wall time per run: min {min(walls):.1f} s, max {max(walls):.1f} s, total {sum(walls):.0f} s")
    if failures:
        print(f"\nsoak: FAILED ({len(failures)} problems):", file=sys.stderr)
        for f in failures:
            print(f"  {f}", file=sys.stderr)
        return 1
    print("soak: OK")
    return 0


if __name__ == "__main__":
    sys.exit(main())
