"""The run's MCAP log: which topics it holds and how the direct runner writes a step.

Both runners write the same topics (``ft_msgs_py.topics.TOPICS``) with the same messages (built by
``ft_msgs_py.convert``, serialized by rclpy; the per-step topics through ``ft_msgs_py.wire``, whose
templates rclpy serializes and which the nodes publish too). Log time = publish time = sim time of the step the
message was sent in (the graph's recorder logs by ``/clock``, as rosbag2 does with use_sim_time); the
planner's desired state for step k+1 is sent during step k. The filled scenario travels in the bag's
metadata (custom data ``scenario_yaml``), so that a log alone is enough to rebuild its report.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ft_bringup.bag import BagWriter, TopicSpec, serialize
from ft_bringup.bag.fast_mcap import LOG_TIME_OFFSET, MESSAGE_HEAD, PUBLISH_TIME_OFFSET, message_head
from ft_bringup.bag.qos_yaml import qos_from_rclpy
from ft_msgs_py import convert, foreign
from ft_msgs_py import topics as T
from ft_msgs_py.layouts import DesiredState, SupervisorOutput
from ft_msgs_py.samples import FaultTruth, JointSample
from ft_msgs_py.wire import WireEncoder

SCENARIO_KEY = "scenario_yaml"


def topic_specs() -> list[TopicSpec]:
    """Every topic of the graph, with its offered QoS."""
    return [TopicSpec(t.name, t.type_name, qos_from_rclpy(t.qos)) for t in T.TOPICS]


def scenario_metadata(scenario: Mapping[str, Any]) -> dict[str, str]:
    from ft_scenario.scenario import _plain  # noqa: PLC0415

    return {SCENARIO_KEY: yaml.safe_dump(_plain(scenario), sort_keys=False)}


def open_run_log(path: str | Path, scenario: Mapping[str, Any]) -> BagWriter:
    """A BagWriter on ``path`` with every topic registered and the scenario in the metadata."""
    return BagWriter(path, topic_specs(), metadata_extra=scenario_metadata(scenario))


#: The per-step topics in the order a step writes them.
STEP_TOPICS = (T.CLOCK, T.JOINT_STATES, T.FAULT_TRUTH, T.EE_POSE, T.COMMANDS, T.SUPERVISOR_MODE, T.DESIRED_STATE)
#: Every this many steps (and at the first) a step goes message by message through ``WireEncoder``
#: with every message compared with rclpy's serialization; the other steps go as one ``StepBlock``.
CHECK_EVERY_STEPS = 500


class StepBlock:
    """The seven per-step messages of one step as one run of MCAP Message records, filled in place.

    Built from the run's ``WireEncoder`` templates (serialized by rclpy) and the log's channel ids:
    a record head (opcode, length, channel, sequence 0, log and publish time) and the CDR template of
    each topic in ``STEP_TOPICS`` order, with the offset of every slot in the whole block. ``fill``
    copies the block, writes the step time into every record head and the values into the slots: the
    same records ``BagWriter.write`` makes of ``WireEncoder``'s bytes (``test_fast_log_paths``)."""

    def __init__(self, wire: WireEncoder, writer: BagWriter) -> None:
        parts: list[bytes] = []
        self.records: list[tuple[int, int]] = []
        times: list[int] = []
        slots: list[tuple[int, str, int]] = []
        pos = 0
        for topic in STEP_TOPICS:
            fixed = wire.serializer(topic)
            if fixed is None:
                raise ValueError(f"StepBlock: no template for {topic} yet (write one step through the wire first)")
            channel = writer.channel_id(topic)
            parts += [message_head(channel, fixed.size, 0, 0),
                      fixed.template]
            self.records.append((channel, pos))
            times += [pos + LOG_TIME_OFFSET, pos + PUBLISH_TIME_OFFSET]
            body = pos + MESSAGE_HEAD.size
            slots += [(body + slot.offset, slot.kind, slot.count) for slot in fixed.slots]
            if topic == T.COMMANDS:  # the step in the layout's label (ft_msgs_py.foreign)
                self._step_at = body + foreign.STEP_OFFSET
            pos = body + fixed.size
        self.template = b"".join(parts)
        self._times = tuple(times)
        self._slots = tuple(slots)

    def fill(self, t_ns: int, values: Sequence[Any], step: int = 0) -> bytearray:
        """The block of ``step`` at ``t_ns`` [ns] with ``values`` (one per slot, in topic then slot order)."""
        if len(values) != len(self._slots):
            raise ValueError(f"StepBlock.fill: expected {len(self._slots)} values, got {len(values)}")
        buf = bytearray(self.template)
        buf[self._step_at:self._step_at + foreign.STEP_DIGITS] = b"%010d" % step
        for offset in self._times:
            _U64.pack_into(buf, offset, t_ns)
        for (offset, kind, count), value in zip(self._slots, values, strict=True):
            if kind == "float64[]":
                arr = np.asarray(value, dtype="<f8")
                if arr.shape != (count,):
                    raise ValueError(f"StepBlock.fill: expected {count} values, got shape {arr.shape}")
                buf[offset:offset + 8 * count] = arr.tobytes()
            else:
                _SCALAR[kind].pack_into(buf, offset, value)
        return buf


_U64 = struct.Struct("<Q")
_SCALAR = {"int32": struct.Struct("<i"), "uint32": struct.Struct("<I"), "float64": struct.Struct("<d")}


class StepWriter:
    """Writes one lockstep step of the direct runner into the log, message by message as the graph
    would publish them (the per-step topics as ``ft_msgs_py.wire`` encodes them for the nodes; events
    and diagnostics serialized by rclpy).

    The first step and every ``CHECK_EVERY_STEPS``-th go through ``WireEncoder`` message by message,
    each compared with rclpy's serialization; the others as one ``StepBlock`` (the same bytes, a
    quarter of the time)."""

    def __init__(self, writer: BagWriter, joint_names: list[str], dt_s: float) -> None:
        self.writer = writer
        self.joint_names = joint_names
        self.dt_s = dt_s
        self.dt_ns = int(round(dt_s * 1e9))
        self.wire = WireEncoder(joint_names, dt_s)
        self.block: StepBlock | None = None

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
        if self.block is not None and sample.step % CHECK_EVERY_STEPS:
            sec, nsec = divmod(t_ns, 1_000_000_000)
            block = self.block
            values = (sec, nsec, sec, nsec, sample.position, sample.velocity, sample.effort,
                      convert.truth_data(truth), sec, nsec, *convert.ee_pose_values(ee_pose), command,
                      mode.to_array(), desired_next.to_array())
            self.writer.write_records(block.fill(t_ns, values, sample.step), t_ns, block.records)
        else:
            wire, write = self.wire, self.writer.write
            wire.check_next()
            write(T.CLOCK, wire.clock(t_ns), t_ns, t_ns)
            write(T.JOINT_STATES, wire.joint_states(sample), t_ns, t_ns)
            write(T.FAULT_TRUTH, wire.fault_truth(truth), t_ns, t_ns)
            write(T.EE_POSE, wire.ee_pose(ee_pose, t_ns), t_ns, t_ns)
            write(T.COMMANDS, wire.command(command, sample.step), t_ns, t_ns)
            write(T.SUPERVISOR_MODE, wire.mode(mode), t_ns, t_ns)
            write(T.DESIRED_STATE, wire.desired(desired_next), t_ns, t_ns)
            if self.block is None:
                self.block = StepBlock(wire, self.writer)
        for event in events:
            self._w(T.EVENTS, convert.event_msg(event), t_ns)
        if diagnostics is not None:
            self._w(T.DIAGNOSTICS, diagnostics, t_ns)

    def write_markers(self, step: int, data: bytes) -> None:
        """The arm's MarkerArray of ``step`` (CDR bytes, ``ft_sim.arm_view.step_markers``)."""
        t_ns = step * self.dt_ns
        self.writer.write(T.ARM_MARKERS, data, t_ns, t_ns)

    def write_residuals(self, row: np.ndarray) -> None:
        """``/ft/residuals`` of the step in ``row[0]`` (``ft_msgs_py.residuals``), as the supervisor
        node publishes it."""
        from ft_msgs_py.residuals import residual_msg  # noqa: PLC0415

        self._w(T.RESIDUALS, residual_msg(row), int(row[0]) * self.dt_ns)

    def write_event(self, event: dict[str, Any]) -> None:
        """One /ft/events message at the event's step."""
        t_ns = int(event["step"]) * self.dt_ns
        self._w(T.EVENTS, convert.event_msg(event), t_ns)

    def write_initial_desired(self, desired0: DesiredState) -> None:
        """The planner's desired state of step 0 (sent before step 0, logged at t = 0)."""
        self.writer.write(T.DESIRED_STATE, self.wire.desired(desired0), 0, 0)
