"""A run read back from its MCAP log alone: per-step arrays, events and the scenario.

Both ``ft run`` (either runner) and ``ft report`` build summaries and figures from this, so a report
rebuilt from a log is identical to the one the run wrote.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ft_bringup import log_arrays as la
from ft_bringup.bag.fast_scan import scan_payloads
from ft_bringup.bag.writer import EXTRA_METADATA_NAME
from ft_bringup.run_log import SCENARIO_KEY
from ft_bringup.summary_inputs import ATTACHMENT_NAME, SummaryInputs, from_attachment
from ft_msgs_py import topics as T
from ft_msgs_py.foreign import STEP_DIGITS
from ft_msgs_py.layouts import desired_layout, supervisor_layout
from ft_scenario.model import Scenario
from ft_scenario.scenario import ScenarioError, validate_scenario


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
    scenario: Scenario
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
    damage: str | None = None  # what the log is missing (``log_damage``), None if nothing
    clock_count: int = -1  # /clock messages in the log (-1: not counted)
    #: what the summary needs beyond the messages (the log's attachment, or computed by the summary)
    summary_inputs: SummaryInputs | None = None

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
    """Read a run log; raises RunLogError with a one-line reason.

    One pass over the file (``bag.fast_scan``), then each per-step topic decoded by its fixed layout
    in a few numpy operations (``log_arrays``); about 20x faster than decoding message by message."""
    p = Path(path)
    if not p.is_file():
        raise RunLogError(f"{p}: no such file")
    try:
        scanned = scan_payloads(p)
    except (OSError, ValueError) as exc:
        raise RunLogError(f"{p}: cannot read the log ({type(exc).__name__}: {exc})") from None
    extra = scanned.metadata.get(EXTRA_METADATA_NAME, {})
    if SCENARIO_KEY not in extra:
        raise RunLogError(f"{p}: no scenario in the log's metadata ('{EXTRA_METADATA_NAME}' record)")
    try:
        embedded = yaml.safe_load(extra[SCENARIO_KEY])
        if not isinstance(embedded, dict):
            raise ScenarioError(f"{p} (embedded scenario): not a mapping (got {type(embedded).__name__})")
        scenario = validate_scenario(embedded, f"{p} (embedded scenario)")
    except ScenarioError as exc:
        raise RunLogError(str(exc)) from None
    except (yaml.YAMLError, ValueError, TypeError, RecursionError) as exc:
        raise RunLogError(f"{p}: the embedded scenario is damaged ({type(exc).__name__})") from None
    n = len(scenario.robot.joint_names)
    sup_size, des_size = supervisor_layout(n).size, desired_layout(n).size
    try:
        js = la.decode(scanned.by_topic(T.JOINT_STATES), la.walk_joint_state,
                       {"sec": 1, "nanosec": 1, "position": n, "velocity": n, "effort": n})
        cmds = la.decode(scanned.by_topic(T.COMMANDS), la.walk_float64_multiarray,
                         {"data": n, "step_digits": STEP_DIGITS})
        modes = la.decode(scanned.by_topic(T.SUPERVISOR_MODE), la.walk_float64_multiarray, {"data": sup_size})
        desired = la.decode(scanned.by_topic(T.DESIRED_STATE), la.walk_float64_multiarray, {"data": des_size})
        poses = la.decode(scanned.by_topic(T.EE_POSE), la.walk_pose_stamped,
                          {"sec": 1, "nanosec": 1, "position": 3, "orientation": 4})
        events = [json.loads(la.walk_string(m)) for m in scanned.by_topic(T.EVENTS)]
    except Exception as exc:  # a corrupt record is reported, never a traceback
        raise RunLogError(f"{p}: cannot read the log ({type(exc).__name__}: {exc})") from None
    if js.values["sec"].shape[0] == 0:
        raise RunLogError(f"{p}: no /joint_states messages")
    if np.any(js.counts["position"] != n) or np.any(js.counts["velocity"] != n) or np.any(js.counts["effort"] != n):
        raise RunLogError(f"{p}: /joint_states messages without {n} positions, velocities and efforts")
    dt = scenario.run.dt_s
    dt_ns = int(round(dt * 1e9))
    stamps = js.values["sec"][:, 0].astype(np.int64) * 1_000_000_000 + js.values["nanosec"][:, 0].astype(np.int64)
    order = _last_of_each(stamps)
    count = order.shape[0]
    if not np.array_equal(stamps[order], np.arange(count, dtype=np.int64) * dt_ns):
        raise RunLogError(f"{p}: /joint_states stamps are not one per step from 0")
    pos, vel, eff = (js.values[k][order] for k in ("position", "velocity", "effort"))
    cmd = _commands(cmds, n, count)
    mode_rows = _rows_by_step(modes, sup_size, count)
    des_rows = _rows_by_step(desired, des_size, count)
    ee_rows = np.full((count, 3), np.nan)
    if poses.values["sec"].shape[0]:
        pose_stamps = (poses.values["sec"][:, 0].astype(np.int64) * 1_000_000_000
                       + poses.values["nanosec"][:, 0].astype(np.int64))
        steps = pose_stamps // dt_ns
        keep = (pose_stamps % dt_ns == 0) & (steps >= 0) & (steps < count)
        o = poses.values["orientation"]
        pose = np.column_stack([poses.values["position"][:, :2], 2.0 * np.arctan2(o[:, 2], o[:, 3])])
        ee_rows[steps[keep]] = pose[keep]
    expected = scenario.num_steps + 1
    return RunRecord(p, scenario, dt, np.arange(count) * dt, pos, vel, eff, cmd, ee_rows, mode_rows, des_rows,
                     events, complete=count == expected and scanned.has_footer,
                     run_info=next((e for e in events if e.get("event") == "RUN_END"), {}),
                     damage=describe_damage(scanned, count, expected),
                     clock_count=len(scanned.by_topic(T.CLOCK)),
                     summary_inputs=from_attachment(scanned.attachments.get(ATTACHMENT_NAME)))


def _last_of_each(keys: np.ndarray) -> np.ndarray:
    """Indices that sort ``keys`` with one index per distinct key, the last message of each (as a dict
    filled in file order keeps it)."""
    rev = keys[::-1]
    _, first_in_rev = np.unique(rev, return_index=True)
    return (keys.shape[0] - 1 - first_in_rev).astype(np.int64)


def _first_of_each(keys: np.ndarray) -> np.ndarray:
    """Indices of the first occurrence of each distinct key, in key order."""
    return np.unique(keys, return_index=True)[1].astype(np.int64)


def _commands(cmds: la.Decoded, n: int, count: int) -> np.ndarray:
    """Commands by the step in their label (the first of a step, as the nodes take it); a log whose
    commands carry no step label (written before the label) gives them in log order."""
    cmd = np.full((count, n), np.nan)
    data = cmds.values["data"]
    ok = cmds.counts["data"] == n
    digits = cmds.values["step_digits"]
    labelled = (cmds.counts["step_digits"] == STEP_DIGITS) & np.all((digits >= 48) & (digits <= 57), axis=1)
    if np.any(labelled):
        idx = np.flatnonzero(labelled)
        steps = ((digits[idx] - 48).astype(np.int64) * 10 ** np.arange(STEP_DIGITS - 1, -1, -1)).sum(axis=1)
        first = _first_of_each(steps)
        idx, steps = idx[first], steps[first]
        keep = ok[idx] & (steps < count)
        cmd[steps[keep]] = data[idx[keep]]
        return cmd
    m = min(count, data.shape[0])
    cmd[:m][ok[:m]] = data[:m][ok[:m]]
    return cmd


def _rows_by_step(decoded: la.Decoded, size: int, count: int) -> np.ndarray:
    """Flat rows of a labelled layout placed at the step in their first value (the first of a step, as
    the nodes take it)."""
    rows = np.full((count, size), np.nan)
    data = decoded.values["data"]
    if data.shape[0] == 0:
        return rows
    good = (decoded.counts["data"] == size) & np.isfinite(data[:, 0])
    steps = np.where(good, data[:, 0], -1).astype(np.int64)
    keep = good & (steps >= 0) & (steps < count) & (steps == data[:, 0])
    idx = np.flatnonzero(keep)
    if idx.shape[0]:
        first = _first_of_each(steps[idx])
        rows[steps[idx][first]] = data[idx][first]
    return rows


def describe_damage(state: Any, steps: int, expected: int) -> str | None:
    """What a log is missing, in one line (None if it is whole): an unreadable tail, no footer, steps.
    ``state``: a scan result with ``truncated``, ``error`` and ``has_footer``."""
    parts = []
    if state.truncated or state.error:
        parts.append(f"unreadable from a record on ({state.error}); what follows it is lost")
    elif not state.has_footer:
        parts.append("no footer (its writer did not finish)")
    if steps < expected:
        parts.append(f"/joint_states of steps 0..{steps - 1} only: {expected - steps} of the run's {expected} "
                     f"steps missing")
    return "; ".join(parts) or None
