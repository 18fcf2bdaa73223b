"""State estimation from the NAV positions and quaternions (no velocities, no rates).

Both estimators are steady-state Kalman filters run at the control period ``Ts`` on a
period index ``k`` (``t_k = k Ts``). They keep their state at the time of the latest
measurement and are told, per period, the input that acts over it (the impulse the
modulator delivered, known to the GNC). The NAV latency is handled by propagating a copy
of that state over the latency with the recorded inputs (:meth:`predict_to`).

* :class:`TranslationEstimator`: discrete CW model (ZOH) with the thrust acceleration in
  LVLH as input, measurement ``y = -y_m`` (LVLH position), state ``(position, velocity)``.
* :class:`AttitudeEstimator`: multiplicative filter on the relative attitude
  ``q_lvlh_body = conj(Q_tgt) ⊗ Q_chs`` with the angular acceleration ``I⁻¹ τ`` as input,
  state ``(q_lvlh_body, body rate relative to LVLH)``; per-axis small-angle gains.

Tuning: instead of a process-noise PSD the filters take a bandwidth ``ω_e``; the
continuous acceleration PSD is set to ``q = r ω_e⁴`` with ``r = σ² Ts`` the measurement
PSD (``σ²`` the variance of the uniform noise, ``h²/3``), which puts the closed-loop
estimator poles of a double integrator near ``ω_e``.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from msr_common import rotations
from msr_common.cw import cw_discrete

Array = NDArray[np.float64]

_MIN_SIGMA = 1e-6
"""Floor on the measurement standard deviation (m or rad), so noise-free NAV stays solvable."""


def _double_integrator_noise(ts: float, q: float) -> Array:
    """Discrete process noise (2, 2) of a white acceleration of PSD ``q`` over ``ts``."""
    return q * np.array([[ts**3 / 3.0, ts**2 / 2.0], [ts**2 / 2.0, ts]])


def _kalman_gain(phi: Array, c: Array, q: Array, r: Array) -> Array:
    """Steady-state filter gain K (n, p) (measurement update ``x += K (z - C x)`` of the prior).

    ``phi`` (n, n), ``c`` (p, n), process noise ``q`` (n, n), measurement noise ``r`` (p, p). The prior
    covariance P is the one ``control.dlqe`` computes (the same scipy solver; dlqe's gain is the predictor
    form Φ K): tests/gnc/test_gnc_estimation.py checks both. python-control itself is not imported here:
    it adds about 1.5 s to the GNC node's start-up (0.7 s to 2.3 s) for this one call.
    """
    p = scipy.linalg.solve_discrete_are(phi.T, c.T, q, r)
    return p @ c.T @ np.linalg.inv(c @ p @ c.T + r)


class _InputHistory:
    """Inputs per period index (zero where none was recorded)."""

    def __init__(self, dim: int) -> None:
        self._dim = dim
        self._inputs: dict[int, Array] = {}

    def record(self, k: int, value: Array) -> None:
        v = np.asarray(value, dtype=float)
        if v.shape != (self._dim,) or not np.all(np.isfinite(v)):
            raise ValueError(f"input for period {k} must be a finite ({self._dim},) array, got {v!r}")
        self._inputs[int(k)] = v

    def get(self, k: int) -> Array | None:
        return self._inputs.get(k)

    def prune(self, k: int) -> None:
        """Forget the inputs of periods before ``k``."""
        for key in [key for key in self._inputs if key < k]:
            del self._inputs[key]


class TranslationEstimator:
    """Steady-state Kalman filter on the discrete CW model (LVLH position and velocity).

    Parameters
    ----------
    n : target mean motion, rad/s.
    ts : period, s.
    lidar_noise_m : half-width of the uniform LIDAR noise per axis, m.
    bandwidth_radps : estimator bandwidth ω_e, rad/s (see the module notes).
    """

    def __init__(self, n: float, ts: float, lidar_noise_m: float, bandwidth_radps: float) -> None:
        if bandwidth_radps <= 0:
            raise ValueError(f"bandwidth_radps={bandwidth_radps} must be positive")
        self.ts = float(ts)
        self.phi, self.gamma = cw_discrete(n, ts)
        sigma2 = max(lidar_noise_m, _MIN_SIGMA) ** 2 / 3.0
        q_psd = sigma2 * ts * bandwidth_radps**4
        q = np.zeros((6, 6))
        qa = _double_integrator_noise(ts, q_psd)
        for i in range(3):
            q[np.ix_([i, i + 3], [i, i + 3])] = qa
        self.c = np.hstack([np.eye(3), np.zeros((3, 3))])
        self.gain = _kalman_gain(self.phi, self.c, q, sigma2 * np.eye(3))
        """(6, 3) steady-state Kalman gain."""
        self._inputs = _InputHistory(3)
        self._x: Array | None = None
        self._k: int | None = None

    @property
    def initialized(self) -> bool:
        return self._x is not None

    def initialize(self, k: int, position_m: Array, velocity_mps: Array) -> None:
        """Set the state at period ``k`` (LVLH position (3,) m, velocity (3,) m/s)."""
        self._x = np.concatenate([np.asarray(position_m, float), np.asarray(velocity_mps, float)])
        self._k = int(k)

    def record_input(self, k: int, accel_lvlh_mps2: Array) -> None:
        """Thrust acceleration (3,) m/s², LVLH, acting over period ``[t_k, t_k+1)``."""
        self._inputs.record(k, accel_lvlh_mps2)

    def _propagate(self, x: Array, k_from: int, k_to: int) -> Array:
        for j in range(k_from, k_to):
            a = self._inputs.get(j)
            x = self.phi @ x if a is None else self.phi @ x + self.gamma @ a
        return x

    def update(self, k: int, position_m: Array) -> None:
        """Propagate the state to period ``k`` and correct it with the position (3,) m measured at ``t_k``."""
        if self._x is None or self._k is None:
            raise RuntimeError("TranslationEstimator.update called before initialize")
        if k < self._k:
            raise ValueError(f"measurement of period {k} is older than the estimator state (period {self._k})")
        x = self._propagate(self._x, self._k, k)
        self._x = x + self.gain @ (np.asarray(position_m, float) - x[:3])
        self._k = int(k)
        self._inputs.prune(k)

    def predict_to(self, k: int) -> tuple[Array, Array]:
        """Estimated position (3,) m and velocity (3,) m/s at period ``k`` (≥ the state's period)."""
        if self._x is None or self._k is None:
            raise RuntimeError("TranslationEstimator.predict_to called before initialize")
        if k < self._k:
            raise ValueError(f"cannot predict back to period {k} from period {self._k}")
        x = self._propagate(self._x, self._k, k)
        return x[:3].copy(), x[3:].copy()


class AttitudeEstimator:
    """Multiplicative steady-state filter: relative attitude and rate from noisy quaternions.

    Parameters
    ----------
    ts : period, s.
    angle_noise_rad : standard deviation per axis of the measured relative attitude, rad.
    bandwidth_radps : estimator bandwidth ω_e, rad/s.
    """

    def __init__(self, ts: float, angle_noise_rad: float, bandwidth_radps: float) -> None:
        if bandwidth_radps <= 0:
            raise ValueError(f"bandwidth_radps={bandwidth_radps} must be positive")
        self.ts = float(ts)
        sigma2 = max(angle_noise_rad, _MIN_SIGMA) ** 2
        phi = np.array([[1.0, ts], [0.0, 1.0]])
        q = _double_integrator_noise(ts, sigma2 * ts * bandwidth_radps**4)
        k = _kalman_gain(phi, np.array([[1.0, 0.0]]), q, np.array([[sigma2]]))
        self.gain_angle = float(k[0, 0])
        """Per-axis gain on the attitude error, dimensionless."""
        self.gain_rate = float(k[1, 0])
        """Per-axis gain from the attitude error to the rate, 1/s."""
        self._inputs = _InputHistory(3)
        self._q: Array | None = None
        self._w: Array | None = None
        self._k: int | None = None

    @property
    def initialized(self) -> bool:
        return self._q is not None

    def initialize(self, k: int, q_lvlh_body: Array, rate_rel_body_radps: Array) -> None:
        """Set the state at period ``k``: attitude (4,), body rate relative to LVLH (3,) rad/s."""
        q = np.asarray(q_lvlh_body, float)
        self._q = q / np.linalg.norm(q)
        self._w = np.asarray(rate_rel_body_radps, float).copy()
        self._k = int(k)

    def record_input(self, k: int, angular_accel_body_radps2: Array) -> None:
        """Angular acceleration (3,) rad/s², body frame, acting over period ``[t_k, t_k+1)``."""
        self._inputs.record(k, angular_accel_body_radps2)

    def _propagate(self, q: Array, w: Array, k_from: int, k_to: int) -> tuple[Array, Array]:
        ts = self.ts
        for j in range(k_from, k_to):
            a = self._inputs.get(j)
            if a is None:
                q = rotations.multiply(q, rotations.from_rotation_vector(w * ts))
            else:
                q = rotations.multiply(q, rotations.from_rotation_vector(w * ts + 0.5 * ts * ts * a))
                w = w + a * ts
        return q / np.linalg.norm(q), w

    def update(self, k: int, q_lvlh_body_measured: Array) -> None:
        """Propagate to period ``k`` and correct with the relative attitude (4,) measured at ``t_k``."""
        if self._q is None or self._w is None or self._k is None:
            raise RuntimeError("AttitudeEstimator.update called before initialize")
        if k < self._k:
            raise ValueError(f"measurement of period {k} is older than the estimator state (period {self._k})")
        q, w = self._propagate(self._q, self._w, self._k, k)
        e = rotations.error_vector(q, np.asarray(q_lvlh_body_measured, float))
        q = rotations.multiply(q, rotations.from_rotation_vector(self.gain_angle * e))
        self._q = q / np.linalg.norm(q)
        self._w = w + self.gain_rate * e
        self._k = int(k)
        self._inputs.prune(k)

    def predict_to(self, k: int) -> tuple[Array, Array]:
        """Estimated ``q_lvlh_body`` (4,) and body rate relative to LVLH (3,) rad/s at period ``k``."""
        if self._q is None or self._w is None or self._k is None:
            raise RuntimeError("AttitudeEstimator.predict_to called before initialize")
        if k < self._k:
            raise ValueError(f"cannot predict back to period {k} from period {self._k}")
        q, w = self._propagate(self._q, self._w, self._k, k)
        return q, w.copy()
