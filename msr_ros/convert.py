"""The rclpy messages of the cores' records: :mod:`msr_common.wire` filling new message instances.

Only what makes an rclpy message lives here; stamps and decoding are in :mod:`msr_common.wire`. The
graph's nodes publish :mod:`msr_common.cdr`'s bytes instead, which equal these messages serialized
(tests/common/test_common_cdr.py); test harnesses publish these.
"""

from __future__ import annotations

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry

from msr_common import wire
from msr_common.samples import CommandSample, FaultSample, FdiSample, NavSample, Truth
from msr_interfaces.msg import FaultTruth, FdiStatus, NavSolution, ThrusterCommand


def stamp(t_ns: int) -> TimeMsg:
    """A ``builtin_interfaces/Time`` of ``t_ns`` (ns)."""
    return wire.fill_stamp(TimeMsg(), t_ns)


def truth_to_msgs(truth: Truth, t_ns: int) -> tuple[Odometry, Odometry]:
    """(relative, target) odometry of one truth record (see :func:`msr_common.wire.fill_truth`)."""
    return wire.fill_truth(Odometry(), Odometry(), truth, t_ns)


def fault_truth_to_msg(fault: FaultSample | None, t_ns: int) -> FaultTruth:
    return wire.fill_fault_truth(FaultTruth(), fault, t_ns)


def nav_to_msg(nav: NavSample) -> NavSolution:
    return wire.fill_nav(NavSolution(), nav)


def command_to_msgs(cmd: CommandSample) -> tuple[ThrusterCommand, WrenchStamped]:
    return wire.fill_command(ThrusterCommand(), cmd), wire.fill_wrench(WrenchStamped(), cmd)


def status_to_msg(status: FdiSample, t_ns: int) -> FdiStatus:
    return wire.fill_fdi_status(FdiStatus(), status, t_ns)
