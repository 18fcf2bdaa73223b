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

Closed loop
-----------
With a recovery (``recovery.policy`` other than ``none``) the FDI acts on the flight: the recovery's
decision after the FDI status of t_{k-1} is taken by the world and the GNC at t_k
(:mod:`msr_fdi_node.recovery`, as the ``msr_fdir`` node and the graph's lockstep do). :func:`fly` then
flies to a fixed point (:func:`fly_closed_loop`): fly with the decisions known so far, run the FDI and the
recovery on that flight, and fly again with the decisions up to the first that differs from those flown.
A decision at t_{k-1} depends only on the flight before t_k, so each flight agrees with the closed loop one
step further than the last, and the flight whose decisions are those it was flown with is the closed loop's
own: its FDI statuses, decisions and truth equal the graph's bit for bit (tests/graph/test_graph_recovery.py).
A flight in which the recovery never acts (every fault-free flight) is flown once. Each reflight costs one
compiled flight and one FDI replay (about 0.5 s): a reconfiguration then a CAM take three.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from msr_common import wire
from msr_common.columns import CommandColumns, NavColumns
from msr_common.samples import BRANCH_A, MODE_NOMINAL, CommandSample, FdirDecision, FdiSample, FdiTrace, NavSample
from msr_common.scenario import N_THRUSTERS, Scenario
from msr_dynamics_node.world import World
from msr_fdi_node.design import Design
from msr_fdi_node.evaluation import FdiResult, evaluate
from msr_fdi_node.fdi import fdi_from_scenario
from msr_fdi_node.gate import COMMAND_HISTORY, match_stamps, stamps_ns
from msr_fdi_node.recovery import Recovery, RecoverySettings
from msr_fdi_node.scheme import FdiScheme
from msr_fdi_node.schemes import scheme_from_scenario
from msr_gnc_node.gnc import Gnc
from msr_gnc_node.nav_model import NavModel
from msr_orchestrator.outcomes import outcomes, recovery_outcome
from msr_orchestrator.studies.flight_loop import fly_columns


@dataclass
class Flight:
    """A flown scenario: truth, the NAV samples and commands the FDI reads, per step k = 0..K, and the thrust
    delivered over each period (the run's ``capture`` and ``safety``: :meth:`outcomes`).

    Without a recovery the FDI does not act on the flight, so any FDI design or threshold can be run afterwards
    on the same samples with :func:`replay_fdi`, exactly as the graph would. A closed-loop flight
    (:func:`fly_closed_loop`) also keeps the FDI statuses that steered it and the recovery's decisions; another
    FDI replayed on it gives the statuses it would give on this flight, not on the flight it would have made.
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
    decisions: list[FdirDecision] | None = None
    """Closed loop: the recovery's decision after each FDI status, in order; None for an open-loop flight."""
    steering: FdiTrace | None = None
    """Closed loop: the FDI statuses the recovery acted on; None for an open-loop flight."""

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
            self.decisions,
        )

    def recovery(self) -> dict[str, Any] | None:
        """The flight's ``recovery``, as ``result.json`` gives it (:func:`recovery_outcome`; None open loop)."""
        if self.decisions is None:
            return None
        return recovery_outcome(self.scenario, self.decisions, self.t_s, self.position_lvlh_m)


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


def fly(scenario: Scenario, make_scheme: Callable[[], FdiScheme] | None = None) -> Flight:
    """Fly ``scenario`` to its end with the dynamics, NAV and GNC cores of the node graph.

    One compiled loop over the steps (:func:`msr_orchestrator.studies.flight_loop.fly_columns`) on the
    objects the nodes step, so the flight is theirs bit for bit. With a recovery policy the flight is closed
    loop (:func:`fly_closed_loop`) on the FDI ``make_scheme`` builds (default the scenario's ``fdi.scheme``).
    """
    if scenario.recovery.policy == "none":
        return _fly(scenario)
    return fly_closed_loop(scenario, make_scheme or (lambda: scheme_from_scenario(scenario))).flight


def _fly(scenario: Scenario, decisions: dict[int, FdirDecision] | None = None) -> Flight:
    """The flight of ``scenario`` with the recovery's ``decisions`` by the step they act from (none: open loop)."""
    world = World.from_scenario(scenario)
    nav_model = NavModel.from_scenario(scenario)
    gnc = Gnc.from_scenario(scenario)
    period_ns = wire.to_ns(scenario.time.control_period_s)
    return Flight(scenario, *fly_columns(world, nav_model, gnc, scenario.n_steps, period_ns, decisions))


MAX_FLIGHTS = 10
"""Flights :func:`fly_closed_loop` may make: one more than the changes of the recovery's state it allows
(a reconfiguration and a CAM make two)."""


def recovery_decisions(settings: RecoverySettings, trace: FdiTrace, nav: NavColumns) -> list[FdirDecision]:
    """The recovery's decision after each FDI status of ``trace``, with the NAV sample it answers, as the
    ``msr_fdir`` node steps them (:meth:`msr_fdi_node.recovery.Recovery.step`, on a fresh recovery)."""
    recovery = Recovery(settings)
    return [
        recovery.step(
            float(nav.t_s[i]),
            int(trace.isolated_thruster[i]),
            bool(trace.confirmed[i]),
            bool(nav.valid[i]),
            nav.lidar_position_m[i],
        )
        for i in range(len(trace))
    ]


def _state(d: FdirDecision) -> tuple[int, int, bytes, bytes]:
    """What the world and the GNC act on in a decision (its action and reason they do not read)."""
    return d.mode, d.branch, d.channel_available.tobytes(), d.valve_closed.tobytes()


def state_changes(decisions: list[FdirDecision], period_s: float) -> dict[int, FdirDecision]:
    """The decisions that change the recovery's state, by the step they act from (the one after their stamp)."""
    out: dict[int, FdirDecision] = {}
    if not decisions:
        return out
    n_valves = decisions[0].valve_closed.size
    before = (MODE_NOMINAL, BRANCH_A, np.ones(N_THRUSTERS, bool).tobytes(), np.zeros(n_valves, bool).tobytes())
    for d in decisions:
        now = _state(d)
        if now != before:
            out[round(d.t_s / period_s) + 1] = d
        before = now
    return out


def fly_closed_loop(scenario: Scenario, make_scheme: Callable[[], FdiScheme]) -> FdiRun:
    """The closed-loop flight of ``scenario``, its recovery acting on the FDI ``make_scheme`` builds, and the FDI
    statuses that steered it (see the module notes): flown until its decisions are those it was flown with.

    ``make_scheme`` is called once per flight (a scheme's replay advances its state).

    Raises
    ------
    RuntimeError
        If the decisions have not settled after :data:`MAX_FLIGHTS` flights (a recovery whose state changes
        more often than that).
    """
    settings = RecoverySettings.of(scenario)
    period_s = scenario.time.control_period_s
    flown: dict[int, FdirDecision] = {}
    for _ in range(MAX_FLIGHTS):
        flight = _fly(scenario, flown)
        run = replay_fdi(flight, make_scheme())
        decisions = recovery_decisions(settings, run.trace, flight.nav)
        changes = state_changes(decisions, period_s)
        differ = sorted(
            k
            for k in changes.keys() | flown.keys()
            if k not in changes or k not in flown or _state(changes[k]) != _state(flown[k])
        )
        if not differ:
            flight.decisions, flight.steering = decisions, run.trace
            return run
        flown = {k: d for k, d in changes.items() if k <= differ[0]}
    raise RuntimeError(f"{scenario.name}: the recovery's decisions did not settle in {MAX_FLIGHTS} flights")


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

    def make_scheme() -> FdiScheme:
        if design is None and threshold_m is None:
            return scheme_from_scenario(scenario)
        return fdi_from_scenario(scenario, design=design, threshold_m=threshold_m)

    if scenario.recovery.policy != "none":
        return fly_closed_loop(scenario, make_scheme)
    return replay_fdi(_fly(scenario), make_scheme())
