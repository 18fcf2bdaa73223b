"""A ROS_DOMAIN_ID of its own for each run, held by a file lock for the run's lifetime.

Concurrent runs on one machine (tests, campaigns, two users) each hold a different id, so
with LOCALHOST discovery they cannot hear each other. The lock dies with the process.
"""

from __future__ import annotations

import fcntl
import os
import random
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

    def release(self) -> None:
        if self._file is not None:
            fcntl.flock(self._file, fcntl.LOCK_UN)
            self._file.close()
            self._file = None
