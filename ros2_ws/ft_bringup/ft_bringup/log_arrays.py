"""The project's per-step messages decoded into numpy arrays, many messages at a time.

A run's per-step topics keep one shape for the whole run (``ft_msgs_py.fixed_shape``): the same joint
names, frame ids and labels, the same sequence lengths, so the same byte offsets for every number. A
``Walker`` parses one message of a type (little-endian CDR, ``ft_msgs_py.cdr.Reader``) into its
numeric fields' offsets; ``decode`` groups a topic's payloads by length, walks the first of each
group, checks with one numpy comparison that every other byte of the group (names, labels, counts)
equals the walked message's, and reads every field of the group with one strided copy. A message
that differs is walked on its own: one parser, two speeds.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ft_msgs_py.cdr import Reader


@dataclass(frozen=True)
class FieldAt:
    """A numeric field of a walked message: byte offset, element count, numpy dtype."""

    offset: int
    count: int
    dtype: str


class Cdr(Reader):
    """``ft_msgs_py.cdr.Reader`` giving each numeric field as a ``FieldAt``."""

    def scalar_at(self, dtype: str) -> FieldAt:
        return FieldAt(self.scalar(np.dtype(dtype).itemsize), 1, dtype)

    def f64_sequence_at(self) -> FieldAt:
        at, n = self.f64_sequence()
        return FieldAt(at, n, "<f8")


Walker = Callable[[bytes], dict[str, FieldAt]]


def walk_joint_state(data: bytes) -> dict[str, FieldAt]:
    """sensor_msgs/JointState: stamp (sec, nanosec), position, velocity, effort."""
    c = Cdr(data)
    sec, nanosec = c.scalar_at("<i4"), c.scalar_at("<u4")
    c.string()  # frame_id
    for _ in range(c.u32()):
        c.string()
    return {"sec": sec, "nanosec": nanosec, "position": c.f64_sequence_at(), "velocity": c.f64_sequence_at(),
            "effort": c.f64_sequence_at()}


def walk_float64_multiarray(data: bytes) -> dict[str, FieldAt]:
    """std_msgs/Float64MultiArray: its data; and for a command's one dimension labelled with its step
    (``ft_msgs_py.foreign.step_label``) the label's digits as ``step_digits`` (ASCII codes)."""
    from ft_msgs_py.foreign import STEP_DIGITS, STEP_LABEL_PREFIX  # noqa: PLC0415

    c = Cdr(data)
    dims = c.u32()
    out: dict[str, FieldAt] = {}
    for _ in range(dims):  # layout.dim: label, size, stride
        at = c.pos + 4
        label = c.string()
        if dims == 1 and label.startswith(STEP_LABEL_PREFIX) and len(label) == len(STEP_LABEL_PREFIX) + STEP_DIGITS:
            out["step_digits"] = FieldAt(at + len(STEP_LABEL_PREFIX), STEP_DIGITS, "u1")
        c.u32()
        c.u32()
    c.u32()  # layout.data_offset
    out["data"] = c.f64_sequence_at()
    return out


def walk_pose_stamped(data: bytes) -> dict[str, FieldAt]:
    """geometry_msgs/PoseStamped: stamp, position (x, y, z), orientation (x, y, z, w)."""
    c = Cdr(data)
    sec, nanosec = c.scalar_at("<i4"), c.scalar_at("<u4")
    c.string()
    pos = c.scalar_at("<f8")
    c.scalar(8)
    c.scalar(8)
    ori = c.scalar_at("<f8")
    for _ in range(3):
        c.scalar(8)
    return {"sec": sec, "nanosec": nanosec, "position": FieldAt(pos.offset, 3, "<f8"),
            "orientation": FieldAt(ori.offset, 4, "<f8")}


def walk_string(data: bytes) -> str:
    """std_msgs/String: its text."""
    return Cdr(data).string()


@dataclass
class Decoded:
    """Per message (file order): each field's values, NaN-padded to ``width`` where a message has fewer
    (``counts`` holds every message's own element count per field)."""

    values: dict[str, np.ndarray]
    counts: dict[str, np.ndarray]


def _read_group(rows: np.ndarray, fields: dict[str, FieldAt], widths: dict[str, int],
                out: Decoded, index: np.ndarray) -> None:
    for name, f in fields.items():
        if name not in widths:
            continue
        k = min(f.count, widths[name])
        out.counts[name][index] = f.count
        if k:
            block = np.ascontiguousarray(rows[:, f.offset:f.offset + k * np.dtype(f.dtype).itemsize])
            out.values[name][index, :k] = block.view(f.dtype)


def decode(payloads: Sequence[bytes], walker: Walker, widths: dict[str, int]) -> Decoded:
    """Decode every payload with ``walker``'s layout; ``widths``: columns kept per field. A payload the
    walker rejects raises ValueError."""
    m = len(payloads)
    out = Decoded({k: np.full((m, w), np.nan) for k, w in widths.items()},
                  {k: np.zeros(m, dtype=np.int64) for k in widths})
    if m == 0:
        return out
    lengths = np.fromiter((len(p) for p in payloads), dtype=np.int64, count=m)
    for length in np.unique(lengths):
        index = np.flatnonzero(lengths == length)
        first = payloads[index[0]]
        fields = walker(first)
        rows = np.frombuffer(b"".join(payloads[i] for i in index), dtype=np.uint8).reshape(len(index), int(length))
        constant = np.ones(int(length), dtype=bool)
        for f in fields.values():
            constant[f.offset:f.offset + f.count * np.dtype(f.dtype).itemsize] = False
        same = np.all(rows[:, constant] == rows[0, constant], axis=1)
        _read_group(rows[same], fields, widths, out, index[same])
        for i in index[~same]:  # another shape of the same length: walked on its own
            one = np.frombuffer(payloads[i], dtype=np.uint8)[None, :]
            _read_group(one, walker(payloads[i]), widths, out, np.array([i]))
    return out
