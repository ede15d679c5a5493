"""The run's MCAP log: which topics it holds and how the direct runner writes a step.

Both runners write the same topics (``ft_msgs_py.topics.TOPICS``) with the same messages (built by
``ft_msgs_py.convert``, serialized by rclpy; the per-step topics through ``ft_msgs_py.wire``, whose
templates rclpy serializes and which the nodes publish too). Log time = publish time = sim time of the step the
message was sent in (the graph's recorder logs by ``/clock``, as rosbag2 does with use_sim_time); the
planner's desired state for step k+1 is sent during step k. The filled scenario travels in the bag's
metadata (custom data ``scenario_yaml``), so that a log alone is enough to rebuild its report.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ft_bringup.bag import BagWriter, TopicSpec, serialize
from ft_bringup.bag.qos_yaml import qos_from_rclpy
from ft_msgs_py import convert
from ft_msgs_py import topics as T
from ft_msgs_py.layouts import DesiredState, SupervisorOutput
from ft_msgs_py.samples import FaultTruth, JointSample
from ft_msgs_py.wire import WireEncoder

SCENARIO_KEY = "scenario_yaml"


def topic_specs() -> list[TopicSpec]:
    """Every topic of the graph, with its offered QoS."""
    return [TopicSpec(t.name, t.type_name, qos_from_rclpy(t.qos)) for t in T.TOPICS]


def scenario_metadata(scenario: Mapping[str, Any]) -> dict[str, str]:
    from ft_msgs_py.scenario import _plain  # noqa: PLC0415

    return {SCENARIO_KEY: yaml.safe_dump(_plain(scenario), sort_keys=False)}


def open_run_log(path: str | Path, scenario: Mapping[str, Any]) -> BagWriter:
    """A BagWriter on ``path`` with every topic registered and the scenario in the metadata."""
    return BagWriter(path, topic_specs(), metadata_extra=scenario_metadata(scenario))


class StepWriter:
    """Writes one lockstep step of the direct runner into the log, message by message as the graph
    would publish them: the per-step topics through ``ft_msgs_py.wire.WireEncoder`` (the bytes the
    nodes publish; compared with rclpy's serialization every ``wire.CHECK_EVERY`` messages), events and
    diagnostics serialized by rclpy."""

    def __init__(self, writer: BagWriter, joint_names: list[str], dt_s: float) -> None:
        self.writer = writer
        self.joint_names = joint_names
        self.dt_s = dt_s
        self.dt_ns = int(round(dt_s * 1e9))
        self.wire = WireEncoder(joint_names, dt_s)

    def _w(self, topic: str, msg: Any, t_ns: int) -> None:
        self.writer.write(topic, serialize(msg), t_ns, t_ns)

    def write_step(
        self,
        sample: JointSample,
        truth: FaultTruth,
        ee_pose: np.ndarray,
        command: np.ndarray,
        mode: SupervisorOutput,
        desired_next: DesiredState,
        events: Iterable[dict[str, Any]] = (),
        diagnostics: Any = None,
    ) -> None:
        t_ns = sample.step * self.dt_ns
        wire, write = self.wire, self.writer.write
        write(T.CLOCK, wire.clock(t_ns), t_ns, t_ns)
        write(T.JOINT_STATES, wire.joint_states(sample), t_ns, t_ns)
        write(T.FAULT_TRUTH, wire.fault_truth(truth), t_ns, t_ns)
        write(T.EE_POSE, wire.ee_pose(ee_pose, t_ns), t_ns, t_ns)
        write(T.COMMANDS, wire.command(command), t_ns, t_ns)
        write(T.SUPERVISOR_MODE, wire.mode(mode), t_ns, t_ns)
        write(T.DESIRED_STATE, wire.desired(desired_next), t_ns, t_ns)
        for event in events:
            self._w(T.EVENTS, convert.event_msg(event), t_ns)
        if diagnostics is not None:
            self._w(T.DIAGNOSTICS, diagnostics, t_ns)

    def write_event(self, event: dict[str, Any]) -> None:
        """One /ft/events message at the event's step."""
        t_ns = int(event["step"]) * self.dt_ns
        self._w(T.EVENTS, convert.event_msg(event), t_ns)

    def write_initial_desired(self, desired0: DesiredState) -> None:
        """The planner's desired state of step 0 (sent before step 0, logged at t = 0)."""
        self.writer.write(T.DESIRED_STATE, self.wire.desired(desired0), 0, 0)
