"""The progress file the dynamics keeps for the orchestrator: one line, rewritten in place.

``step n_steps wall_start wall_now`` with CLOCK_MONOTONIC seconds (shared by all processes of
the machine), so the orchestrator can show progress, time the stepping, and notice a stall.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Progress:
    step: int
    n_steps: int
    wall_start: float
    wall_now: float


class ProgressWriter:
    def __init__(self, path: str | Path) -> None:
        self._file = open(path, "w")  # held open for the whole run

    def write(self, p: Progress) -> None:
        self._file.seek(0)
        self._file.write(f"{p.step} {p.n_steps} {p.wall_start:.6f} {p.wall_now:.6f}\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def read_progress(path: str | Path) -> Progress | None:
    """The last progress written, or None before the first write."""
    try:
        parts = Path(path).read_text().split()
        return Progress(int(parts[0]), int(parts[1]), float(parts[2]), float(parts[3]))
    except (OSError, ValueError, IndexError):
        return None
