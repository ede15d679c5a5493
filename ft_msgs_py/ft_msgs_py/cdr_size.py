"""Exact CDR (XCDR1, little endian) size of an rclpy message.

``rclpy.serialization.serialize_message`` returns a buffer as long as Fast-CDR's *estimate*, which for
some types (e.g. ``sensor_msgs/msg/JointState`` with empty double sequences) exceeds the real encoding
by a few uninitialized bytes. Messages taken from the wire (what rosbag2 records) have the exact length,
and strict readers (``rosbags``) reject the longer buffers. ``exact_length`` walks the message (not the
bytes) and returns the real length including the 4-byte encapsulation header.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from rosidl_parser import definition as d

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
    """``pos`` rounded up to a multiple of ``mask + 1`` (recording the gap while ``padding`` walks)."""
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
