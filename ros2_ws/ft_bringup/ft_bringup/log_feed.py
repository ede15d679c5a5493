"""The direct runner's log, written beside the loop: the loop keeps each step's numbers in its rows,
and a writer turns them into the log's messages, in a process of its own where it can.

``LogFeed`` is the one implementation of what the log holds per step: given the run's rows
(``run_log.StepRows``, row k = step k) and what the rows do not hold (the step's events, the
/diagnostics inputs, the residual row, the last desired state), it writes step after step through
``run_log.StepWriter``, then the arm's markers of the frame steps (``ft_sim.arm_view.step_markers``,
from the rows' sample, truth, mode k-1 and desired k), then the residuals: the messages, order and
times the loop wrote itself before (``test_log_feed``). The rows' ``prepare`` (the serial arm's true tip
poses from the true positions) is called for every step it writes, so with a log the writer fills the
run's tip poses too.

Two ways to run it, the same file:

- ``ProcessLog`` (where the runner is the process's only thread, on POSIX with two cores or more:
  ``writer_process_possible``): the run's rows live in anonymous shared memory (``shared_zeros``) and
  the writer is a forked process. The loop sends, every ``SHIP_STEPS`` steps (``TAIL_SHIP_STEPS`` near
  the end), the last complete step and that batch's extras through a pipe (one pickled frame, length
  first); the writer does CDR, MCAP records, chunks, zstd and the file on the other core.
  It ignores SIGINT and SIGTERM (a terminal's Ctrl-C reaches the whole process group): it ends when
  told to close, or when the pipe ends (the runner died or was interrupted inside a frame, whose batch is
  then dropped), and always finalises the file with every step it was given. The runner waits for it in
  ``close`` (``os.waitpid``: no zombie); an error inside the writer comes back as its one-line text and
  is raised there (``LogWriterError``). Its CPU time comes back too (``writer_cpu_s``).
- ``InlineLog`` (threads present, e.g. a Dask worker's ``--keep-logs``): the same ``LogFeed`` called in
  the loop's process at each batch, with the BagWriter's own signal handling.
"""

from __future__ import annotations

import gc
import mmap
import os
import pickle
import signal
import struct
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ft_bringup.run_log import StepWriter
from ft_msgs_py import convert
from ft_msgs_py.layouts import DesiredState, SupervisorOutput
from ft_sim.arm_view import ArmViewCore, step_markers

#: The loop hands the writer its steps this many at a time; in the run's last ``SHIP_STEPS`` steps,
#: ``TAIL_SHIP_STEPS`` at a time, so that what the writer has left when the loop ends is short.
SHIP_STEPS = 250
TAIL_SHIP_STEPS = 25
_FRAME_HEAD = struct.Struct("<Q")

# What a step gives the log beyond its rows: events (dicts), /diagnostics inputs (health, stage, values)
# or None, the residual row or None, the flat desired state sent in the step where the rows end or None.
Extras = tuple[list[dict[str, Any]], Any, Any, Any]
_NO_EXTRAS: Extras = ((), None, None, None)


class LogWriterError(RuntimeError):
    """The log writer process failed; the message is its one-line error."""


def writer_process_possible() -> bool:
    """Whether the log is written by a forked process: POSIX, more than one core, called from the main
    thread of a process that runs no other Python thread (forking a threaded process is not safe),
    and not ``FT_LOG_WRITER=inline``."""
    return (hasattr(os, "fork") and (os.cpu_count() or 1) > 1
            and threading.current_thread() is threading.main_thread() and threading.active_count() == 1
            and os.environ.get("FT_LOG_WRITER", "") != "inline")


def shared_zeros(shape: tuple[int, ...], dtype: Any = float) -> np.ndarray:
    """A zeroed array in anonymous shared memory (``mmap`` MAP_SHARED): a process forked afterwards
    sees what this one writes into it."""
    dt = np.dtype(dtype)
    size = int(np.prod(shape)) * dt.itemsize
    buf = mmap.mmap(-1, max(size, 1))
    return np.frombuffer(buf, dtype=dt, count=int(np.prod(shape))).reshape(shape)


class LogFeed:
    """Writes the run's steps from its rows (see the module docstring). ``initial_mode``: the mode in
    force before step 0 (the brakes of step 0's markers)."""

    def __init__(self, step_writer: StepWriter, view: ArmViewCore, initial_mode: SupervisorOutput) -> None:
        if step_writer.rows is None:
            raise ValueError("LogFeed: the StepWriter needs the run's rows")
        self.sw = step_writer
        self.view = view
        self.initial_mode = initial_mode
        self.next_step = 0
        self._n = step_writer.rows.position.shape[1]
        self.last_step = step_writer.rows.position.shape[0] - 1  # the run's last step (row k = step k)

    def write_steps(self, last: int, extras: dict[int, Extras]) -> None:
        """Write the steps from ``next_step`` to ``last`` (their rows complete), ``extras`` by step."""
        sw, view, rows, n = self.sw, self.view, self.sw.rows, self._n
        dt_ns = sw.dt_ns
        for k in range(self.next_step, last + 1):
            events, diag, residual, desired_next = extras.get(k, _NO_EXTRAS)
            if k == 0:
                sw.write_initial_desired(DesiredState.from_array(rows.desired[0], n))
            message = None
            if diag is not None:
                health, stage, values = diag
                message = convert.diagnostics_msg(k * dt_ns, sw.joint_names, health, stage, values=values)
            sw.write_step_rows(k, events, message, desired_next)
            if view.due(k):
                sample, truth = sw.sample_records(k)
                mode_prev = self.initial_mode if k == 0 else SupervisorOutput.from_array(rows.mode[k - 1], n)
                desired = None if k == 0 else DesiredState.from_array(rows.desired[k], n)
                sw.write_markers(k, step_markers(view, sample, truth, mode_prev, desired))
            if residual is not None:
                sw.write_residuals(residual)
        if self.next_step == 0:  # the close's metadata template, made while the loop runs
            sw.writer.prepare_metadata()
        self.next_step = max(self.next_step, last + 1)

    def write_event(self, event: dict[str, Any]) -> None:
        self.sw.write_event(event)

    def add_attachment(self, name: str, media_type: str, data: bytes | Callable[[], bytes]) -> None:
        """``BagWriter.add_attachment`` after the steps that wait (``data``: bytes or what makes them)."""
        self.sw.flush()
        self.sw.writer.add_attachment(name, media_type, data)

    def close(self) -> None:
        """Write what waits and finalise the file (idempotent)."""
        if not self.sw.writer.closed:
            self.sw.flush()
        self.sw.writer.close()


class _Batches:
    """What both transports share: the extras of the steps not yet handed over, the last complete step."""

    def __init__(self, feed: LogFeed) -> None:
        self._last_step = feed.last_step
        self._extras: dict[int, Extras] = {}
        self._done = -1
        self._handed = -1
        self._hand_at = self._next_hand_over()

    def step(self, k: int, events: list[dict[str, Any]], diagnostics: Any = None, residual: Any = None,
             desired_next: Any = None) -> None:
        """Step ``k`` is complete: its rows are written; what the log needs beyond them."""
        if events or diagnostics is not None or residual is not None or desired_next is not None:
            self._extras[k] = (events, diagnostics, residual, desired_next)
        self._done = k
        if k >= self._hand_at:
            self._hand_over()

    def _next_hand_over(self) -> int:
        """The first step k after the last handed over at which ``k - handed`` reaches ``SHIP_STEPS``
        (``TAIL_SHIP_STEPS`` within the run's last ``SHIP_STEPS`` steps)."""
        k = self._handed + SHIP_STEPS
        if self._last_step - k >= SHIP_STEPS:
            return k
        return min(k, max(self._handed + TAIL_SHIP_STEPS, self._last_step - SHIP_STEPS + 1))

    def _take(self) -> tuple[int, dict[int, Extras]] | None:
        if self._done <= self._handed:
            return None
        batch = (self._done, self._extras)
        self._extras, self._handed = {}, self._done
        self._hand_at = self._next_hand_over()
        return batch

    def _hand_over(self) -> None:
        raise NotImplementedError


class InlineLog(_Batches):
    """``LogFeed`` called in the loop's process (module docstring)."""

    def __init__(self, feed: LogFeed) -> None:
        super().__init__(feed)
        self.feed = feed
        self.writer_cpu_s = 0.0  # no process of its own: its CPU is the runner's

    def _hand_over(self) -> None:
        batch = self._take()
        if batch is not None:
            self.feed.write_steps(*batch)

    def write_event(self, event: dict[str, Any]) -> None:
        self._hand_over()
        self.feed.write_event(event)

    def add_attachment(self, name: str, media_type: str, data: bytes | Callable[[], bytes]) -> None:
        self._hand_over()
        self.feed.add_attachment(name, media_type, data)

    def close(self) -> None:
        try:
            if not self.feed.sw.writer.closed:  # a signal closes the writer itself (BagWriter)
                self._hand_over()
        finally:
            self.feed.close()


class ProcessLog(_Batches):
    """``LogFeed`` in a forked writer process (module docstring). Fork it after the rows are in
    ``shared_zeros`` arrays and the log file is open; nothing of the feed is used in this process after."""

    def __init__(self, feed: LogFeed) -> None:
        super().__init__(feed)
        self.path = feed.sw.writer.path
        self.writer_cpu_s = 0.0
        cmd_r, cmd_w = os.pipe()
        res_r, res_w = os.pipe()
        pid = os.fork()
        if pid == 0:  # the writer
            code = 0
            try:
                os.close(cmd_w)
                os.close(res_r)
                _serve(feed, cmd_r, res_w)
            except BaseException:  # noqa: BLE001 -- nothing may escape a forked child
                code = 1
            finally:
                os._exit(code)
        os.close(cmd_r)
        os.close(res_w)
        self.pid, self._cmd, self._res = pid, cmd_w, res_r
        self._broken = False  # a frame was cut (a signal inside its write) or the writer is gone
        self._closed = False
        self._old_term: Any = None
        if threading.current_thread() is threading.main_thread():
            # SIGTERM as the BagWriter's handler did it: SystemExit, so that ``close`` still runs
            self._old_term = signal.signal(signal.SIGTERM, _raise_exit)

    def _send(self, message: tuple[Any, ...]) -> None:
        if self._broken:
            return
        data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
        view = memoryview(_FRAME_HEAD.pack(len(data)) + data)
        self._broken = True  # until the whole frame is in the pipe
        try:
            while view:
                view = view[os.write(self._cmd, view):]
        except BrokenPipeError:
            return  # the writer ended: its error comes back in ``close``
        self._broken = False

    def _hand_over(self) -> None:
        batch = self._take()
        if batch is not None:
            self._send(("steps", *batch))

    def write_event(self, event: dict[str, Any]) -> None:
        self._hand_over()
        self._send(("event", event))

    def add_attachment(self, name: str, media_type: str, data: bytes | Callable[[], bytes]) -> None:
        self._hand_over()
        self._send(("attachment", name, media_type, data))

    def close(self) -> None:
        """Hand over the complete steps, let the writer finalise the file, wait for it (idempotent).
        Raises ``LogWriterError`` if the writer failed."""
        if self._closed:
            return
        self._closed = True
        try:
            self._hand_over()
            self._send(("close",))
        finally:
            os.close(self._cmd)
            result = _read_all(self._res)
            os.close(self._res)
            status = _wait(self.pid)
            if self._old_term is not None:
                signal.signal(signal.SIGTERM, self._old_term)
        try:
            error, self.writer_cpu_s = pickle.loads(result)
        except Exception:  # noqa: BLE001 -- no result: the writer was killed
            error = f"the log writer process ended without a result (wait status {status})"
        if error is not None:
            raise LogWriterError(f"{self.path}: {error}")


def _raise_exit(signo: int, _frame: Any) -> None:
    raise SystemExit(128 + signo)


def _wait(pid: int) -> int:
    """``waitpid`` of the writer, the runner's interrupts held until it is reaped (it ends on its own:
    its pipe is closed)."""
    interrupted = None
    while True:
        try:
            status = os.waitpid(pid, 0)[1]
            break
        except ChildProcessError:
            status = -1
            break
        except (KeyboardInterrupt, SystemExit) as exc:
            interrupted = exc
    if interrupted is not None:
        raise interrupted
    return status


def _read_exactly(fd: int, count: int) -> bytes | None:
    parts, got = [], 0
    while got < count:
        chunk = os.read(fd, min(count - got, 1 << 20))
        if not chunk:
            return None
        parts.append(chunk)
        got += len(chunk)
    return b"".join(parts)


def _read_all(fd: int) -> bytes:
    parts = []
    while True:
        try:
            chunk = os.read(fd, 65536)
        except (KeyboardInterrupt, SystemExit):
            continue  # the writer is finishing: its result first
        if not chunk:
            return b"".join(parts)
        parts.append(chunk)


def _serve(feed: LogFeed, cmd: int, result: int) -> None:
    """The writer process: apply the runner's frames to ``feed`` until ``close`` or the pipe's end;
    always finalise the file; report (error or None, CPU seconds) on ``result``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    gc.freeze()  # what the runner had before the fork need not be rescanned
    error = None
    try:
        while True:
            head = _read_exactly(cmd, _FRAME_HEAD.size)
            body = None if head is None else _read_exactly(cmd, _FRAME_HEAD.unpack(head)[0])
            if body is None:  # the runner's end (or a cut frame): keep what was given
                break
            op, *args = pickle.loads(body)
            if op == "steps":
                feed.write_steps(*args)
            elif op == "event":
                feed.write_event(*args)
            elif op == "attachment":
                feed.add_attachment(*args)
            elif op == "close":
                break
            else:
                raise ValueError(f"unknown log writer operation {op!r}")
    except Exception as exc:  # noqa: BLE001 -- reported to the runner as one line
        error = f"{type(exc).__name__}: {exc}"
    try:
        feed.close()
    except Exception as exc:  # noqa: BLE001
        error = error or f"{type(exc).__name__}: {exc}"
    data = pickle.dumps((error, time.process_time()))
    view = memoryview(data)
    try:
        while view:
            view = view[os.write(result, view):]
    except OSError:
        pass  # the runner is gone
    os.close(result)


def open_log(feed: LogFeed, in_process: bool) -> InlineLog | ProcessLog:
    """The feed run in the loop's process (``in_process``) or in a writer process."""
    if in_process:
        if threading.current_thread() is threading.main_thread():
            # Ctrl-C / SIGTERM inside an MCAP write would finalise a half-written chunk: the writer holds
            # the signal until the message is stored, closes the file, then raises
            feed.sw.writer.finalize_on_signals()
        return InlineLog(feed)
    return ProcessLog(feed)


__all__ = ["SHIP_STEPS", "TAIL_SHIP_STEPS", "InlineLog", "LogFeed", "LogWriterError", "ProcessLog", "open_log",
           "shared_zeros", "writer_process_possible"]
