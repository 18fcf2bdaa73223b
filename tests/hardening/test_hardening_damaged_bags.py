"""Damaged bags: cut short at any byte, or with bytes flipped inside a chunk or the summary.

What can be read is read: every complete chunk whose CRC matches, through the summary when it is
intact and by streaming when it is not, with a :class:`PartialBagWarning` that names the file and
how many messages were recovered; a file of which nothing can be read raises :class:`BagError`
naming it. Never another exception. The bag here is written by the project's own ``BagWriter``
with small chunks (about 86 messages each), and its payloads are numbered, so what is recovered can
be compared message for message with what was written.
"""

from __future__ import annotations

import io
import warnings
from dataclasses import dataclass
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.data_stream import ReadDataStream
from mcap.reader import SeekingReader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from rosbags.typesys import Stores, get_typestore

from msr_orchestrator.bag.reader import BagError, PartialBagWarning, check, messages, raw_messages, topic_counts
from msr_orchestrator.bag.writer import BagWriter
from msr_ros.msgdefs import schema_text, type_hash

N = 1500
TOPICS = {"/text": "std_msgs/msg/String", "/count": "std_msgs/msg/UInt64"}
_TS = get_typestore(Stores.ROS2_JAZZY)


@dataclass(frozen=True)
class Layout:
    """The intact bag: its bytes, and each chunk's byte range and messages ``(topic, t, data)``."""

    data: bytes
    chunks: list[tuple[int, int, list[tuple[str, int, bytes]]]]

    @property
    def all(self) -> list[tuple[str, int, bytes]]:
        return sorted((m for _, _, ms in self.chunks for m in ms), key=lambda m: m[1])

    def before(self, cut: int) -> list[tuple[str, int, bytes]]:
        """The messages of the chunks that end at or before byte ``cut``."""
        return sorted((m for _, end, ms in self.chunks if end <= cut for m in ms), key=lambda m: m[1])


@pytest.fixture(scope="module")
def layout(tmp_path_factory: pytest.TempPathFactory) -> Layout:
    bag = BagWriter(tmp_path_factory.mktemp("intact") / "bag", chunk_size=4096)
    for topic, type_name in TOPICS.items():
        bag.add_topic(topic, type_name, schema_text(type_name), [], type_hash(type_name))
    string, uint64 = _TS.types["std_msgs/msg/String"], _TS.types["std_msgs/msg/UInt64"]
    for k in range(N):
        t = k * 100_000_000
        bag.write("/text", bytes(_TS.serialize_cdr(string(data=f"message {k}"), "std_msgs/msg/String")), t)
        bag.write("/count", bytes(_TS.serialize_cdr(uint64(data=k), "std_msgs/msg/UInt64")), t)
    bag.close()
    data = bag.mcap_path.read_bytes()
    reader = SeekingReader(io.BytesIO(data))
    summary = reader.get_summary()
    assert summary is not None
    chunks = []
    for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        stream = io.BytesIO(data)
        stream.seek(index.chunk_start_offset + 9)
        chunk = Chunk.read(ReadDataStream(stream))
        ms = [
            (summary.channels[r.channel_id].topic, r.log_time, r.data)
            for r in breakup_chunk(chunk)
            if isinstance(r, Message)
        ]
        chunks.append((index.chunk_start_offset, index.chunk_start_offset + index.chunk_length, ms))
    assert len(chunks) > 30 and sum(len(ms) for _, _, ms in chunks) == 2 * N
    return Layout(data, chunks)


def _write(tmp_path: Path, name: str, data: bytes) -> Path:
    path = tmp_path / f"{name}.mcap"
    path.write_bytes(data)
    return path


def _read(path: Path) -> tuple[list[tuple[str, int, bytes]], list[PartialBagWarning]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = list(raw_messages(path))
    return got, [w.message for w in caught if isinstance(w.message, PartialBagWarning)]


def test_a_whole_bag_is_read_by_rosbags_without_warning(layout: Layout, tmp_path: Path) -> None:
    path = _write(tmp_path, "whole", layout.data)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert check(path).complete and check(path).messages == 2 * N
        assert list(raw_messages(path)) == layout.all
        assert topic_counts(path) == {"/text": N, "/count": N}
        assert [m.data for _, _, m in messages(path, ["/count"])] == list(range(N))


@pytest.mark.parametrize("where", ["magic", "header", "first chunk", "chunk 20", "between chunks", "footer"])
def test_a_bag_cut_short_is_read_up_to_its_last_complete_chunk(layout: Layout, tmp_path: Path, where: str) -> None:
    starts = [start for start, _, _ in layout.chunks]
    cut = {
        "magic": 5,
        "header": starts[0] - 3,
        "first chunk": (starts[0] + starts[1]) // 2,
        "chunk 20": (starts[19] + starts[20]) // 2,
        "between chunks": layout.chunks[29][1],  # right after chunk 30, before its message indexes
        "footer": len(layout.data) - 20,
    }[where]
    path = _write(tmp_path, "cut", layout.data[:cut])
    expected = layout.before(cut)
    if not expected:
        with pytest.raises(BagError, match=str(path)):
            _read(path)
        return
    got, warned = _read(path)
    assert got == expected
    assert len(warned) == 1 and warned[0].path == path and warned[0].recovered == len(expected)
    assert str(path) in str(warned[0]) and f"{len(expected)} messages recovered" in str(warned[0])
    assert warned[0].problems[0].startswith("no summary")
    counts = {t: sum(1 for m in expected if m[0] == t) for t in TOPICS}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PartialBagWarning)
        assert topic_counts(path) == counts
        values = [m.data for _, _, m in messages(path, ["/count"])]
    assert values == list(range(counts["/count"]))  # a prefix, decoded with the bag's own schemas
    print(f"cut at byte {cut} of {len(layout.data)} ({where}): {len(expected)} of {2 * N} messages recovered")


def test_a_damaged_chunk_is_skipped_and_the_others_read(layout: Layout, tmp_path: Path) -> None:
    start, end, lost = layout.chunks[4]
    data = bytearray(layout.data)
    for i in range(8):
        data[(start + end) // 2 + i] ^= 0xFF
    path = _write(tmp_path, "flipped", bytes(data))
    checked = check(path)
    assert not checked.complete and checked.messages == 2 * N - len(lost)
    assert (
        checked.problems == (checked.problems[0],)
        and f"chunk 5 of {len(layout.chunks)} at byte {start}" in (checked.problems[0])
    )
    got, warned = _read(path)
    assert got == [m for m in layout.all if m not in lost]
    assert warned[0].recovered == 2 * N - len(lost)
    # the same chunk damaged in a bag also cut short: streamed past it, up to the cut
    cut = layout.chunks[30][1]
    got, warned = _read(_write(tmp_path, "flipped-cut", bytes(data[:cut])))
    assert got == [m for m in layout.before(cut) if m not in lost]
    assert any(f"chunk at byte {start}: damaged" in p for p in warned[0].problems)


def test_a_damaged_summary_falls_back_to_streaming(layout: Layout, tmp_path: Path) -> None:
    data = bytearray(layout.data)
    data[len(data) - 200] ^= 0x55  # inside the summary section (chunk indexes, statistics)
    got, warned = _read(_write(tmp_path, "summary", bytes(data)))
    assert got == layout.all
    assert warned[0].problems[0].startswith("summary damaged: its CRC does not match")


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(min_value=0, max_value=10**7), flips=st.lists(st.integers(0, 10**7), max_size=3))
def test_any_cut_or_flip_gives_an_intact_subset_or_a_bag_error(
    layout: Layout, tmp_path: Path, cut: int, flips: list[int]
) -> None:
    data = bytearray(layout.data[: cut % (len(layout.data) + 1)])
    for f in flips:
        if data:
            data[f % len(data)] ^= 0xA5
    path = _write(tmp_path, "fuzz", bytes(data))
    try:
        got, _ = _read(path)
    except BagError as err:
        assert str(path) in str(err)
        return
    original = set(layout.all)
    assert all(m in original for m in got)  # never a damaged message: every chunk's CRC is checked
    if not flips:
        assert got == layout.before(len(data))


def test_what_is_not_a_bag_raises_a_bag_error_naming_it(tmp_path: Path) -> None:
    for name, data in {"empty": b"", "text": b"not a bag at all\n", "magic only": b"\x89MCAP0\r\n"}.items():
        path = _write(tmp_path, name.replace(" ", "_"), data)
        for read in (check, topic_counts, lambda p: list(raw_messages(p)), lambda p: list(messages(p, ["/a"]))):
            with pytest.raises(BagError, match=str(path)):
                read(path)
    with pytest.raises(BagError, match="no such bag"):
        check(tmp_path / "missing")
    (tmp_path / "folder").mkdir()
    with pytest.raises(BagError, match=r"expected one \.mcap file"):
        topic_counts(tmp_path / "folder")
