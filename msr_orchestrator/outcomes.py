"""The outcome of a flight, measured against its mission: the capture, and how safely it got there.

A run's ``capture`` and ``safety`` (``result.json``, ``msr-run --json``) come from its truth, the chaser's
position, velocity and attitude relative to the target at every control step t_k, and from the open
fractions its thrusters delivered over each period; the corridor, the capture box and the keep-out sphere
are the scenario's ``mission`` section (:class:`~msr_common.scenario.Mission`).

The capture instant is the first step at which the chaser is inside the capture box: within the lateral
and axial tolerances of the capture point (axial along the guidance's approach line), slower than the
speed tolerance and within the attitude tolerance. The planned capture instant is that of the guidance's
reference (:func:`planned_capture_s`): the step at which the reference, which reaches the capture point at
T = ln(v_far / v_near) / k (:mod:`msr_gnc_node.guidance`), enters the box. Without a capture the errors
are given at the planned instant, where the capture was due, or at the end of the run if it ends first.

With a recovery (``recovery.policy`` other than ``none``) the flight's decisions give ``safety``'s
``cam_triggered`` and the run's ``recovery`` (:func:`recovery_outcome`): what was done, and whether the
collision avoidance manoeuvre (CAM) reached its hold point. The on-board recovery judges the corridor and
the capture box from the NAV solution with the same geometry (:mod:`msr_common.mission_geometry`); these
measures take the truth.

:func:`capture_outcome` and :func:`safety_outcome` are the array core (no scenario, no ROS);
:func:`outcomes` applies them to a scenario's flight.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from msr_common.dispersions import drawn_dispersions
from msr_common.mission_geometry import capture_errors, corridor_excess
from msr_common.samples import (
    ACTION_CAM,
    ACTION_CLOSE_VALVE,
    ACTION_NONE,
    ACTION_SWITCH_BRANCH,
    BRANCH_B,
    MODE_CAM,
    MODE_NOMINAL,
    MODE_RECONFIGURED,
    FdirDecision,
)
from msr_common.scenario import Mission, Scenario, flown_mass_kg
from msr_dynamics_node.thrusters import ThrusterGeometry
from msr_gnc_node.guidance import ApproachGuidance

Array = NDArray[np.float64]

G0_MPS2 = 9.80665
"""Standard gravity, m/s² (the definition of the specific impulse in seconds)."""


def capture_outcome(
    t_s: Array,
    position_lvlh_m: Array,
    velocity_lvlh_mps: Array,
    attitude_error_deg: Array,
    capture_lvlh_m: Array,
    approach_axis: Array,
    planned_time_s: float,
    mission: Mission,
) -> dict[str, Any]:
    """The capture of a flight: whether, when, and the errors at the capture instant.

    Parameters
    ----------
    t_s : (K+1,) ndarray
        Times of the samples t_k, s.
    position_lvlh_m, velocity_lvlh_mps : (K+1, 3) ndarray
        Chaser relative to the target, LVLH frame, m and m/s (the target is at rest at the origin).
    attitude_error_deg : (K+1,) ndarray
        Chaser attitude away from LVLH-aligned, deg.
    capture_lvlh_m : (3,) ndarray
        The capture point, LVLH, m.
    approach_axis : (3,) ndarray
        Unit direction of the approach (towards the capture point), LVLH.
    planned_time_s : float
        When the guidance plans the capture, s.
    mission : Mission
        The tolerances of the capture box.

    Returns
    -------
    dict
        ``achieved`` (bool); ``time_s``, the capture instant (None without capture); ``errors_at_s``, the
        instant of the errors below (the capture instant, else the planned capture time or the end of the
        run, whichever is first); ``position_error_m`` (distance from the capture point), its
        ``lateral_error_m`` and ``axial_error_m`` (signed, > 0 beyond the capture point), m;
        ``velocity_error_mps``, the relative speed, m/s; ``attitude_error_deg``; ``planned_time_s``.
    """
    lateral, axial = capture_errors(position_lvlh_m, capture_lvlh_m, approach_axis)
    speed = np.linalg.norm(velocity_lvlh_mps, axis=1)
    inside = (
        (lateral <= mission.capture_lateral_tolerance_m)
        & (np.abs(axial) <= mission.capture_axial_tolerance_m)
        & (speed <= mission.capture_speed_tolerance_mps)
        & (attitude_error_deg <= mission.capture_attitude_tolerance_deg)
    )
    achieved = bool(inside.any())
    k = int(np.argmax(inside)) if achieved else min(int(np.searchsorted(t_s, planned_time_s)), t_s.size - 1)
    return {
        "achieved": achieved,
        "time_s": float(t_s[k]) if achieved else None,
        "errors_at_s": float(t_s[k]),
        "position_error_m": float(np.linalg.norm(position_lvlh_m[k] - capture_lvlh_m)),
        "lateral_error_m": float(lateral[k]),
        "axial_error_m": float(axial[k]),
        "velocity_error_mps": float(speed[k]),
        "attitude_error_deg": float(attitude_error_deg[k]),
        "planned_time_s": float(planned_time_s),
    }


def safety_outcome(
    t_s: Array,
    position_lvlh_m: Array,
    capture: dict[str, Any],
    corridor_axis: Array,
    mission: Mission,
    impulse_ns: Array | None,
    mass_kg: float,
    specific_impulse_s: float,
) -> dict[str, Any]:
    """How safely a flight went to its capture (or to its end, when it is not captured).

    The corridor and the closest approach are measured from the first sample to the capture instant
    (every sample without a capture): once captured, the chaser is where the mission wants it.

    Parameters
    ----------
    t_s : (K+1,) ndarray
        Times of the samples, s.
    position_lvlh_m : (K+1, 3) ndarray
        Chaser relative to the target, LVLH, m.
    capture : dict
        :func:`capture_outcome` of the same flight.
    corridor_axis : (3,) ndarray
        Unit axis of the corridor cone (apex at the target), LVLH.
    mission : Mission
        The corridor's half-angle and the keep-out radius.
    impulse_ns : (K, n_thr) ndarray or None
        Impulse each thruster delivered over each period, N s (thrust x delivered open fraction x period);
        None where the flight does not keep it (then Δv and propellant are None).
    mass_kg : float
        The chaser's flown mass, kg (held constant: a 20 m approach burns about 1 kg of 2000).
    specific_impulse_s : float
        Isp of the thrusters, s.

    Returns
    -------
    dict
        ``corridor_left`` (bool) and ``corridor_left_s`` (first instant outside, None if never);
        ``corridor_excess_max_deg`` and ``corridor_excess_max_m`` (the largest
        :func:`~msr_common.mission_geometry.corridor_excess`);
        ``closest_approach_m`` (smallest distance to the target) and ``keep_out_violated`` (it is below
        ``mission.keep_out_radius_m``); ``cam_triggered``, False here (:func:`outcomes` sets it from the
        recovery's decisions); ``delta_v_mps``, the sum over periods and thrusters of the impulse magnitudes over the
        mass (the Δv the thrusters spent, not the net velocity change), m/s; ``propellant_kg``, the summed
        impulse over Isp g0, kg; ``time_lost_s``, the capture instant minus the planned capture time
        (negative when early; None without capture).
    """
    end = t_s.size if capture["time_s"] is None else int(np.searchsorted(t_s, capture["time_s"])) + 1
    approach = position_lvlh_m[:end]
    excess_deg, excess_m = corridor_excess(approach, corridor_axis, mission.corridor_half_angle_deg)
    outside = excess_deg > 0.0
    closest = float(np.linalg.norm(approach, axis=1).min())
    total_impulse_ns = None if impulse_ns is None else float(np.sum(impulse_ns))
    return {
        "corridor_left": bool(outside.any()),
        "corridor_left_s": float(t_s[int(np.argmax(outside))]) if outside.any() else None,
        "corridor_excess_max_deg": float(excess_deg.max()),
        "corridor_excess_max_m": float(excess_m.max()),
        "closest_approach_m": closest,
        "keep_out_violated": closest < mission.keep_out_radius_m,
        "cam_triggered": False,
        "delta_v_mps": None if total_impulse_ns is None else total_impulse_ns / mass_kg,
        "propellant_kg": None if total_impulse_ns is None else total_impulse_ns / (specific_impulse_s * G0_MPS2),
        "time_lost_s": None if capture["time_s"] is None else capture["time_s"] - capture["planned_time_s"],
    }


def planned_capture_s(guidance: ApproachGuidance, t_s: Array, mission: Mission) -> float:
    """When the guidance's reference enters the capture box, s: the capture instant of a chaser that flies it
    exactly (:func:`capture_outcome` on the reference, LVLH-aligned), so that a fault-free run loses about
    no time. The reference reaches the capture point itself at T = ln(v_far / v_near) / k; a run that ends
    before its reference enters the box is planned T.

    ``t_s`` (K+1,) s are the samples the reference is evaluated at.
    """
    references = [guidance.reference(t) for t in t_s]
    reference = capture_outcome(
        t_s,
        np.array([r[0] for r in references]),
        np.array([r[1] for r in references]),
        np.zeros(t_s.size),
        guidance.capture_position,
        guidance.axis,
        guidance.capture_time_s,
        mission,
    )
    return guidance.capture_time_s if reference["time_s"] is None else reference["time_s"]


def outcomes(
    scenario: Scenario,
    t_s: Array,
    position_lvlh_m: Array,
    velocity_lvlh_mps: Array,
    attitude_error_deg: Array,
    delivered_fractions: Array | None = None,
    decisions: Sequence[FdirDecision] | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """``capture`` and ``safety`` of a flight of ``scenario`` (:func:`capture_outcome`, :func:`safety_outcome`).

    Parameters
    ----------
    t_s, position_lvlh_m, velocity_lvlh_mps, attitude_error_deg : (K+1,), (K+1, 3), (K+1, 3), (K+1,)
        The truth, as :func:`capture_outcome` takes it.
    delivered_fractions : (K, n_physical) ndarray, optional
        Mean open fraction each physical thruster (branch A's 8, then branch B's if the chaser carries it)
        delivered over each period (faults and closed valves included; the ``/msr/thrusters/delivered``
        messages). Each thruster's impulse is its flown thrust in the layout of every thruster on board
        (:meth:`~msr_dynamics_node.thrusters.ThrusterGeometry.of`, whose force/torque matrix is (6, n_physical);
        branch A's with the run's drawn thrust error, :meth:`~msr_dynamics_node.thrusters.ThrusterGeometry.dispersed`)
        times it times the control period; the mass is the flown one. Without it Δv and propellant are None.
    decisions : sequence of FdirDecision, optional
        The recovery's decisions (closed loop): ``safety["cam_triggered"]`` is whether one made a CAM.
    """
    guidance = ApproachGuidance.of(scenario.guidance, np.array(scenario.chaser.initial.position_lvlh_m))
    planned_s = planned_capture_s(guidance, t_s, scenario.mission)
    capture = capture_outcome(
        t_s,
        position_lvlh_m,
        velocity_lvlh_mps,
        attitude_error_deg,
        guidance.capture_position,
        guidance.axis,
        planned_s,
        scenario.mission,
    )
    drawn = drawn_dispersions(scenario)
    impulse_ns = None
    if delivered_fractions is not None:
        geometry = ThrusterGeometry.of(scenario.thrusters)
        if drawn is not None:
            geometry = geometry.dispersed(drawn)
        scale = np.ones(geometry.n_physical) if geometry.thrust_scale is None else geometry.thrust_scale
        impulse_ns = delivered_fractions * (geometry.thrust_n * scale) * scenario.time.control_period_s
    safety = safety_outcome(
        t_s,
        position_lvlh_m,
        capture,
        -guidance.axis,
        scenario.mission,
        impulse_ns,
        flown_mass_kg(scenario.chaser.mass_kg, drawn),
        scenario.thrusters.specific_impulse_s,
    )
    safety["cam_triggered"] = any(d.action == ACTION_CAM for d in decisions or ())
    return capture, safety


ACTION_NAMES = {ACTION_SWITCH_BRANCH: "switch_branch", ACTION_CLOSE_VALVE: "close_valve", ACTION_CAM: "cam"}
"""How ``result.json`` names the recovery's actions (``msr_interfaces/FdirCommand``'s ACTION_*)."""
MODE_NAMES = {MODE_NOMINAL: "nominal", MODE_RECONFIGURED: "reconfigured", MODE_CAM: "cam"}
HOLD_REACHED_M = 0.5
"""A CAM is completed once the chaser is this close to its hold point, m (chosen: the retreat settles to
about 1 cm of it; 0.5 m is well outside the 0.1 m capture box and well inside the 10 m hold range)."""


def recovery_outcome(
    scenario: Scenario, decisions: Sequence[FdirDecision], t_s: Array, position_lvlh_m: Array
) -> dict[str, Any] | None:
    """The recovery of a flight (``result.json``'s ``recovery``): what it did, and whether its CAM completed.

    Parameters
    ----------
    scenario : Scenario
        Its ``recovery`` section and guidance (the hold point is ``cam.hold_range_m`` back along the approach
        axis from the target).
    decisions : sequence of FdirDecision
        The recovery's decisions, one per FDI status, in order (the ``/msr/fdir/command`` messages).
    t_s, position_lvlh_m : (K+1,), (K+1, 3) ndarray
        The truth: times, s, and chaser positions relative to the target, LVLH, m.

    Returns
    -------
    dict or None
        None without a recovery (``policy: none``). Else ``policy``; ``actions``, each ``t_s`` (the decision's
        stamp; it acts from the next period), ``action`` (:data:`ACTION_NAMES`), ``isolated_thruster`` and
        ``reason``; the final ``mode`` (:data:`MODE_NAMES`), ``branch`` (``"A"`` or ``"B"``) and
        ``valves_closed`` (valve numbers 1..); ``cam_time_s`` (None without a CAM) and ``cam_completed``
        (the truth within :data:`HOLD_REACHED_M` of the hold point after the CAM; False without one).
    """
    if scenario.recovery.policy == "none":
        return None
    actions = [
        {"t_s": d.t_s, "action": ACTION_NAMES[d.action], "isolated_thruster": d.isolated_thruster, "reason": d.reason}
        for d in decisions
        if d.action != ACTION_NONE
    ]
    last = decisions[-1] if decisions else None
    cam_time = next((d.t_s for d in decisions if d.action == ACTION_CAM), None)
    completed = False
    if cam_time is not None:
        guidance = ApproachGuidance.of(scenario.guidance, np.array(scenario.chaser.initial.position_lvlh_m))
        hold = -scenario.recovery.cam.hold_range_m * guidance.axis
        after = t_s > cam_time
        completed = bool(np.any(np.linalg.norm(position_lvlh_m[after] - hold, axis=1) <= HOLD_REACHED_M))
    return {
        "policy": scenario.recovery.policy,
        "actions": actions,
        "mode": MODE_NAMES[MODE_NOMINAL if last is None else last.mode],
        "branch": "B" if last is not None and last.branch == BRANCH_B else "A",
        "valves_closed": [] if last is None else [int(v) + 1 for v in np.flatnonzero(last.valve_closed)],
        "cam_time_s": cam_time,
        "cam_completed": completed,
    }
