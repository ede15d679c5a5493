"""Serialized messages of a fixed shape: rclpy serializes a template once, each step writes only numbers.

The direct runner logs seven messages a step whose shape never changes within a run (the joint names,
the labelled layouts, the frame ids and every sequence length are fixed). ``FixedShapeSerializer``
takes such a message as a template and the list of its numeric fields (``slots``). It serializes the
template with rclpy (``cdr.serialize``: exact CDR length) with a distinct sentinel value in every slot
and finds each slot's byte offset in rclpy's output, so that offsets, alignment padding and the
encapsulation header all come from rclpy. ``serialize(values)`` then copies the template bytes and
writes the little-endian values into their slots: the same bytes as ``serialize`` of the filled
message (``check`` compares the two; the run log does so on a sample of its messages), except for the
alignment padding, which rclpy leaves uninitialized and which is zero here (``cdr.padding``).

Slot kinds: ``int32`` and ``uint32`` (one integer), ``float64`` (one double), ``float64[]`` (a double
sequence or array whose length is fixed by the template). A path names a field with dots
(``header.stamp.sec``).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ft_msgs_py.cdr import padding, serialize

SCALAR_FORMATS = {"int32": "<i", "uint32": "<I", "float64": "<d"}  # struct format of each scalar slot kind


@dataclass(frozen=True)
class Slot:
    """One numeric field of the template: its dotted path, kind, element count and byte offset."""

    path: str
    kind: str
    count: int
    offset: int


def _get(msg: Any, path: str) -> Any:
    for part in path.split("."):
        msg = getattr(msg, part)
    return msg


def _set(msg: Any, path: str, value: Any) -> None:
    *parents, last = path.split(".")
    for part in parents:
        msg = getattr(msg, part)
    setattr(msg, last, value)


def _sentinel(kind: str, index: int, count: int) -> Any:
    """Values no real message holds, distinct per slot (``index``) and element."""
    if kind == "int32":
        return 0x5A3C0000 + index
    if kind == "uint32":
        return 0x3A5C0000 + index  # below 1e9: also a valid nanosec
    base = float.fromhex(f"0x1.5a3c{index:04x}p+900")
    if kind == "float64":
        return base
    return [base * (1.0 + 2.0 ** -40 * (k + 1)) for k in range(count)]


def _packed(kind: str, value: Any) -> bytes:
    if kind == "float64[]":
        return np.asarray(value, dtype="<f8").tobytes()
    return struct.pack(SCALAR_FORMATS[kind], value)


class FixedShapeSerializer:
    """CDR bytes of one message type with a fixed shape (see the module docstring).

    ``template``: a message with every constant field set (names, layout, frame id) and every
    ``float64[]`` slot already holding its final length; ``slots``: (path, kind) of the fields
    ``serialize`` writes, in the order of its arguments. The template is not kept.
    """

    def __init__(self, template: Any, slots: Sequence[tuple[str, str]]) -> None:
        probe = _clone(template)
        sentinels = []
        for i, (path, kind) in enumerate(slots):
            if kind not in (*SCALAR_FORMATS, "float64[]"):
                raise ValueError(f"slot {path}: unknown kind {kind!r}")
            count = len(_get(template, path)) if kind == "float64[]" else 1
            if kind == "float64[]" and count == 0:
                raise ValueError(f"slot {path}: a float64[] slot needs its length in the template")
            value = _sentinel(kind, i, count)
            _set(probe, path, value)
            sentinels.append((path, kind, count, value))
        data = serialize(probe)
        found = []
        for path, kind, count, value in sentinels:
            pattern = _packed(kind, value)
            offset = data.find(pattern)
            if offset < 0 or data.find(pattern, offset + 1) >= 0:
                raise ValueError(f"slot {path}: its sentinel is not found exactly once in the serialized template")
            found.append(Slot(path, kind, count, offset))
        self.slots = tuple(found)
        self.padding = tuple(padding(probe))
        self.template = _zero_padding(data, self.padding)
        self.size = len(data)
        self._msg_type = type(template)
        self._plan = tuple((s.offset, s.kind == "float64[]", SCALAR_FORMATS.get(s.kind, ""), s.count, s.path)
                           for s in self.slots)
        # serialize joins the template's constant pieces with the slots' bytes, in byte order
        self._order = tuple(sorted(range(len(self.slots)), key=lambda i: self.slots[i].offset))
        pieces, pos = [], 0
        for i in self._order:
            slot = self.slots[i]
            pieces.append(self.template[pos:slot.offset])
            width = 8 * slot.count if slot.kind == "float64[]" else struct.calcsize(SCALAR_FORMATS[slot.kind])
            pos = slot.offset + width
        self._pieces = tuple(pieces)
        self._tail = self.template[pos:]
        self._packers = tuple(None if s.kind == "float64[]" else struct.Struct(SCALAR_FORMATS[s.kind]).pack
                              for s in self.slots)
        # the fast path: the whole message as one struct (constant pieces as byte strings), packed
        # from the values in byte order; anything it refuses goes through the checked path
        fmt = "<"
        for i, piece in zip(self._order, self._pieces, strict=True):
            slot = self.slots[i]
            fmt += f"{len(piece)}s" + (f"{slot.count}d" if slot.kind == "float64[]" else SCALAR_FORMATS[slot.kind][1:])
        self._struct = struct.Struct(fmt + f"{len(self._tail)}s")
        self._fast = tuple((piece, i, self.slots[i].count if self._packers[i] is None else 0)
                           for i, piece in zip(self._order, self._pieces, strict=True))

    def serialize(self, *values: Any) -> bytes:
        """The CDR bytes with ``values`` (one per slot, in order) in their slots.

        A ``float64[]`` value (an array or a sequence of numbers) must have exactly the template's
        length (ValueError naming the slot).
        """
        if len(values) == len(self._plan):
            args: list[Any] = []
            for piece, i, count in self._fast:  # count: of a float64[] slot, 0 for a number
                args.append(piece)
                value = values[i]
                if not count:
                    args.append(value)
                    continue
                if isinstance(value, np.ndarray):
                    value = value.tolist()
                if type(value) not in (list, tuple) or len(value) != count:
                    break
                args += value
            else:
                args.append(self._tail)
                try:
                    return self._struct.pack(*args)
                except (struct.error, TypeError):
                    pass  # the checked path says what is wrong
        return self._serialize_checked(values)

    def _serialize_checked(self, values: Sequence[Any]) -> bytes:
        if len(values) != len(self._plan):
            raise ValueError(f"serialize: expected {len(self._plan)} values, got {len(values)}")
        parts = []
        plan, packers = self._plan, self._packers
        for i, piece in zip(self._order, self._pieces, strict=True):
            parts.append(piece)
            pack = packers[i]
            if pack is None:
                arr = np.asarray(values[i], dtype="<f8")
                if arr.shape != (plan[i][3],):
                    raise ValueError(f"serialize {plan[i][4]}: expected {plan[i][3]} values, got shape {arr.shape}")
                parts.append(arr.tobytes())
            else:
                parts.append(pack(values[i]))
        parts.append(self._tail)
        return b"".join(parts)

    def check(self, msg: Any, data: bytes) -> None:
        """Raise RuntimeError unless ``data`` equals rclpy's serialization of ``msg`` (a filled message)."""
        if type(msg) is not self._msg_type:
            raise TypeError(f"check: expected {self._msg_type.__name__}, got {type(msg).__name__}")
        reference = _zero_padding(serialize(msg), self.padding)
        if reference != data:
            first = next((i for i, (a, b) in enumerate(zip(reference, data, strict=False)) if a != b),
                         min(len(reference), len(data)))
            raise RuntimeError(f"{self._msg_type.__name__}: fixed-shape bytes differ from rclpy's at byte {first} "
                               f"(lengths {len(data)} and {len(reference)})")


def _zero_padding(data: bytes, gaps: Sequence[tuple[int, int]]) -> bytes:
    buf = bytearray(data)
    for start, end in gaps:
        buf[start:end] = bytes(end - start)
    return bytes(buf)


def _clone(msg: Any) -> Any:
    """A deep copy of a message through rclpy (serialize, deserialize)."""
    from rclpy.serialization import deserialize_message

    return deserialize_message(serialize(msg), type(msg))
