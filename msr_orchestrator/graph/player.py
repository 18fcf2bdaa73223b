"""``msr_player``: plays a recorded bag back on sim time, as the nodes that recorded it.

Publishes every recorded topic except ``run.drop_topics``, the raw CDR bytes as recorded, in
log-time order, one step (one control period) at a time, ``/clock`` included. At ``run.speed``
> 0 the steps are paced to the wall clock. When an FDI node runs beside it (``msr-replay
--rerun-fdi``) the player keeps the dynamics' lockstep with it: the FDI may trail by at most
``FDI_LAG_STEPS`` samples, and the player finishes only when the last status has arrived, so a
rerun sees every sample exactly once, whatever the machine's load.

A damaged bag (a killed recorder's, one cut short) is played as far as it can be read
(:mod:`msr_orchestrator.bag.reader` recovers its complete chunks, and the warning goes to the log),
up to the last instant at which every played topic is still present, so that no node waits for a
message the bag lost.
"""

from __future__ import annotations

import warnings
from itertools import groupby
from pathlib import Path

from msr_common import topics
from msr_orchestrator.bag.reader import BagError, raw_messages
from msr_ros.msgdefs import import_type
from msr_ros.runtime import main_for
from msr_ros.time_owner import TimeOwnerNode

Message = tuple[str, int, bytes]


def bag_steps(bag: Path, drop: set[str]) -> list[list[Message]]:
    """The bag's messages ``(topic, log_time_ns, cdr)`` grouped by log time, in log-time order, up to the
    last log time every kept topic reaches (the whole bag unless it was cut short)."""
    try:
        out = [m for m in raw_messages(bag) if m[0] not in drop]
    except BagError as err:
        raise SystemExit(f"msr_player: {err}") from None
    last: dict[str, int] = {}
    for topic, t, _ in out:
        last[topic] = t
    end = min(last.values(), default=0)
    return [list(g) for _, g in groupby((m for m in out if m[1] <= end), key=lambda m: m[1])]


class PlayerNode(TimeOwnerNode):
    def __init__(self) -> None:
        super().__init__(topics.PLAYER)
        bag = Path(self._param("run.bag_in"))
        drop = set(self._param("run.drop_topics"))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            self.steps = bag_steps(bag, drop)
        for w in caught:
            self.get_logger().warning(str(w.message))
        if not self.steps:
            raise SystemExit(f"msr_player: {bag} holds no message to play")
        present = {m[0] for step in self.steps for m in step}
        self.pubs = {}
        for t in topics.TOPICS:
            if t.name in present:
                self.pubs[t.name] = self.publisher(import_type(t.type), t.name, stands_for=t.publisher)
        self.last = len(self.steps) - 1
        self.t0_ns = self.steps[0][0][1]
        self.k = -1
        self.navs_sent = 0
        self.clocks_sent = 0

    def _sim_offset_s(self, k: int) -> float:
        return (self.steps[k][0][1] - self.t0_ns) * 1e-9

    def poll(self) -> None:
        super().poll()
        if self.k < 0:
            if not self.graph_ready():
                return
            self.start_time()
        while self.k < self.last and self.followers_caught_up(self.navs_sent, self.clocks_sent):
            if self.due_in(self._sim_offset_s(self.k + 1)) > 0:
                return
            self.k += 1
            for topic, _, data in self.steps[self.k]:
                self.pubs[topic].publish(data)
                self.navs_sent += topic == topics.NAV_SOLUTION
                self.clocks_sent += topic == topics.CLOCK
            self.report(self.k, self.last)
        if self.k == self.last and self.followers_caught_up(self.navs_sent, self.clocks_sent, final=True):
            self.finished = True

    def spin_timeout(self) -> float:
        if self.speed > 0 and 0 <= self.k < self.last:
            return max(0.0, min(0.05, self.due_in(self._sim_offset_s(self.k + 1))))
        return 0.05


def main() -> None:
    main_for(PlayerNode)


if __name__ == "__main__":
    main()
