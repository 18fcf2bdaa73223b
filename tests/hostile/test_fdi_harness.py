"""The FDI node alone on its own ROS domain, fed by this test: a real fault-free flight with duplicated,
delayed, out-of-order, missing and NaN samples injected.

The node is started exactly as ``msr-run`` starts it (``GraphRun.start``: its parameter file, its
command line, loopback DDS on a leased domain) in a graph of one node; the test publishes the NAV
solutions, the thruster commands and ``/clock`` of a flight made with ``inprocess.fly`` (converted by
``msr_ros.convert`` as the NAV and GNC nodes do), one step at a time, and reads every FdiStatus back.
Checked: each rejected sample's status carries its validity code and a NaN residual; every accepted
sample's residual equals, within 1e-12, that of the pure core fed only the accepted samples (the bad
ones left no trace in the state); no fault is declared although the test is armed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from msr_common import topics
from msr_common.samples import CommandSample, NavSample
from msr_common.scenario import load_scenario
from msr_common.wire import command_sample, nav_sample, to_ns
from msr_fdi_node.fdi import fdi_from_scenario
from msr_fdi_node.validity import Validity
from msr_interfaces.msg import FdiStatus, NavSolution, ThrusterCommand
from msr_orchestrator.graph.domain import DomainLease
from msr_orchestrator.graph.launch import GraphRun
from msr_orchestrator.graph.processes import node_processes
from msr_orchestrator.studies.fast_path import fly
from msr_ros import qos
from msr_ros.convert import command_to_msgs, nav_to_msg, stamp
from msr_ros.environment import LOCALHOST_ENV

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "fault_free.yaml"
DURATION_S = 60.0
STEP_TIMEOUT_S = 20.0
"""Longest wait for the statuses of one step (the node designs the FDI at start-up first)."""


@dataclass
class Nav:
    """One NAV message to publish and the validity its status must carry."""

    sample: NavSample
    expect: Validity
    accepted_command: CommandSample | None = None
    """For an accepted sample: the command the core is fed in the reference replay."""


def _bad(nav: NavSample, **change: object) -> NavSample:
    return replace(nav, **change)


def schedule(navs: list[NavSample], commands: list[CommandSample]) -> list[list[object]]:
    """Per step k, what to publish in order: Clock stamps (int ns), ``Nav``s and commands.

    The clean order of step k is /clock t_k, the NAV sample published at t_k (measured at t_{k-1},
    so it is answered with the command of t_{k-1}), then the command of t_k.
    """
    by_t = {to_ns(c.t_s): c for c in commands}
    steps: list[list[object]] = []
    held: dict[int, list[object]] = {}  # step -> what was held back to it

    def ok(k: int) -> Nav:
        nav = navs[k]
        if not nav.valid:
            return Nav(nav, Validity.REJECTED_NAV_INVALID)
        return Nav(nav, Validity.VALID, by_t[to_ns(nav.measurement_t_s)])

    nan3 = np.array([0.0, math.nan, 0.0])
    nan_rates = commands[0].open_rates.copy()
    nan_rates[2] = math.nan
    for k in range(len(navs)):
        out: list[object] = [to_ns(k * 0.1)]
        nav_k, cmd_k = ok(k), commands[k]
        if k == 50:  # a duplicated sample
            out += [nav_k, Nav(navs[k], Validity.REJECTED_DUPLICATE), cmd_k]
        elif k == 80:  # NaN LIDAR before the good sample
            out += [Nav(_bad(navs[k], lidar_position_m=nan3), Validity.REJECTED_NONFINITE), nav_k, cmd_k]
        elif k == 110:  # delayed: published after the next one, which finds a gap
            out += [cmd_k]
            held[k + 1] = [Nav(navs[k], Validity.REJECTED_OUT_OF_ORDER)]
        elif k in (140, 470, 471):  # lost samples: the next accepted one finds a gap
            out += [cmd_k]
        elif k == 170:  # NaN attitude instead of the good sample
            q = np.array([math.nan, 0.0, 0.0, 1.0])
            out += [Nav(_bad(navs[k], q_chaser=q), Validity.REJECTED_NONFINITE), cmd_k]
        elif k == 200:  # a zero quaternion before the good sample
            out += [Nav(_bad(navs[k], q_target=np.zeros(4)), Validity.REJECTED_NONFINITE), nav_k, cmd_k]
        elif k == 230:  # NAV says it has no solution, then the good sample
            out += [Nav(_bad(navs[k], valid=False), Validity.REJECTED_NAV_INVALID), nav_k, cmd_k]
        elif k == 260:  # a command with a NaN open rate instead of the good one
            out += [nav_k, replace(cmd_k, open_rates=nan_rates)]
        elif k == 290:  # a lost command
            out += [nav_k]
        elif k == 320:  # a delayed command: the next sample waits for it
            out += [nav_k]
            held[k + 1] = [cmd_k]
        elif k == 350:  # a duplicated command
            out += [nav_k, cmd_k, cmd_k]
        elif k == 380:  # a sample measured between two commands: none matches
            off = _bad(navs[k], measurement_t_s=navs[k].measurement_t_s + 0.03)
            out += [nav_k, Nav(off, Validity.NO_COMMAND), cmd_k]
        elif k == 410:  # a sample from the past, republished
            out += [nav_k, Nav(navs[400], Validity.REJECTED_OUT_OF_ORDER), cmd_k]
        elif k == 440:  # an infinite LIDAR position instead of the good sample
            inf3 = np.array([math.inf, 0.0, 0.0])
            out += [Nav(_bad(navs[k], lidar_position_m=inf3), Validity.REJECTED_NONFINITE), cmd_k]
        elif k == 500:  # /clock jumps back five steps
            out += [to_ns(495 * 0.1), nav_k, cmd_k]
        else:
            if k in (111, 141, 171, 261, 262, 291, 292, 441, 472):
                nav_k = _after_trouble(k, nav_k)
            out += [nav_k, *held.pop(k, []), cmd_k]
        steps.append(out)
    assert not held
    return steps


def _after_trouble(k: int, nav: Nav) -> Nav:
    """The sample after an injected fault: the validity it must carry."""
    if k == 261:  # its command had a NaN open rate
        return Nav(nav.sample, Validity.REJECTED_NONFINITE)
    if k == 291:  # its command was lost; the next one arrived
        return Nav(nav.sample, Validity.NO_COMMAND)
    return Nav(nav.sample, Validity.MISSING_PREVIOUS, nav.accepted_command)


class Harness:
    """A node in this process on the FDI node's domain: publishes its inputs, collects its statuses."""

    def __init__(self, domain_id: int) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("msr_fdi_harness", context=self.context)
        self.nav = self.node.create_publisher(NavSolution, topics.NAV_SOLUTION, qos.DATA)
        self.cmd = self.node.create_publisher(ThrusterCommand, topics.THRUSTER_COMMAND, qos.DATA)
        self.clock = self.node.create_publisher(Clock, topics.CLOCK, qos.DATA)
        self.statuses: list[FdiStatus] = []
        self.node.create_subscription(FdiStatus, topics.FDI_STATUS, self.statuses.append, qos.DATA)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, done: Callable[[], bool], timeout_s: float, alive: Callable[[], None]) -> None:
        end = time.monotonic() + timeout_s
        while not done():
            alive()
            assert time.monotonic() < end, f"timed out after {timeout_s} s ({len(self.statuses)} statuses)"
            self.executor.spin_once(timeout_sec=0.01)

    def matched(self) -> bool:
        return (
            self.nav.get_subscription_count() >= 1
            and self.cmd.get_subscription_count() >= 1
            and self.node.count_publishers(topics.FDI_STATUS) >= 1
        )

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def reference_residuals(scenario, published: list[Nav]) -> list[np.ndarray]:
    """The pure core fed only the accepted samples, in order, through the message conversions."""
    fdi = fdi_from_scenario(scenario)
    out = []
    for nav in published:
        if nav.expect in (Validity.VALID, Validity.MISSING_PREVIOUS):
            wire = nav_sample(nav_to_msg(nav.sample))
            cmd = command_sample(command_to_msgs(nav.accepted_command)[0])
            status = fdi.step(wire, cmd)
            assert status.validity == nav.expect, (nav.sample.t_s, status.validity)
            out.append(status.residual)
    return out


@pytest.mark.graph
def test_the_fdi_node_rejects_bad_samples_by_code_and_its_state_is_unharmed(tmp_path: Path, monkeypatch) -> None:
    scenario = load_scenario(SCENARIO, overrides=[f"time.duration_s={DURATION_S}"])
    flight = fly(scenario)
    steps = schedule(flight.navs, flight.commands)
    published = [x for step in steps for x in step if isinstance(x, Nav)]
    reference = reference_residuals(scenario, published)

    graph = GraphRun(scenario, tmp_path, nodes=(topics.FDI,))
    lease = DomainLease()
    for key, value in LOCALHOST_ENV.items():
        monkeypatch.setenv(key, value)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(lease.domain_id))
    harness: Harness | None = None
    try:
        graph.start(lease)
        fdi_proc = graph.procs[topics.FDI]

        def alive() -> None:
            assert fdi_proc.poll() is None, (
                f"the FDI node exited ({fdi_proc.returncode}):\n{graph.log_tail(topics.FDI)}"
            )

        harness = Harness(lease.domain_id)
        harness.spin_until(harness.matched, 60.0, alive)
        sent = 0
        t0 = time.monotonic()
        for step in steps:
            for item in step:
                if isinstance(item, int):
                    harness.clock.publish(Clock(clock=stamp(item)))
                elif isinstance(item, Nav):
                    harness.nav.publish(nav_to_msg(item.sample))
                    sent += 1
                else:
                    harness.cmd.publish(command_to_msgs(item)[0])
            harness.spin_until(lambda n=sent: len(harness.statuses) >= n, STEP_TIMEOUT_S, alive)
        wall = time.monotonic() - t0
        alive()
    finally:
        if harness is not None:
            harness.close()
        graph.stop()
        lease.release()
    assert node_processes(tmp_path) == []

    statuses = harness.statuses
    assert len(statuses) == len(published) == sent, (len(statuses), len(published))
    codes = [s.validity for s in statuses]
    assert codes == [int(n.expect) for n in published]
    counts = {v.name: codes.count(int(v)) for v in Validity}
    assert counts == {
        "VALID": 585,
        "REJECTED_NONFINITE": 5,
        "REJECTED_OUT_OF_ORDER": 2,
        "REJECTED_DUPLICATE": 1,
        "MISSING_PREVIOUS": 7,
        "REJECTED_NAV_INVALID": 2,
        "NO_COMMAND": 2,
    }, counts
    for s, nav in zip(statuses, published, strict=True):
        assert s.header.stamp == stamp(to_ns(nav.sample.t_s))
        rejected = nav.expect not in (Validity.VALID, Validity.MISSING_PREVIOUS)
        assert rejected == bool(np.all(np.isnan(s.residual))) == math.isnan(s.residual_norm)
    node_residuals = [
        np.array(s.residual) for s in statuses if s.validity in (Validity.VALID, Validity.MISSING_PREVIOUS)
    ]
    assert len(node_residuals) == len(reference) == 592
    diff = max(float(np.max(np.abs(a - b))) for a, b in zip(node_residuals, reference, strict=True))
    assert diff <= 1e-12, diff
    armed = [s.armed for s in statuses]
    assert sum(armed) >= 0.45 * len(armed)  # the decision test ran over the second half of the flight
    assert all(s.armed for s, n in zip(statuses, published, strict=True) if n.sample.t_s > 37.0)
    assert not any(s.detected for s in statuses) and all(s.isolated_thruster == 0 for s in statuses)
    norms = np.array([s.residual_norm for s in statuses if s.armed and not math.isnan(s.residual_norm)])
    assert 0 < norms.max() < statuses[-1].threshold  # the no-detection result is not vacuous: r is not 0
    print(f"FDI harness: {sent} samples in {wall:.2f} s, max |r| {norms.max():.4g} m, max diff {diff:.1e}")
