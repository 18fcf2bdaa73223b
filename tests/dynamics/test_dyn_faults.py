"""Thruster fault model of eq. (30), u_f = (I - Ψ) u, applied to the pulse means."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from oracles import open_fraction

from msr_common.samples import CommandSample
from msr_common.scenario import FaultType, load_scenario
from msr_dynamics_node.pulses import PulseTrain, idle_command
from msr_dynamics_node.thrusters import ThrusterFault
from msr_dynamics_node.world import World

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
TS = 0.1
ON = np.array([0.04, 0.01, 0.1, 0.0, 0.06, 0.03, 0.02, 0.05])
ONSET, END = 0.55, 0.85
FAULTS = {
    "stuck_open": (FaultType.STUCK_OPEN, None),
    "stuck_closed": (FaultType.STUCK_CLOSED, None),
    "stuck_at": (FaultType.STUCK_AT, 0.3),
    "loss_of_efficiency": (FaultType.LOSS_OF_EFFICIENCY, 0.25),
}


def command(t, on=ON, delay=0.1, rise=0.005):
    return CommandSample(t, on / TS, on, delay, np.full(8, rise), np.zeros(3), np.zeros(3))


def train():
    return PulseTrain.from_commands([command(k * TS) for k in range(12)])


def expected_inside(kind, value, nominal):
    """Eq. (30) written out: u_f = (1 - ψ) u, ψ = 1 - c/u for stuck at c (c = 1 open, 0 closed)."""
    if kind == "stuck_open":
        return np.ones_like(nominal)
    if kind == "stuck_closed":
        return np.zeros_like(nominal)
    if kind == "stuck_at":
        return np.full_like(nominal, value)
    return (1 - value) * nominal


@pytest.mark.parametrize("kind", list(FAULTS))
@pytest.mark.parametrize("thruster", [1, 4])  # 4 is never fired: stuck faults still act
def test_delivered_fraction_follows_eq_30_only_inside_the_window(kind, thruster):
    ftype, value = FAULTS[kind]
    fault = ThrusterFault(thruster, ftype, ONSET, END, value)
    tr = train()
    i = thruster - 1
    others = np.arange(8) != i
    for t0, t1, inside in ((0.6, 0.7, True), (0.7, 0.85, True), (0.9, 1.0, False), (0.4, 0.55, False)):
        nominal = tr.mean_fractions(t0, t1)
        got = tr.mean_fractions(t0, t1, fault)
        np.testing.assert_array_equal(got[others], nominal[others])
        want = expected_inside(kind, value, nominal[i : i + 1])[0] if inside else nominal[i]
        assert got[i] == pytest.approx(want, abs=1e-13)
    # an interval straddling onset (and one straddling the end): eq. (30) pointwise, by quadrature
    for t0, t1 in ((0.5, 0.6), (0.8, 0.9), (0.52, 0.91)):
        t = np.linspace(t0, t1, 40_001)
        p = open_fraction(tr, t)[:, i]
        active = (t >= ONSET) & (t < END)
        f = np.where(active, expected_inside(kind, value, p), p)
        quad = np.trapezoid(f, t) / (t1 - t0)
        # trapezoid error: h/2 per unit jump at onset and at end, h = (t1 - t0)/40000
        assert tr.mean_fractions(t0, t1, fault)[i] == pytest.approx(quad, abs=(t[1] - t[0]) / (t1 - t0) + 1e-9)


def test_instantaneous_eq_30():
    assert ThrusterFault(1, FaultType.STUCK_OPEN, 0, 1).delivered(0.2) == 1.0
    assert ThrusterFault(1, FaultType.STUCK_CLOSED, 0, 1).delivered(0.2) == 0.0
    assert ThrusterFault(1, FaultType.STUCK_AT, 0, 1, 0.3).delivered(0.9) == 0.3
    assert ThrusterFault(1, FaultType.LOSS_OF_EFFICIENCY, 0, 1, 0.25).delivered(0.8) == pytest.approx(0.6)
    f = ThrusterFault(1, FaultType.STUCK_OPEN, 2.0, 3.0)
    assert (f.is_active(1.999), f.is_active(2.0), f.is_active(2.999), f.is_active(3.0)) == (False, True, True, False)


def test_stuck_fault_does_not_depend_on_pulses():
    fault = ThrusterFault(2, FaultType.STUCK_AT, 0.0, 10.0, 0.7)
    for cmds in ([], [command(0.0)], [command(0.0, on=np.full(8, 0.1))]):
        tr = PulseTrain.from_commands(cmds)
        assert tr.mean_fractions(0.1, 0.2, fault)[1] == pytest.approx(0.7, abs=1e-15)


def test_fault_record_errors():
    with pytest.raises(ValueError, match="value=None does not match"):
        ThrusterFault(1, FaultType.STUCK_AT, 0.0, 1.0)
    with pytest.raises(ValueError, match="thruster=9"):
        ThrusterFault(9, FaultType.STUCK_OPEN, 0.0, 1.0)
    with pytest.raises(ValueError, match="empty"):
        ThrusterFault(1, FaultType.STUCK_OPEN, 1.0, 1.0)


@pytest.mark.parametrize("kind", list(FAULTS))
def test_world_applies_the_scenario_fault_and_reports_it(kind):
    _, value = FAULTS[kind]
    overrides = [
        f"fault.type={kind}",
        f"fault.onset_s={ONSET}",
        f"fault.duration_s={END - ONSET!r}",
        "fault.thruster=3",
    ]
    if value is not None:
        overrides.append(f"fault.value={value}")
    s = load_scenario(SCENARIOS / "stuck_open.yaml", overrides=["thrusters.branch_b=null", *overrides])  # A alone
    w = World.from_scenario(s)
    fault = ThrusterFault.of(s.fault)
    cmds = []
    for k in range(12):
        ft = w.fault_truth()
        assert (ft.thruster, ft.type, ft.value, ft.onset_s) == (3, kind, value, ONSET)
        assert ft.end_s == pytest.approx(END, abs=1e-12)
        assert ft.active == (ONSET <= w.t_s < END)
        c = command(w.t_s) if k < 10 else idle_command(w.t_s)
        cmds.append(c)
        t0 = w.t_s
        w.apply(c)
        w.advance()
        np.testing.assert_allclose(
            w.delivered_fractions, PulseTrain.from_commands(cmds).mean_fractions(t0, w.t_s, fault), atol=1e-13
        )
    assert World.from_scenario(load_scenario(SCENARIOS / "fault_free.yaml")).fault_truth() is None


def test_world_stuck_open_acts_without_any_pulse_and_weights_partial_periods():
    s = load_scenario(SCENARIOS / "stuck_open.yaml", overrides=["fault.onset_s=0.25", "fault.duration_s=0.2"])
    w = World.from_scenario(s)
    got = []
    for _ in range(6):
        w.apply(idle_command(w.t_s))
        w.advance()
        got.append(w.delivered_fractions)
    got = np.array(got)
    # window [0.25, 0.45): periods [0.2, 0.3) and [0.4, 0.5) half inside, [0.3, 0.4) fully
    np.testing.assert_allclose(got[:, 0], [0.0, 0.0, 0.5, 1.0, 0.5, 0.0], atol=1e-12)
    np.testing.assert_array_equal(got[:, 1:], 0.0)
