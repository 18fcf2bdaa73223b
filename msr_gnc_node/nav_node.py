"""``msr_nav``: LIDAR position and quaternion estimates from the truth, with noise and latency.

NAV runs as its own process inside the GNC package: on board it is a separate function of the
GNC software (its own rate and latency), but it has no model of its own beyond sensor errors,
so it shares the package, its tests and its parameter conventions with guidance and control.
"""

from __future__ import annotations

from nav_msgs.msg import Odometry

from msr_common import topics
from msr_gnc_node.nav_model import NavModel
from msr_interfaces.msg import NavSolution
from msr_ros import qos
from msr_ros.convert import from_stamp, nav_to_msg, truth_from_msgs
from msr_ros.runtime import MsrNode, main_for


class NavNode(MsrNode):
    def __init__(self) -> None:
        super().__init__(topics.NAV)
        self.model = NavModel(self.scenario, self.scenario.seed)
        self.pub = self.publisher(NavSolution, topics.NAV_SOLUTION)
        self.relative: dict[int, Odometry] = {}
        self.target: dict[int, Odometry] = {}
        self.create_subscription(Odometry, topics.TRUTH_RELATIVE, self._on_relative, qos.DATA)
        self.create_subscription(Odometry, topics.TRUTH_TARGET, self._on_target, qos.DATA)

    def _on_relative(self, msg: Odometry) -> None:
        t = from_stamp(msg.header.stamp)
        self.relative[t] = msg
        self._emit(t)

    def _on_target(self, msg: Odometry) -> None:
        t = from_stamp(msg.header.stamp)
        self.target[t] = msg
        self._emit(t)

    def _emit(self, t_ns: int) -> None:
        if t_ns in self.relative and t_ns in self.target:
            truth = truth_from_msgs(self.relative.pop(t_ns), self.target.pop(t_ns))
            self.pub.publish(nav_to_msg(self.model.sample(truth)))


def main() -> None:
    main_for(NavNode)


if __name__ == "__main__":
    main()
