"""Every process the project starts binds and discovers on loopback only (issue 14, item 10): the
sockets of the graph's children, of the runner itself and of ``ft replay`` are all on 127.0.0.1
(read from /proc); ``--network open`` opens them again (so the check can fail)."""

from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from ft_bringup import graph_runner, network, process_tools
from ft_bringup.sockets import exposed, ip_sockets

pytestmark = pytest.mark.graph


def test_graph_children_and_runner_bind_loopback_only(tmp_path: Path, graph_api: Any, domain_id: int) -> None:
    scenario = graph_api.load("serial_nominal", ["trajectory.duration_s=2.0"])
    seen: dict[str, list[tuple[str, str, int]]] = {}
    stop = threading.Event()

    def watch(group: process_tools.ProcessGroup) -> None:
        def poll() -> None:
            while not stop.wait(0.3):
                for name, p in list(group.procs.items()) + [("runner", None)]:
                    pid = os.getpid() if p is None else p.pid
                    if p is not None and not p.running():
                        continue
                    try:
                        seen.setdefault(name, []).extend(ip_sockets(pid))
                    except OSError:  # it just ended
                        pass

        threading.Thread(target=poll, daemon=True).start()

    try:
        code = graph_runner.run_graph(scenario, tmp_path, domain_id=domain_id, on_started=watch,
                                      peer_timeout_s=graph_api.RELAXED_PEER_TIMEOUT_S, write_outputs=False)
    finally:
        stop.set()
    assert code == 0
    # a normal run logs one message of every per-step topic per step (item 7; /clock lost some before)
    from collections import Counter

    from ft_bringup.bag import read_messages
    from ft_bringup.run_pipeline import write_run_outputs
    from ft_msgs_py import topics as T

    summary = write_run_outputs(tmp_path, figures=False)  # what ``ft report`` (and run_graph) computes
    counts = Counter(m.topic for m in read_messages(tmp_path / "run.mcap"))
    per_step = (T.CLOCK, T.JOINT_STATES, T.FAULT_TRUTH, T.EE_POSE, T.COMMANDS, T.SUPERVISOR_MODE)
    assert {t: counts[t] for t in per_step} == dict.fromkeys(per_step, summary["steps"])
    assert summary["recorder_lost_messages"] == {}
    assert set(seen) >= {"ft_simulator", "ft_controller", "ft_supervisor", "ft_planner", "ft_recorder", "runner"}
    for name, socks in seen.items():
        assert socks, f"{name}: no socket seen"
        outside = sorted({s for s in socks if not (s[1].startswith("127.") or s[1] == "::1")})
        assert not outside, f"{name} binds outside loopback: {outside}"


def _replay_sockets(domain_id: int, log: Path, *flags: str) -> list[tuple[str, str, int]]:
    argv = [sys.executable, "-m", "ft_bringup.cli", *flags, "replay", str(log), "--loop", "--quiet"]
    env = process_tools.graph_env(domain_id)
    env.pop(network.ENV_VAR, None)  # the flag decides
    p = process_tools.start_process("ft_replay", argv, env=env)
    try:
        deadline = time.monotonic() + 30.0
        socks: list[tuple[str, str, int]] = []
        while time.monotonic() < deadline and p.running():
            socks = ip_sockets(p.pid)
            if len(socks) >= 2:
                time.sleep(1.0)
                return exposed(p.pid) if p.running() else []
            time.sleep(0.2)
        raise AssertionError(f"ft replay opened no socket:\n{p.output()}")
    finally:
        process_tools.stop_process(p, timeout_s=5.0)


def test_replay_binds_loopback_only_unless_opened(tmp_path: Path, domain_id: int) -> None:
    from ft_bringup.direct_runner import run_direct
    from ft_scenario.scenario import load_scenario

    run_direct(load_scenario("serial_nominal", ["run.duration_s=0.5"]), tmp_path, None)
    log = tmp_path / "run.mcap"
    assert _replay_sockets(domain_id, log) == []
    assert _replay_sockets(domain_id, log, "--network", "open")  # the flag opens it
