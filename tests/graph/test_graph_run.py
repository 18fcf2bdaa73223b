"""The node graph end to end through ``msr-run``: recording, determinism, failures, signals.

Every test here starts real processes with loopback-only DDS on a domain of their own.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from conftest import msr_run_command, node_pid, run_msr, status_bits, wait_for_step
from rosbags.highlevel import AnyReader

from msr_common import topics
from msr_orchestrator.graph.processes import node_processes

pytestmark = pytest.mark.graph


def _raw_by_topic(bag: Path) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {}
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic, []).append(bytes(raw))
    return out


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory: pytest.TempPathFactory):
    run_dir = tmp_path_factory.mktemp("reference") / "run"
    res = run_msr("stuck_open.yaml", run_dir, "--json")
    assert res.returncode == 0, res.stderr
    return res


def test_every_topic_is_recorded_at_its_rate(reference_run) -> None:
    res = reference_run.json
    assert set(res) >= {
        "scenario",
        "seed",
        "bag",
        "fault",
        "final_relative_position_m",
        "final_relative_velocity_mps",
        "wall_s",
        "sim_s",
        "real_time_factor",
    }
    assert res["fault"] == {"thruster": 1, "type": "stuck_open", "onset_s": 1200.0, "end_s": 1260.0, "value": None}
    fdi = res["fdi"]
    assert fdi["detected"] and fdi["correct"] and fdi["isolated_thruster"] == 1 and not fdi["false_alarm"]
    assert 0.0 < fdi["detection_time_s"] <= 1.1 and fdi["detection_time_s"] < fdi["isolation_time_s"] <= 4.0
    assert fdi["max_fault_free_norm"] < fdi["threshold"] == 0.0135
    n = 14001  # steps 0..14000 of 0.1 s
    with AnyReader([Path(res["bag"])]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        active = sum(
            reader.deserialize(raw, c.msgtype).active
            for c, _, raw in reader.messages()
            if c.topic == topics.FAULT_TRUTH
        )
        stamps = [t for c, t, _ in reader.messages() if c.topic == topics.NAV_SOLUTION]
    expected = {t.name: n for t in topics.active_topics(topics.ALL_NODES)}  # no recovery: no /msr/fdir/command
    expected[topics.DELIVERED] = n - 1  # delivered over a period: none before the first one
    assert counts == expected
    assert active == 600  # 60 s of 0.1 s samples, onset <= t < end
    assert stamps == [k * 100_000_000 for k in range(n)]  # log time is sim time, no gap


def test_same_seed_gives_identical_payload_bytes(tmp_path: Path) -> None:
    args = ("--set", "time.duration_s=30", "--set", "fault.onset_s=10", "--json")
    a = run_msr("stuck_open.yaml", tmp_path / "a", *args)
    b = run_msr("stuck_open.yaml", tmp_path / "b", *args)
    c = run_msr("stuck_open.yaml", tmp_path / "c", *args, "--seed", "2")
    assert a.returncode == b.returncode == c.returncode == 0, a.stderr + b.stderr + c.stderr
    ra, rb, rc = (_raw_by_topic(Path(r.json["bag"])) for r in (a, b, c))
    assert set(ra) == {t.name for t in topics.active_topics(topics.ALL_NODES)}
    for topic in ra:
        assert ra[topic] == rb[topic], topic
    assert ra[topics.NAV_SOLUTION] != rc[topics.NAV_SOLUTION]  # another seed, other noise


def test_invalid_scenario_and_arguments_exit_2(tmp_path: Path) -> None:
    bad = run_msr("stuck_open.yaml", tmp_path / "bad", "--set", "fault.thruster=9")
    assert bad.returncode == 2 and "fault.thruster" in bad.stderr and "9" in bad.stderr
    speed = run_msr("stuck_open.yaml", tmp_path / "speed", "--speed", "fast")
    assert speed.returncode == 2 and "--speed" in speed.stderr
    missing = run_msr("no_such.yaml", tmp_path / "missing")
    assert missing.returncode == 2 and "no_such.yaml" in missing.stderr
    assert not node_processes(tmp_path / "bad")


def _start(tmp_path: Path, *args: str) -> tuple[subprocess.Popen[str], Path]:
    run_dir = tmp_path / "run"
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    p = subprocess.Popen(
        msr_run_command("stuck_open.yaml", run_dir, "--speed", "20", *args),
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    return p, run_dir


def _readable_count(bag: Path) -> int:
    with AnyReader([bag]) as reader:
        return sum(1 for _ in reader.messages())


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signals_stop_the_run_and_keep_the_bag(tmp_path: Path, sig: signal.Signals, code: int) -> None:
    p, run_dir = _start(tmp_path)
    wait_for_step(run_dir, 50)
    t0 = time.monotonic()
    p.send_signal(sig)
    p.communicate(timeout=30)
    assert time.monotonic() - t0 < 5.0
    assert p.returncode == code
    assert not node_processes(run_dir)
    assert _readable_count(run_dir / "bag") > 50 * 8


def test_inprocess_fast_path_gives_the_graphs_fdi_statuses_bit_for_bit(reference_run) -> None:
    from rclpy.serialization import deserialize_message

    from msr_common.scenario import load_scenario
    from msr_interfaces.msg import FdiStatus
    from msr_orchestrator.studies.fast_path import run_inprocess
    from msr_ros.convert import status_to_msg

    recorded = _raw_by_topic(Path(reference_run.json["bag"]))[topics.FDI_STATUS]
    graph = [status_bits(deserialize_message(raw, FdiStatus)) for raw in recorded]
    fast = run_inprocess(load_scenario(Path(__file__).resolve().parents[2] / "scenarios" / "stuck_open.yaml"))
    mine = [status_bits(status_to_msg(s, k * 100_000_000)) for k, s in enumerate(fast.statuses)]
    assert len(mine) == len(graph) == 14001
    mismatches = [k for k, (a, b) in enumerate(zip(mine, graph, strict=True)) if a != b]
    assert mismatches == []
    assert fast.fdi_result().as_dict() == reference_run.json["fdi"]
    assert reference_run.json["final_relative_position_m"] == list(fast.flight.position_lvlh_m[-1])


def test_a_stalled_node_is_named_by_the_watchdog(tmp_path: Path) -> None:
    p, run_dir = _start(tmp_path, "--stall-timeout", "2")
    wait_for_step(run_dir, 100)
    pid = node_pid(run_dir, "msr_gnc_node.gnc_node")
    assert pid is not None
    t0 = time.monotonic()
    os.kill(pid, signal.SIGSTOP)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 1 and "node msr_gnc" in err and "is stopped" in err, err
    assert time.monotonic() - t0 < 2.0 + 5.0  # the stall timeout, then a clean stop
    assert not node_processes(run_dir)
    assert _readable_count(run_dir / "bag") > 100 * 8
