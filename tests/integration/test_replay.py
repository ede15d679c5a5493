"""``ft replay``: a short direct-run log republished on an isolated domain, checked by an outside node.

The receiver (own ``rclpy.Context``) subscribes raw to ``/joint_states`` and ``/clock`` before the
player starts; the player holds its first message until both have a subscriber
(``--wait-for-subscribers``). ``/joint_states`` (reliable, depth 1000 as recorded) must arrive byte for
byte and in order; ``/clock`` is recorded reliable with depth 1, so a receiver that lags may miss
intermediate clocks: it must get an in-order subsequence of the log's clocks ending with the last one.
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from ft_bringup import process_tools
from ft_bringup.bag import read_messages
from ft_bringup.cli import main as ft_main
from ft_bringup.player import Player, ReplayError, load_replay_log
from ft_msgs_py import topics as T
from ft_node_runtime import node_common

SHORT = ["--set", "run.duration_s=0.5", "--set", "faults.0.time_s=0.2"]
WAIT = ["--wait-for-subscribers", T.JOINT_STATES, "--wait-for-subscribers", T.CLOCK]


@pytest.fixture(scope="module")
def log_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("replay")
    argv = [sys.executable, "-m", "ft_bringup.cli", "run", "serial_paper_gain1", *SHORT, "--no-figures",
            "--quiet", "--out", str(out)]
    subprocess.run(argv, check=True, capture_output=True, timeout=120)
    return out / "run.mcap"


def logged(path: Path, topic: str) -> list[bytes]:
    return [m.data for m in read_messages(path, [topic])]


def is_subsequence(sub: list[bytes], seq: list[bytes]) -> bool:
    it = iter(seq)
    return all(any(x == y for y in it) for x in sub)


class Receiver:
    """Raw subscriptions to /joint_states and /clock (reliable, deep queue), with arrival times."""

    def __init__(self, domain_id: int) -> None:
        from rclpy.node import Node
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState

        self.context = node_common.init_context([], domain_id=domain_id)
        self.node = Node("ft_test_replay_receiver", context=self.context)
        self.executor = node_common.make_executor(self.context, "events")
        self.executor.add_node(self.node)
        self.got: dict[str, list[bytes]] = {T.JOINT_STATES: [], T.CLOCK: []}
        self.arrival: dict[str, list[float]] = {T.JOINT_STATES: [], T.CLOCK: []}
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        for topic, cls in ((T.JOINT_STATES, JointState), (T.CLOCK, Clock)):
            self.node.create_subscription(cls, topic, self._keep(topic), qos, raw=True)
        # a use_sim_time node: its clock follows the replayed /clock (best-effort subscription)
        from rclpy.parameter import Parameter

        self.sim_node = Node("ft_test_replay_sim_time", context=self.context,
                             parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)])
        self.executor.add_node(self.sim_node)

    def _keep(self, topic: str) -> Callable[[bytes], None]:
        def keep(data: bytes) -> None:
            self.got[topic].append(data)
            self.arrival[topic].append(time.monotonic())

        return keep

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        return node_common.spin_until(self.executor, predicate, timeout_s)

    def sim_time_ns(self) -> int:
        return self.sim_node.get_clock().now().nanoseconds

    def close(self) -> None:
        self.sim_ns_at_close = self.sim_time_ns()
        self.executor.shutdown(timeout_sec=1.0)
        self.sim_node.destroy_node()
        self.node.destroy_node()
        self.context.try_shutdown()


def replay(domain_id: int, log: Path, *args: str) -> process_tools.ManagedProcess:
    argv = [sys.executable, "-m", "ft_bringup.cli", "replay", str(log), *args]
    return process_tools.start_process("ft_replay", argv, env=process_tools.graph_env(domain_id))


def play_once(domain_id: int, log: Path, *args: str) -> tuple[Receiver, int, str]:
    """Receiver first, then the player; spin until the player exits by itself; reap it."""
    rx = Receiver(domain_id)
    proc = replay(domain_id, log, *WAIT, *args)
    try:
        rx.spin_until(lambda: not proc.running(), 90.0)
        rx.spin_until(lambda: False, 0.2)  # anything still in flight
    finally:
        code = process_tools.stop_process(proc, timeout_s=10.0)
        rx.close()
    return rx, code, proc.output()


@pytest.mark.graph
def test_replay_republishes_the_logged_bytes(domain_id: int, log_path: Path) -> None:
    rx, code, output = play_once(domain_id, log_path)
    assert code == 0, output
    js, clock = logged(log_path, T.JOINT_STATES), logged(log_path, T.CLOCK)
    assert len(js) == 501
    assert rx.got[T.JOINT_STATES] == js, output
    assert rx.got[T.CLOCK] and rx.got[T.CLOCK][-1] == clock[-1]
    assert is_subsequence(rx.got[T.CLOCK], clock)
    total = sum(1 for _ in read_messages(log_path))
    assert "real-time factor" in output and f"{total} msgs" in output
    # the use_sim_time node's clock stands at a step time of the log (the last, unless the
    # best-effort /clock subscription dropped it)
    assert 0 < rx.sim_ns_at_close <= 500_000_000 and rx.sim_ns_at_close % 1_000_000 == 0


@pytest.mark.graph
def test_rate_scales_the_recorded_timing(domain_id: int, log_path: Path) -> None:
    rx, code, output = play_once(domain_id, log_path, "--rate", "2")
    assert code == 0, output
    assert rx.got[T.JOINT_STATES] == logged(log_path, T.JOINT_STATES)
    spread = rx.arrival[T.JOINT_STATES][-1] - rx.arrival[T.JOINT_STATES][0]
    assert 0.2 <= spread <= 3.0, f"0.5 s of log at rate 2 arrived over {spread:.3f} s wall"


@pytest.mark.graph
def test_generated_clock_and_topic_filter(domain_id: int, log_path: Path) -> None:
    """``--clock generated`` stamps each log time: the same /clock values the simulator published."""
    rx, code, output = play_once(domain_id, log_path, "--clock", "generated", "--topics", T.JOINT_STATES)
    assert code == 0, output
    clock = logged(log_path, T.CLOCK)
    assert rx.got[T.JOINT_STATES] == logged(log_path, T.JOINT_STATES)
    assert rx.got[T.CLOCK][-1] == clock[-1] and is_subsequence(rx.got[T.CLOCK], clock)
    assert "1002 msgs" in output  # 501 joint states + 501 generated clocks, nothing else


@pytest.mark.graph
def test_loop_repeats_until_sigint(domain_id: int, log_path: Path) -> None:
    js = logged(log_path, T.JOINT_STATES)
    rx = Receiver(domain_id)
    proc = replay(domain_id, log_path, *WAIT, "--loop", "--rate", "4")
    try:
        assert rx.spin_until(lambda: len(rx.got[T.JOINT_STATES]) > len(js) + 100 or not proc.running(), 90.0)
        assert proc.running(), proc.output()
    finally:
        code = process_tools.stop_process(proc, timeout_s=10.0)  # SIGINT, wait, then escalate
        rx.close()
    assert code == 130, proc.output()  # interrupted (ft_bringup.exit_codes)
    got = rx.got[T.JOINT_STATES]
    assert got == (js * (len(got) // len(js) + 1))[: len(got)]


@pytest.mark.graph
def test_player_publishers_follow_topics_and_clock(log_path: Path) -> None:
    from rclpy.node import Node

    context = node_common.init_context([])
    node = Node("ft_test_player_unit", context=context)
    try:
        recorded = Player(node, load_replay_log(log_path, [T.JOINT_STATES]), progress=False)
        assert recorded.clock == "recorded" and set(recorded.publishers) == {T.JOINT_STATES, T.CLOCK}
        assert len(recorded.schedule) == 1002
        off = Player(node, load_replay_log(log_path, [T.JOINT_STATES, T.CLOCK], "off"), progress=False)
        assert off.clock == "off" and set(off.publishers) == {T.JOINT_STATES}
        everything = load_replay_log(log_path)
        assert len(everything.messages) == sum(1 for _ in read_messages(log_path)) and not everything.truncated
    finally:
        node.destroy_node()
        context.try_shutdown()


def test_truncated_log_replays_what_reads_back(log_path: Path, tmp_path: Path) -> None:
    data = log_path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    log = load_replay_log(cut)
    assert log.truncated and 0 < len(log.messages) < sum(1 for _ in read_messages(log_path))
    full = load_replay_log(log_path).messages
    assert log.messages == full[: len(log.messages)]


@pytest.mark.parametrize("problem", ["missing", "garbage", "topic", "rate"])
def test_bad_input_exits_2_with_one_line(problem: str, log_path: Path, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    path, extra = str(log_path), []
    if problem == "missing":
        path = str(tmp_path / "nope.mcap")
    elif problem == "garbage":
        (tmp_path / "garbage.mcap").write_bytes(b"\x00" * 100)
        path = str(tmp_path / "garbage.mcap")
    elif problem == "topic":
        extra = ["--topics", "/no_such_topic"]
    else:
        extra = ["--rate", "0"]
    assert ft_main(["replay", path, *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ft replay: ")
    assert {"missing": "no such file", "garbage": "not an MCAP file", "topic": "/no_such_topic",
            "rate": "--rate"}[problem] in err[0]


def test_load_replay_log_rejects_unknown_clock_mode(log_path: Path) -> None:
    with pytest.raises(ReplayError, match="--clock"):
        load_replay_log(log_path, None, "sometimes")
