"""No node outlives its run: the orchestrator's own death (SIGHUP of a closed terminal, SIGKILL), and
strangers on a run's ROS domain.

- SIGHUP to ``msr-run`` / ``msr-replay`` is handled like SIGTERM: exit 129, nodes stopped, the bag closed.
- SIGKILL of ``msr-run`` cannot be handled: each node asked the kernel for SIGTERM at its parent's death,
  so they stop by themselves within a few seconds and the recorder still closes the bag.
- A domain where processes that are not of the run speak makes the run fail before sim time starts,
  naming them, instead of stalling on what they publish.
"""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from hardening_helpers import SHORT, env, replay, run_msr, start_msr, wait_for_step

from msr_common import topics
from msr_common.progress import read_progress
from msr_orchestrator.bag.reader import check, topic_counts
from msr_orchestrator.graph import domain
from msr_orchestrator.graph.processes import node_processes

pytestmark = pytest.mark.graph

PACED = ("--speed", "20", "--set", "time.duration_s=40", "--set", "fault.onset_s=30")
"""400 steps paced at 20x: a signal sent at step 100 lands mid-run whatever the machine's load."""
GONE_WITHIN_S = 5.0


def _wait_gone(run_dir: Path, timeout: float = GONE_WITHIN_S) -> float:
    """Seconds until no node process of ``run_dir`` is left; fails after ``timeout``."""
    t0 = time.monotonic()
    while node_processes(run_dir):
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"node processes {node_processes(run_dir)} still alive {timeout} s later")
        time.sleep(0.05)
    return time.monotonic() - t0


def _clocks(bag: Path) -> int:
    return topic_counts(bag)[topics.CLOCK]


def test_sighup_stops_the_run_like_sigterm(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    p = start_msr("stuck_open.yaml", run_dir, *PACED)
    wait_for_step(run_dir, 100)
    t0 = time.monotonic()
    p.send_signal(signal.SIGHUP)
    _, err = p.communicate(timeout=30)
    took = time.monotonic() - t0
    assert p.returncode == 128 + signal.SIGHUP == 129, err
    assert "SIGHUP" in err
    print(f"\nSIGHUP: msr-run exit 129 {took:.2f} s after, nodes gone {_wait_gone(run_dir):.2f} s after that")
    bag = run_dir / "bag"
    assert check(bag).complete, "the bag must read back whole"
    assert (bag / "metadata.yaml").is_file()
    assert 100 <= _clocks(bag) < 400


def test_sigkill_of_msr_run_leaves_no_node_and_a_closed_bag(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    p = start_msr("stuck_open.yaml", run_dir, *PACED)
    wait_for_step(run_dir, 100)
    pids = node_processes(run_dir)
    assert len(pids) == 5
    t0 = time.monotonic()
    p.kill()
    p.wait(timeout=10)
    _wait_gone(run_dir)
    print(f"\nSIGKILL of msr-run: its 5 nodes gone within {time.monotonic() - t0:.2f} s")
    bag = run_dir / "bag"
    assert check(bag).complete, "the recorder stopped on its parent's death and closed the bag"
    assert 100 <= _clocks(bag) < 400
    # the domain lease ended with the last process of the run
    assert not [h for h in domain.leased_domains() if h.pid == p.pid]


def test_a_lease_lives_while_any_process_of_the_run_does(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    p = start_msr("stuck_open.yaml", run_dir, *PACED)
    wait_for_step(run_dir, 50)
    domain_id = int((run_dir / "ros_domain_id").read_text())
    nodes = node_processes(run_dir)
    for pid in nodes:  # stopped, they cannot act on their parent's death until continued
        os.kill(pid, signal.SIGSTOP)
    p.kill()
    p.wait(timeout=10)
    try:
        time.sleep(0.5)
        assert domain_id in [h.domain_id for h in domain.leased_domains()], "freed while its nodes live"
    finally:
        for pid in nodes:  # the SIGTERM of their parent's death is pending: they stop cleanly now
            os.kill(pid, signal.SIGCONT)
    _wait_gone(run_dir)
    deadline = time.monotonic() + GONE_WITHIN_S
    while domain_id in [h.domain_id for h in domain.leased_domains()] and time.monotonic() < deadline:
        time.sleep(0.05)
    assert domain_id not in [h.domain_id for h in domain.leased_domains()]


STRANGER = """
import signal, sys, rclpy
from rosgraph_msgs.msg import Clock
stop = []
signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
rclpy.init(domain_id=int(sys.argv[1]))
node = rclpy.create_node("stranger")
pub = node.create_publisher(Clock, "/clock", 10)
print("up", flush=True)
while not stop:
    rclpy.spin_once(node, timeout_sec=0.1)
node.destroy_node()
rclpy.shutdown()
"""
"""A foreign node publishing /clock, on the domain given in its command line; SIGTERM ends it cleanly
(its Fast DDS shared-memory files go with it)."""


@dataclass
class Crowd:
    domain_id: int
    stranger: subprocess.Popen[str]
    lock_dir: Path
    how: str
    """"environment" or "code": where the stranger took its domain from."""

    def assert_named(self, stderr: str, run_dir: Path) -> None:
        """The run failed before sim time started, naming the stranger as it could be seen, and left nothing."""
        assert f"ROS_DOMAIN_ID={self.domain_id}" in stderr, stderr
        if self.how == "environment":  # refused before any node started
            assert f"pid {self.stranger.pid}" in stderr, stderr
            assert not (run_dir / "logs").exists()
        else:  # seen on the ROS graph by the node owning time: its name comes on its own topic, and may lag
            assert "node /stranger" in stderr or "2 publishers on /clock" in stderr, stderr
        assert read_progress(run_dir / "progress.txt") is None, "sim time must not have started"
        assert node_processes(run_dir) == []


@pytest.fixture(params=["environment", "code"])
def crowded_domain(tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[Crowd]:
    """A domain only this test may hand out (leased in the real lock directory), a private lock directory
    where every other domain is taken (so a run started with it must take that one), and a stranger
    speaking on the domain: started with ``ROS_DOMAIN_ID`` in its environment (seen in ``/proc`` before
    any node starts), or choosing the domain in its code (seen only on the ROS graph, by the time owner)."""
    lease = domain.DomainLease()
    private = tmp_path / "locks"
    private.mkdir()
    held = []
    for d in domain.DOMAIN_RANGE:
        if d != lease.domain_id:
            f = open(private / f"{d}.lock", "w")
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            held.append(f)
    stranger_env = env()
    stranger_env.pop("ROS_DOMAIN_ID", None)
    if request.param == "environment":
        stranger_env["ROS_DOMAIN_ID"] = str(lease.domain_id)
    stranger = subprocess.Popen(
        [sys.executable, "-c", STRANGER, str(lease.domain_id)], env=stranger_env, stdout=subprocess.PIPE, text=True
    )
    assert stranger.stdout is not None and stranger.stdout.readline().strip() == "up"
    yield Crowd(lease.domain_id, stranger, private, request.param)
    stranger.terminate()
    stranger.wait(timeout=10)
    for f in held:
        f.close()
    lease.release()


def test_a_run_on_a_domain_where_strangers_speak_fails_before_time_starts_naming_them(
    tmp_path: Path, crowded_domain: Crowd, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("MSR_DOMAIN_LOCK_DIR", str(crowded_domain.lock_dir))
    t0 = time.monotonic()
    done = run_msr("stuck_open.yaml", tmp_path / "run", *SHORT, timeout=60)
    print(f"\nstranger ({crowded_domain.how}): msr-run exit {done.returncode} after {time.monotonic() - t0:.2f} s")
    assert done.returncode == 1, done.stderr
    crowded_domain.assert_named(done.stderr, tmp_path / "run")


@pytest.fixture
def short_bag(short_run: Path) -> Path:
    """The bag of the session's short run, for the replays (recorded before any stranger speaks: a
    session fixture is set up before the test's own)."""
    return short_run / "bag"


def test_a_replay_on_a_domain_where_strangers_speak_fails_naming_them(
    tmp_path: Path, short_bag: Path, crowded_domain: Crowd, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("MSR_DOMAIN_LOCK_DIR", str(crowded_domain.lock_dir))
    t0 = time.monotonic()
    done = replay(str(short_bag), "--rerun-fdi", "--speed", "max", "--out", str(tmp_path / "rerun"))
    print(f"\nstranger ({crowded_domain.how}): msr-replay exit {done.returncode} after {time.monotonic() - t0:.2f} s")
    assert done.returncode == 1, done.stderr
    crowded_domain.assert_named(done.stderr, tmp_path / "rerun")


def test_nodes_an_older_command_left_are_named_not_killed(tmp_path: Path) -> None:
    """A node process whose starting command is gone (as versions from before PR_SET_PDEATHSIG left them)
    is named with its pid and run folder when ``msr-run`` starts, and left alone."""
    old_run = tmp_path / "old-run"
    old_run.mkdir()
    sleeper = f'{sys.executable} -c "import time; time.sleep(120)"'
    fake_node = f"{sleeper} -m msr_fdi_node.node --ros-args --params-file {old_run}/params.yaml"
    # started by a shell that exits at once: the process is re-parented, as after its msr-run died
    subprocess.run(["sh", "-c", f"MSR_PARENT_PID=$$ {fake_node} > /dev/null 2>&1 &"], check=True)
    deadline = time.monotonic() + 10
    while not (orphans := node_processes(old_run)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert len(orphans) == 1
    try:
        done = run_msr("stuck_open.yaml", tmp_path / "run", *SHORT)
        assert done.returncode == 0, done.stderr
        assert f"warning: pid {orphans[0]} (msr_fdi_node.node, run folder {old_run}) outlived" in done.stderr
        assert node_processes(old_run) == orphans, "msr-run must not kill what it did not start"
    finally:
        os.kill(orphans[0], signal.SIGKILL)
