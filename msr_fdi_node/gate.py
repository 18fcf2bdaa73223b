"""What an FDI scheme is given per NAV sample: the command stamped at its measurement instant, and a checked sample.

Two halves of one rule, both keyed on the integer-nanosecond stamps the messages carry
(:func:`msr_common.wire.to_ns`, the rule that makes the graph equal the fast path):

* :class:`CommandMatcher`, held by whoever feeds a scheme (the FDI node, the fast path's replay): it keeps
  the last commands by stamp and hands each NAV sample over with the command stamped at its measurement
  instant. A NAV sample whose command has not arrived yet waits; one whose command never comes (a later
  command already arrived) is handed over with ``None``.
* :class:`SampleGate`, held by a scheme: it checks a (NAV sample, command) pair and either admits it, with
  the numbers the scheme reads, or names why not (a :class:`~msr_fdi_node.validity.Validity` code).

They are separate objects because their state belongs to different owners: the matcher's to the stream
of messages, the gate's (the last admitted time) to the scheme, which forgets it on ``reset``.
"""

from __future__ import annotations

import math
from collections import OrderedDict, deque
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from msr_common import rotations
from msr_common.samples import CommandSample, NavSample
from msr_common.wire import to_ns
from msr_fdi_node.validity import Validity

Array = NDArray[np.float64]

COMMAND_HISTORY = 64
"""Commands kept by stamp: NAV latency plus any reordering, in control periods."""


class CommandMatcher:
    """Commands by stamp and the NAV samples waiting for theirs, in arrival order.

    Parameters
    ----------
    history : int
        Commands kept (the oldest inserted stamp leaves first).
    """

    def __init__(self, history: int = COMMAND_HISTORY) -> None:
        self.history = int(history)
        self._commands: OrderedDict[int, CommandSample] = OrderedDict()
        self._pending: deque[NavSample] = deque()

    def add_command(self, command: CommandSample) -> None:
        """Keep ``command`` under its stamp (a repeated stamp replaces the command, keeping its place)."""
        self._commands[to_ns(command.t_s)] = command
        while len(self._commands) > self.history:
            self._commands.popitem(last=False)

    def add_nav(self, nav: NavSample) -> None:
        """Queue ``nav`` for its command."""
        self._pending.append(nav)

    def ready(self) -> Iterator[tuple[NavSample, CommandSample | None]]:
        """The queued NAV samples that can be answered, oldest first, each with its command or ``None``.

        Stops at the first sample whose command may still come: none stamped at its measurement instant
        is here, and the last command to arrive is not later than that instant.
        """
        while self._pending:
            nav = self._pending[0]
            t_m = to_ns(nav.measurement_t_s)
            command = self._commands.get(t_m)
            if command is None and (not self._commands or next(reversed(self._commands)) <= t_m):
                return
            self._pending.popleft()
            yield nav, command


@dataclass(frozen=True)
class Admitted:
    """A NAV sample and its command, checked, as the scheme reads them.

    Attributes
    ----------
    t_s : float
        Measurement time t_m, s (finite).
    lidar_position_m : (3,) ndarray
        y_m of eq. (28), target LVLH frame, m (finite).
    open_rates : (n_thr,) ndarray
        Commanded open rates u_thr of the command stamped at t_m (finite).
    body_to_lvlh : (3, 3) ndarray
        R(Q_tgt, Q_chs) of eq. (28): chaser-body vectors into the target LVLH frame.
    command : CommandSample
        The command itself (its on-times, rise times and delay, for a scheme that reads them).
    previous_t_s : float
        Measurement time of the sample admitted before, s; NaN for the first since construction or reset.
    """

    t_s: float
    lidar_position_m: Array
    open_rates: Array
    body_to_lvlh: Array
    command: CommandSample
    previous_t_s: float


@dataclass(frozen=True)
class Rejected:
    """Why a sample was not admitted: its measurement time (NaN if unreadable), s, and validity code."""

    t_s: float
    validity: Validity


def _finite(a: Array) -> bool:
    return bool(np.all(np.isfinite(a)))


class SampleGate:
    """Checks of a NAV sample and its command before a scheme uses them; remembers the last admitted time.

    In this order, the first that applies names the sample: nav.valid False (``REJECTED_NAV_INVALID``);
    a time, LIDAR value or quaternion that is not finite or has the wrong shape (``REJECTED_NONFINITE``);
    a measurement time equal to (within 1e-6 Ts, ``REJECTED_DUPLICATE``) or before
    (``REJECTED_OUT_OF_ORDER``) the last admitted one; no command (``NO_COMMAND``); open rates not finite
    or of the wrong length (``REJECTED_NONFINITE``); a command not stamped at the measurement instant
    (``NO_COMMAND``); a zero quaternion (``REJECTED_NONFINITE``).

    Parameters
    ----------
    ts_s : float
        Control period Ts, s.
    n_thr : int
        Thrusters (length of the open rates).
    """

    def __init__(self, ts_s: float, n_thr: int) -> None:
        self.ts_s = float(ts_s)
        self.n_thr = int(n_thr)
        self.last_t_s = math.nan
        """Measurement time of the last admitted sample, s; NaN before the first (and after ``reset``)."""

    def reset(self) -> None:
        """Forget the last admitted time."""
        self.last_t_s = math.nan

    def admit(self, nav: NavSample, command: CommandSample | None) -> Admitted | Rejected:
        """The checked sample, or why it was rejected (see the class doc); never raises."""
        try:
            t = float(nav.measurement_t_s)
        except (TypeError, ValueError):
            return Rejected(math.nan, Validity.REJECTED_NONFINITE)
        checked = self._check(t, nav, command)
        if isinstance(checked, Validity):
            return Rejected(t, checked)
        y_m, u_thr, R, matched = checked
        previous, self.last_t_s = self.last_t_s, t
        return Admitted(t, y_m, u_thr, R, matched, previous)

    def _check(
        self, t: float, nav: NavSample, command: CommandSample | None
    ) -> tuple[Array, Array, Array, CommandSample] | Validity:
        if not nav.valid:
            return Validity.REJECTED_NAV_INVALID
        try:
            y_m = np.asarray(nav.lidar_position_m, dtype=float)
            q_c = np.asarray(nav.q_chaser, dtype=float)
            q_t = np.asarray(nav.q_target, dtype=float)
            shapes_ok = y_m.shape == (3,) and q_c.shape == (4,) and q_t.shape == (4,)
        except (TypeError, ValueError):
            shapes_ok = False
        if not shapes_ok or not (math.isfinite(t) and math.isfinite(float(nav.t_s))):
            return Validity.REJECTED_NONFINITE
        if not (_finite(y_m) and _finite(q_c) and _finite(q_t)):
            return Validity.REJECTED_NONFINITE
        if not math.isnan(self.last_t_s):
            dt = t - self.last_t_s
            if abs(dt) <= 1e-6 * self.ts_s:
                return Validity.REJECTED_DUPLICATE
            if dt < 0:
                return Validity.REJECTED_OUT_OF_ORDER
        if command is None:
            return Validity.NO_COMMAND
        try:
            u_thr = np.asarray(command.open_rates, dtype=float)
            t_cmd = float(command.t_s)
        except (TypeError, ValueError):
            return Validity.REJECTED_NONFINITE
        if u_thr.shape != (self.n_thr,) or not _finite(u_thr) or not math.isfinite(t_cmd):
            return Validity.REJECTED_NONFINITE
        if to_ns(t_cmd) != to_ns(t):
            return Validity.NO_COMMAND
        R = rotations.relative_dcm(q_t, q_c)
        if R is None:
            return Validity.REJECTED_NONFINITE
        return y_m, u_thr, R, command
