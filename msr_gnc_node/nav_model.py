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
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace

import numpy as np

from msr_common import rotations
from msr_common.random_streams import stream
from msr_common.samples import NavSample, Truth
from msr_common.scenario import Scenario

_IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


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
        self._fifo: deque[NavSample] = deque()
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

    def _rotation_noise(self, rng: np.random.Generator) -> np.ndarray:
        h = self.quaternion_noise_rad
        return rotations.from_rotation_vector(rng.uniform(-h, h, 3))

    def measure(self, truth: Truth) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Noisy measurements of one truth: LIDAR ``y_m`` (3,) m, ``Q_chs`` (4,), ``Q_tgt`` (4,)."""
        h = self.lidar_noise_m
        y_m = -np.asarray(truth.position_lvlh_m, float) + self._rng_lidar.uniform(-h, h, 3)
        q_il = np.asarray(truth.q_inertial_lvlh, float)
        q_ib = rotations.multiply(q_il, np.asarray(truth.q_lvlh_body, float))
        q_chaser = rotations.multiply(q_ib, self._rotation_noise(self._rng_q_chaser))
        q_target = rotations.multiply(q_il, self._rotation_noise(self._rng_q_target))
        return y_m, q_chaser / np.linalg.norm(q_chaser), q_target / np.linalg.norm(q_target)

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

    def ahead(self, truth: Truth) -> NavSample:
        """The NAV solution measuring ``truth``, to be published ``latency_s`` later.

        The NAV node publishes it as soon as the truth arrives (the lockstep makes that exact, and
        it lets guidance and control run while the dynamics integrates); :meth:`sample` holds it
        back in a FIFO instead. Both draw the noise in the same order, so they give the same samples.

        Raises
        ------
        ValueError : if ``truth.t_s`` does not increase from one call to the next, or the
            truth holds non-finite values.
        """
        t = float(truth.t_s)
        if self._last_t is not None and not t > self._last_t:
            raise ValueError(f"truth.t_s={t} does not follow the previous sample at t={self._last_t}")
        if not (np.all(np.isfinite(truth.position_lvlh_m)) and np.all(np.isfinite(truth.q_lvlh_body))):
            raise ValueError(f"truth at t={t} holds non-finite position or attitude")
        self._last_t = t
        y_m, q_chaser, q_target = self.measure(truth)
        return NavSample(
            t_s=t + self.latency_s,
            measurement_t_s=t,
            lidar_position_m=y_m,
            q_chaser=q_chaser,
            q_target=q_target,
            valid=True,
        )

    def sample(self, truth: Truth) -> NavSample:
        """NAV solution published at ``truth.t_s``, measured ``latency_steps`` periods earlier.

        Raises
        ------
        ValueError : as :meth:`ahead`.
        """
        self._fifo.append(self.ahead(truth))
        if len(self._fifo) <= self.latency_steps:
            return self.placeholder(float(truth.t_s))
        return replace(self._fifo.popleft(), t_s=float(truth.t_s))
