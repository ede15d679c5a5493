"""Diagnostics name the node that stalled, a forced domain in use is refused (issue 14, item 8), and
Ctrl-C of ``ft launch`` exits 130 (item 9)."""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from ft_bringup import cli, exit_codes, graph_runner, process_tools
from ft_bringup.bag import decode, read_messages
from ft_msgs_py import topics as T

pytestmark = pytest.mark.graph



def test_a_stopped_simulator_is_named_not_its_peers(tmp_path: Path, graph_api: Any, domain_id: int) -> None:
    # 3,000 steps: the simulator is stopped 1 s after ready (a few hundred steps in), for 3 s
    scenario = graph_api.load("serial_nominal", ["trajectory.duration_s=3.0"])
    stalled: list[float] = []

    def stall(group: process_tools.ProcessGroup) -> None:
        sim = group.procs[T.SIMULATOR_NODE]

        def run() -> None:
            if sim.wait_for_line("graph ready", 120.0):
                time.sleep(1.0)
                os.killpg(sim.pid, signal.SIGSTOP)
                time.sleep(3.0)
                os.killpg(sim.pid, signal.SIGCONT)
                stalled.append(3.0)

        threading.Thread(target=run, daemon=True).start()

    code = graph_runner.run_graph(scenario, tmp_path, domain_id=domain_id, peer_timeout_s=1.0, on_started=stall,
                                  write_outputs=False)
    assert stalled, "the simulator was never stopped"
    log = (tmp_path / "graph" / "logs" / f"{T.SIMULATOR_NODE}.log").read_text()
    assert code == 0, log
    assert "ft_simulator itself did not run for" in log
    events = [json.loads(decode(m.type_name, m.data).data) for m in read_messages(tmp_path / "run.mcap")
              if m.topic == T.EVENTS]
    assert not [e for e in events if e["event"] == "PEER_TIMEOUT"]


def test_forced_domain_in_use_is_refused_and_launch_ctrl_c_is_130(tmp_path: Path, domain_id: int,
                                                                   capfd: pytest.CaptureFixture[str]) -> None:
    argv = [sys.executable, "-m", "ft_bringup.cli", "launch", "serial_nominal", "--processes", "composed",
            "--rate", "1", "--domain-id", str(domain_id)]
    launch = process_tools.start_process("ft_launch", argv, env=process_tools.graph_env(domain_id))
    try:
        assert launch.wait_for_line("all nodes ready", 120.0), launch.output()
        t0 = time.monotonic()
        code = cli.main(["run", "serial_nominal", "--runner", "graph", "--domain-id", str(domain_id),
                         "--out", str(tmp_path / "second"), "--no-figures", "--quiet"])
        err = capfd.readouterr().err
        assert code == exit_codes.USAGE, err
        assert f"--domain-id {domain_id}: in use by another graph" in err and "ft_simulator" in err
        assert time.monotonic() - t0 < 30.0
        assert launch.running(), launch.output()
        os.killpg(launch.pid, signal.SIGINT)
        launch.popen.wait(timeout=30.0)
        assert launch.returncode == exit_codes.INTERRUPTED, launch.output()
    finally:
        process_tools.stop_process(launch, timeout_s=5.0)
