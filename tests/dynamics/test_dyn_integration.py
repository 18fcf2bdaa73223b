"""Fixed-step World against scipy's DOP853 (rtol 1e-12) on the full perturbed model.

Model: two-body + J2 + drag + SRP on both bodies (drag and SRP scaled up 1e4 and 1e3 so
that they are well above the tolerances), gravity-gradient torque, a triaxial chaser with an
initial attitude error and rates, 10 s of thrusting, then 290 s of coasting. The reference
integrates :class:`oracles.ReferenceModel` (numpy, absolute
inertial states) from one thrust discontinuity to the next. Pulse edges fall on substep
boundaries here (rise time 0, delay and on-times whole multiples of the 0.01 s step), so
the held substep mean is the exact thrust and any difference is integration error.

Tolerances: the RK4 truncation error at h = 0.01 s is negligible for the orbit ((n h)^5 ~
1e-25 relative per step). The burn leaves the chaser tumbling at |ω| ≈ 0.3 rad/s, where the
global attitude error is of order t |ω| (|ω| h)^4 / 120 ≈ 6e-11 rad over 300 s, so the
attitude is held to 1e-10 rad (measured 3e-11). DOP853 at rtol 1e-12 on absolute positions
of 3.9e6 m could leave up to ~4e-6 m per body, but both bodies take the same steps and
their errors are common, so the relative position is held to 1e-7 m (measured 5e-9 m), the
relative velocity to 1e-10 m/s (measured 4e-12), the rate to 1e-12 rad/s (measured 7e-14)
and the target position to 1e-6 m (measured 9e-9). The effects being checked are far
larger (each switched off in turn, final relative position change): drag 2.2 m, SRP
0.47 m, J2 5.8 mm; the gravity-gradient torque changes the final rate by 4e-5 rad/s.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
from oracles import ReferenceModel, absolute_state, open_fraction
from scipy.integrate import solve_ivp

from msr_common import rotations
from msr_common.samples import CommandSample
from msr_common.scenario import load_scenario
from msr_dynamics_node import frames
from msr_dynamics_node.pulses import PulseTrain, idle_command
from msr_dynamics_node.thrusters import ThrusterGeometry
from msr_dynamics_node.world import World

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
TS = 0.1
FIRING_PERIODS = 100
TOTAL_PERIODS = 3000
ON = np.array([0.1, 0.0, 0.03, 0.0, 0.1, 0.05, 0.0, 0.02])


def test_world_matches_solve_ivp_on_full_perturbed_model():
    s = load_scenario(
        SCENARIOS / "fault_free.yaml",
        overrides=[
            "mars.atmosphere.reference_density_kgpm3=1.0e-9",
            "mars.solar_pressure_npm2=1.96e-3",
            "chaser.inertia_kgm2=[1500.0, 1800.0, 2100.0]",
            "chaser.initial.attitude_error_deg=[3.0, -2.0, 5.0]",
            "chaser.initial.rate_body_radps=[0.002, -0.001, 0.003]",
            "chaser.initial.velocity_lvlh_mps=[0.02, 0.001, -0.002]",
        ],
    )
    world = World.from_scenario(s)
    y0 = absolute_state(world)
    commands = []
    for k in range(TOTAL_PERIODS):
        t = k * TS
        c = (
            CommandSample(t, ON / TS, ON.copy(), 0.1, np.zeros(8), np.zeros(3), np.zeros(3))
            if k < FIRING_PERIODS
            else idle_command(t)
        )
        commands.append(c)
        world.apply(c)
        world.advance()
    got = absolute_state(world)

    # reference: piecewise-constant thrust between the pulse edges
    train = PulseTrain.from_commands(commands[:FIRING_PERIODS])
    edges = np.unique(
        np.round(
            np.concatenate(([0.0, TOTAL_PERIODS * TS], train.start_s.ravel(), (train.start_s + train.on_s).ravel())), 12
        )
    )
    ft = ThrusterGeometry.of(s.thrusters).force_torque_matrix()
    model = ReferenceModel(s)
    y = y0
    for a, b in itertools.pairwise(edges):
        load = ft @ open_fraction(train, 0.5 * (a + b))
        sol = solve_ivp(
            lambda _t, yy, load=load: model.derivative(yy, load[:3], load[3:]),
            (a, b),
            y,
            method="DOP853",
            rtol=1e-12,
            atol=1e-12,
        )
        assert sol.success, sol.message
        y = sol.y[:, -1]
    ref = y

    d_pos = np.linalg.norm((got[6:9] - got[0:3]) - (ref[6:9] - ref[0:3]))
    d_vel = np.linalg.norm((got[9:12] - got[3:6]) - (ref[9:12] - ref[3:6]))
    d_att = np.linalg.norm(rotations.error_vector(ref[12:16], got[12:16]))
    d_rate = np.linalg.norm(got[16:19] - ref[16:19])
    d_tgt = np.linalg.norm(got[0:3] - ref[0:3])
    r_rel, _ = frames.inertial_to_lvlh(ref[0:3], ref[3:6], ref[6:9], ref[9:12])
    print(
        f"vs solve_ivp after {TOTAL_PERIODS * TS:.0f} s: rel. position {d_pos:.2e} m, rel. velocity {d_vel:.2e} m/s, "
        f"attitude {d_att:.2e} rad, rate {d_rate:.2e} rad/s, target position {d_tgt:.2e} m; r_rel={r_rel}"
    )
    assert d_pos < 1e-7
    assert d_vel < 1e-10
    assert d_att < 1e-10
    assert d_rate < 1e-12
    assert d_tgt < 1e-6
