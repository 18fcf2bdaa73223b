"""Navigation model: LIDAR relative position and attitude estimates with noise and latency.

Each call of :meth:`NavModel.sample` receives the truth at ``t_k`` and returns the NAV
solution published at ``t_k``, made of the measurements taken at ``t_k - L·Ts`` (``L`` the
latency in periods, ``scenario.nav_latency_steps``): a FIFO holds the last ``L`` truths. For the first ``L``
steps there is no measurement yet and the sample is ``valid=False`` with finite
placeholder values (zero position, identity quaternions).

Measurement models (paper eq. 28 and section 3.3, uniform noise per industrial specs):

* LIDAR: ``y_m = -position_lvlh + v``, ``v`` uniform in ``±lidar_noise_m`` per axis
  (so ``y = C x = -y_m + v``: the target seen from the chaser, LVLH axes).
* chaser attitude ``Q_chs = q_inertial_body ⊗ δq``, ``q_inertial_body = q_inertial_lvlh ⊗
  q_lvlh_body``; target ``Q_tgt = q_inertial_lvlh ⊗ δq'``. Each ``δq`` is the rotation by a
  vector uniform in ``±quaternion_noise_deg`` per axis (body or LVLH axes respectively).

Random streams (``msr_common.random_streams.stream``): ``nav.lidar``, ``nav.q_chaser``,
``nav.q_target``; one draw of 3 numbers per stream per valid sample.

The measurement arithmetic is compiled (:func:`measure`); :class:`NavModel` draws the noise and
holds the latency FIFO.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import NDArray

from msr_common import rotations
from msr_common.compiled_math import norm
from msr_common.jit import njit
from msr_common.random_streams import stream
from msr_common.samples import NavSample, Truth
from msr_common.scenario import Scenario

Array = NDArray[np.float64]

_IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


@njit
def measure(
    position_lvlh_m: Array,
    q_inertial_lvlh: Array,
    q_lvlh_body: Array,
    lidar_noise_m: Array,
    chaser_noise_rad: Array,
    target_noise_rad: Array,
    out: Array,
) -> bool:
    """Noisy measurements of one truth (eq. 28) into ``out`` (11,): LIDAR ``y_m`` (3,) m, ``Q_chs``, ``Q_tgt`` (4,).

    Truth: LVLH position (3,) m, ``q_inertial_lvlh`` (4,), ``q_lvlh_body`` (4,). Noise draws (3,): LIDAR m
    (LVLH), chaser and target small rotation vectors rad (body and LVLH axes). Returns False (``out`` then
    meaningless) if the position or ``q_lvlh_body`` is not finite.
    """
    finite = True
    for i in range(3):
        finite = finite and np.isfinite(position_lvlh_m[i])
    for i in range(4):
        finite = finite and np.isfinite(q_lvlh_body[i])
    q_ib = rotations.multiply(q_inertial_lvlh, q_lvlh_body)
    q_chaser = rotations.multiply(q_ib, rotations.from_rotation_vector(chaser_noise_rad))
    q_target = rotations.multiply(q_inertial_lvlh, rotations.from_rotation_vector(target_noise_rad))
    out[0:3] = -position_lvlh_m + lidar_noise_m
    out[3:7] = q_chaser / norm(q_chaser)
    out[7:11] = q_target / norm(q_target)
    return finite


class NavModel:
    """Noisy, delayed NAV solution from the truth (one object per run).

    Parameters
    ----------
    lidar_noise_m : half-width of the uniform LIDAR noise per axis, m.
    quaternion_noise_deg : half-width of the uniform small-angle noise per axis of both quaternions, deg.
    latency_steps : NAV latency L, control periods.
    period_s : control period Ts, s.
    seed : run seed for the random streams.
    """

    def __init__(
        self, lidar_noise_m: float, quaternion_noise_deg: float, latency_steps: int, period_s: float, seed: int
    ) -> None:
        self.latency_steps = latency_steps
        self.latency_s = self.latency_steps * period_s
        self.lidar_noise_m = float(lidar_noise_m)
        self.quaternion_noise_rad = float(np.deg2rad(quaternion_noise_deg))
        self._rng_lidar = stream(seed, "nav.lidar")
        self._rng_q_chaser = stream(seed, "nav.q_chaser")
        self._rng_q_target = stream(seed, "nav.q_target")
        self._fifo: deque[tuple[float, Array, Array, Array]] = deque()
        """Measurements waiting for their publication: (measurement time s, y_m, Q_chs, Q_tgt)."""
        self._last_t: float | None = None

    @classmethod
    def from_scenario(cls, scenario: Scenario, seed: int | None = None) -> NavModel:
        """The NAV of ``scenario`` (its ``nav`` section and control period); ``seed`` defaults to ``scenario.seed``."""
        s = scenario
        return cls(
            s.nav.lidar_noise_m,
            s.nav.quaternion_noise_deg,
            s.nav_latency_steps,
            s.time.control_period_s,
            s.seed if seed is None else seed,
        )

    def _measure(self, truth: Truth) -> tuple[Array, Array, Array, bool]:
        h, hq = self.lidar_noise_m, self.quaternion_noise_rad
        out = np.empty(11)  # one fresh buffer per sample: the three outputs are views of it
        finite = measure(
            truth.position_lvlh_m,
            truth.q_inertial_lvlh,
            truth.q_lvlh_body,
            self._rng_lidar.uniform(-h, h, 3),
            self._rng_q_chaser.uniform(-hq, hq, 3),
            self._rng_q_target.uniform(-hq, hq, 3),
            out,
        )
        return out[0:3], out[3:7], out[7:11], finite

    def measure(self, truth: Truth) -> tuple[Array, Array, Array]:
        """Noisy measurements of one truth: LIDAR ``y_m`` (3,) m, ``Q_chs`` (4,), ``Q_tgt`` (4,)."""
        y_m, q_chaser, q_target, _ = self._measure(truth)
        return y_m, q_chaser, q_target

    def placeholder(self, t_s: float) -> NavSample:
        """The invalid sample published at ``t_s`` while no measurement is old enough yet."""
        return NavSample(
            t_s=t_s,
            measurement_t_s=t_s - self.latency_s,
            lidar_position_m=np.zeros(3),
            q_chaser=_IDENTITY.copy(),
            q_target=_IDENTITY.copy(),
            valid=False,
        )

    def _measured(self, truth: Truth) -> tuple[float, Array, Array, Array]:
        """(measurement time, y_m, Q_chs, Q_tgt) of ``truth``; checks it as :meth:`ahead` says."""
        t = float(truth.t_s)
        if self._last_t is not None and not t > self._last_t:
            raise ValueError(f"truth.t_s={t} does not follow the previous sample at t={self._last_t}")
        y_m, q_chaser, q_target, finite = self._measure(truth)
        if not finite:
            raise ValueError(f"truth at t={t} holds non-finite position or attitude")
        self._last_t = t
        return t, y_m, q_chaser, q_target

    def ahead(self, truth: Truth) -> NavSample:
        """The NAV solution measuring ``truth``, to be published ``latency_s`` later.

        The NAV node publishes it as soon as the truth arrives (the lockstep makes that exact, and
        it lets guidance and control run while the dynamics integrates); :meth:`sample` holds it
        back in a FIFO instead. Both draw the noise in the same order, so they give the same samples.

        Raises
        ------
        ValueError : if ``truth.t_s`` does not increase from one call to the next, or the
            truth holds non-finite values (its noise is drawn all the same).
        """
        t, y_m, q_chaser, q_target = self._measured(truth)
        return NavSample(t + self.latency_s, t, y_m, q_chaser, q_target, True)

    def sample(self, truth: Truth) -> NavSample:
        """NAV solution published at ``truth.t_s``, measured ``latency_steps`` periods earlier.

        Raises
        ------
        ValueError : as :meth:`ahead`.
        """
        self._fifo.append(self._measured(truth))
        if len(self._fifo) <= self.latency_steps:
            return self.placeholder(float(truth.t_s))
        t_m, y_m, q_chaser, q_target = self._fifo.popleft()
        return NavSample(float(truth.t_s), t_m, y_m, q_chaser, q_target, True)
