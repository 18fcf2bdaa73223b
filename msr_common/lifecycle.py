"""How the project's processes end together: the signals that stop a command, and children that die with it.

A node process started by a command must not outlive it, however the command ends: SIGINT, SIGTERM
and SIGHUP (a closed terminal, a dropped ssh session) are handled alike and stop the run cleanly;
SIGKILL or the OOM killer cannot be handled, so each child asks the kernel for SIGTERM when its
parent dies (``PR_SET_PDEATHSIG``, set between fork and exec) and the node runtime also watches its
parent's pid, for the window before that request and for what it cannot cover (a re-parented
process). Either way the child stops as on SIGTERM: the recorder closes its bag.
"""

from __future__ import annotations

import ctypes
import os
import signal
from collections.abc import Iterator
from contextlib import contextmanager

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""The signals every command and node treats as "stop cleanly"; the exit code is 128 + the signal."""


class RunInterruptedError(RuntimeError):
    """One of :data:`STOP_SIGNALS` arrived; the command stops what it started and exits ``128 + signum``."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum


@contextmanager
def interruptible() -> Iterator[None]:
    """Inside: any of :data:`STOP_SIGNALS` raises :class:`RunInterruptedError` in the main thread, so the
    ``finally`` blocks of the command stop its nodes and close what it writes; the handlers of before
    are restored on the way out."""

    def _raise(signum: int, _frame: object) -> None:
        raise RunInterruptedError(signum)

    previous = {s: signal.signal(s, _raise) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


EXIT_STRANGERS = 3
"""Exit code of a node that found processes not of its run speaking on its ROS domain."""
STRANGERS_SEEN = "strangers on this run's ROS domain: "
"""How that node's last log line introduces what it found (the launcher reads it back)."""

PARENT_PID_ENV = "MSR_PARENT_PID"
"""Set by the launcher in each child's environment: the pid the child must outlive no longer than."""

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def die_with_parent(signum: int = signal.SIGTERM) -> None:
    """Ask the kernel to send ``signum`` to this process when its parent dies (Linux ``prctl``).

    Meant as ``preexec_fn`` of :class:`subprocess.Popen` (it runs in the child between fork and exec,
    and the request survives exec). Elsewhere than Linux it does nothing; the parent-pid watch of
    :func:`parent_gone` still applies.
    """
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signum, 0, 0, 0)
    except (OSError, AttributeError):
        pass


def expected_parent() -> int | None:
    """The parent pid the launcher put in this process's environment, or None when started by hand."""
    try:
        return int(os.environ[PARENT_PID_ENV])
    except (KeyError, ValueError):
        return None


def parent_gone(expected: int | None) -> bool:
    """True when this process was started by ``expected`` and that process has ended (we were re-parented)."""
    return expected is not None and os.getppid() != expected
