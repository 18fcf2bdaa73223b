"""What the node owning sim time shares, be it the dynamics or the bag player.

It starts time once every other node of the run has announced itself ready and its own
publishers are matched; it paces steps to the wall clock at ``run.speed`` > 0; it lets the
followers that never act on the flight trail by a bounded number of steps (the FDI by
``FDI_LAG_STEPS``, the recorder by ``RECORDER_LAG_STEPS``, both below the history depth, so
nothing is dropped); and it keeps the progress file the orchestrator watches.

It also makes sure the domain is the run's own: before time starts, and then every
``STRANGER_CHECK_S`` of wall time, any node on the domain that is not one of the run's (nor a live
view), a second node under one of the run's names, or a second publisher on a graph topic, stops
it with exit code :data:`~msr_common.lifecycle.EXIT_STRANGERS` and a message naming them: what such
a stranger publishes would otherwise stall or corrupt the lockstep, and the stall would be blamed
on a node of the run.
"""

from __future__ import annotations

import sys
import time
from collections import Counter

from std_msgs.msg import String, UInt64

from msr_common import topics
from msr_common.lifecycle import EXIT_STRANGERS, STRANGERS_SEEN
from msr_common.progress import Progress, ProgressWriter
from msr_interfaces.msg import FdiStatus
from msr_ros import qos
from msr_ros.runtime import MsrNode

FDI_LAG_STEPS = 10
"""How far the FDI may trail, in NAV samples: bounded so that it cannot fall behind."""
STRANGER_CHECK_S = 1.0
"""Wall seconds between two looks at the domain's nodes and publishers once time runs."""
DISCOVERY_S = 2.0
"""Wall seconds the node owning time is up before time may start: the DDS discovery of a participant already on
the domain (a stranger) can take about a second more than the run's own nodes' handshake, and the look at the
domain before time starts must see it (a short run has no later look)."""


class TimeOwnerNode(MsrNode):
    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.speed = float(self._param("run.speed"))
        progress = self._param("run.progress_file")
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
        self._next_check = 0.0
        self._up_since = time.monotonic()

    def _on_fdi(self, _msg: bytes) -> None:
        self.fdi_count += 1

    def _on_recorded(self, msg: UInt64) -> None:
        self.recorded_clocks = msg.data

    def _on_ready(self, msg: String) -> None:
        self.ready_nodes.add(msg.data)

    def graph_ready(self) -> bool:
        """Every other node announced itself, this node's publishers are matched and it has been up for
        :data:`DISCOVERY_S`."""
        others = {n for n in self.graph_nodes if n != self.get_name()}
        return others <= self.ready_nodes and self.matched() and time.monotonic() - self._up_since >= DISCOVERY_S

    def strangers(self) -> list[str]:
        """What speaks on this domain without being of this run, as the ROS graph shows it."""
        names = Counter(name for name, _ in self.get_node_names_and_namespaces())
        ours, views = set(self.graph_nodes), set(topics.VIEWS)
        out = [f"node /{n}" for n in sorted(names) if n not in ours | views]
        out += [f"{names[n]} nodes named /{n}" for n in sorted(names) if n in ours and names[n] > 1]
        for topic in topics.TOPICS:
            publishers = self.count_publishers(topic.name)
            if publishers > 1:
                out.append(f"{publishers} publishers on {topic.name} (the run has one)")
        return out

    def check_strangers(self) -> None:
        """Stop the run (exit :data:`EXIT_STRANGERS`) when :meth:`strangers` finds any."""
        found = self.strangers()
        if found:
            print(
                f"{self.get_name()}: {STRANGERS_SEEN}" + "; ".join(found),
                file=sys.stderr,
                flush=True,
            )
            raise SystemExit(EXIT_STRANGERS)
        self._next_check = time.monotonic() + STRANGER_CHECK_S

    def start_time(self) -> None:
        self.check_strangers()
        self.wall0 = time.monotonic()
        self.get_logger().info(f"graph ready ({sorted(self.ready_nodes)}); sim time starts")

    def poll(self) -> None:
        super().poll()
        if self.wall0 and time.monotonic() >= self._next_check:
            self.check_strangers()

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
