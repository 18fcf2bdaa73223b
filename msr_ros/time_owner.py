"""What the node owning sim time shares, be it the dynamics or the bag player.

It starts time once every other node of the run has announced itself ready and its own
publishers are matched; it paces steps to the wall clock at ``run.speed`` > 0; it lets the
followers that never act on the flight trail by a bounded number of steps (the FDI by
``FDI_LAG_STEPS``, the recorder by ``RECORDER_LAG_STEPS``, both below the history depth, so
nothing is dropped); and it keeps the progress file the orchestrator watches.
"""

from __future__ import annotations

import time

from std_msgs.msg import String, UInt64

from msr_common import topics
from msr_common.progress import Progress, ProgressWriter
from msr_interfaces.msg import FdiStatus
from msr_ros import qos
from msr_ros.runtime import MsrNode

FDI_LAG_STEPS = 10
"""How far the FDI may trail, in NAV samples: bounded so that it cannot fall behind."""


class TimeOwnerNode(MsrNode):
    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.speed = float(self._param("run.speed", 0.0))
        progress = str(self._param("run.progress_file", ""))
        self._progress = ProgressWriter(progress) if progress else None
        self.with_fdi = topics.FDI in self.graph_nodes
        self.fdi_count = 0
        if self.with_fdi:
            # only counted: raw, so a status is never decoded here
            self.create_subscription(FdiStatus, topics.FDI_STATUS, self._on_fdi, qos.DATA, raw=True)
        self.with_recorder = topics.RECORDER in self.graph_nodes
        self.recorded_clocks = 0
        self.create_subscription(UInt64, topics.RECORDER_PROGRESS, self._on_recorded, qos.DATA)
        self.ready_nodes: set[str] = set()
        self.create_subscription(String, topics.READY, self._on_ready, qos.READY)
        self.wall0 = 0.0

    def _on_fdi(self, _msg: bytes) -> None:
        self.fdi_count += 1

    def _on_recorded(self, msg: UInt64) -> None:
        self.recorded_clocks = msg.data

    def _on_ready(self, msg: String) -> None:
        self.ready_nodes.add(msg.data)

    def graph_ready(self) -> bool:
        """Every other node announced itself and this node's publishers are matched."""
        return {n for n in self.graph_nodes if n != self.get_name()} <= self.ready_nodes and self.matched()

    def start_time(self) -> None:
        self.wall0 = time.monotonic()
        self.get_logger().info(f"graph ready ({sorted(self.ready_nodes)}); sim time starts")

    def followers_caught_up(self, nav_published: int, clocks_published: int, final: bool = False) -> bool:
        """True when the FDI and the recorder are close enough behind to publish more (or all caught up)."""
        fdi_ok = not self.with_fdi or self.fdi_count >= nav_published - (0 if final else FDI_LAG_STEPS)
        recorder_ok = not self.with_recorder or self.recorded_clocks >= clocks_published - topics.RECORDER_LAG_STEPS
        return fdi_ok and recorder_ok

    def due_in(self, sim_offset_s: float) -> float:
        """Wall seconds until sim time ``sim_offset_s`` (from the start) is due; 0 when not paced."""
        if self.speed <= 0:
            return 0.0
        return self.wall0 + sim_offset_s / self.speed - time.monotonic()

    def report(self, step: int, n_steps: int) -> None:
        if self._progress is not None and (step % 10 == 0 or step == n_steps):
            self._progress.write(Progress(step, n_steps, self.wall0, time.monotonic()))

    def close(self) -> None:
        super().close()
        if self._progress is not None:
            self._progress.close()
