"""A run read back from its MCAP log alone: per-step arrays, events and the scenario.

Both ``ft run`` (either runner) and ``ft report`` build summaries and figures from this, so a report
rebuilt from a log is identical to the one the run wrote.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from ft_bringup.bag.reader import ScanState, scan
from ft_bringup.bag.writer import EXTRA_METADATA_NAME
from ft_bringup.run_log import SCENARIO_KEY
from ft_msgs_py import topics as T
from ft_msgs_py.foreign import command_step
from ft_msgs_py.layouts import desired_layout, supervisor_layout
from ft_msgs_py.scenario import ScenarioError, validate_scenario


class RunLogError(ValueError):
    """The log is not a complete run of this project (one line naming the file and the problem)."""


@dataclass
class RunRecord:
    """Per-step arrays, row k = step k (time k dt).

    position/velocity [rad, rad/s]; effort [N m]: actuator torque applied over the interval before
    the step; command [N m]: the controller's command of the step; ee_pose: true (x, y, phi);
    mode: the supervisor's flat mode rows; desired: the planner's flat desired rows of each step.
    """

    path: Path
    scenario: dict[str, Any]
    dt_s: float
    time_s: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    command: np.ndarray
    ee_pose: np.ndarray
    mode: np.ndarray
    desired: np.ndarray
    events: list[dict[str, Any]] = field(default_factory=list)
    complete: bool = True
    run_info: dict[str, Any] = field(default_factory=dict)  # the RUN_END event (runner, wall_time_s), if logged

    @property
    def n(self) -> int:
        return self.position.shape[1]

    def mode_field(self, name: str) -> np.ndarray:
        s = supervisor_layout(self.n).slices()[name]
        return self.mode[:, s]

    def desired_field(self, name: str) -> np.ndarray:
        s = desired_layout(self.n).slices()[name]
        return self.desired[:, s]


def load_run(path: str | Path) -> RunRecord:
    """Read a run log; raises RunLogError with a one-line reason."""
    p = Path(path)
    if not p.is_file():
        raise RunLogError(f"{p}: no such file")
    state = ScanState(p)
    js: dict[int, JointState] = {}
    cmds: list[np.ndarray] = []  # commands without a step label (logs from before the label), in order
    cmd_by_step: dict[int, np.ndarray] = {}
    modes: dict[int, np.ndarray] = {}
    desired: dict[int, np.ndarray] = {}
    ee: dict[int, np.ndarray] = {}
    events: list[dict[str, Any]] = []
    wanted = {T.JOINT_STATES, T.COMMANDS, T.SUPERVISOR_MODE, T.DESIRED_STATE, T.EE_POSE, T.EVENTS}
    topic_of: dict[int, str | None] = {}
    try:
        for msg in scan(p, state):
            topic = topic_of.get(msg.channel_id)
            if topic is None and msg.channel_id not in topic_of:
                ch = state.channels.get(msg.channel_id)
                topic = ch.topic if ch is not None and ch.topic in wanted else None
                topic_of[msg.channel_id] = topic
            if topic is None:
                continue
            data = bytes(msg.data)
            if topic == T.JOINT_STATES:
                m = deserialize_message(data, JointState)
                js[int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec)] = m
            elif topic == T.COMMANDS:  # by the step in the label; a foreign one has none (ft_msgs_py.foreign)
                values = np.asarray(deserialize_message(data, Float64MultiArray).data, dtype=float)
                k = command_step(data)
                if k is None:
                    cmds.append(values)
                else:
                    cmd_by_step.setdefault(k, values)
            elif topic == T.SUPERVISOR_MODE:  # the first of a step, as the nodes take it
                row = np.asarray(deserialize_message(data, Float64MultiArray).data, dtype=float)
                modes.setdefault(int(row[0]), row)
            elif topic == T.DESIRED_STATE:
                row = np.asarray(deserialize_message(data, Float64MultiArray).data, dtype=float)
                desired.setdefault(int(row[0]), row)
            elif topic == T.EE_POSE:
                from geometry_msgs.msg import PoseStamped  # noqa: PLC0415

                from ft_msgs_py.convert import ee_pose_from_msg  # noqa: PLC0415

                pose = deserialize_message(data, PoseStamped)
                ee[int(pose.header.stamp.sec) * 1_000_000_000 + int(pose.header.stamp.nanosec)] = ee_pose_from_msg(pose)
            elif topic == T.EVENTS:
                import json  # noqa: PLC0415

                events.append(json.loads(deserialize_message(data, String).data))
    except Exception as exc:  # a corrupt record is reported, never a traceback
        raise RunLogError(f"{p}: cannot read the log ({type(exc).__name__}: {exc})") from None
    extra = state.metadata.get(EXTRA_METADATA_NAME, {})
    if SCENARIO_KEY not in extra:
        raise RunLogError(f"{p}: no scenario in the log's metadata ('{EXTRA_METADATA_NAME}' record)")
    try:
        scenario = validate_scenario(yaml.safe_load(extra[SCENARIO_KEY]), f"{p} (embedded scenario)")
    except ScenarioError as exc:
        raise RunLogError(str(exc)) from None
    if not js:
        raise RunLogError(f"{p}: no /joint_states messages")
    dt = scenario["run"]["dt_s"]
    dt_ns = int(round(dt * 1e9))
    steps = sorted(js)
    count = len(steps)
    if steps != [k * dt_ns for k in range(count)]:
        raise RunLogError(f"{p}: /joint_states stamps are not one per step from 0")
    n = len(js[steps[0]].position)
    pos = np.array([js[t].position for t in steps])
    vel = np.array([js[t].velocity for t in steps])
    eff = np.array([js[t].effort for t in steps])
    cmd = np.full((count, n), np.nan)
    for k, c in (cmd_by_step.items() if cmd_by_step else enumerate(cmds)):
        if 0 <= k < count and c.shape == (n,):
            cmd[k] = c
    mode_rows = np.full((count, supervisor_layout(n).size), np.nan)
    for k, row in modes.items():
        if 0 <= k < count:
            mode_rows[k] = row
    des_rows = np.full((count, desired_layout(n).size), np.nan)
    for k, row in desired.items():
        if 0 <= k < count:
            des_rows[k] = row
    ee_rows = np.array([ee.get(t, np.full(3, np.nan)) for t in steps])
    expected = int(round(scenario["run"]["duration_s"] / dt)) + 1
    return RunRecord(p, scenario, dt, np.arange(count) * dt, pos, vel, eff, cmd, ee_rows, mode_rows, des_rows,
                     events, complete=count == expected and state.has_footer,
                     run_info=next((e for e in events if e.get("event") == "RUN_END"), {}))
