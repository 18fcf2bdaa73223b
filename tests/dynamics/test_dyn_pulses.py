"""Pulse profile of a CommandSample and the exact impulse delivered by the World."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from oracles import open_fraction

from msr_common.samples import CommandSample
from msr_common.scenario import load_scenario
from msr_dynamics_node.pulses import PulseTrain, idle_command, mean_fractions
from msr_dynamics_node.thrusters import ThrusterFault
from msr_dynamics_node.world import World

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
TS = 0.1


def command(t, on, delay=0.1, rise=0.005):
    on = np.asarray(on, dtype=float)
    return CommandSample(
        t, on / TS, on, delay, np.broadcast_to(np.asarray(rise, float), (8,)).copy(), np.zeros(3), np.zeros(3)
    )


def test_single_pulse_shape():
    on = np.array([0.05, 0.0, 0.1, 0.003, 0.02, 0.05, 0.015, 0.08])
    rise = np.array([0.005, 0.005, 0.005, 0.005, 0.0, 0.004, 0.007, 0.003])
    train = PulseTrain.from_commands([command(2.0, on, delay=0.12, rise=rise)])
    s = 2.12
    i = 0  # on 0.05, rise 0.005
    assert open_fraction(train, s - 1e-9)[i] == 0.0
    assert open_fraction(train, s + 0.0025)[i] == pytest.approx(0.5, abs=1e-12)  # linear ramp
    assert open_fraction(train, s + 0.03)[i] == 1.0
    assert open_fraction(train, s + 0.05 + 0.001)[i] == pytest.approx(0.8, abs=1e-9)  # ramp-down starts at s + on
    assert open_fraction(train, s + 0.055 + 1e-9)[i] == 0.0
    # on-time shorter than the rise time: the ramp is cut short, peak on/rise, impulse still on
    assert open_fraction(train, s + 0.004)[3] == pytest.approx(0.003 / 0.005, abs=1e-12)
    # zero rise time: a rectangle
    assert open_fraction(train, s)[4] == 1.0
    assert open_fraction(train, s + 0.02)[4] == 0.0
    # the impulse (open time) of each pulse is its on-time, by quadrature of the profile
    t = np.linspace(2.0, 2.4, 400_001)
    f = open_fraction(train, t[::4])
    quad = np.trapezoid(f, t[::4], axis=0)
    np.testing.assert_allclose(quad, on, atol=2e-6)  # trapezoid over kinks and steps, h = 4e-6 s
    np.testing.assert_allclose(train.open_time(3.0), on, rtol=1e-13, atol=1e-17)


def test_mean_over_any_interval_matches_quadrature():
    rng = np.random.default_rng(11)
    cmds = [
        command(k * TS, rng.uniform(0, 0.1, 8), delay=rng.uniform(0.07, 0.13), rise=rng.uniform(0.003, 0.007, 8))
        for k in range(4)
    ]
    train = PulseTrain.from_commands(cmds)
    for t0, t1 in ((0.0, 0.1), (0.137, 0.2431), (0.05, 0.45), (0.3, 0.3007)):
        t = np.linspace(t0, t1, 20_001)
        f = open_fraction(train, t)
        quad = np.trapezoid(f, t, axis=0) / (t1 - t0)
        np.testing.assert_allclose(mean_fractions(cmds, t0, t1), quad, atol=1e-4 * 0.1 / (t1 - t0) + 1e-9)
    with pytest.raises(ValueError, match="empty"):
        mean_fractions(cmds, 0.2, 0.2)


def test_pulses_spill_into_the_next_period():
    s = load_scenario(SCENARIOS / "fault_free.yaml")
    w = World.from_scenario(s)
    on = np.array([0.05, 0, 0, 0, 0, 0, 0, 0.1])
    w.apply(command(0.0, on, delay=0.1, rise=0.0))
    w.advance()
    np.testing.assert_array_equal(w.delivered_fractions, 0.0)  # delay = Ts: nothing in its own period
    w.apply(idle_command(w.t_s))
    w.advance()
    np.testing.assert_allclose(w.delivered_fractions, on / TS, rtol=1e-12)
    w.apply(command(w.t_s, on, delay=0.13, rise=0.005))
    w.advance()
    np.testing.assert_array_equal(w.delivered_fractions, 0.0)
    w.apply(idle_command(w.t_s))
    w.advance()
    # pulse [0.33, 0.38] + 5 ms ramp (thr 1) within [0.3, 0.4); thr 8 [0.33, 0.435]: 0.065 s inside, less half a ramp
    np.testing.assert_allclose(w.delivered_fractions[[0, 7]], [0.5, (0.07 - 0.0025) / TS], rtol=1e-12)


@pytest.mark.parametrize("fault", [False, True])
def test_pulses_in_flight_over_many_periods_are_booked_exactly(fault):
    """Delays up to 1.5 s keep up to 10 commands' pulses in flight (more than the World's first room for 8): each
    period's delivered fractions are those of all commands so far (PulseTrain, with eq. (30) when there is a fault)."""
    name = "stuck_open.yaml" if fault else "fault_free.yaml"
    faulty = ["fault.onset_s=0.73", "fault.duration_s=1.1", "thrusters.branch_b=null"]  # branch A alone
    s = load_scenario(SCENARIOS / name, overrides=faulty if fault else [])
    w = World.from_scenario(s)
    thruster_fault = ThrusterFault.of(s.fault) if fault else None
    rng = np.random.default_rng(8)
    commands = []
    for k in range(40):
        if k < 30:
            on = rng.uniform(0.0, 0.1, 8) * (rng.uniform(size=8) > 0.3)
            c = command(w.t_s, on, delay=rng.uniform(0.05, 1.5), rise=rng.uniform(0.0, 0.007, 8))
        else:
            c = idle_command(w.t_s)
        commands.append(c)
        t0 = w.t_s
        w.apply(c)
        w.advance()
        expected = PulseTrain.from_commands(commands).mean_fractions(t0, w.t_s, thruster_fault)
        np.testing.assert_allclose(w.delivered_fractions, expected, rtol=0, atol=1e-13)


def test_impulse_per_thruster_is_thrust_times_on_time():
    s = load_scenario(SCENARIOS / "fault_free.yaml")
    w = World.from_scenario(s)
    rng = np.random.default_rng(5)
    total_on = np.zeros(8)
    delivered = np.zeros(8)
    for k in range(60):
        if k < 50:
            on = rng.uniform(0.0, 0.1, 8) * (rng.uniform(size=8) > 0.3)
            total_on += on
            w.apply(command(w.t_s, on, delay=rng.uniform(0.07, 0.13), rise=rng.uniform(0.003, 0.007, 8)))
        else:
            w.apply(idle_command(w.t_s))
        w.advance()
        delivered += w.delivered_fractions * TS
    rel = np.abs(delivered - total_on) / total_on
    print(f"impulse: max relative error {rel.max():.2e} over 50 periods of spilling pulses")
    assert np.all(rel < 1e-9)


def test_command_errors_name_the_problem():
    s = load_scenario(SCENARIOS / "fault_free.yaml")
    w = World.from_scenario(s)
    with pytest.raises(RuntimeError, match="call apply"):
        w.advance()
    with pytest.raises(ValueError, match=r"stamped t=0\.5"):
        w.apply(idle_command(0.5))
    with pytest.raises(ValueError, match="on_times_s"):
        w.apply(command(0.0, -np.ones(8)))
    w.apply(idle_command(0.0))
    with pytest.raises(RuntimeError, match="already applied"):
        w.apply(idle_command(0.0))
