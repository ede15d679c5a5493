"""What the serial arm does at the end of an emergency stage: which task, how long a recovery, or a
repositioning of the failed joint, or a refusal with its reason.

``RecoveryPlanner.plan`` is a pure function of the measured sample of the step before the emergency
end and the failure's schedule. The supervisor calls it at that step (its sample k_e - 1) and the
planner at its desired state k_e (from the same sample k_e - 1), so both hold the same plan without a
message between them (docs/ARCHITECTURE.md: the planner learns of a decision one step after the
controller, too late to start the recovery polynomial at k_e).

Task (``recovery.task``): 'pose' follows (x, y, phi), 'position' follows (x, y) only (``position_ik``),
'auto' takes the pose if the reconfigured arm can follow it from the recovery target to the end of
the path, else the position.

Recovery duration: ``recovery.recovery_s``; with ``robot.torque_limits_nm`` it is stretched by factors
of ``STRETCH_FACTOR`` (up to ``recovery.max_recovery_s``) until the controller's model predicts, along
the recovery polynomial, torques within ``TORQUE_MARGIN`` x the limits (the margin leaves room for the
feedback terms).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ft_msgs_py.samples import JointSample
from ft_scenario.model import Scenario
from ft_supervisor.planner_kinematics import SerialPlannerKinematics, check_path, track_task
from ft_supervisor.trajectories import QuinticSegment

TASKS = ("pose", "position", "auto")
STRETCH_FACTOR = 1.25
TORQUE_MARGIN = 0.8
TORQUE_SAMPLES = 41
DIVERGED_RAD = 1e4  # |q| [rad] (1600 turns) beyond which the state counts as diverged
DIVERGED_RAD_S = 1e4  # |qd| [rad/s]  # points of the recovery polynomial where the torque is predicted


@dataclass
class RecoveryPlan:
    """The decision for one emergency end. ``kind``: 'recover' (``segment`` from ``start_step`` to
    ``end_step`` in the joints ``idx``, then the path at tau = t - ``path_time_offset_s``), 'reposition'
    (``reposition`` holds the steering plan; ``end_step`` is when the brake engages again) or 'refuse'
    (``problem`` says why)."""

    kind: str
    start_step: int
    end_step: int
    task: str = "pose"
    idx: list[int] = field(default_factory=list)
    segment: QuinticSegment | None = None
    target_path_time_s: float = math.nan
    path_time_offset_s: float = 0.0
    stretch: float = 1.0
    predicted_peak_torque_ratio: float = math.nan  # max |tau_i| / limit_i along the polynomial
    problem: str = ""
    task_problems: dict[str, str] = field(default_factory=dict)
    reposition: Any = None  # ft_supervisor.reposition.RepositionPlan


class RecoveryPlanner:
    """Everything a serial recovery plan depends on, built once per run from the scenario."""

    def __init__(self, kin: SerialPlannerKinematics, dt_s: float, task: str, recovery_steps: int,
                 max_recovery_steps: int, trajectory_end_s: float, model: Any = None,
                 torque_limits: np.ndarray | None = None, repositioner: Any = None) -> None:
        if task not in TASKS:
            raise ValueError(f"recovery.task: one of {TASKS} (got {task!r})")
        self.kin = kin
        self.dt_s = dt_s
        self.task = task
        self.recovery_steps = recovery_steps
        self.max_recovery_steps = max(recovery_steps, max_recovery_steps)
        self.trajectory_end_s = trajectory_end_s
        self.model = model  # the controller's model (SerialManipulator): predicts the torques
        self.torque_limits = None if torque_limits is None else np.asarray(torque_limits, dtype=float)
        self.repositioner = repositioner

    def tasks(self) -> tuple[str, ...]:
        return ("pose", "position") if self.task == "auto" else (self.task,)

    def choose_task(self, tau_target: float, idx: Sequence[int], locked: Mapping[int, float],
                    q: np.ndarray, tasks: Sequence[str] | None = None) -> tuple[str | None, dict[str, str]]:
        """The first task of ``tasks`` (default ``tasks()``) the arm can follow from ``tau_target`` to the
        path's end, and the problem of each task tried before it."""
        problems: dict[str, str] = {}
        for task in self.tasks() if tasks is None else tasks:
            problem = check_path(self.kin, tau_target, self.trajectory_end_s, idx, locked, q, task=task)
            if problem is None:
                return task, problems
            problems[task] = problem
        return None, problems

    def plan(self, sample: JointSample, failed: np.ndarray, active: np.ndarray, start_step: int,
             target_for: Callable[[int], float], allow_reposition: bool,
             tasks: Sequence[str] | None = None) -> RecoveryPlan:
        """The plan for the emergency end ``start_step`` from the sample of step ``start_step - 1``.

        ``target_for(end_step)`` gives the recovery target's path time for a recovery ending at
        ``end_step`` (failure point: a constant; rejoin: the original clock at the end). ``tasks``: the
        tasks allowed (after a repositioning: the one its lock angle was chosen for)."""
        q = sample.position
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(sample.velocity))):
            return RecoveryPlan("refuse", start_step, start_step,
                                problem="the measured state is not finite (the arm diverged before the plan)")
        q_max, qd_max = float(np.max(np.abs(q))), float(np.max(np.abs(sample.velocity)))
        if q_max > DIVERGED_RAD or qd_max > DIVERGED_RAD_S:
            return RecoveryPlan("refuse", start_step, start_step,
                                problem=f"the measured state is not finite in any physical sense (max |q| "
                                        f"{q_max:.3g} rad, max |qd| {qd_max:.3g} rad/s): the arm diverged "
                                        "before the plan")
        locked = {int(j): float(q[j]) for j in np.flatnonzero(failed)}
        idx = [int(i) for i in np.flatnonzero(active)]
        tau0 = target_for(start_step + self.recovery_steps)
        task, problems = self.choose_task(tau0, idx, locked, q, tasks)
        if task is None:
            reason = "; ".join(f"{t}: {p}" for t, p in problems.items())
            if allow_reposition and self.repositioner is not None:
                return self.repositioner.plan(self, sample, failed, active, start_step, target_for, reason)
            return RecoveryPlan("refuse", start_step, start_step, problem=reason, task_problems=problems)
        return self.recovery(sample, idx, locked, start_step, target_for, task, problems)

    def recovery(self, sample: JointSample, idx: list[int], locked: Mapping[int, float], start_step: int,
                 target_for: Callable[[int], float], task: str, problems: dict[str, str] | None = None
                 ) -> RecoveryPlan:
        """The recovery polynomial of ``task`` from the sample (of step ``start_step - 1``), its duration
        stretched for the torque limits."""
        dt = self.dt_s
        steps = self.recovery_steps
        while True:
            end = start_step + steps
            tau_target = target_for(end)
            pose, vel, acc = self.kin.path(tau_target)
            try:
                q1, qd1, qdd1 = track_task(self.kin, pose, vel, acc, idx, locked, sample.position, task)
            except ValueError as exc:
                return RecoveryPlan("refuse", start_step, start_step, task=task, problem=str(exc),
                                    task_problems=problems or {})
            q0 = sample.position[idx] + sample.velocity[idx] * dt
            seg = QuinticSegment(start_step * dt, steps * dt, q0, sample.velocity[idx], np.zeros(len(idx)),
                                 q1[idx], qd1[idx], qdd1[idx])
            ratio = self.peak_torque_ratio(seg, idx, locked, sample.position)
            if not ratio > TORQUE_MARGIN or steps >= self.max_recovery_steps:
                break
            steps = min(self.max_recovery_steps, int(math.ceil(steps * STRETCH_FACTOR)))
        return RecoveryPlan("recover", start_step, end, task=task, idx=idx, segment=seg,
                            target_path_time_s=tau_target, path_time_offset_s=end * dt - tau_target,
                            stretch=steps / self.recovery_steps, predicted_peak_torque_ratio=ratio,
                            task_problems=problems or {})

    def peak_torque_ratio(self, seg: QuinticSegment, idx: list[int], locked: Mapping[int, float],
                          q_full: np.ndarray) -> float:
        """max over the polynomial and the joints of |tau_i| / limit_i by the controller's model (nan
        without limits)."""
        if self.torque_limits is None or self.model is None:
            return math.nan
        lim = self.torque_limits[idx]
        q = q_full.copy()
        qd = np.zeros_like(q_full)
        worst = 0.0
        ctl = tuple(idx)
        for t in np.linspace(seg.t0_s, seg.t_end_s, TORQUE_SAMPLES):
            p, v, a = seg.evaluate(float(t))
            q[idx], qd[idx] = p, v
            m_c, h_c = self.model.controlled_dynamics(q, qd, ctl, locked)
            worst = max(worst, float(np.max(np.abs(m_c @ a + h_c) / lim)))
        return worst


def build_recovery_planner(scenario: Scenario, kin: Any) -> RecoveryPlanner | None:
    """The serial arm's recovery planner of a validated scenario (None for the five-bar)."""
    robot, rec = scenario.robot, scenario.recovery
    if robot.kind != "serial":
        return None
    from ft_robot_models.robots import build_manipulator  # noqa: PLC0415
    from ft_supervisor.reposition import build_repositioner  # noqa: PLC0415

    dt = scenario.run.dt_s
    limits = robot.torque_limits_nm
    model = build_manipulator(robot, scenario.controller.model_error)
    return RecoveryPlanner(
        kin, dt, rec.task, scenario.steps(rec.recovery_s), scenario.steps(rec.max_recovery_s),
        scenario.trajectory.duration_s, model=model,
        torque_limits=None if limits is None else np.asarray(limits, dtype=float),
        repositioner=build_repositioner(scenario, model) if rec.strategy == "reposition" else None,
    )
