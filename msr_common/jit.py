"""The project's one numba configuration: every per-step core is compiled with :func:`njit`.

Why these options:

- ``cache=True``: the machine code is written to ``.numba-cache/<sources hash>/`` inside the checkout (or under
  ``NUMBA_CACHE_DIR`` when set), so only the first process after a change pays for compilation. numba's own
  cache checks only the file of each compiled function, not the compiled functions it calls from other modules
  (a kernel of ``gnc.py`` keeps an old ``rotations.relative``); keying the folder on a hash of every core's
  source makes any change compile everything afresh instead of running stale machine code.
- no ``fastmath``: IEEE semantics, no reassociation and no fused multiply-adds, so a compiled core
  gives the same floats in every process that runs it (node graph, fast path, campaign workers) and
  stays within rounding of the readable numpy reference it replaces.
- ``error_model="numpy"``: a division by zero gives inf/nan as numpy does instead of raising, and
  the compiled loops need no exception checks on every division.
- ``nogil=True``: a worker thread (the node executors) can run a core while another holds the GIL.
- the cache writes under a lock of the folder (:class:`LockedCache`): processes compiling at once (the
  warm-up's two, campaign workers or the graph's nodes on an empty cache) each add entries to the same
  per-function index files.

Setting ``NUMBA_DISABLE_JIT=1`` runs the same functions as plain Python (for a debugger or a
coverage run); the results are then those of CPython floats and numpy.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numba
from numba.core.caching import FunctionCache

F = TypeVar("F", bound=Callable[..., Any])

ROOT = Path(__file__).resolve().parents[1]
CORE_PACKAGES = ("msr_common", "msr_dynamics_node", "msr_gnc_node", "msr_fdi_node")
"""The packages whose modules hold compiled cores or what they call."""


def sources_hash() -> str:
    """A hash of the source of every module of :data:`CORE_PACKAGES` (16 hex digits)."""
    digest = hashlib.sha256()
    for package in CORE_PACKAGES:
        for path in sorted((ROOT / package).glob("*.py")):
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


CACHE_DIR = Path(os.environ.get("NUMBA_CACHE_DIR") or ROOT / ".numba-cache") / sources_hash()
numba.config.CACHE_DIR = str(CACHE_DIR)

OPTIONS: dict[str, Any] = {"cache": True, "nogil": True, "error_model": "numpy", "fastmath": False}


class LockedCache(FunctionCache):
    """numba's cache of one compiled function, saving each new signature under an exclusive lock of the folder.

    numba adds a signature by reading the function's index, adding the entry and the next free data file's
    name, writing the index back, then the machine code: two processes adding different signatures of one
    function at once would both take the same data file, and one signature could then load the other's code.
    Loading needs no lock (each file is replaced whole, and an entry whose code is not yet written compiles).
    """

    def save_overload(self, sig: Any, data: Any) -> None:
        CACHE_DIR.mkdir(parents=True, exist_ok=True)
        with open(CACHE_DIR / ".lock", "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
            super().save_overload(sig, data)


def njit(fn: F) -> F:
    """``fn`` compiled in nopython mode with :data:`OPTIONS` (lazily, on its first call per signature)."""
    dispatcher = numba.njit(**OPTIONS)(fn)
    if not numba.config.DISABLE_JIT:
        dispatcher._cache = LockedCache(fn)  # in place of the FunctionCache that cache=True gave it
    return dispatcher
