"""A flight's ``capture`` and ``safety``: hand-made trajectories on which each measure passes and fails, and
what they give on the fault-free and stuck-open reference flights (fast path).

The geometry is the reference approach's: from 20 m behind the target on V-bar (LVLH -x) to the capture
point 1 m behind it, so the approach axis is +x and the corridor's axis -x, its apex the target.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from msr_common.dispersions import drawn_dispersions
from msr_common.mission_geometry import corridor_excess
from msr_common.scenario import Mission, ScenarioError, load_scenario
from msr_orchestrator.outcomes import G0_MPS2, capture_outcome, outcomes, safety_outcome
from msr_orchestrator.studies.fast_path import fly

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
CAPTURE = np.array([-1.0, 0.0, 0.0])
APPROACH = np.array([1.0, 0.0, 0.0])
PLANNED_S = 1900.0
MISSION = Mission(capture_axial_tolerance_m=0.105)
"""The defaults, with an axial tolerance off the 0.01 m grid of the trajectories below (no sample on the edge)."""
T = np.arange(2001.0)
"""One sample a second, s."""


def _approach(speed_mps: float, stop_x_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Straight along +x from x = -20 m at ``speed_mps``, held at ``stop_x_m`` once there: (K+1, 3) each."""
    x = np.minimum(-20.0 + speed_mps * T, stop_x_m)
    position = np.zeros((T.size, 3))
    position[:, 0] = x
    velocity = np.zeros((T.size, 3))
    velocity[:, 0] = np.where(x < stop_x_m, speed_mps, 0.0)
    return position, velocity


def _measure(position: np.ndarray, velocity: np.ndarray, attitude_deg: np.ndarray | None = None) -> tuple:
    attitude = np.zeros(T.size) if attitude_deg is None else attitude_deg
    capture = capture_outcome(T, position, velocity, attitude, CAPTURE, APPROACH, PLANNED_S, MISSION)
    return capture, safety_outcome(T, position, capture, -APPROACH, MISSION, None, 2000.0, 290.0)


def test_a_straight_approach_inside_the_corridor_captures_at_the_first_sample_inside_the_box() -> None:
    capture, safety = _measure(*_approach(0.01, -1.0))
    # x = -20 + 0.01 t reaches -1.1 (0.1 m short, inside 0.105) at t = 1890 s
    assert capture["achieved"] and capture["time_s"] == 1890.0 == capture["errors_at_s"]
    assert capture["axial_error_m"] == pytest.approx(-0.1, abs=1e-12)
    assert capture["lateral_error_m"] == 0.0 and capture["velocity_error_mps"] == 0.01
    assert not safety["corridor_left"] and safety["corridor_left_s"] is None
    assert safety["corridor_excess_max_deg"] == 0.0 == safety["corridor_excess_max_m"]
    # measured up to the capture instant only: the chaser is then 1.1 m from the target
    assert safety["closest_approach_m"] == pytest.approx(1.1, abs=1e-12) and not safety["keep_out_violated"]
    assert safety["time_lost_s"] == -10.0 and safety["cam_triggered"] is False
    assert safety["delta_v_mps"] is None and safety["propellant_kg"] is None


def test_an_approach_that_leaves_the_cone_gives_the_angle_and_distance_beyond_it() -> None:
    position, velocity = _approach(0.01, -1.0)
    # at t = 500 s the chaser is 10 m from the target, 15 deg off the corridor's axis: 5 deg outside
    angle = math.radians(15.0)
    position[500] = [-10.0 * math.cos(angle), 0.0, 10.0 * math.sin(angle)]
    _, safety = _measure(position, velocity)
    assert safety["corridor_left"] and safety["corridor_left_s"] == 500.0
    assert safety["corridor_excess_max_deg"] == pytest.approx(5.0, abs=1e-9)
    assert safety["corridor_excess_max_m"] == pytest.approx(10.0 * math.sin(math.radians(5.0)), abs=1e-9)


def test_the_distance_beyond_the_cone_is_the_range_once_the_apex_is_nearest() -> None:
    # beyond the target (+x): 180 deg off the axis, 170 beyond the cone; then 135 deg off it, 125 beyond
    excess_deg, excess_m = corridor_excess(np.array([[2.0, 0.0, 0.0], [1.0, 1.0, 0.0]]), -APPROACH, 10.0)
    np.testing.assert_allclose(excess_deg, [170.0, 125.0], atol=1e-12)
    np.testing.assert_allclose(excess_m, [2.0, math.sqrt(2.0)], atol=1e-12)


def test_an_approach_that_stops_short_of_the_box_is_not_captured_and_gives_its_error_at_the_planned_time() -> None:
    capture, safety = _measure(*_approach(0.01, -1.3))
    assert not capture["achieved"] and capture["time_s"] is None and capture["errors_at_s"] == PLANNED_S
    assert capture["axial_error_m"] == pytest.approx(-0.3, abs=1e-12)
    assert capture["position_error_m"] == pytest.approx(0.3, abs=1e-12)
    assert safety["time_lost_s"] is None
    # without a capture every sample counts: the closest is where the chaser stopped
    assert safety["closest_approach_m"] == pytest.approx(1.3, abs=1e-12)


def test_a_lateral_offset_beyond_the_tolerance_is_not_captured() -> None:
    position, velocity = _approach(0.01, -1.0)
    position[:, 1] = 0.12  # 2 cm beyond the 0.1 m lateral tolerance, well inside the corridor
    capture, safety = _measure(position, velocity)
    assert not capture["achieved"] and capture["lateral_error_m"] == pytest.approx(0.12, abs=1e-12)
    assert not safety["corridor_left"]


def test_an_approach_too_fast_through_the_capture_point_is_not_captured() -> None:
    # 0.05 m/s, more than the 0.02 m/s tolerance, from x = -20 m at t = 1520 s: at the capture point at 1900 s
    x = -20.0 + 0.05 * (T - 1520.0)
    position = np.zeros((T.size, 3))
    position[:, 0] = np.clip(x, -20.0, None)
    velocity = np.zeros((T.size, 3))
    velocity[:, 0] = 0.05
    capture, _ = _measure(position, velocity)
    assert not capture["achieved"] and capture["errors_at_s"] == PLANNED_S
    assert capture["position_error_m"] == pytest.approx(0.0, abs=1e-12)
    assert capture["velocity_error_mps"] == 0.05


def test_an_attitude_error_beyond_the_tolerance_is_not_captured() -> None:
    position, velocity = _approach(0.01, -1.0)
    capture, _ = _measure(position, velocity, np.full(T.size, 6.0))
    assert not capture["achieved"] and capture["attitude_error_deg"] == 6.0


def test_entering_the_keep_out_sphere_before_capture_is_a_violation_and_after_it_is_not() -> None:
    position, velocity = _approach(0.01, -1.0)
    position[300] = [-0.3, 0.0, 0.0]  # 0.3 m from the target, inside the 0.5 m sphere, before the capture
    _, safety = _measure(position, velocity)
    assert safety["closest_approach_m"] == pytest.approx(0.3, abs=1e-12) and safety["keep_out_violated"]
    position, velocity = _approach(0.01, -1.0)
    position[1950] = [-0.3, 0.0, 0.0]  # after the capture at 1890 s
    _, safety = _measure(position, velocity)
    assert safety["closest_approach_m"] == pytest.approx(1.1, abs=1e-12) and not safety["keep_out_violated"]


def test_delta_v_and_propellant_of_a_known_impulse() -> None:
    position, velocity = _approach(0.01, -1.0)
    capture = capture_outcome(T, position, velocity, np.zeros(T.size), CAPTURE, APPROACH, PLANNED_S, MISSION)
    impulse = np.zeros((T.size - 1, 8))
    impulse[10, 2] = 1.1  # 22 N half open for 0.1 s
    impulse[11, 6] = 1.1  # the opposite push: the net velocity change is zero, the Δv spent is not
    safety = safety_outcome(T, position, capture, -APPROACH, MISSION, impulse, 2000.0, 290.0)
    assert safety["delta_v_mps"] == pytest.approx(2.2 / 2000.0, rel=1e-15)
    assert safety["propellant_kg"] == pytest.approx(2.2 / (290.0 * G0_MPS2), rel=1e-15)


def test_a_dispersed_run_spends_its_flown_thrust_on_its_flown_mass() -> None:
    scenario = load_scenario(SCENARIOS / "fault_free.yaml", ["dispersions=dispersions/realistic.yaml"], seed=3)
    drawn = drawn_dispersions(scenario)
    assert drawn is not None
    n = 11
    t = np.arange(n) * 0.1
    position = np.tile([-20.0, 0.0, 0.0], (n, 1))
    delivered = np.zeros((n - 1, 8))
    delivered[4] = 0.25  # every thruster a quarter open over one period
    _, safety = outcomes(scenario, t, position, np.zeros((n, 3)), np.zeros(n), delivered)
    thrust = 22.0 * (1.0 + np.array(drawn.thrust_fraction))
    mass = 2000.0 * (1.0 + drawn.mass_fraction)
    assert safety["delta_v_mps"] == pytest.approx(np.sum(thrust * 0.25 * 0.1) / mass, rel=1e-12)
    assert safety["propellant_kg"] == pytest.approx(np.sum(thrust * 0.25 * 0.1) / (290.0 * G0_MPS2), rel=1e-12)
    _, undelivered = outcomes(scenario, t, position, np.zeros((n, 3)), np.zeros(n))
    assert undelivered["delta_v_mps"] is None


def test_branch_b_spends_its_nominal_thrust_beside_branch_a_s_flown_one() -> None:
    scenario = load_scenario(
        SCENARIOS / "fault_free.yaml", ["dispersions=dispersions/realistic.yaml", "thrusters.branch_b={}"], seed=3
    )
    drawn = drawn_dispersions(scenario)
    assert drawn is not None
    n = 11
    t = np.arange(n) * 0.1
    position = np.tile([-20.0, 0.0, 0.0], (n, 1))
    delivered = np.zeros((n - 1, 16))
    delivered[4, :8] = 0.25  # branch A a quarter open over one period
    delivered[6, 8:] = 0.5  # branch B half open over another
    _, safety = outcomes(scenario, t, position, np.zeros((n, 3)), np.zeros(n), delivered)
    impulse = np.sum(22.0 * (1.0 + np.array(drawn.thrust_fraction)) * 0.25 * 0.1) + 8 * 22.0 * 0.5 * 0.1
    mass = 2000.0 * (1.0 + drawn.mass_fraction)
    assert safety["delta_v_mps"] == pytest.approx(impulse / mass, rel=1e-12)
    assert safety["propellant_kg"] == pytest.approx(impulse / (290.0 * G0_MPS2), rel=1e-12)


def test_the_mission_section_has_defaults_and_refuses_out_of_range_values_by_name() -> None:
    scenario = load_scenario(SCENARIOS / "fault_free.yaml")
    assert scenario.mission == Mission() and scenario.mission.corridor_half_angle_deg == 10.0
    assert scenario.thrusters.specific_impulse_s == 290.0
    with pytest.raises(ScenarioError, match=r"mission\.corridor_half_angle_deg: Input should be less than 90"):
        load_scenario(SCENARIOS / "fault_free.yaml", ["mission.corridor_half_angle_deg=90"])
    with pytest.raises(ScenarioError, match=r"mission\.capture_speed_tolerance_mps: Input should be greater than 0"):
        load_scenario(SCENARIOS / "fault_free.yaml", ["mission.capture_speed_tolerance_mps=0"])
    with pytest.raises(ScenarioError, match=r"thrusters\.specific_impulse_s: Input should be greater than or equal"):
        load_scenario(SCENARIOS / "fault_free.yaml", ["thrusters.specific_impulse_s=5"])
    with pytest.raises(ScenarioError, match=r"mission\.keep_out_m: unknown field"):
        load_scenario(SCENARIOS / "fault_free.yaml", ["mission.keep_out_m=1"])


def test_the_fault_free_reference_captures_inside_the_box_on_time_and_inside_the_corridor() -> None:
    capture, safety = fly(load_scenario(SCENARIOS / "fault_free.yaml")).outcomes()
    # entering the box 0.1 m short of the capture point, at the instant the guidance's reference enters it
    assert capture["achieved"] and capture["time_s"] == 1307.1 == capture["planned_time_s"]
    assert safety["time_lost_s"] == 0.0
    assert capture["lateral_error_m"] < 1e-4 and capture["attitude_error_deg"] < 0.02
    assert capture["velocity_error_mps"] == pytest.approx(0.01008, abs=1e-5)  # half the 0.02 m/s tolerance
    assert not safety["corridor_left"] and not safety["keep_out_violated"]
    assert safety["closest_approach_m"] == pytest.approx(1.099, abs=1e-3)
    assert safety["delta_v_mps"] == pytest.approx(0.48543, rel=1e-5)
    assert safety["propellant_kg"] == pytest.approx(0.48543 * 2000.0 / (290.0 * G0_MPS2), rel=1e-5)


def test_the_stuck_open_reference_leaves_the_corridor_and_captures_late() -> None:
    capture, safety = fly(load_scenario(SCENARIOS / "stuck_open.yaml")).outcomes()
    # thruster 1 stuck open from 1200 s for 60 s: out of the 10 deg cone 10.4 s later, by up to 24.4 deg
    assert safety["corridor_left"] and safety["corridor_left_s"] == 1210.4
    assert safety["corridor_excess_max_deg"] == pytest.approx(24.43, abs=0.01)
    assert safety["corridor_excess_max_m"] == pytest.approx(4.720, abs=1e-3)
    assert capture["achieved"] and capture["time_s"] == 1377.6 and safety["time_lost_s"] == pytest.approx(70.5)
    assert safety["delta_v_mps"] == pytest.approx(4.8535, rel=1e-4)  # ten times the fault-free run's
    assert not safety["keep_out_violated"] and safety["cam_triggered"] is False
