"""Closed loop on a simple plant (tests/gnc/gnc_plant.py) with the fault-free reference scenario.

The plant is the discrete CW model plus rigid-body attitude, driven by the thrust of the
command of the previous period (one period of delay), either from the commanded open rates
or from the modulated on-times. Figures measured when the test was written (seed 1):
at capture (t = 1317 s) position error ≈ 0.2 mm per axis, closing speed 1.00 cm/s
within 0.1 mm/s, attitude error ≤ 0.03 deg over the approach.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gnc_plant import SimplePlant

from msr_common import rotations
from msr_common.samples import NavSample
from msr_common.scenario import load_scenario
from msr_gnc_node.gnc import Gnc
from msr_gnc_node.nav_model import NavModel

FAULT_FREE = Path(__file__).resolve().parents[2] / "scenarios" / "fault_free.yaml"
IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


def _run(use_on_times: bool, n_steps: int | None = None) -> dict[str, np.ndarray]:
    s = load_scenario(FAULT_FREE)
    plant, nav, gnc = SimplePlant(s, use_on_times=use_on_times), NavModel.from_scenario(s), Gnc.from_scenario(s)
    n_steps = n_steps or s.n_steps
    t, pos, vel, att, rates = [], [], [], [], []
    for _ in range(n_steps):
        truth = plant.truth()
        cmd = gnc.step(nav.sample(truth))
        assert cmd.t_s == truth.t_s
        t.append(truth.t_s)
        pos.append(truth.position_lvlh_m)
        vel.append(truth.velocity_lvlh_mps)
        att.append(rotations.angle_between(truth.q_lvlh_body, IDENTITY))
        rates.append(cmd.open_rates)
        plant.advance(cmd)
    return {
        "t": np.array(t),
        "pos": np.array(pos),
        "vel": np.array(vel),
        "att_deg": np.rad2deg(np.array(att)),
        "rates": np.array(rates),
        "capture_time_s": np.array(gnc.guidance.capture_time_s),
    }


@pytest.mark.parametrize("use_on_times", [False, True], ids=["open-rates", "modulated-on-times"])
def test_fault_free_approach_reaches_capture(use_on_times: bool) -> None:
    r = _run(use_on_times)
    t_cap = float(r["capture_time_s"])
    assert t_cap == pytest.approx(1316.98, abs=0.01)
    i_cap = int(np.searchsorted(r["t"], t_cap))  # first step at or after capture
    i_before = i_cap - 1
    cap = np.array([-1.0, 0.0, 0.0])
    # the chaser is at the capture point when the reference gets there (it moves 1 mm per step)
    assert np.abs(r["pos"][i_before] - cap).max() < 3e-3
    assert np.abs(r["pos"][i_before, 1:]).max() < 1e-3
    # closing speed at capture: 1 cm/s along +x, no lateral drift
    assert r["vel"][i_before, 0] == pytest.approx(0.01, abs=3e-4)
    assert np.abs(r["vel"][i_before, 1:]).max() < 5e-4
    # the corridor over the approach, after the first minute
    approach = (r["t"] > 60.0) & (r["t"] < t_cap)
    t_a = r["t"][approach]
    ref_x = -20.0 + (0.02 / (0.01 / 19.0)) * (1.0 - np.exp(-(0.01 / 19.0) * t_a))
    assert np.abs(r["pos"][approach, 0] - ref_x).max() < 3e-3
    assert np.abs(r["pos"][approach, 1:]).max() < 2e-3
    assert r["att_deg"][r["t"] > 20.0].max() < 0.05
    # the allocation stays far from saturation in the fault-free case
    assert r["rates"].max() < 0.5 and r["rates"].min() >= 0.0


def test_gnc_is_deterministic_and_coasts_on_invalid_nav() -> None:
    s = load_scenario(FAULT_FREE)
    a, b = _run(True, 300), _run(True, 300)
    assert np.array_equal(a["rates"], b["rates"]) and np.array_equal(a["pos"], b["pos"])
    gnc = Gnc.from_scenario(s)
    nav = NavSample(
        t_s=0.0,
        measurement_t_s=-0.1,
        lidar_position_m=np.zeros(3),
        q_chaser=IDENTITY,
        q_target=IDENTITY,
        valid=False,
    )
    cmd = gnc.step(nav)
    assert cmd.t_s == 0.0 and not cmd.open_rates.any() and not cmd.on_times_s.any()
    assert not cmd.force_body_n.any() and not cmd.torque_body_nm.any()
    assert abs(cmd.delay_s - s.thrusters.delay.nominal_s) < s.thrusters.delay.variation_bound_s
    with pytest.raises(ValueError, match="does not follow"):
        gnc.step(nav)
