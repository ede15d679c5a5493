"""The run's MCAP log: which topics it holds and how the direct runner writes a step.

Both runners write the same topics (``ft_msgs_py.topics.TOPICS``) with the same messages (built by
``ft_msgs_py.convert``, serialized by rclpy; the direct runner's per-step messages through
``bag.fixed_shape``, byte-identical and checked, see ``StepWriter``). Log time = publish time = sim time of the step the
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
from ft_bringup.bag.fixed_shape import FixedShapeSerializer
from ft_bringup.bag.qos_yaml import qos_from_rclpy
from ft_msgs_py import convert
from ft_msgs_py import topics as T
from ft_msgs_py.layouts import DesiredState, SupervisorOutput
from ft_msgs_py.samples import FaultTruth, JointSample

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


#: Every this many steps (and at the first) the fixed-shape bytes of a step are compared with rclpy's.
CHECK_EVERY_STEPS = 500

_Fixed = dict[str, FixedShapeSerializer]


def _fixed_serializers(messages: Mapping[str, Any]) -> _Fixed:
    """One FixedShapeSerializer per per-step topic, from that topic's first (filled) message."""
    stamp = [("header.stamp.sec", "int32"), ("header.stamp.nanosec", "uint32")]
    data = [("data", "float64[]")]
    slots = {
        T.CLOCK: [("clock.sec", "int32"), ("clock.nanosec", "uint32")],
        T.JOINT_STATES: [*stamp, ("position", "float64[]"), ("velocity", "float64[]"), ("effort", "float64[]")],
        T.FAULT_TRUTH: data,
        T.EE_POSE: [*stamp, ("pose.position.x", "float64"), ("pose.position.y", "float64"),
                    ("pose.orientation.z", "float64"), ("pose.orientation.w", "float64")],
        T.COMMANDS: data,
        T.SUPERVISOR_MODE: data,
        T.DESIRED_STATE: data,
    }
    return {topic: FixedShapeSerializer(messages[topic], slots[topic]) for topic in slots}


class StepWriter:
    """Writes one lockstep step of the direct runner into the log, message by message as the graph
    would publish them.

    The seven per-step topics keep their shape for the whole run, so their bytes come from
    ``FixedShapeSerializer`` (templates serialized by rclpy, numbers written into their slots); at the
    first step and every ``CHECK_EVERY_STEPS`` the step's messages are also built and serialized by
    rclpy and must give the same bytes (RuntimeError otherwise). Events and diagnostics are
    serialized by rclpy each time.
    """

    def __init__(self, writer: BagWriter, joint_names: list[str], dt_s: float) -> None:
        self.writer = writer
        self.joint_names = joint_names
        self.dt_s = dt_s
        self.dt_ns = int(round(dt_s * 1e9))
        self._fixed: _Fixed | None = None
        self.checked_steps = 0

    def _w(self, topic: str, msg: Any, t_ns: int) -> None:
        self.writer.write(topic, serialize(msg), t_ns, t_ns)

    def _messages(self, sample: JointSample, truth: FaultTruth, ee_pose: np.ndarray, command: np.ndarray,
                  mode: SupervisorOutput, desired_next: DesiredState, t_ns: int) -> dict[str, Any]:
        """The step's messages built by ``convert`` (the graph's nodes publish exactly these)."""
        return {
            T.CLOCK: convert.clock_msg(t_ns),
            T.JOINT_STATES: convert.sample_to_joint_state(sample, self.joint_names, self.dt_s),
            T.FAULT_TRUTH: convert.truth_to_msg(truth),
            T.EE_POSE: convert.ee_pose_msg(ee_pose, t_ns),
            T.COMMANDS: convert.command_to_msg(command),
            T.SUPERVISOR_MODE: convert.mode_to_msg(mode),
            T.DESIRED_STATE: convert.desired_to_msg(desired_next),
        }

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
        reference = None
        if self._fixed is None or sample.step % CHECK_EVERY_STEPS == 0:
            reference = self._messages(sample, truth, ee_pose, command, mode, desired_next, t_ns)
            if self._fixed is None:
                self._fixed = _fixed_serializers(reference)
        f = self._fixed
        sec, nsec = divmod(t_ns, 1_000_000_000)
        data = {
            T.CLOCK: f[T.CLOCK].serialize(sec, nsec),
            T.JOINT_STATES: f[T.JOINT_STATES].serialize(sec, nsec, sample.position, sample.velocity, sample.effort),
            T.FAULT_TRUTH: f[T.FAULT_TRUTH].serialize(convert.truth_data(truth)),
            T.EE_POSE: f[T.EE_POSE].serialize(sec, nsec, *convert.ee_pose_values(ee_pose)),
            T.COMMANDS: f[T.COMMANDS].serialize(command),
            T.SUPERVISOR_MODE: f[T.SUPERVISOR_MODE].serialize(mode.to_array()),
            T.DESIRED_STATE: f[T.DESIRED_STATE].serialize(desired_next.to_array()),
        }
        if reference is not None:
            for topic, msg in reference.items():
                f[topic].check(msg, data[topic])
            self.checked_steps += 1
        write = self.writer.write
        for topic, payload in data.items():
            write(topic, payload, t_ns, t_ns)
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
        self._w(T.DESIRED_STATE, convert.desired_to_msg(desired0), 0)
