"""The middleware's limit: the graph's topology and message sizes with no computation.

``msr-bench graph`` runs this beside the real graph. Each role stands for one node of the
graph and publishes ``std_msgs/UInt8MultiArray`` payloads of the real messages' sizes on the
same topics, in the same lockstep: the driver (dynamics) publishes the five step-k
messages and waits for the command and the FDI status; the sink (recorder) receives
everything and discards it. Same runtime, QoS, executor and readiness handshake as the graph,
and, as the graph's nodes do (:mod:`msr_common.cdr`), it publishes serialized bytes and
subscribes raw, so neither side pays rclpy's message conversion.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from rclpy.serialization import serialize_message
from std_msgs.msg import String, UInt8MultiArray

from msr_common import topics
from msr_common.progress import Progress, ProgressWriter
from msr_ros import qos
from msr_ros.runtime import MsrNode, main_for

# Serialized sizes of the graph's messages, bytes (the real types' CDR; tests/common/test_common_cdr.py).
SIZES = {
    topics.CLOCK: 12,
    topics.TRUTH_RELATIVE: 724,
    topics.TRUTH_TARGET: 732,
    topics.FAULT_TRUTH: 45,
    topics.DELIVERED: 84,
    topics.NAV_SOLUTION: 125,
    topics.THRUSTER_COMMAND: 228,
    topics.WRENCH_COMMAND: 76,
    topics.FDI_STATUS: 316,
}
DRIVER_OUT = (topics.CLOCK, topics.TRUTH_RELATIVE, topics.TRUTH_TARGET, topics.FAULT_TRUTH, topics.DELIVERED)
RELAYS = {
    # node: (inputs it needs for a step, outputs it then publishes)
    topics.NAV: ((topics.TRUTH_RELATIVE, topics.TRUTH_TARGET), (topics.NAV_SOLUTION,)),
    topics.GNC: ((topics.NAV_SOLUTION,), (topics.THRUSTER_COMMAND, topics.WRENCH_COMMAND)),
    topics.FDI: ((topics.NAV_SOLUTION, topics.THRUSTER_COMMAND), (topics.FDI_STATUS,)),
}


def _payload(topic: str) -> bytes:
    """The serialized ``UInt8MultiArray`` of ``topic``'s size: its own layout takes 16 bytes of it."""
    return serialize_message(UInt8MultiArray(data=bytes(max(0, SIZES[topic] - 16))))


class BareNode(MsrNode):
    def __init__(self) -> None:
        super().__init__("msr_bare")  # the orchestrator remaps the name to the node it stands for
        self.role = self.get_name()
        self.counts: dict[str, int] = {}
        self.pubs = {}
        self.payloads: dict[str, bytes] = {}
        self.k = -1
        if self.role == topics.DYNAMICS:
            outs, ins = DRIVER_OUT, (topics.THRUSTER_COMMAND, topics.FDI_STATUS)
        elif self.role in RELAYS:
            ins, outs = RELAYS[self.role]
        elif self.role == topics.RECORDER:
            ins, outs = tuple(t.name for t in topics.active_topics(self.graph_nodes)), ()
        else:
            raise SystemExit(f"msr_bare: {self.role!r} is not a node of the graph")
        self.ins, self.outs = ins, outs
        for t in outs:
            self.pubs[t] = self.publisher(UInt8MultiArray, t)
            self.payloads[t] = _payload(t)
        for t in ins:
            self.counts[t] = 0
            self.create_subscription(UInt8MultiArray, t, self._counter(t), qos.DATA, raw=True)
        if self.role in RELAYS:
            # the real nodes hear /clock through their sim-time clock
            self.create_subscription(UInt8MultiArray, topics.CLOCK, lambda _d: None, qos.DATA, raw=True)
        self.n_steps = self.scenario.n_steps
        # NAV publishes its samples a latency ahead, as the real one does
        self.ahead = self.scenario.nav_latency_steps if self.role == topics.NAV else 0
        self.ready_nodes: set[str] = set()
        if self.role == topics.DYNAMICS:
            self.create_subscription(String, topics.READY, lambda m: self.ready_nodes.add(m.data), qos.READY)
        self.wall0 = 0.0
        progress = self._param("run.progress_file")
        self._progress = ProgressWriter(progress) if progress and self.role == topics.DYNAMICS else None

    def _counter(self, topic: str) -> Callable[[bytes], None]:
        def on_message(_data: bytes) -> None:
            self.counts[topic] += 1
            if self.role in RELAYS:
                done = min(min(self.counts[t] for t in self.ins) + self.ahead, self.n_steps + 1)
                while self.k + 1 < done:
                    self.k += 1
                    for t in self.outs:
                        self.pubs[t].publish(self.payloads[t])

        return on_message

    def _publish_step(self) -> None:
        for t in self.outs:
            self.pubs[t].publish(self.payloads[t])
        if self._progress is not None and (self.k % 10 == 0 or self.k == self.n_steps):
            self._progress.write(Progress(self.k, self.n_steps, self.wall0, time.monotonic()))

    def poll(self) -> None:
        if self.role != topics.DYNAMICS:
            if not self._ready_sent and self.matched():
                self._ready_pub.publish(String(data=self.role))
                self._ready_sent = True
            return
        if self.k < 0:
            others = {n for n in self.graph_nodes if n != topics.DYNAMICS}
            if others <= self.ready_nodes and self.matched():
                self.k = 0
                self.wall0 = time.monotonic()
                self._publish_step()
            return
        while min(self.counts.values()) >= self.k + 1:
            if self.k == self.n_steps:
                self.finished = True
                return
            self.k += 1
            self._publish_step()


def main() -> None:
    main_for(BareNode)


if __name__ == "__main__":
    main()
