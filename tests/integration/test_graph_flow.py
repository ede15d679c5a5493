"""Active and post-shutdown tests of one graph run (separate processes) of the paper's serial failure
(cut just after the recovery), watched by the test's own observer node from outside the graph."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ft_bringup import graph_runner
from ft_bringup.bag import decode, read_messages
from ft_msgs_py import topics as T
from ft_msgs_py.convert import stamp_ns, step_time_ns
from ft_scenario.model import Scenario

pytestmark = pytest.mark.graph


@dataclass
class Run:
    scenario: Scenario
    num_steps: int
    dt_ns: int
    sim_rc: int | None
    codes: dict[str, int]
    observed: dict[str, list[bytes]]
    mcap_path: Path
    logs: str

    def decoded(self, topic: str) -> list[Any]:
        return [decode(T.TOPIC_BY_NAME[topic].type_name, b) for b in self.observed[topic]]

    def recorded(self, topic: str) -> list[bytes]:
        return [m.data for m in read_messages(self.mcap_path, [topic])]


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory, graph_api: Any) -> Run:
    scenario = graph_api.load(graph_api.PAPER_TIMELINE_SCENARIO, graph_api.PAPER_UNTIL_DEGRADED)
    dt = scenario.run.dt_s
    n_steps = int(round(scenario.run.duration_s / dt))
    with graph_runner.graph_domain(None) as dom:
        g = graph_api.LaunchedGraph(tmp_path_factory.mktemp("flow"), dom, scenario).start()
        try:
            assert g.wait_for_ready(), f"graph never ready:\n{g.logs()}"
            sim_rc = g.wait_for_exit(T.SIMULATOR_NODE, timeout_s=60.0 + n_steps * 0.02)
            obs = g.observer
            assert obs is not None
            # every lockstep topic complete (each has its own publisher: they arrive in no fixed order)
            expected = {T.JOINT_STATES: n_steps + 1, T.FAULT_TRUTH: n_steps + 1, T.EE_POSE: n_steps + 1,
                        T.COMMANDS: n_steps + 1, T.SUPERVISOR_MODE: n_steps + 1, T.DESIRED_STATE: n_steps + 2}
            obs.spin_until(lambda: all(len(obs.messages[t]) >= c for t, c in expected.items()), 30.0)
            observed = {t: list(v) for t, v in obs.messages.items()}
        finally:
            codes = g.shutdown()
        return Run(scenario, n_steps, step_time_ns(1, dt), sim_rc, codes, observed, g.mcap_path, g.logs())


def test_every_node_exits_zero(run: Run) -> None:
    assert run.sim_rc == 0, run.logs
    assert run.codes == {name: 0 for name in run.codes}, run.logs
    assert set(run.codes) == {T.SIMULATOR_NODE, T.CONTROLLER_NODE, T.SUPERVISOR_NODE, T.PLANNER_NODE,
                              T.RECORDER_NODE}


def test_joint_states_step_by_the_simulator_period(run: Run) -> None:
    stamps = [stamp_ns(m.header.stamp) for m in run.decoded(T.JOINT_STATES)]
    assert stamps == [k * run.dt_ns for k in range(run.num_steps + 1)]
    names = run.decoded(T.JOINT_STATES)[0].name
    assert list(names) == list(run.scenario.robot.joint_names)


def test_commands_answer_every_state(run: Run) -> None:
    n = len(run.scenario.robot.joint_names)
    commands = run.decoded(T.COMMANDS)
    assert len(commands) == len(run.observed[T.JOINT_STATES]) == run.num_steps + 1
    assert all(len(c.data) == n and np.all(np.isfinite(c.data)) for c in commands)
    modes = [int(m.data[0]) for m in run.decoded(T.SUPERVISOR_MODE)]
    assert modes == list(range(run.num_steps + 1))
    desired = [int(m.data[0]) for m in run.decoded(T.DESIRED_STATE)]
    assert desired == list(range(run.num_steps + 2))  # desired 0 before step 0, then k+1 at step k


def _stage_changes(run: Run) -> list[tuple[int, str]]:
    out: list[tuple[int, str]] = []
    for msg in run.decoded(T.DIAGNOSTICS):
        step = stamp_ns(msg.header.stamp) // run.dt_ns
        for status in msg.status:
            if status.name.endswith("recovery stage"):
                stage = {kv.key: kv.value for kv in status.values}["stage"]
                if not out or out[-1][1] != stage:
                    out.append((step, stage))
    return out


def test_diagnostics_name_the_failed_joint(run: Run) -> None:
    s = run.scenario
    fault = s.faults[0]
    dt = s.run.dt_s
    k_detect = round(fault.time_s / dt) + round(s.detection.latency_s / dt)
    first_bad: dict[str, int] = {}
    for msg in run.decoded(T.DIAGNOSTICS):
        step = stamp_ns(msg.header.stamp) // run.dt_ns
        for status in msg.status:
            if "actuator" in status.name and status.level != status.OK:
                joint = {kv.key: kv.value for kv in status.values}["joint"]
                first_bad.setdefault(joint, step)
    assert first_bad == {fault.joint: k_detect}


def test_stages_follow_the_paper_timeline(run: Run) -> None:
    """NORMAL until detection (stage I, the drift, is only known in hindsight), EMERGENCY (II) for
    emergency_s, RECOVERY (III) for recovery_s, then DEGRADED: the disabled robot on the path."""
    s = run.scenario
    dt = s.run.dt_s
    k_detect = round(s.faults[0].time_s / dt) + round(s.detection.latency_s / dt)
    k_emergency_end = k_detect + round(s.recovery.emergency_s / dt)
    k_recovery_end = k_emergency_end + round(s.recovery.recovery_s / dt)
    assert _stage_changes(run) == [
        (0, "NORMAL"),
        (k_detect, "EMERGENCY"),
        (k_emergency_end, "RECOVERY"),
        (k_recovery_end, "DEGRADED"),
    ]


def test_outside_node_sees_the_recorded_bytes(run: Run) -> None:
    """The observer (own Context, outside the graph) and the recorder got the same serialized data."""
    for topic in (T.JOINT_STATES, T.FAULT_TRUTH, T.EE_POSE, T.COMMANDS, T.SUPERVISOR_MODE, T.DESIRED_STATE):
        assert run.observed[topic] == run.recorded(topic), topic
    for topic in (T.EVENTS, T.DIAGNOSTICS):  # two publishers each: compare as multisets
        assert sorted(run.observed[topic]) == sorted(run.recorded(topic)), topic
    events = [json.loads(decode("std_msgs/msg/String", b).data) for b in run.recorded(T.EVENTS)]
    assert any(e["event"] == "FAILURE_DETECTED" and e["joint"] == run.scenario.faults[0].joint
               for e in events)


def test_recording_is_rosbag2_readable(run: Run) -> None:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([run.mcap_path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        conn = next(c for c in reader.connections if c.topic == T.JOINT_STATES)
        first = next(reader.messages(connections=[conn]))
        msg = reader.deserialize(first[2], conn.msgtype)
    assert counts[T.JOINT_STATES] == run.num_steps + 1
    assert counts[T.COMMANDS] == run.num_steps + 1
    assert list(msg.name) == list(run.scenario.robot.joint_names)
