"""The reference scenarios still give the stored numbers: compiled cores changed the speed, not the model.

``tests/data/reference_numbers.json`` was written by ``tools/reference_numbers.py`` with the CPython/numpy cores
that preceded the compiled ones (commit 76eb768). The FDI verdicts and times must be equal; the trajectory may
differ only by floating-point reordering (see :data:`POSITION_TOL_M`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from msr_common.scenario import load_scenario
from msr_fdi_node.schemes import scheme_from_scenario
from msr_orchestrator.studies.fast_path import fly, replay_fdi

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = json.loads((ROOT / "tests" / "data" / "reference_numbers.json").read_text())

EXACT = (
    "detected", "detection_time_s", "isolation_time_s", "isolated_thruster", "correct", "false_alarm",
    "detection_late", "isolation_late", "detected_by", "fault_kind", "kind_correct", "kind_time_s",
    "threshold", "statistic_threshold", "fault_free_s",
)  # fmt: skip
"""Verdicts and times: stamps are whole nanoseconds and verdicts discrete, so these are equal or wrong."""
ESTIMATES = ("magnitude", "magnitude_error", "onset_error_s", "max_fault_free_norm", "max_fault_free_statistic")
ESTIMATE_RTOL = 1e-6
"""Estimates are continuous functions of the residuals; a relative 1e-6 is far above reordering (~1e-13
after a run's worth of recursions) and far below any change of the model (a 1 mm LIDAR noise is ~10 %)."""

POSITION_TOL_M = 1e-6
"""Truth position agreement, m. Rounding differences (~1e-16 relative per operation) enter the loop at the
NAV noise level's fraction 1e-13 and the closed loop damps them; only a pulse decided differently (an on-time
rounded the other way) could move the chaser by more: one minimum impulse bit (22 N x 15 ms on 2000 kg, 1.7e-4 m/s)
drifts 1.7e-2 m in 100 s, so 1 µm separates reordering from a changed decision by four decades."""
ATTITUDE_TOL_DEG = 1e-6
"""Attitude error agreement, deg, by the same argument."""


@pytest.fixture(scope="module", params=sorted(REFERENCE))
def reference_run(request: pytest.FixtureRequest) -> tuple[dict, object, object]:
    name = request.param
    scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
    flight = fly(scenario)
    return REFERENCE[name], flight, replay_fdi(flight, scheme_from_scenario(scenario))


def test_fdi_verdicts_and_times_are_the_stored_ones(reference_run) -> None:
    stored, _, run = reference_run
    result = run.fdi_result().as_dict()
    for key in EXACT:
        assert result[key] == stored["fdi"][key], (key, result[key], stored["fdi"][key])
    for key in ESTIMATES:
        if stored["fdi"][key] is None:
            assert result[key] is None, key
        else:
            assert result[key] == pytest.approx(stored["fdi"][key], rel=ESTIMATE_RTOL), key


def test_trajectory_agrees_with_the_stored_one_to_rounding(reference_run) -> None:
    stored, flight, run = reference_run
    every = round(50.0 / flight.scenario.time.control_period_s)
    assert np.array_equal(flight.t_s[::every], stored["t_s"])
    position_error = np.abs(flight.position_lvlh_m[::every] - np.array(stored["position_lvlh_m"])).max()
    assert position_error <= POSITION_TOL_M, position_error
    velocity_error = np.abs(flight.velocity_lvlh_mps[::every] - np.array(stored["velocity_lvlh_mps"])).max()
    assert velocity_error <= POSITION_TOL_M / 100.0, velocity_error  # 100 s for a velocity error to move 1 µm
    attitude_error = np.abs(flight.attitude_error_deg[::every] - np.array(stored["attitude_error_deg"])).max()
    assert attitude_error <= ATTITUDE_TOL_DEG, attitude_error
    open_time = float(flight.open_rates.sum() * flight.scenario.time.control_period_s)
    assert open_time == pytest.approx(stored["open_time_s"], rel=1e-9)  # every pulse decided as before
    norms = run.trace.residual_norm[::every]
    assert np.allclose(norms, stored["residual_norm_m"], rtol=ESTIMATE_RTOL, atol=1e-12, equal_nan=True)
