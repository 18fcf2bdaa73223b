"""Estimators: their gains are python-control's steady-state Kalman gains; convergence on a CW truth with
LIDAR noise and on a rotating body, with latency."""

from __future__ import annotations

import control
import numpy as np
import pytest

from msr_common import rotations
from msr_common.cw import cw_discrete
from msr_gnc_node.estimation import AttitudeEstimator, TranslationEstimator

N = 8.509e-4
TS = 0.1
H_LIDAR = 0.002


def _double_integrator_noise(ts: float, psd: float) -> np.ndarray:
    """The module's tuning, written out: white acceleration of PSD ``psd`` over ``ts`` (position, velocity)."""
    return psd * np.array([[ts**3 / 3.0, ts**2 / 2.0], [ts**2 / 2.0, ts]])


def _assert_kalman_gain(gain: np.ndarray, phi: np.ndarray, c: np.ndarray, q: np.ndarray, r: np.ndarray) -> None:
    """``gain`` is the filter form of ``control.dlqe``'s steady-state Kalman gain.

    dlqe's Riccati solution P is the prior covariance of the same scipy solver: the filter gain
    P Cᵀ (C P Cᵀ + R)⁻¹ made from it equals ``gain`` bit for bit. dlqe's own gain is the predictor form
    L = Φ P Cᵀ (C P Cᵀ + R)⁻¹ = Φ K, computed with a solve instead of an inverse: equal to 1e-14 relative
    (measured 2.5e-16, float reordering).
    """
    lp, p, poles = control.dlqe(phi, np.eye(phi.shape[0]), c, q, r, method="scipy")
    np.testing.assert_array_equal(p @ c.T @ np.linalg.inv(c @ p @ c.T + r), gain)
    np.testing.assert_allclose(lp, phi @ gain, rtol=0.0, atol=1e-14 * np.abs(lp).max())
    assert np.all(np.abs(poles) < 1.0)


def test_gains_are_the_steady_state_kalman_gains_of_control_dlqe() -> None:
    bw_t, bw_a, h_q = 0.4, 1.5, np.deg2rad(0.02)
    est = TranslationEstimator(N, TS, H_LIDAR, bandwidth_radps=bw_t)
    sigma2 = H_LIDAR**2 / 3.0
    q = np.zeros((6, 6))
    for i in range(3):
        q[np.ix_([i, i + 3], [i, i + 3])] = _double_integrator_noise(TS, sigma2 * TS * bw_t**4)
    c = np.hstack([np.eye(3), np.zeros((3, 3))])
    _assert_kalman_gain(est.gain, cw_discrete(N, TS)[0], c, q, sigma2 * np.eye(3))

    sigma = np.sqrt(2 * h_q**2 / 3)
    att = AttitudeEstimator(TS, angle_noise_rad=sigma, bandwidth_radps=bw_a)
    sigma2 = sigma**2
    gain = np.array([[att.gain_angle], [att.gain_rate]])
    phi = np.array([[1.0, TS], [0.0, 1.0]])
    q = _double_integrator_noise(TS, sigma2 * TS * bw_a**4)
    _assert_kalman_gain(gain, phi, np.array([[1.0, 0.0]]), q, np.array([[sigma2]]))


@pytest.mark.parametrize("latency", [0, 1, 3])
def test_translation_estimator_converges_on_a_cw_truth(latency: int) -> None:
    rng = np.random.default_rng(1)
    phi, gamma = cw_discrete(N, TS)
    est = TranslationEstimator(N, TS, H_LIDAR, bandwidth_radps=0.4)
    x = np.array([-20.0, 0.3, -0.2, 0.02, 0.001, -0.002])
    n_steps = 3000
    truth, accels = [], []
    for k in range(n_steps):
        truth.append(x.copy())
        a = 2e-4 * np.array([np.sin(0.01 * k), np.cos(0.013 * k), 0.5])
        accels.append(a)
        x = phi @ x + gamma @ a
    est.initialize(0, truth[0][:3] + rng.uniform(-H_LIDAR, H_LIDAR, 3), np.zeros(3))  # 2 cm/s velocity error
    err = []
    for k in range(n_steps):
        if k > 0:
            est.record_input(k - 1, accels[k - 1])
        km = k - latency
        if km >= 0:
            est.update(km, truth[km][:3] + rng.uniform(-H_LIDAR, H_LIDAR, 3))
        p, v = est.predict_to(k)
        err.append(np.concatenate([p, v]) - truth[k])
    err = np.array(err)
    late = err[600:]  # after 60 s (bandwidth 0.4 rad/s: several time constants)
    assert np.abs(late[:, :3]).max() < 1.5 * H_LIDAR
    assert np.sqrt(np.mean(late[:, :3] ** 2)) < 0.3 * H_LIDAR  # filtered below the raw noise (1.15 mm rms)
    assert np.sqrt(np.mean(late[:, 3:] ** 2)) < 5e-4
    assert np.abs(late.mean(axis=0)).max() < 1e-4  # unbiased, whatever the latency
    assert np.abs(err[0, 3:]).max() > 0.01 and np.abs(late[:, 3]).max() < 2e-3


@pytest.mark.parametrize("latency", [0, 2])
def test_attitude_estimator_tracks_a_manoeuvring_body(latency: int) -> None:
    rng = np.random.default_rng(2)
    h = np.deg2rad(0.02)
    est = AttitudeEstimator(TS, angle_noise_rad=np.sqrt(2 * h**2 / 3), bandwidth_radps=1.5)
    q = rotations.from_rotation_vector(np.array([0.01, -0.02, 0.005]))
    w = np.array([1e-3, -5e-4, 2e-4])
    truth, alphas = [], []
    for k in range(1500):
        truth.append((q.copy(), w.copy()))
        alpha = 1e-5 * np.array([np.sin(0.05 * k), 0.0, np.cos(0.03 * k)])
        alphas.append(alpha)
        q = rotations.multiply(q, rotations.from_rotation_vector(w * TS + 0.5 * alpha * TS**2))
        w = w + alpha * TS

    def noisy(qt: np.ndarray) -> np.ndarray:
        e1 = rotations.from_rotation_vector(rng.uniform(-h, h, 3))
        e2 = rotations.from_rotation_vector(rng.uniform(-h, h, 3))
        return rotations.multiply(rotations.multiply(rotations.conjugate(e2), qt), e1)

    est.initialize(0, noisy(truth[0][0]), np.zeros(3))
    att_err, rate_err = [], []
    for k in range(1500):
        if k > 0:
            est.record_input(k - 1, alphas[k - 1])
        if k - latency >= 0:
            est.update(k - latency, noisy(truth[k - latency][0]))
        qe, we = est.predict_to(k)
        att_err.append(rotations.angle_between(qe, truth[k][0]))
        rate_err.append(we - truth[k][1])
    att_err, rate_err = np.array(att_err[200:]), np.array(rate_err[200:])
    raw_rms = np.sqrt(3.0) * np.sqrt(2 * h**2 / 3)  # 3-axis rms of the measured relative attitude
    assert np.sqrt(np.mean(att_err**2)) < 0.6 * raw_rms
    assert att_err.max() < np.deg2rad(0.04)
    assert np.sqrt(np.mean(rate_err**2)) < 2e-4
    assert np.abs(rate_err.mean(axis=0)).max() < 3e-5


def test_estimators_refuse_misuse() -> None:
    est = TranslationEstimator(N, TS, H_LIDAR, 0.4)
    with pytest.raises(RuntimeError, match="before initialize"):
        est.update(0, np.zeros(3))
    est.initialize(5, np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="older"):
        est.update(4, np.zeros(3))
    with pytest.raises(ValueError, match="bandwidth"):
        AttitudeEstimator(TS, 1e-4, 0.0)


def test_inputs_beyond_the_first_ring_capacity_are_all_used() -> None:
    """Inputs recorded for more periods ahead than the input ring first holds, in any order: the ring
    grows, and the prediction is the plain recurrence x ← Φ x + Γ a (no input where none was recorded)."""
    rng = np.random.default_rng(4)
    phi, gamma = cw_discrete(N, TS)
    est = TranslationEstimator(N, TS, H_LIDAR, bandwidth_radps=0.4)
    x0 = np.array([-20.0, 0.3, -0.2, 0.02, 0.001, -0.002])
    est.initialize(0, x0[:3], x0[3:])
    n_periods = 50
    accels = rng.normal(0.0, 1e-3, (n_periods, 3))
    recorded = [j for j in rng.permutation(n_periods) if j % 7]
    for j in recorded:
        est.record_input(int(j), accels[j])
    x = x0.copy()
    for j in range(n_periods):
        x = phi @ x + gamma @ accels[j] if j % 7 else phi @ x
    p, v = est.predict_to(n_periods)
    np.testing.assert_allclose(np.concatenate([p, v]), x, rtol=0.0, atol=1e-12)
    # a measurement forgets the inputs before it; the later ones still act
    z = x0[:3] + 0.01
    est.update(20, z)
    xs = np.concatenate([x0[:3], x0[3:]])
    for j in range(20):
        xs = phi @ xs + gamma @ accels[j] if j % 7 else phi @ xs
    xs = xs + est.gain @ (z - xs[:3])
    for j in range(20, n_periods):
        xs = phi @ xs + gamma @ accels[j] if j % 7 else phi @ xs
    p, v = est.predict_to(n_periods)
    np.testing.assert_allclose(np.concatenate([p, v]), xs, rtol=0.0, atol=1e-12)
