"""The paper's threshold test as the fast first alarm, the GLR for everything else (``fdi.scheme: paper+glr``).

How the two combine
-------------------
Both run on every sample. A fault is declared at the first alarm of either: decision (32) on ‖r(k)‖
(fast for a large excess thrust such as a stuck-open thruster) or the GLR's sequential test (which
alone sees the small deficits). Isolation, fault kind, magnitude and onset are the GLR's: when the
threshold test declares first, the GLR is told (:meth:`GlrScheme.declare`) and starts confirming its
best hypothesis at once. The status carries the paper's residual, J_T, σ and correlations, the GLR's
statistic, scores and estimates, and which test declared (``detected_by``).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from msr_common.columns import CommandColumns, NavColumns
from msr_common.samples import (
    DETECTED_BY_SEQUENTIAL,
    DETECTED_BY_THRESHOLD,
    CommandSample,
    FdiSample,
    FdiTrace,
    NavSample,
)
from msr_fdi_node.fdi import Fdi
from msr_fdi_node.glr import GlrScheme


class PaperAndGlr:
    """The paper's :class:`~msr_fdi_node.fdi.Fdi` and a :class:`~msr_fdi_node.glr.GlrScheme`, combined (module doc).

    Parameters
    ----------
    paper : Fdi
        Its decision (32) is the first alarm; its isolation is reported (σ, correlations) but not used.
    glr : GlrScheme
        Its test is the second alarm; its isolation, kind, magnitude and onset are the scheme's.
    """

    def __init__(self, paper: Fdi, glr: GlrScheme) -> None:
        self.paper = paper
        self.glr = glr
        self.reset()

    @property
    def threshold(self) -> float:
        """J_T of decision (32), m (the GLR's threshold is in each status's ``statistic_threshold``)."""
        return self.paper.threshold

    def reset(self) -> None:
        """Forget every sample seen (as constructed)."""
        self.paper.reset()
        self.glr.reset()
        self.detected_by = 0

    def describe(self) -> list[str]:
        """The paper's design report and the GLR's settings, one line each."""
        return [*self.paper.describe(), *self.glr.describe(), "paper+glr: first alarm of either; GLR isolation"]

    def step(self, nav: NavSample, command: CommandSample | None) -> FdiSample:
        """Both schemes on this sample; the combined status (module doc)."""
        first = self.paper.step(nav, command)
        if first.detected and not self.glr.detected:
            self.glr.declare(first.detection_time_s)
            self.detected_by = self.detected_by or DETECTED_BY_THRESHOLD
        second = self.glr.step(nav, command)
        if second.detected and not self.detected_by:
            self.detected_by = DETECTED_BY_SEQUENTIAL
        detection_time_s = second.detection_time_s
        if first.detected:
            detection_time_s = (
                min(first.detection_time_s, detection_time_s) if second.detected else first.detection_time_s
            )
        return FdiSample.fast(
            **{
                **vars(second),
                "residual": first.residual,
                "residual_norm": first.residual_norm,
                "threshold": first.threshold,
                "sigma": first.sigma,
                "correlations": first.correlations,
                "armed": first.armed or second.armed,
                "detected": first.detected or second.detected,
                "detection_time_s": detection_time_s,
                "detected_by": self.detected_by,
            }
        )

    def replay(self, navs: NavColumns, commands: CommandColumns, matched: NDArray[np.int64]) -> FdiTrace:
        """:meth:`step` on NAV sample k with command ``matched[k]`` (-1: none), k = 0..P-1: the same statuses, as
        a trace, and the same state after, from the two schemes' compiled replays.

        The paper's test never reads the GLR, so it replays alone. The GLR reads the paper's test only through
        the one declaration :meth:`step` makes, at the first sample where the paper has declared and the GLR has
        not: the GLR replays the samples before it, is told, and replays the rest.
        """
        first = self.paper.replay(navs, commands, matched)
        p = matched.shape[0]
        declared = np.flatnonzero(first.detected)
        told = -1  # the sample before whose GLR step the GLR is told of the paper's declaration, -1 never
        if declared.size == 0:
            second = self.glr.replay(navs, commands, matched)
        else:
            i = int(declared[0])
            head = self.glr.replay(navs.rows(0, i), commands, matched[:i])
            if not self.glr.detected:
                self.glr.declare(float(first.detection_time_s[i]))  # type: ignore[index]
                told = i
            second = FdiTrace.concatenate([head, self.glr.replay(navs.rows(i, p), commands, matched[i:])])
        detected_by = np.full(p, self.detected_by, dtype=np.int64)
        if not self.detected_by:
            if told >= 0:
                detected_by[told:] = DETECTED_BY_THRESHOLD
            elif second.detected.any():
                detected_by[int(np.argmax(second.detected)) :] = DETECTED_BY_SEQUENTIAL
        if p:
            self.detected_by = int(detected_by[-1])
        t_first, t_second = first.detection_time_s, second.detection_time_s
        assert t_first is not None and t_second is not None  # compiled replays carry the record's fields
        earlier = np.where(t_second < t_first, t_second, t_first)  # min(t_first, t_second), as in step
        return dataclasses.replace(
            second,
            residual=first.residual,
            residual_norm=first.residual_norm,
            threshold=first.threshold,
            sigma=first.sigma,
            correlations=first.correlations,
            armed=first.armed | second.armed,
            detected=first.detected | second.detected,
            detection_time_s=np.where(first.detected, np.where(second.detected, earlier, t_first), t_second),
            detected_by=detected_by,
        )
