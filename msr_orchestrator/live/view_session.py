"""What the live views (``msr-dashboard``, ``msr-foxglove``) share: choosing the run's ROS domain,
joining it with loopback-only discovery, and stopping on SIGINT, SIGTERM or SIGHUP.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

import rclpy
from rclpy.signals import SignalHandlerOptions

from msr_common import cli_args
from msr_common.lifecycle import STOP_SIGNALS
from msr_orchestrator.graph.domain import LOCK_DIR, leased_domains
from msr_ros.environment import require_localhost, ros_environment


class UsageError(Exception):
    """A bad argument or a domain that cannot be chosen: exit 2 with this message."""


def resolve_domain(requested: int | None, prog: str) -> int:
    """``requested``, or the one domain a running msr-run / msr-replay holds (said on stderr)."""
    if requested is not None:
        return requested
    holders = leased_domains()
    if not holders:
        raise UsageError(
            f"no running msr-run or msr-replay found (no domain lease held under {LOCK_DIR}); "
            "start one first, or pass --domain-id N"
        )
    if len(holders) > 1:
        listing = "; ".join(f"{h.domain_id}: {h.command or f'pid {h.pid}'}" for h in holders)
        raise UsageError(f"{len(holders)} runs hold a ROS domain ({listing}); choose one with --domain-id N")
    print(f"{prog}: joining ROS domain {holders[0].domain_id} ({holders[0].command})", file=sys.stderr)
    return holders[0].domain_id


class StopSignal:
    """Set by any of :data:`~msr_common.lifecycle.STOP_SIGNALS`; ``exit_code`` is 128 + the signal number."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.signum = 0

    def __call__(self, signum: int, _frame: object) -> None:
        self.signum = signum
        self.event.set()

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


@contextmanager
def ros_session(domain_id: int) -> Iterator[StopSignal]:
    """rclpy on ``domain_id`` with loopback-only discovery; SIGINT, SIGTERM and SIGHUP set the yielded signal."""
    env = ros_environment(domain_id)
    os.environ.clear()
    os.environ.update(env)
    require_localhost()
    stop = StopSignal()
    previous = {s: signal.signal(s, stop) for s in STOP_SIGNALS}
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield stop
    finally:
        if rclpy.ok():
            rclpy.shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)


def add_domain_argument(p: argparse.ArgumentParser) -> None:
    """``--domain-id N`` of a live view (default: the one a running msr-run / msr-replay holds)."""
    p.add_argument(
        "--domain-id",
        type=cli_args.domain_id,
        metavar="N",
        help="ROS domain of the graph (default: the one a running msr-run / msr-replay holds)",
    )
