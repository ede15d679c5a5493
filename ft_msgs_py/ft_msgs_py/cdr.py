"""CDR (XCDR1, plain CDR) of ROS 2 messages: the one module of its primitives.

A serialized message is a 4-byte encapsulation header (``00 01 00 00``: little endian) and the body;
alignment is relative to the body (``align``). Here:

- writing: ``pad``, ``string``; ``serialize`` (rclpy's serialization cut to the exact length; the
  only function here that imports rclpy);
- reading: ``Reader`` (a cursor over one message: integers, strings, double sequences, with their
  offsets), ``stamp`` / ``stamp_ns`` (a ``builtin_interfaces/Time``, by default the leading one);
- sizes: ``exact_length``, ``padding``.

Exact length. ``rclpy.serialization.serialize_message`` returns a buffer as long as Fast-CDR's
*estimate*, which for some types (e.g. ``sensor_msgs/msg/JointState`` with empty double sequences)
exceeds the real encoding by a few uninitialized bytes. Messages taken from the wire (what rosbag2
records) have the exact length, and strict readers (``rosbags``) reject the longer buffers.
``exact_length`` walks the message (not the bytes) and returns the real length including the 4-byte
encapsulation header.
"""

from __future__ import annotations

import importlib
import struct
from collections.abc import Callable
from typing import Any

import numpy as np
from rosidl_parser import definition as d

#: Encapsulation header of little-endian plain CDR (what rclpy writes on this machine).
ENCAPSULATION = b"\x00\x01\x00\x00"
#: Bytes before the body (the encapsulation header).
HEADER = 4
U32 = struct.Struct("<I")
#: ``builtin_interfaces/Time`` (sec int32, nanosec uint32), little and big endian.
TIME = struct.Struct("<iI")
TIME_BE = struct.Struct(">iI")
_PAD = tuple(bytes(n) for n in range(8))


def align(pos: int, n: int) -> int:
    """Offset ``pos`` of a whole buffer rounded up to a multiple of ``n`` bytes of the body."""
    return HEADER + ((pos - HEADER + n - 1) // n) * n


def pad(buf: bytearray, n: int) -> None:
    """Append the zero bytes that align the end of ``buf`` (a whole buffer, header included) to ``n``."""
    buf += _PAD[-(len(buf) - HEADER) % n]


def string(text: str) -> bytes:
    """A CDR string from a 4-aligned offset: length (with the NUL), UTF-8 bytes, NUL."""
    data = text.encode("utf-8")
    return U32.pack(len(data) + 1) + data + b"\x00"


def little_endian(cdr: bytes) -> bool:
    """Whether ``cdr`` (a whole buffer) has a little-endian encapsulation header."""
    return len(cdr) >= HEADER and cdr[0] == 0 and cdr[1] == 1


def stamp(cdr: bytes, at: int = HEADER) -> tuple[int, int]:
    """(sec, nanosec) of the ``builtin_interfaces/Time`` at byte ``at`` of a whole buffer, in the byte
    order of its header (default: the Time a message starts with, ``rosgraph_msgs/Clock`` or a
    ``std_msgs/Header`` first). ValueError if too short."""
    if len(cdr) < at + 8:
        raise ValueError(f"CDR message of {len(cdr)} bytes: too short for a stamp at byte {at}")
    return (TIME if cdr[1] & 1 else TIME_BE).unpack_from(cdr, at)


def stamp_ns(cdr: bytes, at: int = HEADER) -> int:
    """``stamp`` in nanoseconds."""
    sec, nanosec = stamp(cdr, at)
    return sec * 1_000_000_000 + nanosec


class Reader:
    """A cursor over one little-endian CDR message (``pos``: offset in the whole buffer). Every read
    aligns first; ``ValueError`` past the end or on another encapsulation."""

    def __init__(self, data: bytes) -> None:
        if not little_endian(data):
            raise ValueError("not a little-endian CDR message")
        self.data = data
        self.pos = HEADER

    def align(self, n: int) -> None:
        self.pos = align(self.pos, n)

    def take(self, n: int) -> int:
        """Skip ``n`` bytes; returns where they start."""
        at = self.pos
        self.pos += n
        if self.pos > len(self.data):
            raise ValueError(f"message of {len(self.data)} bytes cut short at byte {at}")
        return at

    def u32(self) -> int:
        self.align(4)
        return U32.unpack_from(self.data, self.take(4))[0]

    def scalar(self, size: int) -> int:
        """Offset of a primitive of ``size`` bytes (aligned to its size)."""
        self.align(size)
        return self.take(size)

    def string(self) -> str:
        n = self.u32()
        at = self.take(n)
        return bytes(self.data[at:at + n]).rstrip(b"\0").decode()

    def skip_string(self) -> None:
        self.take(self.u32())

    def f64_sequence(self) -> tuple[int, int]:
        """(offset, count) of a ``float64[]`` sequence's values (after its count)."""
        n = self.u32()
        if n:
            self.align(8)
        return self.take(8 * n), n

    def f64_values(self, at: int, count: int) -> np.ndarray:
        """A copy of ``count`` doubles at offset ``at``."""
        return np.frombuffer(self.data, "<f8", count, at).copy()


_PRIMITIVE_SIZE = {
    'boolean': 1, 'octet': 1, 'char': 1, 'uint8': 1, 'int8': 1,
    'int16': 2, 'uint16': 2, 'int32': 4, 'uint32': 4, 'float': 4,
    'int64': 8, 'uint64': 8, 'double': 8,
}

SizeFn = Callable[[int, Any], int]
_PLANS: dict[type, SizeFn] = {}
#: While ``padding`` walks a message: the alignment gaps met, as (start, end) after the header.
_gaps: list[tuple[int, int]] | None = None


def _align(pos: int, mask: int) -> int:
    """Body offset ``pos`` rounded up to a multiple of ``mask + 1`` (recording the gap while ``padding`` walks)."""
    aligned = (pos + mask) & ~mask
    if _gaps is not None and aligned > pos:
        _gaps.append((pos, aligned))
    return aligned


def _string_size(pos: int, value: str) -> int:
    pos = _align(pos, 3)
    n = len(value) if value.isascii() else len(value.encode('utf-8'))
    return pos + 4 + n + 1


def _element_fn(t: Any) -> tuple[SizeFn, int | None]:
    """Size function of one element, and its fixed (size) if it is a primitive."""
    if isinstance(t, d.BasicType):
        size = _PRIMITIVE_SIZE.get(t.typename)
        if size is None:
            raise ValueError(f'CDR size: unsupported primitive {t.typename!r}')
        mask = size - 1

        def prim(pos: int, _value: Any) -> int:
            return _align(pos, mask) + size

        return prim, size
    if isinstance(t, d.AbstractWString):
        raise ValueError('CDR size: wstring is not supported')
    if isinstance(t, d.AbstractString):
        return _string_size, None
    if isinstance(t, d.NamespacedType):
        module = importlib.import_module('.'.join(t.namespaces))
        cls = getattr(module, t.name)
        return plan(cls), None
    raise ValueError(f'CDR size: unsupported type {t!r}')


def _field_fn(name: str, t: Any) -> SizeFn:
    if isinstance(t, d.AbstractSequence | d.Array):
        elem, prim = _element_fn(t.value_type)
        is_seq = isinstance(t, d.AbstractSequence)
        if prim is not None:
            mask = prim - 1

            def prim_seq(pos: int, msg: Any) -> int:
                n = len(getattr(msg, name))
                if is_seq:
                    pos = _align(pos, 3) + 4
                if n:
                    pos = _align(pos, mask) + prim * n
                return pos

            return prim_seq

        def seq(pos: int, msg: Any) -> int:
            values = getattr(msg, name)
            if is_seq:
                pos = _align(pos, 3) + 4
            for value in values:
                pos = elem(pos, value)
            return pos

        return seq
    elem, _ = _element_fn(t)
    return lambda pos, msg: elem(pos, getattr(msg, name))


def plan(cls: type) -> SizeFn:
    """The size function ``(pos, msg) -> end pos`` of a message class (cached)."""
    fn = _PLANS.get(cls)
    if fn is not None:
        return fn
    names = [s[1:] for s in cls.__slots__ if s != '_check_fields']
    fields = [_field_fn(name, t) for name, t in zip(names, cls.SLOT_TYPES, strict=True)]

    def struct(pos: int, msg: Any) -> int:
        for field in fields:
            pos = field(pos, msg)
        return pos

    _PLANS[cls] = struct
    return struct


def exact_length(msg: Any) -> int:
    """Length in bytes of ``msg`` in CDR including the 4-byte encapsulation header."""
    end = plan(type(msg))(0, msg)
    return 4 + max(end, 1)  # an empty struct is encoded as one byte


def padding(msg: Any) -> list[tuple[int, int]]:
    """The alignment padding of ``msg`` in CDR, as byte ranges [start, end) of the whole buffer
    (encapsulation header included). rclpy leaves these bytes uninitialized. Not thread-safe."""
    global _gaps
    _gaps = []
    try:
        plan(type(msg))(0, msg)
        return [(4 + a, 4 + b) for a, b in _gaps]
    finally:
        _gaps = None


def serialize(msg: Any) -> bytes:
    """``rclpy.serialization.serialize_message`` cut to the exact CDR length (as on the wire).

    rclpy returns Fast-CDR's size estimate, which may carry a few uninitialized trailing bytes: the
    generated size functions add the element alignment in front of every primitive sequence, also
    when it is empty. Messages without an empty primitive sequence are therefore exact and are
    returned as they are (``_has_empty_primitive_sequence``, a cheap walk of only the fields that can
    hold one); the others are cut to ``exact_length``.
    """
    from rclpy.serialization import serialize_message  # noqa: PLC0415 -- the readers and writers need no rclpy

    data = serialize_message(msg)
    if not _has_empty_primitive_sequence(msg):
        return data
    try:
        n = exact_length(msg)
    except ValueError:  # a type the size walker does not know (wstring): keep rclpy's buffer
        return data
    return data[:n] if n < len(data) else data


# Per message class: the fields that are, or may contain, a primitive sequence, as (name, kind) with
# kind 'seq' (primitive sequence), 'msg' (nested message), 'msgs' (sequence/array of messages);
# None for a class with a field type this walk does not know (always cut exactly).
_EmptyPlan = tuple[tuple[str, str, Any], ...] | None
_EMPTY_PLANS: dict[type, _EmptyPlan] = {}


def _empty_plan(cls: type) -> _EmptyPlan:
    if cls in _EMPTY_PLANS:
        return _EMPTY_PLANS[cls]
    _EMPTY_PLANS[cls] = None  # recursion guard (ROS messages cannot nest themselves)
    names = [s[1:] for s in cls.__slots__ if s != '_check_fields']
    plan: list[tuple[str, str, Any]] = []
    for name, t in zip(names, cls.SLOT_TYPES, strict=True):
        is_seq = isinstance(t, d.AbstractSequence)
        value_type = t.value_type if isinstance(t, d.AbstractSequence | d.Array) else t
        if isinstance(value_type, d.BasicType):
            if is_seq:
                plan.append((name, 'seq', None))
        elif isinstance(value_type, d.NamespacedType):
            module = importlib.import_module('.'.join(value_type.namespaces))
            sub_cls = getattr(module, value_type.name)
            sub = _empty_plan(sub_cls)
            if sub is None:
                return None
            if sub:
                plan.append((name, 'msg' if value_type is t else 'msgs', sub))
        elif not isinstance(value_type, d.AbstractString) or isinstance(value_type, d.AbstractWString):
            return None
    _EMPTY_PLANS[cls] = tuple(plan)
    return _EMPTY_PLANS[cls]


def _walk_empty(msg: Any, plan: tuple[tuple[str, str, Any], ...]) -> bool:
    for name, kind, sub in plan:
        value = getattr(msg, name)
        if kind == 'seq':
            if len(value) == 0:
                return True
        elif kind == 'msg':
            if _walk_empty(value, sub):
                return True
        elif any(_walk_empty(item, sub) for item in value):
            return True
    return False


def _has_empty_primitive_sequence(msg: Any) -> bool:
    """Whether ``msg`` holds an empty primitive sequence anywhere (True for unknown field types)."""
    plan = _empty_plan(type(msg))
    return plan is None or _walk_empty(msg, plan)
