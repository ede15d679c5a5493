"""``visualization_msgs/msg/MarkerArray`` written straight to CDR (XCDR1, little endian), no rclpy.

rclpy builds a MarkerArray of seven markers and serializes it in 0.6 to 1.6 ms (measured, Python
message objects per point); this writes the same CDR from numpy arrays in a few tens of microseconds,
so the 1 kHz loop can carry the arm's markers. ``MarkerSpec`` holds the fields a view sets; all the
others are their defaults (no texture, no mesh, no UV coordinates, lifetime 0 = until replaced,
frame_locked false). ``test_arm_markers`` checks the bytes decode with rclpy, rosbags and mcap_ros2 to
the values given, and equal rclpy's serialization of the same message but for the alignment padding
(zero here, uninitialized in rclpy's buffer).
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ft_msgs_py.cdr import ENCAPSULATION, TIME, U32, pad, string

# visualization_msgs/msg/Marker constants
ARROW, CUBE, SPHERE, CYLINDER, LINE_STRIP, LINE_LIST, CUBE_LIST, SPHERE_LIST, POINTS, TEXT_VIEW_FACING = range(10)
ADD, DELETE, DELETEALL = 0, 2, 3


@dataclass(frozen=True)
class MarkerSpec:
    """One Marker: ``points`` (p, 2 or 3) [m] (None: none), ``colors`` (p, 4) RGBA in [0, 1] (None: none),
    ``position`` (x, y, z) of the pose (identity orientation), ``scale`` (x, y, z), ``color`` RGBA."""

    ns: str
    id: int
    type: int
    action: int = ADD
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    points: np.ndarray | None = None
    colors: np.ndarray | None = None
    text: str = ""


_I3 = struct.Struct("<iii")
# pose position xyz, orientation xyzw, scale xyz; color rgba; lifetime sec, nanosec; frame_locked
_BODY = struct.Struct("<10d4fiI?")


_name_string = functools.lru_cache(maxsize=256)(string)  # frame ids and namespaces repeat


def _empty_tail(text_first: bool) -> bytes:
    """The constant bytes of the empty fields, from a 4-aligned offset: texture_resource, texture
    (sensor_msgs/CompressedImage: header stamp and frame_id, format, data) and uv_coordinates; or
    mesh_resource, mesh_file (filename, data) and mesh_use_embedded_materials."""
    buf = bytearray(ENCAPSULATION)
    empty = string("")
    parts = ([empty, TIME.pack(0, 0), empty, empty, U32.pack(0), U32.pack(0)] if text_first
             else [empty, empty, U32.pack(0), b"\x00"])
    for part in parts:
        if part != b"\x00":
            pad(buf, 4)
        buf += part
    return bytes(buf[4:])


_TEXTURE_TO_UV = _empty_tail(True)
_MESH_TAIL = _empty_tail(False)


def _points_bytes(points: np.ndarray) -> bytes:
    pts = np.asarray(points, dtype="<f8")
    if pts.ndim == 2 and pts.shape[1] == 2:
        out = np.zeros((len(pts), 3))
        out[:, :2] = pts
        return out.tobytes()
    return np.ascontiguousarray(pts.reshape(-1, 3)).tobytes()


def encode_marker_array(markers: Sequence[MarkerSpec], stamp_ns: int, frame_id: str) -> bytes:
    """The CDR bytes of a MarkerArray of ``markers``, every header stamped ``stamp_ns`` [ns] in ``frame_id``."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    buf = bytearray(ENCAPSULATION)
    buf += U32.pack(len(markers))
    head = TIME.pack(sec, nsec) + _name_string(frame_id)
    for m in markers:
        pad(buf, 4)
        buf += head
        pad(buf, 4)
        buf += _name_string(m.ns)
        pad(buf, 4)
        buf += _I3.pack(m.id, m.type, m.action)
        pad(buf, 8)
        buf += _BODY.pack(*m.position, 0.0, 0.0, 0.0, 1.0, *m.scale, *m.color, 0, 0, False)
        points = m.points if m.points is not None and len(m.points) else None
        pad(buf, 4)
        buf += U32.pack(0 if points is None else len(points))
        if points is not None:
            pad(buf, 8)
            buf += _points_bytes(points)
        colors = m.colors if m.colors is not None and len(m.colors) else None
        pad(buf, 4)
        buf += U32.pack(0 if colors is None else len(colors))
        if colors is not None:
            buf += np.asarray(colors, dtype="<f4").reshape(-1, 4).tobytes()
        buf += _TEXTURE_TO_UV  # 4-aligned after the colours' count and float32 values
        buf += string(m.text)
        pad(buf, 4)
        buf += _MESH_TAIL
    return bytes(buf)
