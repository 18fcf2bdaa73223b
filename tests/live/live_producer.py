"""A tiny stand-in for the graph, for the live-view tests: known messages on a domain of its own.

Run as a script (``python live_producer.py``, with ROS_DOMAIN_ID set) it publishes, every
``WALL_PERIOD_S``, one step k of sim time t_k = T0 + k * STEP: ``/clock``, the relative truth,
the fault truth and the FDI status, with the graph's QoS, until SIGINT or SIGTERM. Each payload
is a function of k (:func:`status_for` and the constants), so a test can check what it receives.
:func:`running_producer` starts it on a leased domain and stops it.
"""

from __future__ import annotations

import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

import numpy as np
import rclpy
from nav_msgs.msg import Odometry
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from msr_common import topics
from msr_interfaces.msg import FaultTruth, FdiStatus
from msr_orchestrator.graph.domain import DomainLease
from msr_ros import qos
from msr_ros.convert import stamp
from msr_ros.environment import require_localhost, ros_environment

T0_NS = 1_000_000_000_000  # 1000 s
STEP_NS = 100_000_000  # 0.1 s of sim time per step
WALL_PERIOD_S = 0.05  # so sim time runs at 2x real time
POSITION_M = (-12.0, 0.0, -5.0)  # range 13 m
VELOCITY_MPS = (0.024, 0.0, 0.01)  # closing at -(p . v) / |p| = 0.338 / 13 = 0.026 m/s
THRESHOLD_M = 0.0135
THRUSTER = 3
STATISTIC_THRESHOLD = 20.0  # h of the producer's sequential test
MAGNITUDE = 0.48  # the estimated c of its stuck-at estimate (the truth: c = 0.5)
ONSET_ESTIMATE_S = 1000.2  # its estimated onset (the truth: 1000 s)


def step_of(t_ns: int) -> int:
    return (t_ns - T0_NS) // STEP_NS


def status_for(k: int) -> FdiStatus:
    """The FDI status of step k: ‖r‖ = 0.0005 (k mod 40) m, detected, thruster 3 confirmed; the sequential
    statistic 1.5 (k mod 40) against h = 20, declared by it, estimated stuck at c = 0.48 from 1000.2 s."""
    norm = 0.0005 * (k % 40)
    m = FdiStatus()
    m.header.stamp = stamp(T0_NS + k * STEP_NS)
    m.header.frame_id = "target_lvlh"
    m.residual = np.array([norm * 0.6, 0.0, norm * 0.8])
    m.residual_norm = norm
    m.threshold = THRESHOLD_M
    m.armed = True
    m.detected = True
    m.sigma = np.array([THRUSTER, THRUSTER, 1], dtype=np.uint8)
    m.isolated_thruster = THRUSTER
    m.confirmed = True
    m.correlations = np.arange(8, dtype=np.float64) * 0.125 + 0.001 * k
    m.validity = FdiStatus.VALID
    m.statistic = 1.5 * (k % 40)
    m.statistic_threshold = STATISTIC_THRESHOLD
    m.detected_by = FdiStatus.DETECTED_BY_SEQUENTIAL
    m.fault_kind = FaultTruth.TYPE_STUCK_AT
    m.magnitude = MAGNITUDE
    m.onset_estimate_s = ONSET_ESTIMATE_S
    m.excess_scores = np.arange(8, dtype=np.float64) + 0.5 * (k % 40)
    m.deficit_scores = np.full(8, 0.25)
    return m


def main() -> None:
    require_localhost()
    stop = threading.Event()
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.set())
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("live_producer")
    clock = node.create_publisher(Clock, topics.CLOCK, qos.DATA)
    relative = node.create_publisher(Odometry, topics.TRUTH_RELATIVE, qos.DATA)
    fault = node.create_publisher(FaultTruth, topics.FAULT_TRUTH, qos.DATA)
    status = node.create_publisher(FdiStatus, topics.FDI_STATUS, qos.DATA)
    print("producing", flush=True)
    k = 0
    while not stop.is_set():
        t = stamp(T0_NS + k * STEP_NS)
        clock.publish(Clock(clock=t))
        odom = Odometry()
        odom.header.stamp = t
        odom.pose.pose.position.x, odom.pose.pose.position.y, odom.pose.pose.position.z = POSITION_M
        odom.twist.twist.linear.x, odom.twist.twist.linear.y, odom.twist.twist.linear.z = VELOCITY_MPS
        relative.publish(odom)
        f = FaultTruth(thruster=THRUSTER, fault_type=FaultTruth.TYPE_STUCK_AT, value=0.5, onset_s=1000.0)
        f.header.stamp, f.end_s, f.active = t, 1060.0, True
        fault.publish(f)
        status.publish(status_for(k))
        k += 1
        stop.wait(WALL_PERIOD_S)
    node.destroy_node()
    rclpy.shutdown()


@contextmanager
def running_producer() -> Iterator[int]:
    """Start the producer on a domain leased for the test; yields the domain id."""
    lease = DomainLease()
    proc = subprocess.Popen(
        [sys.executable, str(Path(__file__))],
        env=ros_environment(lease.domain_id),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        Lines(proc).wait("producing")
        yield lease.domain_id
    finally:
        stop_process(proc)
        lease.release()


def stop_process(proc: subprocess.Popen[str], grace_s: float = 5.0) -> None:
    """SIGINT, then SIGKILL after ``grace_s``."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


class Lines:
    """Reads a process's text stdout on a thread, so a test can wait for a line with a timeout."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        assert proc.stdout is not None
        self.proc = proc
        self.queue: queue.Queue[str | None] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, args=(proc.stdout,), daemon=True).start()

    def _read(self, stream: IO[str]) -> None:
        for line in stream:
            self.queue.put(line)
        self.queue.put(None)

    def wait(self, prefix: str, timeout_s: float = 30.0) -> str:
        """The next line starting with ``prefix``; fails after ``timeout_s`` or at the end of the output."""
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0:
            try:
                line = self.queue.get(timeout=left)
            except queue.Empty:
                break
            if line is None:
                break
            self.seen.append(line)
            if line.startswith(prefix):
                return line
        raise AssertionError(f"no line starting {prefix!r} from {self.proc.args}; output: {''.join(self.seen)}")


if __name__ == "__main__":
    main()
