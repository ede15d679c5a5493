"""The per-step topics as CDR bytes: what the nodes publish and the direct runner logs, one encoder.

Every per-step message keeps its shape for a whole run (joint names, labelled layouts, frame ids and
sequence lengths are fixed), so ``WireEncoder`` builds the first message of each topic with
``convert`` and serializes it with rclpy as a template (``fixed_shape.FixedShapeSerializer``); later
messages are the template with their numbers written into its slots. Every ``check_every``-th
message of a topic (and the first) is also built and serialized by rclpy, and the two must agree
(RuntimeError otherwise; alignment padding, uninitialized in rclpy's output, is zero here). Nodes
publish the bytes (``Publisher.publish`` takes serialized messages); subscribers see ordinary
messages of the topic's type.

``decode_joint_state`` is the subscribers' side for ``/joint_states``: the sample from the CDR bytes
of any sensor_msgs/JointState (not only this encoder's), without building the message's Python object;
``float64_multiarray_data`` the same for the labelled arrays (their ``data``).
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ft_msgs_py import convert, foreign
from ft_msgs_py import topics as T
from ft_msgs_py.cdr import TIME, Reader
from ft_msgs_py.cdr import align as _align
from ft_msgs_py.fixed_shape import FixedShapeSerializer
from ft_msgs_py.layouts import DesiredState, SupervisorOutput
from ft_msgs_py.samples import FaultTruth, JointSample

#: A message of each topic in this many is also serialized by rclpy and compared.
CHECK_EVERY = 500

_STAMP = (("header.stamp.sec", "int32"), ("header.stamp.nanosec", "uint32"))
_DATA = (("data", "float64[]"),)
SLOTS: dict[str, tuple[tuple[str, str], ...]] = {
    T.CLOCK: (("clock.sec", "int32"), ("clock.nanosec", "uint32")),
    T.JOINT_STATES: (*_STAMP, ("position", "float64[]"), ("velocity", "float64[]"), ("effort", "float64[]")),
    T.FAULT_TRUTH: _DATA,
    T.EE_POSE: (*_STAMP, ("pose.position.x", "float64"), ("pose.position.y", "float64"),
                ("pose.orientation.z", "float64"), ("pose.orientation.w", "float64")),
    T.COMMANDS: _DATA,
    T.SUPERVISOR_MODE: _DATA,
    T.DESIRED_STATE: _DATA,
}


class WireEncoder:
    """CDR bytes of the per-step topics of one run (``joint_names``, period ``dt_s`` [s])."""

    def __init__(self, joint_names: Sequence[str], dt_s: float, check_every: int = CHECK_EVERY) -> None:
        if check_every < 1:
            raise ValueError(f"check_every: must be >= 1, got {check_every!r}")
        self.joint_names = list(joint_names)
        self.dt_s = float(dt_s)
        self.check_every = int(check_every)
        self._fixed: dict[str, FixedShapeSerializer] = {}
        self._count = dict.fromkeys(SLOTS, 0)
        self._force: set[str] = set()
        self.checked = 0  # messages compared with rclpy's bytes so far

    def serializer(self, topic: str) -> FixedShapeSerializer | None:
        """The template of ``topic`` (None before its first message)."""
        return self._fixed.get(topic)

    def check_next(self) -> None:
        """Compare the next message of every topic with rclpy's, whatever ``check_every`` says."""
        self._force = set(SLOTS)

    def _encode(self, topic: str, build: Callable[[], Any], *values: Any,
                post: Callable[[bytes], bytes] | None = None) -> bytes:
        """The template of ``topic`` filled with ``values``; ``post`` edits the bytes (before the check)."""
        count = self._count[topic]
        self._count[topic] = count + 1
        fixed = self._fixed.get(topic)
        if fixed is not None and count % self.check_every and topic not in self._force:
            return fixed.serialize(*values) if post is None else post(fixed.serialize(*values))
        self._force.discard(topic)
        msg = build()
        if fixed is None:
            fixed = self._fixed[topic] = FixedShapeSerializer(msg, SLOTS[topic])
        data = fixed.serialize(*values)
        if post is not None:
            data = post(data)
        fixed.check(msg, data)
        self.checked += 1
        return data

    def clock(self, time_ns: int) -> bytes:
        """/clock at ``time_ns`` [ns sim time]."""
        return self._encode(T.CLOCK, lambda: convert.clock_msg(time_ns), *divmod(int(time_ns), 1_000_000_000))

    def joint_states(self, sample: JointSample) -> bytes:
        """/joint_states of ``sample`` (stamp = step x dt)."""
        t_ns = convert.step_time_ns(sample.step, self.dt_s)
        return self._encode(T.JOINT_STATES, lambda: convert.sample_to_joint_state(sample, self.joint_names, self.dt_s),
                            *divmod(t_ns, 1_000_000_000), sample.position, sample.velocity, sample.effort)

    def fault_truth(self, truth: FaultTruth) -> bytes:
        return self._encode(T.FAULT_TRUTH, lambda: convert.truth_to_msg(truth), convert.truth_data(truth))

    def ee_pose(self, pose: np.ndarray, time_ns: int) -> bytes:
        """/ft/ee_pose of (x, y, phi) [m, m, rad] in the world frame at ``time_ns``."""
        return self._encode(T.EE_POSE, lambda: convert.ee_pose_msg(pose, time_ns),
                            *divmod(int(time_ns), 1_000_000_000), *convert.ee_pose_values(pose))

    def command(self, tau: np.ndarray, step: int) -> bytes:
        """/effort_controller/commands of ``step``: torques [N m] in joint order, the step in the
        layout's label (``ft_msgs_py.foreign``)."""
        return self._encode(T.COMMANDS, lambda: convert.command_to_msg(tau, step), tau,
                            post=lambda data: foreign.patch_command_step(data, step))

    def mode(self, mode: SupervisorOutput) -> bytes:
        return self._encode(T.SUPERVISOR_MODE, lambda: convert.mode_to_msg(mode), mode.to_list())

    def desired(self, desired: DesiredState) -> bytes:
        return self._encode(T.DESIRED_STATE, lambda: convert.desired_to_msg(desired), desired.to_list())


#: JointState layouts already parsed: length -> (bytes from frame_id to the position values, the
#: three (count offset, count bytes, values offset, count) of position, velocity, effort).
_JS_LAYOUTS: dict[int, tuple[bytes, tuple[tuple[int, bytes, int, int], ...]]] = {}
_JS_LAYOUTS_MAX = 64


def decode_joint_state(cdr: bytes, dt_s: float) -> JointSample:
    """The sample of a serialized sensor_msgs/JointState (little-endian CDR): step = stamp / dt
    rounded, time_s = step x dt, position, velocity and effort as float arrays. Raises ValueError on
    bytes that are not one.

    A message of a length already parsed whose bytes after the stamp up to the position values
    (frame_id, names, position count) and whose velocity and effort counts are the same has its values
    at the same offsets (about 2 us instead of 5)."""
    hit = _JS_LAYOUTS.get(len(cdr))
    if hit is not None and cdr.startswith(b"\x00\x01") and cdr.startswith(hit[0], 12):
        arrays = []
        for count_at, count_bytes, values_at, count in hit[1]:
            if cdr[count_at:count_at + 4] != count_bytes:
                break
            arrays.append(np.frombuffer(cdr, "<f8", count, values_at).copy())
        else:
            return _sample(cdr, dt_s, *arrays)
    return _decode_joint_state_parsed(cdr, dt_s)


def _sample(cdr: bytes, dt_s: float, position: np.ndarray, velocity: np.ndarray,
            effort: np.ndarray) -> JointSample:
    sec, nanosec = TIME.unpack_from(cdr, 4)
    dt_ns = int(round(dt_s * 1e9))
    step = int(round((sec * 1_000_000_000 + nanosec) / dt_ns))
    return JointSample(step=step, time_s=step * dt_s, position=position, velocity=velocity, effort=effort)


def _decode_joint_state_parsed(cdr: bytes, dt_s: float) -> JointSample:
    """``decode_joint_state`` by walking the CDR (and remembering the layout)."""
    slots: list[tuple[int, bytes, int, int]] = []
    arrays: list[np.ndarray] = []
    try:
        if len(cdr) < 16:
            raise ValueError(f"{len(cdr)} bytes: too short")
        r = Reader(cdr)
        r.take(8)  # stamp
        r.skip_string()  # frame_id
        for _ in range(r.u32()):  # names
            r.skip_string()
        for _ in range(3):  # position, velocity, effort
            count_at = _align(r.pos, 4)
            at, count = r.f64_sequence()
            slots.append((count_at, bytes(cdr[count_at:count_at + 4]), at, count))
            arrays.append(r.f64_values(at, count))
    except (struct.error, ValueError) as exc:
        raise ValueError(f"not a serialized sensor_msgs/JointState ({exc})") from None
    if len(_JS_LAYOUTS) < _JS_LAYOUTS_MAX:
        _JS_LAYOUTS[len(cdr)] = (bytes(cdr[12:slots[0][0] + 4]), tuple(slots))
    return _sample(cdr, dt_s, *arrays)


#: Layouts already parsed: message length -> (the bytes before ``data``'s values, data offset, count).
_F64_HEADERS: dict[int, tuple[bytes, int, int]] = {}
_F64_HEADERS_MAX = 64


def float64_multiarray_data(cdr: bytes) -> np.ndarray:
    """The ``data`` of a serialized std_msgs/Float64MultiArray (CDR little endian, as rclpy publishes
    it), without building the layout's Python objects. Raises ValueError on anything else.

    A topic's messages share their layout (labels, sizes, count), hence every byte before the values:
    once a message of that length was parsed, a message that starts with the same bytes has its
    values at the same offset (about 1 us instead of 4; ``deserialize_message`` of a labelled layout
    takes 20 to 40 us)."""
    hit = _F64_HEADERS.get(len(cdr))
    if hit is not None and cdr.startswith(hit[0]):
        return np.frombuffer(cdr, "<f8", hit[2], hit[1]).copy()
    try:
        if len(cdr) < 16:
            raise ValueError(f"{len(cdr)} bytes: too short")
        r = Reader(cdr)
        for _ in range(r.u32()):  # layout.dim: label, size, stride
            r.skip_string()
            r.u32()
            r.u32()
        r.u32()  # layout.data_offset
        at, count = r.f64_sequence()
        values = r.f64_values(at, count)
    except (struct.error, ValueError) as exc:
        raise ValueError(f"not a serialized std_msgs/Float64MultiArray ({exc})") from None
    if len(_F64_HEADERS) < _F64_HEADERS_MAX:
        _F64_HEADERS[len(cdr)] = (bytes(cdr[:at]), at, count)
    return values
