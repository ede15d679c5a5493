"""BagWriter output read back by rosbags, the mcap ROS 2 decoder and our own reader; ft info."""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import mcap.reader
import pytest
import yaml
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from ft_bringup.bag import (
    BagWriter,
    TopicSpec,
    bag_info,
    decode,
    msgdefs,
    qos_yaml,
    read_messages,
    tools,
)
from ft_msgs_py.cdr import serialize

TOPICS = {
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/torque_cmd': 'std_msgs/msg/Float64MultiArray',
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    '/ee_pose': 'geometry_msgs/msg/PoseStamped',
    '/events': 'std_msgs/msg/String',
}
CLOCK_QOS = {'reliability': 'best_effort', 'depth': 1}
N_STEPS = 40


def _messages(k: int) -> dict[str, object]:
    """One message per topic for step k, with values depending on k."""
    stamp = Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000)
    js = JointState(name=['j1', 'j2', 'j3'], position=[0.1 * k, -0.2 * k, 0.3],
                    velocity=[float(k), 0.0, -1.0], effort=[])  # empty effort: rclpy pads this type
    js.header.stamp = stamp
    js.header.frame_id = 'base_link'
    status = DiagnosticStatus(level=DiagnosticStatus.WARN if k % 2 else DiagnosticStatus.OK,
                              name='ft/supervisor', message=f'step {k}', hardware_id='arm',
                              values=[KeyValue(key='residual', value=f'{0.5 * k:.3f}')])
    diag = DiagnosticArray(status=[status])
    diag.header.stamp = stamp
    pose = PoseStamped()
    pose.header.stamp = stamp
    pose.pose.position.x = 0.01 * k
    pose.pose.orientation.w = 1.0
    return {
        '/joint_states': js,
        '/torque_cmd': Float64MultiArray(data=[1.5 * k, -2.0, 0.25]),
        '/clock': Clock(clock=stamp),
        '/diagnostics': diag,
        '/ee_pose': pose,
        '/events': String(data=f'event {k} ü'),
    }


@pytest.fixture(scope='module')
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp('bag') / 'run.mcap'
    specs = [TopicSpec(t, ty, qos=CLOCK_QOS if t == '/clock' else None) for t, ty in TOPICS.items()
             if t != '/events']
    with BagWriter(path, specs, chunk_size=4096, metadata_extra={'scenario': 'unit', 'seed': 7}) as w:
        for k in range(N_STEPS):
            if k == 5:  # a topic added after messages were written
                w.add_topic(TopicSpec('/events', TOPICS['/events']))
            t_ns = 1_000_000_000 + k * 1_000_000
            for topic, msg in _messages(k).items():
                if topic == '/events' and k < 5:
                    continue
                w.write_msg(topic, msg, t_ns, publish_time_ns=t_ns - 1000)
    return path


def _expected() -> list[tuple[str, int, object]]:
    out = []
    for k in range(N_STEPS):
        for topic, msg in _messages(k).items():
            if topic == '/events' and k < 5:
                continue
            out.append((topic, 1_000_000_000 + k * 1_000_000, msg))
    return out


def test_read_messages_round_trip(bag: Path) -> None:
    got = list(read_messages(bag))
    expected = _expected()
    assert len(got) == len(expected)
    for m, (topic, t_ns, msg) in zip(got, expected, strict=True):
        assert (m.topic, m.log_time_ns, m.publish_time_ns) == (topic, t_ns, t_ns - 1000)
        assert m.type_name == TOPICS[topic]
        assert decode(m.type_name, m.data) == msg
    only = list(read_messages(bag, topics=['/clock']))
    assert len(only) == N_STEPS and {m.topic for m in only} == {'/clock'}


def test_rosbags_anyreader_decodes_everything(bag: Path) -> None:
    typestore = get_typestore(Stores.ROS2_JAZZY)
    expected = _expected()
    with AnyReader([bag], default_typestore=typestore) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == TOPICS
        clock = next(c for c in reader.connections if c.topic == '/clock')
        assert clock.ext.offered_qos_profiles[0].reliability.name == 'BEST_EFFORT'
        assert clock.ext.offered_qos_profiles[0].depth == 1
        got = [(c.topic, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]
    assert len(got) == len(expected)
    by_key = {(topic, t): msg for topic, t, msg in expected}
    for topic, t, msg in got:
        ref = by_key[(topic, t)]
        if topic == '/joint_states':
            assert list(msg.name) == ref.name and list(msg.position) == list(ref.position)
            assert msg.header.frame_id == 'base_link' and msg.header.stamp.nanosec == ref.header.stamp.nanosec
        elif topic == '/torque_cmd':
            assert list(msg.data) == list(ref.data)
        elif topic == '/clock':
            assert (msg.clock.sec, msg.clock.nanosec) == (ref.clock.sec, ref.clock.nanosec)
        elif topic == '/diagnostics':
            s, r = msg.status[0], ref.status[0]
            assert (s.level, s.name, s.message, s.values[0].value) == (
                r.level[0], r.name, r.message, r.values[0].value)
        elif topic == '/ee_pose':
            assert msg.pose.position.x == ref.pose.position.x and msg.pose.orientation.w == 1.0
        else:
            assert msg.data == ref.data


def test_mcap_ros2_decoder_decodes_everything(bag: Path) -> None:
    expected = _expected()
    with open(bag, 'rb') as f:
        reader = mcap.reader.make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == len(expected)
        got = list(reader.iter_decoded_messages(log_time_order=False))
    assert len(got) == len(expected)
    for (schema, channel, message, decoded), (topic, t_ns, ref) in zip(got, expected, strict=True):
        assert channel.topic == topic and message.log_time == t_ns and schema.name == TOPICS[topic]
        if topic == '/torque_cmd':
            assert list(decoded.data) == list(ref.data)
        elif topic == '/joint_states':
            assert list(decoded.velocity) == list(ref.velocity) and list(decoded.effort) == []
        elif topic == '/diagnostics':
            assert decoded.status[0].message == ref.status[0].message
        elif topic == '/events':
            assert decoded.data == ref.data


def test_schema_channel_and_rosbag2_metadata_layout(bag: Path) -> None:
    with open(bag, 'rb') as f:
        reader = mcap.reader.make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == 'ros2'
    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) == set(TOPICS.values())
    js = schemas['sensor_msgs/msg/JointState']
    assert js.encoding == 'ros2msg'
    text = js.data.decode()
    share = Path(msgdefs.share_dir('sensor_msgs'))
    root = (share / 'msg' / 'JointState.msg').read_text()
    assert text.startswith(root)
    parts = text.split('\n' + '=' * 80 + '\n')
    assert parts[0] == root
    assert [p.splitlines()[0] for p in parts[1:]] == ['MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']
    header_txt = (msgdefs.share_dir('std_msgs') / 'msg' / 'Header.msg').read_text()
    assert parts[1] == 'MSG: std_msgs/Header\n' + header_txt
    # every dependency once, depth first, for a deeper type
    diag = schemas['diagnostic_msgs/msg/DiagnosticArray'].data.decode()
    names = re.findall(r'^MSG: (\S+)$', diag, flags=re.M)
    assert names == ['diagnostic_msgs/DiagnosticStatus', 'diagnostic_msgs/KeyValue', 'std_msgs/Header',
                     'builtin_interfaces/Time']
    for channel in summary.channels.values():
        assert channel.message_encoding == 'cdr'
        assert set(channel.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
        assert re.fullmatch(r'RIHS01_[0-9a-f]{64}', channel.metadata['topic_type_hash'])
        profiles = yaml.safe_load(channel.metadata['offered_qos_profiles'])
        assert isinstance(profiles, list) and len(profiles) == 1
        assert set(profiles[0]) == set(qos_yaml.QOS_KEYS)
        expected_rel = 'best_effort' if channel.topic == '/clock' else 'reliable'
        assert profiles[0]['reliability'] == expected_rel
        assert profiles[0]['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    js_channel = next(c for c in summary.channels.values() if c.topic == '/joint_states')
    assert js_channel.metadata['topic_type_hash'] == (
        'RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e')
    meta = yaml.safe_load(metadata['rosbag2']['serialized_metadata'])
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap' and meta['ros_distro'] == 'jazzy'
    n = len(_expected())
    assert meta['message_count'] == n
    assert meta['starting_time'] == {'nanoseconds_since_epoch': 1_000_000_000}
    assert meta['duration'] == {'nanoseconds': (N_STEPS - 1) * 1_000_000}
    counts = {t['topic_metadata']['name']: t['message_count'] for t in meta['topics_with_message_count']}
    assert counts == {t: (N_STEPS - 5 if t == '/events' else N_STEPS) for t in TOPICS}
    for t in meta['topics_with_message_count']:
        tm = t['topic_metadata']
        assert tm['serialization_format'] == 'cdr' and tm['type'] == TOPICS[tm['name']]
        assert tm['type_description_hash'].startswith('RIHS01_')
        assert tm['offered_qos_profiles'][0]['history'] == 'keep_last'
    assert meta['relative_file_paths'] == ['run.mcap'] and meta['files'][0]['message_count'] == n
    # compression inside the MCAP chunks (zstd by default), as rosbag2's MCAP presets do it
    assert meta['compression_format'] == '' and meta['compression_mode'] == ''
    assert summary.chunk_indexes and {c.compression for c in summary.chunk_indexes} == {'zstd'}
    assert all(c.compressed_size < c.uncompressed_size for c in summary.chunk_indexes)
    assert meta['custom_data'] == {'scenario': 'unit', 'seed': '7'}
    assert metadata['ft_bringup'] == {'scenario': 'unit', 'seed': '7'}


def test_serialize_is_exact_and_decodes() -> None:
    msg = JointState(name=['a'], position=[1.0], velocity=[], effort=[])
    data = serialize(msg)
    assert deserialize_message(data, JointState) == msg
    typestore = get_typestore(Stores.ROS2_JAZZY)
    assert list(typestore.deserialize_cdr(data, 'sensor_msgs/msg/JointState').position) == [1.0]


def test_bag_info(bag: Path) -> None:
    info = bag_info(bag)
    assert info['has_footer'] and not info['truncated']
    assert info['message_count'] == len(_expected())
    assert info['start_ns'] == 1_000_000_000 and info['duration_ns'] == (N_STEPS - 1) * 1_000_000
    topics = {t['name']: t for t in info['topics']}
    assert topics['/events']['count'] == N_STEPS - 5
    assert topics['/clock']['qos'][0]['depth'] == 1
    assert topics['/torque_cmd']['type'] == 'std_msgs/msg/Float64MultiArray'
    assert info['size_bytes'] == bag.stat().st_size and info['ros_distro'] == 'jazzy'


def _info_args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    tools.add_info_arguments(parser)
    return parser.parse_args(list(argv))


def test_ft_info_prints_like_ros2_bag_info(bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert tools.run_info(_info_args(str(bag))) == 0
    out = capsys.readouterr().out
    assert re.search(r'^Files:\s+run\.mcap$', out, flags=re.M)
    assert re.search(r'^Storage id:\s+mcap$', out, flags=re.M)
    assert re.search(r'^Duration:\s+0\.039000000s$', out, flags=re.M)
    assert re.search(rf'^Messages:\s+{len(_expected())}$', out, flags=re.M)
    assert ('Topic: /joint_states | Type: sensor_msgs/msg/JointState | Count: 40 | '
            'Serialization Format: cdr') in out
    assert tools.run_info(_info_args(str(bag), '--json')) == 0
    assert json.loads(capsys.readouterr().out)['message_count'] == len(_expected())


def test_ft_info_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / 'missing.mcap'
    assert tools.run_info(_info_args(str(missing))) == 2
    err = capsys.readouterr().err
    assert str(missing) in err and len(err.strip().splitlines()) == 1
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'not an mcap file at all')
    assert tools.run_info(_info_args(str(junk))) == 2
    assert 'junk.mcap' in capsys.readouterr().err


def test_bad_input_is_rejected(tmp_path: Path) -> None:
    with BagWriter(tmp_path / 'x.mcap') as w:
        with pytest.raises(ValueError, match='type_name'):
            w.add_topic(TopicSpec('/a', 'JointState'))
        with pytest.raises(ValueError, match='not found'):
            w.add_topic(TopicSpec('/a', 'sensor_msgs/msg/NoSuchType'))
        with pytest.raises(ValueError, match='reliability'):
            w.add_topic(TopicSpec('/a', 'std_msgs/msg/String', qos={'reliability': 'sometimes'}))
        with pytest.raises(ValueError, match='topic'):
            w.add_topic(TopicSpec('no_slash', 'std_msgs/msg/String'))
        with pytest.raises(ValueError, match='/nope'):
            w.write('/nope', b'\x00\x01\x00\x00', 0)
        cid = w.add_topic(TopicSpec('/a', 'std_msgs/msg/String'))
        assert w.add_topic(TopicSpec('/a', 'std_msgs/msg/String')) == cid
        with pytest.raises(ValueError, match='already registered'):
            w.add_topic(TopicSpec('/a', 'std_msgs/msg/Float64MultiArray'))
        with pytest.raises(ValueError, match='log_time_ns'):
            w.write('/a', serialize(String()), -1)
    w.close()  # idempotent
    with pytest.raises(ValueError, match='closed'):
        w.write('/a', serialize(String()), 0)
    with pytest.raises(ValueError, match='metadata_extra'):
        BagWriter(tmp_path / 'y.mcap', metadata_extra={1: 'x'})
    with pytest.raises(ValueError, match='compression'):
        BagWriter(tmp_path / 'z.mcap', compression='gzip')


def test_qos_normalization() -> None:
    qos = qos_yaml.normalize_qos({'reliability': 2, 'durability': 'TRANSIENT_LOCAL', 'depth': 5})
    assert (qos['reliability'], qos['durability'], qos['depth']) == ('best_effort', 'transient_local', 5)
    assert qos_yaml.parse_profiles(qos_yaml.dump_profiles([qos])) == [qos]
    with pytest.raises(ValueError, match='depth'):
        qos_yaml.normalize_qos({'depth': -1})
    with pytest.raises(ValueError, match='unknown keys'):
        qos_yaml.normalize_qos({'reliable': True})


def test_serialized_metadata_is_a_valid_rosbag2_metadata_yaml(bag: Path, tmp_path: Path) -> None:
    """The rosbag2 record, saved as a bag directory's metadata.yaml, is accepted by rosbags' v9 parser."""
    with open(bag, 'rb') as f:
        meta = {m.name: m.metadata for m in mcap.reader.make_reader(f).iter_metadata()}
    info = yaml.safe_load(meta['rosbag2']['serialized_metadata'])
    bag_dir = tmp_path / 'run'
    bag_dir.mkdir()
    (bag_dir / 'run.mcap').write_bytes(bag.read_bytes())
    (bag_dir / 'metadata.yaml').write_text(yaml.safe_dump({'rosbag2_bagfile_information': info}))
    with AnyReader([bag_dir], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        assert reader.message_count == len(_expected())
        assert reader.duration == (N_STEPS - 1) * 1_000_000 + 1
        clock = next(c for c in reader.connections if c.topic == '/clock')
        assert clock.ext.offered_qos_profiles[0].reliability.name == 'BEST_EFFORT'
        assert clock.digest == msgdefs.type_hash('rosgraph_msgs/msg/Clock')


def test_write_many_writes_the_records_of_write(tmp_path: Path) -> None:
    """The recorder's batches: ``write_many`` of a step's messages stores the records ``write`` stores
    of each (channel, times, sequence, bytes, statistics); only chunk boundaries may differ."""
    specs = [TopicSpec(t, ty) for t, ty in TOPICS.items()]
    files = {'one_by_one': tmp_path / 'a.mcap', 'batched': tmp_path / 'b.mcap'}
    # serialized once: rclpy leaves padding uninitialized, so each serialization may differ there
    steps = [[(topic, serialize(msg)) for topic, msg in _messages(k).items()] for k in range(N_STEPS)]
    for how, path in files.items():
        with BagWriter(path, specs, chunk_size=4096) as w:
            for k, items in enumerate(steps):
                t_ns = 1_000_000_000 + k * 1_000_000
                if how == 'batched':
                    w.write_many([(w.channel_id(topic), data) for topic, data in items], t_ns)
                else:
                    for topic, data in items:
                        w.write(topic, data, t_ns, t_ns)

    def records(path: Path) -> tuple[list[tuple], object]:
        with open(path, 'rb') as f:
            reader = mcap.reader.make_reader(f)
            out = [(c.topic, m.log_time, m.publish_time, m.sequence, m.data)
                   for _, c, m in reader.iter_messages(log_time_order=False)]
            st = reader.get_summary().statistics
            return out, (st.message_count, dict(st.channel_message_counts), st.message_start_time,
                         st.message_end_time)

    one, batched = records(files['one_by_one']), records(files['batched'])
    assert len(one[0]) == N_STEPS * len(TOPICS)
    assert batched == one


def test_the_metadata_template_gives_the_full_dump(tmp_path: Path) -> None:
    """``BagWriter.metadata_yaml`` (a template with the counts and times filled in) is
    ``yaml.safe_dump`` of ``rosbag2_metadata()`` for counts and times of every size, also after a topic
    is added (a new template) and with a custom value holding the template's placeholder digits."""
    import random

    from ft_bringup.bag import writer as bag_writer
    from ft_bringup.run_log import open_run_log
    from ft_scenario.scenario import load_scenario

    rng = random.Random(5)
    w = open_run_log(tmp_path / "t.mcap", load_scenario("serial_nominal"))
    try:
        for topics_added in range(2):
            for _ in range(20):
                for channel in range(len(w._counts)):
                    w._counts[channel] = rng.choice([0, 1, rng.randrange(10**12), rng.randrange(10**19)])
                w._start_ns = rng.choice([None, 0, rng.randrange(10**18)])
                w._end_ns = (w._start_ns or 0) + rng.randrange(10**15)
                full = yaml.safe_dump(w.rosbag2_metadata(), sort_keys=False, default_flow_style=False)
                assert w.metadata_yaml() == full
            assert w.prepare_metadata() is not None
            w.add_topic(TopicSpec(f"/extra{topics_added}", "std_msgs/msg/String"))
        w._custom_data["note"] = f"x {bag_writer._SENTINEL + 1} y"  # not a slot: dumped in full
        w._template_key = None
        assert w.prepare_metadata() is None
        assert w.metadata_yaml() == yaml.safe_dump(w.rosbag2_metadata(), sort_keys=False, default_flow_style=False)
    finally:
        w.close()
