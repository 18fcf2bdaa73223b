"""A ROS_DOMAIN_ID of its own for each run, held by a file lock for the run's lifetime.

Concurrent runs on one machine (tests, campaigns, two users) each hold a different id, so
with LOCALHOST discovery they cannot hear each other. The lock is an ``flock`` on an open file: the
run's node processes inherit the descriptor, so the lock lives until the last process of the run has
exited, even when the command that leased it died first.
"""

from __future__ import annotations

import fcntl
import os
import random
from dataclasses import dataclass
from pathlib import Path
from typing import IO

LOCK_DIR = Path(os.environ.get("MSR_DOMAIN_LOCK_DIR", "/tmp/msr-ros-domains"))
DOMAIN_RANGE = range(1, 101)  # 0 is everyone's default; Fast DDS ports fit up to 232 on Linux


class DomainLease:
    """Holds one free domain id; ``release()`` (or process exit) frees it."""

    def __init__(self, rng: random.Random | None = None) -> None:
        LOCK_DIR.mkdir(parents=True, exist_ok=True)
        ids = list(DOMAIN_RANGE)
        (rng or random.Random()).shuffle(ids)
        for domain_id in ids:
            f = open(LOCK_DIR / f"{domain_id}.lock", "w")  # held for the run
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                f.close()
                continue
            self.domain_id = domain_id
            self._file: IO[str] | None = f
            return
        raise RuntimeError(f"no free ROS_DOMAIN_ID in {DOMAIN_RANGE.start}..{DOMAIN_RANGE.stop - 1}")

    def fileno(self) -> int:
        """The lock file's descriptor, for the run's children to inherit."""
        if self._file is None:
            raise ValueError(f"the lease of ROS_DOMAIN_ID={self.domain_id} was released")
        return self._file.fileno()

    def release(self) -> None:
        """Close this process's descriptor; the lock is free once no child of the run holds it either
        (an explicit unlock would free it under a child that still speaks on the domain)."""
        if self._file is not None:
            self._file.close()
            self._file = None


@dataclass(frozen=True)
class Holder:
    """A ROS domain leased by a running command of the project."""

    domain_id: int
    pid: int
    command: str
    """Its command line (``msr-run scenarios/stuck_open.yaml ...``), empty when unreadable."""


def leased_domains(lock_dir: Path = LOCK_DIR, proc_locks: Path = Path("/proc/locks")) -> list[Holder]:
    """Domains whose lease file under ``lock_dir`` is locked right now, by domain id.

    Reads the kernel's lock table (``/proc/locks``: ``N: FLOCK ADVISORY WRITE PID MAJ:MIN:INODE ...``,
    device numbers in hex) and matches it against the lock files' inodes, without touching a lock.
    """
    held: dict[tuple[int, int, int], int] = {}
    try:
        lines = proc_locks.read_text().splitlines()
    except OSError:
        return []
    for line in lines:
        parts = line.split()
        if len(parts) < 6 or parts[1] != "FLOCK":  # "N: -> FLOCK ..." lines are waiters, not holders
            continue
        try:
            major, minor, inode = parts[5].split(":")
            held[(int(major, 16), int(minor, 16), int(inode))] = int(parts[4])
        except ValueError:
            continue
    out = []
    for path in lock_dir.glob("*.lock"):
        try:
            domain_id = int(path.stem)
            st = path.stat()
        except (ValueError, OSError):
            continue
        pid = held.get((os.major(st.st_dev), os.minor(st.st_dev), st.st_ino))
        if pid is None:
            continue
        try:
            raw = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            args = [a.decode(errors="replace") for a in raw if a]
            # "python .venv/bin/msr-run SCENARIO ..." -> "msr-run SCENARIO ..."
            start = next((i for i, a in enumerate(args) if Path(a).name.startswith("msr")), 0)
            command = " ".join([Path(args[start]).name, *args[start + 1 :]]) if args else ""
        except OSError:
            command = ""
        out.append(Holder(domain_id, pid, command))
    return sorted(out, key=lambda h: h.domain_id)
