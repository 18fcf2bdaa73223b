"""The reference flights on the in-process path: capture when fault-free, departure when stuck open."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from msr_common.scenario import load_scenario
from msr_orchestrator.studies.fast_path import Flight, fly

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


@pytest.fixture(scope="module")
def flights() -> dict[str, Flight]:
    return {name: fly(load_scenario(SCENARIOS / f"{name}.yaml")) for name in ("fault_free", "stuck_open")}


def test_fault_free_approach_reaches_the_capture_point(flights: dict[str, Flight]) -> None:
    f = flights["fault_free"]
    capture = np.array(f.scenario.guidance.capture_position_lvlh_m)
    k = int(np.searchsorted(f.t_s, 1317.5))  # the guidance's capture instant (closed form, 1317.6 s)
    error = np.linalg.norm(f.position_lvlh_m[k] - capture)
    closing = f.velocity_lvlh_mps[k, 0]
    assert error < 0.01, error  # measured 4.9 mm
    assert 0.009 < closing < 0.011, closing  # closing at the near speed of the profile, 1 cm/s
    assert f.attitude_error_deg.max() < 0.05  # measured 0.031 deg over the whole approach
    assert np.linalg.norm(f.position_lvlh_m[-1] - capture) < 0.02  # held there to the end (10.5 mm)


def test_a_stuck_open_thruster_departs_from_the_nominal_path(flights: dict[str, Flight]) -> None:
    nominal, faulty = flights["fault_free"], flights["stuck_open"]
    deviation = np.linalg.norm(faulty.position_lvlh_m - nominal.position_lvlh_m, axis=1)
    before = faulty.t_s < 1200.0
    assert deviation[before].max() == 0.0  # the same flight, noise included, until the onset
    assert deviation.max() > 5.0  # measured 10.3 m at 1277 s
    assert faulty.attitude_error_deg.max() > 10.0  # measured 24.6 deg
