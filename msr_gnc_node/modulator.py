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

The arithmetic is compiled (:func:`on_times`, :func:`delay_next`, :func:`modulate`); the classes
draw the random numbers and hold the state arrays (carried errors, delay sequence) that these
kernels, and the GNC step's compiled core (:mod:`msr_gnc_node.gnc`), update in place.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from msr_common.compiled_math import clip
from msr_common.jit import njit
from msr_common.random_streams import stream
from msr_common.samples import CommandSample
from msr_common.scenario import Thrusters

Array = NDArray[np.float64]

_CLIP_SIGMA = 6.0

MODULATED = 0
"""Status of :func:`on_times` and :func:`modulate`: on-times computed."""
RATES_NOT_FINITE = 1
"""Status: the open rates hold inf or NaN."""
RATES_OUT_OF_RANGE = 2
"""Status: an open rate is outside [0, 1]."""


def raise_for_status(status: int, open_rates: Array) -> None:
    """Raise the error an :func:`on_times` status other than :data:`MODULATED` stands for."""
    if status == RATES_NOT_FINITE:
        raise ValueError(f"open_rates must be a finite ({len(open_rates)},) array, got {open_rates!r}")
    if status == RATES_OUT_OF_RANGE:
        raise ValueError(f"open_rates must lie in [0, 1], got {open_rates!r}")


# ---------------------------------------------------------------------------------- compiled cores
@njit
def on_times(open_rates: Array, carry: Array, ts: float, min_on_time_s: float) -> tuple[Array, int]:
    """Quantised on-times (k,) s for open rates (k,) in [0, 1] (the sigma-delta rule of the module notes),
    and a status (:data:`MODULATED`, :data:`RATES_NOT_FINITE`, :data:`RATES_OUT_OF_RANGE`).

    ``carry`` (k,) s, the error carried per thruster, is updated in place (left alone on a refusal);
    ``ts`` the period and ``min_on_time_s`` t_min, s.
    """
    n = open_rates.shape[0]
    for i in range(n):
        if not np.isfinite(open_rates[i]):
            return np.zeros(n), RATES_NOT_FINITE
    if open_rates.min() < -1e-12 or open_rates.max() > 1.0 + 1e-12:
        return np.zeros(n), RATES_OUT_OF_RANGE
    t_min = min_on_time_s
    on = np.empty(n)
    for i in range(n):
        d = clip(open_rates[i], 0.0, 1.0) * ts + carry[i]
        if t_min <= 0:
            on[i] = clip(d, 0.0, ts)
        elif d >= t_min:
            on[i] = d if d < ts else ts
        elif d >= 0.5 * t_min:
            on[i] = t_min
        else:
            on[i] = 0.0
        carry[i] = d - on[i]
    return on, MODULATED


@njit
def delay_next(state: Array, xi: float, phi: float, sq: float, nominal_s: float, bound_s: float) -> float:
    """Delay τ (s) of the next period from its standard normal draw ``xi`` (eq. 7, see the module notes).

    ``state`` (2,): the Gauss-Markov value of the previous period, and 1.0 once there is one (0.0 before
    the first draw, which starts the sequence at its stationary N(0, 1)); updated in place. ``phi`` and
    ``sq`` = sqrt(1 - φ²) the AR(1) coefficients, ``nominal_s`` τ0 and ``bound_s`` δ̄, s.
    """
    x = xi if state[1] == 0.0 else phi * state[0] + sq * xi
    state[0], state[1] = x, 1.0
    x = -_CLIP_SIGMA if -_CLIP_SIGMA > x else x
    x = _CLIP_SIGMA if _CLIP_SIGMA < x else x
    return nominal_s + bound_s * math.tanh(x)


@njit
def modulate(
    open_rates: Array,
    rise_noise: Array,
    xi: float,
    carry: Array,
    ts: float,
    min_on_time_s: float,
    rise_time_s: float,
    delay_state: Array,
    phi: float,
    sq: float,
    nominal_s: float,
    bound_s: float,
) -> tuple[Array, Array, float, int]:
    """One period: clipped open rates (k,), on-times (k,) s, delay τ s and the status of :func:`on_times`.

    ``rise_noise`` (k,) s, the uniform draws of the rise-time variations, becomes the rise times (in
    place); ``xi`` is the normal draw of the delay. State and settings as :func:`on_times` (``carry``,
    ``ts``, ``min_on_time_s``), the nominal rise time ``rise_time_s`` s, and as :func:`delay_next`.
    """
    on, status = on_times(open_rates, carry, ts, min_on_time_s)
    if status != MODULATED:
        return open_rates.copy(), on, np.nan, status
    delay = delay_next(delay_state, xi, phi, sq, nominal_s, bound_s)
    clipped = np.empty(open_rates.shape[0])
    for i in range(open_rates.shape[0]):
        rise_noise[i] = rise_time_s + rise_noise[i]
        clipped[i] = clip(open_rates[i], 0.0, 1.0)
    return clipped, on, delay, status


# ---------------------------------------------------------------------------------- classes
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
        self.sq = math.sqrt(1.0 - self.phi**2)
        """sqrt(1 - φ²), the weight of each new draw."""
        self._rng = rng
        self.state = np.zeros(2)
        """(2,) state of :func:`delay_next` (written in place)."""

    def draw(self) -> float:
        """The standard normal draw of the next period (advances the stream)."""
        return float(self._rng.standard_normal())

    def draws(self, periods: int) -> Array:
        """The draws (periods,) of the next ``periods`` periods: the numbers of as many :meth:`draw` calls."""
        return self._rng.standard_normal(periods)

    def next(self) -> float:
        """Delay τ (s) of the next period."""
        return delay_next(self.state, self.draw(), self.phi, self.sq, self.nominal_s, self.bound_s)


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
        self.carry = np.zeros(self.n_thrusters)
        """(k,) s, error carried per thruster to the next period (written in place)."""
        d = self.delay
        self.kernel_settings = (
            self.carry,
            self.ts,
            self.min_on_time_s,
            self.rise_time_s,
            d.state,
            d.phi,
            d.sq,
            d.nominal_s,
            d.bound_s,
        )
        """The state and settings arguments of :func:`modulate` after the draws, in order."""

    def draw_rise_noise(self, periods: int | None = None) -> Array:
        """The rise-time variations (k,) s of the next period, uniform in ± the uncertainty (advances the stream).

        With ``periods``, those of the next ``periods`` periods (periods, k): the numbers of as many calls.
        """
        a = self.rise_time_uncertainty_s
        return self._rng_rise.uniform(-a, a, self.n_thrusters if periods is None else (periods, self.n_thrusters))

    def _rates(self, open_rates: Array) -> Array:
        u = np.asarray(open_rates, dtype=float)
        if u.shape != (self.n_thrusters,):
            raise ValueError(f"open_rates must be a finite ({self.n_thrusters},) array, got {u!r}")
        return u

    def on_times(self, open_rates: Array) -> Array:
        """Quantised on-times (k,) s for open rates (k,) in [0, 1]; updates the carried error."""
        u = self._rates(open_rates)
        on, status = on_times(u, self.carry, self.ts, self.min_on_time_s)
        if status != MODULATED:
            raise_for_status(status, u)
        return on

    def command(self, t_s: float, open_rates: Array, force_body_n: Array, torque_body_nm: Array) -> CommandSample:
        """CommandSample for the period starting at ``t_s``; advances the delay and rise-time streams."""
        u = self._rates(open_rates)
        xi, rise = self.delay.draw(), self.draw_rise_noise()
        clipped, on, delay, status = modulate(u, rise, xi, *self.kernel_settings)
        if status != MODULATED:
            raise_for_status(status, u)
        return CommandSample(
            t_s=float(t_s),
            open_rates=clipped,
            on_times_s=on,
            delay_s=delay,
            rise_times_s=rise,
            force_body_n=np.asarray(force_body_n, float).copy(),
            torque_body_nm=np.asarray(torque_body_nm, float).copy(),
        )
