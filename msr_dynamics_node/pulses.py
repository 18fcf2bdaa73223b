"""Thrust pulse profile of the modulator and its exact means over time intervals.

Pulse model
-----------
A :class:`~msr_common.samples.CommandSample` stamped ``t_k`` gives thruster i one pulse
that starts at ``s = t_k + delay_s``. Its open fraction ramps linearly from 0 to 1 over the
rise time ``r = rise_times_s[i]``, stays at 1, and from ``s + T`` (``T = on_times_s[i]``)
ramps linearly back to 0 over ``r``::

    p(t) = [clip(t - s, 0, r) - clip(t - s - T, 0, r)] / r          (r > 0)
    p(t) = 1 if s <= t < s + T else 0                                (r = 0)

i.e. the commanded rectangle filtered by a moving average of width r. The impulse is
``thrust · T`` exactly, for any T (if T < r the pulse peaks at T/r instead of 1). A pulse
lasts until ``s + T + r``, so with ``delay ≈ Ts`` pulses of one command act in the next
control period(s); several commands may overlap and their fractions add.

The integral of p from -∞ to t (the "open time", s) is known in closed form, so means over
any interval are exact differences of it; that is what makes a fixed-step integrator that
holds the thrust at the substep mean deliver the exact impulse.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from msr_common.samples import CommandSample
from msr_common.scenario import N_THRUSTERS
from msr_dynamics_node.thrusters import ThrusterFault

Array = NDArray[np.float64]


def _ramp_open_time(x: Array, r: Array, half_inv_r: Array) -> Array:
    """``∫_{-∞}^{x} clip(ξ, 0, r)/r dξ``: 0 (x<=0), x²/(2r) (0<x<r), x - r/2 (x>=r).

    ``half_inv_r`` is ``1/(2r)``, any finite value where ``r = 0``. Works in place on temporaries.
    """
    xp = np.maximum(x, 0.0)
    xa = np.minimum(xp, r)
    xp -= xa
    xa *= xa
    xa *= half_inv_r
    xp += xa
    return xp


def command_pulses(command: CommandSample) -> tuple[Array, Array, Array]:
    """Pulse start times, on-times and rise times, each (8,), s, of one command; validated.

    Raises
    ------
    ValueError
        If an array has the wrong shape or a negative or non-finite entry, or the delay is negative.
    """
    on = np.asarray(command.on_times_s, dtype=float)
    rise = np.asarray(command.rise_times_s, dtype=float)
    for name, a in (("on_times_s", on), ("rise_times_s", rise)):
        if a.shape != (N_THRUSTERS,):
            raise ValueError(f"command at t={command.t_s}: {name} must have shape ({N_THRUSTERS},), got {a.shape}")
        if not np.all(np.isfinite(a)) or np.any(a < 0):
            raise ValueError(f"command at t={command.t_s}: {name}={a} must be finite and >= 0")
    delay = float(command.delay_s)
    if not np.isfinite(delay) or delay < 0:
        raise ValueError(f"command at t={command.t_s}: delay_s={delay} must be finite and >= 0")
    start = np.full(N_THRUSTERS, float(command.t_s) + delay)
    return start, on, rise


class PulseTrain:
    """The pulses of a set of commands, with exact open fractions and means.

    Parameters
    ----------
    start_s, on_s, rise_s : array_like, shape (K, 8)
        Pulse start times, on-times and rise times of K commands, s.
    """

    def __init__(self, start_s: Array, on_s: Array, rise_s: Array) -> None:
        self.start_s = np.atleast_2d(np.asarray(start_s, dtype=float))
        self.on_s = np.atleast_2d(np.asarray(on_s, dtype=float))
        self.rise_s = np.atleast_2d(np.asarray(rise_s, dtype=float))
        shape = self.start_s.shape
        if shape[-1] != N_THRUSTERS or self.on_s.shape != shape or self.rise_s.shape != shape:
            raise ValueError(
                f"start_s, on_s, rise_s must share a shape (K, {N_THRUSTERS}), got "
                f"{self.start_s.shape}, {self.on_s.shape}, {self.rise_s.shape}"
            )
        self._half_inv_rise = 0.5 / np.where(self.rise_s > 0, self.rise_s, 1.0)  # any finite value where r = 0
        self._edges = np.stack((self.start_s, self.start_s + self.on_s))  # (2, K, 8): ramp-up and ramp-down starts

    @classmethod
    def from_commands(cls, commands: Sequence[CommandSample]) -> PulseTrain:
        """Pulses of ``commands`` (any order; none gives a train that never fires)."""
        if not commands:
            z = np.zeros((0, N_THRUSTERS))
            return cls(z, z, z)
        parts = [command_pulses(c) for c in commands]
        return cls(*(np.array([p[j] for p in parts]) for j in range(3)))

    @property
    def end_s(self) -> Array:
        """(K,) time after which each command's pulses are all over, s."""
        if self.start_s.shape[0] == 0:
            return np.zeros(0)
        return (self.start_s + self.on_s + self.rise_s).max(axis=1)

    def open_time(self, t_s: Array | float) -> Array:
        """Cumulative open time ``∫_{-∞}^{t} p`` (..., 8), s, at times ``t_s`` (...), summed over commands."""
        x = np.asarray(t_s, dtype=float)[..., None, None, None] - self._edges
        w = _ramp_open_time(x, self.rise_s, self._half_inv_rise)
        return (w[..., 0, :, :] - w[..., 1, :, :]).sum(axis=-2)

    def _open_time_one(self, t_s: Array, index: int) -> Array:
        x = np.asarray(t_s, dtype=float)[..., None] - self.start_s[:, index]
        r, hr, on = self.rise_s[:, index], self._half_inv_rise[:, index], self.on_s[:, index]
        return (_ramp_open_time(x, r, hr) - _ramp_open_time(x - on, r, hr)).sum(axis=-1)

    def integrals_on_grid(self, boundaries_s: Array, fault: ThrusterFault | None = None) -> Array:
        """Delivered open time (S, 8), s, over each interval ``[b_j, b_{j+1})`` of ``boundaries_s`` (S+1,).

        With a fault, the faulty thruster's share inside the fault window is replaced by
        eq. (30) (:meth:`ThrusterFault.delivered_integral`), split exactly at onset and end.
        """
        b = np.asarray(boundaries_s, dtype=float)
        if b.ndim != 1 or b.size < 2 or np.any(np.diff(b) <= 0):
            raise ValueError(f"boundaries_s must be 1-D, increasing, with at least 2 entries, got {b}")
        integ = np.diff(self.open_time(b), axis=0)
        if fault is not None:
            lo = np.clip(fault.onset_s, b[:-1], b[1:])
            hi = np.clip(fault.end_s, b[:-1], b[1:])
            overlap = hi - lo
            if np.any(overlap > 0):
                i = fault.index
                inside = self._open_time_one(hi, i) - self._open_time_one(lo, i)
                integ[:, i] += np.where(overlap > 0, fault.delivered_integral(inside, overlap) - inside, 0.0)
        return integ

    def mean_fractions_on_grid(self, boundaries_s: Array, fault: ThrusterFault | None = None) -> Array:
        """Exact mean delivered open fraction (S, 8) over each interval of ``boundaries_s`` (S+1,), s."""
        b = np.asarray(boundaries_s, dtype=float)
        return self.integrals_on_grid(b, fault) / np.diff(b)[:, None]

    def mean_fractions(self, t0_s: float, t1_s: float, fault: ThrusterFault | None = None) -> Array:
        """Exact mean delivered open fraction (8,) over ``[t0_s, t1_s)``."""
        if not t1_s > t0_s:
            raise ValueError(f"interval [{t0_s}, {t1_s}) is empty")
        return self.mean_fractions_on_grid(np.array([t0_s, t1_s]), fault)[0]


def mean_fractions(
    commands: Sequence[CommandSample], t0_s: float, t1_s: float, fault: ThrusterFault | None = None
) -> Array:
    """Exact mean delivered open fraction (8,) over ``[t0_s, t1_s)`` of the pulses of ``commands``.

    Parameters
    ----------
    commands : sequence of CommandSample
        Every command whose pulses may act in the interval (older ones add nothing).
    t0_s, t1_s : float
        Interval, sim s, ``t1_s > t0_s``.
    fault : ThrusterFault, optional
        Applied by eq. (30) on the part of the interval inside its window.
    """
    return PulseTrain.from_commands(commands).mean_fractions(t0_s, t1_s, fault)


def idle_command(t_s: float, delay_s: float = 0.1, rise_time_s: float = 0.0) -> CommandSample:
    """A command that fires nothing for the period starting at ``t_s`` (for coasting and tests)."""
    z = np.zeros(N_THRUSTERS)
    return CommandSample(
        t_s=float(t_s),
        open_rates=z.copy(),
        on_times_s=z.copy(),
        delay_s=float(delay_s),
        rise_times_s=np.full(N_THRUSTERS, float(rise_time_s)),
        force_body_n=np.zeros(3),
        torque_body_nm=np.zeros(3),
    )
