"""The in-process fast path: the graph's cores, in the graph's order, with no DDS or processes.

Step k, as in the node graph: the dynamics' truth at t_k -> NAV sample (published t_k, measured
t_k - latency) -> GNC command for [t_k, t_k + Ts) -> FDI status from that NAV sample and the
command stamped at its measurement instant -> the dynamics integrates to t_{k+1} with the
command. Times go through the same integer-nanosecond stamps as the messages, and commands
lose their wrench as they do on the wire (the dynamics never reads it), so for the same
scenario and seed the FDI statuses equal the graph's bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from msr_common.samples import CommandSample, FdiSample, NavSample, Truth
from msr_common.scenario import Scenario
from msr_dynamics_node.world import World
from msr_fdi_node.design import Design
from msr_fdi_node.evaluation import evaluate
from msr_fdi_node.fdi import Fdi
from msr_gnc_node.gnc import Gnc
from msr_gnc_node.nav_model import NavModel

NS = 1_000_000_000


def _stamp_s(t_s: float) -> float:
    """A time as it comes back from a message stamp (integer nanoseconds)."""
    return round(t_s * NS) / NS


@dataclass
class Flight:
    """A flown scenario: truth, and the NAV samples and commands the FDI reads, per step k = 0..K.

    The FDI does not act on the flight (no reconfiguration), so any FDI design or threshold can
    be run afterwards on the same samples with :func:`replay_fdi`, exactly as the graph would.
    """

    scenario: Scenario
    t_s: NDArray[np.float64]
    position_lvlh_m: NDArray[np.float64]
    """(K+1, 3) truth."""
    velocity_lvlh_mps: NDArray[np.float64]
    attitude_error_deg: NDArray[np.float64]
    """(K+1,) chaser attitude away from LVLH-aligned."""
    navs: list[NavSample]
    commands: list[CommandSample]
    """As the FDI receives them (wire form: stamp times, no wrench)."""

    @property
    def open_rates(self) -> NDArray[np.float64]:
        return np.array([c.open_rates for c in self.commands])


@dataclass
class FdiRun:
    """FDI statuses of one flight, one per NAV sample."""

    flight: Flight
    statuses: list[FdiSample]
    threshold: float

    def arrays(self) -> dict[str, NDArray[Any]]:
        s = self.statuses
        return {
            "residual_norm": np.array([x.residual_norm for x in s]),
            "armed": np.array([x.armed for x in s]),
            "detected": np.array([x.detected for x in s]),
            "isolated_thruster": np.array([x.isolated_thruster for x in s]),
        }

    def result(self) -> dict[str, Any]:
        a = self.arrays()
        return evaluate(
            self.flight.t_s,
            a["residual_norm"],
            a["armed"],
            a["detected"],
            a["isolated_thruster"],
            self.threshold,
            self.flight.scenario.fault,
        )


def fly(scenario: Scenario) -> Flight:
    """Fly ``scenario`` to its end with the dynamics, NAV and GNC cores of the node graph."""
    world = World(scenario)
    nav_model = NavModel(scenario, scenario.seed)
    gnc = Gnc(scenario, scenario.seed)
    n = scenario.n_steps
    period_ns = round(scenario.time.control_period_s * NS)
    t = np.arange(n + 1) * period_ns / NS
    pos = np.empty((n + 1, 3))
    vel = np.empty((n + 1, 3))
    att = np.empty(n + 1)
    navs: list[NavSample] = []
    commands: list[CommandSample] = []
    zero3 = np.zeros(3)
    for k in range(n + 1):
        truth: Truth = replace(world.truth(), t_s=k * period_ns / NS)
        nav = nav_model.sample(truth)
        nav = replace(nav, t_s=_stamp_s(nav.t_s), measurement_t_s=_stamp_s(nav.measurement_t_s))
        cmd = gnc.step(nav)
        wire = replace(cmd, t_s=_stamp_s(cmd.t_s), force_body_n=zero3, torque_body_nm=zero3)
        navs.append(nav)
        commands.append(wire)
        pos[k] = truth.position_lvlh_m
        vel[k] = truth.velocity_lvlh_mps
        att[k] = np.degrees(2.0 * np.arccos(min(1.0, abs(float(truth.q_lvlh_body[3])))))
        if k < n:
            world.apply(wire)
            world.advance()
    return Flight(scenario, t, pos, vel, att, navs, commands)


def replay_fdi(flight: Flight, fdi: Fdi) -> FdiRun:
    """Run ``fdi`` on the flight's NAV samples, each with the command stamped at its measurement time."""
    by_stamp = {round(c.t_s * NS): c for c in flight.commands}
    statuses = [fdi.step(nav, by_stamp.get(round(nav.measurement_t_s * NS))) for nav in flight.navs]
    return FdiRun(flight, statuses, fdi.threshold)


def run_inprocess(scenario: Scenario, design: Design | None = None, threshold_m: float | None = None) -> FdiRun:
    """Fly ``scenario`` and run its FDI (or the given design and J_T), as the node graph does."""
    return replay_fdi(fly(scenario), Fdi(scenario, design=design, threshold_m=threshold_m))
