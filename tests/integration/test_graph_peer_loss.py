"""A missing peer never hangs the graph: killing the controller mid-run makes the simulator brake every
joint within its peer timeout, say so on /diagnostics and /ft/events, and exit non-zero; the recording
made so far stays readable."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from ft_bringup import graph_runner
from ft_bringup.bag import decode, read_messages
from ft_msgs_py import topics as T
from ft_msgs_py.codes import ActuatorHealth
from ft_node_runtime import node_common

pytestmark = pytest.mark.graph

PEER_TIMEOUT_S = 0.5
LONG_NOMINAL = ["run.duration_s=30.0"]  # far longer than the test: the kill comes first


def _sim_reports(diagnostics: list[Any]) -> list[Any]:
    return [st for msg in diagnostics for st in msg.status if st.name.startswith(f"{T.SIMULATOR_NODE}:")]


def test_killed_controller_triggers_the_safe_brake(graph_api: Any, launch_graph: Any, domain_id: int) -> None:
    scenario = graph_api.load("serial_nominal", LONG_NOMINAL)
    g = launch_graph(scenario, domain_id, peer_timeout_s=PEER_TIMEOUT_S)
    assert g.wait_for_ready(), g.logs()
    obs = g.observer
    assert obs.spin_until(lambda: len(obs.messages[T.JOINT_STATES]) >= 200, 60.0), g.logs()
    g.kill(T.CONTROLLER_NODE, signal.SIGKILL)
    killed_at = time.monotonic()
    sim_rc = g.wait_for_exit(T.SIMULATOR_NODE, timeout_s=20.0)
    assert sim_rc == node_common.EXIT_PEER_TIMEOUT, g.logs()
    assert time.monotonic() - killed_at < 20.0
    obs.spin_until(lambda: _sim_reports(obs.decoded(T.DIAGNOSTICS)), 5.0)

    # /diagnostics: the simulator's ERROR naming the silent controller, every joint braked
    reports = _sim_reports(obs.decoded(T.DIAGNOSTICS))
    stage = [st for st in reports if st.name.endswith("recovery stage")]
    assert stage and stage[0].level == stage[0].ERROR
    assert {kv.key: kv.value for kv in stage[0].values}["stage"] == "SAFE_STOP"
    assert T.CONTROLLER_NODE in stage[0].message and "peer timeout" in stage[0].message
    assert "every joint braked" in stage[0].message
    actuators = [{kv.key: kv.value for kv in st.values} for st in reports if "actuator" in st.name]
    assert [a["joint"] for a in actuators] == list(scenario.robot.joint_names)
    assert all(a["health"] == ActuatorHealth.HEALTHY.name for a in actuators)  # nominal run: no fault
    events = [json.loads(m.data) for m in obs.decoded(T.EVENTS)]
    timeout = [e for e in events if e["event"] == "PEER_TIMEOUT"]
    # The controller is named first. A SIGKILL in the middle of its publish of command k-1 can leave
    # the supervisor without it (a reliable resend dies with the writer): the supervisor then cannot
    # answer step k either, and is named too. The planner never waits for commands.
    assert len(timeout) == 1 and timeout[0]["peers"][0] == T.CONTROLLER_NODE, timeout
    assert set(timeout[0]["peers"]) <= {T.CONTROLLER_NODE, T.SUPERVISOR_NODE}, timeout
    assert any(e["event"] == "SAFE_STOP" for e in events)
    last_step = timeout[0]["step"]

    # post-shutdown: the survivors exit 0 on SIGINT; the controller died by SIGKILL
    codes = g.shutdown()
    assert codes[T.CONTROLLER_NODE] == -signal.SIGKILL
    for name in (T.SUPERVISOR_NODE, T.PLANNER_NODE, T.RECORDER_NODE):
        assert codes[name] == 0, (name, g.logs())

    # the recording up to the abort is complete and readable
    steps = [m for m in read_messages(g.mcap_path, [T.JOINT_STATES])]
    assert len(steps) == last_step + 1
    recorded_diag = [decode(m.type_name, m.data) for m in read_messages(g.mcap_path, [T.DIAGNOSTICS])]
    assert _sim_reports(recorded_diag)


def test_run_graph_reports_a_lost_peer(graph_api: Any, tmp_path: Path, domain_id: int,
                                       capfd: pytest.CaptureFixture[str]) -> None:
    """Through ``ft run --runner graph``'s function: clear error, exit code 3, run.mcap readable."""
    scenario = graph_api.load("serial_nominal", LONG_NOMINAL)
    out = tmp_path / "run"

    def kill_controller_once_running(group: Any) -> None:
        log = out / "graph" / "logs" / f"{T.SIMULATOR_NODE}.log"

        def watch() -> None:
            deadline = time.monotonic() + graph_api.START_TIMEOUT_S
            while time.monotonic() < deadline:
                if log.exists() and "graph ready" in log.read_text():
                    time.sleep(0.3)
                    proc = group.procs[T.CONTROLLER_NODE]
                    if proc.running():
                        os.killpg(proc.pid, signal.SIGKILL)
                    return
                time.sleep(0.05)

        threading.Thread(target=watch, daemon=True).start()

    rc = graph_runner.run_graph(scenario, out, domain_id=domain_id, peer_timeout_s=PEER_TIMEOUT_S,
                                write_outputs=False, on_started=kill_controller_once_running)
    err = capfd.readouterr().err
    assert rc == node_common.EXIT_PEER_TIMEOUT, err
    assert "a peer stopped answering" in err and T.CONTROLLER_NODE in err
    assert sum(1 for _ in read_messages(out / "run.mcap", [T.JOINT_STATES])) > 0


def test_a_node_failing_at_start_ends_the_run_at_once(graph_api: Any, tmp_path: Path, domain_id: int,
                                                      capfd: pytest.CaptureFixture[str]) -> None:
    """No waiting for the start-up timeout: the runner stops the graph when a node dies before step 0."""
    scenario = graph_api.load("serial_nominal", ["run.duration_s=0.2"])
    t0 = time.monotonic()
    rc = graph_runner.run_graph(scenario, tmp_path / "run", domain_id=domain_id, write_outputs=False,
                                node_overrides={T.CONTROLLER_NODE: {"scenario_file": str(tmp_path / "nope.yaml")}})
    err = capfd.readouterr().err
    assert rc != 0
    assert f"{T.CONTROLLER_NODE} exited early with code {node_common.EXIT_ERROR}" in err
    assert "nope.yaml" in err
    assert time.monotonic() - t0 < 45.0  # the simulator's start-up timeout is 60 s
