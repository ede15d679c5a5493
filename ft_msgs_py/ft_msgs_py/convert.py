"""Records <-> ROS 2 messages. The nodes and the direct runner's recorder use only these.

Times: ROS stamps carry sim time t_k = k * dt. Float64MultiArray layouts are in ``layouts``.

Reused messages: the per-step builders (``clock_msg``, ``sample_to_joint_state``, ``truth_to_msg``,
``ee_pose_msg``, ``command_to_msg``, ``mode_to_msg``, ``desired_to_msg``) return one message object per
builder (and per joint count) and thread, built once with its constant parts (labelled layout,
frame id) and refilled on every call. Publish or serialize the message before the next call of the
same builder in the same thread (the nodes publish at once, the direct runner serializes at once);
do not keep or mutate it. ``time_msg``, ``event_msg`` and ``diagnostics_msg`` return new objects.
"""

from __future__ import annotations

import json
import math
import threading
from collections.abc import Callable, Mapping, Sequence
from functools import cache
from typing import Any, TypeVar

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from ft_msgs_py.codes import ActuatorHealth, Event, Stage
from ft_msgs_py.layouts import DesiredState, Layout, SupervisorOutput, desired_layout, supervisor_layout
from ft_msgs_py.samples import FaultTruth, JointSample

WORLD_FRAME = "world"

_M = TypeVar("_M")
_templates = threading.local()  # per thread: builder key -> the reused message


def _template(key: Any, factory: Callable[[], _M]) -> _M:
    """The reused message of ``key`` in this thread, built by ``factory`` on first use."""
    cache: dict[Any, Any] = _templates.__dict__
    msg = cache.get(key)
    if msg is None:
        msg = cache[key] = factory()
    return msg


def _set_stamp(stamp: Time, time_ns: int) -> None:
    stamp.sec, stamp.nanosec = divmod(int(time_ns), 1_000_000_000)


def time_msg(time_ns: int) -> Time:
    return Time(sec=int(time_ns // 1_000_000_000), nanosec=int(time_ns % 1_000_000_000))


def stamp_ns(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def step_time_ns(step: int, dt_s: float) -> int:
    """Sim time of ``step`` in integer nanoseconds (exact for dt a whole number of ns)."""
    return int(step) * int(round(dt_s * 1e9))


def clock_msg(time_ns: int) -> Clock:
    """The /clock message (reused, see the module docstring)."""
    msg = _template("clock", Clock)
    _set_stamp(msg.clock, time_ns)
    return msg


# --- /joint_states ----------------------------------------------------------------------------
def sample_to_joint_state(sample: JointSample, joint_names: Sequence[str], dt_s: float) -> JointState:
    """The /joint_states message of ``sample`` (reused, see the module docstring)."""
    msg = _template("joint_state", JointState)
    _set_stamp(msg.header.stamp, step_time_ns(sample.step, dt_s))
    msg.name = list(joint_names)
    msg.position = sample.position.tolist()
    msg.velocity = sample.velocity.tolist()
    msg.effort = sample.effort.tolist()
    return msg


# --- labelled Float64MultiArray ---------------------------------------------------------------
def _labelled_msg(layout: Layout) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=name, size=size, stride=size) for name, size in layout.fields]
    msg.layout.data_offset = 0
    return msg


def _labelled(kind: str, n: int, layout_of: Callable[[int], Layout], data: np.ndarray) -> Float64MultiArray:
    """The reused message of ``kind`` for ``n`` joints (its layout built once) filled with ``data``."""
    msg = _template((kind, n), lambda: _labelled_msg(layout_of(n)))
    msg.data = np.asarray(data, dtype=float).tolist()
    return msg


def mode_to_msg(mode: SupervisorOutput) -> Float64MultiArray:
    """/ft/supervisor/mode (reused, see the module docstring)."""
    return _labelled("mode", mode.failed.shape[0], supervisor_layout, mode.to_array())


def msg_to_mode(msg: Float64MultiArray, n: int) -> SupervisorOutput:
    return SupervisorOutput.from_array(np.asarray(msg.data, dtype=float), n)


def desired_to_msg(desired: DesiredState) -> Float64MultiArray:
    """/ft/desired_state (reused, see the module docstring)."""
    return _labelled("desired", desired.position.shape[0], desired_layout, desired.to_array())


def msg_to_desired(msg: Float64MultiArray, n: int) -> DesiredState:
    return DesiredState.from_array(np.asarray(msg.data, dtype=float), n)


@cache
def truth_layout(n: int) -> Layout:
    return Layout((("step", 1), ("health", n)))


def truth_data(truth: FaultTruth) -> np.ndarray:
    """The data of /ft/fault_truth: [step, health...] as floats (``truth_layout``)."""
    out = np.empty(truth.health.shape[0] + 1)
    out[0] = truth.step
    out[1:] = truth.health
    return out


def truth_to_msg(truth: FaultTruth) -> Float64MultiArray:
    """/ft/fault_truth (reused, see the module docstring)."""
    return _labelled("truth", truth.health.shape[0], truth_layout, truth_data(truth))


def msg_to_truth(msg: Float64MultiArray, n: int) -> FaultTruth:
    data = np.asarray(msg.data, dtype=float)
    truth_layout(n).check(data, "/ft/fault_truth")
    return FaultTruth(step=int(data[0]), health=data[1:].astype(int))


# --- /effort_controller/commands --------------------------------------------------------------
def command_to_msg(tau: np.ndarray, step: int | None = None) -> Float64MultiArray:
    """Plain data in joint order, as ros2_control's JointGroupEffortController takes it; with ``step``
    one layout dimension (label ``step=NNNNNNNNNN``, size = stride = n: ``ft_msgs_py.foreign``), the
    graph's own stamp; without, no layout (what an outside publisher sends).

    Reused, see the module docstring."""
    msg = _template("command", Float64MultiArray)
    msg.data = np.asarray(tau, dtype=float).tolist()
    if step is None:
        msg.layout.dim = []
    else:
        from ft_msgs_py.foreign import step_label  # noqa: PLC0415

        n = len(msg.data)
        msg.layout.dim = [MultiArrayDimension(label=step_label(step), size=n, stride=n)]
    return msg


def msg_to_command(msg: Float64MultiArray, n: int) -> np.ndarray:
    """The command as an array; a wrong length gives NaNs so that the simulator's guard rejects it."""
    data = np.asarray(msg.data, dtype=float)
    if data.shape != (n,):
        return np.full(n, np.nan)
    return data


# --- end-effector pose -----------------------------------------------------------------------
def _world_pose() -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = WORLD_FRAME
    return msg


def ee_pose_msg(pose: np.ndarray, time_ns: int) -> PoseStamped:
    """(x, y, phi) in the world frame as a PoseStamped (rotation phi about z); reused, see the module
    docstring."""
    msg = _template("ee_pose", _world_pose)
    _set_stamp(msg.header.stamp, time_ns)
    msg.pose.position.x, msg.pose.position.y, msg.pose.orientation.z, msg.pose.orientation.w = ee_pose_values(pose)
    return msg


def ee_pose_values(pose: np.ndarray) -> tuple[float, float, float, float]:
    """(position.x, position.y, orientation.z, orientation.w) of the PoseStamped of (x, y, phi)."""
    x, y, phi = pose.tolist() if isinstance(pose, np.ndarray) else map(float, pose)
    return x, y, math.sin(phi / 2.0), math.cos(phi / 2.0)


def ee_pose_from_msg(msg: PoseStamped) -> np.ndarray:
    o = msg.pose.orientation
    return np.array([msg.pose.position.x, msg.pose.position.y, 2.0 * np.arctan2(o.z, o.w)])


# --- events and diagnostics --------------------------------------------------------------------
def event_msg(event: dict) -> String:
    """One event as compact JSON: {"step", "time_s", "event", ... free fields}."""
    return String(data=json.dumps(event, sort_keys=True))


def run_end_event(step: int, dt_s: float, runner: str, wall_time_s: float) -> dict:
    """The RUN_END event both runners log after the last step (``ft report`` takes the wall time from it)."""
    return {"step": int(step), "time_s": round(step * dt_s, 9), "event": Event.RUN_END.name, "source": "simulator",
            "runner": runner, "wall_time_s": float(wall_time_s)}


def msg_to_event(msg: String) -> dict:
    return json.loads(msg.data)


_HEALTH_LEVEL = {
    ActuatorHealth.HEALTHY: DiagnosticStatus.OK,
    ActuatorHealth.PARTIAL: DiagnosticStatus.WARN,
    ActuatorHealth.FAILED: DiagnosticStatus.ERROR,
    ActuatorHealth.LOCKED: DiagnosticStatus.ERROR,
}


def diagnostics_msg(
    time_ns: int,
    joint_names: Sequence[str],
    health: Sequence[int],
    stage: Stage,
    hardware_id: str = "ft_manipulator",
    source: str = "ft_supervisor",
    detail: str = "",
    values: Mapping[str, str] | None = None,
) -> DiagnosticArray:
    """Per-joint actuator health (one status each, named '<source>: actuator <joint>') and the stage,
    with ``values`` as extra key/values of the stage status (e.g. the active set and its condition)."""
    msg = DiagnosticArray()
    msg.header.stamp = time_msg(time_ns)
    statuses = []
    for name, h in zip(joint_names, health, strict=True):
        code = ActuatorHealth(int(h))
        statuses.append(
            DiagnosticStatus(
                level=_HEALTH_LEVEL[code],
                name=f"{source}: actuator {name}",
                message=code.name.lower(),
                hardware_id=hardware_id,
                values=[KeyValue(key="joint", value=name), KeyValue(key="health", value=code.name)],
            )
        )
    stage_level = DiagnosticStatus.OK if stage in (Stage.NORMAL,) else DiagnosticStatus.WARN
    if stage == Stage.SAFE_STOP:
        stage_level = DiagnosticStatus.ERROR
    statuses.append(
        DiagnosticStatus(
            level=stage_level,
            name=f"{source}: recovery stage",
            message=detail or stage.name.lower(),
            hardware_id=hardware_id,
            values=[KeyValue(key="stage", value=stage.name),
                    KeyValue(key="stage_code", value=str(int(stage)))]
            + [KeyValue(key=str(k), value=str(v)) for k, v in (values or {}).items()],
        )
    )
    msg.status = statuses
    return msg
