"""The recorder's log: its accounting record (``ft_recorder`` in the log's metadata: what it received per
topic and what it lost of the topics that carry one message per step, issue 14 item 7), and the stamps
its sim clock follows (no message is logged before its own stamp)."""

from __future__ import annotations

from rclpy.serialization import serialize_message
from visualization_msgs.msg import Marker, MarkerArray

from ft_bringup.recorder_node import ONE_PER_STEP, recorder_accounting
from ft_msgs_py import topics as T
from ft_msgs_py.cdr import stamp_ns


def test_accounting_counts_the_missing_messages_of_one_per_step_topics() -> None:
    received = dict.fromkeys(ONE_PER_STEP, 1000) | {T.CLOCK: 985, T.EVENTS: 3, T.COMMANDS: 1000}
    record = recorder_accounting(received, 1000)
    assert record["steps"] == "1000"
    assert record[f"lost.{T.CLOCK}"] == "15"
    assert {record[f"lost.{t}"] for t in ONE_PER_STEP if t != T.CLOCK} == {"0"}
    assert record[f"received.{T.EVENTS}"] == "3"
    assert f"lost.{T.EVENTS}" not in record  # events are not one per step
    assert all(isinstance(v, str) for v in record.values())  # MCAP metadata: strings only


def test_a_topic_never_received_is_lost_at_every_step_and_none_is_negative() -> None:
    record = recorder_accounting({T.CLOCK: 12}, 10)
    assert record[f"lost.{T.JOINT_STATES}"] == "10"
    assert record[f"lost.{T.CLOCK}"] == "0"


def test_stamps_are_read_where_each_message_keeps_them() -> None:
    array = MarkerArray(markers=[Marker(ns="a"), Marker(ns="b")])
    array.markers[0].header.stamp.sec, array.markers[0].header.stamp.nanosec = 1, 419_000_000
    array.markers[1].header.stamp.sec = 7  # only the first marker's stamp counts
    data = serialize_message(array)
    assert stamp_ns(data, 8) == 1_419_000_000
    try:
        stamp_ns(data[:12], 8)
    except ValueError as exc:
        assert "too short for a stamp at byte 8" in str(exc)
    else:
        raise AssertionError("a short message must be refused")
