"""The project's processes on this machine, read from ``/proc``: a run's nodes, strangers on a domain, orphans.

Nothing here signals a process: it tells what runs, so that a run can refuse a domain others speak on
and say which nodes an earlier, dead command left behind.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from msr_common import topics
from msr_common.lifecycle import PARENT_PID_ENV

MODULES = {
    topics.DYNAMICS: "msr_dynamics_node.node",
    topics.NAV: "msr_gnc_node.nav_node",
    topics.GNC: "msr_gnc_node.gnc_node",
    topics.FDI: "msr_fdi_node.node",
    topics.FDIR: "msr_fdi_node.fdir_node",
    topics.RECORDER: "msr_orchestrator.graph.recorder",
    topics.PLAYER: "msr_orchestrator.graph.player",
}
"""The Python module each node process runs (``python -m MODULE --ros-args ...``)."""

VIEW_MODULES = ("msr_orchestrator.live.dashboard", "msr_orchestrator.live.foxglove_relay")
VIEW_COMMANDS = ("msr-dashboard", "msr-foxglove")
PROC = Path("/proc")


@dataclass(frozen=True)
class ProcessInfo:
    """One process as ``/proc`` shows it."""

    pid: int
    ppid: int
    args: tuple[str, ...]
    environ: dict[str, str]

    @property
    def command(self) -> str:
        """The command line, shortened to what names it (``python -m msr_fdi_node.node ...``)."""
        return " ".join(Path(self.args[0]).name if i == 0 else a for i, a in enumerate(self.args)) if self.args else ""

    @property
    def params_file(self) -> Path | None:
        """The ``--params-file`` of a node process, which lies in its run folder."""
        for flag, value in zip(self.args, self.args[1:], strict=False):
            if flag == "--params-file":
                return Path(value)
        return None

    @property
    def node_module(self) -> str | None:
        """The project node module it runs, if it is one of the project's nodes."""
        for flag, value in zip(self.args, self.args[1:], strict=False):
            if flag == "-m" and value in MODULES.values():
                return value
        return None

    @property
    def is_view(self) -> bool:
        return any(m in self.args for m in VIEW_MODULES) or any(Path(a).name in VIEW_COMMANDS for a in self.args[:2])


def read_process(pid: int, proc: Path = PROC) -> ProcessInfo | None:
    """``pid`` from ``proc``, or None when it is gone or unreadable."""
    base = proc / str(pid)
    try:
        raw_args = (base / "cmdline").read_bytes().split(b"\0")
        raw_env = (base / "environ").read_bytes().split(b"\0")
        ppid = int((base / "stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return None
    env = {}
    for item in raw_env:
        key, sep, value = item.decode(errors="replace").partition("=")
        if sep:
            env[key] = value
    return ProcessInfo(pid, ppid, tuple(a.decode(errors="replace") for a in raw_args if a), env)


def processes(proc: Path = PROC) -> list[ProcessInfo]:
    """Every readable process but this one, by pid."""
    out = []
    for entry in proc.iterdir():
        if entry.name.isdigit() and int(entry.name) != os.getpid():
            info = read_process(int(entry.name), proc)
            if info is not None:
                out.append(info)
    return sorted(out, key=lambda p: p.pid)


def node_processes(run_dir: Path | None = None) -> list[int]:
    """Pids of the project's node processes on this machine; only those of ``run_dir``'s run if given
    (their command line names its parameter file)."""
    marker = None if run_dir is None else run_dir / "params.yaml"
    return [p.pid for p in processes() if p.node_module is not None and (marker is None or p.params_file == marker)]


def domain_speakers(domain_id: int, proc: Path = PROC) -> list[ProcessInfo]:
    """Processes started with ``ROS_DOMAIN_ID=domain_id`` (their initial environment), live views left out.

    A view joins a run on purpose and only reads; any other process with that domain in its
    environment is a stranger to a run that is about to start there.
    """
    return [p for p in processes(proc) if p.environ.get("ROS_DOMAIN_ID") == str(domain_id) and not p.is_view]


def orphaned_nodes(proc: Path = PROC) -> list[ProcessInfo]:
    """Project node processes whose starting command is gone: they were re-parented (to init or a
    sub-reaper), or the parent pid the launcher gave them is no longer their parent."""
    out = []
    for p in processes(proc):
        if p.node_module is None:
            continue
        started_by = p.environ.get(PARENT_PID_ENV)
        if p.ppid == 1 or (started_by is not None and started_by != str(p.ppid)):
            out.append(p)
    return out


def describe(p: ProcessInfo) -> str:
    """``pid 123 (python -m msr_fdi_node.node ..., run folder runs/x)`` for a message."""
    folder = p.params_file.parent if p.params_file is not None else None
    what = p.node_module or p.command[:80]
    return f"pid {p.pid} ({what}" + (f", run folder {folder})" if folder else ")")
