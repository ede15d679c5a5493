"""The graph's building blocks: lockstep joins, the contract, parameter files, process tools, and
every node process exiting 0 on SIGINT and SIGTERM."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from ft_bringup import graph_runner, process_tools
from ft_msgs_py import topics as T
from ft_msgs_py import wire
from ft_node_runtime import lockstep, node_common

# --- lockstep joins --------------------------------------------------------------------------


def test_step_buffer_consumes_each_step_once() -> None:
    buf: lockstep.StepBuffer[str] = lockstep.StepBuffer("x")
    assert buf.put(2, "b") and buf.put(1, "a")
    assert not buf.put(1, "again")  # held already
    assert buf.pop(1) == "a"
    assert not buf.put(0, "stale") and not buf.put(1, "stale")  # consumed steps are refused
    assert buf.has(2) and not buf.has(1)
    assert buf.pop(2) == "b" and len(buf) == 0


def test_counted_buffer_numbers_commands_in_arrival_order() -> None:
    buf: lockstep.CountedBuffer[int] = lockstep.CountedBuffer("cmd")
    assert [buf.put(v) for v in (10, 11, 12)] == [0, 1, 2]
    assert buf.pop(1) == 11
    assert not buf.has(0) and buf.has(2)
    with pytest.raises(KeyError):
        buf.pop(0)


def test_contract_matches_the_topic_table() -> None:
    nodes = list(lockstep.GRAPH_NODES)
    for info in T.TOPICS:
        assert info.name in lockstep.CONTRACT[info.publisher].publishes, info.name
        assert lockstep.subscribers_of(info.name, nodes) >= 1, info.name  # the recorder at least
    assert lockstep.expected_subscribers(T.JOINT_STATES, nodes) == 4  # controller, supervisor, planner, rec.
    assert lockstep.expected_subscribers(T.JOINT_STATES, lockstep.LOCKSTEP_NODES) == 3
    assert lockstep.expected_publishers(T.COMMANDS, nodes) == 1
    assert lockstep.expected_subscribers(T.CLOCK, nodes) == 0  # not awaited
    with pytest.raises(ValueError, match="graph_nodes"):
        lockstep.check_graph_nodes([T.SIMULATOR_NODE, T.CONTROLLER_NODE])
    with pytest.raises(ValueError, match="unknown"):
        lockstep.check_graph_nodes([*nodes, "ft_nobody"])


@pytest.mark.parametrize("name", ["serial_nominal", "serial_paper_gain1"])
def test_initial_mode_is_the_supervisors(name: str) -> None:
    from ft_scenario.scenario import load_scenario
    from ft_supervisor.supervisor_core import build_supervisor_core

    scenario = load_scenario(name, [])
    ours = scenario.initial_mode().to_array()
    theirs = build_supervisor_core(scenario).initial_mode().to_array()
    np.testing.assert_array_equal(ours, theirs)


def test_raw_float64_multiarray_decoding_matches_rclpy() -> None:
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import Float64MultiArray

    from ft_msgs_py import convert
    from ft_msgs_py.layouts import DesiredState
    from ft_msgs_py.samples import FaultTruth
    from ft_scenario.scenario import load_scenario

    scenario = load_scenario("serial_paper_gain1", [])
    n = len(scenario.robot.joint_names)
    z = np.zeros(n)
    desired = DesiredState(7, z + 0.1, z - 0.2, z + 1e-300, np.ones(n, bool), 0.007)
    messages = [
        convert.mode_to_msg(scenario.initial_mode()),  # 16 labelled dims, a NaN
        convert.desired_to_msg(desired),
        convert.truth_to_msg(FaultTruth(3, np.array([0, 2, 1, 0]))),
        convert.command_to_msg(np.array([1.5, -2.25, 3e9, -0.0])),  # no layout at all
        Float64MultiArray(),
    ]
    for msg in messages:
        cdr = serialize_message(msg)
        ours = wire.float64_multiarray_data(cdr)
        np.testing.assert_array_equal(ours, np.asarray(deserialize_message(cdr, Float64MultiArray).data))
        ours[:] = 0.0  # a writable copy, not a view of the bytes
    mode = convert.msg_to_mode(lockstep.ArrayMessage(wire.float64_multiarray_data(
        serialize_message(messages[0]))), n)
    np.testing.assert_array_equal(mode.to_array(), scenario.initial_mode().to_array())
    for bad in (b"", b"\x00\x01\x00\x00" + b"\xff" * 12, serialize_message(messages[3])[:-8]):
        with pytest.raises(ValueError, match="Float64MultiArray"):
            wire.float64_multiarray_data(bad)


# --- parameter files ------------------------------------------------------------------------------


@pytest.mark.parametrize("node", list(lockstep.GRAPH_NODES))
def test_shipped_parameter_files(node: str) -> None:
    data = graph_runner.params_template(node)
    params = data[node]["ros__parameters"]
    assert params["use_sim_time"] is True
    assert params["scenario_file"] == ""
    assert params["graph_nodes"] == list(lockstep.GRAPH_NODES)


def test_run_parameter_files(tmp_path: Path) -> None:
    nodes = list(lockstep.GRAPH_NODES)
    paths = graph_runner.write_params(tmp_path, tmp_path / "s.yaml", nodes, mcap_path=tmp_path / "run.mcap",
                                      timing_file=tmp_path / "t.json",
                                      overrides={T.SIMULATOR_NODE: {"peer_timeout_s": 0.25}})
    sim = yaml.safe_load(paths[T.SIMULATOR_NODE].read_text())[T.SIMULATOR_NODE]["ros__parameters"]
    assert sim["scenario_file"] == str(tmp_path / "s.yaml") and sim["peer_timeout_s"] == 0.25
    rec = yaml.safe_load(paths[T.RECORDER_NODE].read_text())[T.RECORDER_NODE]["ros__parameters"]
    assert rec["output_path"] == str(tmp_path / "run.mcap")
    assert set(yaml.safe_load(paths["all"].read_text())) == set(nodes)
    with pytest.raises(ValueError, match="mcap_path"):
        graph_runner.write_params(tmp_path, tmp_path / "s.yaml", nodes, mcap_path=None, timing_file=tmp_path)


@pytest.mark.graph
def test_every_declared_parameter_is_in_the_shipped_file(tmp_path: Path, domain_id: int) -> None:
    """Build the five nodes in one context from the run's files: no parameter is undocumented."""
    from ft_bringup.composed import build_nodes
    from ft_scenario.scenario import dump_scenario, load_scenario

    dump_scenario(load_scenario("serial_nominal", ["run.duration_s=0.01"]), tmp_path / "s.yaml")
    nodes = list(lockstep.GRAPH_NODES)
    paths = graph_runner.write_params(tmp_path, tmp_path / "s.yaml", nodes, mcap_path=tmp_path / "run.mcap",
                                      timing_file=tmp_path / "t.json")
    args = ["x", "--ros-args", "--params-file", str(paths["all"])]
    context = node_common.init_context(args, domain_id=domain_id)
    try:
        built = build_nodes(context, nodes)
        for node in built:
            declared = set(node._parameters) - {"use_sim_time", "start_type_description_service"}
            shipped = set(graph_runner.params_template(node.get_name())[node.get_name()]["ros__parameters"])
            assert declared <= shipped, (node.get_name(), declared - shipped)
            assert node.get_parameter("use_sim_time").value is True
        for node in built:
            node.close()
            node.destroy_node()
    finally:
        context.try_shutdown()


def _composed(tmp_path: Path, domain_id: int, intra_process: bool) -> tuple[Any, list[node_common.GraphNode]]:
    """The five nodes of a 10 ms run built in one context, as the composed process builds them."""
    from ft_bringup.composed import build_nodes
    from ft_scenario.scenario import dump_scenario, load_scenario

    dump_scenario(load_scenario("serial_nominal", ["run.duration_s=0.01"]), tmp_path / "s.yaml")
    nodes = list(lockstep.GRAPH_NODES)
    paths = graph_runner.write_params(tmp_path, tmp_path / "s.yaml", nodes, mcap_path=tmp_path / "run.mcap",
                                      timing_file=tmp_path / "t.json")
    context = node_common.init_context(["x", "--ros-args", "--params-file", str(paths["all"])], domain_id=domain_id)
    try:
        return context, build_nodes(context, nodes, intra_process=intra_process)
    except Exception:
        context.try_shutdown()
        raise


def _teardown(context: Any, built: list[node_common.GraphNode]) -> None:
    for node in built:
        node.close()
        node.destroy_node()
    context.try_shutdown()


@pytest.mark.graph
def test_composed_nodes_over_dds_share_one_clock_subscription(tmp_path: Path, domain_id: int) -> None:
    """Without the bus one TimeSource drives every node's clock: /clock has two subscriptions (that
    TimeSource and the recorder's), and each node's clock follows a published /clock."""
    from rosgraph_msgs.msg import Clock

    context, built = _composed(tmp_path, domain_id, intra_process=False)
    try:
        assert all(n.bus is None for n in built)
        executor = node_common.make_executor(context)
        for node in built:
            executor.add_node(node)
        assert built[0].count_subscribers(T.CLOCK) == 2
        pub = built[-1].create_publisher(Clock, "/clock", 10)
        stamp = Clock()
        stamp.clock.sec, stamp.clock.nanosec = 12, 345
        expected = 12 * 1_000_000_000 + 345

        def all_follow() -> bool:
            pub.publish(stamp)
            return all(n.get_clock().now().nanoseconds == expected for n in built)

        assert node_common.spin_until(executor, all_follow, 20.0), [n.get_clock().now() for n in built]
        executor.shutdown(timeout_sec=1.0)
    finally:
        _teardown(context, built)


@pytest.mark.graph
def test_composed_nodes_on_the_bus_have_no_dds_subscriptions_and_follow_the_simulators_clock(
        tmp_path: Path, domain_id: int) -> None:
    """Intra-process: the contract topics have no DDS subscription in the process (so nothing comes
    back twice), readiness counts the in-process ends, and /clock on the bus sets every node's clock."""
    import time

    context, built = _composed(tmp_path, domain_id, intra_process=True)
    try:
        bus = built[0].bus
        assert bus is not None and all(n.bus is bus for n in built)
        assert bus.topics == {t.name for t in T.TOPICS}
        for topic in bus.topics:
            assert built[0].count_subscribers(topic) == 0, topic
            assert bus.subscriber_count(topic) == lockstep.subscribers_of(topic, lockstep.GRAPH_NODES) + (
                1 if topic == T.CLOCK else 0), topic  # + the clock driver
        sim = next(n for n in built if n.get_name() == T.SIMULATOR_NODE)
        assert sim.pub_joints.get_subscription_count() == 4  # controller, supervisor, planner, recorder
        for node in built:
            assert node.readiness.unmet() == [], (node.get_name(), node.readiness.unmet())
        expected = 12 * 1_000_000_000 + 345
        sim.pub_clock.publish(sim.wire.clock(expected))
        assert all(n.get_clock().now().nanoseconds != expected for n in built)  # queued, not called
        assert bus.drain(time.monotonic() + 5.0) == 2  # the clocks and the recorder
        assert all(n.get_clock().now().nanoseconds == expected for n in built)
    finally:
        _teardown(context, built)


@pytest.mark.graph
def test_bus_publisher_copies_to_dds_only_for_an_outside_subscriber(tmp_path: Path, domain_id: int) -> None:
    """rclcpp's intra-process rule: the bus's publisher writes to DDS only while an outside
    subscription is matched, and that subscriber gets the same bytes as the in-process ones."""
    import time

    from sensor_msgs.msg import JointState

    from ft_msgs_py.samples import JointSample

    context, built = _composed(tmp_path, domain_id, intra_process=True)
    outside_ctx = node_common.init_context([], domain_id=domain_id)
    try:
        sim = next(n for n in built if n.get_name() == T.SIMULATOR_NODE)
        bus = sim.bus
        assert sim.pub_joints.outside == 0
        sample = JointSample(3, 0.003, np.arange(4.0), np.ones(4), np.zeros(4))
        data = sim.wire.joint_states(sample)
        sim.pub_joints.publish(data)  # nobody outside: the bus only
        got_local = []
        bus.subscribe(T.JOINT_STATES, got_local.append)
        outside = node_common.GraphNode("ft_outside_observer", context=outside_ctx)
        received: list[bytes] = []
        outside.create_subscription(JointState, T.JOINT_STATES, received.append, T.LOCKSTEP_QOS, raw=True)
        executor = node_common.make_executor(outside_ctx)
        executor.add_node(outside)
        assert node_common.spin_until(executor, lambda: sim.pub_joints.get_subscription_count() == 6, 20.0)
        assert sim.pub_joints.outside == 1
        sim.pub_joints.publish(data)
        assert node_common.spin_until(executor, lambda: len(received) >= 1, 20.0)
        bus.drain(time.monotonic() + 5.0)
        assert received == [data]  # the first publish, before the match, never went to DDS
        assert got_local == [data]  # in-process: once, not again over DDS
        executor.shutdown(timeout_sec=1.0)
        outside.destroy_node()
    finally:
        outside_ctx.try_shutdown()
        _teardown(context, built)


def test_local_bus_queues_in_order_and_wakes_an_idle_loop() -> None:
    """Callbacks run from ``drain`` in publish order (one publisher's callbacks may publish more),
    never inside ``deliver``; the wake future completes on the first message of an empty bus."""
    from ft_node_runtime.local_bus import LocalBus

    bus = LocalBus(["/a", "/b"])
    seen: list[tuple[str, bytes]] = []

    def on_a(data: bytes) -> None:
        seen.append(("a", data))
        bus.deliver("/b", data + b"!")

    bus.subscribe("/a", on_a)
    bus.subscribe("/b", lambda d: seen.append(("b", d)))
    wake = bus.wake_future()
    assert not wake.done()
    bus.deliver("/a", b"1")
    bus.deliver("/a", b"2")
    assert wake.done() and seen == [] and bus.pending() == 2
    assert bus.drain(float("inf")) == 4
    assert seen == [("a", b"1"), ("a", b"2"), ("b", b"1!"), ("b", b"2!")]
    assert bus.pending() == 0 and not bus.wake_future().done()
    assert bus.carries("/a") and not bus.carries("/nobody-listens")


# --- process tools --------------------------------------------------------------------------------

IGNORES_SIGINT = ("import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); "
                  "print('up', flush=True); time.sleep(60)")


def test_stop_escalates_from_sigint_to_sigterm() -> None:
    p = process_tools.start_process("stubborn", [sys.executable, "-c", IGNORES_SIGINT])
    try:
        deadline_ok = p.wait_for_line("up")
        assert deadline_ok
        rc = process_tools.stop_process(p, timeout_s=0.5)
    finally:
        if p.running():
            process_tools.stop_process(p, timeout_s=0.1)
    assert rc == -signal.SIGTERM
    assert not p.running()


HANGS_IN_TEARDOWN = ("import time\n"
                     "from ft_node_runtime import node_common\n"
                     "w = node_common.TeardownWatchdog('stuck')\n"
                     "w.phase = 'destroy_node'\n"
                     "w.arm(0.5)\n"
                     "time.sleep(30)\n")
HANGS_AFTER_A_SIGNAL = ("import threading\n"
                        "from ft_node_runtime import node_common\n"
                        "stop = node_common.StopRequest().install()\n"
                        "w = node_common.TeardownWatchdog('stuck')\n"
                        "w.code = 0\n"
                        "assert w.arm_on_signals(0.5)\n"
                        "print('up', flush=True)\n"
                        "threading.Event().wait()\n")  # blocked: the stop flag is never looked at


def test_teardown_watchdog_ends_a_hung_teardown_with_its_code() -> None:
    proc = subprocess.run([sys.executable, "-c", HANGS_IN_TEARDOWN], capture_output=True, text=True,
                          timeout=20)
    assert proc.returncode == 0
    assert "stopping took more than 0.5 s (hung in destroy_node); forcing exit with code 0" in proc.stderr
    assert 'File "<string>", line 6 in <module>' in proc.stderr  # where the main thread hangs


# A C call that blocks while holding the GIL (what Fast DDS's participant teardown did in a planner:
# rcl_node_fini -> DomainParticipant::set_listener, waiting for a callback that waits for the GIL):
# libc sleep() through ctypes.PyDLL keeps the GIL, so the Python watchdog thread never runs.
HOLDS_THE_GIL_IN_TEARDOWN = ("import ctypes\n"
                             "from ft_node_runtime import node_common\n"
                             "w = node_common.TeardownWatchdog('stuck')\n"
                             "w.phase = 'destroy_node'\n"
                             "w.arm(0.5)\n"
                             "w.code = 3\n"
                             "ctypes.PyDLL(None).sleep(30)\n")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="POSIX timers through glibc")
def test_teardown_watchdog_ends_a_teardown_that_holds_the_gil() -> None:
    proc = subprocess.run([sys.executable, "-c", HOLDS_THE_GIL_IN_TEARDOWN], capture_output=True, text=True,
                          timeout=25)
    assert proc.returncode == 3, proc.stderr  # the code set after arming, not a death by signal
    assert "stopping took more than" not in proc.stderr  # the Python thread never got the GIL
    assert "Timeout (0:00:0" in proc.stderr  # faulthandler's dump, about 0.5 s after the deadline
    assert 'File "<string>", line 7 in <module>' in proc.stderr  # where the main thread holds the GIL


def test_teardown_watchdog_done_disarms_the_native_exit() -> None:
    proc = subprocess.run([sys.executable, "-c", "import time\nfrom ft_node_runtime import node_common\n"
                           "w = node_common.TeardownWatchdog('quick')\nw.arm(0.2)\nw.code = 4\nw.done()\n"
                           "time.sleep(2.0)\nprint('still here', flush=True)\n"],
                          capture_output=True, text=True, timeout=25)
    assert proc.returncode == 0 and "still here" in proc.stdout, proc.stderr
    assert "Timeout" not in proc.stderr


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_teardown_watchdog_is_armed_by_a_signal_the_blocked_loop_never_sees(sig: int) -> None:
    p = process_tools.start_process("blocked", [sys.executable, "-c", HANGS_AFTER_A_SIGNAL])
    try:
        assert p.wait_for_line("up")
        p.popen.send_signal(sig)
        rc = p.wait(timeout_s=15)  # the exit and the last lines: output() is read right after
    finally:
        if p.running():
            process_tools.stop_process(p, timeout_s=0.1)
    assert rc == 0
    assert "stopping took more than 0.5 s (hung in loop)" in p.output()


def test_graph_env_is_isolated() -> None:
    env = process_tools.graph_env(42, base={"ROS_LOCALHOST_ONLY": "1", "PATH": "/bin"})
    assert env["ROS_DOMAIN_ID"] == "42" and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"].endswith("loopback.xml")
    assert "ROS_LOCALHOST_ONLY" not in env and env["PATH"] == "/bin"
    with pytest.raises(ValueError, match="domain_id"):
        process_tools.graph_env(300)



# --- node processes: clean exit on signals -------------------------------------------------------


@pytest.fixture
def node_files(tmp_path: Path) -> dict[str, Path]:
    from ft_scenario.scenario import dump_scenario, load_scenario

    dump_scenario(load_scenario("serial_nominal", ["run.duration_s=0.05"]), tmp_path / "s.yaml")
    return graph_runner.write_params(tmp_path / "params", tmp_path / "s.yaml", list(lockstep.GRAPH_NODES),
                                     mcap_path=tmp_path / "run.mcap", timing_file=tmp_path / "t.json")


@pytest.mark.graph
@pytest.mark.parametrize(("node", "sig"), [
    (T.SIMULATOR_NODE, signal.SIGINT),
    (T.CONTROLLER_NODE, signal.SIGTERM),
    (T.SUPERVISOR_NODE, signal.SIGINT),
    (T.PLANNER_NODE, signal.SIGTERM),
    (T.RECORDER_NODE, signal.SIGTERM),
])
def test_node_exits_zero_on_signal(node: str, sig: int, node_files: dict[str, Path], graph_api: Any,
                                   domain_id: int) -> None:
    """Alone, each node waits for its peers; SIGINT/SIGTERM ends it with 0 (the recorder's file is
    finalized)."""
    observer = graph_api.Observer(domain_id)
    argv = process_tools.python_module_argv(graph_runner.NODE_MODULES[node], "--ros-args", "--params-file",
                                            str(node_files[node]))
    p = process_tools.start_process(node, argv, env=process_tools.graph_env(domain_id))
    try:
        up = observer.spin_until(lambda: node in observer.node.get_node_names() or not p.running(), 60.0)
        assert up and p.running(), p.output()
        p.popen.send_signal(sig)
        rc = p.popen.wait(timeout=20.0)
    finally:
        observer.close()
        process_tools.stop_process(p, timeout_s=5.0)
    assert rc == 0, p.output()
    if node == T.RECORDER_NODE:
        from ft_bringup.bag import bag_info

        assert bag_info(node_files["all"].parent.parent / "run.mcap") is not None


@pytest.mark.graph
def test_node_with_a_bad_parameter_says_which(tmp_path: Path, domain_id: int) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({T.PLANNER_NODE: {"ros__parameters": {"scenario_file": ""}}}))
    out = subprocess.run(process_tools.python_module_argv(graph_runner.NODE_MODULES[T.PLANNER_NODE],
                                                          "--ros-args", "--params-file", str(bad)),
                         capture_output=True, text=True, timeout=60,
                         env=process_tools.graph_env(domain_id))
    assert out.returncode == node_common.EXIT_ERROR
    assert "scenario_file" in out.stderr


@pytest.mark.graph
def test_bare_round_trips_run(domain_id: int) -> None:
    from ft_bringup.bench import bare_round_trips

    wall = bare_round_trips(200, domain_id=domain_id)
    assert 0.0 < wall < 60.0


def test_bus_records_are_found_only_for_the_same_bytes_object() -> None:
    """A record kept with a message is what the bus's subscribers of that very bytes object read;
    bytes taken from DDS (a new object per subscription, even with equal content) are decoded again."""
    from ft_node_runtime.local_bus import LocalBus

    bus = LocalBus(["/test/topic", "/test/other"])
    cdr = bytes(range(16))
    record = np.arange(3.0)
    assert bus.record_of("/test/topic", cdr) is None
    assert bus.keep_record("/test/topic", cdr, record) is record
    assert bus.record_of("/test/topic", cdr) is record
    assert bus.record_of("/test/topic", bytes(bytearray(cdr))) is None  # equal bytes, another message
    assert bus.record_of("/test/other", cdr) is None
    assert record.flags.writeable  # not checked unless asked (below)


def test_read_only_records_make_a_change_to_a_shared_record_raise() -> None:
    """``read_only_records``: the arrays of a kept record become read-only, so a node that changed
    what it published, or what it received, would raise instead of changing what the others read."""
    from ft_msgs_py.samples import JointSample
    from ft_node_runtime.local_bus import LocalBus

    bus = LocalBus(["/joint_states", "/commands"], read_only_records=True)
    sample = JointSample(2, 0.002, np.arange(4.0), np.ones(4), np.zeros(4))
    bus.keep_record("/joint_states", b"s", sample)
    tau = np.ones(4)
    bus.keep_record("/commands", b"c", tau)
    for array in (sample.position, sample.velocity, sample.effort, tau):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 5.0
    assert sample.position[0] == 0.0 and tau[0] == 1.0


@pytest.mark.graph
def test_in_process_subscribers_read_the_published_record(tmp_path: Path, domain_id: int) -> None:
    """Composed: a node's subscribers in the process take the record the publisher serialized
    (rclcpp's intra-process rule: the message object, not its bytes); bytes published without one
    are decoded, once for all the subscribers."""
    import time

    from ft_msgs_py.samples import JointSample

    context, built = _composed(tmp_path, domain_id, intra_process=True)
    try:
        by_name = {n.get_name(): n for n in built}
        sim, sup = by_name[T.SIMULATOR_NODE], by_name[T.SUPERVISOR_NODE]
        sample = JointSample(0, 0.0, np.arange(4.0), np.ones(4), np.zeros(4))
        sim.publish_record(sim.pub_joints, sim.wire.joint_states(sample), sample)
        sim.bus.drain(time.monotonic() + 5.0)
        assert sup.samples.has(0)  # the supervisor waits for truth 0: the sample is still held
        assert sup.samples.pop(0) is sample
        plain = JointSample(1, 0.001, np.arange(4.0) + 1.0, np.ones(4), np.zeros(4))
        raw = sim.wire.joint_states(plain)
        sim.pub_joints.publish(raw)  # no record: decoded from the bytes
        sim.bus.drain(time.monotonic() + 5.0)
        decoded = sup.samples.pop(1)
        assert decoded is not plain and decoded is sim.bus.record_of(T.JOINT_STATES, raw)
        np.testing.assert_array_equal(decoded.position, plain.position)
    finally:
        _teardown(context, built)


@pytest.mark.graph
def test_composed_process_has_a_help_and_refuses_unknown_flags() -> None:
    from ft_bringup import composed

    help_out = subprocess.run(process_tools.python_module_argv("ft_bringup.composed", "--help"),
                              capture_output=True, text=True, timeout=60)
    assert help_out.returncode == 0 and composed.READ_ONLY_RECORDS_FLAG in help_out.stdout
    bad = subprocess.run(process_tools.python_module_argv("ft_bringup.composed", "--bogus", "--ros-args"),
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == node_common.EXIT_ERROR and "unknown option(s) --bogus" in bad.stderr
