"""Validity codes of an FDI status (the ``validity`` constants of ``msr_interfaces/msg/FdiStatus``).

Its own module, without the FDI's numerics, so a view can name the codes without importing the design.
"""

from __future__ import annotations

from enum import IntEnum


class Validity(IntEnum):
    """Validity code of a status (what was done with the sample)."""

    VALID = 0
    REJECTED_NONFINITE = 1
    REJECTED_OUT_OF_ORDER = 2
    REJECTED_DUPLICATE = 3
    MISSING_PREVIOUS = 4
    """Accepted; one or more samples were missing before it (propagated, see module doc)."""
    REJECTED_NAV_INVALID = 5
    NO_COMMAND = 6
