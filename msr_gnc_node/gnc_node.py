"""``msr_gnc``: guidance, 6-DOF control, thruster management and the pulse modulator.

One NAV solution in, one thruster command (open rates, on-times, delay, rise times) and the
commanded wrench out, both stamped with the NAV sample's publication time t_k.

In a closed-loop graph (the recovery ``msr_fdir`` runs) thruster management acts on the recovery's
decisions: the NAV sample published at t_k is stepped once the decision stamped t_{k-1} has arrived
(the first sample of the run needs none), after :meth:`msr_gnc_node.gnc.Gnc.apply_fdir` of it
(:class:`msr_gnc_node.decision_gate.DecisionGate` pairs them).
"""

from __future__ import annotations

from geometry_msgs.msg import WrenchStamped

from msr_common import cdr, topics, wire
from msr_common.samples import NavSample
from msr_gnc_node.decision_gate import DecisionGate
from msr_gnc_node.gnc import Gnc
from msr_interfaces.msg import FdirCommand, NavSolution, ThrusterCommand
from msr_ros import qos
from msr_ros.runtime import MsrNode, main_for


class GncNode(MsrNode):
    def __init__(self) -> None:
        super().__init__(topics.GNC)
        self.gnc = Gnc.from_scenario(self.scenario)
        self.pub_cmd = self.publisher(ThrusterCommand, topics.THRUSTER_COMMAND)
        self.pub_wrench = self.publisher(WrenchStamped, topics.WRENCH_COMMAND)
        self.create_subscription(NavSolution, topics.NAV_SOLUTION, self._on_nav, qos.DATA, raw=True)
        self.closed_loop = topics.closed_loop(self.graph_nodes)
        self.gate = DecisionGate(self.gnc.ts)
        if self.closed_loop:
            self.create_subscription(FdirCommand, topics.FDIR_COMMAND, self._on_decision, qos.DATA)

    def _on_nav(self, data: bytes) -> None:
        nav = cdr.decode_nav(data)
        if not self.closed_loop:
            self._step(nav)
            return
        self.gate.add_nav(nav)
        self._process()

    def _on_decision(self, msg: FdirCommand) -> None:
        self.gate.add_decision(wire.fdir_decision(msg))
        self._process()

    def _process(self) -> None:
        for nav, decision in self.gate.ready():
            if decision is not None:
                self.gnc.apply_fdir(decision)
            self._step(nav)

    def _step(self, nav: NavSample) -> None:
        cmd = self.gnc.step(nav)
        self.pub_cmd.publish(cdr.encode_command(cmd))
        self.pub_wrench.publish(cdr.encode_wrench(cmd))


def main() -> None:
    main_for(GncNode)


if __name__ == "__main__":
    main()
