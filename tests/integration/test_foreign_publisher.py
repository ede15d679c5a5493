"""Only the graph's own nodes drive the plant (issue 14, item 1): an outside participant on the run's
domain publishing commands and a forged mode during a separate graph run changes nothing; every such
message is rejected, named in a FOREIGN_MESSAGE event and counted in the summary."""

from __future__ import annotations

import dataclasses
import json
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ft_bringup import graph_runner, process_tools
from ft_bringup.bag import decode, read_messages
from ft_bringup.run_pipeline import write_run_outputs
from ft_msgs_py import convert
from ft_msgs_py import foreign as foreign_rule
from ft_msgs_py import topics as T
from ft_node_runtime import node_common
from ft_scenario.model import Scenario

pytestmark = pytest.mark.graph

INTRUDER = "ft_intruder"


class Intruder:
    """An outside node (own Context) that publishes a plain [500, ...] command (what ``ros2 topic pub``
    sends) and a mode with a far step every 20 ms until stopped."""

    def __init__(self, domain_id: int, scenario: Scenario) -> None:
        from std_msgs.msg import Float64MultiArray

        self.context = node_common.init_context([], domain_id=domain_id)
        self.node = node_common.GraphNode(INTRUDER, context=self.context)
        qos = T.TOPIC_BY_NAME[T.COMMANDS].qos
        self.pub_cmd = self.node.create_publisher(Float64MultiArray, T.COMMANDS, qos)
        self.pub_mode = self.node.create_publisher(Float64MultiArray, T.SUPERVISOR_MODE, qos)
        n = len(scenario.robot.joint_names)
        self.command = Float64MultiArray(data=[500.0] * n)
        self.mode = convert.mode_to_msg(dataclasses.replace(scenario.initial_mode(), step=10**6))
        self.sent = 0
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.wait(0.02):
            self.pub_cmd.publish(self.command)
            self.pub_mode.publish(self.mode)
            self.sent += 2

    def stop_with(self, group: process_tools.ProcessGroup) -> None:
        """Stop publishing once the simulator has exited: every step of the run had the intruder, and
        the recorder's drain at shutdown (it waits for ``drain_idle_s`` without a message, at most
        ``drain_max_s`` = 30 s) is not held open by it."""
        sim = group.procs[T.SIMULATOR_NODE]

        def watch() -> None:
            while sim.running() and not self._stop.wait(0.05):
                pass
            self._stop.set()

        threading.Thread(target=watch, daemon=True).start()

    def close(self) -> None:
        self._stop.set()
        self.thread.join(timeout=2.0)
        self.node.destroy_node()
        self.context.try_shutdown()


def test_foreign_commands_never_reach_the_plant(tmp_path: Path, graph_api: Any, domain_id: int) -> None:
    import os

    os.environ.update(process_tools.LOCALHOST_DISCOVERY)
    scenario = graph_api.load("serial_nominal", ["trajectory.duration_s=2.0"])
    intruder = Intruder(domain_id, scenario)
    intruder.thread.start()
    try:
        code = graph_runner.run_graph(scenario, tmp_path, domain_id=domain_id, on_started=intruder.stop_with,
                                      peer_timeout_s=graph_api.RELAXED_PEER_TIMEOUT_S, write_outputs=False)
    finally:
        intruder.close()
    assert code == 0
    assert intruder.sent > 50
    # the summary as ``ft report`` computes it from the log (what run_graph writes: test_graph_determinism)
    summary = write_run_outputs(tmp_path, figures=False)
    assert summary["success"] is True
    assert summary["peak_ee_deviation_m"] < 0.01  # the foreign [500, ...] gave 0.140 m before
    assert summary["foreign_messages"] >= 2
    events = [json.loads(decode(m.type_name, m.data).data) for m in read_messages(tmp_path / "run.mcap")
              if m.topic == T.EVENTS]
    foreign = [e for e in events if e["event"] == "FOREIGN_MESSAGE"]
    assert {(e["source"], e["topic"]) for e in foreign} >= {(T.SIMULATOR_NODE, T.COMMANDS),
                                                           (T.SIMULATOR_NODE, T.SUPERVISOR_MODE)}
    assert any(INTRUDER in p for e in foreign for p in e["publishers"])
    # the lockstep did not shift: the log holds the controller's commands of steps 0..N, one each, and
    # (for the record) the intruder's, which carry no step
    cmds = [m for m in read_messages(tmp_path / "run.mcap") if m.topic == T.COMMANDS]
    own = [m for m in cmds if foreign_rule.command_step(m.data) is not None]
    assert [foreign_rule.command_step(m.data) for m in own] == list(range(summary["steps"]))
    assert not np.any(np.abs([decode(m.type_name, m.data).data for m in own]) == 500.0)
    assert len(cmds) > len(own)
