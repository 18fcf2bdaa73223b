"""World API: initial truth from the scenario, the truth transform, time bookkeeping, determinism."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from oracles import absolute_state

from msr_common import rotations
from msr_common.samples import CommandSample
from msr_common.scenario import load_scenario
from msr_dynamics_node import frames
from msr_dynamics_node.pulses import idle_command
from msr_dynamics_node.world import World, initial_state, lvlh_truth

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def test_initial_truth_is_the_scenario_initial_state():
    s = load_scenario(
        SCENARIOS / "fault_free.yaml",
        overrides=[
            "chaser.initial.attitude_error_deg=[2.0, -1.0, 3.0]",
            "chaser.initial.rate_body_radps=[0.001, 0.002, -0.003]",
            "orbit.raan_deg=40.0",
            "orbit.argument_of_latitude_deg=75.0",
        ],
    )
    w = World.from_scenario(s)
    assert (w.t_s, w.step_index) == (0.0, 0)
    tr = w.truth()
    ini = s.chaser.initial
    np.testing.assert_allclose(tr.position_lvlh_m, ini.position_lvlh_m, atol=1e-9)
    np.testing.assert_allclose(tr.velocity_lvlh_mps, ini.velocity_lvlh_mps, atol=1e-12)
    q_err = rotations.from_rotation_vector(np.radians(ini.attitude_error_deg))
    assert rotations.angle_between(tr.q_lvlh_body, q_err) < 1e-7
    r_t, v_t = frames.circular_orbit_state(s.orbit, s.mars.gm_m3ps2, s.mars.equatorial_radius_m)
    np.testing.assert_allclose(tr.target_position_inertial_m, r_t, rtol=1e-15)
    np.testing.assert_allclose(tr.target_velocity_inertial_mps, v_t, rtol=1e-15)
    np.testing.assert_allclose(rotations.dcm(tr.q_inertial_lvlh), frames.lvlh_dcm(r_t, v_t), atol=1e-15)
    # Truth's rate is relative to inertial: remove the LVLH rate seen in body axes
    w_lvlh_body = rotations.dcm(tr.q_lvlh_body).T @ frames.lvlh_angular_velocity(r_t, v_t)
    np.testing.assert_allclose(tr.rate_body_radps - w_lvlh_body, ini.rate_body_radps, atol=1e-15)
    # q_inertial_body = q_inertial_lvlh ⊗ q_lvlh_body
    q_ib = rotations.multiply(tr.q_inertial_lvlh, tr.q_lvlh_body)
    assert rotations.angle_between(q_ib, w.inertial_state().q_inertial_body) < 1e-7


def test_truth_kernel_matches_the_frames_reference():
    """The compiled LVLH transform of World.truth against frames.offset_to_lvlh and rotations (readable numpy)."""
    s = load_scenario(SCENARIOS / "fault_free.yaml")
    rng = np.random.default_rng(4)
    for k in range(20):
        orbit = s.orbit.model_copy(update={"argument_of_latitude_deg": 18.0 * k, "raan_deg": 7.0 * k})
        st = initial_state(orbit, s.mars.gm_m3ps2, s.mars.equatorial_radius_m, s.chaser.initial)
        st[6:12] = rng.normal(size=6) * [20, 20, 20, 0.02, 0.02, 0.02]
        q = rng.normal(size=4)
        st[12:16] = q / np.linalg.norm(q)  # either sign of the scalar part of q_lvlh_body
        st[16:19] = rng.normal(size=3) * 0.01
        v = lvlh_truth(st)
        r_t, v_t = st[0:3], st[3:6]
        r_rel, v_rel = frames.offset_to_lvlh(r_t, v_t, st[6:9], st[9:12])
        np.testing.assert_allclose(v[0:3], r_rel, rtol=0, atol=1e-13)
        np.testing.assert_allclose(v[3:6], v_rel, rtol=0, atol=1e-16)
        q_i_l = frames.q_inertial_lvlh(r_t, v_t)
        np.testing.assert_allclose(v[13:17], q_i_l, rtol=0, atol=1e-15)
        q_l_b = rotations.relative(q_i_l, st[12:16])
        np.testing.assert_allclose(v[6:10], q_l_b if q_l_b[3] >= 0 else -q_l_b, rtol=0, atol=1e-15)
        assert v[9] >= 0.0
        np.testing.assert_array_equal(v[10:13], st[16:19])
        np.testing.assert_array_equal(v[17:23], st[0:6])


def test_lvlh_aligned_chaser_stays_aligned_on_v_bar_at_rest():
    """At rest on V-bar with the orbit rate, the chaser holds its LVLH attitude and position (J2 etc. off)."""
    s = load_scenario(
        SCENARIOS / "fault_free.yaml",
        overrides=[
            "perturbations.j2=false",
            "perturbations.drag=false",
            "perturbations.srp=false",
            "chaser.initial.velocity_lvlh_mps=[0.0, 0.0, 0.0]",
            "chaser.inertia_kgm2=[1800.0, 1800.0, 1800.0]",  # spherical: no gravity-gradient torque
        ],
    )
    w = World.from_scenario(s)
    for _ in range(1000):
        w.apply(idle_command(w.t_s))
        w.advance()
    tr = w.truth()
    assert w.step_index == 1000 and w.t_s == pytest.approx(100.0, abs=1e-12)
    # V-bar points are CW equilibria; the nonlinear remainder 1.5 n² x²/a ≈ 1.1e-10 m/s² moves it 0.5 a t² ≈ 6e-7 m
    np.testing.assert_allclose(tr.position_lvlh_m, [-20.0, 0.0, 0.0], atol=1e-6)
    assert rotations.angle_between(tr.q_lvlh_body, np.array([0.0, 0.0, 0.0, 1.0])) < 1e-7


def test_runs_are_deterministic():
    s = load_scenario(SCENARIOS / "stuck_open.yaml", overrides=["fault.onset_s=0.3"])
    worlds = [World.from_scenario(s), World.from_scenario(s)]
    rng = np.random.default_rng(2)
    for _ in range(30):
        on = rng.uniform(0, 0.1, 8)
        cmd = CommandSample(worlds[0].t_s, on / 0.1, on, 0.1, np.full(8, 0.005), np.zeros(3), np.zeros(3))
        for w in worlds:
            w.apply(cmd)
            w.advance()
    np.testing.assert_array_equal(absolute_state(worlds[0]), absolute_state(worlds[1]))
    np.testing.assert_array_equal(worlds[0].delivered_fractions, worlds[1].delivered_fractions)
