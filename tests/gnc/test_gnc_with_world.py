"""The GNC chain on the project's dynamics (msr_dynamics_node.world.World), fault-free scenario.

Measured when written (seed 1): at capture position error ≈ 0.2 mm per axis, closing
speed 1.008 cm/s, attitude error 0.006 deg; ≤ 0.7 mm and ≤ 0.032 deg over the approach.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from msr_common import rotations
from msr_common.scenario import load_scenario
from msr_gnc_node.gnc import Gnc
from msr_gnc_node.nav_model import NavModel

world = pytest.importorskip("msr_dynamics_node.world")

FAULT_FREE = Path(__file__).resolve().parents[2] / "scenarios" / "fault_free.yaml"


def test_fault_free_approach_on_the_world_dynamics() -> None:
    s = load_scenario(FAULT_FREE)
    w, nav, gnc = world.World.from_scenario(s), NavModel.from_scenario(s), Gnc.from_scenario(s)
    t_cap = gnc.guidance.capture_time_s
    worst_pos, worst_att, at_capture = np.zeros(3), 0.0, None
    for _ in range(s.n_steps):
        truth = w.truth()
        cmd = gnc.step(nav.sample(truth))
        w.apply(cmd)
        w.advance()
        p_ref, _, _ = gnc.guidance.reference(truth.t_s)
        if truth.t_s > 20.0:
            worst_att = max(worst_att, rotations.angle_between(truth.q_lvlh_body, np.array([0.0, 0.0, 0.0, 1.0])))
        if 60.0 < truth.t_s < t_cap:
            worst_pos = np.maximum(worst_pos, np.abs(truth.position_lvlh_m - p_ref))
            at_capture = truth
    assert at_capture is not None and at_capture.t_s > t_cap - 0.1
    assert np.abs(at_capture.position_lvlh_m - [-1.0, 0.0, 0.0]).max() < 3e-3
    assert at_capture.velocity_lvlh_mps[0] == pytest.approx(0.01, abs=5e-4)
    assert np.abs(at_capture.velocity_lvlh_mps[1:]).max() < 5e-4
    assert worst_pos.max() < 3e-3
    assert np.rad2deg(worst_att) < 0.05
