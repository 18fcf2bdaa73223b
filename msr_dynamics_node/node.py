"""``msr_dynamics``: the world. Owns ``/clock`` and advances sim time in lockstep.

Step k: publish ``/clock`` = t_k, the truth of t_k and the fault truth; then wait until the
thruster command stamped t_k has arrived; integrate to t_{k+1}. The FDI is not in the loop (it
never acts on the flight), so it may trail by up to ``FDI_LAG_STEPS`` steps, which takes it off
the critical path; the run ends only when its status of the last step has arrived. The recorder
may trail by ``RECORDER_LAG_STEPS``, fewer than the topics' history depth, so nothing is lost. At
``run.speed`` > 0 the step is also held until the wall clock reaches t_{k+1} / speed.
Results therefore depend only on the scenario and the seed, never on load.
"""

from __future__ import annotations

import time

from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, String, UInt64

from msr_common import topics
from msr_common.progress import Progress, ProgressWriter
from msr_dynamics_node.world import World
from msr_interfaces.msg import FaultTruth, FdiStatus, ThrusterCommand
from msr_ros import qos
from msr_ros.convert import FAULT_TYPE_CODES, command_from_msg, from_stamp, stamp, truth_to_msgs
from msr_ros.runtime import MsrNode, main_for

FDI_LAG_STEPS = 10
"""How far the FDI may trail the dynamics, in steps: bounded so that it cannot fall behind."""


class DynamicsNode(MsrNode):
    def __init__(self) -> None:
        super().__init__(topics.DYNAMICS)
        s = self.scenario
        self.world = World(s)
        self.period_ns = round(s.time.control_period_s * 1e9)
        self.n_steps = s.n_steps
        self.speed = float(self._param("run.speed", 0.0))
        progress = str(self._param("run.progress_file", ""))
        self._progress = ProgressWriter(progress) if progress else None
        self.pub_clock = self.publisher(Clock, topics.CLOCK)
        self.pub_rel = self.publisher(Odometry, topics.TRUTH_RELATIVE)
        self.pub_tgt = self.publisher(Odometry, topics.TRUTH_TARGET)
        self.pub_fault = self.publisher(FaultTruth, topics.FAULT_TRUTH)
        self.pub_delivered = self.publisher(Float64MultiArray, topics.DELIVERED)
        self.commands: dict[int, ThrusterCommand] = {}
        self.create_subscription(ThrusterCommand, topics.THRUSTER_COMMAND, self._on_command, qos.DATA)
        self.with_fdi = topics.FDI in self.graph_nodes
        self.fdi_count = 0
        if self.with_fdi:
            # only counted: raw, so the status is never decoded here
            self.create_subscription(FdiStatus, topics.FDI_STATUS, self._on_fdi, qos.DATA, raw=True)
        self.with_recorder = topics.RECORDER in self.graph_nodes
        self.recorded_clocks = 0
        self.create_subscription(UInt64, topics.RECORDER_PROGRESS, self._on_recorded, qos.DATA)
        self.ready_nodes: set[str] = set()
        self.create_subscription(String, topics.READY, self._on_ready, qos.READY)
        self.waiting_for = {n for n in self.graph_nodes if n != topics.DYNAMICS}
        self.k = -1  # last published step; -1 before time starts
        self.wall0 = 0.0

    def _on_command(self, msg: ThrusterCommand) -> None:
        self.commands[from_stamp(msg.header.stamp)] = msg

    def _on_fdi(self, _msg: bytes) -> None:
        self.fdi_count += 1

    def _on_recorded(self, msg: UInt64) -> None:
        self.recorded_clocks = msg.data

    def _on_ready(self, msg: String) -> None:
        self.ready_nodes.add(msg.data)

    def _publish_step(self) -> None:
        t_ns = self.k * self.period_ns
        self.pub_clock.publish(Clock(clock=stamp(t_ns)))
        rel, tgt = truth_to_msgs(self.world.truth(), t_ns)
        self.pub_rel.publish(rel)
        self.pub_tgt.publish(tgt)
        f = self.world.fault_truth()
        fault = FaultTruth()
        fault.header.stamp = rel.header.stamp
        if f is not None:
            fault.thruster = f.thruster
            fault.fault_type = FAULT_TYPE_CODES[f.type]
            fault.value = float(f.value or 0.0)
            fault.onset_s = float(f.onset_s)
            fault.end_s = float(f.end_s)
            fault.active = bool(f.active)
        self.pub_fault.publish(fault)
        if self.k > 0:
            self.pub_delivered.publish(Float64MultiArray(data=[float(x) for x in self.world.delivered_fractions]))
        if self._progress is not None and (self.k % 10 == 0 or self.k == self.n_steps):
            self._progress.write(Progress(self.k, self.n_steps, self.wall0, time.monotonic()))

    def _step_inputs_here(self) -> bool:
        t_ns = self.k * self.period_ns
        lag = 0 if self.k == self.n_steps else FDI_LAG_STEPS
        return (
            t_ns in self.commands
            and (not self.with_fdi or self.fdi_count >= self.k + 1 - lag)
            and (not self.with_recorder or self.recorded_clocks >= self.k - topics.RECORDER_LAG_STEPS)
        )

    def waiting_on(self) -> str:
        """The topic the lockstep waits for now (for the orchestrator's stall report)."""
        if self.k * self.period_ns not in self.commands:
            return topics.THRUSTER_COMMAND
        return topics.FDI_STATUS

    def poll(self) -> None:
        super().poll()
        if self.k < 0:
            if self.waiting_for <= self.ready_nodes and self.matched():
                self.get_logger().info(f"graph ready ({sorted(self.ready_nodes)}); sim time starts")
                self.k = 0
                self.wall0 = time.monotonic()
                self._publish_step()
            return
        while self._step_inputs_here():
            if self.k == self.n_steps:
                self.finished = True
                return
            if self.speed > 0 and time.monotonic() < self.wall0 + (self.k + 1) * self.period_ns * 1e-9 / self.speed:
                return
            self.world.apply(command_from_msg(self.commands.pop(self.k * self.period_ns)))
            self.world.advance()
            self.k += 1
            self._publish_step()

    def spin_timeout(self) -> float:
        if self.speed > 0 and self.k >= 0:
            due = self.wall0 + (self.k + 1) * self.period_ns * 1e-9 / self.speed - time.monotonic()
            return max(0.0, min(0.05, due))
        return 0.05

    def close(self) -> None:
        super().close()
        if self._progress is not None:
            self._progress.close()
        self.get_logger().info(f"stopped at step {self.k} of {self.n_steps}")


def main() -> None:
    main_for(DynamicsNode)


if __name__ == "__main__":
    main()
