"""The direct runner's log written by its writer process (``ft_bringup.log_feed``): the same log as
written in the loop's process, the writer reaped, and what a failing runner or writer keeps."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from ft_bringup import direct_runner, log_feed
from ft_bringup.bag import bag_info, read_messages
from ft_bringup.bag.reader import decode
from ft_bringup.run_record import load_run
from ft_msgs_py import topics as T
from ft_scenario.scenario import load_scenario

# a failure (events, brakes in the markers, /diagnostics on the stage changes) and, with the momentum
# detector, /ft/residuals at every step; long enough for two rclpy-checked steps (0, 500, 1000)
SCENARIOS = [("serial_paper_gain1", ["run.duration_s=1.3", "faults.0.time_s=0.4"]),
             ("serial_observer_gain1", ["run.duration_s=1.1", "faults.0.time_s=0.4"]),
             ("parallel_paper", ["run.duration_s=1.1", "faults.0.time_s=0.4", "faults.1.time_s=0.8"])]


def _messages(path: Path) -> list[tuple]:
    """The log's messages; events, diagnostics and residuals decoded (rclpy's CDR padding is
    uninitialised),
    RUN_END without its wall time."""
    out = []
    for m in read_messages(path):
        data: object = m.data
        if m.topic in (T.EVENTS, T.DIAGNOSTICS, T.RESIDUALS):
            data = decode(m.type_name, m.data)
            if m.topic == T.EVENTS and "RUN_END" in data.data:
                data = "RUN_END"
        out.append((m.topic, m.log_time_ns, m.publish_time_ns, data))
    return out


@pytest.fixture(autouse=True)
def _process_writer(monkeypatch: pytest.MonkeyPatch) -> None:
    """The writer process even where an earlier test of the session left a thread running."""
    monkeypatch.setenv("FT_TWIN_CACHE", "off")
    monkeypatch.setattr(direct_runner, "writer_process_possible", lambda: True)


@pytest.mark.parametrize(("name", "sets"), SCENARIOS)
def test_the_writer_process_writes_the_log_of_the_loops_process(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                 name: str, sets: list[str]) -> None:
    scenario = load_scenario(name, sets)
    started: list[int] = []
    fork = log_feed.ProcessLog.__init__

    def spy(self: log_feed.ProcessLog, feed: log_feed.LogFeed) -> None:
        fork(self, feed)
        started.append(self.pid)

    monkeypatch.setattr(log_feed.ProcessLog, "__init__", spy)
    forked = direct_runner.simulate(scenario, tmp_path / "process.mcap")
    assert len(started) == 1 and forked.log_writer_cpu_s > 0.0
    with pytest.raises(ChildProcessError):  # reaped: no zombie
        os.waitpid(started[0], os.WNOHANG)
    monkeypatch.setattr(direct_runner, "writer_process_possible", lambda: False)
    inline = direct_runner.simulate(scenario, tmp_path / "inline.mcap")
    assert len(started) == 1 and inline.log_writer_cpu_s == 0.0
    for field in ("position", "velocity", "effort", "command", "ee_pose", "mode", "desired"):
        assert np.array_equal(getattr(forked, field), getattr(inline, field), equal_nan=True), field
    assert forked.events[:-1] == inline.events[:-1]
    assert forked.summary_inputs.to_bytes() == inline.summary_inputs.to_bytes()
    ours, theirs = _messages(tmp_path / "process.mcap"), _messages(tmp_path / "inline.mcap")
    assert len(ours) == len(theirs) > 7 * scenario.num_steps
    assert ours == theirs
    assert {m[0] for m in ours} >= {T.ARM_MARKERS, T.DIAGNOSTICS, T.EVENTS}


def test_no_writer_process_beside_other_threads(monkeypatch: pytest.MonkeyPatch) -> None:
    """A process with another Python thread (a Dask worker) writes its log in the loop's process."""
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait, daemon=True)
    thread.start()
    try:
        assert not log_feed.writer_process_possible()
    finally:
        stop.set()
        thread.join()
    monkeypatch.setenv("FT_LOG_WRITER", "inline")
    assert not log_feed.writer_process_possible()


def test_a_runner_that_fails_keeps_its_complete_steps(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """An error in the loop: the writer still finalises the file with the steps handed to it."""
    from ft_controller import controller_core

    compute = controller_core.ControllerCore.compute

    def failing(self, sample, desired, mode):  # noqa: ANN001, ANN202
        if sample.step == 700:
            raise RuntimeError("controller broke")
        return compute(self, sample, desired, mode)

    monkeypatch.setattr(controller_core.ControllerCore, "compute", failing)
    path = tmp_path / "run.mcap"
    with pytest.raises(RuntimeError, match="controller broke"):
        direct_runner.simulate(load_scenario("serial_nominal", ["run.duration_s=2"]), path)
    info = bag_info(path)
    assert info["has_footer"] and info["error"] is None
    rec = load_run(path)
    assert not rec.complete and rec.time_s.shape[0] == 700  # steps 0..699: every complete one


def test_a_failing_writer_is_one_error_and_keeps_what_it_wrote(tmp_path: Path,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    write_steps = log_feed.LogFeed.write_steps

    def failing(self: log_feed.LogFeed, last: int, extras: dict) -> None:
        if last >= 600:
            raise OSError(28, "No space left on device")
        write_steps(self, last, extras)

    monkeypatch.setattr(log_feed.LogFeed, "write_steps", failing)
    path = tmp_path / "run.mcap"
    with pytest.raises(log_feed.LogWriterError, match=r"run\.mcap: OSError: .*No space left on device$"):
        direct_runner.simulate(load_scenario("serial_nominal", ["run.duration_s=2"]), path)
    assert bag_info(path)["has_footer"]
    assert 0 < load_run(path).time_s.shape[0] < 600


def test_a_killed_runner_leaves_a_finalised_log_and_no_writer(tmp_path: Path) -> None:
    """SIGKILL of the runner: its writer sees the pipe end, finalises the file and exits."""
    path = tmp_path / "run.mcap"
    code = ("import sys; from ft_bringup.direct_runner import simulate; from ft_scenario.scenario import "
            "load_scenario; simulate(load_scenario('serial_nominal', ['run.duration_s=600']), sys.argv[1])")
    proc = subprocess.Popen([sys.executable, "-c", code, str(path)])
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 60 and not (path.is_file() and path.stat().st_size > 256 * 1024):
            time.sleep(0.05)
        assert proc.poll() is None, "the run ended before the kill"
        writers = _children(proc.pid)
        assert len(writers) == 1
    finally:
        proc.kill()
        proc.wait()
    t0 = time.monotonic()
    while time.monotonic() - t0 < 30 and _alive(writers[0]):
        time.sleep(0.05)
    assert not _alive(writers[0]), "the writer outlived its runner"
    info = bag_info(path)
    assert info["has_footer"] and info["error"] is None and info["message_count"] > 1000


def _children(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return [int(p) for p in out.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return not (stat.is_file() and stat.read_text().split(")")[-1].split()[0] == "Z")


def test_sigterm_to_the_group_finalises_the_log(tmp_path: Path) -> None:
    """SIGTERM to the runner's process group (the writer too): exit 143 and a finalised file."""
    path = tmp_path / "run.mcap"
    code = ("import sys; from ft_bringup.direct_runner import simulate; from ft_scenario.scenario import "
            "load_scenario; simulate(load_scenario('serial_nominal', ['run.duration_s=600']), sys.argv[1])")
    proc = subprocess.Popen([sys.executable, "-c", code, str(path)], start_new_session=True)
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 60 and not (path.is_file() and path.stat().st_size > 256 * 1024):
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGTERM)
        assert proc.wait(timeout=30) == 128 + signal.SIGTERM
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    info = bag_info(path)
    assert info["has_footer"] and info["error"] is None and info["message_count"] > 1000
