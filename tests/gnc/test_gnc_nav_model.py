"""NAV model: noise bounds, latency, reproducibility and stream independence."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from msr_common import rotations
from msr_common.random_streams import stream
from msr_common.samples import Truth
from msr_common.scenario import load_scenario
from msr_gnc_node.nav_model import NavModel

FAULT_FREE = Path(__file__).resolve().parents[2] / "scenarios" / "fault_free.yaml"


def _truth(t: float) -> Truth:
    """A truth whose position encodes its time, so the latency can be read off the LIDAR."""
    return Truth(
        t_s=t,
        position_lvlh_m=np.array([-20.0 + t, 0.5, -0.25]),
        velocity_lvlh_mps=np.zeros(3),
        q_lvlh_body=rotations.from_rotation_vector(np.array([0.01, -0.02, 0.03])),
        rate_body_radps=np.zeros(3),
        q_inertial_lvlh=rotations.from_rotation_vector(np.array([0.3, -0.2, 0.1 * t])),
        target_position_inertial_m=np.zeros(3),
        target_velocity_inertial_mps=np.zeros(3),
    )


def test_lidar_and_quaternion_noise_within_bounds_and_filling_them() -> None:
    s = load_scenario(FAULT_FREE)
    nav = NavModel.from_scenario(s, seed=7)
    h = s.nav.lidar_noise_m
    hq = np.deg2rad(s.nav.quaternion_noise_deg)
    err, eq_c, eq_t = [], [], []
    for k in range(4000):
        tr = _truth(k * 0.1)
        y_m, q_c, q_t = nav.measure(tr)
        err.append(y_m + tr.position_lvlh_m)
        q_ib = rotations.multiply(tr.q_inertial_lvlh, tr.q_lvlh_body)
        eq_c.append(rotations.error_vector(q_ib, q_c))
        eq_t.append(rotations.error_vector(tr.q_inertial_lvlh, q_t))
    err, eq_c, eq_t = np.array(err), np.array(eq_c), np.array(eq_t)
    assert np.abs(err).max() <= h
    assert np.abs(err).max() > 0.99 * h  # uniform over the whole band
    assert np.allclose(err.std(axis=0), h / np.sqrt(3.0), rtol=0.06)
    assert np.abs(err.mean(axis=0)).max() < 0.05 * h
    for e in (eq_c, eq_t):
        assert np.abs(e).max() <= hq * (1 + 1e-9)
        assert np.abs(e).max() > 0.99 * hq
        assert np.allclose(e.std(axis=0), hq / np.sqrt(3.0), rtol=0.06)


@pytest.mark.parametrize("latency_s", [0.0, 0.1, 0.3])
def test_sample_at_tk_measures_truth_at_tk_minus_latency(latency_s: float) -> None:
    s = load_scenario(FAULT_FREE, overrides=[f"nav.latency_s={latency_s}", "nav.lidar_noise_m=0.0"])
    nav = NavModel.from_scenario(s, seed=1)
    n_lat = round(latency_s / 0.1)
    for k in range(20):
        t = k * 0.1
        ns = nav.sample(_truth(t))
        assert ns.t_s == t
        assert np.all(np.isfinite(ns.lidar_position_m)) and np.all(np.isfinite(ns.q_chaser))
        assert np.all(np.isfinite(ns.q_target))
        if k < n_lat:
            assert not ns.valid
            continue
        assert ns.valid
        t_meas = (k - n_lat) * 0.1
        assert ns.measurement_t_s == pytest.approx(t_meas, abs=1e-12)
        assert np.allclose(-ns.lidar_position_m, _truth(t_meas).position_lvlh_m, atol=1e-12)


def test_reproducible_from_seed_and_streams_independent() -> None:
    s = load_scenario(FAULT_FREE)
    a, b, c = NavModel.from_scenario(s, 3), NavModel.from_scenario(s, 3), NavModel.from_scenario(s, 4)
    sa, sb, sc = [], [], []
    for k in range(50):
        tr = _truth(k * 0.1)
        sa.append(a.sample(tr))
        sb.append(b.sample(tr))
        sc.append(c.sample(tr))
    for x, y in zip(sa, sb, strict=True):
        assert np.array_equal(x.lidar_position_m, y.lidar_position_m)
        assert np.array_equal(x.q_chaser, y.q_chaser) and np.array_equal(x.q_target, y.q_target)
    assert not np.array_equal(sa[-1].lidar_position_m, sc[-1].lidar_position_m)
    # the LIDAR noise is exactly the "nav.lidar" stream, whatever the quaternion noise setting
    s_q = load_scenario(FAULT_FREE, overrides=["nav.quaternion_noise_deg=0.5"])
    d = NavModel.from_scenario(s_q, 3)
    sd = [d.sample(_truth(k * 0.1)) for k in range(50)]
    ref = stream(3, "nav.lidar")
    h = s.nav.lidar_noise_m
    for x, y in zip(sa[1:], sd[1:], strict=True):
        noise = ref.uniform(-h, h, 3)
        assert np.array_equal(x.lidar_position_m, y.lidar_position_m)
        assert np.allclose(x.lidar_position_m, -_truth(x.measurement_t_s).position_lvlh_m + noise, atol=1e-15)
        assert not np.array_equal(x.q_chaser, y.q_chaser)


def test_time_must_increase() -> None:
    nav = NavModel.from_scenario(load_scenario(FAULT_FREE), 1)
    nav.sample(_truth(0.0))
    with pytest.raises(ValueError, match="does not follow"):
        nav.sample(_truth(0.0))
