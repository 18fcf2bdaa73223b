"""Pulse modulator: open rates to pulse on-times, with delay and rise-time uncertainty.

Pulse-width modulation over each control period ``Ts``: thruster ``i`` is asked for the
on-time ``u_i Ts``. On/off valves cannot open for less than ``min_on_time_s``, so the
modulator is an error-accumulating (sigma-delta) quantiser per thruster:

    d = u_i Ts + carry_i                       (wanted on-time, s)
    d ≥ t_min        -> on = min(d, Ts)
    t_min/2 ≤ d < t_min -> on = t_min          (rounded up)
    d < t_min/2      -> on = 0                 (rounded down)
    carry_i = d - on

so every pulse is 0 or at least ``t_min`` long, ``on ≤ Ts``, the rounding is the one
closest to the wanted impulse, and the error carried to the next period stays in
``[-t_min/2, t_min/2]``: the delivered impulse follows the commanded one on average with a
bounded error (never more than half a minimum impulse bit per thruster). Deterministic.

Delay (eq. 7): every pulse of period ``k`` starts ``τ(t_k) = τ0 + δ(t_k)`` after ``t_k``.
``δ`` is a band-limited random signal: a unit first-order Gauss-Markov (AR(1)) sequence
``x_k = φ x_{k-1} + sqrt(1-φ²) ξ_k``, ``φ = exp(-Ts / T_c)`` (``T_c`` the correlation time,
``ξ_k`` standard normal, ``x_0`` drawn from the stationary N(0, 1)), mapped through
``δ = δ̄ tanh(clip(x, ±6))``. Hence ``|δ| ≤ tanh(6) δ̄ < δ̄`` strictly, the correlation
time is about ``T_c`` and the standard deviation is about ``0.63 δ̄``.

Rise times: per pulse (per thruster and period) uniform in ``rise_time_s ±
rise_time_uncertainty_s``; drawn for every thruster every period so that the stream does
not depend on which thrusters fire.

Random streams: ``gnc.modulator.delay`` (one normal per period) and
``gnc.modulator.rise_time`` (8 uniforms per period).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from msr_common.random_streams import stream
from msr_common.samples import CommandSample
from msr_common.scenario import Thrusters

Array = NDArray[np.float64]

_CLIP_SIGMA = 6.0


class BoundedDelay:
    """Seeded band-limited delay ``τ(t_k) = τ0 + δ(t_k)``, ``|δ| < δ̄`` (see the module notes).

    Parameters
    ----------
    nominal_s : τ0, s.
    variation_bound_s : δ̄, s.
    correlation_time_s : T_c of the underlying Gauss-Markov sequence, s.
    ts : period between samples, s.
    rng : generator of the normal draws.
    """

    def __init__(
        self,
        nominal_s: float,
        variation_bound_s: float,
        correlation_time_s: float,
        ts: float,
        rng: np.random.Generator,
    ) -> None:
        if correlation_time_s <= 0 or ts <= 0:
            raise ValueError(f"correlation_time_s={correlation_time_s} and ts={ts} must be positive")
        if variation_bound_s < 0 or variation_bound_s >= nominal_s:
            raise ValueError(f"variation_bound_s={variation_bound_s} must be in [0, nominal_s={nominal_s})")
        self.nominal_s = float(nominal_s)
        self.bound_s = float(variation_bound_s)
        self.phi = math.exp(-ts / correlation_time_s)
        self._sq = math.sqrt(1.0 - self.phi**2)
        self._rng = rng
        self._x: float | None = None

    def next(self) -> float:
        """Delay τ (s) of the next period."""
        xi = float(self._rng.standard_normal())
        self._x = xi if self._x is None else self.phi * self._x + self._sq * xi
        x = min(max(self._x, -_CLIP_SIGMA), _CLIP_SIGMA)
        return self.nominal_s + self.bound_s * math.tanh(x)


class PulseModulator:
    """Open rates to CommandSample (on-times, delay, rise times) for each control period.

    Parameters
    ----------
    thrusters : a scenario's ``thrusters`` section (minimum on-time, rise times, delay of eq. 7).
    period_s : control period Ts, s.
    seed : run seed for the random streams.
    """

    def __init__(self, thrusters: Thrusters, period_s: float, seed: int) -> None:
        th = thrusters
        self.ts = float(period_s)
        self.n_thrusters = len(th.directions_body)
        self.min_on_time_s = min(float(th.min_on_time_s), self.ts)
        self.rise_time_s = float(th.rise_time_s)
        self.rise_time_uncertainty_s = float(th.rise_time_uncertainty_s)
        self.delay = BoundedDelay(
            th.delay.nominal_s,
            th.delay.variation_bound_s,
            th.delay.correlation_time_s,
            self.ts,
            stream(seed, "gnc.modulator.delay"),
        )
        self._rng_rise = stream(seed, "gnc.modulator.rise_time")
        self._carry = np.zeros(self.n_thrusters)

    def on_times(self, open_rates: Array) -> Array:
        """Quantised on-times (k,) s for open rates (k,) in [0, 1]; updates the carried error."""
        u = np.asarray(open_rates, dtype=float)
        if u.shape != (self.n_thrusters,) or not np.all(np.isfinite(u)):
            raise ValueError(f"open_rates must be a finite ({self.n_thrusters},) array, got {u!r}")
        if u.min() < -1e-12 or u.max() > 1.0 + 1e-12:
            raise ValueError(f"open_rates must lie in [0, 1], got {u!r}")
        d = np.clip(u, 0.0, 1.0) * self.ts + self._carry
        t_min = self.min_on_time_s
        on = np.where(d >= t_min, np.minimum(d, self.ts), np.where(d >= 0.5 * t_min, t_min, 0.0))
        if t_min <= 0:
            on = np.clip(d, 0.0, self.ts)
        self._carry = d - on
        return on

    def command(self, t_s: float, open_rates: Array, force_body_n: Array, torque_body_nm: Array) -> CommandSample:
        """CommandSample for the period starting at ``t_s``; advances the delay and rise-time streams."""
        on = self.on_times(open_rates)
        delay = self.delay.next()
        r = self.rise_time_s + self._rng_rise.uniform(
            -self.rise_time_uncertainty_s, self.rise_time_uncertainty_s, self.n_thrusters
        )
        return CommandSample(
            t_s=float(t_s),
            open_rates=np.clip(np.asarray(open_rates, float), 0.0, 1.0),
            on_times_s=on,
            delay_s=delay,
            rise_times_s=r,
            force_body_n=np.asarray(force_body_n, float).copy(),
            torque_body_nm=np.asarray(torque_body_nm, float).copy(),
        )
