"""The in-process fast path: the graph's cores, in the graph's order, with no DDS or processes.

Step k, as in the node graph: the dynamics' truth at t_k -> NAV sample (published t_k, measured
t_k - latency) -> GNC command for [t_k, t_k + Ts) -> FDI status from that NAV sample and the
command stamped at its measurement instant -> the dynamics integrates to t_{k+1} with the
command. Times go through the same integer-nanosecond stamps as the messages, and commands
lose their wrench as they do on the wire (the dynamics never reads it), so for the same
scenario and seed the FDI statuses equal the graph's bit for bit, whichever scheme
``fdi.scheme`` names (the FDI node builds it the same way, :mod:`msr_fdi_node.schemes`).

The flight is one compiled loop over the steps (:mod:`msr_orchestrator.studies.flight_loop`) calling
the per-step kernels the nodes' objects call, on those objects' arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from msr_common import wire
from msr_common.columns import CommandColumns, NavColumns
from msr_common.samples import CommandSample, FdiSample, FdiTrace, NavSample
from msr_common.scenario import Scenario
from msr_dynamics_node.world import World
from msr_fdi_node.design import Design
from msr_fdi_node.evaluation import FdiResult, evaluate
from msr_fdi_node.fdi import fdi_from_scenario
from msr_fdi_node.gate import COMMAND_HISTORY, match_stamps, stamps_ns
from msr_fdi_node.scheme import FdiScheme
from msr_fdi_node.schemes import scheme_from_scenario
from msr_gnc_node.gnc import Gnc
from msr_gnc_node.nav_model import NavModel
from msr_orchestrator.outcomes import outcomes
from msr_orchestrator.studies.flight_loop import fly_columns


@dataclass
class Flight:
    """A flown scenario: truth, the NAV samples and commands the FDI reads, per step k = 0..K, and the thrust
    delivered over each period (the run's ``capture`` and ``safety``: :meth:`outcomes`).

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
    nav: NavColumns
    """The NAV samples as the FDI receives them (times through their stamps)."""
    command: CommandColumns
    """The commands as the FDI receives them (wire form: stamp times, no wrench)."""
    delivered_fractions: NDArray[np.float64]
    """(K, n_physical) mean open fraction each thruster (branch A's 8, then branch B's if any) delivered over each
    period [t_k, t_{k+1}), faults and closed valves included."""

    @cached_property
    def navs(self) -> list[NavSample]:
        """:attr:`nav` as records."""
        return [self.nav.sample(i) for i in range(len(self.nav))]

    @cached_property
    def commands(self) -> list[CommandSample]:
        """:attr:`command` as records."""
        return [self.command.sample(i) for i in range(len(self.command))]

    @property
    def open_rates(self) -> NDArray[np.float64]:
        return self.command.open_rates

    def outcomes(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """The flight's ``capture`` and ``safety``, as ``result.json`` gives them (:func:`outcomes`)."""
        return outcomes(
            self.scenario,
            self.t_s,
            self.position_lvlh_m,
            self.velocity_lvlh_mps,
            self.attitude_error_deg,
            self.delivered_fractions,
        )


@dataclass
class FdiRun:
    """FDI statuses of one flight, one per NAV sample answered."""

    flight: Flight
    trace: FdiTrace
    """The statuses as columns, at the publication instants t_k of the NAV samples they answer."""

    @cached_property
    def statuses(self) -> list[FdiSample]:
        """:attr:`trace` as the scheme's records, one per NAV sample answered."""
        return [self.trace.sample(i) for i in range(len(self.trace))]

    def fdi_result(self) -> FdiResult:
        """The run's ``fdi`` result against the scenario's fault."""
        return evaluate(self.trace, self.flight.scenario.fault)


def fly(scenario: Scenario) -> Flight:
    """Fly ``scenario`` to its end with the dynamics, NAV and GNC cores of the node graph.

    One compiled loop over the steps (:func:`msr_orchestrator.studies.flight_loop.fly_columns`) on the
    objects the nodes step, so the flight is theirs bit for bit.
    """
    world = World.from_scenario(scenario)
    nav_model = NavModel.from_scenario(scenario)
    gnc = Gnc.from_scenario(scenario)
    period_ns = wire.to_ns(scenario.time.control_period_s)
    return Flight(scenario, *fly_columns(world, nav_model, gnc, scenario.n_steps, period_ns))


def replay_fdi(flight: Flight, fdi: FdiScheme) -> FdiRun:
    """Run ``fdi`` on the flight's NAV samples, each with the command stamped at its measurement time.

    The pairs are those the FDI node's :class:`~msr_fdi_node.gate.CommandMatcher` makes when NAV k arrives
    just before command k (:func:`~msr_fdi_node.gate.match_stamps`). A scheme that offers
    ``replay(navs, commands, matched) -> FdiTrace`` (its compiled loop over the columns) runs that way;
    any other is stepped sample by sample.
    """
    nav, command = flight.nav, flight.command
    matched = match_stamps(stamps_ns(nav.measurement_t_s), stamps_ns(command.t_s), COMMAND_HISTORY)
    replay = getattr(fdi, "replay", None)
    if replay is not None:
        return FdiRun(flight, replay(nav, command, matched))
    statuses = [fdi.step(nav.sample(i), None if j < 0 else command.sample(j)) for i, j in enumerate(matched)]
    return FdiRun(flight, FdiTrace.from_samples(statuses, nav.t_s[: len(matched)]))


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
