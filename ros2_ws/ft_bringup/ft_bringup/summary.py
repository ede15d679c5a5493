"""The recovery summary of a run (``summary.json``), computed from its log (``RunRecord``).

Definitions (positions are the end effector's (x, y) in the world frame [m]):

- ``stages``: the first full failure's failure / detected / emergency_end / recovery_end times [s sim];
  ``failures``: every detected failure, full or partial (a compensated partial failure goes through
  the same stages), with its kind, estimated effectiveness (partial) and its score against the truth
  (``ft_bringup.detection_scores``: true joint and onset, ``detection_latency_s`` = detected minus
  true onset, ``isolation_correct``, ``false_alarm``). ``true_failures``: every true failure and its
  first detection (null if missed); ``false_alarms``: how many detections had no failure behind them
  (``false_alarm_detections`` lists them; the supervisor acted on each as on a real one). A detection
  after the run's first safe stop (the plant braked and held: the simulator's own guard stopped it, and
  the supervisor, not told, read the standstill) is neither: ``after_safe_stop`` is true in its entry.
  A cycle that a later detection restarts before its recovery ends is ``superseded`` (that key is
  true in its entry, absent otherwise): its recovery_end stays null and the later cycle's recovery
  covers it.
- reference path time tau(t): t before the first failure; during a failure's stages I to III the
  failure point's path time (``failure_point``: the robot should be back at A') or the original clock
  (``rejoin``, ``track``); after its recovery t - offset (the delay the recovery put into the path).
- ``peak_ee_deviation_m``: max |p(t) - path(tau(t))| from the first failure on (whole run if none).
- ``internal_shock_nm``: per joint, the peak |effort(t) - effort_nominal(t)| over stages I and II of
  every failure, for joints whose actuator is healthy; effort_nominal is the same scenario run without
  faults (None for failed joints; all None without failures).
- The path at tau and the fault-free twin come from the log when it carries them
  (``summary_inputs``), else they are computed (planner, ``twin_cache``): the same numbers.
- ``ee_rms_error_after_recovery_m``: RMS of |p - path(tau)| after the last cycle's recovery (whole run
  if no failure; null if the last cycle never recovered).
- ``final_ee_error_m``: |p(T) - path(tau(T))| at the end of the run (the path's end point when the run
  lasts the whole path).
- A measure that has no finite value (e.g. the RMS after a recovery that never happened) is null.
- ``recovery``: per failure the task, the (stretched) recovery duration and any repositioning;
  the torque limits and the peak commands (``recovery_summary``).
- ``success``: no safe stop, all values finite, the last cycle recovered, both errors within the
  scenario's ``success`` bounds.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ft_bringup import summary_inputs
from ft_bringup.detection_scores import score
from ft_bringup.recovery_summary import recovery_summary
from ft_bringup.run_integrity import integrity_summary
from ft_bringup.run_record import RunRecord
from ft_bringup.summary_inputs import SummaryInputs


def failure_timeline(rec: RunRecord) -> list[dict[str, Any]]:
    """One dict per detected failure (full, or partial and compensated): joint, kind, step and time of
    each stage boundary."""
    out: list[dict[str, Any]] = []
    for ev in rec.events:
        name = ev.get("event")
        if name == "FAILURE_DETECTED":
            out.append({"joint": ev["joint"], "failure": ev["failure_time_s"], "detected": ev["time_s"],
                        "emergency_end": None, "recovery_end": None, "failure_step": ev["failure_step"],
                        "detected_step": ev["step"], "kind": ev.get("kind", "full"),
                        "effectiveness_estimated": ev.get("effectiveness")})
        elif name == "EMERGENCY_END" and out:
            out[-1]["emergency_end"] = ev["time_s"]
        elif name == "RECOVERY_END" and out:
            out[-1]["recovery_end"] = ev["time_s"]
            out[-1]["recovery_end_step"] = ev["step"]
    steps = rec.time_s.shape[0]
    for f in out:
        # the target and the offset as the recovery used them (a repositioning or a stretched recovery
        # changes them after the detection)
        k = f.get("recovery_end_step", f["detected_step"])
        if 0 <= k < steps:
            f["target_path_time_s"] = float(rec.mode_field("target_path_time_s")[k, 0])
            f["path_time_offset_s"] = float(rec.mode_field("path_time_offset_s")[k, 0])
    return out


def superseded(timeline: list[dict[str, Any]]) -> list[bool]:
    """Per cycle: did a later detection restart it before its recovery ended?"""
    return [f["recovery_end"] is None and i < len(timeline) - 1 for i, f in enumerate(timeline)]


def reference_path_time(rec: RunRecord, timeline: list[dict[str, Any]]) -> np.ndarray:
    t = rec.time_s
    tau = t.copy()
    strategy = rec.scenario.recovery.strategy
    offset_prev = 0.0
    for f in timeline:
        t_f = f["failure"]
        t_r = f["recovery_end"] if f["recovery_end"] is not None else np.inf
        during = (t >= t_f) & (t < t_r)
        on_clock = strategy in ("rejoin", "track")  # the path point the strategy heads for moves on
        tau[during] = t[during] - offset_prev if on_clock else f["target_path_time_s"]
        after = t >= t_r
        tau[after] = t[after] - f["path_time_offset_s"]
        offset_prev = f["path_time_offset_s"]
    return np.minimum(tau, rec.scenario.trajectory.duration_s)


def reference_path(rec: RunRecord, tau: np.ndarray) -> np.ndarray:
    """Path pose at each path time: the log's (``summary_inputs``) if it holds these times, else the
    planner's, each distinct time computed once (a held or stopped reference repeats one time)."""
    if rec.summary_inputs is not None and rec.summary_inputs.for_scenario(rec.scenario):
        ref = rec.summary_inputs.reference_path(tau)
        if ref is not None:
            return ref
    times, where = np.unique(tau, return_inverse=True)
    return summary_inputs.path_poses(rec.scenario, times, summary_inputs.planned_poses(rec))[where.reshape(-1)]


def summary_inputs_of(rec: RunRecord) -> SummaryInputs:
    """What the summary of ``rec`` needs beyond its messages (``summary_inputs``): the path at its
    path times, the fault-free twin over its failures' stages I and II. Computed (planner, twin)."""
    timeline = failure_timeline(rec)
    return summary_inputs.compute(rec, timeline, reference_path_time(rec, timeline))


def _inputs(rec: RunRecord, timeline: list[dict[str, Any]], tau: np.ndarray) -> SummaryInputs:
    """``rec.summary_inputs`` (from its log) if they cover this run (its scenario, path times and shock
    window), else computed; kept in the record."""
    got = rec.summary_inputs
    if got is not None and got.for_scenario(rec.scenario) and got.reference_path(tau) is not None:
        if not timeline:
            return got
        rows = min(got.twin_rows, rec.effort.shape[0])
        if got.twin_effort_at(np.flatnonzero(summary_inputs.shock_window(rec.time_s, timeline, rows))) is not None:
            return got
    rec.summary_inputs = summary_inputs.compute(rec, timeline, tau)
    return rec.summary_inputs


def _round(x: float | None, nd: int = 9) -> float | None:
    """Rounded for summary.json; None where there is no finite value (JSON has no NaN)."""
    if x is None or not np.isfinite(x):
        return None
    return round(float(x), nd)


def compute_summary(rec: RunRecord, wall_time_s: float | None = None, runner: str = "direct") -> dict[str, Any]:
    s = rec.scenario
    names = s.robot.joint_names
    timeline = failure_timeline(rec)
    tau = reference_path_time(rec, timeline)
    inputs = _inputs(rec, timeline, tau)
    ref = inputs.reference_path(tau)
    err = np.linalg.norm(rec.ee_pose[:, :2] - ref[:, :2], axis=1)
    t = rec.time_s
    first_fail = timeline[0]["failure"] if timeline else 0.0
    # every cycle but the last without a recovery end was superseded (restarted by the next detection)
    last_rec = timeline[-1]["recovery_end"] if timeline else None
    peak = float(np.nanmax(err[t >= first_fail])) if np.any(t >= first_fail) else float("nan")
    after = t >= last_rec if last_rec is not None else (t >= 0 if not timeline else np.zeros_like(t, bool))
    rms = float(np.sqrt(np.nanmean(err[after] ** 2))) if np.any(after) else float("nan")
    final = float(err[-1])
    shock: dict[str, float | None] = {j: None for j in names}
    if timeline:
        window = np.flatnonzero(summary_inputs.shock_window(t, timeline, min(inputs.twin_rows, rec.effort.shape[0])))
        dev = np.abs(rec.effort[window] - inputs.twin_effort_at(window))
        failed = {f["joint"] for f in timeline}  # full and partial
        for i, j in enumerate(names):
            if j not in failed and window.size:
                shock[j] = _round(float(np.max(dev[:, i])), 6)
    safe = [e for e in rec.events if e.get("event") == "SAFE_STOP"]
    max_tau = {j: _round(float(np.nanmax(np.abs(rec.effort[:, i]))), 6) for i, j in enumerate(names)}
    tol = s.success
    finite = bool(np.all(np.isfinite(rec.position)) and np.isfinite(rms) and np.isfinite(final))
    success = (not safe and finite and rec.complete and final <= tol.final_ee_error_m
               and rms <= tol.rms_ee_error_after_recovery_m and (not timeline or last_rec is not None))
    first = timeline[0] if timeline else None
    scores = score(s, rec.events)

    restarted = superseded(timeline)

    def failure_entry(i: int, f: dict[str, Any]) -> dict[str, Any]:
        entry = {"joint": f["joint"], "kind": f["kind"], **stages(f)}
        if restarted[i]:
            entry["superseded"] = True
        if f["kind"] == "partial":
            entry["effectiveness_estimated"] = f["effectiveness_estimated"]
        entry.update(scores["by_detection"].get((f["detected_step"], f["joint"]), {}))
        return entry

    def stages(f: dict[str, Any] | None) -> dict[str, Any]:
        keys = ("failure", "detected", "emergency_end", "recovery_end")
        return {k: (None if f is None or f[k] is None else _round(f[k])) for k in keys}

    return {
        "scenario": s.name,
        "runner": runner,
        "robot": s.robot.kind,
        "stages": stages(first),
        "failures": [failure_entry(i, f) for i, f in enumerate(timeline)],
        "detection_method": s.detection.method,
        "true_failures": scores["true_failures"],
        "false_alarms": len(scores["false_alarms"]),
        "false_alarm_detections": scores["false_alarms"],
        "peak_ee_deviation_m": _round(peak),
        "internal_shock_nm": shock,
        "ee_rms_error_after_recovery_m": _round(rms),
        "final_ee_error_m": _round(final),
        "max_abs_torque_nm": max_tau,
        "success": bool(success),
        "safe_stop": safe[0]["reason"] if safe else None,
        "recovery": recovery_summary(rec),
        "steps": int(t.shape[0]),
        "complete": rec.complete,
        **integrity_summary(rec),
        "wall_time_s": None if wall_time_s is None else round(float(wall_time_s), 3),
    }
