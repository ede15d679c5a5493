"""The run's MCAP log: which topics it holds and how the direct runner writes a step.

Both runners write the same topics (``ft_msgs_py.topics.TOPICS``) with the same messages (built by
``ft_msgs_py.convert``, serialized by rclpy; the per-step topics through ``ft_msgs_py.wire``, whose
templates rclpy serializes and which the nodes publish too). Log time = publish time = sim time of the step the
message was sent in (the graph's recorder logs by ``/clock``, as rosbag2 does with use_sim_time); the
planner's desired state for step k+1 is sent during step k. The filled scenario travels in the bag's
metadata (custom data ``scenario_yaml``), so that a log alone is enough to rebuild its report.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ft_bringup.bag import BagWriter, TopicSpec
from ft_bringup.bag.fast_mcap import LOG_TIME_OFFSET, MESSAGE_HEAD, PUBLISH_TIME_OFFSET, message_head
from ft_bringup.bag.qos_yaml import qos_from_rclpy
from ft_msgs_py import convert, foreign
from ft_msgs_py import topics as T
from ft_msgs_py.cdr import serialize
from ft_msgs_py.fixed_shape import SCALAR_FORMATS
from ft_msgs_py.layouts import DesiredState, SupervisorOutput
from ft_msgs_py.samples import FaultTruth, JointSample
from ft_msgs_py.wire import WireEncoder
from ft_scenario.model import Scenario

SCENARIO_KEY = "scenario_yaml"


def topic_specs() -> list[TopicSpec]:
    """Every topic of the graph, with its offered QoS."""
    return [TopicSpec(t.name, t.type_name, qos_from_rclpy(t.qos)) for t in T.TOPICS]


def scenario_metadata(scenario: Scenario) -> dict[str, str]:
    from ft_scenario.scenario import to_plain  # noqa: PLC0415

    return {SCENARIO_KEY: yaml.safe_dump(to_plain(scenario), sort_keys=False)}


def open_run_log(path: str | Path, scenario: Scenario) -> BagWriter:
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

    def fill_rows(self, steps: np.ndarray, dt_ns: int, columns: Sequence[np.ndarray]) -> np.ndarray:
        """The blocks of ``steps`` (m ints) as one (m, block size) uint8 array: ``fill`` of each step at
        its time step x ``dt_ns``, with ``columns`` one array per slot whose row i is that slot's value
        at ``steps[i]`` (float64 (m, count) for a sequence, (m,) for a scalar); the same bytes."""
        if len(columns) != len(self._slots):
            raise ValueError(f"StepBlock.fill_rows: expected {len(self._slots)} columns, got {len(columns)}")
        m = steps.shape[0]
        out = np.empty((m, len(self.template)), dtype=np.uint8)
        out[:] = np.frombuffer(self.template, dtype=np.uint8)
        t_ns = (steps.astype(np.int64) * dt_ns).astype("<u8").view(np.uint8).reshape(m, 8)
        for offset in self._times:
            out[:, offset:offset + 8] = t_ns
        digits = steps.astype(np.int64)[:, None] // _POWERS % 10 + ord("0")
        out[:, self._step_at:self._step_at + foreign.STEP_DIGITS] = digits
        for (offset, kind, count), column in zip(self._slots, columns, strict=True):
            if kind == "float64[]":
                values = np.ascontiguousarray(column, dtype="<f8")
                if values.shape != (m, count):
                    raise ValueError(f"StepBlock.fill_rows: expected ({m}, {count}) values, got {values.shape}")
                out[:, offset:offset + 8 * count] = values.view(np.uint8).reshape(m, 8 * count)
            else:
                values = np.ascontiguousarray(column, dtype=_ROW_DTYPE[kind])
                out[:, offset:offset + values.itemsize] = values.view(np.uint8).reshape(m, values.itemsize)
        return out


_U64 = struct.Struct("<Q")
_POWERS = 10 ** np.arange(foreign.STEP_DIGITS - 1, -1, -1, dtype=np.int64)
_ROW_DTYPE = {"int32": "<i4", "uint32": "<u4", "float64": "<f8"}
_SCALAR = {kind: struct.Struct(fmt) for kind, fmt in SCALAR_FORMATS.items()}


@dataclass
class StepRows:
    """The run's per-step arrays, row k = step k (``desired``: row k + 1 is the desired state sent in
    step k): what ``StepWriter`` fills the log's step blocks from when it is given them."""

    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    health: np.ndarray
    ee_pose: np.ndarray
    command: np.ndarray
    mode: np.ndarray
    desired: np.ndarray
    #: called by ``StepWriter.flush`` with the steps (int array) it is about to write, before it reads
    #: their rows: the runner fills what it computes in blocks (the serial arm's true tip poses)
    prepare: Callable[[np.ndarray], None] | None = None


#: With ``StepRows``, the block steps go to the file this many at a time (``StepWriter.flush``).
BATCH_STEPS = 250


class StepWriter:
    """Writes one lockstep step of the direct runner into the log, message by message as the graph
    would publish them (the per-step topics as ``ft_msgs_py.wire`` encodes them for the nodes; events
    and diagnostics serialized by rclpy).

    The first step and every ``CHECK_EVERY_STEPS``-th go through ``WireEncoder`` message by message,
    each compared with rclpy's serialization; the others as one ``StepBlock`` (the same bytes, a
    quarter of the time). Given the run's ``rows`` (filled before each ``write_step``), the block
    steps are not encoded one by one: they wait, with the messages written after them, and go out
    ``BATCH_STEPS`` at a time, filled from the rows by ``StepBlock.fill_rows`` (the same messages in
    the same order; ``flush`` before closing the file)."""

    def __init__(self, writer: BagWriter, joint_names: list[str], dt_s: float, rows: StepRows | None = None) -> None:
        self.writer = writer
        self.joint_names = joint_names
        self.dt_s = dt_s
        self.dt_ns = int(round(dt_s * 1e9))
        self.wire = WireEncoder(joint_names, dt_s)
        self.block: StepBlock | None = None
        self.rows = rows
        self._rows_end = -1 if rows is None else rows.desired.shape[0] - 1  # the rows hold the steps before
        self._pending: list[int] = []  # block steps not yet written, in order
        self._after: dict[int, list[tuple[str, bytes, int]]] = {}  # messages written after a pending step

    def _write(self, topic: str, data: bytes, t_ns: int) -> None:
        if self._pending:
            self._after.setdefault(self._pending[-1], []).append((topic, data, t_ns))
        else:
            self.writer.write(topic, data, t_ns, t_ns)

    def _w(self, topic: str, msg: Any, t_ns: int) -> None:
        self._write(topic, serialize(msg), t_ns)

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
            if self.uses_rows(sample.step):
                self._pending.append(sample.step)
            else:  # no rows, or the last step (whose desired state the rows do not hold)
                self.flush()
                sec, nsec = divmod(t_ns, 1_000_000_000)
                block = self.block
                values = (sec, nsec, sec, nsec, sample.position, sample.velocity, sample.effort,
                          convert.truth_data(truth), sec, nsec, *convert.ee_pose_values(ee_pose), command,
                          mode.to_array(), desired_next.to_array())
                self.writer.write_records(block.fill(t_ns, values, sample.step), t_ns, block.records)
        else:
            self.flush()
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
        self._after_step(t_ns, events, diagnostics)

    def _after_step(self, t_ns: int, events: Iterable[dict[str, Any]], diagnostics: Any) -> None:
        for event in events:
            self._w(T.EVENTS, convert.event_msg(event), t_ns)
        if diagnostics is not None:
            self._w(T.DIAGNOSTICS, diagnostics, t_ns)
        if len(self._pending) >= BATCH_STEPS:
            self.flush()

    def write_step_rows(self, step: int, events: Iterable[dict[str, Any]] = (), diagnostics: Any = None,
                        desired_next: np.ndarray | None = None) -> None:
        """``write_step`` of ``step`` with its values taken from the rows (``rows`` must be given): a
        block step waits for the next ``flush``; the others (the first, every ``CHECK_EVERY_STEPS``-th,
        the last) are encoded from the records of their rows (``step_records``), the same numbers.
        ``desired_next``: the flat desired state sent in the step, needed where the rows end."""
        if self.uses_rows(step):
            self._pending.append(step)
            self._after_step(step * self.dt_ns, events, diagnostics)
            return
        sample, truth, ee_pose, command, mode = self.step_records(step)
        r = self.rows
        n = r.position.shape[1]
        flat = r.desired[step + 1] if desired_next is None else desired_next
        self.write_step(sample, truth, ee_pose, command, mode, DesiredState.from_array(flat, n), events,
                        diagnostics)

    def step_records(self, step: int) -> tuple[JointSample, FaultTruth, np.ndarray, np.ndarray, SupervisorOutput]:
        """The sample, truth, true tip pose, command and mode of ``step`` as records rebuilt from the rows
        (float64 rows: the same numbers the runner had; time = step x dt as the simulator's)."""
        r = self.rows
        if r.prepare is not None:
            r.prepare(np.array([step], dtype=np.int64))
        sample, truth = self.sample_records(step)
        return (sample, truth, r.ee_pose[step].copy(), r.command[step].copy(),
                SupervisorOutput.from_array(r.mode[step], r.position.shape[1]))

    def sample_records(self, step: int) -> tuple[JointSample, FaultTruth]:
        """The sample and the truth of ``step`` rebuilt from the rows (``step_records``)."""
        r = self.rows
        sample = JointSample(step, step * self.dt_s, r.position[step].copy(), r.velocity[step].copy(),
                             r.effort[step].copy())
        return sample, FaultTruth(step, r.health[step].copy())

    def uses_rows(self, step: int) -> bool:
        """Whether ``write_step`` of ``step`` (the next one) takes its per-step values from the rows, to
        be written at the next ``flush``, instead of from its arguments (the first step, every
        ``CHECK_EVERY_STEPS``-th and the last encode their arguments)."""
        return step % CHECK_EVERY_STEPS != 0 and step < self._rows_end and self.block is not None

    def flush(self) -> None:
        """Write the waiting block steps (from the rows) and the messages after each, in order."""
        if not self._pending:
            return
        steps, after = np.array(self._pending, dtype=np.int64), self._after
        self._pending, self._after = [], {}
        r, block = self.rows, self.block
        assert r is not None and block is not None
        if r.prepare is not None:
            r.prepare(steps)
        rows = steps if steps[-1] - steps[0] + 1 != steps.shape[0] else slice(int(steps[0]), int(steps[-1]) + 1)
        t_ns = steps * self.dt_ns
        sec, nsec = t_ns // 1_000_000_000, t_ns % 1_000_000_000
        truth = np.empty((steps.shape[0], r.health.shape[1] + 1))
        truth[:, 0] = steps
        truth[:, 1:] = r.health[rows]
        ee = r.ee_pose[rows]
        half = [phi / 2.0 for phi in ee[:, 2].tolist()]  # as convert.ee_pose_values: math.sin, math.cos
        columns = (sec, nsec, sec, nsec, r.position[rows], r.velocity[rows], r.effort[rows], truth, sec, nsec,
                   ee[:, 0], ee[:, 1], np.array([math.sin(h) for h in half]), np.array([math.cos(h) for h in half]),
                   r.command[rows], r.mode[rows], r.desired[steps + 1])
        data = memoryview(block.fill_rows(steps, self.dt_ns, columns)).cast("B")
        size, times = len(block.template), t_ns.tolist()
        start = 0
        for i, k in enumerate(steps.tolist()):
            later = after.get(k)
            if later is None:
                continue
            self.writer.write_blocks(data[start * size:(i + 1) * size], size, times[start:i + 1], block.records)
            for topic, payload, t in later:
                self.writer.write(topic, payload, t, t)
            start = i + 1
        self.writer.write_blocks(data[start * size:], size, times[start:], block.records)

    def write_markers(self, step: int, data: bytes) -> None:
        """The arm's MarkerArray of ``step`` (CDR bytes, ``ft_sim.arm_view.step_markers``)."""
        self._write(T.ARM_MARKERS, data, step * self.dt_ns)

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
        self._write(T.DESIRED_STATE, self.wire.desired(desired0), 0)
