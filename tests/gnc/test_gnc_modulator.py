"""Pulse modulator: bounded varying delay, minimum on-time with preserved impulse, rise times."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from msr_common.random_streams import stream
from msr_common.scenario import load_scenario
from msr_gnc_node.modulator import BoundedDelay, PulseModulator

FAULT_FREE = Path(__file__).resolve().parents[2] / "scenarios" / "fault_free.yaml"


def test_delay_is_strictly_bounded_varies_and_is_band_limited() -> None:
    s = load_scenario(FAULT_FREE)
    d = s.thrusters.delay
    sig = BoundedDelay(d.nominal_s, d.variation_bound_s, d.correlation_time_s, 0.1, stream(5, "gnc.modulator.delay"))
    tau = np.array([sig.next() for _ in range(100_000)])
    delta = tau - d.nominal_s
    assert np.abs(delta).max() < d.variation_bound_s
    assert delta.std() > d.variation_bound_s / 4
    assert abs(delta.mean()) < 0.1 * d.variation_bound_s
    lag = round(d.correlation_time_s / 0.1)
    x = delta - delta.mean()
    rho_1 = float(np.dot(x[:-1], x[1:]) / np.dot(x, x))
    rho_tc = float(np.dot(x[:-lag], x[lag:]) / np.dot(x, x))
    assert rho_1 > 0.9  # band-limited: neighbouring periods are close
    assert 0.2 < rho_tc < 0.5  # about e^-1 at the correlation time


def test_minimum_on_time_preserves_the_mean_impulse() -> None:
    s = load_scenario(FAULT_FREE)
    mod = PulseModulator(s.thrusters, s.time.control_period_s, seed=2)
    ts, t_min = 0.1, s.thrusters.min_on_time_s
    rng = np.random.default_rng(0)
    n = 5000
    rates = np.column_stack(
        [
            np.full(n, 0.03),  # constant, 1/5 of the minimum pulse
            np.full(n, 0.0),
            np.full(n, 1.0),
            np.full(n, 0.1),
            rng.uniform(0.0, 0.2, n),
            rng.uniform(0.0, 1.0, n),
            (rng.uniform(size=n) < 0.05) * rng.uniform(0.0, 0.1, n),
            np.full(n, 0.149),
        ]
    )
    on = np.array([mod.on_times(u) for u in rates])
    assert np.all((on == 0.0) | (on >= t_min - 1e-15)) and np.all(on <= ts)
    wanted = rates.sum(axis=0) * ts
    delivered = on.sum(axis=0)
    assert np.all(np.abs(delivered - wanted) <= 0.5 * t_min + 1e-12)
    # at every instant the running error stays within half a minimum pulse
    running = np.cumsum(rates * ts - on, axis=0)
    assert np.abs(running).max() <= 0.5 * t_min + 1e-12
    assert on[:, 0].sum() > 0 and np.count_nonzero(on[:, 0]) == pytest.approx(n * 0.03 * ts / t_min, abs=1)


def test_command_fields_rise_times_and_reproducibility() -> None:
    s = load_scenario(FAULT_FREE)
    th = s.thrusters
    a, b = (PulseModulator(s.thrusters, s.time.control_period_s, seed=9) for _ in range(2))
    u = np.linspace(0.0, 1.0, 8)
    rise = []
    for k in range(2000):
        ca = a.command(k * 0.1, u, np.ones(3), np.zeros(3))
        cb = b.command(k * 0.1, u, np.ones(3), np.zeros(3))
        assert ca.t_s == k * 0.1 and ca.delay_s == cb.delay_s
        assert np.array_equal(ca.on_times_s, cb.on_times_s) and np.array_equal(ca.rise_times_s, cb.rise_times_s)
        assert np.array_equal(ca.open_rates, u)
        rise.append(ca.rise_times_s)
    rise = np.array(rise)
    assert np.all(np.abs(rise - th.rise_time_s) <= th.rise_time_uncertainty_s)
    assert rise.std() == pytest.approx(th.rise_time_uncertainty_s / np.sqrt(3.0), rel=0.05)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        a.on_times(np.full(8, 1.5))
