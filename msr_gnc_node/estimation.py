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

The propagation and the correction are compiled (:func:`translation_propagate`,
:func:`translation_update`, :func:`attitude_propagate`, :func:`attitude_update`); the GNC step
(:mod:`msr_gnc_node.gnc`) calls them from its own compiled core on the estimators' state arrays,
which are therefore only ever written in place. The gains are designed with scipy.
"""

from __future__ import annotations

import functools

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from msr_common import rotations
from msr_common.compiled_math import norm
from msr_common.cw import cw_discrete
from msr_common.jit import njit

from .small_linalg import matvec

Array = NDArray[np.float64]
Ints = NDArray[np.int64]

_MIN_SIGMA = 1e-6
"""Floor on the measurement standard deviation (m or rad), so noise-free NAV stays solvable."""

EMPTY_PERIOD = np.iinfo(np.int64).min
"""Period index of an unused slot of an input history."""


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


# Every run of a campaign designs the same filters: the designs are kept per settings (a few µs instead of
# 3 ms of scipy, and of far more when the solvers' BLAS threads wait for a busy machine). The arrays are
# never handed out: each estimator gets copies.
@functools.lru_cache(maxsize=64)
def _translation_design(
    n: float, ts: float, lidar_noise_m: float, bandwidth_radps: float
) -> tuple[Array, Array, Array]:
    """The discrete CW model Φ (6, 6), Γ (6, 3) and the steady-state gain K (6, 3) of :class:`TranslationEstimator`."""
    phi, gamma = cw_discrete(n, ts)
    phi, gamma = np.ascontiguousarray(phi), np.ascontiguousarray(gamma)
    sigma2 = max(lidar_noise_m, _MIN_SIGMA) ** 2 / 3.0
    q_psd = sigma2 * ts * bandwidth_radps**4
    q = np.zeros((6, 6))
    qa = _double_integrator_noise(ts, q_psd)
    for i in range(3):
        q[np.ix_([i, i + 3], [i, i + 3])] = qa
    c = np.hstack([np.eye(3), np.zeros((3, 3))])
    return phi, gamma, _kalman_gain(phi, c, q, sigma2 * np.eye(3))


@functools.lru_cache(maxsize=64)
def _attitude_gains(ts: float, angle_noise_rad: float, bandwidth_radps: float) -> tuple[float, float]:
    """The per-axis gains (angle, dimensionless; rate, 1/s) of :class:`AttitudeEstimator`."""
    sigma2 = max(angle_noise_rad, _MIN_SIGMA) ** 2
    phi = np.array([[1.0, ts], [0.0, 1.0]])
    q = _double_integrator_noise(ts, sigma2 * ts * bandwidth_radps**4)
    k = _kalman_gain(phi, np.array([[1.0, 0.0]]), q, np.array([[sigma2]]))
    return float(k[0, 0]), float(k[1, 0])


# ---------------------------------------------------------------------------------- compiled cores
@njit
def has_room(periods: Ints, k: int, oldest: int) -> bool:
    """Whether period ``k`` may be recorded in the history ``periods`` (cap,) without overwriting a period
    still held, counting the periods before ``oldest`` as forgotten (:data:`EMPTY_PERIOD`: none are)."""
    held = periods[k % periods.shape[0]]
    return held == EMPTY_PERIOD or held == k or held < oldest


@njit
def store_input(values: Array, periods: Ints, k: int, value: Array) -> bool:
    """Record ``value`` (dim,) as the input of period ``k`` in the history (``values`` (cap, dim), ``periods`` (cap,)).

    There must be room for it (:func:`has_room`). Returns False, recording nothing, if ``value`` is not finite.
    """
    for i in range(value.shape[0]):
        if not np.isfinite(value[i]):
            return False
    slot = k % periods.shape[0]
    values[slot] = value
    periods[slot] = k
    return True


@njit
def prune_inputs(periods: Ints, k: int) -> None:
    """Forget the inputs of periods before ``k``."""
    for i in range(periods.shape[0]):
        if periods[i] < k:
            periods[i] = EMPTY_PERIOD


@njit
def translation_propagate(
    phi: Array, gamma: Array, x: Array, k_from: int, k_to: int, values: Array, periods: Ints
) -> Array:
    """State (6,) at period ``k_to`` from the state ``x`` (6,) at ``k_from``: ``x ← Φ x + Γ a_j`` per period.

    ``phi`` (6, 6) and ``gamma`` (6, 3) the discrete CW model; ``a_j`` (3,) m/s², LVLH, the input recorded for
    period ``j`` in the history (``values``, ``periods``), zero where none was. Returns a new array.
    """
    cap = periods.shape[0]
    x = x.copy()
    for j in range(k_from, k_to):
        slot = j % cap
        if periods[slot] == j:
            x = matvec(phi, x) + matvec(gamma, values[slot])
        else:
            x = matvec(phi, x)
    return x


@njit
def translation_update(
    phi: Array,
    gamma: Array,
    gain: Array,
    x: Array,
    k_from: int,
    k: int,
    position_m: Array,
    values: Array,
    periods: Ints,
) -> None:
    """Propagate the state ``x`` (6,) from period ``k_from`` to ``k`` and correct it with the LVLH position
    (3,) m measured at ``t_k``: ``x ← x + K (z - C x)``, ``gain`` K (6, 3). In place; forgets inputs before ``k``."""
    xp = translation_propagate(phi, gamma, x, k_from, k, values, periods)
    x[:] = xp + matvec(gain, position_m - xp[:3])
    prune_inputs(periods, k)


@njit
def attitude_propagate(
    ts: float, q: Array, w: Array, k_from: int, k_to: int, values: Array, periods: Ints
) -> tuple[Array, Array]:
    """Attitude ``q_lvlh_body`` (4,) and relative body rate (3,) rad/s at period ``k_to`` from ``q``, ``w`` at
    ``k_from``, integrating the recorded angular accelerations (3,) rad/s² (body) exactly over each period ``ts``.

    Returns new arrays, the attitude normalised.
    """
    cap = periods.shape[0]
    for j in range(k_from, k_to):
        slot = j % cap
        if periods[slot] == j:
            a = values[slot]
            q = rotations.multiply(q, rotations.from_rotation_vector(w * ts + 0.5 * ts * ts * a))
            w = w + a * ts
        else:
            q = rotations.multiply(q, rotations.from_rotation_vector(w * ts))
    return q / norm(q), w.copy()


@njit
def attitude_update(
    ts: float,
    gain_angle: float,
    gain_rate: float,
    q: Array,
    w: Array,
    k_from: int,
    k: int,
    q_measured: Array,
    values: Array,
    periods: Ints,
) -> None:
    """Propagate ``q`` (4,), ``w`` (3,) from period ``k_from`` to ``k`` and correct them with the relative
    attitude (4,) measured at ``t_k`` (small-angle error ``e``: ``q ← q ⊗ δq(K_θ e)``, ``w ← w + K_ω e``).
    In place; forgets inputs before ``k``."""
    qp, wp = attitude_propagate(ts, q, w, k_from, k, values, periods)
    e = rotations.error_vector(qp, q_measured)
    qc = rotations.multiply(qp, rotations.from_rotation_vector(gain_angle * e))
    q[:] = qc / norm(qc)
    w[:] = wp + gain_rate * e
    prune_inputs(periods, k)


@njit
def translation_initialize(x: Array, position_m: Array, velocity_mps: Array) -> None:
    """Set the state ``x`` (6,) to the LVLH position (3,) m and velocity (3,) m/s (in place)."""
    x[:3] = position_m
    x[3:] = velocity_mps


@njit
def attitude_initialize(q: Array, w: Array, q_lvlh_body: Array, rate_rel_body_radps: Array) -> None:
    """Set ``q`` (4,) to the attitude ``q_lvlh_body`` (4,) normalised and ``w`` (3,) to the relative rate, rad/s."""
    q[:] = q_lvlh_body / norm(q_lvlh_body)
    w[:] = rate_rel_body_radps


# ---------------------------------------------------------------------------------- input history
class _InputHistory:
    """Inputs per period index (zero where none was recorded), as the ring the compiled cores read.

    Slot ``k % capacity`` of :attr:`values` holds the input of period ``k`` when :attr:`periods` says so;
    the ring doubles when a record would overwrite a period still held (the NAV latency and the
    modulator delay set how many are: a few).
    """

    def __init__(self, dim: int, capacity: int = 16) -> None:
        self._dim = dim
        self.values = np.zeros((capacity, dim))
        """(capacity, dim) recorded inputs."""
        self.periods = np.full(capacity, EMPTY_PERIOD, dtype=np.int64)
        """(capacity,) period index held by each slot (:data:`EMPTY_PERIOD` if none)."""

    def reserve(self, k: int, oldest: int = EMPTY_PERIOD) -> None:
        """Make room for period ``k``, counting the periods before ``oldest`` as forgotten (:func:`has_room`).

        May replace :attr:`values` and :attr:`periods` by larger arrays.
        """
        while not has_room(self.periods, k, oldest):
            self._grow()

    def _grow(self) -> None:
        held = self.periods != EMPTY_PERIOD
        periods = self.periods[held]
        capacity = 2 * self.periods.shape[0]
        while np.unique(periods % capacity).size < periods.size:
            capacity *= 2
        self.values, old_values = np.zeros((capacity, self._dim)), self.values
        self.periods = np.full(capacity, EMPTY_PERIOD, dtype=np.int64)
        self.values[periods % capacity] = old_values[held]
        self.periods[periods % capacity] = periods

    def record(self, k: int, value: Array) -> None:
        v = np.asarray(value, dtype=float)
        if v.shape != (self._dim,):
            raise ValueError(f"input for period {k} must be a finite ({self._dim},) array, got {v!r}")
        self.reserve(int(k))
        if not store_input(self.values, self.periods, int(k), v):
            raise ValueError(f"input for period {k} must be a finite ({self._dim},) array, got {v!r}")


def _check_measurement(what: str, k: int, state_period: int | None) -> None:
    if state_period is None:
        raise RuntimeError(f"{what}.update called before initialize")
    if k < state_period:
        raise ValueError(f"measurement of period {k} is older than the estimator state (period {state_period})")


def _check_prediction(what: str, k: int, state_period: int | None) -> None:
    if state_period is None:
        raise RuntimeError(f"{what}.predict_to called before initialize")
    if k < state_period:
        raise ValueError(f"cannot predict back to period {k} from period {state_period}")


# ---------------------------------------------------------------------------------- estimators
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
        phi, gamma, gain = _translation_design(float(n), self.ts, float(lidar_noise_m), float(bandwidth_radps))
        self.phi, self.gamma = phi.copy(), gamma.copy()
        self.c = np.hstack([np.eye(3), np.zeros((3, 3))])
        self.gain = gain.copy()
        """(6, 3) steady-state Kalman gain."""
        self.inputs = _InputHistory(3)
        """Thrust accelerations per period (read by the compiled cores)."""
        self.state = np.zeros(6)
        """(6,) position m and velocity m/s, LVLH, at :attr:`state_period` (written in place)."""
        self.state_period: int | None = None
        """Period index of :attr:`state`; None before :meth:`initialize`."""

    @property
    def initialized(self) -> bool:
        return self.state_period is not None

    def initialize(self, k: int, position_m: Array, velocity_mps: Array) -> None:
        """Set the state at period ``k`` (LVLH position (3,) m, velocity (3,) m/s)."""
        translation_initialize(self.state, np.asarray(position_m, float), np.asarray(velocity_mps, float))
        self.state_period = int(k)

    def record_input(self, k: int, accel_lvlh_mps2: Array) -> None:
        """Thrust acceleration (3,) m/s², LVLH, acting over period ``[t_k, t_k+1)``."""
        self.inputs.record(k, accel_lvlh_mps2)

    def check_update(self, k: int) -> None:
        """Raise as :meth:`update` does if a measurement of period ``k`` cannot correct the state."""
        _check_measurement("TranslationEstimator", k, self.state_period)

    def update(self, k: int, position_m: Array) -> None:
        """Propagate the state to period ``k`` and correct it with the position (3,) m measured at ``t_k``."""
        self.check_update(k)
        h = self.inputs
        translation_update(
            self.phi,
            self.gamma,
            self.gain,
            self.state,
            self.state_period,
            int(k),
            np.asarray(position_m, dtype=float),
            h.values,
            h.periods,
        )
        self.state_period = int(k)

    def predict_to(self, k: int) -> tuple[Array, Array]:
        """Estimated position (3,) m and velocity (3,) m/s at period ``k`` (≥ the state's period)."""
        _check_prediction("TranslationEstimator", k, self.state_period)
        h = self.inputs
        x = translation_propagate(self.phi, self.gamma, self.state, self.state_period, int(k), h.values, h.periods)
        return x[:3], x[3:]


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
        gain_angle, gain_rate = _attitude_gains(self.ts, float(angle_noise_rad), float(bandwidth_radps))
        self.gain_angle = gain_angle
        """Per-axis gain on the attitude error, dimensionless."""
        self.gain_rate = gain_rate
        """Per-axis gain from the attitude error to the rate, 1/s."""
        self.inputs = _InputHistory(3)
        """Angular accelerations per period (read by the compiled cores)."""
        self.attitude = np.array([0.0, 0.0, 0.0, 1.0])
        """(4,) ``q_lvlh_body`` at :attr:`state_period` (written in place)."""
        self.rate = np.zeros(3)
        """(3,) body rate relative to LVLH, rad/s, at :attr:`state_period` (written in place)."""
        self.state_period: int | None = None
        """Period index of the state; None before :meth:`initialize`."""

    @property
    def initialized(self) -> bool:
        return self.state_period is not None

    def initialize(self, k: int, q_lvlh_body: Array, rate_rel_body_radps: Array) -> None:
        """Set the state at period ``k``: attitude (4,), body rate relative to LVLH (3,) rad/s."""
        rate = np.asarray(rate_rel_body_radps, float)
        attitude_initialize(self.attitude, self.rate, np.asarray(q_lvlh_body, float), rate)
        self.state_period = int(k)

    def record_input(self, k: int, angular_accel_body_radps2: Array) -> None:
        """Angular acceleration (3,) rad/s², body frame, acting over period ``[t_k, t_k+1)``."""
        self.inputs.record(k, angular_accel_body_radps2)

    def check_update(self, k: int) -> None:
        """Raise as :meth:`update` does if a measurement of period ``k`` cannot correct the state."""
        _check_measurement("AttitudeEstimator", k, self.state_period)

    def update(self, k: int, q_lvlh_body_measured: Array) -> None:
        """Propagate to period ``k`` and correct with the relative attitude (4,) measured at ``t_k``."""
        self.check_update(k)
        h = self.inputs
        attitude_update(
            self.ts,
            self.gain_angle,
            self.gain_rate,
            self.attitude,
            self.rate,
            self.state_period,
            int(k),
            np.asarray(q_lvlh_body_measured, dtype=float),
            h.values,
            h.periods,
        )
        self.state_period = int(k)

    def predict_to(self, k: int) -> tuple[Array, Array]:
        """Estimated ``q_lvlh_body`` (4,) and body rate relative to LVLH (3,) rad/s at period ``k``."""
        _check_prediction("AttitudeEstimator", k, self.state_period)
        h = self.inputs
        return attitude_propagate(self.ts, self.attitude, self.rate, self.state_period, int(k), h.values, h.periods)
