"""The result of a run, computed from its bag (what was recorded is what is reported)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from msr_common import topics
from msr_common.scenario import Scenario
from msr_fdi_node.evaluation import evaluate
from msr_orchestrator.bag.reader import messages


def run_result(scenario: Scenario, bag: Path) -> dict[str, Any]:
    """Final relative state, capture errors, fault truth and FDI result of the run recorded in ``bag``."""
    last_rel = None
    fdi: dict[str, list[Any]] = {"t": [], "norm": [], "armed": [], "detected": [], "isolated": [], "threshold": []}
    for topic, t_ns, msg in messages(bag, [topics.TRUTH_RELATIVE, topics.FDI_STATUS]):
        if topic == topics.TRUTH_RELATIVE:
            last_rel = msg
        else:
            fdi["t"].append(t_ns / 1e9)
            fdi["norm"].append(msg.residual_norm)
            fdi["armed"].append(msg.armed)
            fdi["detected"].append(msg.detected)
            fdi["isolated"].append(msg.isolated_thruster)
            fdi["threshold"].append(msg.threshold)
    if last_rel is None:
        raise RuntimeError(f"{bag}: no {topics.TRUTH_RELATIVE} message recorded")
    p = last_rel.pose.pose.position
    v = last_rel.twist.twist.linear
    q = last_rel.pose.pose.orientation
    pos = [p.x, p.y, p.z]
    vel = [v.x, v.y, v.z]
    capture = np.array(scenario.guidance.capture_position_lvlh_m)
    attitude_error_deg = float(np.degrees(2.0 * np.arccos(min(1.0, abs(q.w)))))
    fault = None
    if scenario.fault is not None:
        f = scenario.fault
        fault = {"thruster": f.thruster, "type": f.type.value, "onset_s": f.onset_s, "end_s": f.end_s, "value": f.value}
    out: dict[str, Any] = {
        "fault": fault,
        "final_relative_position_m": pos,
        "final_relative_velocity_mps": vel,
        "final_position_error_m": float(np.linalg.norm(np.array(pos) - capture)),
        "final_speed_mps": float(np.linalg.norm(vel)),
        "final_attitude_error_deg": attitude_error_deg,
    }
    if fdi["t"]:
        out["fdi"] = evaluate(
            fdi["t"], fdi["norm"], fdi["armed"], fdi["detected"], fdi["isolated"], fdi["threshold"][-1], scenario.fault
        )
    return out
