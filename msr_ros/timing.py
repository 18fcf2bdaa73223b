"""Wall-clock timing of a node's samples, for ``msr-bench fdi`` (off unless ``run.timing_file`` is set).

Rows ``stamp_ns wall_ns duration_ns core_ns`` are kept in memory and written when the node closes, so
measuring costs two clock reads per sample and no I/O while the graph runs.
"""

from __future__ import annotations

import time
from pathlib import Path


class TimingLog:
    def __init__(self, path: str) -> None:
        self.path = Path(path) if path else None
        self.rows: list[tuple[int, int, int, int]] = []

    @property
    def enabled(self) -> bool:
        return self.path is not None

    def record(self, stamp_ns: int, started_ns: int, core_ns: int = 0) -> None:
        """One sample stamped ``stamp_ns`` whose handling started at ``started_ns`` (time.time_ns()),
        ``core_ns`` of it in the pure core."""
        now = time.time_ns()
        self.rows.append((stamp_ns, now, now - started_ns, core_ns))

    def close(self) -> None:
        if self.path is not None:
            self.path.write_text("".join(f"{s} {w} {d} {c}\n" for s, w, d, c in self.rows))


def read_timing(path: str | Path) -> dict[int, tuple[int, int, int]]:
    """``{stamp_ns: (wall_ns, duration_ns, core_ns)}`` of a timing file."""
    out = {}
    for line in Path(path).read_text().splitlines():
        s, w, d, c = (int(x) for x in line.split())
        out[s] = (w, d, c)
    return out
