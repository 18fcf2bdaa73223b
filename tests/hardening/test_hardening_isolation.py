"""Two ``msr-run`` at once do not hear each other: each bag equals the bag of the same run alone.

Two different cases (the stuck-open scenario, 40 s, seed 1; the fault-free one, 50 s, seed 2) run
alone one after the other, then both at the same time. Any cross-talk would add the other run's
messages to a bag (other counts), or change what a node computed from what it heard (other bytes,
another FDI result).
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from hardening_helpers import SHORT, leftovers, run_msr, start_msr

from msr_common import topics
from msr_orchestrator.bag.reader import raw_messages

pytestmark = pytest.mark.graph

CASES = {
    "stuck_open": ("stuck_open.yaml", (*SHORT, "--seed", "1")),
    "fault_free": ("fault_free.yaml", ("--set", "time.duration_s=50", "--seed", "2")),
}


def _payloads(bag: Path) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {}
    for topic, _, raw in raw_messages(bag):
        out.setdefault(topic, []).append(raw)
    return out


def test_two_runs_at_once_record_only_their_own_messages(tmp_path: Path, short_run: Path) -> None:
    # the stuck-open case alone is the session's short run (the same arguments)
    alone = {"stuck_open": json.loads((short_run / "result.json").read_text())}
    scenario, args = CASES["fault_free"]
    res = run_msr(scenario, tmp_path / "alone-fault_free", *args, "--json")
    assert res.returncode == 0, res.stderr
    alone["fault_free"] = res.json
    procs = {
        name: start_msr(scenario, tmp_path / f"together-{name}", *args, "--json")
        for name, (scenario, args) in CASES.items()
    }
    together = {}
    for name, p in procs.items():
        try:
            out, err = p.communicate(timeout=300)
        except subprocess.TimeoutExpired:
            p.kill()
            raise
        assert p.returncode == 0, err
        together[name] = json.loads(out)
    for name in CASES:
        a, b = alone[name], together[name]
        assert b["fdi"] == a["fdi"], name
        assert b["final_relative_position_m"] == a["final_relative_position_m"], name
        pa, pb = _payloads(Path(a["bag"])), _payloads(Path(b["bag"]))
        assert {t: len(v) for t, v in pb.items()} == {t: len(v) for t, v in pa.items()}, name
        for topic in pa:
            assert pb[topic] == pa[topic], (name, topic)
        procs_left, shm_left, _ = leftovers(tmp_path / f"together-{name}")
        assert procs_left == [] and shm_left == []
    # the two cases differ, so a message of one in the other's bag could not go unnoticed
    assert alone["stuck_open"]["fdi"]["isolated_thruster"] == 1 and alone["fault_free"]["fdi"]["detected"] is False
    n_open = len(_payloads(Path(alone["stuck_open"]["bag"]))[topics.CLOCK])
    n_free = len(_payloads(Path(alone["fault_free"]["bag"]))[topics.CLOCK])
    assert (n_open, n_free) == (401, 501)
