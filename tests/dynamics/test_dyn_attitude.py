"""Rigid-body attitude: torque-free invariants and a constant torque about a principal axis.

Tolerances: RK4 with h = 0.01 s at |ω| <= 0.07 rad/s has a local error of order (|ω| h)^5
~ 1e-16, so over 10,000 steps the invariants drift by rounding only (random walk of about
sqrt(10^4) · 1e-16 ~ 1e-14); the test holds them to 1e-11 relative.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from msr_common import rotations
from msr_common.samples import CommandSample
from msr_common.scenario import load_scenario
from msr_dynamics_node.pulses import idle_command
from msr_dynamics_node.world import World

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def invariants(world, inertia):
    st = world.inertial_state()
    w = st.rate_body_radps
    h_inertial = rotations.dcm(st.q_inertial_body) @ (inertia * w)
    return h_inertial, 0.5 * w @ (inertia * w)


@pytest.mark.parametrize("inertia", [[1500.0, 1800.0, 1800.0], [1500.0, 1800.0, 2100.0]])
def test_torque_free_motion_conserves_momentum_and_energy(inertia):
    s = load_scenario(
        SCENARIOS / "fault_free.yaml",
        overrides=[
            f"chaser.inertia_kgm2={inertia}",
            "chaser.initial.rate_body_radps=[0.05, -0.03, 0.02]",
            "chaser.initial.attitude_error_deg=[10.0, -5.0, 20.0]",
        ],
    )
    inertia_v = np.array(inertia)
    w = World.from_scenario(s, gravity_gradient=False)
    h0, e0 = invariants(w, inertia_v)
    w0 = w.inertial_state().rate_body_radps
    for _ in range(1000):  # 100 s
        w.apply(idle_command(w.t_s))
        w.advance()
    h1, e1 = invariants(w, inertia_v)
    dh = np.linalg.norm(h1 - h0) / np.linalg.norm(h0)
    de = abs(e1 - e0) / e0
    print(f"torque-free, I={inertia}: |ΔH|/|H| = {dh:.1e}, ΔT/T = {de:.1e} over 100 s")
    assert dh < 1e-11
    assert de < 1e-11
    # the body rate did move (precession/nutation), so the invariants were exercised
    assert np.linalg.norm(w.inertial_state().rate_body_radps - w0) > 1e-3


def test_constant_torque_about_a_principal_axis_gives_linear_rate():
    s = load_scenario(SCENARIOS / "fault_free.yaml")
    w = World.from_scenario(s, gravity_gradient=False)
    thrust = s.thrusters.thrust_n
    # thrusters 1 and 5 fire opposite along parallel lines 2.5 m apart in x: a pure -y couple
    torque_y = -thrust * 2.5 * 0.819152
    Iy = s.chaser.inertia_kgm2[1]
    on = np.zeros(8)
    on[[0, 4]] = 0.1  # full period every period: constant torque after the first ramp
    delay, rise = 0.1, 0.005
    wy0 = w.inertial_state().rate_body_radps[1]  # LVLH-aligned start: the orbit rate about body y
    for _ in range(20):  # 2 s
        cmd = CommandSample(w.t_s, on / 0.1, on.copy(), delay, np.full(8, rise), np.zeros(3), np.zeros(3))
        w.apply(cmd)
        w.advance()
        rate = w.inertial_state().rate_body_radps
        if w.t_s >= delay + rise:
            expected = wy0 + torque_y * (w.t_s - delay - rise / 2) / Iy  # ω = ω0 + τ t_eff / I
            assert rate[1] == pytest.approx(expected, rel=1e-12)
        assert abs(rate[0]) < 1e-15 and abs(rate[2]) < 1e-15
    assert rate[1] == pytest.approx(wy0 + torque_y * 1.8975 / Iy, rel=1e-12)
    # the couple has no net force: the relative velocity keeps its free-motion value
    free = World.from_scenario(s, gravity_gradient=False)
    for _ in range(20):
        free.apply(idle_command(free.t_s))
        free.advance()
    np.testing.assert_allclose(w.truth().velocity_lvlh_mps, free.truth().velocity_lvlh_mps, atol=1e-12)
