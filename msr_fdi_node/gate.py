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

The checks themselves are compiled kernels, :func:`nav_validity` (the NAV sample's own flag) and
:func:`sample_validity` (its numbers and its command), which a scheme's own compiled step may call directly
(the paper's :class:`~msr_fdi_node.fdi.Fdi` does, and its replay over a flight's columns);
:meth:`SampleGate.read` is the Python half that turns the records' fields into the float64 arrays they take.
"""

from __future__ import annotations

import math
from collections import OrderedDict, deque
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from msr_common.jit import njit
from msr_common.rotations import relative_dcm
from msr_common.samples import CommandSample, NavSample
from msr_common.wire import NS, to_ns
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


def stamps_ns(t_s: Array) -> NDArray[np.int64]:
    """(K,) times ``t_s`` (s) as integer-nanosecond stamps, elementwise :func:`msr_common.wire.to_ns`.

    Raises
    ------
    ValueError : if a time is not finite (it has no stamp).
    """
    t = np.asarray(t_s, dtype=np.float64)
    if not np.isfinite(t).all():
        raise ValueError(f"time {t[~np.isfinite(t)][0]} s has no stamp: times must be finite")
    return np.rint(t * NS).astype(np.int64)  # round half to even, as Python's round in to_ns


@njit
def match_stamps(
    nav_measurement_ns: NDArray[np.int64], command_ns: NDArray[np.int64], history: int
) -> NDArray[np.int64]:
    """The pairs a :class:`CommandMatcher` hands over when NAV sample k arrives just before command k.

    ``nav_measurement_ns`` (K,) are the NAV samples' measurement stamps in arrival order; ``command_ns``
    (K,) the command stamps, strictly increasing. Returns (P,) the index of the command handed over with
    each of the first P NAV samples (P <= K: the rest still wait for theirs at the end), -1 for none.
    """
    k_total = nav_measurement_ns.shape[0]
    matched = np.full(k_total, -1, dtype=np.int64)
    answered = 0
    for k in range(k_total):
        for n_commands in (k, k + 1):  # after NAV k arrives, then after command k
            first = max(0, n_commands - history)
            while answered <= k:
                t_m = nav_measurement_ns[answered]
                j = first + np.searchsorted(command_ns[first:n_commands], t_m)
                found = j < n_commands and command_ns[j] == t_m
                if not found and (n_commands == 0 or command_ns[n_commands - 1] <= t_m):
                    break
                matched[answered] = j if found else -1
                answered += 1
    return matched[:answered]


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


NO_COMMAND_GIVEN = 0
"""``command`` argument of :func:`sample_validity`: there is none."""
COMMAND_UNREADABLE = 1
"""The command's open rates or stamp cannot be read as numbers, or have the wrong length."""
COMMAND_READ = 2
"""The command's open rates and stamp were read (their values are checked by the kernel)."""

_VALID = int(Validity.VALID)
_NAV_INVALID = int(Validity.REJECTED_NAV_INVALID)
_NONFINITE = int(Validity.REJECTED_NONFINITE)
_OUT_OF_ORDER = int(Validity.REJECTED_OUT_OF_ORDER)
_DUPLICATE = int(Validity.REJECTED_DUPLICATE)
_NO_COMMAND = int(Validity.NO_COMMAND)
_NS = float(NS)
_FLOAT = np.dtype(np.float64)

Read = tuple[float, float, Array, Array, Array, int, Array, float]
"""What :meth:`SampleGate.read` gives: t_m, nav.t_s, y_m (3,), Q_chs (4,), Q_tgt (4,), command state,
open rates (n_thr,) and command stamp, s (the arguments of :func:`sample_validity` before the gate's own)."""


@njit
def all_finite(a: Array) -> bool:
    """Every value of ``a`` (any shape) is finite (np.all(np.isfinite(a)) without the temporary)."""
    for v in a.flat:
        if not np.isfinite(v):
            return False
    return True


@njit
def nav_validity(nav_valid: bool) -> int:
    """The gate's first check, on the NAV sample's own flag: ``VALID`` (go on checking) or ``REJECTED_NAV_INVALID``.

    :meth:`SampleGate.read` makes it on a record; a compiled loop over columns, on each row's flag.
    """
    return _VALID if nav_valid else _NAV_INVALID


@njit
def sample_validity(
    t_s: float,
    nav_t_s: float,
    lidar_m: Array,
    q_chaser: Array,
    q_target: Array,
    command: int,
    open_rates: Array,
    command_t_s: float,
    last_t_s: float,
    ts_s: float,
    body_to_lvlh: Array,
) -> int:
    """The :class:`~msr_fdi_node.validity.Validity` code of a read sample (the checks of :class:`SampleGate`).

    Parameters
    ----------
    t_s, nav_t_s : float
        Measurement and publication times of the NAV sample, s.
    lidar_m : (3,) ndarray
        y_m, m.
    q_chaser, q_target : (4,) ndarray
        Q_chs and Q_tgt, scalar last.
    command : int
        :data:`NO_COMMAND_GIVEN`, :data:`COMMAND_UNREADABLE` or :data:`COMMAND_READ`.
    open_rates : (n_thr,) ndarray
        The command's open rates (any values unless ``command`` is :data:`COMMAND_READ`).
    command_t_s : float
        The command's stamp, s.
    last_t_s : float
        Measurement time of the last admitted sample, s; NaN for none.
    ts_s : float
        Control period, s.
    body_to_lvlh : (3, 3) ndarray
        Output: R(Q_tgt, Q_chs) of eq. (28), written only when the sample is admitted (code VALID).
    """
    if not (np.isfinite(t_s) and np.isfinite(nav_t_s)):
        return _NONFINITE
    if not (all_finite(lidar_m) and all_finite(q_chaser) and all_finite(q_target)):
        return _NONFINITE
    if not np.isnan(last_t_s):
        dt = t_s - last_t_s
        if abs(dt) <= 1e-6 * ts_s:
            return _DUPLICATE
        if dt < 0:
            return _OUT_OF_ORDER
    if command == NO_COMMAND_GIVEN:
        return _NO_COMMAND
    if command != COMMAND_READ or not all_finite(open_rates) or not np.isfinite(command_t_s):
        return _NONFINITE
    if np.rint(command_t_s * _NS) != np.rint(t_s * _NS):  # msr_common.wire.to_ns: the stamps differ
        return _NO_COMMAND
    R = relative_dcm(q_target, q_chaser)
    if R is None:
        return _NONFINITE
    body_to_lvlh[:, :] = R
    return _VALID


def _vector(value: object, n: int) -> Array | None:
    """``value`` as a float64 array (itself when it is one), or None unless its shape is (n,); raises as np.asarray."""
    a = value if type(value) is np.ndarray and value.dtype == _FLOAT else np.asarray(value, dtype=_FLOAT)
    return a if a.shape == (n,) else None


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
        self.state = np.full(1, math.nan)
        """(1,) the last admitted measurement time, s (an array, so that a compiled step can advance it)."""
        self._no_rates = np.zeros(self.n_thr)

    @property
    def last_t_s(self) -> float:
        """Measurement time of the last admitted sample, s; NaN before the first (and after ``reset``)."""
        return float(self.state[0])

    @last_t_s.setter
    def last_t_s(self, t_s: float) -> None:
        self.state[0] = t_s

    def reset(self) -> None:
        """Forget the last admitted time."""
        self.state[0] = math.nan

    def read(self, nav: NavSample, command: CommandSample | None) -> Read | Rejected:
        """The numbers :func:`sample_validity` checks, or why they cannot be read (the first checks); never raises.

        Arrays that already are float64 are passed on as they are, not copied.
        """
        try:
            t = float(nav.measurement_t_s)
        except (TypeError, ValueError):
            return Rejected(math.nan, Validity.REJECTED_NONFINITE)
        code = nav_validity(bool(nav.valid))
        if code != _VALID:
            return Rejected(t, Validity(code))
        y_m = q_c = q_t = None
        try:
            y_m = _vector(nav.lidar_position_m, 3)
            q_c = _vector(nav.q_chaser, 4)
            q_t = _vector(nav.q_target, 4)
        except (TypeError, ValueError):
            pass
        if y_m is None or q_c is None or q_t is None:
            return Rejected(t, Validity.REJECTED_NONFINITE)
        t_nav = float(nav.t_s) if math.isfinite(t) else math.nan  # as the checks read it: not when t is not finite
        state, u_thr, t_cmd = NO_COMMAND_GIVEN, self._no_rates, 0.0
        if command is not None:
            try:
                rates = _vector(command.open_rates, self.n_thr)
                t_cmd = float(command.t_s)
            except (TypeError, ValueError):
                rates = None
            if rates is None:
                state = COMMAND_UNREADABLE
            else:
                state, u_thr = COMMAND_READ, rates
        return t, t_nav, y_m, q_c, q_t, state, u_thr, t_cmd

    def admit(self, nav: NavSample, command: CommandSample | None) -> Admitted | Rejected:
        """The checked sample, or why it was rejected (see the class doc); never raises."""
        read = self.read(nav, command)
        if type(read) is Rejected:
            return read
        t, _, y_m, _, _, _, u_thr, _ = read
        R = np.empty((3, 3))
        code = sample_validity(*read, self.state[0], self.ts_s, R)
        if code != _VALID:
            return Rejected(t, Validity(code))
        previous = self.last_t_s
        self.state[0] = t
        return Admitted(t, y_m, u_thr, R, command, previous)
