"""Read a recorded bag back with ``rosbags`` (an independent reader, not our writer)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader


class BagError(RuntimeError):
    """A bag that cannot be read; the message names the file and the problem."""


def messages(bag: str | Path, topic_names: list[str]) -> Iterator[tuple[str, int, Any]]:
    """Yield ``(topic, log_time_ns, decoded message)`` for the given topics, in log-time order."""
    path = Path(bag)
    try:
        with AnyReader([path]) as reader:
            conns = [c for c in reader.connections if c.topic in topic_names]
            for conn, t, raw in reader.messages(connections=conns):
                yield conn.topic, t, reader.deserialize(raw, conn.msgtype)
    except BagError:
        raise
    except Exception as err:  # rosbags raises several types for damaged files
        raise BagError(f"{path}: cannot read bag ({type(err).__name__}: {err})") from None


def topic_counts(bag: str | Path) -> dict[str, int]:
    path = Path(bag)
    try:
        with AnyReader([path]) as reader:
            counts: dict[str, int] = {}
            for conn in reader.connections:
                counts[conn.topic] = counts.get(conn.topic, 0) + conn.msgcount
            return counts
    except Exception as err:
        raise BagError(f"{path}: cannot read bag ({type(err).__name__}: {err})") from None
