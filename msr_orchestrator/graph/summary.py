"""The result of a run, computed from its bag (what was recorded is what is reported), and the errors it
flew with, from its resolved scenario."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from msr_common import rotations, topics, wire
from msr_common.dispersions import SHAPES, drawn_dispersions
from msr_common.scenario import Scenario
from msr_fdi_node.evaluation import evaluate
from msr_orchestrator.bag.reader import messages
from msr_orchestrator.outcomes import outcomes, recovery_outcome

IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


def dispersions_result(scenario: Scenario) -> dict[str, Any] | None:
    """``result.json``'s ``dispersions``: None for an undispersed run, else ``drawn``, the errors flown
    (:class:`~msr_common.scenario.DrawnDispersions`, units in the field names), and ``source``, the
    ``distribution``, ``bound``, ``sigma`` and ``source`` of each dispersed parameter (those absent from
    the section fly their nominal value: zero error)."""
    drawn = drawn_dispersions(scenario)
    if drawn is None:
        return None
    spec = scenario.dispersions
    assert spec is not None  # drawn values come from a dispersions section
    given = {name: getattr(spec, name) for name in SHAPES}
    return {"drawn": drawn.model_dump(), "source": {k: v.model_dump() for k, v in given.items() if v is not None}}


def run_result(scenario: Scenario, bag: Path) -> dict[str, Any]:
    """Final relative state, capture errors, fault truth and FDI result of the run recorded in ``bag``, the
    errors the run flew with (:func:`dispersions_result`), and its ``capture`` and ``safety``
    (:func:`msr_orchestrator.outcomes.outcomes`, from the truth and the delivered thrust recorded); closed loop,
    its ``recovery`` (:func:`msr_orchestrator.outcomes.recovery_outcome`, from the decisions recorded)."""
    relatives, delivered, statuses, decisions = [], [], [], []
    wanted = [topics.TRUTH_RELATIVE, topics.DELIVERED, topics.FDI_STATUS, topics.FDIR_COMMAND]
    for topic, _, msg in messages(bag, wanted):
        if topic == topics.TRUTH_RELATIVE:
            relatives.append(msg)
        elif topic == topics.DELIVERED:
            delivered.append(msg.data)
        elif topic == topics.FDI_STATUS:
            statuses.append(msg)
        else:
            decisions.append(wire.fdir_decision(msg))
    if not relatives:
        raise RuntimeError(f"{bag}: no {topics.TRUTH_RELATIVE} message recorded")
    last_rel = relatives[-1]
    pos = wire.vec3(last_rel.pose.pose.position)
    vel = wire.vec3(last_rel.twist.twist.linear)
    q = wire.quat(last_rel.pose.pose.orientation)
    capture = np.array(scenario.guidance.capture_position_lvlh_m)
    fault = None
    if scenario.fault is not None:
        f = scenario.fault
        fault = {"thruster": f.thruster, "type": f.type.value, "onset_s": f.onset_s, "end_s": f.end_s, "value": f.value}
    out: dict[str, Any] = {
        "fault": fault,
        "final_relative_position_m": pos.tolist(),
        "final_relative_velocity_mps": vel.tolist(),
        "final_position_error_m": float(np.linalg.norm(pos - capture)),
        "final_speed_mps": float(np.linalg.norm(vel)),
        "final_attitude_error_deg": float(np.degrees(rotations.angle_between(q, IDENTITY))),
        "dispersions": dispersions_result(scenario),
    }
    t_s = np.array([wire.stamp_s(m.header.stamp) for m in relatives])
    position = np.array([wire.vec3(m.pose.pose.position) for m in relatives])
    closed_loop = scenario.recovery.policy != "none"
    out["capture"], out["safety"] = outcomes(
        scenario,
        t_s,
        position,
        np.array([wire.vec3(m.twist.twist.linear) for m in relatives]),
        np.array(
            [np.degrees(rotations.angle_between(wire.quat(m.pose.pose.orientation), IDENTITY)) for m in relatives]
        ),
        np.array(delivered, dtype=float).reshape(-1, scenario.thrusters.n_physical),
        decisions if closed_loop else None,
    )
    out["recovery"] = recovery_outcome(scenario, decisions, t_s, position) if closed_loop else None
    if statuses:
        out["fdi"] = evaluate(wire.fdi_trace(statuses), scenario.fault).as_dict()
    return out
