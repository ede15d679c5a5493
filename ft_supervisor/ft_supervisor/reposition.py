"""Repositioning a failed serial joint before its lock (``recovery.strategy: reposition``).

When the lock angle the brake gave leaves the rest of the path infeasible for every task allowed,
the supervisor looks for another lock angle and, if the healthy joints can steer the free joint
there through the dynamic coupling, plans that steering. Decisions, in order:

1. Lock angle: candidates every ``CANDIDATE_STEP_RAD`` on both sides of the current angle, nearest
   first. A candidate qualifies for a task ('pose', then 'position' under ``recovery.task: auto``) when
   every path point from the recovery target to the path's end (every ``MARGIN_PERIOD_S``) lies at least
   ``recovery.reposition_margin_m`` inside the reduced arm's reachable set (pose: the wrist point in
   the two-link annulus; position: the tip in the three-segment annulus), and the planner's own
   inverse kinematics then follows the whole path at that angle (``check_path``).
2. Steering: a 4-5-6 rest-to-rest motion of the free joint to that angle, tracked by the coupling law
   of ``ft_controller.coupling_control`` with the other joints holding their posture. For each duration
   of ``DURATIONS_S`` (up to ``recovery.reposition_max_s``) the closed loop is predicted with the
   controller's model (semi-implicit Euler, ``ROLLOUT_DT_S``): it must keep the coupling measure
   ||M_pa|| / M_pp above ``recovery.min_coupling`` all along, stay within ``robot.torque_limits_nm``
   (unclipped commands), and end within ``ARRIVAL_TOL_RAD`` of the target. Of the durations that pass,
   the one with the lowest predicted peak torque (relative to the limits, or absolute without) wins.
   Candidates are ranked by the earliest path point from which the margin holds to the end (the
   failure point first), then by their distance from the current angle. With
   ``recovery.reposition_rejoin`` (default true) a candidate whose margin holds only from a later path
   point counts too: the recovery then rejoins the path there and the part between is skipped (the
   events and the summary say how much); without it only the failure point counts.
3. Otherwise the next candidate angle (at most ``MAX_STEERED_CANDIDATES`` are predicted); if none
   passes the supervisor refuses, saying why (out of reach at every angle, coupling too weak, torque
   limits, steering does not arrive).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ft_controller.coupling_control import steering_command
from ft_controller.gains import gains_from_config
from ft_msgs_py.samples import JointSample
from ft_robot_models.planar_kinematics import LockedChain, PlanarChain
from ft_scenario.model import Scenario
from ft_supervisor.planner_kinematics import check_path
from ft_supervisor.position_ik import reach_margin
from ft_supervisor.serial_recovery import coupling_measure
from ft_supervisor.trajectories import QuinticSegment

CANDIDATE_STEP_RAD = math.radians(2.0)
MARGIN_PERIOD_S = 0.05
DURATIONS_S = (0.3, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0)
ROLLOUT_DT_S = 0.002
ARRIVAL_TOL_RAD = math.radians(1.0)
MAX_STEERED_CANDIDATES = 6


@dataclass
class RepositionPlan:
    """The steering of ``joint`` from ``start_rad`` to ``target_rad`` over ``duration_s`` (``segment``:
    its 1-D reference from the emergency end); the other joints hold ``hold``. Predictions by the
    controller's model: the coupling along the way, the peak torque per joint, the arrival error."""

    joint: int
    start_rad: float
    target_rad: float
    duration_s: float
    segment: QuinticSegment
    hold: np.ndarray
    task: str
    margin_m: float
    coupling_min: float
    coupling_start: float
    predicted_peak_torque_nm: list[float]
    predicted_error_rad: float
    candidates_tried: int
    rejoin_path_time_s: float  # where the recovery rejoins the path [s of path time]
    skipped_path_s: float  # path time skipped beyond the failure point (0: the whole path is completed)

    def event_fields(self) -> dict[str, Any]:
        return {"from_rad": round(self.start_rad, 9), "target_rad": round(self.target_rad, 9),
                "duration_s": round(self.duration_s, 9), "task": self.task, "margin_m": round(self.margin_m, 6),
                "coupling_start": round(self.coupling_start, 6), "coupling_min": round(self.coupling_min, 6),
                "predicted_peak_torque_nm": [round(x, 3) for x in self.predicted_peak_torque_nm],
                "predicted_error_rad": round(self.predicted_error_rad, 9),
                "candidates_tried": self.candidates_tried,
                "rejoin_path_time_s": round(self.rejoin_path_time_s, 9),
                "skipped_path_s": round(self.skipped_path_s, 9)}


def pose_margin(lc: LockedChain, poses: np.ndarray) -> np.ndarray:
    """Signed distance [m] of each pose's wrist point inside the two-link annulus of the reduced arm
    with three free joints (> 0: the pose is reachable with that margin)."""
    seg0, seg1 = lc._seg_len[0], lc._seg_len[1]
    theta2 = poses[:, 2] - lc.phi_offset
    c, s = np.cos(theta2), np.sin(theta2)
    sx, sy = lc.segments[2]
    wx = poses[:, 0] - (c * sx - s * sy) - lc.base_offset[0]
    wy = poses[:, 1] - (s * sx + c * sy) - lc.base_offset[1]
    d = np.hypot(wx, wy)
    return np.minimum(seg0 + seg1 - d, d - abs(seg0 - seg1))


def steering_segment(t0_s: float, duration_s: float, start_rad: float, speed_rad_s: float,
                     target_rad: float) -> QuinticSegment:
    """The free joint's reference: from its measured angle and speed (the brake may not have stopped it
    yet) to rest at ``target_rad``."""
    return QuinticSegment(t0_s, duration_s, [start_rad], [speed_rad_s], [0.0], [target_rad], [0.0], [0.0])


class Repositioner:
    """Plans a repositioning (see the module); ``model`` is the controller's model of the arm."""

    def __init__(self, model: Any, kv: np.ndarray, kp: np.ndarray, dt_s: float, max_s: float, margin_m: float,
                 min_coupling: float, torque_limits: np.ndarray | None, rejoin: bool = True) -> None:
        self.model = model
        self.kv, self.kp = kv, kp
        self.dt_s = dt_s
        self.durations = tuple(d for d in DURATIONS_S if d <= max_s + 1e-12) or (max_s,)
        self.margin_m = margin_m
        self.min_coupling = min_coupling
        self.torque_limits = torque_limits
        self.rejoin = rejoin

    @staticmethod
    def margin_profile(chain: PlanarChain, task: str, locked: Mapping[int, float], poses: np.ndarray) -> np.ndarray:
        """Reach margin [m] of each path pose for ``chain`` locked at ``locked`` (see ``pose_margin``)."""
        lc = LockedChain(chain, dict(locked))
        return pose_margin(lc, poses) if task == "pose" else reach_margin(lc, poses[:, :2])

    def plan(self, rp: Any, sample: JointSample, failed: np.ndarray, active: np.ndarray, start_step: int,
             target_for: Callable[[int], float], reason: str) -> Any:
        from ft_supervisor.recovery_plan import RecoveryPlan  # noqa: PLC0415

        def refuse(why: str) -> RecoveryPlan:
            return RecoveryPlan("refuse", start_step, start_step, problem=f"{reason}; repositioning refused: {why}")

        joints = np.flatnonzero(failed).tolist()
        if len(joints) != 1:
            return refuse(f"it steers one failed joint, {len(joints)} have failed")
        j = int(joints[0])
        q0 = sample.position.copy()
        theta0 = float(q0[j])
        tau_target = target_for(start_step)
        taus = np.arange(tau_target, rp.trajectory_end_s + MARGIN_PERIOD_S, MARGIN_PERIOD_S)
        taus = np.minimum(taus, rp.trajectory_end_s)
        poses = np.array([rp.kin.path(float(t))[0] for t in taus])
        idx = [int(i) for i in np.flatnonzero(active)]
        steps = np.arange(1, int(math.pi / CANDIDATE_STEP_RAD) + 1) * CANDIDATE_STEP_RAD
        deltas = np.ravel(np.column_stack([steps, -steps]))
        # every (angle, task): the earliest path point from which the rest of the path keeps the margin
        ranked: list[tuple[int, int, int, float, str, float]] = []
        best_margin = -math.inf
        for order, delta in enumerate(deltas.tolist()):
            locked = {j: theta0 + delta}
            for t_order, task in enumerate(rp.tasks()):
                margin = self.margin_profile(rp.kin.chain, task, locked, poses)
                tail = np.minimum.accumulate(margin[::-1])[::-1]  # min of margin[i:]
                best_margin = max(best_margin, float(tail[0]))
                ok = np.flatnonzero(tail >= self.margin_m)
                if ok.size and (ok[0] == 0 or self.rejoin):
                    ranked.append((int(ok[0]), order, t_order, theta0 + delta, task, float(tail[ok[0]])))
        ranked.sort()
        tried: list[str] = []
        ik_problems: list[str] = []
        geometric = 0
        for i0, _, _, theta, task, margin in ranked:
            locked = {j: theta}
            q_guess = q0.copy()
            q_guess[j] = theta
            tau_join = float(taus[i0])
            problem = check_path(rp.kin, tau_join, rp.trajectory_end_s, idx, locked, q_guess, task=task)
            if problem is not None:
                ik_problems.append(f"{math.degrees(theta):.1f} deg ({task}): {problem}")
                continue
            geometric += 1
            found = self._steer(j, q0, sample.velocity, theta)
            if isinstance(found, str):
                tried.append(f"{math.degrees(theta):.1f} deg ({task}): {found}")
            else:
                duration, pred = found
                seg = steering_segment(start_step * self.dt_s, duration, theta0, float(sample.velocity[j]), theta)
                plan = RepositionPlan(j, theta0, theta, duration, seg, q0.copy(), task, margin, pred["coupling_min"],
                                      pred["coupling_start"], pred["peak"], pred["error"], geometric,
                                      tau_join, tau_join - tau_target)
                end = start_step + int(round(duration / self.dt_s))
                return RecoveryPlan("reposition", start_step, end, task=task, target_path_time_s=tau_join,
                                    problem=reason, reposition=plan)
            if geometric >= MAX_STEERED_CANDIDATES:
                break
        if geometric == 0 and ranked:
            return refuse(f"no lock angle of joint {j} with the reach margin lets the inverse kinematics follow "
                          f"the rest of the path ({len(ranked)} angles tried), e.g. {ik_problems[0]}")
        if geometric == 0:
            where = "from any later path point" if self.rejoin else "from the failure point"
            return refuse(f"out of reach even with repositioning: no lock angle of joint {j} keeps the rest "
                          f"of the path {where} {self.margin_m:g} m inside the reach (best margin from the "
                          f"failure point {best_margin:.3g} m)")
        return refuse("the nearest feasible lock angles cannot be reached: " + "; ".join(tried))

    def _steer(self, j: int, q0: np.ndarray, qd0: np.ndarray, theta: float) -> tuple[float, dict[str, Any]] | str:
        """(duration, predictions) of the best steering to ``theta``, or why none works."""
        best: tuple[float, float, dict[str, Any]] | None = None
        reasons: list[str] = []
        for duration in self.durations:
            pred = self.rollout(j, q0, qd0, theta, duration)
            if pred["problem"]:
                reasons.append(f"{duration:g} s: {pred['problem']}")
                continue
            peak = np.asarray(pred["peak"])
            cost = float(np.max(peak / self.torque_limits)) if self.torque_limits is not None else float(np.max(peak))
            if best is None or cost < best[0]:
                best = (cost, duration, pred)
        if best is None:
            return "; ".join(reasons[-2:]) if reasons else "no duration"
        return best[1], best[2]

    def rollout(self, j: int, q0: np.ndarray, qd0: np.ndarray, theta: float, duration: float) -> dict[str, Any]:
        """The steering's closed loop predicted with the controller's model (also the plant here)."""
        n = q0.shape[0]
        seg = steering_segment(0.0, duration, float(q0[j]), float(qd0[j]), theta)
        q, qd = q0.copy(), qd0.copy()
        h = ROLLOUT_DT_S
        all_joints = tuple(range(n))
        peak = np.zeros(n)
        coupling_min = math.inf
        coupling_start = math.nan
        q_d, qd_d, qdd_d = q0.copy(), np.zeros(n), np.zeros(n)
        steps = int(math.ceil(duration / h))
        problem = ""
        for i in range(steps + 1):
            p, v, a = seg.evaluate(i * h)
            q_d[j], qd_d[j], qdd_d[j] = p[0], v[0], a[0]
            m, hb = self.model.controlled_dynamics(q, qd, all_joints, {})
            c = coupling_measure(m, j)
            if i == 0:
                coupling_start = c
            coupling_min = min(coupling_min, c)
            if c < self.min_coupling:
                problem = f"coupling too weak: ||M_pa||/M_pp = {c:.3g} < {self.min_coupling:g} at {i * h:.3f} s"
                break
            tau = steering_command(m, hb, j, q, qd, q_d, qd_d, qdd_d, self.kv, self.kp)
            if not np.all(np.isfinite(tau)):
                problem = "steering diverges"
                break
            np.maximum(peak, np.abs(tau), out=peak)
            if i == steps:
                break
            qdd = np.linalg.solve(m, tau - hb)
            qd = qd + qdd * h
            q = q + qd * h
        error = float(q[j] - theta)
        if not problem and self.torque_limits is not None and np.any(peak > self.torque_limits):
            worst = int(np.argmax(peak / self.torque_limits))
            problem = (f"torque limits: joint {worst} needs {peak[worst]:.3g} N m > {self.torque_limits[worst]:.3g}")
        if not problem and not (abs(error) <= ARRIVAL_TOL_RAD and abs(float(qd[j])) <= 10 * ARRIVAL_TOL_RAD):
            problem = f"steering does not arrive: error {math.degrees(error):.2g} deg, speed {float(qd[j]):.3g} rad/s"
        return {"problem": problem, "peak": peak.tolist(), "coupling_min": coupling_min,
                "coupling_start": coupling_start, "error": error}


def build_repositioner(scenario: Scenario, model: Any) -> Repositioner:
    """The repositioner of a validated serial scenario (the controller's model and gains)."""
    rec, robot = scenario.recovery, scenario.robot
    gains = gains_from_config(scenario.controller.gains, len(robot.joint_names))
    limits = robot.torque_limits_nm
    return Repositioner(model, gains.kv, gains.kp, scenario.run.dt_s, rec.reposition_max_s,
                        rec.reposition_margin_m, rec.min_coupling,
                        None if limits is None else np.asarray(limits, dtype=float), rec.reposition_rejoin)
