"""The run log's two fast paths against the libraries they stand in for: ``FastMessageWriter`` writes
the same file as mcap's Writer, ``FixedShapeSerializer`` the same bytes as rclpy (padding aside)."""

from __future__ import annotations

import io

import numpy as np
import pytest
from mcap.writer import CompressionType, Writer
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from ft_bringup.bag import serialize
from ft_bringup.bag.cdr_size import padding
from ft_bringup.bag.fast_mcap import FastMessageWriter
from ft_bringup.bag.fixed_shape import FixedShapeSerializer
from ft_bringup.run_log import _fixed_serializers
from ft_msgs_py import convert
from ft_msgs_py import topics as T
from ft_msgs_py.codes import Strategy
from ft_msgs_py.layouts import DesiredState, SupervisorOutput, desired_layout
from ft_msgs_py.samples import FaultTruth, JointSample


def _write_file(writer_cls: type, rng: np.random.Generator, chunk_size: int) -> bytes:
    out = io.BytesIO()
    w = writer_cls(out, chunk_size=chunk_size, compression=CompressionType.NONE)
    w.start(profile="ros2", library="test")
    schema = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
    channels = [w.register_channel(f"/t{i}", "cdr", schema, {}) for i in range(3)]
    t = 1_000
    for k in range(3000):
        t += int(rng.integers(-5, 50))  # also out of order, as a recorder may see
        w.add_message(channels[k % 3], max(t, 0), rng.bytes(int(rng.integers(0, 300))), t + 7, sequence=k)
    w.finish()
    return out.getvalue()


@pytest.mark.parametrize("chunk_size", [512, 256 * 1024])
def test_fast_message_writer_writes_the_librarys_bytes(chunk_size: int) -> None:
    ours = _write_file(FastMessageWriter, np.random.default_rng(3), chunk_size)
    theirs = _write_file(Writer, np.random.default_rng(3), chunk_size)
    assert len(ours) > 3000 * 22
    assert ours == theirs


def test_fixed_shape_bytes_equal_rclpys_but_for_the_padding() -> None:
    rng = np.random.default_rng(11)
    names = ["phi1", "phi2", "phi3", "phi4"]
    msg = convert.sample_to_joint_state(JointSample(0, 0.0, np.zeros(4), np.zeros(4), np.zeros(4)), names, 1e-3)
    fixed = FixedShapeSerializer(msg, [("header.stamp.sec", "int32"), ("header.stamp.nanosec", "uint32"),
                                       ("position", "float64[]"), ("velocity", "float64[]"), ("effort", "float64[]")])
    gaps = padding(msg)
    for step in (1, 999, 10_000_001, 2**31 - 1):
        s = JointSample(step, 0.0, rng.normal(size=4) * 1e3, rng.normal(size=4), np.array([np.nan, 0.0, -0.0, 1e300]))
        filled = convert.sample_to_joint_state(s, names, 1e-9)
        sec, nsec = divmod(step, 1_000_000_000)
        ours = fixed.serialize(sec, nsec, s.position, s.velocity, s.effort)
        reference = bytearray(serialize(filled))
        assert len(ours) == len(reference)
        for a, b in gaps:
            assert ours[a:b] == bytes(b - a)  # zero here, uninitialized in rclpy's
            reference[a:b] = bytes(b - a)
        assert ours == bytes(reference)
        fixed.check(filled, ours)
        back = deserialize_message(ours, JointState)
        assert list(back.name) == names and back.header.stamp.sec == sec and back.header.stamp.nanosec == nsec
        np.testing.assert_array_equal(np.asarray(back.position), s.position)


def test_fixed_shape_refuses_a_wrong_length_and_a_wrong_message() -> None:
    msg = convert.command_to_msg(np.zeros(4))
    fixed = FixedShapeSerializer(msg, [("data", "float64[]")])
    with pytest.raises(ValueError, match=r"serialize data: expected 4 values, got shape \(3,\)"):
        fixed.serialize(np.zeros(3))
    with pytest.raises(RuntimeError, match="differ from rclpy's at byte"):
        fixed.check(convert.command_to_msg(np.ones(4)), fixed.serialize(np.zeros(4)))
    with pytest.raises(ValueError, match="needs its length in the template"):
        FixedShapeSerializer(convert.command_to_msg(np.zeros(0)), [("data", "float64[]")])


def test_run_log_serializers_match_rclpy_for_every_per_step_topic() -> None:
    rng = np.random.default_rng(5)
    n = 4
    sample = JointSample(7, 0.007, rng.normal(size=n), rng.normal(size=n), rng.normal(size=n))
    truth = FaultTruth(step=7, health=np.array([0, 0, 2, 0]))
    mode = SupervisorOutput.initial(n, Strategy.FAILURE_POINT)
    mode.weights = rng.uniform(size=n)
    desired = DesiredState.from_array(rng.normal(size=desired_layout(n).size), n)
    ee = rng.normal(size=3)
    cmd = rng.normal(size=n)
    messages = {
        T.CLOCK: convert.clock_msg(7_000_000),
        T.JOINT_STATES: convert.sample_to_joint_state(sample, ["a", "b", "c", "d"], 1e-3),
        T.FAULT_TRUTH: convert.truth_to_msg(truth),
        T.EE_POSE: convert.ee_pose_msg(ee, 7_000_000),
        T.COMMANDS: convert.command_to_msg(cmd),
        T.SUPERVISOR_MODE: convert.mode_to_msg(mode),
        T.DESIRED_STATE: convert.desired_to_msg(desired),
    }
    fixed = _fixed_serializers(messages)
    values = {
        T.CLOCK: (0, 7_000_000),
        T.JOINT_STATES: (0, 7_000_000, sample.position, sample.velocity, sample.effort),
        T.FAULT_TRUTH: (convert.truth_data(truth),),
        T.EE_POSE: (0, 7_000_000, *convert.ee_pose_values(ee)),
        T.COMMANDS: (cmd,),
        T.SUPERVISOR_MODE: (mode.to_array(),),
        T.DESIRED_STATE: (desired.to_array(),),
    }
    assert set(fixed) == set(messages)
    for topic, msg in messages.items():
        fixed[topic].check(msg, fixed[topic].serialize(*values[topic]))
