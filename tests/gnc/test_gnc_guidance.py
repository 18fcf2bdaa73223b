"""Approach guidance: speed profile, capture time (closed form against numeric) and hold."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from msr_common.scenario import load_scenario
from msr_gnc_node.guidance import ApproachGuidance

FAULT_FREE = Path(__file__).resolve().parents[2] / "scenarios" / "fault_free.yaml"


def test_reference_profile_of_the_fault_free_scenario() -> None:
    s = load_scenario(FAULT_FREE)
    g = ApproachGuidance.of(s.guidance, np.array(s.chaser.initial.position_lvlh_m))
    assert g.distance_m == pytest.approx(19.0)
    assert np.allclose(g.axis, [1.0, 0.0, 0.0])
    # closed form T = ln(v_far / v_near) / k, k = (v_far - v_near) / D: 1900 ln 2 s
    assert g.capture_time_s == pytest.approx(1900.0 * math.log(2.0), rel=1e-12)
    p0, v0, a0 = g.reference(0.0)
    assert np.allclose(p0, [-20.0, 0.0, 0.0]) and np.allclose(v0, [0.02, 0.0, 0.0])
    assert a0[0] == pytest.approx(-0.01 / 19.0 * 0.02)
    t_end = g.capture_time_s - 1e-9
    p1, v1, _ = g.reference(t_end)
    assert np.allclose(p1, [-1.0, 0.0, 0.0], atol=1e-9)
    assert v1[0] == pytest.approx(0.01, rel=1e-9)
    for t in (g.capture_time_s, g.capture_time_s + 100.0):
        p, v, a = g.reference(t)
        assert np.allclose(p, [-1.0, 0.0, 0.0]) and not v.any() and not a.any()
    # speed is linear in distance travelled
    for t in np.linspace(0.0, t_end, 50):
        s, ds, dds = g.arc(float(t))
        assert ds == pytest.approx(0.02 - (0.01 / 19.0) * s, rel=1e-12)
        assert dds == pytest.approx(-(0.01 / 19.0) * ds, rel=1e-12)


def test_capture_time_matches_numeric_integration() -> None:
    g = ApproachGuidance(np.array([-20.0, 1.0, 2.0]), np.array([-1.0, 0.0, 0.5]), 0.018, 0.007)

    def hit(_t: float, s: np.ndarray) -> float:
        return s[0] - g.distance_m

    hit.terminal = True
    sol = solve_ivp(lambda _t, s: [g.v_far - g.k * s[0]], (0.0, 1e5), [0.0], events=hit, rtol=1e-11, atol=1e-12)
    assert sol.t_events[0][0] == pytest.approx(g.capture_time_s, rel=1e-8)
    # positions from the closed form agree with the integral of the velocity
    ts = np.linspace(0.0, g.capture_time_s * 0.999, 400)
    vel = np.array([g.reference(float(t))[1] for t in ts])
    pos = np.array([g.reference(float(t))[0] for t in ts])
    integral = pos[0] + np.concatenate([[np.zeros(3)], np.cumsum(0.5 * (vel[1:] + vel[:-1]) * np.diff(ts)[:, None], 0)])
    assert np.allclose(pos, integral, atol=1e-5)


def test_equal_speeds_give_constant_velocity() -> None:
    g = ApproachGuidance(np.array([-20.0, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0]), 0.02, 0.02)
    assert g.capture_time_s == pytest.approx(950.0)
    p, v, a = g.reference(475.0)
    assert np.allclose(p, [-10.5, 0.0, 0.0]) and np.allclose(v, [0.02, 0.0, 0.0]) and not a.any()


def test_bad_inputs_are_refused() -> None:
    with pytest.raises(ValueError, match="coincides"):
        ApproachGuidance(np.zeros(3), np.zeros(3), 0.02, 0.01)
    with pytest.raises(ValueError, match="positive"):
        ApproachGuidance(np.zeros(3), np.ones(3), 0.02, 0.0)
