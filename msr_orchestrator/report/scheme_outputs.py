"""How the FDI scheme's own outputs read, for the report and the live views alike.

Beside the paper's residual, threshold test (32) and isolation, a status carries what its scheme
computes (:class:`~msr_common.samples.FdiSample`): a sequential statistic and its threshold, which
test declared, and an estimated fault kind, magnitude (c or ψ of eq. 30) and onset. This module
names those codes and compares an estimate with the injected fault's truth; it imports no ROS and
no plotting, so ``msr-report``, ``msr-dashboard`` and ``msr-foxglove`` word them the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from msr_common.samples import DETECTED_BY_SEQUENTIAL, DETECTED_BY_THRESHOLD
from msr_common.scenario import Fault, FaultType
from msr_common.wire import FAULT_TYPES

DETECTED_BY_NAMES = {0: "none", DETECTED_BY_THRESHOLD: "threshold test (32)", DETECTED_BY_SEQUENTIAL: "sequential test"}
"""Name of each ``detected_by`` code."""
EXCESS_KINDS = frozenset({FaultType.STUCK_OPEN, FaultType.STUCK_AT})
"""Kinds whose magnitude is the delivered level c (stuck open: c = 1); the others give ψ (stuck closed: ψ = 1)."""


def detected_by_name(code: int) -> str:
    """``none``, ``threshold test (32)``, ``sequential test``, or ``unknown test N`` for a code of a newer scheme."""
    return DETECTED_BY_NAMES.get(int(code), f"unknown test {int(code)}")


def fault_kind(code: int) -> FaultType | None:
    """The fault kind of a ``fault_kind`` code (``FaultTruth.fault_type``'s), None for 0 or an unknown code."""
    return FAULT_TYPES.get(int(code))


def fault_kind_name(code: int) -> str:
    """``stuck_open`` ... ``loss_of_efficiency``, ``none`` for 0, ``unknown kind N`` otherwise."""
    kind = fault_kind(code)
    if kind is not None:
        return kind.value
    return "none" if int(code) == 0 else f"unknown kind {int(code)}"


def magnitude_symbol(kind: FaultType | None) -> str:
    """``c`` for the kinds of eq. (30) that deliver a level, ``ψ`` for those that lose a fraction; ``c/ψ`` unknown."""
    if kind is None:
        return "c/ψ"
    return "c" if kind in EXCESS_KINDS else "ψ"


def true_magnitude(fault: Fault) -> float:
    """The c or ψ of eq. (30) the injected ``fault`` has: 1 for stuck open and stuck closed, else its value."""
    if fault.value is not None:
        return float(fault.value)
    return 1.0


def _finite(x: float) -> bool:
    return math.isfinite(x)


def estimate_text(kind_code: int, magnitude: float, onset_s: float) -> str:
    """``stuck_at, c = 0.480, onset 1199.8 s``; the parts not estimated (NaN) are left out; ``none`` for kind 0."""
    if int(kind_code) == 0:
        return "none"
    kind = fault_kind(kind_code)
    parts = [fault_kind_name(kind_code)]
    if _finite(magnitude):
        parts.append(f"{magnitude_symbol(kind)} = {magnitude:.3f}")
    if _finite(onset_s):
        parts.append(f"onset {onset_s:.1f} s")
    return ", ".join(parts)


@dataclass(frozen=True)
class EstimateComparison:
    """A scheme's estimate set against the injected fault (None where either side has nothing to compare).

    Attributes
    ----------
    kind_right : bool or None
        The estimated kind is the injected one; None without an estimate or without a fault.
    magnitude_error : float or None
        Estimated minus true c or ψ, when both are known and the kinds agree (a c is no ψ).
    onset_error_s : float or None
        Estimated minus true onset, s.
    """

    kind_right: bool | None
    magnitude_error: float | None
    onset_error_s: float | None


def compare(kind_code: int, magnitude: float, onset_s: float, fault: Fault | None) -> EstimateComparison:
    """The estimate (``kind_code``, ``magnitude``, ``onset_s``; 0 and NaN: none) against the truth ``fault``."""
    if fault is None or int(kind_code) == 0:
        return EstimateComparison(None, None, None)
    kind = fault_kind(kind_code)
    right = kind == fault.type
    # comparing a c with a ψ would be a number without meaning, so only a matching kind gets an error
    magnitude_error = magnitude - true_magnitude(fault) if right and _finite(magnitude) else None
    onset_error = onset_s - fault.onset_s if _finite(onset_s) else None
    return EstimateComparison(right, magnitude_error, onset_error)


def comparison_text(kind_code: int, magnitude: float, onset_s: float, fault: Fault | None) -> str:
    """One sentence: the estimate and the truth side by side, with the errors, for the report and the dashboard."""
    estimate = estimate_text(kind_code, magnitude, onset_s)
    if fault is None:
        said = "no fault estimated" if estimate == "none" else f"estimated {estimate}"
        return f"{said} on a fault-free run"
    symbol = magnitude_symbol(fault.type)
    truth = f"{fault.type.value}, {symbol} = {true_magnitude(fault):.3f}, onset {fault.onset_s:.1f} s"
    if estimate == "none":
        return f"no fault estimated (truth: {truth})"
    c = compare(kind_code, magnitude, onset_s, fault)
    errors = ["kind right" if c.kind_right else "kind WRONG"]
    if c.magnitude_error is not None:
        errors.append(f"{symbol} error {c.magnitude_error:+.3f}")
    if c.onset_error_s is not None:
        errors.append(f"onset error {c.onset_error_s:+.2f} s")
    return f"estimated {estimate}; truth {truth} ({', '.join(errors)})"
