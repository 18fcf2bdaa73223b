"""Faults of the graph: each node killed (SIGKILL) at a random sim time, and a stopped recorder (SIGSTOP).

The run must end within 5 s with exit 1 naming the node, leave no process and no Fast DDS
shared-memory file of its nodes, and keep the bag readable up to the fault: closed by the recorder
when another node died, recovered up to its last complete chunk when the recorder itself was killed.
The kill step is drawn from a seeded generator and printed (``pytest -s`` shows it).
"""

from __future__ import annotations

import os
import random
import signal
import time
import warnings
from pathlib import Path

import pytest
from hardening_helpers import current_step, leftovers, node_pid, start_msr, wait_for_step

from msr_common import topics
from msr_orchestrator.bag.reader import PartialBagWarning, check, raw_messages
from msr_orchestrator.graph.processes import MODULES, node_processes

pytestmark = pytest.mark.graph

SEED = 20240611
ARGS = ("--speed", "20", "--set", "time.duration_s=40", "--set", "fault.onset_s=30")
"""400 steps paced at 20x (2 s of stepping): the kill lands mid-run whatever the machine's load."""
CHUNK_STEPS = 100
"""About how many 0.1 s steps one 256 KiB chunk of the bag holds (2.7 kB per step)."""


def _environ(pid: int) -> dict[str, str]:
    entries = Path(f"/proc/{pid}/environ").read_bytes().decode(errors="replace").split("\0")
    return dict(e.split("=", 1) for e in entries if "=" in e)


def _clock_stamps(bag: Path) -> list[int]:
    return [t for topic, t, _ in raw_messages(bag, [topics.CLOCK])]


@pytest.mark.parametrize(
    ("node", "sig"),
    [
        (topics.DYNAMICS, signal.SIGKILL),
        (topics.NAV, signal.SIGKILL),
        (topics.GNC, signal.SIGKILL),
        (topics.FDI, signal.SIGKILL),
        (topics.RECORDER, signal.SIGKILL),
        (topics.RECORDER, signal.SIGSTOP),
    ],
    ids=["kill-dynamics", "kill-nav", "kill-gnc", "kill-fdi", "kill-recorder", "stop-recorder"],
)
def test_a_node_fault_ends_the_run_naming_it_and_leaves_nothing(tmp_path: Path, node: str, sig: signal.Signals) -> None:
    step = random.Random(f"{SEED}-{node}-{sig.name}").randrange(200, 300)
    print(f"\n{node}: {sig.name} at step {step} (sim time {step / 10:.1f} s)")
    run_dir = tmp_path / "run"
    stall = ("--stall-timeout", "2") if sig == signal.SIGSTOP else ()
    p = start_msr("stuck_open.yaml", run_dir, *ARGS, *stall)
    try:
        wait_for_step(run_dir, step)
        pid = node_pid(run_dir, MODULES[node])
        assert pid is not None
        envs = [_environ(q) for q in node_processes(run_dir)]
        assert len(envs) == 5 and all(e["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" for e in envs)
        assert len({e["ROS_DOMAIN_ID"] for e in envs}) == 1  # the run's own leased domain
        t0 = time.monotonic()
        os.kill(pid, sig)
        at = current_step(run_dir)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    took = time.monotonic() - t0
    print(f"{node}: {sig.name} at step {at}; msr-run exited {p.returncode} {took:.2f} s later")
    assert p.returncode == 1, err
    assert "Traceback" not in err
    if sig == signal.SIGKILL:
        assert f"node {node} killed by SIGKILL" in err, err
        assert took < 5.0
    else:
        assert f"node {node}" in err and "is stopped" in err, err
        assert took < 2.0 + 5.0  # the stall timeout, then a clean stop
    procs, left, used = leftovers(run_dir)
    assert procs == [] and left == [], (procs, left)
    assert used >= 5 * 6  # each node's data segment and two ports, each with its lock
    bag = run_dir / "bag"
    if node == topics.RECORDER and sig == signal.SIGKILL:
        assert "lacks its summary" in err
        checked = check(bag)
        assert not checked.complete and checked.problems[0].startswith("no summary")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            stamps = _clock_stamps(bag)
        assert [type(w.message) for w in caught] == [PartialBagWarning]
        assert caught[0].message.recovered == checked.messages > 0
        print(f"{node}: {checked.messages} messages recovered, {len(stamps)} /clock of the {at} steps run")
        # everything up to the last complete chunk: at most one chunk and the recorder's lag are lost
        assert at - CHUNK_STEPS - topics.RECORDER_LAG_STEPS - 20 < len(stamps) <= at + 1
    else:
        checked = check(bag)
        assert checked.complete, checked.problems
        stamps = _clock_stamps(bag)
        print(f"{node}: bag closed with {checked.messages} messages, {len(stamps)} /clock of the {at} steps run")
        assert len(stamps) >= min(at, step) - topics.RECORDER_LAG_STEPS
    assert stamps == [k * 100_000_000 for k in range(len(stamps))]  # from the start, no gap
