"""No orphans: children die with their parent, and what dead runs left behind is cleaned.

- ``child_preexec(parent_pid)``: run in each child between fork and exec (``subprocess`` preexec):
  ``prctl(PR_SET_PDEATHSIG, SIGTERM)``, so the kernel sends the child SIGTERM when the process that
  started it dies, however it dies (SIGKILL included). A node treats SIGTERM like SIGINT: it stops,
  drains, and the recorder finalizes its file. If the parent died before the prctl, the child exits.
- ``clean_dead_shm()``: Fast DDS keeps a shared-memory segment ``/dev/shm/fastrtps_X`` per participant
  and port, each with a lock file ``fastrtps_X_el`` that its live users hold a ``flock`` on. A lock
  file that nobody holds (the exclusive flock succeeds) and that is older than ``min_age_s`` belongs
  to processes that are dead: the segment, its lock file and its ``sem.fastrtps_X_mutex`` are removed,
  under that flock. Segments without a lock file are left alone (nothing proves them dead).
- ``write_owner(dir)`` / ``clean_dead_temp(prefix)``: a run's temporary folder (``ft launch``'s
  ``/tmp/ft_launch_*``) holds ``owner.json`` with the pid and the kernel start time of the process
  that made it; a folder whose owner no longer runs (no such pid, or another process with that pid)
  is removed. Folders without that file are left alone.
"""

from __future__ import annotations

import ctypes
import fcntl
import json
import os
import shutil
import signal
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

PR_SET_PDEATHSIG = 1
SHM_DIR = Path("/dev/shm")
OWNER_FILE = "owner.json"

try:
    _prctl = ctypes.CDLL(None, use_errno=True).prctl  # resolved here, not in the forked child
except (OSError, AttributeError):  # pragma: no cover - not Linux
    _prctl = None


def child_preexec(parent_pid: int, sig: int = signal.SIGTERM) -> Callable[[], None] | None:
    """A ``preexec_fn`` that makes the child get ``sig`` when ``parent_pid`` dies (None off Linux)."""
    if _prctl is None:
        return None

    def preexec() -> None:
        _prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
        if os.getppid() != parent_pid:  # the parent died before the prctl took effect
            os._exit(1)

    return preexec


def start_time(pid: int) -> int | None:
    """The kernel start time of ``pid`` (clock ticks since boot; /proc/PID/stat field 22), or None."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return int(stat[stat.rindex(")") + 2:].split()[19])


def alive(pid: int, started: int | None) -> bool:
    """Is the process ``pid`` that started at ``started`` still running?"""
    now = start_time(pid)
    return now is not None and (started is None or now == started)


def clean_dead_shm(root: Path = SHM_DIR, min_age_s: float = 10.0) -> list[str]:
    """Remove the Fast DDS segments of dead processes under ``root``; returns the names removed."""
    removed: list[str] = []
    try:
        names = set(os.listdir(root))
    except OSError:
        return removed
    now = time.time()
    for lock in sorted(n for n in names if n.startswith("fastrtps_") and n.endswith("_el")):
        base = lock[:-3]
        path = root / lock
        try:
            if now - path.stat().st_mtime < min_age_s:
                continue
            fd = os.open(path, os.O_RDWR)
        except OSError:
            continue
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                continue  # someone alive holds it
            for name in (base, f"sem.{base}_mutex", f"{base}_sl", lock):
                try:
                    (root / name).unlink()
                    removed.append(name)
                except FileNotFoundError:
                    pass
                except OSError:
                    break
        finally:
            os.close(fd)
    return removed


def write_owner(directory: str | os.PathLike) -> None:
    """Mark ``directory`` as this process's (``clean_dead_temp`` removes it once we are dead)."""
    pid = os.getpid()
    (Path(directory) / OWNER_FILE).write_text(json.dumps({"pid": pid, "start_time": start_time(pid)}))


def clean_dead_temp(prefix: str = "ft_launch_", root: str | os.PathLike | None = None) -> list[str]:
    """Remove ``root/prefix*`` folders whose owner process is dead; returns the paths removed."""
    base = Path(root or tempfile.gettempdir())
    removed = []
    for d in sorted(base.glob(f"{prefix}*")):
        try:
            owner = json.loads((d / OWNER_FILE).read_text())
            pid, started = int(owner["pid"]), owner.get("start_time")
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if pid == os.getpid() or alive(pid, started):
            continue
        shutil.rmtree(d, ignore_errors=True)
        removed.append(str(d))
    return removed


def clean_dead_runs() -> None:
    """What a later run does first: the dead runs' segments and temporary folders."""
    clean_dead_shm()
    clean_dead_temp()
