"""``msr_gnc``: guidance, 6-DOF control, thruster management and the pulse modulator.

One NAV solution in, one thruster command (open rates, on-times, delay, rise times) and the
commanded wrench out, both stamped with the NAV sample's publication time t_k.
"""

from __future__ import annotations

from geometry_msgs.msg import WrenchStamped

from msr_common import cdr, topics
from msr_gnc_node.gnc import Gnc
from msr_interfaces.msg import NavSolution, ThrusterCommand
from msr_ros import qos
from msr_ros.runtime import MsrNode, main_for


class GncNode(MsrNode):
    def __init__(self) -> None:
        super().__init__(topics.GNC)
        self.gnc = Gnc.from_scenario(self.scenario)
        self.pub_cmd = self.publisher(ThrusterCommand, topics.THRUSTER_COMMAND)
        self.pub_wrench = self.publisher(WrenchStamped, topics.WRENCH_COMMAND)
        self.create_subscription(NavSolution, topics.NAV_SOLUTION, self._on_nav, qos.DATA, raw=True)

    def _on_nav(self, data: bytes) -> None:
        cmd = self.gnc.step(cdr.decode_nav(data))
        self.pub_cmd.publish(cdr.encode_command(cmd))
        self.pub_wrench.publish(cdr.encode_wrench(cmd))


def main() -> None:
    main_for(GncNode)


if __name__ == "__main__":
    main()
