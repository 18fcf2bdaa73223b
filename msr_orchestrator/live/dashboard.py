"""``msr-dashboard``: a live terminal view of a running node graph (``msr-run`` or ``msr-replay``).

Joins the graph's ROS domain (``--domain-id``, or the one domain a running ``msr-run`` /
``msr-replay`` holds) and shows range and closing speed, ‖r‖ against J_T as a sparkline, the
detection flag and which test declared, the isolated thruster, the scheme's sequential statistic
against its threshold (a log-scale sparkline), its estimated fault kind, magnitude and onset and its
per-thruster hypothesis scores (when the scheme has them), sim time, the real-time factor and the
fault truth; on a closed-loop graph (``/msr/fdir/command`` heard), the recovery's mode, the branch the
thruster channels drive, the closed valves and its last action with its reason. Its subscriptions
are best effort with a short history, so they can never hold back the graph's reliable publishers.
``--once`` prints one frame a second after the first FDI status (or the first one detected /
confirmed, ``--wait-for``) and exits; ``--save`` writes the last frame as SVG or PNG.

Exit codes: 0 success, 1 ``--once`` saw no such status within ``--duration``, 2 bad arguments,
130, 143 and 129 on SIGINT, SIGTERM and SIGHUP.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from nav_msgs.msg import Odometry
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.subscription import Subscription
from rich.console import Console, RenderableType
from rich.live import Live
from rosgraph_msgs.msg import Clock

from msr_common import cli_args, topics, wire
from msr_common.samples import ACTION_NONE, BRANCH_B, FdirDecision, FdiSample
from msr_fdi_node.validity import Validity
from msr_interfaces.msg import FaultTruth, FdirCommand, FdiStatus, NavSolution
from msr_orchestrator.live.view_session import StopSignal, UsageError, add_domain_argument, resolve_domain, ros_session
from msr_orchestrator.live.view_state import FaultView, RecoveryView, StatusView, ViewState, render, save_frame
from msr_orchestrator.outcomes import ACTION_NAMES, MODE_NAMES
from msr_ros import qos

MAX_DOMAIN_ID = 232
"""Largest ROS_DOMAIN_ID Fast DDS can map to ports on Linux."""
FRAME_PERIOD_S = 0.25
SETTLE_S = 1.0
"""``--once``: wall seconds between the triggering status and the frame, for the real-time factor and the
sparkline to fill."""
WAIT_FOR = {
    "status": "FDI status",
    "detected": "FDI status with the fault detected",
    "confirmed": "FDI status with the isolation confirmed",
}
"""``--wait-for`` choices and what each waits for."""


def status_view(msg: FdiStatus) -> StatusView:
    """The view of one ``FdiStatus`` message, at its stamp."""
    return sample_view(wire.fdi_sample(msg), wire.stamp_s(msg.header.stamp))


def sample_view(s: FdiSample, t_s: float) -> StatusView:
    """The view of one FDI record ``s`` at sim time ``t_s`` (s): the paper's test and what the scheme estimates."""
    return StatusView(
        t_s=t_s,
        residual_norm_m=s.residual_norm,
        threshold_m=s.threshold,
        armed=s.armed,
        detected=s.detected,
        sigma=s.sigma,
        isolated_thruster=s.isolated_thruster,
        confirmed=s.confirmed,
        validity=_validity_name(s.validity),
        statistic=float(s.statistic),
        statistic_threshold=float(s.statistic_threshold),
        detected_by=int(s.detected_by),
        fault_kind=int(s.fault_kind),
        magnitude=float(s.magnitude),
        onset_estimate_s=float(s.onset_estimate_s),
        excess_scores=tuple(float(v) for v in s.excess_scores),
        deficit_scores=tuple(float(v) for v in s.deficit_scores),
    )


def _validity_name(code: int) -> str:
    try:
        return Validity(code).name
    except ValueError:
        return f"unknown validity {code}"


def fault_view(msg: FaultTruth) -> FaultView:
    kind = wire.FAULT_TYPES.get(int(msg.fault_type))
    return FaultView(
        t_s=wire.stamp_s(msg.header.stamp),
        thruster=int(msg.thruster),
        kind="none" if kind is None else kind.value,
        value=float(msg.value),
        onset_s=float(msg.onset_s),
        end_s=float(msg.end_s),
        active=bool(msg.active),
    )


def recovery_view(d: FdirDecision) -> RecoveryView:
    """The view of one recovery decision (``wire.fdir_decision`` of an ``FdirCommand``), named as
    ``result.json``'s ``recovery`` names them."""
    return RecoveryView(
        t_s=d.t_s,
        mode=MODE_NAMES.get(d.mode, f"unknown mode {d.mode}"),
        action="none" if d.action == ACTION_NONE else ACTION_NAMES.get(d.action, f"unknown action {d.action}"),
        branch="B" if d.branch == BRANCH_B else "A",
        channels_available=int(d.channel_available.sum()),
        valves_closed=tuple(int(v) + 1 for v in d.valve_closed.nonzero()[0]),
        isolated_thruster=d.isolated_thruster,
        reason=d.reason,
    )


class DashboardNode(Node):
    """Feeds a :class:`ViewState` from the graph's topics (wall times from ``time.monotonic``).

    NAV is listened to only until the relative truth is heard (which a graph and its replays
    always publish): the view then has no use for it, and each message costs CPU the graph shares.
    """

    def __init__(self, state: ViewState) -> None:
        super().__init__(topics.DASHBOARD)
        self.state = state
        self.create_subscription(Clock, topics.CLOCK, self._on_clock, qos.VIEW)
        self.create_subscription(Odometry, topics.TRUTH_RELATIVE, self._on_relative, qos.VIEW)
        self.nav_subscription: Subscription | None = self.create_subscription(
            NavSolution, topics.NAV_SOLUTION, self._on_nav, qos.VIEW
        )
        self.create_subscription(FdiStatus, topics.FDI_STATUS, self._on_status, qos.VIEW)
        self.create_subscription(FaultTruth, topics.FAULT_TRUTH, self._on_fault, qos.VIEW)
        self.create_subscription(FdirCommand, topics.FDIR_COMMAND, self._on_recovery, qos.VIEW)

    def _on_clock(self, msg: Clock) -> None:
        self.state.on_clock(wire.stamp_ns(msg.clock), time.monotonic())

    def _on_relative(self, msg: Odometry) -> None:
        self.state.on_relative(wire.vec3(msg.pose.pose.position), wire.vec3(msg.twist.twist.linear))

    def drop_unused(self) -> None:
        """Called between executor turns: stop listening to NAV once the truth is heard."""
        if self.nav_subscription is not None and self.state.range_source == "truth":
            self.destroy_subscription(self.nav_subscription)
            self.nav_subscription = None

    def _on_nav(self, msg: NavSolution) -> None:
        self.state.on_nav(wire.stamp_ns(msg.header.stamp), wire.vec3(msg.lidar_position_m))

    def _on_status(self, msg: FdiStatus) -> None:
        self.state.on_status(status_view(msg))

    def _on_fault(self, msg: FaultTruth) -> None:
        self.state.on_fault(fault_view(msg))

    def _on_recovery(self, msg: FdirCommand) -> None:
        self.state.on_recovery(recovery_view(wire.fdir_decision(msg)))


def spark_columns_for(width: int) -> int:
    """Sparkline columns that fit a console ``width`` characters wide (labels and borders aside)."""
    return max(10, min(200, width - 24))


def _triggered(state: ViewState, wait_for: str) -> bool:
    s = state.status
    if s is None:
        return False
    return wait_for == "status" or (wait_for == "detected" and s.detected) or (wait_for == "confirmed" and s.confirmed)


def build_parser() -> argparse.ArgumentParser:
    p = cli_args.Parser(prog="msr-dashboard", description=__doc__.split("\n")[0])
    add_domain_argument(p)
    p.add_argument("--once", action="store_true", help="print one frame after the first FDI status, then exit")
    p.add_argument(
        "--wait-for",
        choices=list(WAIT_FOR),
        help="with --once: the status that triggers the frame (default 'status': the first one)",
    )
    p.add_argument(
        "--duration",
        type=cli_args.positive_seconds,
        metavar="S",
        help="stop after S wall seconds (with --once: give up, exit 1)",
    )
    p.add_argument(
        "--width", type=cli_args.int_in(40, 1000), metavar="COLUMNS", help="frame width (default: the terminal's)"
    )
    p.add_argument(
        "--save",
        type=Path,
        action="append",
        default=[],
        metavar="PATH",
        help="write the last frame to PATH, .svg or .png (repeatable)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    prog = "msr-dashboard"
    args = build_parser().parse_args(argv)
    try:
        if args.wait_for is not None and not args.once:
            raise UsageError("--wait-for only applies with --once")
        for path in args.save:
            if path.suffix.lower() not in (".svg", ".png"):
                raise UsageError(f"--save {path}: expected a .svg or .png file name")
        domain_id = resolve_domain(args.domain_id, prog)
    except UsageError as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 2
    state = ViewState(domain_id)
    console = Console(width=args.width)
    columns = spark_columns_for(console.width)
    end = None if args.duration is None else time.monotonic() + args.duration
    frame: RenderableType | None = None
    with ros_session(domain_id) as stop:
        node = DashboardNode(state)
        executor = EventsExecutor()
        executor.add_node(node)
        try:
            if args.once:
                code, frame = _once(node, executor, stop, args.wait_for or "status", end, columns)
                if frame is not None:
                    console.print(frame)
                elif code == 1:
                    what = WAIT_FOR[args.wait_for or "status"]
                    print(f"{prog}: no {what} on ROS domain {domain_id} within {args.duration:g} s", file=sys.stderr)
            else:
                code, frame = _live(node, executor, stop, end, columns, console)
        finally:
            node.destroy_node()
    if frame is not None:
        for path in args.save:
            save_frame(frame, path, console.width)
            print(f"{prog}: frame written to {path}", file=sys.stderr)
    return code


def _once(
    node: DashboardNode,
    executor: EventsExecutor,
    stop: StopSignal,
    wait_for: str,
    end: float | None,
    columns: int,
) -> tuple[int, RenderableType | None]:
    """Spin until the triggering status, then SETTLE_S more; the frame then, or exit 1 at ``end``."""
    state = node.state
    triggered_at: float | None = None
    while not stop.event.is_set():
        executor.spin_once(timeout_sec=0.05)
        node.drop_unused()
        now = time.monotonic()
        if triggered_at is None and _triggered(state, wait_for):
            triggered_at = now
        if triggered_at is not None and now - triggered_at >= SETTLE_S:
            return 0, render(state, now, columns)
        if triggered_at is None and end is not None and now >= end:
            return 1, None
    return stop.exit_code, None


def _live(
    node: DashboardNode,
    executor: EventsExecutor,
    stop: StopSignal,
    end: float | None,
    columns: int,
    console: Console,
) -> tuple[int, RenderableType]:
    """Redraw every FRAME_PERIOD_S until stopped or ``end``; returns the exit code and the last frame."""
    state = node.state
    frame = render(state, time.monotonic(), columns)
    next_frame = time.monotonic() + FRAME_PERIOD_S
    with Live(frame, console=console, auto_refresh=False) as live:
        while not stop.event.is_set():
            executor.spin_once(timeout_sec=0.05)
            node.drop_unused()
            now = time.monotonic()
            if now >= next_frame:
                frame = render(state, now, columns)
                live.update(frame, refresh=True)
                next_frame = now + FRAME_PERIOD_S
            if end is not None and now >= end:
                return 0, frame
    return stop.exit_code, frame


def cli() -> None:
    sys.exit(main())


if __name__ == "__main__":
    cli()
