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

from msr_common.samples import DETECTED_BY_SEQUENTIAL, DETECTED_BY_THRESHOLD, CommandSample, FdiSample, NavSample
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
