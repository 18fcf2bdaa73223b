"""``msr_dynamics``: the world. Owns ``/clock`` and advances sim time in lockstep.

Step k: publish ``/clock`` = t_k, the truth of t_k and the fault truth; then wait until the
thruster command stamped t_k has arrived; publish the valves and branch of ``[t_k, t_{k+1})``;
integrate to t_{k+1}. In the open loop the FDI never acts on the flight, so it may trail by up to
``FDI_LAG_STEPS`` steps, which takes it off the critical path. In a closed loop (a recovery node
runs) step k >= 1 also waits for the recovery's decision stamped t_{k-1} and acts on it before taking
the command (:meth:`World.apply_fdir`): that decision answers the FDI status of t_{k-1}, so the wait
holds the FDI within a step. Either way the run ends only when its status of the last step has
arrived. The recorder may trail by ``RECORDER_LAG_STEPS``, fewer than the topics' history depth, so
nothing is lost. At ``run.speed`` > 0 the step is also held until the wall clock reaches
t_{k+1} / speed. Results therefore depend only on the scenario and the seed, never on load.
"""

from __future__ import annotations

from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from msr_common import cdr, topics, wire
from msr_common.samples import FdirDecision
from msr_dynamics_node.world import World
from msr_interfaces.msg import FaultTruth, FdirCommand, ThrusterCommand, ValveState
from msr_ros import qos
from msr_ros.runtime import main_for
from msr_ros.time_owner import TimeOwnerNode


class DynamicsNode(TimeOwnerNode):
    def __init__(self) -> None:
        super().__init__(topics.DYNAMICS)
        s = self.scenario
        self.world = World.from_scenario(s)
        self.period_ns = wire.to_ns(s.time.control_period_s)
        self.n_steps = s.n_steps
        self.pub_clock = self.publisher(Clock, topics.CLOCK)
        self.pub_rel = self.publisher(Odometry, topics.TRUTH_RELATIVE)
        self.pub_tgt = self.publisher(Odometry, topics.TRUTH_TARGET)
        self.pub_fault = self.publisher(FaultTruth, topics.FAULT_TRUTH)
        self.pub_delivered = self.publisher(Float64MultiArray, topics.DELIVERED)
        self.pub_valves = self.publisher(ValveState, topics.VALVE_STATE)
        self.commands: dict[int, bytes] = {}  # CDR of each ThrusterCommand by its stamp, ns
        self.create_subscription(ThrusterCommand, topics.THRUSTER_COMMAND, self._on_command, qos.DATA, raw=True)
        self.closed_loop = topics.closed_loop(self.graph_nodes)
        self.decisions: dict[int, FdirDecision] = {}  # the recovery's decisions by their stamp, ns
        if self.closed_loop:
            self.create_subscription(FdirCommand, topics.FDIR_COMMAND, self._on_decision, qos.DATA)
        self.k = -1  # last published step; -1 before time starts

    def _on_command(self, data: bytes) -> None:
        self.commands[cdr.stamp_ns(data)] = data

    def _on_decision(self, msg: FdirCommand) -> None:
        self.decisions[wire.stamp_ns(msg.header.stamp)] = wire.fdir_decision(msg)

    def _publish_step(self) -> None:
        t_ns = self.k * self.period_ns
        self.pub_clock.publish(cdr.encode_clock(t_ns))
        rel, tgt = cdr.encode_truth(self.world.truth(), t_ns)
        self.pub_rel.publish(rel)
        self.pub_tgt.publish(tgt)
        self.pub_fault.publish(cdr.encode_fault_truth(self.world.fault_truth(), t_ns))
        if self.k > 0:
            self.pub_delivered.publish(cdr.encode_delivered(self.world.delivered_fractions))
        self.report(self.k, self.n_steps)

    def _step_inputs_here(self) -> bool:
        # steps 0..k published: k + 1 clocks and k + 1 NAV samples to answer
        decided = not self.closed_loop or self.k == 0 or (self.k - 1) * self.period_ns in self.decisions
        return (
            decided
            and self.k * self.period_ns in self.commands
            and self.followers_caught_up(self.k + 1, self.k + 1, final=self.k == self.n_steps)
        )

    def poll(self) -> None:
        super().poll()
        if self.k < 0:
            if self.graph_ready():
                self.start_time()
                self.k = 0
                self._publish_step()
            return
        while self._step_inputs_here():
            last = self.k == self.n_steps
            if not last and self.due_in(wire.to_s((self.k + 1) * self.period_ns)) > 0:
                return
            t_ns = self.k * self.period_ns
            if self.closed_loop and self.k > 0:
                self.world.apply_fdir(self.decisions.pop(t_ns - self.period_ns))
            # every step's, the last one's too: a replay plays a bag up to the last step all its topics reach
            self.pub_valves.publish(wire.fill_valve_state(ValveState(), self.world.valve_open, self.world.branch, t_ns))
            if last:
                self.finished = True
                return
            self.world.apply(cdr.decode_command(self.commands.pop(t_ns)))
            self.world.advance()
            self.k += 1
            self._publish_step()

    def spin_timeout(self) -> float:
        if self.speed > 0 and self.k >= 0:
            return max(0.0, min(0.05, self.due_in(wire.to_s((self.k + 1) * self.period_ns))))
        return 0.05

    def close(self) -> None:
        super().close()
        self.get_logger().info(f"stopped at step {self.k} of {self.n_steps}")


def main() -> None:
    main_for(DynamicsNode)


if __name__ == "__main__":
    main()
