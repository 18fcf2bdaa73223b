"""``msr_fdir``: the recovery on the graph, one decision per FDI status.

Subscribes to the FDI status and the NAV solution; once both of the sample published at t_k are in, it steps
the recovery (:class:`msr_fdi_node.recovery.Recovery`, ``recovery.*``) and publishes its decision on
``/msr/fdir/command`` stamped t_k. Thruster management and the dynamics wait for that decision before they
command and integrate the period starting at t_k + Ts, so the loop closes one control period after the
status, whatever the load. The node runs only when ``recovery.policy`` is not ``none``
(:func:`msr_common.topics.graph_nodes`); each action it decides is logged.
"""

from __future__ import annotations

from msr_common import cdr, topics, wire
from msr_common.samples import ACTION_NONE, NavSample
from msr_fdi_node.recovery import Recovery
from msr_interfaces.msg import FdirCommand, FdiStatus, NavSolution
from msr_ros import qos
from msr_ros.runtime import MsrNode, main_for


class FdirNode(MsrNode):
    def __init__(self) -> None:
        super().__init__(topics.FDIR)
        self.recovery = Recovery.from_scenario(self.scenario)
        self.get_logger().info(f"recovery.policy = {self.scenario.recovery.policy}")
        self.pub = self.publisher(FdirCommand, topics.FDIR_COMMAND)
        self.navs: dict[int, NavSample] = {}
        self.statuses: dict[int, FdiStatus] = {}
        self.create_subscription(NavSolution, topics.NAV_SOLUTION, self._on_nav, qos.DATA, raw=True)
        self.create_subscription(FdiStatus, topics.FDI_STATUS, self._on_status, qos.DATA)

    def _on_nav(self, data: bytes) -> None:
        nav = cdr.decode_nav(data)
        self.navs[wire.to_ns(nav.t_s)] = nav
        self._process()

    def _on_status(self, msg: FdiStatus) -> None:
        self.statuses[wire.stamp_ns(msg.header.stamp)] = msg
        self._process()

    def _process(self) -> None:
        for t_ns in sorted(self.statuses.keys() & self.navs.keys()):
            status, nav = self.statuses.pop(t_ns), self.navs.pop(t_ns)
            decision = self.recovery.step(
                nav.t_s, int(status.isolated_thruster), bool(status.confirmed), nav.valid, nav.lidar_position_m
            )
            self.pub.publish(wire.fill_fdir_command(FdirCommand(), decision))
            if decision.action != ACTION_NONE:
                self.get_logger().info(f"t={decision.t_s:.1f} s: {decision.reason}")


def main() -> None:
    main_for(FdirNode)


if __name__ == "__main__":
    main()
