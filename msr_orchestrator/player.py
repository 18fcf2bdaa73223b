"""``msr_player``: plays a recorded bag back on sim time, as the nodes that recorded it.

Publishes every recorded topic except ``run.drop_topics``, the raw CDR bytes as recorded, in
log-time order, one step (one control period) at a time, ``/clock`` included. At ``run.speed``
> 0 the steps are paced to the wall clock. When an FDI node runs beside it (``msr-replay
--rerun-fdi``) the player keeps the dynamics' lockstep with it: the FDI may trail by at most
``FDI_LAG_STEPS`` steps, and the player finishes only when the last status has arrived, so a
rerun sees every sample exactly once, whatever the machine's load.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from itertools import groupby
from pathlib import Path

from mcap.reader import make_reader
from std_msgs.msg import String, UInt64

from msr_common import topics
from msr_common.progress import Progress, ProgressWriter
from msr_dynamics_node.node import FDI_LAG_STEPS
from msr_interfaces.msg import FdiStatus
from msr_orchestrator.recorder import _import_type
from msr_ros import qos
from msr_ros.runtime import MsrNode, main_for

Message = tuple[str, int, bytes]


def bag_steps(bag: Path, drop: set[str]) -> list[list[Message]]:
    """The bag's messages ``(topic, log_time_ns, cdr)`` grouped by log time, in file order within a step."""
    mcaps = sorted(Path(bag).glob("*.mcap")) if Path(bag).is_dir() else [Path(bag)]
    if not mcaps:
        raise SystemExit(f"msr_player: no .mcap file in {bag}")
    out: list[Message] = []
    with open(mcaps[0], "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            if channel.topic not in drop:
                out.append((channel.topic, message.log_time, message.data))
    return [list(g) for _, g in groupby(out, key=lambda m: m[1])]


class PlayerNode(MsrNode):
    def __init__(self) -> None:
        super().__init__(topics.PLAYER)
        bag = Path(str(self._param("run.bag_in", "")))
        drop = set(self._param("run.drop_topics", []))
        self.steps = bag_steps(bag, drop)
        present = {m[0] for step in self.steps for m in step}
        self.pubs = {}
        for t in topics.TOPICS:
            if t.name in present:
                self.pubs[t.name] = self.publisher(_import_type(t.type), t.name, stands_for=t.publisher)
        self.speed = float(self._param("run.speed", 0.0))
        progress = str(self._param("run.progress_file", ""))
        self._progress = ProgressWriter(progress) if progress else None
        self.with_fdi = topics.FDI in self.graph_nodes
        self.fdi_count = 0
        if self.with_fdi:
            self.create_subscription(FdiStatus, topics.FDI_STATUS, self._on_fdi, qos.DATA, raw=True)
        self.with_recorder = topics.RECORDER in self.graph_nodes
        self.recorded_clocks = 0
        self.clocks_sent = 0
        self.create_subscription(UInt64, topics.RECORDER_PROGRESS, self._on_recorded, qos.DATA)
        self.ready_nodes: set[str] = set()
        self.create_subscription(String, topics.READY, lambda m: self.ready_nodes.add(m.data), qos.READY)
        if not self.steps:
            raise SystemExit(f"msr_player: {bag} holds no message to play")
        self.k = -1
        self.wall0 = 0.0
        self.t0_ns = self.steps[0][0][1]
        self._nav_count = 0

    def _on_recorded(self, msg: UInt64) -> None:
        self.recorded_clocks = msg.data

    def _on_fdi(self, _msg: bytes) -> None:
        self.fdi_count += 1

    def _publish(self, k: int) -> None:
        for topic, _, data in self.steps[k]:
            self.pubs[topic].publish(data)
        if self._progress is not None and (k % 10 == 0 or k == len(self.steps) - 1):
            self._progress.write(Progress(k, len(self.steps) - 1, self.wall0, time.monotonic()))

    def _due(self, k: int) -> float:
        return self.wall0 + (self.steps[k][0][1] - self.t0_ns) * 1e-9 / self.speed

    def _iter_ready(self) -> Iterator[int]:
        last = len(self.steps) - 1
        while self.k < last:
            nxt = self.k + 1
            if self.with_fdi and self.fdi_count < self._nav_count - FDI_LAG_STEPS:
                return
            if self.with_recorder and self.recorded_clocks < self.clocks_sent - topics.RECORDER_LAG_STEPS:
                return
            if self.speed > 0 and time.monotonic() < self._due(nxt):
                return
            yield nxt

    def poll(self) -> None:
        super().poll()
        if self.k < 0:
            others = {n for n in self.graph_nodes if n != topics.PLAYER}
            if not (others <= self.ready_nodes and self.matched()):
                return
            self.get_logger().info(f"replaying {len(self.steps)} steps")
            self.wall0 = time.monotonic()
        for k in self._iter_ready():
            self.k = k
            self._nav_count += sum(1 for m in self.steps[k] if m[0] == topics.NAV_SOLUTION)
            self.clocks_sent += sum(1 for m in self.steps[k] if m[0] == topics.CLOCK)
            self._publish(k)
        if self.k == len(self.steps) - 1 and (not self.with_fdi or self.fdi_count >= self._nav_count):
            self.finished = True

    def spin_timeout(self) -> float:
        if self.speed > 0 and 0 <= self.k < len(self.steps) - 1:
            return max(0.0, min(0.05, self._due(self.k + 1) - time.monotonic()))
        return 0.05

    def close(self) -> None:
        super().close()
        if self._progress is not None:
            self._progress.close()


def main() -> None:
    main_for(PlayerNode)


if __name__ == "__main__":
    main()
