"""Start the node graph as separate processes, watch it, and stop it cleanly.

Each node runs in its own process and session, with loopback-only DDS on a domain id of
its own, and the run's parameter file. The run succeeds when the dynamics reaches the end
of the scenario. It fails, naming the node, when any process exits early, when sim time
stops advancing for ``stall_timeout_s`` (a stopped process is named), or when the graph
does not start within ``startup_timeout_s``. Every way out stops all nodes, lets the
recorder close the bag, and leaves no process behind, nor any Fast DDS shared-memory file of
the run's nodes: those a killed node leaves under ``/dev/shm`` are removed once stale (see
:mod:`msr_orchestrator.graph.shm_cleanup`; what was seen and removed is in ``logs/shm.json``).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from msr_common import topics
from msr_common.flat_params import flatten
from msr_common.lifecycle import EXIT_STRANGERS, PARENT_PID_ENV, STRANGERS_SEEN, die_with_parent, interruptible
from msr_common.progress import Progress, read_progress
from msr_common.scenario import Scenario, dump_yaml, scenario_to_mapping
from msr_orchestrator.graph.domain import DomainLease
from msr_orchestrator.graph.processes import MODULES, describe, domain_speakers, orphaned_nodes
from msr_orchestrator.graph.run_folder import RunFolder
from msr_orchestrator.graph.shm_cleanup import CleanupReport, ShmTracker
from msr_ros.environment import ros_environment

STOP_GRACE_S = 3.0
SHM_OBSERVE_S = 0.5
"""How often the nodes' shared-memory files are looked up while they run (wall seconds)."""
FULL_DISK_BYTES = 1 << 20
"""Free space under which a failed recorder's file system is reported as full (4 bag chunks)."""
DDS_PROFILES_ENV = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
"""Where Fast DDS (2.x, 3.x) reads its default profiles; a user's own file, if set, is left in place."""
FAST_DDS_PROFILE = """<?xml version="1.0" encoding="UTF-8"?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="msr_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
"""
"""The nodes' Fast DDS profile. A reliable writer learns that a reader has a sample only from the
acknowledgement the reader sends back to the writer's next heartbeat; at the default period of 3 s, the
time owner's last wait for its /clock to be acknowledged by the recorder (``MsrNode.close``, bounded at 2 s)
took 0.6-2.6 s of every run's end. At 0.1 s it takes a few ms; a heartbeat is one small message per reader."""


class RunFailureError(RuntimeError):
    """The graph failed; ``node`` names the process, ``log_tail`` its last log lines. ``str()`` is the
    sentence the commands print: ``node msr_fdi exited with code 1 (...)``."""

    def __init__(self, node: str, reason: str, log_tail: str = "", subject: str = "") -> None:
        super().__init__(f"{subject or f'node {node}'} {reason}")
        self.node = node
        self.reason = reason
        self.log_tail = log_tail


class ForeignNodesError(RunFailureError):
    """Processes that are not of this run speak on its ROS domain: the run stops before sim time starts."""

    def __init__(self, domain_id: int, strangers: list[str]) -> None:
        reason = "is spoken on by what is not of this run: " + "; ".join(strangers)
        super().__init__("", reason, subject=f"ROS_DOMAIN_ID={domain_id}")
        self.domain_id = domain_id
        self.strangers = strangers


@dataclass
class GraphRun:
    """One run of the graph in ``run_dir`` (parameters, logs and the bag folder go there)."""

    scenario: Scenario
    run_dir: Path
    nodes: tuple[str, ...] | None = None
    """The graph's nodes; None: the scenario's (:func:`msr_common.topics.graph_nodes` of its recovery policy)."""
    speed: float = 0.0
    """0 for as fast as possible, else the sim-to-wall ratio to pace to."""
    compression: str = "none"
    startup_timeout_s: float = 60.0
    stall_timeout_s: float = 10.0
    extra_params: dict[str, dict[str, Any]] = field(default_factory=dict)
    driver: str = topics.DYNAMICS
    """The node that owns time: the run is done when it exits 0 at the last step."""
    modules: dict[str, str] = field(default_factory=lambda: dict(MODULES))
    """Python module run for each node (the benchmark swaps in the bare chain)."""
    procs: dict[str, subprocess.Popen[bytes]] = field(default_factory=dict)
    shm: ShmTracker = field(default_factory=ShmTracker)
    """The Fast DDS shared-memory files the nodes used, removed in :meth:`stop` when stale."""
    shm_report: CleanupReport | None = None
    domain_id: int = -1
    """The leased ROS_DOMAIN_ID, once started."""
    _shm_observed_at: float = -1.0

    def __post_init__(self) -> None:
        if self.nodes is None:
            self.nodes = topics.graph_nodes(self.scenario.recovery.policy)

    @property
    def folder(self) -> RunFolder:
        """Where the run's files go (parameters, logs, progress, the bag)."""
        return RunFolder(self.run_dir)

    def write_params(self) -> None:
        """The run's ROS parameter file: the scenario for every node, plus per-node run settings."""
        common = flatten(scenario_to_mapping(self.scenario))
        common["run.nodes"] = list(self.nodes)
        doc: dict[str, Any] = {"/**": {"ros__parameters": common}}
        per_node: dict[str, dict[str, Any]] = {
            self.driver: {"run.speed": float(self.speed), "run.progress_file": str(self.folder.progress_file)},
            topics.RECORDER: {"run.bag": str(self.folder.bag_dir), "run.compression": self.compression},
        }
        for node in self.nodes:
            params = {"use_sim_time": node != self.driver}
            params.update(per_node.get(node, {}))
            params.update(self.extra_params.get(node, {}))
            doc[f"/{node}"] = {"ros__parameters": params}
        self.folder.params_file.write_text(dump_yaml(doc))

    def read_progress(self) -> Progress | None:
        return read_progress(self.folder.progress_file)

    def log_tail(self, node: str, lines: int = 15) -> str:
        try:
            return "\n".join(self.folder.log_file(node).read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return ""

    def start(self, lease: DomainLease) -> None:
        """Start the nodes on ``lease``'s domain. Each child holds the lease's lock too (an inherited
        descriptor), so the domain stays taken while any process of the run lives; each asks for SIGTERM
        when this process dies (see :mod:`msr_common.lifecycle`)."""
        domain_id = self.domain_id = lease.domain_id
        strangers = domain_speakers(domain_id)
        if strangers:
            raise ForeignNodesError(domain_id, [describe(p) for p in strangers])
        self.folder.logs_dir.mkdir(parents=True, exist_ok=True)
        self.write_params()
        self.folder.progress_file.unlink(missing_ok=True)
        # what a live view needs to join this run (msr-dashboard --domain-id N)
        self.folder.domain_file.write_text(f"{domain_id}\n")
        print(f"{self.run_dir}: nodes on ROS_DOMAIN_ID={domain_id} (loopback only)", file=sys.stderr, flush=True)
        # This process's environment (PYTHONPATH) and, with no cwd given, its working directory, which
        # `python -m` puts on the node's sys.path: a user's fdi.scheme module is found as msr-run found it.
        env = ros_environment(domain_id)
        env[PARENT_PID_ENV] = str(os.getpid())
        if not any(env.get(name) for name in DDS_PROFILES_ENV):
            self.folder.dds_profile_file.write_text(FAST_DDS_PROFILE)
            env[DDS_PROFILES_ENV[0]] = str(self.folder.dds_profile_file)
        # The recorder first: it subscribes to everything; the dynamics last, it starts time.
        order = [topics.RECORDER, *[n for n in self.nodes if n not in (topics.RECORDER, self.driver)], self.driver]
        for node in order:
            if node not in self.nodes:
                continue
            log = open(self.folder.log_file(node), "wb")  # the child keeps its own descriptor
            self.procs[node] = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    self.modules[node],
                    "--ros-args",
                    "-r",
                    f"__node:={node}",
                    "--params-file",
                    str(self.folder.params_file),
                ],
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                env=env,
                start_new_session=True,
                pass_fds=(lease.fileno(),),
                preexec_fn=die_with_parent,
            )
            log.close()

    def _stopped_processes(self) -> list[str]:
        """Nodes whose process is stopped (state T, e.g. SIGSTOP)."""
        out = []
        for node, p in self.procs.items():
            try:
                state = Path(f"/proc/{p.pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
            except (OSError, IndexError):
                continue
            if state in ("T", "t"):
                out.append(node)
        return out

    def watch(self, on_progress: Any = None) -> Progress:
        """Block until the dynamics finishes; raise :class:`RunFailureError` otherwise."""
        t0 = time.monotonic()
        last_step, last_change = -1, time.monotonic()
        while True:
            for node, p in self.procs.items():
                rc = p.poll()
                if rc is None:
                    continue
                if rc == EXIT_STRANGERS:
                    raise ForeignNodesError(self.domain_id, self._strangers(node))
                if node == self.driver and rc == 0:
                    prog = self.read_progress()
                    if prog is None or prog.step != prog.n_steps:
                        raise RunFailureError(node, "exited before the end of the scenario", self.log_tail(node))
                    return prog
                raise RunFailureError(node, self._exit_reason(node, rc), self.log_tail(node))
            now = time.monotonic()
            if now - self._shm_observed_at >= SHM_OBSERVE_S:
                self.shm.observe([p.pid for p in self.procs.values()])
                self._shm_observed_at = now
            prog = self.read_progress()
            if prog is None:
                if now - t0 > self.startup_timeout_s:
                    raise RunFailureError(
                        self.driver,
                        f"the graph did not start within {self.startup_timeout_s:.0f} s "
                        "(publishers and subscribers never all matched)",
                        self.log_tail(self.driver),
                    )
            else:
                if prog.step != last_step:
                    last_step, last_change = prog.step, now
                    if on_progress is not None:
                        on_progress(prog)
                elif now - last_change > self.stall_timeout_s:
                    stopped = self._stopped_processes()
                    node = stopped[0] if stopped else self.driver
                    what = "is stopped" if stopped else "waits"
                    raise RunFailureError(
                        node,
                        f"sim time stopped advancing at step {prog.step} for "
                        f"{self.stall_timeout_s:.0f} s ({node} {what})",
                        self.log_tail(node),
                    )
            time.sleep(0.05)

    def _strangers(self, node: str) -> list[str]:
        """What ``node`` saw on the domain (its last log line), with the pids of the processes on this
        machine that were started on the domain and are not of this run."""
        own = {p.pid for p in self.procs.values()}
        seen = self.log_tail(node, lines=1).strip().partition(STRANGERS_SEEN)[2]
        return [seen or "unnamed nodes", *(describe(p) for p in domain_speakers(self.domain_id) if p.pid not in own)]

    def _exit_reason(self, node: str, rc: int) -> str:
        """Why ``node`` ended early: its exit code or signal, and its last log line."""
        if rc >= 0:
            last = self.log_tail(node, lines=1).strip()
            why = f"exited with code {rc}" + (f" ({last})" if last else "")
        else:
            why = f"killed by {signal.Signals(-rc).name}"
        if node == topics.RECORDER and rc < 0:
            why += (
                f"; the bag {self.folder.bag_dir} was not closed: it lacks its summary, "
                "reading it recovers the messages of its complete chunks"
            )
        if node == topics.RECORDER and rc != 0:
            with contextlib.suppress(OSError):
                fs = os.statvfs(self.run_dir)
                if fs.f_bavail * fs.f_frsize < FULL_DISK_BYTES:
                    why += f"; its file system is full ({fs.f_bavail * fs.f_frsize} bytes free)"
        return why

    def stop(self) -> None:
        """Stop every node: SIGINT (the recorder drains and closes the bag), then SIGKILL; then remove
        the Fast DDS shared-memory files the nodes left (only stale ones: see :mod:`shm_cleanup`)."""
        self.shm.observe([p.pid for p in self.procs.values() if p.poll() is None])
        for p in self.procs.values():
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGCONT)  # a stopped process cannot handle SIGINT
                    os.killpg(p.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + STOP_GRACE_S
        for p in self.procs.values():
            try:
                p.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        for p in self.procs.values():
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait()
        self.shm_report = self.shm.cleanup()
        report = {
            "seen": self.shm.seen,
            "removed": self.shm_report.removed,
            "in_use": self.shm_report.in_use,
            "left": self.shm_report.left,
        }
        with contextlib.suppress(OSError):  # a diagnostic: not worth failing a run whose disk is full
            self.folder.shm_file.write_text(json.dumps(report, indent=1) + "\n")

    def run(self, on_progress: Any = None) -> Progress:
        """Start, watch and stop; the domain id is leased for the run's duration."""
        warn_orphans()
        lease = DomainLease()
        try:
            with interruptible():
                self.start(lease)
                return self.watch(on_progress)
        finally:
            self.stop()
            lease.release()


def warn_orphans() -> None:
    """Say which node processes of the project an earlier command left running (it died without
    stopping them, e.g. a version of this project from before they died with their parent); they are
    not this run's to kill."""
    for p in orphaned_nodes():
        print(
            f"warning: {describe(p)} outlived the command that started it; stop it with kill {p.pid}",
            file=sys.stderr,
            flush=True,
        )
