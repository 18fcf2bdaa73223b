"""Decision test (32), armed after the start-up transient and latched, and a reproducible choice of J_T."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from msr_common.jit import njit

Array = NDArray[np.float64]


T_START = 0
"""Index in a decision state array: the time of the generator's (re-)initialisation, s (NaN: not started)."""
DETECTION_TIME = 1
"""Index in a decision state array: the time of the declaration, s (NaN: none)."""


@njit
def is_armed(t_s: float, t_start_s: float, arming_s: float) -> bool:
    """The test is active at ``t_s``: finite, at least ``arming_s`` after ``t_start_s`` (s)."""
    return np.isfinite(t_s) and t_s - t_start_s >= arming_s - 1e-9


@njit
def decide(state: Array, t_s: float, norm: float, threshold: float, arming_s: float) -> bool:
    """Decision (32) on ‖r(k)‖₂ = ``norm`` (m) at ``t_s``, latched in ``state`` (2,); True only at the declaration."""
    if not np.isnan(state[DETECTION_TIME]) or not is_armed(t_s, state[T_START], arming_s) or not norm >= threshold:
        return False
    state[DETECTION_TIME] = t_s
    return True


class Decision:
    """Decision (32), ‖r(k)‖₂ ≥ J_T, tested only once armed and latched at the first declaration.

    The test is armed ``arming_s`` after :meth:`start` (the generator's initialisation), so the
    observer's start-up transient (initial velocity error) cannot declare a fault. Its state is
    the array ``state`` (:data:`T_START`, :data:`DETECTION_TIME`), which the compiled step of
    :class:`~msr_fdi_node.fdi.Fdi` advances with :func:`decide`.

    Parameters
    ----------
    threshold_m : float
        J_T, m; finite and > 0.
    arming_s : float
        Time from :meth:`start` to arming, s.
    """

    def __init__(self, threshold_m: float, arming_s: float) -> None:
        self.threshold = float(threshold_m)
        if not (math.isfinite(self.threshold) and self.threshold > 0):
            raise ValueError(f"Decision: threshold_m must be finite and > 0, got {self.threshold}")
        self.arming_s = float(arming_s)
        self.state = np.full(2, math.nan)
        self.reset()

    @property
    def t_start(self) -> float:
        """Time of the last :meth:`start`, s; NaN before."""
        return float(self.state[T_START])

    @property
    def detected(self) -> bool:
        """A fault has been declared (latched)."""
        return not math.isnan(self.state[DETECTION_TIME])

    @property
    def detection_time_s(self) -> float:
        """Time of the declaration, s; NaN if none."""
        return float(self.state[DETECTION_TIME])

    def reset(self) -> None:
        """Not started, nothing declared."""
        self.state[:] = math.nan

    def start(self, t_s: float) -> None:
        """(Re-)start the arming delay at ``t_s`` (the generator was (re-)initialised); a declaration stays."""
        self.state[T_START] = t_s

    def armed(self, t_s: float) -> bool:
        """The test is active at ``t_s`` (finite, at least ``arming_s`` after the start)."""
        return is_armed(float(t_s), self.state[T_START], self.arming_s)

    def update(self, t_s: float, norm: float) -> bool:
        """Test ‖r(k)‖₂ = ``norm`` (m) at ``t_s``; True only at the sample that declares."""
        return decide(self.state, float(t_s), float(norm), self.threshold, self.arming_s)


@dataclass(frozen=True)
class ThresholdSelection:
    """A threshold J_T and everything it was computed from.

    Attributes
    ----------
    value : float
        J_T, m.
    method : str
        ``"max"`` or ``"quantile"``.
    margin : float
        Multiplicative margin applied.
    base : float
        The statistic before the margin (largest max norm, or the quantile), m.
    per_run : (n_runs,) ndarray
        Largest fault-free ‖r‖ of each run, m.
    quantile : float | None
        The quantile level used (``"quantile"`` method).
    n_samples : int
        Residual norms the statistic was taken over.
    """

    value: float
    method: str
    margin: float
    base: float
    per_run: Array
    quantile: float | None
    n_samples: int

    def text(self) -> str:
        q = "" if self.quantile is None else f" q={self.quantile}"
        return (
            f"J_T = {self.value:.6g} m = {self.margin} x {self.base:.6g} m ({self.method}{q} over "
            f"{len(self.per_run)} fault-free runs, {self.n_samples} samples; per-run max "
            + ", ".join(f"{v:.4g}" for v in self.per_run)
            + ")"
        )


def _runs(norms_per_run: list[Array]) -> list[Array]:
    if len(norms_per_run) == 0:
        raise ValueError("threshold selection needs at least one fault-free run")
    runs = [np.asarray(r, dtype=float).ravel() for r in norms_per_run]
    for k, r in enumerate(runs):
        if r.size == 0:
            raise ValueError(f"threshold selection: run {k} has no residual norms")
        if not np.all(np.isfinite(r)):
            raise ValueError(f"threshold selection: run {k} has non-finite residual norms")
        if np.any(r < 0):
            raise ValueError(f"threshold selection: run {k} has negative values; pass norms ‖r(k)‖₂")
    return runs


def threshold_from_max(norms_per_run: list[Array], margin: float = 1.5) -> ThresholdSelection:
    """J_T = margin × the largest fault-free ‖r(k)‖₂ over all runs (seeds).

    Parameters
    ----------
    norms_per_run : list of (n_k,) arrays
        Fault-free residual norms, one array per run (seed), m; armed samples only.
    margin : float
        > 1; 1.5 by default (50 % above the worst fault-free value seen).
    """
    if not margin >= 1.0:
        raise ValueError(f"threshold_from_max: margin must be >= 1, got {margin}")
    runs = _runs(norms_per_run)
    per_run = np.array([float(np.max(r)) for r in runs])
    base = float(np.max(per_run))
    return ThresholdSelection(margin * base, "max", float(margin), base, per_run, None, int(sum(r.size for r in runs)))


def threshold_from_quantile(
    norms_per_run: list[Array], quantile: float = 0.9999, margin: float = 2.0
) -> ThresholdSelection:
    """J_T = margin × the ``quantile`` of all fault-free ‖r(k)‖₂ pooled over runs.

    Less sensitive to one outlying sample than :func:`threshold_from_max`, hence the larger
    default margin. ``numpy.quantile`` with its default (linear) interpolation.
    """
    if not 0.0 < quantile <= 1.0:
        raise ValueError(f"threshold_from_quantile: quantile must be in (0, 1], got {quantile}")
    if not margin >= 1.0:
        raise ValueError(f"threshold_from_quantile: margin must be >= 1, got {margin}")
    runs = _runs(norms_per_run)
    pooled = np.concatenate(runs)
    base = float(np.quantile(pooled, quantile))
    per_run = np.array([float(np.max(r)) for r in runs])
    return ThresholdSelection(
        margin * base, "quantile", float(margin), base, per_run, float(quantile), int(pooled.size)
    )
