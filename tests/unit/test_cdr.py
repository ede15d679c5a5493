"""The one CDR module (``ft_msgs_py.cdr``): its ``serialize`` is rclpy's bytes cut to the exact length
for every shape of the contract's message types (the cut it skips would change nothing), and its
reading primitives agree with rclpy's encoding."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, Float64MultiArray, MultiArrayDimension, MultiArrayLayout, String
from visualization_msgs.msg import Marker, MarkerArray

from ft_msgs_py import cdr


def _messages() -> list[object]:
    stamp = Time(sec=12, nanosec=345_000_000)
    dims = [MultiArrayDimension(label=label, size=1, stride=1) for label in ("a", "bc", "def", "step=0000000007")]
    marker = Marker(ns="links", id=3, type=Marker.LINE_LIST, points=[Point(x=1.0), Point(y=2.0)],
                    colors=[ColorRGBA(r=1.0, a=1.0)] * 2, text="j2")
    return [
        JointState(),
        JointState(name=["j1", "j2"], position=[0.1, 0.2]),
        JointState(name=["j1"], position=[1.0], velocity=[2.0], effort=[3.0]),
        Float64MultiArray(),
        Float64MultiArray(data=[1.0, -2.5, 1e300]),
        *(Float64MultiArray(data=[4.0] * k) for k in range(4)),
        *(Float64MultiArray(data=[0.5] * len(dims[:k]), layout=MultiArrayLayout(dim=dims[:k])) for k in range(1, 5)),
        PoseStamped(),
        Clock(clock=stamp),
        String(data=""),
        String(data="é event"),
        DiagnosticArray(),
        DiagnosticArray(status=[DiagnosticStatus(name="ft", values=[KeyValue(key="rate", value="999")])]),
        MarkerArray(markers=[Marker(), marker]),
    ]


def _zero_padding(data: bytes, msg: object) -> bytes:
    buf = bytearray(data)
    for start, end in cdr.padding(msg):
        buf[start:end] = bytes(end - start)
    return bytes(buf)


@pytest.mark.parametrize("index", range(len(_messages())))
def test_serialize_is_rclpys_bytes_cut_to_the_exact_length(index: int) -> None:
    msg = _messages()[index]
    full = serialize_message(msg)
    data = cdr.serialize(msg)
    assert len(data) == cdr.exact_length(msg) <= len(full)
    assert _zero_padding(data, msg) == _zero_padding(full[:len(data)], msg)  # rclpy leaves padding uninitialized
    assert deserialize_message(data, type(msg)) == msg


def test_stamp_reads_the_leading_time_in_either_byte_order() -> None:
    data = cdr.serialize(Clock(clock=Time(sec=7, nanosec=5)))
    assert cdr.little_endian(data) and cdr.stamp(data) == (7, 5) and cdr.stamp_ns(data) == 7_000_000_005
    big = b"\x00\x00\x00\x00" + cdr.TIME_BE.pack(-3, 9)
    assert cdr.stamp(big) == (-3, 9)
    with pytest.raises(ValueError, match="too short for a stamp at byte 4"):
        cdr.stamp(data[:10])


def test_reader_walks_a_joint_state_like_rclpy_wrote_it() -> None:
    msg = JointState(name=["shoulder", "e"], position=[1.5, 2.5], velocity=[], effort=[-1.0])
    msg.header.frame_id = "world"
    data = cdr.serialize(msg)
    r = cdr.Reader(data)
    assert np.frombuffer(data, "<i4", 1, r.scalar(4))[0] == 0 and r.scalar(4) == 8
    assert r.string() == "world"
    assert [r.string() for _ in range(r.u32())] == ["shoulder", "e"]
    arrays = [r.f64_values(*r.f64_sequence()) for _ in range(3)]
    assert [a.tolist() for a in arrays] == [[1.5, 2.5], [], [-1.0]]
    assert r.pos == len(data)
    with pytest.raises(ValueError, match="cut short"):
        r.take(1)
    with pytest.raises(ValueError, match="not a little-endian CDR message"):
        cdr.Reader(b"\x00\x00\x00\x00")


def test_align_pad_and_string_follow_the_body() -> None:
    assert [cdr.align(p, 8) for p in (4, 5, 12, 13)] == [4, 12, 12, 20]
    buf = bytearray(cdr.ENCAPSULATION + b"\x01")
    cdr.pad(buf, 4)
    assert bytes(buf) == cdr.ENCAPSULATION + b"\x01\x00\x00\x00"
    text = cdr.ENCAPSULATION + cdr.string("é")
    assert deserialize_message(text, String).data == "é"
