"""The run log's and the messages' fast paths against what they stand in for: ``FastMessageWriter``
writes the same file as mcap's Writer, ``FixedShapeSerializer`` the same bytes as rclpy (padding
aside), the cached decoders the same values as a full parse."""

from __future__ import annotations

import io
import struct
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import CompressionType, Writer
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ft_bringup.bag.fast_mcap import FastMessageWriter
from ft_msgs_py import convert, foreign
from ft_msgs_py.cdr import padding, serialize
from ft_msgs_py.codes import Stage, Strategy
from ft_msgs_py.fixed_shape import FixedShapeSerializer
from ft_msgs_py.layouts import DesiredState, SupervisorOutput, desired_layout, supervisor_layout
from ft_msgs_py.samples import FaultTruth, JointSample
from ft_msgs_py.wire import WireEncoder, decode_joint_state


def _write_file(writer_cls: type, rng: np.random.Generator, chunk_size: int,
                compression: CompressionType = CompressionType.NONE) -> bytes:
    out = io.BytesIO()
    w = writer_cls(out, chunk_size=chunk_size, compression=compression)
    w.start(profile="ros2", library="test")
    schema = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
    channels = [w.register_channel(f"/t{i}", "cdr", schema, {}) for i in range(3)]
    t = 1_000
    for k in range(3000):
        t += int(rng.integers(-5, 50))  # also out of order, as a recorder may see
        # half random bytes, half repetitive (something for the compressors to shrink)
        data = rng.bytes(int(rng.integers(0, 150))) + bytes(int(rng.integers(0, 150)))
        w.add_message(channels[k % 3], max(t, 0), data, t + 7, sequence=k)
    w.finish()
    return out.getvalue()


@pytest.mark.parametrize("compression", [CompressionType.NONE, CompressionType.ZSTD, CompressionType.LZ4])
@pytest.mark.parametrize("chunk_size", [512, 256 * 1024])
def test_fast_message_writer_writes_the_librarys_bytes(chunk_size: int, compression: CompressionType) -> None:
    ours = _write_file(FastMessageWriter, np.random.default_rng(3), chunk_size, compression)
    theirs = _write_file(Writer, np.random.default_rng(3), chunk_size, compression)
    if compression == CompressionType.NONE:
        assert len(ours) > 3000 * 22
    else:  # the chunks really are compressed (smaller than the same file without compression)
        assert len(ours) < 0.8 * len(_write_file(Writer, np.random.default_rng(3), chunk_size))
    assert ours == theirs


def _write_blocks(bulk: bool, chunk_size: int) -> bytes:
    """Runs of 3-record blocks of one size at rising times, the runs one call each (``bulk``) or
    block by block, with single messages between the runs."""
    from ft_bringup.bag.fast_mcap import message_head

    rng = np.random.default_rng(5)
    out = io.BytesIO()
    w = FastMessageWriter(out, chunk_size=chunk_size, compression=CompressionType.NONE)
    w.start(profile="ros2", library="test")
    schema = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
    channels = [w.register_channel(f"/t{i}", "cdr", schema, {}) for i in range(4)]
    payloads = [bytes(rng.integers(0, 256, size=s, dtype=np.uint8)) for s in (12, 40, 7)]
    records, pos, parts = [], 0, []
    for channel, data in zip(channels, payloads, strict=False):
        records.append((channel, pos))
        parts += [message_head(channel, len(data), 0, 0), data]
        pos += len(parts[-2]) + len(data)
    template = b"".join(parts)
    t = 0
    for run in (1, 7, 300, 2, 1000, 64):
        times = [t + 1000 * i for i in range(run)]
        blocks = bytearray(template * run)
        for i, ti in enumerate(times):  # the log and publish times of every record of block i
            for _, offset in records:
                struct.pack_into("<QQ", blocks, i * len(template) + offset + 15, ti, ti)
        if bulk:
            w.add_message_blocks(memoryview(blocks), len(template), times, records)
        else:
            for i, ti in enumerate(times):
                w.add_message_block(bytes(blocks[i * len(template):(i + 1) * len(template)]), ti, records)
        t = times[-1] + 1000
        w.add_message(channels[3], t, b"between", t)
    w.finish()
    return out.getvalue()


@pytest.mark.parametrize("chunk_size", [100, 4096, 256 * 1024])
def test_message_blocks_in_bulk_write_the_bytes_of_one_block_at_a_time(chunk_size: int) -> None:
    bulk = _write_blocks(True, chunk_size)
    assert bulk == _write_blocks(False, chunk_size)
    assert len(bulk) > 1374 * 3 * 22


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


def test_fixed_shape_takes_sequences_and_checks_each_slots_length() -> None:
    """The one-struct fast path: lists, tuples and arrays of any numeric dtype give the bytes of the
    float64 array; two arrays whose wrong lengths add up to the right total are still refused."""
    names = ["a", "b", "c", "d"]
    msg = convert.sample_to_joint_state(JointSample(0, 0.0, np.zeros(4), np.zeros(4), np.zeros(4)), names, 1e-3)
    fixed = FixedShapeSerializer(msg, [("header.stamp.sec", "int32"), ("header.stamp.nanosec", "uint32"),
                                       ("position", "float64[]"), ("velocity", "float64[]"), ("effort", "float64[]")])
    ref = fixed.serialize(1, 2, np.array([1.0, 2.0, 3.0, 4.0]), np.zeros(4), np.array([0.0, 1.0, 0.0, 1.0]))
    assert fixed.serialize(1, 2, [1, 2, 3, 4], (0.0,) * 4, np.array([False, True, False, True])) == ref
    assert fixed.serialize(1, 2, np.arange(1, 5, dtype=np.int32), np.zeros(4, np.float32), [0, 1.0, 0, True]) == ref
    with pytest.raises(ValueError, match=r"serialize position: expected 4 values, got shape \(3,\)"):
        fixed.serialize(1, 2, np.zeros(3), np.zeros(5), np.zeros(4))
    with pytest.raises(ValueError, match=r"serialize position: expected 4 values, got shape \(4, 1\)"):
        fixed.serialize(1, 2, np.zeros((4, 1)), np.zeros(4), np.zeros(4))
    with pytest.raises(struct.error):
        fixed.serialize(1.5, 2, np.zeros(4), np.zeros(4), np.zeros(4))  # an int32 slot


def test_wire_encoder_checks_every_topic_against_rclpy() -> None:
    """Every per-step topic through WireEncoder with check_every=1: each message is compared with
    rclpy's serialization (RuntimeError on a difference) and decodes to the values put in."""
    rng = np.random.default_rng(5)
    n, dt = 4, 1e-3
    wire = WireEncoder(["a", "b", "c", "d"], dt, check_every=1)
    for step in (0, 1, 7, 4700):
        sample = JointSample(step, step * dt, rng.normal(size=n), rng.normal(size=n), rng.normal(size=n))
        truth = FaultTruth(step=step, health=rng.integers(0, 3, size=n))
        mode = SupervisorOutput.initial(n, Strategy.FAILURE_POINT)
        mode.weights = rng.uniform(size=n)
        desired = DesiredState.from_array(rng.normal(size=desired_layout(n).size), n)
        t_ns = step * 1_000_000
        js = wire.joint_states(sample)
        for data in (wire.clock(t_ns), js, wire.fault_truth(truth), wire.ee_pose(rng.normal(size=3), t_ns),
                     wire.command(rng.normal(size=n), step), wire.mode(mode), wire.desired(desired)):
            assert isinstance(data, bytes)
        assert foreign.command_step(wire.command(np.zeros(n), step)) == step
        back = decode_joint_state(js, dt)
        assert back.step == step and back.time_s == step * dt
        np.testing.assert_array_equal(back.position, sample.position)
        np.testing.assert_array_equal(back.effort, sample.effort)
    assert wire.checked == 4 * 8  # the seven topics and one more command


def test_decode_joint_state_reads_any_joint_state() -> None:
    """Names of any length, empty sequences, a frame id: as rclpy deserializes them."""
    msg = JointState()
    msg.header.frame_id = "base_link_x"
    msg.header.stamp.sec, msg.header.stamp.nanosec = 4, 700_000_000
    msg.name = ["j", "joint_two", "a_much_longer_joint_name"]
    msg.position = [1.0, 2.0, 3.0]
    msg.velocity = []
    msg.effort = [0.5, -0.5, 9.0]
    sample = decode_joint_state(serialize(msg), 1e-3)
    assert sample.step == 4700
    np.testing.assert_array_equal(sample.position, [1.0, 2.0, 3.0])
    assert sample.velocity.shape == (0,)
    np.testing.assert_array_equal(sample.effort, [0.5, -0.5, 9.0])
    with pytest.raises(ValueError, match="not a serialized sensor_msgs/JointState"):
        decode_joint_state(serialize(msg)[:30], 1e-3)


def test_layout_caches_decode_like_a_full_parse() -> None:
    """The decoders remember a topic's layout by its bytes: messages of the same shape decode from
    the cache, and one of the same length but another layout (other names, counts, labels) is parsed
    again, not read at the remembered offsets."""
    from std_msgs.msg import MultiArrayDimension

    from ft_msgs_py.wire import float64_multiarray_data

    def joint_state(names: list[str], pos: list[float], vel: list[float], eff: list[float]) -> bytes:
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = 1, 5_000_000
        msg.name, msg.position, msg.velocity, msg.effort = names, pos, vel, eff
        return serialize(msg)

    first = joint_state(["ab", "cd"], [1.0, 2.0], [3.0, 4.0], [5.0, 6.0])
    again = joint_state(["ab", "cd"], [7.0, 8.0], [9.0, 10.0], [11.0, 12.0])
    renamed = joint_state(["ax", "cy"], [1.0, 2.0], [3.0, 4.0], [5.0, 6.0])
    later = joint_state(["ab", "cd"], [1.0, 2.0], [3.0], [4.0, 5.0, 6.0])  # same length, later counts
    shifted = joint_state(["ab", "cd"], [1.0, 2.0, 3.0], [4.0], [5.0, 6.0])
    assert len(first) == len(again) == len(renamed) == len(later) == len(shifted)
    for data, pos, vel, eff in ((first, [1, 2], [3, 4], [5, 6]), (again, [7, 8], [9, 10], [11, 12]),
                                (later, [1, 2], [3], [4, 5, 6]), (renamed, [1, 2], [3, 4], [5, 6]),
                                (shifted, [1, 2, 3], [4], [5, 6])):
        sample = decode_joint_state(data, 1e-3)
        assert sample.step == 1005
        np.testing.assert_array_equal(sample.position, pos)
        np.testing.assert_array_equal(sample.velocity, vel)
        np.testing.assert_array_equal(sample.effort, eff)

    def array(label: str, values: list[float]) -> bytes:
        msg = Float64MultiArray(data=values)
        msg.layout.dim = [MultiArrayDimension(label=label, size=len(values), stride=len(values))]
        return serialize(msg)

    cases = [array("ab", [1.0, 2.0]), array("ab", [3.0, 4.0]), array("abcdefgh", [5.0]),
             array("abcd", [6.0, 7.0])]
    cases.append(cases[0][:-16] + struct.pack("<dd", -1.0, -2.0))  # the cached header, new values
    for data in cases:
        np.testing.assert_array_equal(float64_multiarray_data(data),
                                      np.asarray(deserialize_message(data, Float64MultiArray).data))


def test_supervisor_output_and_desired_state_round_trip_their_arrays() -> None:
    """from_array is the inverse of to_array, field by field, including NaN times and codes."""
    rng = np.random.default_rng(11)
    n = 4
    mode = SupervisorOutput(4900, Stage.EMERGENCY, Strategy.REJOIN, rng.uniform(size=n) > 0.5,
                            rng.uniform(size=n) > 0.5, rng.uniform(size=n) > 0.5, rng.uniform(size=n) > 0.5,
                            rng.uniform(size=n), failure_count=1, failure_step=4700, detected_step=4900,
                            target_path_time_s=float("nan"), path_time_offset_s=0.25, safe_stop=True)
    back = SupervisorOutput.from_array(mode.to_array(), n)
    assert back.stage is Stage.EMERGENCY and back.strategy is Strategy.REJOIN and back.safe_stop is True
    for name in ("step", "failure_count", "failure_step", "detected_step", "emergency_end_step",
                 "recovery_end_step", "path_time_offset_s"):
        assert getattr(back, name) == getattr(mode, name), name
    assert np.isnan(back.target_path_time_s)
    for name in ("failed", "brake", "lock", "active", "weights"):
        np.testing.assert_array_equal(getattr(back, name), getattr(mode, name), err_msg=name)
    bad = mode.to_array()
    bad[1] = 99.0
    with pytest.raises(ValueError):
        SupervisorOutput.from_array(bad, n)
    with pytest.raises(ValueError, match="supervisor/mode"):
        SupervisorOutput.from_array(bad[:-1], n)
    data = rng.normal(size=desired_layout(n).size)
    data[0], data[1 + 3 * n:1 + 4 * n] = 17, [1, 0, 1, 0]
    desired = DesiredState.from_array(data, n)
    np.testing.assert_array_equal(desired.to_array(), data)
    data[:] = 0.0  # the record owns a copy
    assert desired.step == 17 and desired.position[0] != 0.0


def _write_steps(path: Path, steps: int, monkeypatch: pytest.MonkeyPatch, check_every_steps: int,
                 with_rows: bool = False) -> None:
    from ft_bringup import run_log
    from ft_scenario.scenario import load_scenario

    monkeypatch.setattr(run_log, "CHECK_EVERY_STEPS", check_every_steps)
    rng = np.random.default_rng(17)
    n = 4
    writer = run_log.open_run_log(path, load_scenario("serial_nominal"))
    rows = run_log.StepRows(*(np.zeros((steps, n)) for _ in range(3)), np.zeros((steps, n), dtype=int),
                            np.zeros((steps, 3)), np.zeros((steps, n)), np.zeros((steps, supervisor_layout(n).size)),
                            np.zeros((steps + 1, desired_layout(n).size)))
    sw = run_log.StepWriter(writer, ["phi1", "phi2", "phi3", "phi4"], 1e-3, rows if with_rows else None)
    mode = SupervisorOutput.initial(n, Strategy.FAILURE_POINT)
    try:
        sw.write_initial_desired(DesiredState.from_array(rng.normal(size=desired_layout(n).size), n))
        for k in range(steps):
            sample = JointSample(k, k * 1e-3, rng.normal(size=n), rng.normal(size=n), rng.normal(size=n))
            mode.step = k
            mode.weights = rng.uniform(size=n)
            events = [{"step": k, "time_s": k * 1e-3, "event": "TEST"}] if k % 97 == 0 else []
            truth, ee, command = FaultTruth(k, rng.integers(0, 3, size=n)), rng.normal(size=3), rng.normal(size=n)
            desired = DesiredState.from_array(rng.normal(size=desired_layout(n).size), n)
            rows.position[k], rows.velocity[k], rows.effort[k] = sample.position, sample.velocity, sample.effort
            rows.health[k], rows.ee_pose[k], rows.command[k] = truth.health, ee, command
            rows.mode[k], rows.desired[k + 1] = mode.to_list(), desired.to_list()
            sw.write_step(sample, truth, ee, command, mode, desired, events)
            if k % 41 == 0:
                sw.write_markers(k, b"\x00\x01\x00\x00" + bytes(8))
        sw.write_event({"step": steps - 1, "time_s": 0.0, "event": "RUN_END"})
        sw.flush()
    finally:
        writer.close()


def test_step_blocks_write_the_messages_of_the_message_by_message_path(tmp_path: Path,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """1,200 steps (blocks, with the rclpy-checked steps 0, 500 and 1000 between) against every step
    message by message through WireEncoder: the same messages, times and bytes, in the same order."""
    from ft_bringup.bag import read_messages

    _write_steps(tmp_path / "blocks.mcap", 1200, monkeypatch, 500)
    _write_steps(tmp_path / "messages.mcap", 1200, monkeypatch, 1)
    blocks = list(read_messages(tmp_path / "blocks.mcap"))
    messages = list(read_messages(tmp_path / "messages.mcap"))
    assert len(blocks) == 1 + 1200 * 7 + 13 + 30 + 1
    assert blocks == messages


def test_step_rows_write_the_messages_of_the_message_by_message_path(tmp_path: Path,
                                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """The block steps filled from the run's rows in batches (``StepWriter(rows=...)``, with a chunk
    closed inside a batch) against every step message by message: the same messages in the same order."""
    from ft_bringup.bag import read_messages

    _write_steps(tmp_path / "rows.mcap", 1200, monkeypatch, 500, with_rows=True)
    _write_steps(tmp_path / "messages.mcap", 1200, monkeypatch, 1)
    rows = list(read_messages(tmp_path / "rows.mcap"))
    assert len(rows) == 1 + 1200 * 7 + 13 + 30 + 1
    assert rows == list(read_messages(tmp_path / "messages.mcap"))


def test_another_mcap_version_writes_the_same_records_through_the_librarys_writer(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """On an mcap version ``FastMessageWriter`` does not mirror, BagWriter takes the library's Writer
    (``LibraryBlockWriter``): a run's log holds the same records."""
    from ft_bringup.bag import fast_mcap
    from ft_bringup.bag.fast_scan import scan_payloads
    from ft_bringup.direct_runner import simulate
    from ft_msgs_py import topics as T
    from ft_scenario.scenario import load_scenario

    monkeypatch.setenv("FT_TWIN_CACHE", "off")
    scenario = load_scenario("serial_paper_gain1", ["run.duration_s=1.2", "faults.0.time_s=0.5"])
    assert fast_mcap.block_writer_class() is FastMessageWriter
    simulate(scenario, tmp_path / "fast.mcap")
    monkeypatch.setattr(fast_mcap, "SUPPORTED_MCAP_VERSIONS", ())
    assert fast_mcap.block_writer_class() is fast_mcap.LibraryBlockWriter
    with pytest.raises(RuntimeError, match="use mcap.writer.Writer"):
        FastMessageWriter(io.BytesIO())
    simulate(scenario, tmp_path / "library.mcap")
    fast, library = scan_payloads(tmp_path / "fast.mcap"), scan_payloads(tmp_path / "library.mcap")
    assert fast.has_footer and library.has_footer and fast.topics == library.topics
    assert fast.attachments == library.attachments and fast.attachments
    # events and diagnostics differ from run to run (RUN_END's wall time, rclpy's uninitialized padding)
    varying = {c for c, t in fast.topics.items() if t in (T.EVENTS, T.DIAGNOSTICS)}
    for channel in fast.topics:
        if channel not in varying:
            assert fast.messages.get(channel) == library.messages.get(channel), fast.topics[channel]
    for channel in varying:
        assert len(fast.messages[channel]) == len(library.messages[channel]) > 2, fast.topics[channel]


@pytest.mark.parametrize("chunk_size", [512, 256 * 1024])
def test_another_zstd_level_writes_the_same_chunks_compressed_otherwise(chunk_size: int) -> None:
    """``zstd_level`` (the run log's 1) changes only how each chunk's data is compressed: the same chunks,
    uncompressed, with the same times and CRCs, and the same messages read back."""
    import zstandard
    from mcap.reader import make_reader
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    level1 = _write_file(lambda out, **kw: FastMessageWriter(out, zstd_level=1, **kw), np.random.default_rng(3),
                         chunk_size, CompressionType.ZSTD)
    library = _write_file(Writer, np.random.default_rng(3), chunk_size, CompressionType.ZSTD)
    assert level1 != library

    def chunks(data: bytes) -> list[tuple]:
        recs = StreamReader(io.BytesIO(data), emit_chunks=True).records
        return [(c.message_start_time, c.message_end_time, c.uncompressed_crc, c.uncompressed_size,
                 zstandard.decompress(c.data, max_output_size=c.uncompressed_size))
                for c in recs if isinstance(c, Chunk)]

    def messages(data: bytes) -> list[tuple]:
        reader = make_reader(io.BytesIO(data))
        return [(ch.topic, m.log_time, m.publish_time, m.sequence, m.data) for _, ch, m in reader.iter_messages()]

    assert chunks(level1) == chunks(library) and len(chunks(library)) > 1
    assert messages(level1) == messages(library)
