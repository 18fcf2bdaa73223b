"""When thruster management may step a NAV sample in a closed-loop graph: once it holds its recovery decision.

The timing contract of the recovery (``msr_fdir``): the decision stamped ``t_{k-1}`` (the answer to the FDI
status of the NAV sample published at ``t_{k-1}``) is applied before the NAV sample published at ``t_k`` is
stepped, so the command of ``[t_k, t_{k+1})`` is computed on the thrusters and guidance it decided. The two
arrive on different topics in either order; :class:`DecisionGate` keeps both by period index and hands each
NAV sample over with its decision as soon as the pair is complete. The first NAV sample of the run needs none
(no FDI status precedes it).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator

from msr_common.samples import FdirDecision, NavSample


class DecisionGate:
    """NAV samples waiting for the decision stamped one control period before them, in publication order.

    Parameters
    ----------
    ts : control period Ts, s (the grid both stamps lie on).
    """

    def __init__(self, ts: float) -> None:
        self.ts = float(ts)
        self._navs: deque[NavSample] = deque()
        self._decisions: dict[int, FdirDecision] = {}
        self._first = True

    def _period(self, t_s: float) -> int:
        return round(t_s / self.ts)

    def add_nav(self, nav: NavSample) -> None:
        """Queue ``nav`` for its decision."""
        self._navs.append(nav)

    def add_decision(self, decision: FdirDecision) -> None:
        """Keep ``decision`` under the period of its stamp until its NAV sample is stepped."""
        self._decisions[self._period(decision.t_s)] = decision

    def ready(self) -> Iterator[tuple[NavSample, FdirDecision | None]]:
        """The queued NAV samples that can be stepped, oldest first, each with the decision to apply before it
        (``None`` for the first sample of the run). Stops at the first whose decision has not arrived."""
        while self._navs:
            nav = self._navs[0]
            decision = None
            if not self._first:
                decision = self._decisions.pop(self._period(nav.t_s) - 1, None)
                if decision is None:
                    return
            self._first = False
            yield self._navs.popleft(), decision
