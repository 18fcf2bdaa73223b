"""The closed loop (issue 12): a graph run whose recovery acts on the FDI equals the fast path bit for bit.

One 100 s graph run of thruster 1 stuck open from 40 s, with branch B and ``recovery.policy=switch_branch``,
and a corridor narrowed to 0.2 deg so that the flight makes both of the recovery's moves: the isolation at
42.0 s switches the channels to branch B (valve 1 closed), and the NAV position 0.2 deg off the axis at
44.7 s makes a CAM. The fast path flies it in three flights (open loop, then with the switch, then with both).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import SCENARIOS, run_msr, status_bits

from msr_common import topics, wire
from msr_common.samples import ACTION_CAM, ACTION_NONE, ACTION_SWITCH_BRANCH, BRANCH_B, MODE_CAM
from msr_common.scenario import Scenario, load_scenario
from msr_orchestrator.bag.reader import messages, raw_messages

pytestmark = pytest.mark.graph

SEED = 1
OVERRIDES = [
    "time.duration_s=100",
    "fault.onset_s=40",
    "fault.duration_s=60",
    "thrusters.branch_b={}",
    "recovery.policy=switch_branch",
    "mission.corridor_half_angle_deg=0.2",
]


def _scenario() -> Scenario:
    return load_scenario(SCENARIOS / "stuck_open.yaml", overrides=OVERRIDES, seed=SEED)


@pytest.fixture(scope="module")
def closed_run(tmp_path_factory: pytest.TempPathFactory):
    args = [a for o in OVERRIDES for a in ("--set", o)]
    res = run_msr("stuck_open.yaml", tmp_path_factory.mktemp("recovery") / "run", *args, "--seed", str(SEED))
    assert res.returncode == 0, res.stderr
    return res


@pytest.fixture(scope="module")
def fast():
    from msr_orchestrator.studies.fast_path import run_inprocess

    return run_inprocess(_scenario())


def test_msr_run_prints_the_detection_the_isolation_and_each_recovery_action(closed_run) -> None:
    out = closed_run.stdout
    assert "fdi: fault detected 1.1 s after the onset; isolated thruster 1 2.0 s after the onset (correct)" in out
    assert (
        "recovery (switch_branch): at 42.0 s, FDI isolated thruster 1: valve 1 closed, thruster channels switched "
        "to branch B"
    ) in out
    assert "recovery (switch_branch): at 44.7 s, NAV position 0.20 deg off the corridor axis" in out
    assert "CAM triggered" in out and "CAM NOT completed" in out  # 55 s of retreat to a hold point 10 m back


def test_the_closed_loop_graph_equals_the_fast_path_bit_for_bit(closed_run, fast) -> None:
    from rclpy.serialization import deserialize_message

    from msr_interfaces.msg import FdiStatus
    from msr_ros.convert import status_to_msg

    bag = closed_run.run_dir / "bag"
    recorded = [deserialize_message(raw, FdiStatus) for _, _, raw in raw_messages(bag, [topics.FDI_STATUS])]
    graph = [status_bits(m) for m in recorded]
    mine = [status_bits(status_to_msg(s, k * 100_000_000)) for k, s in enumerate(fast.statuses)]
    assert len(mine) == len(graph) == 1001
    assert [k for k, (a, b) in enumerate(zip(mine, graph, strict=True)) if a != b] == []
    truth = np.array([wire.vec3(m.pose.pose.position) for _, _, m in messages(bag, [topics.TRUTH_RELATIVE])])
    np.testing.assert_array_equal(truth, fast.flight.position_lvlh_m)
    delivered = np.array([m.data for _, _, m in messages(bag, [topics.DELIVERED])])
    assert delivered.shape == (1000, 16)
    np.testing.assert_array_equal(delivered, fast.flight.delivered_fractions)
    decisions = [wire.fdir_decision(m) for _, _, m in messages(bag, [topics.FDIR_COMMAND])]
    assert fast.flight.decisions is not None and len(decisions) == len(fast.flight.decisions) == 1001
    for g, f in zip(decisions, fast.flight.decisions, strict=True):
        assert (g.t_s, g.mode, g.action, g.branch, g.isolated_thruster, g.reason) == (
            f.t_s, f.mode, f.action, f.branch, f.isolated_thruster, f.reason,
        )  # fmt: skip
        np.testing.assert_array_equal(g.channel_available, f.channel_available)
        np.testing.assert_array_equal(g.valve_closed, f.valve_closed)
    result = json.loads((closed_run.run_dir / "result.json").read_text())
    capture, safety = fast.flight.outcomes()
    assert result["capture"] == capture and result["safety"] == safety
    assert result["recovery"] == fast.flight.recovery()
    assert result["fdi"] == fast.fdi_result().as_dict()


def test_the_recovery_acted_where_and_as_the_world_recorded_it(closed_run, fast) -> None:
    bag = closed_run.run_dir / "bag"
    decisions = fast.flight.decisions
    acted = [(d.t_s, d.action) for d in decisions if d.action != ACTION_NONE]
    assert acted == [(42.0, ACTION_SWITCH_BRANCH), (44.7, ACTION_CAM)]
    assert decisions[-1].mode == MODE_CAM and decisions[-1].branch == BRANCH_B
    valves = [
        (wire.stamp_s(m.header.stamp), [bool(o) for o in m.open], int(m.branch))
        for _, _, m in messages(bag, [topics.VALVE_STATE])
    ]
    assert len(valves) == 1001 and all(len(v) == 16 for _, v, _ in valves)
    # the decision stamped 42.0 s acts from 42.1 s: branch B from then, valve 1 shut 50 ms later (at 42.15 s)
    by_t = {round(t, 1): (v, b) for t, v, b in valves}
    assert by_t[42.0] == ([True] * 16, 0)
    assert by_t[42.1][1] == 1 and by_t[42.1][0][0] is True  # still closing over [42.1, 42.15)
    assert by_t[42.2] == ([False] + [True] * 15, 1)
    delivered = fast.flight.delivered_fractions
    k = 421  # the period [42.1, 42.2): the stuck-open thruster 1 flows for the 50 ms of the closing only
    assert delivered[k, 0] == pytest.approx(0.5, abs=1e-12)
    assert np.all(delivered[k + 1 :, 0] == 0.0) and np.all(delivered[k + 1 :, 1:8] == 0.0)
    assert delivered[k + 1 :, 8:].sum() > 0.0  # branch B flies the rest
    # and without the recovery the same fault stays in the corridor's way: the open loop leaves it further
    from msr_orchestrator.studies.fast_path import fly

    open_loop = fly(
        _scenario().model_copy(update={"recovery": _scenario().recovery.model_copy(update={"policy": "none"})})
    )
    _, open_safety = open_loop.outcomes()
    _, safety = fast.flight.outcomes()
    assert open_safety["corridor_excess_max_deg"] > 5.0 * safety["corridor_excess_max_deg"]


def test_rerunning_the_fdi_on_a_closed_loop_bag_says_the_flight_would_have_changed(closed_run, tmp_path) -> None:
    import os
    import subprocess
    import sys

    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    bag = closed_run.run_dir / "bag"
    args = [str(bag), "--rerun-fdi", "--param", "fdi.threshold_m=0.02", "--out", str(tmp_path / "rerun"), "--json"]
    p = subprocess.run(
        [sys.executable, "-m", "msr_orchestrator.graph.replay", *args],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert p.returncode == 0, p.stderr
    warning = json.loads(p.stdout)["closed_loop_warning"]
    assert "flown closed loop (recovery.policy=switch_branch)" in warning and "would have changed the flight" in warning
    assert warning.endswith("--set recovery.policy=switch_branch --set fdi.threshold_m=0.02")
    assert f"msr-replay: warning: {warning}" in p.stderr
    # an open-loop bag gets no such warning: tests/graph/test_graph_replay.py's runs have "closed_loop_warning": null
