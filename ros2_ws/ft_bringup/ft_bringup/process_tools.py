"""Start, watch and stop the graph's OS processes (each in its own process group); reap every one.

Only processes started here are ever signalled, by their own process-group id. Stopping sends SIGINT
to the group, waits, then escalates to SIGTERM and finally SIGKILL. Each child's merged stdout/stderr
is read by a thread into a bounded buffer and, optionally, a log file and an echo stream.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from ft_bringup import network, orphans

#: The variables that keep a process's DDS on loopback (``ft_bringup.network``, the default mode).
LOCALHOST_DISCOVERY = network.network_env("loopback")


def graph_env(domain_id: int, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """The environment of a graph child: ``base`` (default ``os.environ``) plus the domain id, the
    network mode of ``ft_bringup.network`` (loopback only unless ``FT_NETWORK=open``) and unbuffered
    Python output."""
    if not 0 <= int(domain_id) <= 232:
        raise ValueError(f"domain_id: expected 0..232, got {domain_id!r}")
    env = dict(os.environ if base is None else base)
    network.apply(env, env.get(network.ENV_VAR))
    env["ROS_DOMAIN_ID"] = str(int(domain_id))
    env["PYTHONUNBUFFERED"] = "1"
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the discovery range replaces it
    return env


@dataclass
class ManagedProcess:
    """One child process (leader of its own process group) and its captured output."""

    name: str
    argv: list[str]
    popen: subprocess.Popen
    lines: deque = field(default_factory=lambda: deque(maxlen=2000))
    reader: threading.Thread | None = None
    log_file: TextIO | None = None

    @property
    def pid(self) -> int:
        return self.popen.pid

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()

    def running(self) -> bool:
        return self.popen.poll() is None

    def wait(self, timeout_s: float | None = None) -> int:
        """Wait for the exit (``subprocess.TimeoutExpired`` after ``timeout_s`` seconds), then for the
        reader to take the last lines, so that ``output()`` holds everything printed; the exit code."""
        rc = self.popen.wait(timeout=timeout_s)
        if self.reader is not None:
            self.reader.join(timeout=5.0)
        return rc

    def output(self) -> str:
        """Everything captured so far (last 2000 lines)."""
        return "\n".join(self.lines)

    def tail(self, n: int = 20) -> str:
        return "\n".join(list(self.lines)[-n:])

    def wait_for_line(self, text: str, timeout_s: float = 30.0, poll_s: float = 0.05) -> bool:
        """True once a captured line contains ``text``; False after ``timeout_s`` (seconds) or once the
        process has exited without printing it (its last lines are read after the exit)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if any(text in line for line in list(self.lines)):
                return True
            if not self.running():
                if self.reader is not None:
                    self.reader.join(timeout=1.0)
                return any(text in line for line in list(self.lines))
            time.sleep(poll_s)
        return False


def _pump(proc: ManagedProcess, echo: TextIO | None, prefix: str) -> None:
    stream = proc.popen.stdout
    assert stream is not None
    for raw in iter(stream.readline, ""):
        line = raw.rstrip("\n")
        proc.lines.append(line)
        if proc.log_file is not None:
            try:
                proc.log_file.write(raw)
                proc.log_file.flush()
            except ValueError:  # closed at teardown
                pass
        if echo is not None:
            echo.write(f"{prefix}{line}\n")
            echo.flush()
    stream.close()


def start_process(
    name: str,
    argv: list[str],
    *,
    env: Mapping[str, str] | None = None,
    cwd: str | os.PathLike | None = None,
    log_path: str | os.PathLike | None = None,
    echo: TextIO | None = None,
) -> ManagedProcess:
    """Start ``argv`` as the leader of a new session/process group; capture its merged output. The
    child gets SIGTERM when this process dies (``ft_bringup.orphans``).

    ``log_path``: also write the output there; ``echo``: also copy each line there, prefixed ``[name]``.
    """
    if not argv:
        raise ValueError(f"argv of {name!r}: empty command")
    popen = subprocess.Popen(
        list(argv),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        bufsize=1,
        env=None if env is None else dict(env),
        cwd=cwd,
        start_new_session=True,
        preexec_fn=orphans.child_preexec(os.getpid()),  # SIGTERM when we die, however (no orphans)
    )
    proc = ManagedProcess(name=name, argv=list(argv), popen=popen)
    if log_path is not None:
        Path(log_path).parent.mkdir(parents=True, exist_ok=True)
        proc.log_file = open(log_path, "w", encoding="utf-8")  # noqa: SIM115 (closed in stop_process)
    proc.reader = threading.Thread(target=_pump, args=(proc, echo, f"[{name}] "), daemon=True)
    proc.reader.start()
    return proc


def _signal_group(proc: ManagedProcess, sig: int) -> None:
    """Send ``sig`` to the child's own process group (its pid), nothing else."""
    try:
        os.killpg(proc.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def _finish(proc: ManagedProcess) -> None:
    if proc.reader is not None:
        proc.reader.join(timeout=2.0)
    if proc.log_file is not None:
        proc.log_file.close()
        proc.log_file = None


def stop_process(proc: ManagedProcess, *, timeout_s: float = 10.0, first_signal: int = signal.SIGINT,
                 already_signalled: bool = False) -> int:
    """Stop one child: ``first_signal`` to its group, wait ``timeout_s``, then SIGTERM, then SIGKILL.

    ``already_signalled``: the first signal was sent already (only wait, then escalate).
    Returns its exit code (negative = killed by that signal, as ``subprocess`` reports it). Reaps it.
    """
    ladder = ((first_signal, timeout_s), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0))
    for i, (sig, wait_s) in enumerate(ladder):
        if proc.popen.poll() is not None:
            break
        if i > 0 or not already_signalled:
            _signal_group(proc, sig)
        try:
            proc.popen.wait(timeout=wait_s)
        except subprocess.TimeoutExpired:
            continue
    rc = proc.popen.wait()
    _finish(proc)
    return rc


def stop_all(procs: Iterable[ManagedProcess], *, timeout_s: float = 10.0) -> dict[str, int]:
    """Send SIGINT to every running child at once, then stop/reap each; returns name -> exit code."""
    procs = list(procs)
    signalled = set()
    for p in procs:
        if p.running():
            _signal_group(p, signal.SIGINT)
            signalled.add(p.name)
    deadline = time.monotonic() + timeout_s
    codes = {}
    for p in procs:
        remaining = max(0.1, deadline - time.monotonic())
        codes[p.name] = stop_process(p, timeout_s=remaining, already_signalled=p.name in signalled)
    return codes


def wait_any_exit(procs: Iterable[ManagedProcess], timeout_s: float,
                  poll_s: float = 0.05) -> ManagedProcess | None:
    """Wait until one of ``procs`` has exited (returns it) or ``timeout_s`` passed (returns None)."""
    procs = list(procs)
    deadline = time.monotonic() + timeout_s
    while True:
        for p in procs:
            if not p.running():
                return p
        if time.monotonic() >= deadline:
            return None
        time.sleep(poll_s)


def python_module_argv(module: str, *args: str) -> list[str]:
    """``[python, -m, module, *args]`` with this interpreter (the project's venv)."""
    return [sys.executable, "-m", module, *args]


class ProcessGroup:
    """A set of children started together; ``with`` guarantees every one is stopped and reaped."""

    def __init__(self, *, env: Mapping[str, str] | None = None, log_dir: str | os.PathLike | None = None,
                 echo: TextIO | None = None) -> None:
        self.env = env
        self.log_dir = None if log_dir is None else Path(log_dir)
        self.echo = echo
        self.procs: dict[str, ManagedProcess] = {}
        self.exit_codes: dict[str, int] = {}

    def start(self, name: str, argv: list[str]) -> ManagedProcess:
        if name in self.procs:
            raise ValueError(f"process name {name!r}: already started")
        log = None if self.log_dir is None else self.log_dir / f"{name}.log"
        p = start_process(name, argv, env=self.env, log_path=log, echo=self.echo)
        self.procs[name] = p
        return p

    def stop(self, name: str, *, timeout_s: float = 10.0, first_signal: int = signal.SIGINT) -> int:
        rc = stop_process(self.procs[name], timeout_s=timeout_s, first_signal=first_signal)
        self.exit_codes[name] = rc
        return rc

    def stop_all(self, *, timeout_s: float = 10.0, except_names: Iterable[str] = ()) -> dict[str, int]:
        """Stop every child still running but ``except_names`` (all signalled at once); returns the
        exit codes of every child stopped so far."""
        skip = set(except_names)
        todo = [p for n, p in self.procs.items() if n not in self.exit_codes and n not in skip]
        self.exit_codes.update(stop_all(todo, timeout_s=timeout_s))
        return dict(self.exit_codes)

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()
