"""Thruster management and guidance act on the recovery's decisions (Gnc.apply_fdir, the node's DecisionGate).

Decisions are built here as the recovery would publish them; the plant is tests/gnc/gnc_plant.py, given the
matrix of the thrusters the channels drive (branch B after a switch). Branch B of these tests is branch A's
layout turned 30 deg about the body x axis: a different layout with the same capability (the turn maps the
wrench matrix by an invertible linear map, so the columns still positively span R^6).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from gnc_plant import SimplePlant

from msr_common.samples import (
    BRANCH_A,
    BRANCH_B,
    MODE_CAM,
    MODE_NOMINAL,
    MODE_RECONFIGURED,
    CommandSample,
    FdirDecision,
    NavSample,
)
from msr_common.scenario import Scenario, load_scenario
from msr_common.thruster_layout import wrench_matrix
from msr_gnc_node.allocation import ThrusterAllocator
from msr_gnc_node.decision_gate import DecisionGate
from msr_gnc_node.gnc import Gnc
from msr_gnc_node.nav_model import NavModel

FAULT_FREE = Path(__file__).resolve().parents[2] / "scenarios" / "fault_free.yaml"
ALL = (True,) * 8


def _turned(vectors: Sequence[Sequence[float]], angle_deg: float = 30.0) -> list[list[float]]:
    """``vectors`` (k, 3) turned by ``angle_deg`` about the body x axis."""
    c, s = np.cos(np.deg2rad(angle_deg)), np.sin(np.deg2rad(angle_deg))
    rot = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    return (np.asarray(vectors, dtype=float) @ rot.T).round(12).tolist()


def _scenario(*overrides: str) -> Scenario:
    """The fault-free scenario with a branch B turned 30 deg from branch A."""
    a = load_scenario(FAULT_FREE).thrusters
    b = f"{{positions_body_m: {_turned(a.positions_body_m)}, directions_body: {_turned(a.directions_body)}}}"
    return load_scenario(FAULT_FREE, overrides=[f"thrusters.branch_b={b}", *overrides])


def _decision(
    t_s: float, mode: int = MODE_NOMINAL, branch: int = BRANCH_A, available: Sequence[bool] = ALL
) -> FdirDecision:
    return FdirDecision(t_s, mode, 0, branch, np.array(available), np.zeros(16, dtype=bool))


def _fly(
    s: Scenario, n_steps: int, decide: dict[int, FdirDecision] | None = None, apply_every_step: bool = True
) -> tuple[Gnc, list[CommandSample], np.ndarray, np.ndarray]:
    """Fly ``n_steps`` on the simple plant, the recovery deciding ``decide`` (by the period of the stamp).

    Before the step of period k >= 1 the GNC applies the decision stamped t_{k-1}: the recovery's state after
    the last decision so far (a nominal one before any), as it publishes one per FDI status; none at all
    unless ``apply_every_step``. The plant's thrusters are those of the GNC's branch. Returns the GNC, the
    commands, the reference positions the steps flew (NaN before the first valid NAV sample) and the chaser's
    true positions at the steps, (n_steps, 3) m LVLH."""
    plant, nav, gnc = SimplePlant(s), NavModel.from_scenario(s), Gnc.from_scenario(s)
    state = _decision(0.0)
    cmds, refs, truths = [], [], []
    for k in range(n_steps):
        state = (decide or {}).get(k - 1, state)
        if k >= 1 and apply_every_step:
            gnc.apply_fdir(dataclasses.replace(state, t_s=(k - 1) * gnc.ts))
        plant.a = wrench_matrix(s.thrusters.thrust_n, *s.thrusters.branch_layout(gnc.branch))
        truth = plant.truth()
        cmd = gnc.step(nav.sample(truth))
        cmds.append(cmd)
        truths.append(truth.position_lvlh_m)
        refs.append(np.full(3, np.nan) if gnc.estimate is None else gnc.estimate.position_ref_lvlh_m)
        plant.advance(cmd)
    return gnc, cmds, np.array(refs), np.array(truths)


def _same(a: CommandSample, b: CommandSample) -> bool:
    fields = ("open_rates", "on_times_s", "rise_times_s", "force_body_n", "torque_body_nm")
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in fields) and a.delay_s == b.delay_s


def test_branch_a_with_every_channel_is_the_allocator_of_today() -> None:
    th = _scenario().thrusters
    today = ThrusterAllocator.of(th)
    assert ThrusterAllocator.of(th, 1.0, BRANCH_A, ALL) is today
    assert ThrusterAllocator.of(th, 1.0, BRANCH_A, np.ones(8, dtype=bool)) is today
    assert ThrusterAllocator.of(th, 1.0, BRANCH_B, ALL) is not today
    # a branch B with branch A's layout (the default) is branch A's allocator
    assert (
        ThrusterAllocator.of(load_scenario(FAULT_FREE, overrides=["thrusters.branch_b={}"]).thrusters, 1.0, BRANCH_B)
        is today
    )
    with pytest.raises(ValueError, match=r"available must be \(8,\) flags"):
        ThrusterAllocator.of(th, 1.0, BRANCH_A, ALL[:7])
    with pytest.raises(ValueError, match="no branch B"):
        ThrusterAllocator.of(load_scenario(FAULT_FREE).thrusters, 1.0, BRANCH_B)


def test_nominal_decisions_change_no_command_bit() -> None:
    s = _scenario()
    untouched = _fly(s, 400, apply_every_step=False)[1]
    gnc, decided, _, _ = _fly(s, 400)
    assert gnc.mode == MODE_NOMINAL and gnc.branch == BRANCH_A and gnc.channel_available.all()
    assert all(_same(a, b) for a, b in zip(untouched, decided, strict=True))
    assert sum(float(c.on_times_s.sum()) for c in decided) > 1.0  # the thrusters fired: the test compares firings


def test_a_switch_to_branch_b_allocates_over_its_layout() -> None:
    s = _scenario()
    gnc = Gnc.from_scenario(s)
    settings = gnc.kernel_settings
    a = gnc.allocator
    gnc.apply_fdir(_decision(4.9, MODE_RECONFIGURED, BRANCH_B))
    b = gnc.allocator
    assert gnc.branch == BRANCH_B and gnc.mode == MODE_RECONFIGURED and gnc.kernel_settings is not settings
    assert b is not a and b is gnc.controller.allocator
    assert np.array_equal(b.matrix, wrench_matrix(22.0, *s.thrusters.branch_layout(BRANCH_B)))
    assert any(x is b.matrix for x in gnc.kernel_settings) and not any(x is a.matrix for x in gnc.kernel_settings)
    rng = np.random.default_rng(5)
    for _ in range(100):
        w = b.matrix @ (rng.uniform(0.0, 1.0, 8) * (rng.uniform(size=8) < 0.7))  # feasible on B
        u_b, u_a = b.allocate_wrench(w), a.allocate_wrench(w)
        assert np.abs(b.matrix @ u_b - w).max() < 1e-9 * 22.0
        assert np.abs(u_b - u_a).max() > 1e-3


def test_after_a_switch_the_commanded_wrench_is_branch_b_s() -> None:
    s = _scenario()
    switch = {49: _decision(4.9, MODE_RECONFIGURED, BRANCH_B)}
    gnc, cmds, _, p = _fly(s, 300, switch)
    a = ThrusterAllocator.of(s.thrusters).matrix
    b = gnc.allocator.matrix
    for cmd in cmds[50:]:
        wrench = np.concatenate([cmd.force_body_n, cmd.torque_body_nm])
        assert np.abs(b @ cmd.open_rates - wrench).max() < 1e-9 * 22.0
    assert (
        max(np.abs(a @ c.open_rates - np.concatenate([c.force_body_n, c.torque_body_nm])).max() for c in cmds[50:])
        > 1e-3
    )
    assert np.abs(p[:, 1:]).max() < 0.01  # and it flies on, on the approach line


def test_a_left_out_channel_never_fires_and_the_others_fly_on() -> None:
    s = _scenario()
    masked = (True, True, False, True, True, True, True, True)
    gnc, cmds, _, p = _fly(s, 1500, {99: _decision(9.9, MODE_RECONFIGURED, BRANCH_A, masked)})
    assert gnc.channel_available.tolist() == list(masked) and gnc.branch == BRANCH_A
    assert np.all(gnc.allocator.matrix[:, 2] == 0.0)
    assert max(c.on_times_s[2] for c in cmds[:100]) > 0.0  # it fired before
    for c in cmds[100:]:
        assert c.open_rates[2] == 0.0 and c.on_times_s[2] == 0.0
        assert np.isfinite(c.force_body_n).all() and np.isfinite(c.torque_body_nm).all()
    assert sum(float(c.on_times_s.sum()) for c in cmds[100:]) > 1.0
    # 7 of the 8 do not positively span R^6: the controller's limit keeps off the facets through the origin
    # and the bounded least squares delivers the nearest attainable wrench, so the flight stays controlled
    assert np.abs(p[:, 1:]).max() < 0.05


def test_the_allocator_gives_a_left_out_channel_exactly_zero() -> None:
    th = _scenario().thrusters
    full = ThrusterAllocator.of(th)
    rng = np.random.default_rng(7)
    for i in range(8):
        mask = np.ones(8, dtype=bool)
        mask[i] = False
        al = ThrusterAllocator.of(th, 1.0, BRANCH_A, mask)
        assert al is ThrusterAllocator.of(th, 1.0, BRANCH_A, mask) and al.full_rank
        assert not al.bounding_facets.all() and full.bounding_facets.all()
        for _ in range(50):
            w = rng.normal(0.0, 1.0, 6) * np.array([0.1, 0.1, 0.1, 1.0, 1.0, 1.0]) * rng.choice([1.0, 100.0])
            u = al.allocate_wrench(w)
            assert u[i] == 0.0 and u.min() >= 0.0 and u.max() <= 1.0
        w = al.matrix @ np.where(mask, 0.3, 0.0)  # attainable without channel i
        assert np.abs(al.matrix @ al.allocate_wrench(w) - w).max() < 1e-5


def test_a_cam_retreats_at_the_retreat_speed_to_the_hold_point() -> None:
    s = _scenario("chaser.initial.position_lvlh_m=[-8.0, 0.0, 0.0]")
    cam = s.recovery.cam
    k_cam = 200  # the decision stamped t_199 acts from t_200 = 20 s
    gnc, _, r, p = _fly(s, 2000, {k_cam - 1: _decision((k_cam - 1) * 0.1, MODE_CAM)})
    assert gnc.mode == MODE_CAM
    g = gnc.guidance
    assert g.start_time_s == pytest.approx(20.0, abs=1e-12)
    hold = np.array([-cam.hold_range_m, 0.0, 0.0])  # back along the approach axis (+x) from the target
    assert np.array_equal(g.capture_position, hold)
    t = np.arange(2000) * 0.1
    assert r[k_cam - 1, 0] > -8.0 + 0.3  # it was closing in
    assert np.linalg.norm(r[k_cam] - r[k_cam - 1]) < 0.01  # the retreat starts at the position estimate
    retreat = (t >= 20.0) & (t <= g.capture_time_s)
    speed = np.linalg.norm(np.diff(r[retreat], axis=0), axis=1) / 0.1
    assert speed == pytest.approx(cam.retreat_speed_mps, rel=1e-9)
    assert np.all(np.diff(np.linalg.norm(r[retreat], axis=1)) > 0.0)  # away from the target
    assert g.capture_time_s == pytest.approx(20.0 + (cam.hold_range_m + r[k_cam, 0]) / cam.retreat_speed_mps, abs=0.1)
    assert r[-1] == pytest.approx(hold, abs=1e-12)
    # the chaser comes no more than 0.1 m nearer after the CAM (it was closing), then settles at the hold point
    assert np.linalg.norm(p[k_cam:], axis=1).min() > np.linalg.norm(p[k_cam]) - 0.1
    assert np.abs(p[-1] - hold).max() < 0.01


def test_repeated_decisions_change_nothing() -> None:
    s = _scenario()
    gnc = Gnc.from_scenario(s)
    masked = (True,) * 7 + (False,)
    gnc.apply_fdir(_decision(1.0, MODE_CAM, BRANCH_B, masked))
    settings, guidance, allocator = gnc.kernel_settings, gnc.guidance, gnc.allocator
    for t in (1.1, 1.2, 5.0):
        gnc.apply_fdir(_decision(t, MODE_CAM, BRANCH_B, masked))
        assert gnc.kernel_settings is settings and gnc.guidance is guidance and gnc.allocator is allocator
    assert guidance.start_time_s == pytest.approx(1.1, abs=1e-12)
    with pytest.raises(ValueError, match=r"decision\.branch=2"):
        gnc.apply_fdir(_decision(5.1, MODE_CAM, 2, masked))
    g = Gnc.from_scenario(s)
    bare = Gnc(g.guidance, g.controller, g.modulator, g.translation, g.attitude, 1)
    bare.apply_fdir(_decision(0.0))  # nothing to change: nothing needed
    with pytest.raises(ValueError, match="without the scenario's thrusters"):
        bare.apply_fdir(_decision(0.0, MODE_RECONFIGURED, BRANCH_B))
    with pytest.raises(ValueError, match="without the scenario's recovery"):
        bare.apply_fdir(_decision(0.0, MODE_CAM))


def _nav(k: int) -> NavSample:
    return NavSample(
        k * 0.1, k * 0.1, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.array([0.0, 0.0, 0.0, 1.0]), True
    )


def test_the_gate_steps_a_nav_sample_once_the_decision_before_it_arrived() -> None:
    gate = DecisionGate(0.1)
    gate.add_nav(_nav(0))
    assert [(n.t_s, d) for n, d in gate.ready()] == [(0.0, None)]  # the first needs none
    gate.add_nav(_nav(1))
    gate.add_nav(_nav(2))
    assert list(gate.ready()) == []  # waits for the decision stamped t_0
    gate.add_decision(_decision(0.1))
    assert list(gate.ready()) == []  # t_1's decision is t_2's, not t_1's
    gate.add_decision(_decision(0.0))
    assert [(n.t_s, d.t_s) for n, d in gate.ready()] == [(0.1, 0.0), (0.2, 0.1)]
    gate.add_decision(_decision(0.2))  # a decision before its NAV sample
    gate.add_nav(_nav(3))
    assert [(n.t_s, d.t_s) for n, d in gate.ready()] == [(pytest.approx(0.3), 0.2)]
