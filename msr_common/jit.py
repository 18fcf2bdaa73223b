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

Setting ``NUMBA_DISABLE_JIT=1`` runs the same functions as plain Python (for a debugger or a
coverage run); the results are then those of CPython floats and numpy.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numba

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


def njit(fn: F) -> F:
    """``fn`` compiled in nopython mode with :data:`OPTIONS` (lazily, on its first call per signature)."""
    return numba.njit(**OPTIONS)(fn)
