"""``msr-replay`` on damaged bags: what can be read is replayed, with a warning; nothing readable: exit 2.

A bag cut short (as a killed recorder leaves it, without ``metadata.yaml``) reruns the FDI on the
steps it still holds and gives the recorded statuses of those steps byte for byte; a bag with a
damaged chunk reruns on the others; a bag of which nothing can be read is refused with exit 2 and
a message naming the file, never a traceback.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from hardening_helpers import replay
from mcap.reader import SeekingReader

from msr_common import topics
from msr_orchestrator.bag.reader import raw_messages

pytestmark = pytest.mark.graph


def _damaged_copy(recorded: Path, dest: Path, data: bytes) -> Path:
    """A run folder like ``recorded`` whose bag file holds ``data`` and has no ``metadata.yaml``."""
    (dest / "bag").mkdir(parents=True)
    shutil.copy(recorded / "scenario.yaml", dest / "scenario.yaml")
    (dest / "bag" / "bag_0.mcap").write_bytes(data)
    return dest / "bag"


def _chunks(mcap: Path) -> list[tuple[int, int]]:
    with open(mcap, "rb") as f:
        summary = SeekingReader(f).get_summary()
    assert summary is not None
    return sorted((c.chunk_start_offset, c.chunk_start_offset + c.chunk_length) for c in summary.chunk_indexes)


def _statuses(bag: Path) -> list[tuple[int, bytes]]:
    return [(t, raw) for _, t, raw in raw_messages(bag, [topics.FDI_STATUS])]


def test_a_bag_cut_short_is_rerun_on_what_it_holds(short_run: Path, tmp_path: Path) -> None:
    mcap = short_run / "bag" / "bag_0.mcap"
    chunks = _chunks(mcap)
    assert len(chunks) >= 3
    cut = (chunks[1][1] + chunks[2][1]) // 2  # inside the third chunk
    bag = _damaged_copy(short_run, tmp_path / "cut", mcap.read_bytes()[:cut])
    res = replay(str(bag), "--rerun-fdi", "--out", str(tmp_path / "rerun"), "--json")
    assert res.returncode == 0, res.stderr
    assert "msr-replay: warning: damaged bag" in res.stderr and str(bag / "bag_0.mcap") in res.stderr
    assert "no summary" in res.stderr and "messages recovered" in res.stderr and "Traceback" not in res.stderr
    rerun = _statuses(tmp_path / "rerun" / "bag")
    recorded_statuses = _statuses(short_run / "bag")
    print(f"cut at byte {cut} of {mcap.stat().st_size}: {len(rerun)} of {len(recorded_statuses)} statuses rerun")
    assert 100 < len(rerun) < len(recorded_statuses)
    assert rerun == recorded_statuses[: len(rerun)]  # the same statuses, byte for byte, up to the cut


def test_a_bag_with_a_damaged_chunk_is_rerun_on_the_others(short_run: Path, tmp_path: Path) -> None:
    mcap = short_run / "bag" / "bag_0.mcap"
    start, end = _chunks(mcap)[1]
    data = bytearray(mcap.read_bytes())
    for i in range(16):
        data[(start + end) // 2 + i] ^= 0xFF
    bag = _damaged_copy(short_run, tmp_path / "flipped", bytes(data))
    res = replay(str(bag), "--rerun-fdi", "--out", str(tmp_path / "rerun"), "--json")
    assert res.returncode == 0, res.stderr
    assert f"chunk 2 of {len(_chunks(mcap))} at byte {start}: damaged" in res.stderr, res.stderr
    played = [t for _, t, _ in raw_messages(short_run / "bag", [topics.NAV_SOLUTION])]
    with pytest.warns(UserWarning, match="messages recovered"):
        kept = [t for _, t, _ in raw_messages(bag, [topics.NAV_SOLUTION])]
    rerun = _statuses(tmp_path / "rerun" / "bag")
    assert 0 < len(kept) < len(played)
    assert [t for t, _ in rerun] == kept  # one status for each NAV sample left, none for the lost ones


def test_a_bag_of_which_nothing_can_be_read_is_refused(short_run: Path, tmp_path: Path) -> None:
    mcap = short_run / "bag" / "bag_0.mcap"
    for name, data in {"header": mcap.read_bytes()[:100], "garbage": b"\0" * 5000}.items():
        bag = _damaged_copy(short_run, tmp_path / name, data)
        res = replay(str(bag), "--rerun-fdi", "--out", str(tmp_path / f"rerun-{name}"))
        assert res.returncode == 2, res.stderr
        assert str(bag / "bag_0.mcap") in res.stderr and "Traceback" not in res.stderr
        assert ("nothing can be read" if name == "header" else "not an MCAP file") in res.stderr
