"""No orphans (issue 14, item 3): SIGKILL of ``ft run --runner graph`` or ``ft launch`` ends every
child within seconds, the recorder finalizes its log, and a later run removes the temporary folder
and the Fast DDS shared-memory segments that the dead processes left."""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import pytest

from ft_bringup import orphans, process_tools
from ft_bringup.bag import bag_info

pytestmark = pytest.mark.graph

END_WITHIN_S = 20.0  # SIGTERM -> stop, flush (<= 4 s), recorder drain and finalize, on a loaded machine


def children_of(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat[stat.rindex(")") + 2:].split()[1]) == pid:
                out.append(int(d.name))
    return out


def start_ft(domain_id: int, *args: str) -> process_tools.ManagedProcess:
    argv = [sys.executable, "-m", "ft_bringup.cli", *args, "--domain-id", str(domain_id)]
    return process_tools.start_process("ft", argv, env=process_tools.graph_env(domain_id))



def kill_and_watch(p: process_tools.ManagedProcess) -> list[int]:
    """SIGKILL ``p`` (only it); returns its children's pids still alive after END_WITHIN_S."""
    kids = children_of(p.pid)
    assert kids, p.output()
    started = {k: orphans.start_time(k) for k in kids}
    os.kill(p.pid, signal.SIGKILL)
    p.popen.wait()
    deadline = time.monotonic() + END_WITHIN_S
    while time.monotonic() < deadline and any(orphans.alive(k, started[k]) for k in kids):
        time.sleep(0.2)
    left = [k for k in kids if orphans.alive(k, started[k])]
    for k in left:  # do not leave them behind even when the test fails
        os.kill(k, signal.SIGKILL)
    return left


def test_killed_graph_run_leaves_no_process_and_a_finalized_log(tmp_path: Path, domain_id: int) -> None:
    p = start_ft(domain_id, "run", "serial_nominal", "--runner", "graph", "--set", "run.duration_s=60",
                 "--out", str(tmp_path), "--no-figures")
    try:
        assert p.wait_for_line("all nodes ready", 120.0), p.output()
        time.sleep(1.0)
        assert kill_and_watch(p) == [], p.output()
    finally:
        process_tools.stop_process(p, timeout_s=1.0)
    info = bag_info(tmp_path / "run.mcap")
    assert info["has_footer"] and not info["truncated"], info
    assert info["message_count"] > 100


def test_killed_launch_leaves_nothing_a_later_run_does_not_clean(domain_id: int) -> None:
    import tempfile

    before_tmp = set(Path(tempfile.gettempdir()).glob("ft_launch_*"))
    before_shm = set(os.listdir(orphans.SHM_DIR))
    p = start_ft(domain_id, "launch", "serial_nominal", "--processes", "composed", "--rate", "1")
    try:
        assert p.wait_for_line("all nodes ready", 120.0), p.output()
        ours = set(Path(tempfile.gettempdir()).glob("ft_launch_*")) - before_tmp
        assert ours and all((d / orphans.OWNER_FILE).exists() for d in ours)
        assert kill_and_watch(p) == [], p.output()
    finally:
        process_tools.stop_process(p, timeout_s=1.0)
    orphans.clean_dead_temp()  # what a later run does first (another test's run may have done it already)
    assert not any(d.exists() for d in ours)
    new_shm = set(os.listdir(orphans.SHM_DIR)) - before_shm
    orphans.clean_dead_shm(min_age_s=0.0)
    remaining = {n for n in new_shm if n.endswith("_el") and (orphans.SHM_DIR / n).exists()}
    for n in remaining:  # only segments some live process (another run on this machine) still holds
        import fcntl

        fd = os.open(orphans.SHM_DIR / n, os.O_RDWR)
        try:
            with pytest.raises(OSError):
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        finally:
            os.close(fd)
