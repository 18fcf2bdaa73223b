"""Fast DDS shared-memory files of a run's node processes: watched while they live, removed when stale.

Each Fast DDS participant owns, under ``/dev/shm``, a data segment ``fastrtps_<16 hex>`` and two
listening ports ``fastrtps_port<N>``, each with a lock file ``<name>_el`` that it holds
``flock``-ed for its lifetime, and each port with a named semaphore ``sem.fastrtps_port<N>_mutex``
(data-sharing writers add ``fast_datasharing*`` segments the same way). A participant that stops
cleanly removes its files, except a port segment that another participant still references; one
killed by SIGKILL removes nothing, and its peers' port segments stay too, since its references
never drop (about 13 files per killed node here).

A lock whose owner died can be ``flock``-ed by anyone: that is how Fast DDS itself tells a stale
segment from a live one, and the test used here. :class:`ShmTracker` records, while the run's
nodes live, every such file they hold open or map (name and inode, from ``/proc/<pid>/fd`` and
``/proc/<pid>/maps``); :meth:`ShmTracker.cleanup`, once they have exited, removes a segment only
if it is one of those very files (same inode) and its lock can be taken, holding the lock while it
removes the segment, its semaphore and then the lock. A file another run or process uses (its
lock is held, or its inode is not one the run's nodes used) is never touched.
"""

from __future__ import annotations

import fcntl
import os
from dataclasses import dataclass, field
from pathlib import Path

SHM_DIR = Path("/dev/shm")
FAST_DDS_PREFIXES = ("fastrtps_", "fast_datasharing", "sem.fastrtps_", "sem.fast_datasharing")
LOCK_SUFFIX = "_el"
SEM_PREFIX, SEM_SUFFIX = "sem.", "_mutex"


def is_fast_dds_file(name: str) -> bool:
    """True for a ``/dev/shm`` file name Fast DDS creates (segments, their locks and semaphores)."""
    return name.startswith(FAST_DDS_PREFIXES)


def fast_dds_files(shm_dir: Path = SHM_DIR) -> dict[str, int]:
    """Every Fast DDS file in ``shm_dir``: ``{name: inode}``."""
    out: dict[str, int] = {}
    try:
        entries = list(os.scandir(shm_dir))
    except OSError:
        return out
    for entry in entries:
        if is_fast_dds_file(entry.name):
            try:
                out[entry.name] = entry.inode()
            except OSError:
                continue
    return out


def segment_of(name: str) -> str:
    """The segment a Fast DDS file belongs to: ``X`` for ``X``, ``X_el`` and ``sem.X_mutex``."""
    if name.startswith(SEM_PREFIX) and name.endswith(SEM_SUFFIX):
        return name[len(SEM_PREFIX) : -len(SEM_SUFFIX)]
    if name.endswith(LOCK_SUFFIX):
        return name[: -len(LOCK_SUFFIX)]
    return name


def process_files(pid: int, shm_dir: Path = SHM_DIR) -> dict[str, int]:
    """Fast DDS files process ``pid`` holds open or maps: ``{name: inode}`` (empty once it is gone)."""
    out: dict[str, int] = {}
    prefix = f"{shm_dir}/"
    fd_dir = f"/proc/{pid}/fd"
    try:
        fds = os.listdir(fd_dir)
    except OSError:
        return out
    for fd in fds:
        try:
            target = os.readlink(f"{fd_dir}/{fd}")
            if target.startswith(prefix) and is_fast_dds_file(target[len(prefix) :]):
                out[target[len(prefix) :]] = os.stat(f"{fd_dir}/{fd}").st_ino
        except OSError:
            continue
    try:
        maps = Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return out
    for line in maps.splitlines():
        parts = line.split(maxsplit=5)  # address perms offset dev inode path
        if len(parts) == 6 and parts[5].startswith(prefix):
            name = parts[5][len(prefix) :]
            if is_fast_dds_file(name) and not name.endswith(" (deleted)"):
                out[name] = int(parts[4])
    return out


def lock_is_free(segment: str, shm_dir: Path = SHM_DIR) -> bool:
    """True when no live process holds ``segment``'s lock (or there is no lock file): it is stale."""
    try:
        fd = os.open(shm_dir / (segment + LOCK_SUFFIX), os.O_RDONLY)
    except FileNotFoundError:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    finally:
        os.close(fd)  # releases the lock if it was taken
    return True


@dataclass
class CleanupReport:
    """What :meth:`ShmTracker.cleanup` did: the files removed; the segments kept because a live process
    holds their lock now; and the run's other files still there after it (none, unless a removal failed)."""

    removed: list[str] = field(default_factory=list)
    in_use: list[str] = field(default_factory=list)
    left: list[str] = field(default_factory=list)


@dataclass
class ShmTracker:
    """The Fast DDS files the processes of one run used, and their removal once stale."""

    shm_dir: Path = SHM_DIR
    seen: dict[str, int] = field(default_factory=dict)
    """``{file name: inode}`` of every Fast DDS file a watched process held open or mapped."""

    def observe(self, pids: list[int]) -> None:
        """Record the files the live processes ``pids`` use now (cheap: a few hundred syscalls)."""
        for pid in pids:
            self.seen.update(process_files(pid, self.shm_dir))

    def cleanup(self) -> CleanupReport:
        """Remove the stale files among those seen; call only once every watched process has exited."""
        report = CleanupReport()
        for segment in sorted({segment_of(n) for n in self.seen}):
            self._remove_if_stale(segment, report)
        in_use = set(report.in_use)
        report.left = sorted(n for n in self.seen if segment_of(n) not in in_use and self._is_seen_file(n))
        return report

    def _remove_if_stale(self, segment: str, report: CleanupReport) -> None:
        """Remove ``segment``, its semaphore and its lock if the segment or its lock is the very file (same
        inode) a watched process used, and the lock can be taken (no live owner)."""
        lock_name = segment + LOCK_SUFFIX
        sem_name = f"{SEM_PREFIX}{segment}{SEM_SUFFIX}"
        lock_inode = _inode(self.shm_dir / lock_name)
        if lock_inode is not None and self.seen.get(lock_name) != lock_inode:
            if lock_name in self.seen:
                report.in_use.append(segment)  # the lock was made anew: another process took the segment over
                return
            if not self._is_seen_file(segment):
                return  # nothing here is the run's
        if not (self._is_seen_file(segment) or self._is_seen_file(lock_name)):
            return  # its owner removed it on a clean stop
        try:
            fd = os.open(self.shm_dir / lock_name, os.O_RDONLY | os.O_CREAT, 0o666)
        except OSError:
            report.in_use.append(segment)
            return
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                report.in_use.append(segment)  # a live process holds it
                return
            # The semaphore is opened for a moment at a time, so it is seldom seen mapped: it goes with
            # its segment unless a different file of that name was seen.
            sem_inode = _inode(self.shm_dir / sem_name)
            names = [segment] if self._is_seen_file(segment) else []
            if sem_inode is not None and self.seen.get(sem_name, sem_inode) == sem_inode:
                names.append(sem_name)
            for name in [*names, lock_name]:
                try:
                    (self.shm_dir / name).unlink()
                except OSError:
                    continue  # already gone, or not removable: then listed as left
                report.removed.append(name)
        finally:
            os.close(fd)

    def _is_seen_file(self, name: str) -> bool:
        """The file ``name`` exists and is the very one (same inode) a watched process used."""
        inode = _inode(self.shm_dir / name)
        return inode is not None and self.seen.get(name) == inode


def _inode(path: Path) -> int | None:
    try:
        return path.stat().st_ino
    except OSError:
        return None
