"""``msr_nav``: LIDAR position and quaternion estimates from the truth, with noise and latency.

The sample that measures the truth of t_k is published, stamped t_k + latency, as soon as that
truth arrives (the first ``latency`` samples are invalid placeholders). Nothing downstream reads
the wall clock, so this is exactly the sample a NAV holding it back would publish at t_k + latency
(the in-process path does hold it back, and gives the same bytes); in return guidance and control
compute the next command while the dynamics integrates, which halves the graph's step time.

NAV runs as its own process inside the GNC package: on board it is a separate function of the
GNC software (its own rate and latency), but it has no model of its own beyond sensor errors,
so it shares the package, its tests and its parameter conventions with guidance and control.
"""

from __future__ import annotations

import time

from nav_msgs.msg import Odometry

from msr_common import cdr, topics, wire
from msr_gnc_node.nav_model import NavModel
from msr_interfaces.msg import NavSolution
from msr_ros import qos
from msr_ros.runtime import MsrNode, main_for
from msr_ros.timing import TimingLog


class NavNode(MsrNode):
    def __init__(self) -> None:
        super().__init__(topics.NAV)
        self.model = NavModel.from_scenario(self.scenario)
        self.period_ns = wire.to_ns(self.scenario.time.control_period_s)
        self.end_ns = self.scenario.n_steps * self.period_ns
        self.timing = TimingLog(self._param("run.timing_file"))
        self.pub = self.publisher(NavSolution, topics.NAV_SOLUTION)
        # CDR of each truth Odometry by its stamp, ns, until its pair has arrived
        self.relative: dict[int, bytes] = {}
        self.target: dict[int, bytes] = {}
        self.create_subscription(Odometry, topics.TRUTH_RELATIVE, self._on_relative, qos.DATA, raw=True)
        self.create_subscription(Odometry, topics.TRUTH_TARGET, self._on_target, qos.DATA, raw=True)

    def _on_relative(self, data: bytes) -> None:
        t = cdr.stamp_ns(data)
        self.relative[t] = data
        self._emit(t)

    def _on_target(self, data: bytes) -> None:
        t = cdr.stamp_ns(data)
        self.target[t] = data
        self._emit(t)

    def _emit(self, t_ns: int) -> None:
        if t_ns in self.relative and t_ns in self.target:
            truth = cdr.decode_truth(self.relative.pop(t_ns), self.target.pop(t_ns))
            if t_ns == 0:
                for k in range(self.model.latency_steps):
                    self.pub.publish(cdr.encode_nav(self.model.placeholder(wire.to_s(k * self.period_ns))))
            nav = self.model.ahead(truth)
            if wire.to_ns(nav.t_s) <= self.end_ns:
                started = time.time_ns()
                self.pub.publish(cdr.encode_nav(nav))
                if self.timing.enabled:
                    self.timing.record(wire.to_ns(nav.t_s), started)

    def close(self) -> None:
        super().close()
        self.timing.close()


def main() -> None:
    main_for(NavNode)


if __name__ == "__main__":
    main()
