"""The on-board recovery: what the chaser does with the FDI's diagnosis (``recovery.policy``).

One decision per FDI status, from that status and the NAV sample it answers (:meth:`Recovery.step`), as the
``msr_fdir`` node publishes it (``msr_interfaces/FdirCommand``); thruster management and the thruster drive
electronics act on the decision stamped t_k from the next control period, t_k + Ts.

Rules, in the order they are tried at each sample:

1. **Reconfiguration**, once, in any mode (a CAM flown on a stuck-open thruster would fight it): at the first
   status whose isolation is confirmed (the confirmation window of
   eq. 34 met for a thruster 1..8), plus ``recovery.added_latency_s``, the valve(s) feeding the isolated
   thruster are commanded closed. ``switch_branch`` then switches the 8 thruster channels to branch B
   (thrusters 9..16, every channel available); ``close_valve`` stays on branch A and takes the channels of
   every thruster behind those valves out of the allocation. The thruster is the one isolated at the
   confirming status: a later, different isolation changes nothing (one reconfiguration per flight, the
   redundancy of a two-branch chaser).
2. **Collision avoidance manoeuvre** (CAM), once: whenever the capture can no longer be met, in any mode but
   CAM: the NAV position (the chaser relative to the target, ``-y_m``) outside the approach corridor
   (``mission.corridor_half_angle_deg``), or still outside the capture box's position tolerances
   ``recovery.cam.time_margin_s`` after the guidance's planned arrival at the capture point. Thruster
   management then flies the retreat of ``recovery.cam`` (:class:`~msr_common.scenario.Cam`). Invalid NAV
   samples are not judged.

With ``policy: none`` no recovery runs at all (the open-loop graph). The rules read the FDI's outputs and
the NAV solution only, never the truth: a wrong isolation closes the wrong valve, and the CAM is what then
keeps the chaser safe.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from msr_common.mission_geometry import capture_errors, corridor_excess
from msr_common.samples import (
    ACTION_CAM,
    ACTION_CLOSE_VALVE,
    ACTION_NONE,
    ACTION_SWITCH_BRANCH,
    BRANCH_A,
    BRANCH_B,
    MODE_CAM,
    MODE_NOMINAL,
    MODE_RECONFIGURED,
    FdirDecision,
)
from msr_common.scenario import N_THRUSTERS, Scenario

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RecoverySettings:
    """What :class:`Recovery` decides with.

    Attributes
    ----------
    policy : str
        ``switch_branch`` or ``close_valve`` (:class:`~msr_common.scenario.Recovery`).
    period_s : float
        Control period Ts, s.
    added_latency_steps : int
        Control periods between the confirmed isolation and the reconfiguration.
    valve_feeds : tuple of tuple of int
        The thrusters each valve feeds, numbers 1..16.
    capture_position_lvlh_m : (3,) ndarray
        The capture point, LVLH, m.
    approach_axis : (3,) ndarray
        Unit approach direction (towards the capture point), LVLH; the corridor's axis is its opposite.
    corridor_half_angle_deg : float
    capture_lateral_tolerance_m, capture_axial_tolerance_m : float
        The capture box's position tolerances, m.
    deadline_s : float
        The guidance's planned arrival at the capture point plus ``cam.time_margin_s``, s.
    """

    policy: str
    period_s: float
    added_latency_steps: int
    valve_feeds: tuple[tuple[int, ...], ...]
    capture_position_lvlh_m: Array
    approach_axis: Array
    corridor_half_angle_deg: float
    capture_lateral_tolerance_m: float
    capture_axial_tolerance_m: float
    deadline_s: float

    def __post_init__(self) -> None:
        if self.policy not in ("switch_branch", "close_valve"):
            raise ValueError(f"policy={self.policy!r} is not a recovery that acts (switch_branch, close_valve)")

    @classmethod
    def of(cls, scenario: Scenario) -> RecoverySettings:
        """The settings of ``scenario`` (its ``recovery``, ``mission``, ``guidance`` and valves)."""
        from msr_gnc_node.guidance import ApproachGuidance  # the plan the GNC flies, for the deadline

        s = scenario
        guidance = ApproachGuidance.of(s.guidance, np.array(s.chaser.initial.position_lvlh_m))
        ts = s.time.control_period_s
        return cls(
            policy=s.recovery.policy,
            period_s=ts,
            added_latency_steps=round(s.recovery.added_latency_s / ts),
            valve_feeds=tuple(tuple(f) for f in s.thrusters.valve_feeds()),
            capture_position_lvlh_m=guidance.capture_position,
            approach_axis=guidance.axis,
            corridor_half_angle_deg=s.mission.corridor_half_angle_deg,
            capture_lateral_tolerance_m=s.mission.capture_lateral_tolerance_m,
            capture_axial_tolerance_m=s.mission.capture_axial_tolerance_m,
            deadline_s=guidance.capture_time_s + s.recovery.cam.time_margin_s,
        )


class Recovery:
    """The recovery's state machine, one :meth:`step` per FDI status (see the module notes).

    Parameters
    ----------
    settings : RecoverySettings
    """

    def __init__(self, settings: RecoverySettings) -> None:
        self.settings = settings
        n_valves = len(settings.valve_feeds)
        self._mode = MODE_NOMINAL
        self._branch = BRANCH_A
        self._available = np.ones(N_THRUSTERS, dtype=bool)
        self._closed = np.zeros(n_valves, dtype=bool)
        self._isolated = 0
        self._confirmed_k: int | None = None
        self._confirmed_thruster = 0

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> Recovery:
        return cls(RecoverySettings.of(scenario))

    @property
    def mode(self) -> int:
        return self._mode

    def step(
        self, t_s: float, isolated_thruster: int, confirmed: bool, nav_valid: bool, lidar_position_m: Array
    ) -> FdirDecision:
        """The decision after the FDI status stamped ``t_s`` (s) and the NAV sample published then.

        Parameters
        ----------
        t_s : float
            The status's instant t_k, s (on the control grid).
        isolated_thruster : int
            The status's isolation, 1..8, 0 for none.
        confirmed : bool
            Whether the confirmation window (eq. 34) is met for it.
        nav_valid : bool
            Whether the NAV sample holds a solution.
        lidar_position_m : (3,) ndarray
            Its y_m: the target relative to the chaser, LVLH, m.
        """
        c = self.settings
        k = round(t_s / c.period_s)
        action, reason = ACTION_NONE, ""
        if self._confirmed_k is None and confirmed and 1 <= isolated_thruster <= N_THRUSTERS:
            self._confirmed_k, self._confirmed_thruster = k, int(isolated_thruster)
        if self._isolated == 0 and self._confirmed_k is not None and k >= self._confirmed_k + c.added_latency_steps:
            action, reason = self._reconfigure(self._confirmed_thruster)
        if self._mode != MODE_CAM and nav_valid:
            why = self._capture_lost(t_s, -np.asarray(lidar_position_m, dtype=float))
            if why:
                self._mode, action = MODE_CAM, ACTION_CAM
                reason = f"{reason}; {why}" if reason else why
        return FdirDecision(
            t_s=t_s,
            mode=self._mode,
            action=action,
            branch=self._branch,
            channel_available=self._available.copy(),
            valve_closed=self._closed.copy(),
            isolated_thruster=self._isolated,
            reason=reason,
        )

    def _reconfigure(self, thruster: int) -> tuple[int, str]:
        """Close the valves feeding ``thruster`` (1..8) and switch or mask its channel; the action and why."""
        c = self.settings
        closing = [v for v, feeds in enumerate(c.valve_feeds) if thruster in feeds]
        self._closed[closing] = True
        self._isolated = thruster
        self._mode = max(self._mode, MODE_RECONFIGURED)
        valves = ", ".join(str(v + 1) for v in closing)
        cause = f"FDI isolated thruster {thruster}: valve {valves} closed"
        if c.policy == "switch_branch":
            self._branch = BRANCH_B
            return ACTION_SWITCH_BRANCH, f"{cause}, thruster channels switched to branch B"
        stopped = sorted({t for v in closing for t in c.valve_feeds[v] if t <= N_THRUSTERS})
        self._available[[t - 1 for t in stopped]] = False
        return ACTION_CLOSE_VALVE, f"{cause}, thrusters {stopped} left out of the allocation"

    def _capture_lost(self, t_s: float, position_lvlh_m: Array) -> str:
        """Why the capture can no longer be met at ``t_s`` with the chaser at ``position_lvlh_m`` (3,) m, or ''."""
        c = self.settings
        p = position_lvlh_m[None, :]
        excess_deg, _ = corridor_excess(p, -c.approach_axis, c.corridor_half_angle_deg)
        if excess_deg[0] > 0.0:
            return (
                f"NAV position {excess_deg[0] + c.corridor_half_angle_deg:.2f} deg off the corridor axis "
                f"(half-angle {c.corridor_half_angle_deg:g} deg): CAM"
            )
        if t_s > c.deadline_s:
            lateral, axial = capture_errors(p, c.capture_position_lvlh_m, c.approach_axis)
            if lateral[0] > c.capture_lateral_tolerance_m or abs(axial[0]) > c.capture_axial_tolerance_m:
                return (
                    f"not in the capture box {t_s - c.deadline_s + 0.0:.1f} s after the deadline "
                    f"({c.deadline_s:.1f} s): CAM"
                )
        return ""
