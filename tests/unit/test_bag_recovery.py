"""Crash safety of BagWriter: SIGKILL, SIGINT and SIGTERM of a writing process; truncated files; recover."""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState

from ft_bringup.bag import BagWriter, TopicSpec, bag_info, decode, read_messages, tools
from ft_bringup.bag.reader import ScanState, scan
from ft_msgs_py.cdr import serialize

SYNC_PERIOD_S = 0.3
BASE_NS = 5_000_000_000
STEP_NS = 1_000_000

CHILD = r'''
import sys, time
from ft_bringup.bag import BagWriter, TopicSpec
from sensor_msgs.msg import JointState
path, mode, sync_period = sys.argv[1], sys.argv[2], float(sys.argv[3])
base_ns, step_ns = int(sys.argv[4]), int(sys.argv[5])
w = BagWriter(path, [TopicSpec('/joint_states', 'sensor_msgs/msg/JointState')],
              chunk_size=1 << 20, sync_period_s=sync_period, metadata_extra={'run': 'crash-test'})
if mode != 'kill':
    w.finalize_on_signals()
i = 0
try:
    while True:
        w.write_msg('/joint_states', JointState(name=['j1'], position=[float(i)]), base_ns + i * step_ns)
        i += 1
        if i % 25 == 0:
            print(i, time.monotonic(), flush=True)
        time.sleep(0.001)
except KeyboardInterrupt:
    pass
finally:
    print('written', i, w.message_count, w.closed, flush=True)
'''


class Child:
    """The writing process; its stdout lines are collected by a thread."""

    def __init__(self, path: Path, mode: str) -> None:
        self.proc = subprocess.Popen([sys.executable, '-c', CHILD, str(path), mode, str(SYNC_PERIOD_S),
                                      str(BASE_NS), str(STEP_NS)],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     start_new_session=True)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.strip())

    def progress(self) -> list[tuple[int, float]]:
        out = []
        for line in list(self.lines):
            parts = line.split()
            if len(parts) == 2:
                out.append((int(parts[0]), float(parts[1])))
        return out

    def wait_running(self, seconds: float, timeout: float = 60.0) -> None:
        """Wait until the child has reported progress over ``seconds`` of its wall time."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            prog = self.progress()
            if prog and prog[-1][1] - prog[0][1] >= seconds:
                return
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        raise AssertionError(f'child made no progress: rc={self.proc.poll()} stderr={self._stderr()}')

    def _stderr(self) -> str:
        if self.proc.poll() is None:
            return ''
        assert self.proc.stderr is not None
        return self.proc.stderr.read()

    def finish(self, timeout: float = 30.0) -> int:
        rc = self.proc.wait(timeout=timeout)
        self._reader.join(timeout=5.0)
        return rc

    def reap(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait(timeout=30.0)
        for stream in (self.proc.stdout, self.proc.stderr):
            if stream is not None:
                stream.close()


def _check_prefix(path: Path) -> int:
    """All readable messages are steps 0..n-1 in order with the right values; returns n."""
    n = 0
    for m in read_messages(path):
        assert m.topic == '/joint_states' and m.log_time_ns == BASE_NS + n * STEP_NS
        assert list(decode(m.type_name, m.data).position) == [float(n)]
        n += 1
    return n


def _recover_args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    tools.add_recover_arguments(parser)
    return parser.parse_args(list(argv))


def test_sigkill_loses_at_most_the_last_sync_period(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / 'killed.mcap'
    child = Child(path, 'kill')
    try:
        child.wait_running(2.5)
        os.killpg(child.proc.pid, signal.SIGKILL)
        assert child.finish() == -signal.SIGKILL
    finally:
        child.reap()
    progress = child.progress()
    last_t = progress[-1][1]
    # Every message handed over more than one sync period (plus a generous margin) before the last
    # report must have survived; the margin covers a loaded machine, not the design bound.
    safe = max(i for i, t in progress if t <= last_t - (SYNC_PERIOD_S + 0.7))
    info = bag_info(path)
    assert not info['has_footer']
    recovered = _check_prefix(path)
    assert recovered >= safe > 0
    assert recovered <= progress[-1][0] + 25

    out = tmp_path / 'recovered.mcap'
    assert tools.run_recover(_recover_args(str(path), '-o', str(out))) == 1  # a killed writer: truncated
    cap = capsys.readouterr()
    assert 'lost' in cap.err and '--allow-partial' in cap.err
    report = cap.out
    assert f'recovered {recovered} messages' in report and str(out) in report
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([out], default_typestore=typestore) as reader:
        assert [c.topic for c in reader.connections] == ['/joint_states']
        values = [reader.deserialize(raw, c.msgtype).position[0] for c, _, raw in reader.messages()]
    assert values == [float(i) for i in range(recovered)]
    fixed = bag_info(out)
    assert fixed['has_footer'] and fixed['message_count'] == recovered
    assert fixed['metadata']['ft_bringup'] == {'run': 'crash-test'}
    assert fixed['topics'][0]['type_hash'] == info['topics'][0]['type_hash']
    assert fixed['topics'][0]['qos'] == info['topics'][0]['qos']

    # OUT exists: refused without --force, replaced with it
    size = out.stat().st_size
    assert tools.run_recover(_recover_args(str(path), '-o', str(out))) == 2
    assert 'exists' in capsys.readouterr().err and out.stat().st_size == size
    assert tools.run_recover(_recover_args(str(path), '-o', str(out), '--force', '--allow-partial')) == 0


@pytest.mark.parametrize(('signo', 'expected_rc'), [(signal.SIGINT, 0), (signal.SIGTERM, 128 + 15)])
def test_signal_finalizes_the_file(tmp_path: Path, signo: int, expected_rc: int) -> None:
    path = tmp_path / 'signalled.mcap'
    child = Child(path, 'signal')
    try:
        child.wait_running(0.5)
        os.killpg(child.proc.pid, signo)
        rc = child.finish()
    finally:
        child.reap()
    assert rc == expected_rc, child.lines[-3:]
    final = child.lines[-1].split()
    assert final[0] == 'written' and final[3] == 'True'
    # a signal inside write() is delivered once the message is stored: write() then raises, so the
    # child's own counter may be one short of the writer's
    returned, written = int(final[1]), int(final[2])
    assert returned <= written <= returned + 1
    info = bag_info(path)
    assert info['has_footer'] and not info['truncated']
    assert info['message_count'] == written
    assert _check_prefix(path) == written
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        assert reader.message_count == written


def test_every_truncation_reads_a_clean_prefix(tmp_path: Path) -> None:
    path = tmp_path / 'full.mcap'
    n_total = 150
    with BagWriter(path, [TopicSpec('/joint_states', 'sensor_msgs/msg/JointState')], chunk_size=1024) as w:
        for i in range(n_total):
            w.write('/joint_states', serialize(JointState(name=['j1'], position=[float(i)])),
                    BASE_NS + i * STEP_NS)
    data = path.read_bytes()
    cut = tmp_path / 'cut.mcap'
    previous = 0
    for size in list(range(8, len(data), 53)) + [len(data)]:
        cut.write_bytes(data[:size])
        n = _check_prefix(cut)
        assert n >= previous
        previous = n
    assert previous == n_total
    cut.write_bytes(data[: len(data) // 2])
    info = bag_info(cut)
    assert info['truncated'] and not info['has_footer'] and 0 < info['message_count'] < n_total


def test_recover_rejects_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'\x00' * 64)
    out = tmp_path / 'out.mcap'
    assert tools.run_recover(_recover_args(str(junk), '-o', str(out))) == 2
    assert 'junk.mcap' in capsys.readouterr().err and not out.exists()
    assert tools.run_recover(_recover_args(str(tmp_path / 'none.mcap'), '-o', str(out))) == 2
    assert not out.exists()


def test_writer_killed_before_first_sync_leaves_a_valid_bag(tmp_path: Path) -> None:
    path = tmp_path / 'early.mcap'
    code = ("import sys, time\nfrom ft_bringup.bag import BagWriter, TopicSpec\n"
            "w = BagWriter(sys.argv[1], [TopicSpec('/a', 'std_msgs/msg/String')], sync_period_s=100.0)\n"
            "print('ready', flush=True)\ntime.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, '-c', code, str(path)], stdout=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == 'ready'
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30.0)
        if proc.stdout is not None:
            proc.stdout.close()
    info = bag_info(path)
    assert info['profile'] == 'ros2' and info['message_count'] == 0 and not info['has_footer']
    out = tmp_path / 'early_fixed.mcap'
    assert tools.recover(path, out)['messages'] == 0
    assert bag_info(out)['has_footer']


def test_recover_of_a_finalized_bag_is_a_faithful_copy(tmp_path: Path) -> None:
    src = tmp_path / 'src.mcap'
    specs = [TopicSpec('/joint_states', 'sensor_msgs/msg/JointState', qos={'durability': 'transient_local'}),
             TopicSpec('/unused', 'std_msgs/msg/String')]
    with BagWriter(src, specs) as w:
        for i in range(10):
            w.write_msg('/joint_states', JointState(name=['j1'], position=[float(i)]), BASE_NS + i * STEP_NS)
        w.add_metadata('ft_recorder', {'steps': '10'})
        w.add_attachment('inputs.npz', 'application/x-npz', b'\x00\x01 bytes of a summary')
    out = tmp_path / 'copy.mcap'
    result = tools.recover(src, out)
    assert result['messages'] == 10 and not result['source_truncated'] and result['source_had_footer']
    assert result['attachments'] == 1
    copied = ScanState(out)
    assert sum(1 for _ in scan(out, copied)) == 10
    assert copied.attachments == {'inputs.npz': ('application/x-npz', b'\x00\x01 bytes of a summary')}
    assert copied.metadata['ft_recorder'] == {'steps': '10'}
    a, b = bag_info(src), bag_info(out)
    assert [(t['name'], t['type'], t['count'], t['qos'], t['type_hash']) for t in a['topics']] == \
        [(t['name'], t['type'], t['count'], t['qos'], t['type_hash']) for t in b['topics']]
    assert [m.data for m in read_messages(src)] == [m.data for m in read_messages(out)]
    with pytest.raises(FileExistsError):
        tools.recover(src, out)
