"""Controller: the PD laws of the module notes and the torque-first scaling into the attainable set."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from msr_common import rotations
from msr_common.cw import cw_natural_acceleration, lvlh_rate_lvlh_radps
from msr_common.scenario import load_scenario
from msr_gnc_node.allocation import ThrusterAllocator
from msr_gnc_node.control import Controller

FAULT_FREE = Path(__file__).resolve().parents[2] / "scenarios" / "fault_free.yaml"
MARGIN = 0.9


@pytest.fixture(scope="module")
def controller() -> Controller:
    s = load_scenario(FAULT_FREE)
    allocator = ThrusterAllocator.of(s.thrusters)
    return Controller(s.control, s.chaser.mass_kg, s.chaser.inertia_kgm2, allocator, s.mean_motion_radps, MARGIN)


def test_force_and_torque_are_the_pd_laws_with_feedforward(controller: Controller) -> None:
    c = controller
    rng = np.random.default_rng(21)
    w_lvlh = lvlh_rate_lvlh_radps(c.n)
    for _ in range(200):
        p, v, p_ref, v_ref, a_ref = rng.normal(0.0, [5.0, 0.1, 5.0, 0.1, 1e-4], (3, 5)).T
        force = c.force_lvlh(p, v, p_ref, v_ref, a_ref)
        expected = c.mass_kg * (
            a_ref - c.kp_t * (p - p_ref) - c.kd_t * (v - v_ref) - cw_natural_acceleration(c.n, p, v)
        )
        np.testing.assert_allclose(force, expected, rtol=1e-14, atol=1e-18)
        q = rotations.from_rotation_vector(rng.normal(0.0, 0.3, 3))
        q_ref = rotations.from_rotation_vector(rng.normal(0.0, 0.1, 3))
        rate, rate_ref = rng.normal(0.0, 0.01, (2, 3))
        theta = rotations.error_vector(q_ref, q)
        w_lvlh_b = rotations.dcm(q).T @ w_lvlh
        w = rate + w_lvlh_b
        alpha = -c.kp_a * theta - c.kd_a * (rate - rate_ref) - np.cross(rate, w_lvlh_b)
        expected = c.inertia * alpha + np.cross(w, c.inertia * w)
        np.testing.assert_allclose(c.torque_body(q, rate, q_ref, rate_ref), expected, rtol=1e-13, atol=1e-15)


def test_limit_scales_torque_first_onto_the_margin_of_the_attainable_set(controller: Controller) -> None:
    c, al = controller, controller.allocator
    rng = np.random.default_rng(22)
    cases = {"inside": 0, "force scaled": 0, "torque scaled": 0}
    for _ in range(600):
        mag = 10.0 ** rng.uniform(-2.0, 2.0)
        force, torque = rng.normal(0.0, mag, 3), rng.normal(0.0, 0.7 * mag, 3)
        f, t = c.limit(force, torque)
        a_f, a_t = c.last_scale
        np.testing.assert_array_equal(f, force * a_f)  # directions kept
        np.testing.assert_array_equal(t, torque * a_t)
        alpha = al.feasible_scale(np.concatenate([f, t]))
        if a_t < 1.0:  # the torque alone does not fit: it is cut to the boundary and the force dropped
            assert a_f == 0.0
            assert al.feasible_scale(np.concatenate([np.zeros(3), torque])) < 1.0 / MARGIN
            assert alpha == pytest.approx(1.0 / MARGIN, rel=1e-9)
            cases["torque scaled"] += 1
        elif a_f < 1.0:
            assert alpha == pytest.approx(1.0 / MARGIN, rel=1e-9)
            cases["force scaled"] += 1
        else:
            assert alpha >= (1.0 - 1e-12) / MARGIN
            cases["inside"] += 1
    assert min(cases.values()) > 30, cases
