"""Gnc.step (one compiled call) is the chain of its stages' own methods, bit for bit.

The reference below is the chain written with the stages' public methods (estimators, guidance,
controller, allocator, modulator), as Gnc.step composes them, with its products (msr_gnc_node.small_linalg);
it checks that the compiled step hands every stage its own settings and state.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gnc_plant import SimplePlant

from msr_common import rotations
from msr_common.samples import CommandSample, NavSample
from msr_common.scenario import load_scenario
from msr_gnc_node.gnc import Gnc
from msr_gnc_node.nav_model import NavModel
from msr_gnc_node.small_linalg import matvec

FAULT_FREE = Path(__file__).resolve().parents[2] / "scenarios" / "fault_free.yaml"


def _chained(gnc: Gnc, nav: NavSample) -> tuple[CommandSample, tuple[np.ndarray, ...]]:
    """The command of ``nav`` (valid) from the stages' methods, and the estimate behind it."""
    ts = gnc.ts
    k, km = round(nav.t_s / ts), round(nav.measurement_t_s / ts)
    z = -nav.lidar_position_m
    q_meas = rotations.relative(nav.q_target, nav.q_chaser)
    if not gnc.translation.initialized:
        _, v0, _ = gnc.guidance.reference(nav.measurement_t_s)
        gnc.translation.initialize(km, z, v0)
        gnc.attitude.initialize(km, q_meas, np.zeros(3))
    else:
        gnc.translation.update(km, z)
        gnc.attitude.update(km, q_meas)
    p, v = gnc.translation.predict_to(k)
    q, w = gnc.attitude.predict_to(k)
    ref = gnc.guidance.reference(nav.t_s)
    force, torque = gnc.controller.wrench(p, v, q, w, ref, gnc.guidance.attitude_reference(nav.t_s))
    cmd = gnc.modulator.command(nav.t_s, gnc.allocator.allocate(force, torque), force, torque)
    delivered = gnc.allocator.wrench(cmd.on_times_s / ts)
    j = k + gnc.input_delay_steps
    gnc.translation.record_input(j, matvec(rotations.dcm(q), delivered[:3]) / gnc.controller.mass_kg)
    gnc.attitude.record_input(j, delivered[3:] / gnc.controller.inertia)
    return cmd, (p, v, q, w, ref[0], ref[1])


KICKED = ["chaser.initial.velocity_lvlh_mps=[0.2, -0.3, 0.1]", "chaser.initial.rate_body_radps=[0.02, -0.03, 0.01]"]
"""Start-up errors that drive the controller into its saturation for a while."""


@pytest.mark.parametrize("kicked", [False, True], ids=["nominal", "saturating"])
def test_step_equals_the_chain_of_its_stages(kicked: bool) -> None:
    s = load_scenario(FAULT_FREE, overrides=["nav.latency_s=0.3", *(KICKED if kicked else [])])
    plant, nav = SimplePlant(s), NavModel.from_scenario(s)
    compiled, chained = Gnc.from_scenario(s), Gnc.from_scenario(s)
    n_valid = n_saturated = 0
    for _ in range(400):
        sample = nav.sample(plant.truth())
        cmd = compiled.step(sample)
        if sample.valid:
            ref, est = _chained(chained, sample)
            e = compiled.estimate
            assert e is not None and e.t_s == sample.t_s
            got = (e.position_lvlh_m, e.velocity_lvlh_mps, e.q_lvlh_body, e.rate_rel_body_radps)
            for a, b in zip((*got, e.position_ref_lvlh_m, e.velocity_ref_lvlh_mps), est, strict=True):
                np.testing.assert_array_equal(a, b)
            n_valid += 1
        else:
            ref = chained.coast(sample.t_s)
        assert cmd.t_s == ref.t_s and cmd.delay_s == ref.delay_s
        for field in ("open_rates", "on_times_s", "rise_times_s", "force_body_n", "torque_body_nm"):
            np.testing.assert_array_equal(getattr(cmd, field), getattr(ref, field))
        assert compiled.controller.last_scale == chained.controller.last_scale
        n_saturated += compiled.controller.last_scale != (1.0, 1.0)
        plant.advance(cmd)
    assert n_valid == 397
    assert (n_saturated > 20) == kicked
