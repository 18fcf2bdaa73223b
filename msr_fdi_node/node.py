"""``msr_fdi``: the robust thruster FDI of Fonod et al. on the graph, one status per NAV sample.

Subscribes to the NAV solution and the commanded open rates; for the NAV sample published at
t_k it runs :class:`msr_fdi_node.fdi.Fdi` with the command stamped at the sample's measurement
instant (the open rates that were acting when the LIDAR measured), and publishes the status
stamped t_k. A NAV sample whose command has not arrived yet waits for it; one whose command
never comes (a later command arrived first) is answered NO_COMMAND. The design (parameters
``fdi.*``) is computed at start-up and its report logged.
"""

from __future__ import annotations

import time
from collections import OrderedDict, deque

import numpy as np

from msr_common import topics
from msr_common.samples import FdiSample, NavSample
from msr_fdi_node.fdi import Fdi
from msr_interfaces.msg import FdiStatus, NavSolution, ThrusterCommand
from msr_ros import qos
from msr_ros.convert import command_from_msg, from_stamp, nav_from_msg, stamp, to_ns
from msr_ros.runtime import MsrNode, main_for
from msr_ros.timing import TimingLog

COMMAND_HISTORY = 64
"""Commands kept by stamp: NAV latency plus any reordering, in control periods."""


def status_to_msg(status: FdiSample, t_ns: int) -> FdiStatus:
    m = FdiStatus()
    m.header.stamp = stamp(t_ns)
    m.header.frame_id = "target_lvlh"
    m.residual = np.asarray(status.residual, dtype=np.float64)
    m.residual_norm = float(status.residual_norm)
    m.threshold = float(status.threshold)
    m.armed = bool(status.armed)
    m.detected = bool(status.detected)
    m.sigma = np.asarray(status.sigma, dtype=np.uint8)
    m.isolated_thruster = int(status.isolated_thruster)
    m.confirmed = bool(status.confirmed)
    m.correlations = np.asarray(status.correlations, dtype=np.float64)
    m.validity = int(status.validity)
    return m


class FdiNode(MsrNode):
    def __init__(self) -> None:
        super().__init__(topics.FDI)
        self.fdi = Fdi(self.scenario)
        for line in self.fdi.design.report.text().splitlines():
            self.get_logger().info(line)
        self.get_logger().info(f"threshold J_T = {self.fdi.threshold:.6g} m")
        self.pub = self.publisher(FdiStatus, topics.FDI_STATUS)
        self.commands: OrderedDict[int, ThrusterCommand] = OrderedDict()
        self.pending: deque[NavSample] = deque()
        self.timing = TimingLog(str(self._param("run.timing_file", "")))
        self.create_subscription(NavSolution, topics.NAV_SOLUTION, self._on_nav, qos.DATA)
        self.create_subscription(ThrusterCommand, topics.THRUSTER_COMMAND, self._on_command, qos.DATA)

    def _on_command(self, msg: ThrusterCommand) -> None:
        self.commands[from_stamp(msg.header.stamp)] = msg
        while len(self.commands) > COMMAND_HISTORY:
            self.commands.popitem(last=False)
        self._process()

    def _on_nav(self, msg: NavSolution) -> None:
        self.pending.append(nav_from_msg(msg))
        self._process()

    def _process(self) -> None:
        while self.pending:
            nav = self.pending[0]
            t_m = to_ns(nav.measurement_t_s)
            cmd = self.commands.get(t_m)
            if cmd is None and (not self.commands or next(reversed(self.commands)) <= t_m):
                return  # its command is still on its way
            self.pending.popleft()
            started = time.time_ns()
            status = self.fdi.step(nav, None if cmd is None else command_from_msg(cmd))
            core = time.time_ns() - started
            self.pub.publish(status_to_msg(status, to_ns(nav.t_s)))
            if self.timing.enabled:
                self.timing.record(to_ns(nav.t_s), started, core)

    def close(self) -> None:
        super().close()
        self.timing.close()


def main() -> None:
    main_for(FdiNode)


if __name__ == "__main__":
    main()
