"""The recovery's rules (msr_fdi_node/recovery.py), on hand-made FDI statuses and NAV positions."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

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
)
from msr_common.scenario import ScenarioError, load_scenario
from msr_fdi_node.recovery import Recovery, RecoverySettings

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
ON_AXIS = np.array([5.0, 0.0, 0.0])
"""y_m of a chaser 5 m behind the target on -V-bar, on the corridor's axis (y_m = target - chaser)."""


def recovery(*overrides: str) -> Recovery:
    sets = ["thrusters.branch_b={}", "recovery.policy=switch_branch", *overrides]
    return Recovery.from_scenario(load_scenario(SCENARIOS / "stuck_open.yaml", sets))


def run(rec: Recovery, statuses: list[tuple[int, bool]], y_m: np.ndarray = ON_AXIS, t0: float = 1200.0) -> list:
    return [rec.step(t0 + 0.1 * i, iso, conf, True, y_m) for i, (iso, conf) in enumerate(statuses)]


def test_the_first_confirmed_isolation_closes_its_valve_and_switches_to_branch_b() -> None:
    rec = recovery()
    out = run(rec, [(0, False)] * 3 + [(1, False)] * 2 + [(1, True)] + [(1, True)] * 3)
    assert [d.action for d in out] == [ACTION_NONE] * 5 + [ACTION_SWITCH_BRANCH] + [ACTION_NONE] * 3
    assert [d.mode for d in out] == [MODE_NOMINAL] * 5 + [MODE_RECONFIGURED] * 4
    before, after = out[4], out[5]
    assert before.branch == BRANCH_A and not before.valve_closed.any() and before.isolated_thruster == 0
    assert after.branch == BRANCH_B and after.isolated_thruster == 1
    assert np.flatnonzero(after.valve_closed).tolist() == [0]  # valve 1 of 16, one per thruster
    assert after.valve_closed.size == 16 and after.channel_available.all()
    assert "thruster 1" in after.reason and "valve 1 closed" in after.reason and "branch B" in after.reason
    assert out[-1].branch == BRANCH_B and out[-1].reason == ""


def test_a_later_different_isolation_changes_nothing() -> None:
    rec = recovery()
    out = run(rec, [(3, True), (5, True), (5, True)])
    assert [d.action for d in out] == [ACTION_SWITCH_BRANCH, ACTION_NONE, ACTION_NONE]
    assert all(d.isolated_thruster == 3 for d in out)
    assert np.flatnonzero(out[-1].valve_closed).tolist() == [2]


def test_an_unconfirmed_isolation_or_a_confirmation_without_one_does_nothing() -> None:
    rec = recovery()
    out = run(rec, [(2, False)] * 50 + [(0, True)] * 50)
    assert all(d.action == ACTION_NONE and d.mode == MODE_NOMINAL and d.branch == BRANCH_A for d in out)


def test_the_added_latency_delays_the_action_by_whole_periods() -> None:
    rec = recovery("recovery.added_latency_s=2.0")
    out = run(rec, [(0, False)] * 2 + [(4, True)] + [(0, False)] * 25)
    acted = [i for i, d in enumerate(out) if d.action != ACTION_NONE]
    assert acted == [2 + 20]  # confirmed at sample 2, acted 20 periods (2.0 s) later, whatever the FDI said since
    assert out[22].isolated_thruster == 4 and out[21].mode == MODE_NOMINAL


def test_close_valve_leaves_every_thruster_behind_the_closed_valve_out() -> None:
    rec = Recovery.from_scenario(
        load_scenario(
            SCENARIOS / "stuck_open.yaml",
            [
                "thrusters.branch_b=null",
                "recovery.policy=close_valve",
                "thrusters.valves.valve_of_thruster=[1, 1, 2, 3, 4, 4, 4, 5]",
            ],
        )
    )
    out = run(rec, [(6, True)])
    d = out[0]
    assert d.action == ACTION_CLOSE_VALVE and d.branch == BRANCH_A
    assert d.valve_closed.tolist() == [False, False, False, True, False]
    assert d.channel_available.tolist() == [True, True, True, True, False, False, False, True]
    assert "thrusters [5, 6, 7]" in d.reason


@pytest.mark.parametrize("off_axis_deg, cam", [(9.9, False), (10.1, True)])
def test_leaving_the_corridor_makes_a_cam_once(off_axis_deg: float, cam: bool) -> None:
    a = math.radians(off_axis_deg)
    chaser = 5.0 * np.array([-math.cos(a), math.sin(a), 0.0])  # the corridor's axis is -V-bar, apex at the target
    out = run(recovery(), [(0, False)] * 5, y_m=-chaser)
    assert [d.action for d in out] == ([ACTION_CAM] + [ACTION_NONE] * 4 if cam else [ACTION_NONE] * 5)
    assert all(d.mode == (MODE_CAM if cam else MODE_NOMINAL) for d in out)
    if cam:
        assert f"{off_axis_deg:.2f} deg off the corridor axis" in out[0].reason


def test_a_cam_after_the_reconfiguration_keeps_the_branch_and_says_both() -> None:
    rec = recovery()
    out = run(rec, [(1, True)])
    assert out[0].mode == MODE_RECONFIGURED
    outside = np.array([2.0, -1.0, 0.0])  # chaser at (-2, 1, 0): 26.6 deg off the axis
    d = rec.step(1300.0, 1, True, True, outside)
    assert d.action == ACTION_CAM and d.mode == MODE_CAM and d.branch == BRANCH_B and d.valve_closed[0]
    # A CAM on the very sample of the isolation says both rules
    both = recovery().step(1200.0, 2, True, True, outside)
    assert both.action == ACTION_CAM and both.branch == BRANCH_B and "branch B; NAV position" in both.reason


def test_an_invalid_nav_sample_is_not_judged() -> None:
    d = recovery().step(1200.0, 0, False, False, np.array([0.0, 5.0, 0.0]))
    assert d.action == ACTION_NONE and d.mode == MODE_NOMINAL


def test_no_capture_by_the_deadline_makes_a_cam() -> None:
    rec = recovery()
    deadline = rec.settings.deadline_s
    capture = rec.settings.capture_position_lvlh_m
    assert deadline == pytest.approx(1317.0 + 120.0, abs=1.0)  # the reference plan, capture at about 1317 s
    in_box = -(capture + np.array([0.0, 0.05, 0.0]))
    short = -(capture - 0.2 * rec.settings.approach_axis)  # on the axis, 0.2 m short: outside the 0.1 m box
    assert rec.step(deadline + 0.1, 0, False, True, in_box).action == ACTION_NONE
    assert rec.step(deadline, 0, False, True, short).action == ACTION_NONE  # not after it yet
    late = rec.step(deadline + 0.2, 0, False, True, short)
    assert late.action == ACTION_CAM and "not in the capture box" in late.reason


def test_a_policy_that_does_not_act_has_no_settings() -> None:
    with pytest.raises(ValueError, match="policy='none' is not a recovery that acts"):
        RecoverySettings.of(load_scenario(SCENARIOS / "stuck_open.yaml"))
    with pytest.raises(ScenarioError, match=r"recovery\.policy=switch_branch needs a branch to switch to"):
        load_scenario(SCENARIOS / "stuck_open.yaml", ["thrusters.branch_b=null", "recovery.policy=switch_branch"])


def test_an_isolation_confirmed_during_a_cam_still_reconfigures() -> None:
    rec = recovery()
    outside = np.array([2.0, -1.0, 0.0])
    first = rec.step(1200.0, 0, False, True, outside)
    assert first.action == ACTION_CAM and first.branch == BRANCH_A
    later = rec.step(1200.1, 3, True, True, outside)
    assert later.action == ACTION_SWITCH_BRANCH and later.mode == MODE_CAM and later.branch == BRANCH_B
    assert np.flatnonzero(later.valve_closed).tolist() == [2]
