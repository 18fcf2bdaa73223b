"""LVLH frame of eq. (29), relative-state transforms and the circular target orbit."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from msr_common import rotations
from msr_common.cw import mean_motion
from msr_common.scenario import load_scenario
from msr_dynamics_node import frames

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(SCENARIOS / "fault_free.yaml")


def test_circular_orbit_and_mean_motion(scenario):
    m = scenario.mars
    r, v = frames.circular_orbit_state(scenario.orbit, m.gm_m3ps2, m.equatorial_radius_m)
    a = m.equatorial_radius_m + scenario.orbit.altitude_m
    assert np.linalg.norm(r) == pytest.approx(a, rel=1e-15)
    assert np.linalg.norm(v) == pytest.approx(math.sqrt(m.gm_m3ps2 / a), rel=1e-15)
    assert abs(r @ v) < 1e-6 * a
    h = np.cross(r, v)
    assert math.degrees(math.acos(h[2] / np.linalg.norm(h))) == pytest.approx(scenario.orbit.inclination_deg, abs=1e-12)
    n = mean_motion(m.gm_m3ps2, a)
    assert n == pytest.approx(8.509e-4, rel=1e-3)  # reference-parameters note
    assert 2 * math.pi / n == pytest.approx(7384.0, abs=2.0)


def test_orbit_orientation_raan_and_latitude(scenario):
    m = scenario.mars
    orb = scenario.orbit.model_copy(update={"raan_deg": 90.0, "argument_of_latitude_deg": 90.0})
    r, v = frames.circular_orbit_state(orb, m.gm_m3ps2, m.equatorial_radius_m)
    i = math.radians(orb.inclination_deg)
    a = np.linalg.norm(r)
    # u = 90 deg: 90 deg past the ascending node (which is along +y for RAAN 90 deg)
    np.testing.assert_allclose(r / a, [-math.cos(i), 0.0, math.sin(i)], atol=1e-15)
    np.testing.assert_allclose(v / np.linalg.norm(v), [0.0, -1.0, 0.0], atol=1e-15)


def test_lvlh_axes_follow_eq_29(scenario):
    m = scenario.mars
    r, v = frames.circular_orbit_state(scenario.orbit, m.gm_m3ps2, m.equatorial_radius_m)
    R = frames.lvlh_dcm(r, v)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(R[:, 2], -r / np.linalg.norm(r), atol=1e-15)  # z: R-bar
    h = np.cross(r, v)
    np.testing.assert_allclose(R[:, 1], -h / np.linalg.norm(h), atol=1e-15)  # y: -H-bar
    np.testing.assert_allclose(R[:, 0], v / np.linalg.norm(v), atol=1e-15)  # x: V-bar (circular)
    q = frames.q_inertial_lvlh(r, v)
    np.testing.assert_allclose(rotations.dcm(q), R, atol=1e-15)
    w = frames.lvlh_angular_velocity(r, v)
    n = mean_motion(m.gm_m3ps2, np.linalg.norm(r))
    np.testing.assert_allclose(w, [0.0, -n, 0.0], rtol=1e-14, atol=0)


def test_relative_state_round_trip_and_rotating_velocity(scenario):
    m = scenario.mars
    r_t, v_t = frames.circular_orbit_state(scenario.orbit, m.gm_m3ps2, m.equatorial_radius_m)
    rng = np.random.default_rng(3)
    r_rel = rng.normal(size=3) * 20
    v_rel = rng.normal(size=3) * 0.02
    r_c, v_c = frames.lvlh_to_inertial(r_t, v_t, r_rel, v_rel)
    r2, v2 = frames.inertial_to_lvlh(r_t, v_t, r_c, v_c)
    np.testing.assert_allclose(r2, r_rel, atol=1e-9)  # 1e-9 m: the ULP of |r_c| ~ 3.9e6 m is 5e-10 m
    np.testing.assert_allclose(v2, v_rel, atol=1e-11)
    # a point fixed in LVLH (v_rel = 0) moves inertially with ω × r
    r_c, v_c = frames.lvlh_to_inertial(r_t, v_t, np.array([-20.0, 0, 0]), np.zeros(3))
    R = frames.lvlh_dcm(r_t, v_t)
    n = mean_motion(m.gm_m3ps2, np.linalg.norm(r_t))
    expected = R @ np.cross([0.0, -n, 0.0], [-20.0, 0, 0])  # (0, 0, -20 n) in LVLH
    np.testing.assert_allclose(v_c - v_t, expected, atol=1e-12)


def test_errors_name_the_problem():
    with pytest.raises(ValueError, match="no orbital plane"):
        frames.lvlh_dcm(np.array([1.0, 0, 0]), np.array([2.0, 0, 0]))
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        frames.lvlh_dcm(np.zeros(2), np.zeros(3))
    with pytest.raises(ValueError, match="positive"):
        mean_motion(-1.0, 1.0)
