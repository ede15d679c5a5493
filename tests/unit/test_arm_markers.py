"""The arm's markers (/ft/arm_markers): the hand-written CDR against rclpy, and the markers of real runs
read back with independent readers (rosbags, mcap_ros2) against the forward kinematics of both robots."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from visualization_msgs.msg import MarkerArray

from ft_bringup.direct_runner import simulate
from ft_msgs_py import marker_cdr as mc
from ft_msgs_py import topics as T
from ft_msgs_py.cdr import padding
from ft_robot_models.planar_kinematics import PlanarChain
from ft_scenario.scenario import load_scenario
from ft_sim.arm_view import HEALTH_RGBA, MARKER_NAMESPACES, frame_text


def _specs(rng: np.random.Generator) -> list[mc.MarkerSpec]:
    out = []
    for i, kind in enumerate((mc.LINE_LIST, mc.SPHERE_LIST, mc.LINE_STRIP, mc.TEXT_VIEW_FACING, mc.CUBE_LIST)):
        n = int(rng.integers(0, 7))
        out.append(mc.MarkerSpec(
            f"ns/{'x' * i}", i, kind, mc.DELETE if n == 0 and kind != mc.TEXT_VIEW_FACING else mc.ADD,
            tuple(rng.normal(size=3)), tuple(rng.uniform(0.01, 1, 3)), tuple(rng.uniform(0, 1, 4)),
            rng.normal(size=(n, 2 + i % 2)), rng.uniform(0, 1, (n if i % 2 else 0, 4)), "é" * i + "t = 1 s"))
    return out


@pytest.mark.parametrize("seed", range(6))
def test_marker_cdr_decodes_to_its_values_and_equals_rclpy_but_for_padding(seed: int) -> None:
    rng = np.random.default_rng(seed)
    specs = _specs(rng)
    stamp = int(rng.integers(0, 2**40))
    data = mc.encode_marker_array(specs, stamp, "world")
    msg = deserialize_message(data, MarkerArray)
    assert len(msg.markers) == len(specs)
    for m, s in zip(msg.markers, specs, strict=True):
        assert (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, m.header.frame_id) == (stamp, "world")
        assert (m.ns, m.id, m.type, m.action, m.text) == (s.ns, s.id, s.type, s.action, s.text)
        assert [m.pose.position.x, m.pose.position.y, m.pose.position.z] == list(s.position)
        assert m.pose.orientation.w == 1.0 and [m.scale.x, m.scale.y, m.scale.z] == list(s.scale)
        assert np.allclose([m.color.r, m.color.g, m.color.b, m.color.a], s.color, atol=1e-7)
        pts = np.array([[p.x, p.y, p.z] for p in m.points]).reshape(-1, 3)
        want = np.zeros((len(s.points), 3))
        want[:, :s.points.shape[1]] = s.points
        assert np.array_equal(pts, want)
        assert np.allclose(np.array([[c.r, c.g, c.b, c.a] for c in m.colors]).reshape(-1, 4), s.colors, atol=1e-7)
    ours = bytearray(data)
    theirs = bytearray(serialize_message(msg))[:len(ours)]
    assert len(serialize_message(msg)) >= len(ours)
    for a, b in padding(msg):  # rclpy leaves the alignment gaps uninitialized; ours are zero
        assert ours[a:b] == bytes(b - a)
        theirs[a:b] = bytes(b - a)
    assert ours == theirs


FAST_SERIAL = ["run.duration_s=1.2", "trajectory.duration_s=2.0", "faults.0.time_s=0.4",
               "detection.latency_s=0.05"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[dict, Path]]:
    out = {}
    fivebar = ["run.duration_s=5.4", "faults.1.time_s=5.25"]  # both failures, the second one short
    for name, sets in (("serial_paper_gain1", FAST_SERIAL), ("parallel_paper", fivebar)):
        scenario = load_scenario(name, sets)
        path = tmp_path_factory.mktemp(name) / "run.mcap"
        simulate(scenario, path)
        out[name] = (scenario, path)
    return out


def _rosbags_messages(path: Path) -> dict[str, dict[int, object]]:
    """topic -> {log time: message}, decoded by rosbags (no rclpy) from the schemas in the file."""
    from rosbags.highlevel import AnyReader  # noqa: PLC0415

    wanted = {T.ARM_MARKERS, T.JOINT_STATES, T.EE_POSE, T.FAULT_TRUTH, T.SUPERVISOR_MODE}
    out: dict[str, dict[int, object]] = {t: {} for t in wanted}
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic in wanted]
        for conn, t, raw in reader.messages(connections=conns):
            out[conn.topic][t] = reader.deserialize(raw, conn.msgtype)
    return out


def _points(marker: object) -> np.ndarray:
    return np.array([[p.x, p.y, p.z] for p in marker.points]).reshape(-1, 3)


@pytest.mark.parametrize("name", ["serial_paper_gain1", "parallel_paper"])
def test_logged_markers_match_the_forward_kinematics(runs: dict, name: str) -> None:
    scenario, path = runs[name]
    robot = scenario.robot
    msgs = _rosbags_messages(path)
    markers = msgs[T.ARM_MARKERS]
    dt_ns = round(scenario.run.dt_s * 1e9)
    period = round(1 / (30 * scenario.run.dt_s))
    steps = round(scenario.run.duration_s / scenario.run.dt_s)
    assert sorted(markers) == [k * dt_ns for k in range(0, steps + 1, period)]
    modes = {int(m.data[0]): np.asarray(m.data) for m in msgs[T.SUPERVISOR_MODE].values()}
    n = len(robot.joint_names)
    seen_health, seen_brake, trail = set(), 0, []
    for t, arr in sorted(markers.items()):
        k = t // dt_ns
        by_ns = {m.ns: m for m in arr.markers}
        assert list(by_ns) == list(MARKER_NAMESPACES)
        assert all(m.header.frame_id == "world" and m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == t
                   for m in arr.markers)
        q = np.asarray(msgs[T.JOINT_STATES][t].position)
        ee = msgs[T.EE_POSE][t].pose.position
        links = _points(by_ns["ft_arm/links"]).reshape(-1, 2, 3)
        joints = _points(by_ns["ft_arm/joints"])
        assert np.all(links[:, :, 2] == 0) and np.all(joints[:, 2] == 0)
        if robot.kind == "serial":
            expected = PlanarChain(robot.lengths_m).joint_positions(q)
            assert np.allclose(links[:, 0, :2], expected[:-1], atol=1e-12)
            assert np.allclose(links[:, 1, :2], expected[1:], atol=1e-12)
            assert np.allclose(joints[:, :2], expected[:-1], atol=1e-12)
        else:  # two 2R legs from A = (0, 0) and B = (base separation, 0) whose tips meet
            lengths, bx = robot.lengths_m, robot.base_separation_m
            for leg, (base, i) in enumerate((((0.0, 0.0), 0), ((bx, 0.0), 2))):
                a1, a12 = q[i], q[i] + q[i + 1]
                elbow = np.array(base) + lengths[i] * np.array([np.cos(a1), np.sin(a1)])
                tip = elbow + lengths[i + 1] * np.array([np.cos(a12), np.sin(a12)])
                assert np.allclose(links[2 * leg, 0, :2], base, atol=1e-12)
                assert np.allclose(links[2 * leg, 1, :2], elbow, atol=1e-12)
                assert np.allclose(links[2 * leg + 1, 1, :2], tip, atol=1e-12)
                assert np.allclose(joints[i:i + 2, :2], [base, elbow], atol=1e-12)
            assert np.allclose(links[1, 1, :2], links[3, 1, :2], atol=1e-6)  # the loop closes
        # the arm's tip is the true end-effector pose of /ft/ee_pose (no sensor noise here)
        tip_link = 3 if robot.kind == "serial" else 1  # the five-bar's end effector: leg 1's tip
        assert np.allclose(links[tip_link, 1, :2], [ee.x, ee.y], atol=1e-9)
        trail.append([ee.x, ee.y])
        path = _points(by_ns["ft_arm/ee_path"])
        if len(trail) >= 2:
            assert np.allclose(path[:, :2], trail, atol=1e-9)
        # joints coloured by the true actuator health of the step; halos at the brakes of mode k-1
        health = np.asarray(msgs[T.FAULT_TRUTH][t].data[1:1 + n]).astype(int)
        colours = np.array([[c.r, c.g, c.b, c.a] for c in by_ns["ft_arm/joints"].colors])
        assert np.allclose(colours, [HEALTH_RGBA[h] for h in health], atol=1e-6)
        seen_health |= set(health.tolist())
        mode_prev = modes.get(k - 1)
        brake = np.zeros(n, bool) if mode_prev is None else mode_prev[8:8 + n] > 0.5
        halos = by_ns["ft_arm/brakes"]
        if brake.any():
            assert np.allclose(_points(halos)[:, :2], joints[brake, :2], atol=1e-12)
            seen_brake += 1
        else:
            assert halos.action == mc.DELETE
        stage = 0 if mode_prev is None else int(mode_prev[1])
        assert by_ns["ft_arm/stage"].text == frame_text(k * scenario.run.dt_s, stage, robot.joint_names,
                                                        health.tolist(), brake.tolist())
    # the runs went through failures (the serial arm's also a brake and a lock): not a still arm
    assert {0, 2} <= seen_health
    if robot.kind == "serial":
        assert 3 in seen_health and seen_brake >= 1


def test_markers_decode_with_mcap_ros2(runs: dict) -> None:
    from mcap_ros2.reader import read_ros2_messages  # noqa: PLC0415

    _, path = runs["parallel_paper"]
    texts = [m.ros_msg.markers[-1].text for m in read_ros2_messages(str(path), topics=[T.ARM_MARKERS])]
    assert len(texts) == len(range(0, 5401, 33)) and texts[0].startswith("t = 0.000 s | stage: normal")
    assert any("leg2_phi2 failed" in t and "leg1_phi2 failed" in t for t in texts)
