"""The in-process fast path: the graph's cores, in the graph's order, with no DDS or processes.

Step k, as in the node graph: the dynamics' truth at t_k -> NAV sample (published t_k, measured
t_k - latency) -> GNC command for [t_k, t_k + Ts) -> FDI status from that NAV sample and the
command stamped at its measurement instant -> the dynamics integrates to t_{k+1} with the
command. Times go through the same integer-nanosecond stamps as the messages, and commands
lose their wrench as they do on the wire (the dynamics never reads it), so for the same
scenario and seed the FDI statuses equal the graph's bit for bit, whichever scheme
``fdi.scheme`` names (the FDI node builds it the same way, :mod:`msr_fdi_node.schemes`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from msr_common import rotations, wire
from msr_common.samples import CommandSample, FdiSample, FdiTrace, NavSample, Truth
from msr_common.scenario import Scenario
from msr_dynamics_node.world import World
from msr_fdi_node.design import Design
from msr_fdi_node.evaluation import FdiResult, evaluate
from msr_fdi_node.fdi import fdi_from_scenario
from msr_fdi_node.gate import CommandMatcher
from msr_fdi_node.scheme import FdiScheme
from msr_fdi_node.schemes import scheme_from_scenario
from msr_gnc_node.gnc import Gnc
from msr_gnc_node.nav_model import NavModel

IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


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

    @cached_property
    def trace(self) -> FdiTrace:
        """The statuses as columns, at the publication instants t_k of the flight."""
        return FdiTrace.from_samples(self.statuses, self.flight.t_s)

    def fdi_result(self) -> FdiResult:
        """The run's ``fdi`` result against the scenario's fault."""
        return evaluate(self.trace, self.flight.scenario.fault)


def fly(scenario: Scenario) -> Flight:
    """Fly ``scenario`` to its end with the dynamics, NAV and GNC cores of the node graph."""
    world = World.from_scenario(scenario)
    nav_model = NavModel.from_scenario(scenario)
    gnc = Gnc.from_scenario(scenario)
    n = scenario.n_steps
    period_ns = wire.to_ns(scenario.time.control_period_s)
    t = np.arange(n + 1) * period_ns / wire.NS
    pos = np.empty((n + 1, 3))
    vel = np.empty((n + 1, 3))
    att = np.empty(n + 1)
    navs: list[NavSample] = []
    commands: list[CommandSample] = []
    for k in range(n + 1):
        truth: Truth = replace(world.truth(), t_s=wire.to_s(k * period_ns))
        nav = wire.nav_as_received(nav_model.sample(truth))
        sent = wire.command_as_received(gnc.step(nav))
        navs.append(nav)
        commands.append(sent)
        pos[k] = truth.position_lvlh_m
        vel[k] = truth.velocity_lvlh_mps
        att[k] = np.degrees(rotations.angle_between(truth.q_lvlh_body, IDENTITY))
        if k < n:
            world.apply(sent)
            world.advance()
    return Flight(scenario, t, pos, vel, att, navs, commands)


def replay_fdi(flight: Flight, fdi: FdiScheme) -> FdiRun:
    """Run ``fdi`` on the flight's NAV samples, each with the command stamped at its measurement time."""
    matcher = CommandMatcher()
    statuses: list[FdiSample] = []
    for nav, command in zip(flight.navs, flight.commands, strict=True):  # the node's order: NAV k, then command k
        matcher.add_nav(nav)
        statuses += [fdi.step(n, c) for n, c in matcher.ready()]
        matcher.add_command(command)
        statuses += [fdi.step(n, c) for n, c in matcher.ready()]
    return FdiRun(flight, statuses)


def run_inprocess(scenario: Scenario, design: Design | None = None, threshold_m: float | None = None) -> FdiRun:
    """Fly ``scenario`` and run its FDI scheme (``fdi.scheme``), as the node graph does.

    Parameters
    ----------
    scenario : Scenario
        The flight, and the scheme it names (:func:`msr_fdi_node.schemes.scheme_from_scenario`).
    design : Design, optional
        Runs the paper's scheme (:class:`msr_fdi_node.fdi.Fdi`) with this residual generator instead,
        whatever ``fdi.scheme`` says: the argument belongs to that scheme.
    threshold_m : float, optional
        Likewise the paper's scheme, with this J_T (m) instead of ``fdi.threshold_m``.
    """
    if design is None and threshold_m is None:
        scheme = scheme_from_scenario(scenario)
    else:
        scheme = fdi_from_scenario(scenario, design=design, threshold_m=threshold_m)
    return replay_fdi(fly(scenario), scheme)
