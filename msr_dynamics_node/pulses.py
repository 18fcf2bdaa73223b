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

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from msr_common.jit import njit
from msr_common.samples import CommandSample
from msr_common.scenario import N_THRUSTERS
from msr_dynamics_node.thrusters import (
    FAULT_BIAS,
    FAULT_END,
    FAULT_GAIN,
    FAULT_INDEX,
    FAULT_ONSET,
    ThrusterFault,
    delivered_open_time,
    fault_parameters,
)

Array = NDArray[np.float64]

PULSE_START, PULSE_ON, PULSE_RISE, PULSE_HALF_INV_RISE = range(4)
"""Planes of a pulse table (4, K, n) (:func:`pulse_table`): start time s, on-time T, rise time r (s) and
``1/(2r)`` (1/s; 0.5 where r = 0, any finite value does) of thruster i's pulse of command k. The world's
table has a column per physical thruster (n = 8 or 16, :func:`book_command`)."""


@njit
def _ramp_open_time(x: float, r: float, half_inv_r: float) -> float:
    """``∫_{-∞}^{x} clip(ξ, 0, r)/r dξ``: 0 (x<=0), x²/(2r) (0<x<r), x - r/2 (x>=r); ``half_inv_r = 1/(2r)``."""
    xp = max(x, 0.0)
    xa = min(xp, r)
    return (xp - xa) + xa * xa * half_inv_r


@njit
def _half_inverse(r: float) -> float:
    """``1/(2r)`` of a rise time ``r`` (s), 0.5 for ``r = 0`` (the ramp is then never evaluated inside)."""
    return 0.5 / (r if r > 0.0 else 1.0)


@njit
def validity_error(on_s: Array, rise_s: Array, delay_s: float) -> int:
    """0 when every on-time and rise time is finite and >= 0 and the delay too; else 1 (on), 2 (rise), 3 (delay)."""
    for x in on_s:
        if not (math.isfinite(x) and x >= 0.0):
            return 1
    for x in rise_s:
        if not (math.isfinite(x) and x >= 0.0):
            return 2
    if not (math.isfinite(delay_s) and delay_s >= 0.0):
        return 3
    return 0


@njit
def pulse_table(start_s: Array, on_s: Array, rise_s: Array) -> Array:
    """Pulse table (4, K, n) (planes :data:`PULSE_START` ... :data:`PULSE_HALF_INV_RISE`) of (K, n) arrays, s."""
    table = np.empty((4, start_s.shape[0], start_s.shape[1]))
    table[PULSE_START] = start_s
    table[PULSE_ON] = on_s
    table[PULSE_RISE] = rise_s
    for k in range(start_s.shape[0]):
        for i in range(start_s.shape[1]):
            table[PULSE_HALF_INV_RISE, k, i] = _half_inverse(rise_s[k, i])
    return table


@njit
def book_command(
    table: Array, end_s: Array, n: int, t_k: float, delay_s: float, on_s: Array, rise_s: Array, column0: int
) -> int:
    """Add one command's pulses to the first ``n`` of a pulse table in flight; returns the new count.

    Rows whose pulses are all over by ``t_k`` (``end_s[k] <= t_k``, s) are dropped first, keeping
    the order of the others. The command (stamped ``t_k``; its delay, on-times and rise times (8,), s) is
    appended when it fires at all, and ends after ``t_k``: its 8 channels drive the thrusters of columns
    ``column0 .. column0 + 7`` (the branch they are routed to); the other columns of the row get no pulse
    (on-time and rise time 0). The table (4, cap, n_physical) and ``end_s`` (cap,) must have room for
    ``n + 1`` rows.
    """
    kept = 0
    for k in range(n):
        if end_s[k] > t_k:
            if kept != k:
                table[:, kept] = table[:, k]
                end_s[kept] = end_s[k]
            kept += 1
    start = t_k + delay_s
    end = -math.inf
    fires = False
    for i in range(on_s.size):
        end = max(end, start + on_s[i] + rise_s[i])
        fires = fires or on_s[i] > 0.0
    if end > t_k and fires:
        table[PULSE_START, kept] = start
        table[PULSE_ON, kept] = 0.0
        table[PULSE_RISE, kept] = 0.0
        table[PULSE_HALF_INV_RISE, kept] = _half_inverse(0.0)
        for i in range(on_s.size):
            table[PULSE_ON, kept, column0 + i] = on_s[i]
            table[PULSE_RISE, kept, column0 + i] = rise_s[i]
            table[PULSE_HALF_INV_RISE, kept, column0 + i] = _half_inverse(rise_s[i])
        end_s[kept] = end
        kept += 1
    return kept


@njit
def open_times(t_s: Array, table: Array, n: int) -> Array:
    """Cumulative open time ``∫_{-∞}^{t} p`` (B, n), s, at times ``t_s`` (B,), of the first ``n`` rows of ``table``."""
    out = np.empty((t_s.size, table.shape[2]))
    for b in range(t_s.size):
        t = t_s[b]
        for i in range(table.shape[2]):
            acc = 0.0
            for k in range(n):
                start = table[PULSE_START, k, i]
                r, hr = table[PULSE_RISE, k, i], table[PULSE_HALF_INV_RISE, k, i]
                up = _ramp_open_time(t - start, r, hr)
                down = _ramp_open_time(t - (start + table[PULSE_ON, k, i]), r, hr)
                acc += up - down
            out[b, i] = acc
    return out


@njit
def _open_time_of(t: float, table: Array, n: int, i: int) -> float:
    """Cumulative open time of thruster ``i`` alone at ``t``, s, for the fault window's share.

    The ramp-down is taken at ``(t - start) - T``, not ``t - (start + T)`` as in :func:`open_times`:
    the roundings of the numpy code this replaced, so the share inside the window is unchanged.
    """
    acc = 0.0
    for k in range(n):
        x = t - table[PULSE_START, k, i]
        r, hr = table[PULSE_RISE, k, i], table[PULSE_HALF_INV_RISE, k, i]
        acc += _ramp_open_time(x, r, hr) - _ramp_open_time(x - table[PULSE_ON, k, i], r, hr)
    return acc


@njit
def _with_fault(value: float, t0: float, t1: float, table: Array, n: int, fault: Array) -> float:
    """``value``, the faulty thruster's nominal open time over ``[t0, t1)`` (s), with its share inside the
    window of ``fault`` replaced by eq. (30) (:func:`thrusters.delivered_open_time`), split exactly at onset
    and end; ``value`` itself when the window misses the interval."""
    i = int(fault[FAULT_INDEX])
    lo = min(max(fault[FAULT_ONSET], t0), t1)  # the part [lo, hi) of the interval inside the window
    hi = min(max(fault[FAULT_END], t0), t1)
    overlap = hi - lo
    if overlap > 0.0:
        inside = _open_time_of(hi, table, n, i) - _open_time_of(lo, table, n, i)
        return value + (delivered_open_time(fault[FAULT_BIAS], fault[FAULT_GAIN], inside, overlap) - inside)
    return value


@njit
def pulse_integrals(boundaries_s: Array, table: Array, n: int, fault: Array) -> Array:
    """Delivered open time (S, n), s, over each interval ``[b_j, b_{j+1})`` of ``boundaries_s`` (S+1,), increasing.

    The pulses are the first ``n`` rows of ``table`` (:func:`pulse_table`). Inside the window of
    ``fault`` (:meth:`ThrusterFault.parameters`, :data:`thrusters.NO_FAULT` for none) the faulty
    thruster's share is replaced by eq. (30) (:func:`thrusters.delivered_open_time`), split exactly
    at onset and end.
    """
    b = boundaries_s
    cum = open_times(b, table, n)
    S = b.size - 1
    integ = np.empty((S, cum.shape[1]))
    for j in range(S):
        for i in range(cum.shape[1]):
            integ[j, i] = cum[j + 1, i] - cum[j, i]
    i = int(fault[FAULT_INDEX])
    if i < 0:
        return integ
    for j in range(S):
        integ[j, i] = _with_fault(integ[j, i], b[j], b[j + 1], table, n, fault)
    return integ


@njit
def cut_at_valves(integ: Array, boundaries_s: Array, table: Array, n: int, fault: Array, cut_s: Array) -> None:
    """Stop each thruster at its valve's cut time: rewrites ``integ`` (S, n_physical) of :func:`pulse_integrals`.

    Thruster i gets no propellant from ``cut_s[i]`` (s; ``inf`` while its valve is open), whatever its
    fault: over the intervals ``[b_j, b_{j+1})`` of ``boundaries_s`` (S+1,) after the cut it delivers
    nothing, and over the interval the cut falls in only its open time over ``[b_j, cut)``, with the
    fault of eq. (30) applied to that part (:func:`pulse_integrals` on the truncated interval).
    """
    b = boundaries_s
    S = b.size - 1
    faulty = int(fault[FAULT_INDEX])
    for i in range(integ.shape[1]):
        cut = cut_s[i]
        if cut >= b[S]:
            continue
        for j in range(S):
            if cut <= b[j]:
                integ[j, i] = 0.0
            elif cut < b[j + 1]:
                nominal = _open_time_of(cut, table, n, i) - _open_time_of(b[j], table, n, i)
                integ[j, i] = nominal if i != faulty else _with_fault(nominal, b[j], cut, table, n, fault)


def command_arrays(command: CommandSample) -> tuple[Array, Array, float]:
    """On-times (8,), rise times (8,) and delay, s, of one command; validated.

    Raises
    ------
    ValueError
        If an array has the wrong shape or a negative or non-finite entry, or the delay is negative.
    """
    on, rise, delay, shaped = command_fields(command)
    error = validity_error(on, rise, delay) if shaped else SHAPE_ERROR
    if error != 0:
        raise_for_command(command, error)
    return on, rise, delay


_THRUSTER_SHAPE = (N_THRUSTERS,)
SHAPE_ERROR = -1
"""The code of a command whose on-times or rise times are not (8,), beside those of :func:`validity_error`."""


def command_fields(command: CommandSample) -> tuple[Array, Array, float, bool]:
    """On-times, rise times (as float arrays) and delay, s, of one command, and whether both arrays are (8,)."""
    on = np.asarray(command.on_times_s, dtype=float)
    rise = np.asarray(command.rise_times_s, dtype=float)
    return on, rise, float(command.delay_s), on.shape == rise.shape == _THRUSTER_SHAPE


def raise_for_command(command: CommandSample, error: int) -> None:
    """Raise the ValueError of the :func:`validity_error` code ``error`` (or :data:`SHAPE_ERROR`) of ``command``."""
    on, rise, delay, _ = command_fields(command)
    raise ValueError(_command_error(command, error, on, rise, delay))


def _command_error(command: CommandSample, error: int, on: Array, rise: Array, delay: float) -> str:
    """The message of the :func:`validity_error` code ``error`` (-1: a wrong shape) of ``command``."""
    prefix = f"command at t={command.t_s}:"
    if error == SHAPE_ERROR:
        name, a = ("on_times_s", on) if on.shape != _THRUSTER_SHAPE else ("rise_times_s", rise)
        return f"{prefix} {name} must have shape ({N_THRUSTERS},), got {a.shape}"
    if error == 3:
        return f"{prefix} delay_s={delay} must be finite and >= 0"
    name, a = ("on_times_s", on) if error == 1 else ("rise_times_s", rise)
    return f"{prefix} {name}={a} must be finite and >= 0"


def command_pulses(command: CommandSample) -> tuple[Array, Array, Array]:
    """Pulse start times, on-times and rise times, each (8,), s, of one command; validated.

    Raises
    ------
    ValueError
        If an array has the wrong shape or a negative or non-finite entry, or the delay is negative.
    """
    on, rise, delay = command_arrays(command)
    return np.full(N_THRUSTERS, float(command.t_s) + delay), on, rise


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
        self._table = pulse_table(
            np.ascontiguousarray(self.start_s), np.ascontiguousarray(self.on_s), np.ascontiguousarray(self.rise_s)
        )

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
        t = np.asarray(t_s, dtype=float)
        out = open_times(np.ascontiguousarray(t.ravel()), self._table, self.start_s.shape[0])
        return out.reshape((*t.shape, N_THRUSTERS))

    def integrals_on_grid(self, boundaries_s: Array, fault: ThrusterFault | None = None) -> Array:
        """Delivered open time (S, 8), s, over each interval ``[b_j, b_{j+1})`` of ``boundaries_s`` (S+1,).

        With a fault, the faulty thruster's share inside the fault window is replaced by
        eq. (30) (:meth:`ThrusterFault.delivered_integral`), split exactly at onset and end
        (:func:`pulse_integrals`).
        """
        b = np.asarray(boundaries_s, dtype=float)
        if b.ndim != 1 or b.size < 2 or np.any(np.diff(b) <= 0):
            raise ValueError(f"boundaries_s must be 1-D, increasing, with at least 2 entries, got {b}")
        return pulse_integrals(np.ascontiguousarray(b), self._table, self.start_s.shape[0], fault_parameters(fault))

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
