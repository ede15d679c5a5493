"""The log keeps every message, or says what it lost (issue 14, item 7): a separate graph run logs one
message of every per-step topic per step (``/clock`` included: its writer kept only the last one
before), also with the recorder stopped for 3 s; a killed recorder stops the run."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import pytest

from ft_bringup import graph_runner, process_tools
from ft_bringup.bag import bag_info, read_messages
from ft_bringup.recorder_node import ACCOUNTING_RECORD, ONE_PER_STEP
from ft_bringup.run_pipeline import write_run_outputs
from ft_msgs_py import topics as T

pytestmark = pytest.mark.graph

PER_STEP = (T.CLOCK, T.JOINT_STATES, T.FAULT_TRUTH, T.EE_POSE, T.SUPERVISOR_MODE)


def _after_ready(group: process_tools.ProcessGroup, delay_s: float, action: Any) -> None:
    sim = group.procs[T.SIMULATOR_NODE]

    def run() -> None:
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline and sim.running():
            if any("graph ready" in line for line in list(sim.lines)):
                time.sleep(delay_s)
                action(group.procs[T.RECORDER_NODE])
                return
            time.sleep(0.05)

    threading.Thread(target=run, daemon=True).start()


def test_every_message_is_logged_with_the_recorder_stopped_3s(tmp_path: Path, graph_api: Any,
                                                              domain_id: int) -> None:
    """(A normal run's counts: ``test_loopback_only``.)"""
    stall = True
    # 4,000 steps: the stall (from 1 s after ready until 4 s after) ends with about half the run to go
    scenario = graph_api.load("serial_nominal", ["trajectory.duration_s=4.0"])
    done: list[bool] = []

    def stop_3s(rec: process_tools.ManagedProcess) -> None:
        os.killpg(rec.pid, signal.SIGSTOP)
        time.sleep(3.0)
        os.killpg(rec.pid, signal.SIGCONT)
        done.append(True)

    code = graph_runner.run_graph(scenario, tmp_path, domain_id=domain_id,
                                  on_started=(lambda g: _after_ready(g, 1.0, stop_3s)) if stall else None,
                                  peer_timeout_s=graph_api.RELAXED_PEER_TIMEOUT_S, write_outputs=False)
    assert code == 0
    assert done or not stall
    summary = write_run_outputs(tmp_path, figures=False)  # what ``ft report`` (and run_graph) computes
    steps = summary["steps"]
    counts = Counter(m.topic for m in read_messages(tmp_path / "run.mcap"))
    assert {t: counts[t] for t in PER_STEP} == dict.fromkeys(PER_STEP, steps)
    assert summary["recorder_lost_messages"] == {}
    # the recorder's own accounting in the log's metadata says the same
    accounting = bag_info(tmp_path / "run.mcap")["metadata"][ACCOUNTING_RECORD]
    assert int(accounting["steps"]) == steps
    assert {t: int(accounting[f"received.{t}"]) for t in counts} == dict(counts)
    assert {t: int(accounting[f"lost.{t}"]) for t in ONE_PER_STEP} == dict.fromkeys(ONE_PER_STEP, 0)


def test_a_killed_recorder_stops_the_run(tmp_path: Path, graph_api: Any, domain_id: int) -> None:
    scenario = graph_api.load("serial_nominal", ["trajectory.duration_s=30.0"])  # 30,000 steps: > 30 s
    t0 = time.monotonic()
    code = graph_runner.run_graph(scenario, tmp_path, domain_id=domain_id,
                                  on_started=lambda g: _after_ready(g, 1.0, lambda r: os.killpg(r.pid, signal.SIGKILL)),
                                  peer_timeout_s=graph_api.RELAXED_PEER_TIMEOUT_S)
    assert code == 1
    assert time.monotonic() - t0 < 30.0 + 25.0  # stopped, not run to its end
    timing = json.loads((tmp_path / "graph" / "timing.json").read_text()) if (
        tmp_path / "graph" / "timing.json").exists() else {}
    assert timing.get("status") != "complete"
