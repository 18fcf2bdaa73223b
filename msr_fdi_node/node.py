"""``msr_fdi``: the thruster FDI on the graph, one status per NAV sample.

Subscribes to the NAV solution and the commanded open rates; for the NAV sample published at
t_k it steps the scheme ``fdi.scheme`` names (:mod:`msr_fdi_node.schemes`; by default the paper's,
:class:`msr_fdi_node.fdi.Fdi`) with the command stamped at the sample's measurement instant (the
open rates that were acting when the LIDAR measured), and publishes the status stamped t_k. A NAV
sample whose command has not arrived yet waits for it; one whose command never comes (a later
command arrived first) is answered NO_COMMAND. The scheme (parameters ``fdi.*``) is built at
start-up; its name is logged, and its description (the paper's design report) when it has one.

A scheme that offers ``step_fields`` (``paper+glr``, :class:`msr_fdi_node.combined.PaperAndGlr`) writes each
status's fields in place, in the message's order, and the node encodes those
(:func:`msr_common.cdr.encode_fdi_status_fields`): no record is built per sample. Any other is stepped and its
record encoded.
"""

from __future__ import annotations

import time

from msr_common import cdr, topics, wire
from msr_fdi_node.gate import CommandMatcher
from msr_fdi_node.scheme import FdiScheme
from msr_fdi_node.schemes import scheme_from_scenario
from msr_interfaces.msg import FdiStatus, NavSolution, ThrusterCommand
from msr_ros import qos
from msr_ros.runtime import MsrNode, main_for
from msr_ros.timing import TimingLog


class FdiNode(MsrNode):
    def __init__(self) -> None:
        super().__init__(topics.FDI)
        self.fdi: FdiScheme = scheme_from_scenario(self.scenario)
        self.get_logger().info(f"fdi.scheme = {self.scenario.fdi.scheme} ({type(self.fdi).__qualname__})")
        describe = getattr(self.fdi, "describe", None)  # optional (msr_fdi_node.scheme)
        for line in describe() if describe is not None else ():
            self.get_logger().info(line)
        self.pub = self.publisher(FdiStatus, topics.FDI_STATUS)
        self.step_fields = getattr(self.fdi, "step_fields", None)  # optional (msr_fdi_node.scheme)
        self.matcher = CommandMatcher()
        self.timing = TimingLog(self._param("run.timing_file"))
        self.create_subscription(NavSolution, topics.NAV_SOLUTION, self._on_nav, qos.DATA, raw=True)
        self.create_subscription(ThrusterCommand, topics.THRUSTER_COMMAND, self._on_command, qos.DATA, raw=True)

    def _on_command(self, data: bytes) -> None:
        self.matcher.add_command(cdr.decode_command(data))
        self._process()

    def _on_nav(self, data: bytes) -> None:
        self.matcher.add_nav(cdr.decode_nav(data))
        self._process()

    def _process(self) -> None:
        for nav, cmd in self.matcher.ready():
            started = time.time_ns()
            if self.step_fields is not None:
                floats, ints = self.step_fields(nav, cmd)
                core = time.time_ns() - started
                data = cdr.encode_fdi_status_fields(floats, ints, wire.to_ns(nav.t_s))
            else:
                status = self.fdi.step(nav, cmd)
                core = time.time_ns() - started
                data = cdr.encode_fdi_status(status, wire.to_ns(nav.t_s))
            self.pub.publish(data)
            if self.timing.enabled:
                self.timing.record(wire.to_ns(nav.t_s), started, core)

    def close(self) -> None:
        super().close()
        self.timing.close()


def main() -> None:
    main_for(FdiNode)


if __name__ == "__main__":
    main()
