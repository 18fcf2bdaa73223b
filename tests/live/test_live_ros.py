"""``msr-dashboard`` and ``msr-foxglove`` against live ROS traffic: a stand-in producer, and the real graph (slow)."""

from __future__ import annotations

import asyncio
import json
import os
import re
import signal
import struct
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import websockets
from live_producer import (
    MAGNITUDE,
    ONSET_ESTIMATE_S,
    STATISTIC_THRESHOLD,
    STEP_NS,
    T0_NS,
    Lines,
    running_producer,
    status_for,
    step_of,
    stop_process,
)
from rclpy.serialization import deserialize_message

from msr_common import topics, wire
from msr_interfaces.msg import FdiStatus
from msr_orchestrator.graph.domain import DomainLease, leased_domains
from msr_orchestrator.live.foxglove_relay import SCHEME_SCHEMA, SCHEME_TOPIC
from msr_ros.msgdefs import schema_text

pytestmark = pytest.mark.graph
ROOT = Path(__file__).resolve().parents[2]
ENV = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")


def _command(module: str, *args: str) -> list[str]:
    package = "graph" if module in ("run", "replay") else "live"  # msr-run and msr-replay are graph commands
    return [sys.executable, "-m", f"msr_orchestrator.{package}.{module}", *args]


def _dashboard(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        _command("dashboard", "--width", "100", *args), capture_output=True, text=True, timeout=timeout, env=ENV
    )


@pytest.fixture(scope="module")
def producer() -> Iterator[int]:
    with running_producer() as domain_id:
        yield domain_id


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--domain-id", "999"], "argument --domain-id: '999' is not in 0..232"),
        (["--domain-id", "3", "--duration", "0"], "argument --duration: '0' is not a finite number in (0, 86400]"),
        (["--domain-id", "3", "--wait-for", "confirmed"], "--wait-for only applies with --once"),
        (["--domain-id", "3", "--save", "frame.txt"], "--save frame.txt: expected a .svg or .png"),
    ],
)
def test_dashboard_refuses_bad_arguments(args: list[str], message: str) -> None:
    p = _dashboard(*args)
    assert p.returncode == 2 and message in p.stderr and "Traceback" not in p.stderr


def test_foxglove_refuses_any_host_but_loopback() -> None:
    p = subprocess.run(
        _command("foxglove_relay", "--host", "0.0.0.0", "--domain-id", "3"), capture_output=True, text=True
    )
    assert p.returncode == 2 and "--host 0.0.0.0: this project serves on 127.0.0.1 only" in p.stderr


def test_dashboard_once_prints_the_producers_numbers(producer: int, tmp_path: Path) -> None:
    p = _dashboard("--domain-id", str(producer), "--once", "--duration", "30", "--save", str(tmp_path / "f.svg"))
    assert p.returncode == 0, p.stderr
    out = p.stdout
    assert f"ROS domain {producer}" in out
    assert "13.000 m (truth)" in out and "+0.0260 m/s" in out
    assert "● FAULT DETECTED" in out and "thruster 3 confirmed" in out and "(3, 3, 1)" in out
    assert "J_T               0.0135 m" in out
    assert "thruster 3 stuck_at 0.5, 1000.0–1060.0 s: ACTIVE" in out
    assert f"stuck_at, c = {MAGNITUDE:.3f}, onset {ONSET_ESTIMATE_S:.1f} s" in out
    assert re.search(r"declared by\s+sequential", out) and f"(h {STATISTIC_THRESHOLD:g})" in out
    assert "hypothesis scores per thruster" in out and "sequential statistic against its threshold h" in out
    sim = float(re.search(r"sim time\s+([\d.]+) s", out).group(1))
    norm = float(re.search(r"‖r‖ ([\d.]+) m", out).group(1))
    k = round((wire.to_ns(sim) - T0_NS) / STEP_NS)
    assert norm in {round(status_for(j).residual_norm, 4) for j in (k - 1, k)}  # the last status, at most a step behind
    rtf = float(re.search(r"real-time factor\s+([\d.]+)×", out).group(1))
    assert 1.5 <= rtf <= 2.05  # 0.1 s of sim time every 50 ms of wall time, less the producer's own work
    assert "13.000" in (tmp_path / "f.svg").read_text()


def test_dashboard_live_view_ends_after_its_duration_or_on_ctrl_c(producer: int) -> None:
    live = _dashboard("--domain-id", str(producer), "--duration", "3")
    assert live.returncode == 0, live.stderr
    assert "13.000 m (truth)" in live.stdout  # the last frame stays on screen
    interrupted = subprocess.Popen(
        _command("dashboard", "--domain-id", str(producer), "--width", "100"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    time.sleep(4.0)
    interrupted.send_signal(signal.SIGINT)
    out, err = interrupted.communicate(timeout=20)
    assert interrupted.returncode == 130, err
    assert "thruster 3 confirmed" in out and "Traceback" not in err


def test_dashboard_once_gives_up_on_a_silent_domain() -> None:
    lease = DomainLease()  # nobody else publishes there
    try:
        silent = _dashboard("--domain-id", str(lease.domain_id), "--once", "--wait-for", "confirmed", "--duration", "2")
    finally:
        lease.release()
    assert silent.returncode == 1
    assert f"no FDI status with the isolation confirmed on ROS domain {lease.domain_id} within 2 s" in silent.stderr


async def _foxglove_client(
    port: int, wanted: list[str], frames: int
) -> tuple[dict, dict, list[tuple[str, int, bytes]]]:
    """serverInfo, the advertised channels by topic, and ``frames`` message frames (topic, log time, payload)."""
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"]) as ws:
        info = json.loads(await asyncio.wait_for(ws.recv(), 10))
        channels: dict[str, dict] = {}
        while len(channels) < len(topics.TOPICS) + 1:  # and the relay's own scheme channel
            msg = json.loads(await asyncio.wait_for(ws.recv(), 10))
            if msg["op"] == "advertise":
                channels.update({c["topic"]: c for c in msg["channels"]})
        subs = [{"id": 100 + i, "channelId": channels[t]["id"]} for i, t in enumerate(wanted)]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        by_sub = {100 + i: t for i, t in enumerate(wanted)}
        got: list[tuple[str, int, bytes]] = []
        while len(got) < frames:
            data = await asyncio.wait_for(ws.recv(), 10)
            if isinstance(data, bytes) and data[0] == 0x01:
                sub_id, log_time = struct.unpack_from("<IQ", data, 1)
                got.append((by_sub[sub_id], log_time, data[13:]))
        return info, channels, got


def test_foxglove_relays_the_raw_cdr_at_sim_time(producer: int) -> None:
    relay = subprocess.Popen(
        _command("foxglove_relay", "--domain-id", str(producer), "--port", "0"),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=ENV,
    )
    try:
        line = Lines(relay).wait("msr-foxglove: relaying")
        assert f"{len(topics.TOPICS)} topics of ROS domain {producer} on ws://127.0.0.1:" in line
        port = int(line.rsplit(":", 1)[1])
        info, channels, got = asyncio.run(_foxglove_client(port, [topics.FDI_STATUS, topics.CLOCK, SCHEME_TOPIC], 30))
    finally:
        stop_process(relay)
    assert relay.returncode == 130  # SIGINT
    assert info["op"] == "serverInfo" and "time" in info["capabilities"]
    assert set(channels) == {t.name for t in topics.TOPICS} | {SCHEME_TOPIC}
    status = channels[topics.FDI_STATUS]
    assert (status["encoding"], status["schemaName"], status["schemaEncoding"]) == (
        "cdr",
        "msr_interfaces/msg/FdiStatus",
        "ros2msg",
    )
    assert status["schema"] == schema_text("msr_interfaces/msg/FdiStatus")
    declared = {
        line.split()[1]
        for line in status["schema"].split("=" * 80)[0].splitlines()
        if line.split()[:1] and not line.startswith("#") and "=" not in line
    }
    assert set(FdiStatus.get_fields_and_field_types()) <= declared  # the scheme's fields included
    assert {"statistic", "statistic_threshold", "detected_by", "fault_kind", "magnitude"} <= declared
    scheme = channels[SCHEME_TOPIC]
    assert (scheme["encoding"], scheme["schemaEncoding"]) == ("json", "jsonschema")
    assert json.loads(scheme["schema"]) == SCHEME_SCHEMA
    statuses = [(t, raw) for topic, t, raw in got if topic == topics.FDI_STATUS]
    clocks = [t for topic, t, _ in got if topic == topics.CLOCK]
    assert len(statuses) >= 5 and len(clocks) >= 5
    for log_time, raw in statuses:
        msg = deserialize_message(raw, FdiStatus)
        expected = status_for(step_of(log_time))
        assert log_time == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec  # log time = the stamp
        assert msg.residual_norm == expected.residual_norm and list(msg.residual) == list(expected.residual)
        assert list(msg.correlations) == list(expected.correlations)
        assert (msg.isolated_thruster, msg.confirmed, list(msg.sigma)) == (3, True, [3, 3, 1])
        assert (msg.statistic, msg.fault_kind, msg.magnitude) == (expected.statistic, 3, MAGNITUDE)
        assert list(msg.excess_scores) == list(expected.excess_scores)
    decoded = [(t, json.loads(raw)) for topic, t, raw in got if topic == SCHEME_TOPIC]
    assert len(decoded) >= 5
    for log_time, view in decoded:
        expected = status_for(step_of(log_time))
        assert view["statistic"] == expected.statistic and view["statistic_threshold"] == STATISTIC_THRESHOLD
        assert (view["detected_by"], view["fault_kind"], view["magnitude_symbol"]) == (
            "sequential test",
            "stuck_at",
            "c",
        )
        assert (view["magnitude"], view["onset_estimate_s"]) == (MAGNITUDE, ONSET_ESTIMATE_S)
        assert view["excess_scores"] == list(expected.excess_scores)
        if view["truth_kind"] != "none":  # the fault truth is heard after a status or two
            assert (view["truth_kind"], view["truth_magnitude"], view["truth_onset_s"]) == ("stuck_at", 0.5, 1000.0)
            assert "kind right, c error -0.020, onset error +0.20 s" in view["versus_truth"]
    assert any(view["truth_kind"] == "stuck_at" for _, view in decoded)
    assert all((t - T0_NS) % STEP_NS == 0 for t in clocks)


def _wait_domain_of(proc: subprocess.Popen[str], timeout_s: float = 30) -> int:
    """The ROS domain a command we started leases, found as a user's dashboard would."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        held = [h.domain_id for h in leased_domains() if h.pid == proc.pid]
        if held:
            return held[0]
        time.sleep(0.1)
    raise AssertionError(f"{proc.args} leased no domain within {timeout_s} s")


@pytest.mark.slow
def test_dashboard_on_a_paced_run_and_on_its_replay(tmp_path: Path) -> None:
    run = subprocess.Popen(
        _command(
            "run",
            str(ROOT / "scenarios" / "stuck_open.yaml"),
            "--out",
            str(tmp_path / "run"),
            "--speed",
            "10",
            "--set",
            "time.duration_s=70",
            "--set",
            "fault.onset_s=40",
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=ENV,
    )
    try:
        domain_id = _wait_domain_of(run)
        seen = _dashboard("--domain-id", str(domain_id), "--once", "--wait-for", "confirmed", "--duration", "60")
        assert run.wait(timeout=120) == 0
    finally:
        stop_process(run)
    assert seen.returncode == 0, seen.stderr
    assert "● FAULT DETECTED (since 4" in seen.stdout and "thruster 1 confirmed" in seen.stdout
    assert "thruster 1 stuck_open, 40.0–100.0 s: ACTIVE" in seen.stdout
    assert re.search(r"declared by\s+test \(32\)", seen.stdout)  # the paper's scheme: its own test, nothing else
    assert "none (this scheme has no sequential test)" in seen.stdout and "hypothesis scores" not in seen.stdout
    assert 6.0 <= float(re.search(r"real-time factor\s+([\d.]+)×", seen.stdout).group(1)) <= 10.5
    replay = subprocess.Popen(
        _command("replay", str(tmp_path / "run" / "bag"), "--speed", "10", "--out", str(tmp_path / "replay")),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=ENV,
    )
    try:
        domain_id = _wait_domain_of(replay)
        played = _dashboard("--domain-id", str(domain_id), "--once", "--duration", "60")
        assert replay.wait(timeout=60) == 0
    finally:
        stop_process(replay)
    assert played.returncode == 0, played.stderr
    range_m = float(re.search(r"range\s+([\d.]+) m \(truth\)", played.stdout).group(1))
    assert 1.0 < range_m < 21.0
    assert "fault truth      thruster 1 stuck_open" in played.stdout
