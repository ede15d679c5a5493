"""The serial arm's stages after an emergency: the supervisor's side of ``RecoveryPlanner``.

Per failure cycle (one detection): at the step before the emergency end the plan is made from that
step's sample (the planner makes the same one, ``recovery_plan``); at the emergency end it is applied:

- 'recover': the failed joint is locked, stage III runs until the plan's end step (stretched for the
  torque limits), the path offset and target are the plan's; the event RECOVERY_START says which task;
- 'refuse': safe stop with the plan's reason;
- 'reposition': the brake is released (stage REPOSITION) and the controller steers the failed joint
  through the coupling with the healthy joints; at the plan's end step the brake engages again and the
  joint is locked at once (it is near rest; the simulator's FORCED_LOCK gives its speed), and a
  second emergency stage of ``emergency_s`` follows, then a second plan (recover or refuse, no second
  repositioning). The supervisor measures the coupling ||M_pa|| / M_pp along the way (its own model)
  and logs the target, the angle reached, the coupling and the time in REPOSITION_END.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ft_msgs_py.codes import Event, Stage, Strategy
from ft_msgs_py.layouts import SupervisorOutput
from ft_msgs_py.samples import JointSample
from ft_supervisor.recovery_plan import RecoveryPlan, RecoveryPlanner


def target_function(strategy: Strategy, tau_detected: float, recovery_end_at_detection: int, dt_s: float,
                    trajectory_end_s: float) -> Callable[[int], float]:
    """Path time [s] of the recovery target for a recovery ending at step ``end_step``: the failure
    point (failure_point, reposition: ``tau_detected``), or the original clock at the end (rejoin:
    ``tau_detected`` was computed for ``recovery_end_at_detection``)."""
    if strategy == Strategy.REJOIN:
        def rejoin(end_step: int) -> float:
            return min(tau_detected + (end_step - recovery_end_at_detection) * dt_s, trajectory_end_s)
        return rejoin
    return lambda end_step: tau_detected


def constant_target(tau_s: float) -> Callable[[int], float]:
    """The recovery target after a repositioning: the path point it was planned for."""
    return lambda end_step: tau_s


def coupling_measure(mass_matrix: np.ndarray, passive: int) -> float:
    """||M_pa|| / M_pp [-]: joint acceleration of the healthy joints (2-norm, rad/s^2) per rad/s^2 of the
    free joint needed through the inertial coupling, inverted (large = strong coupling)."""
    row = np.delete(mass_matrix[passive], passive)
    return float(np.linalg.norm(row) / mass_matrix[passive, passive])


@dataclass
class Cycle:
    """One failure's plan state (keyed by its detection step)."""

    detected_step: int
    emergency_end_step: int
    target_for: Callable[[int], float]
    plan: RecoveryPlan | None = None
    repositioned: bool = False
    tasks: tuple[str, ...] | None = None  # after a repositioning: the task its lock angle was chosen for
    coupling: list[float] = field(default_factory=list)


@dataclass
class SerialRecoveryStages:
    """Advances a serial supervisor's mode after a detection (see the module). Steps of dt_s [s];
    trajectory_end_s [s] is the path's end on the original clock."""

    planner: RecoveryPlanner
    strategy: Strategy
    emergency_steps: int
    recovery_steps: int
    dt_s: float
    trajectory_end_s: float
    cycle: Cycle | None = None
    plans: list[RecoveryPlan] = field(default_factory=list)
    track: Any = None  # strategy track: ft_supervisor.track_recovery.TrackRecovery (stage II ends at rest)

    def _cycle(self, m: SupervisorOutput) -> Cycle:
        if self.cycle is None or self.cycle.detected_step != m.detected_step:
            self.cycle = Cycle(m.detected_step, m.emergency_end_step,
                               target_function(self.strategy, m.target_path_time_s, m.recovery_end_step,
                                               self.dt_s, self.trajectory_end_s))
            if self.track is not None:
                self.cycle.emergency_end_step = m.emergency_end_step = self.track.longest_end(m.detected_step)
                m.recovery_end_step = m.emergency_end_step + self.recovery_steps
        return self.cycle

    def _plan(self, cyc: Cycle, m: SupervisorOutput, sample: JointSample) -> RecoveryPlan:
        if cyc.plan is None or cyc.plan.start_step != cyc.emergency_end_step:
            if self.track is not None:
                cyc.plan = self.track.plan(self.planner, sample, m.failed, m.active, cyc.emergency_end_step,
                                           m.path_time_offset_s)
            else:
                cyc.plan = self.planner.plan(sample, m.failed, m.active, cyc.emergency_end_step, cyc.target_for,
                                             allow_reposition=not cyc.repositioned, tasks=cyc.tasks)
            self.plans.append(cyc.plan)
        return cyc.plan

    def diagnostics_values(self, mode: SupervisorOutput) -> dict[str, str]:
        """/diagnostics key/values while repositioning: the coupling measure of the latest step."""
        cyc = self.cycle
        if mode.stage != Stage.REPOSITION or cyc is None or not cyc.coupling:
            return {}
        return {"coupling": f"{cyc.coupling[-1]:.6g}",
                "reposition_target_rad": f"{cyc.plan.reposition.target_rad:.9g}"}

    def advance(self, sup: Any, m: SupervisorOutput, k: int, sample: JointSample) -> None:
        cyc = self._cycle(m)
        plan = cyc.plan
        if m.stage == Stage.REPOSITION and plan is not None and plan.kind == "reposition":
            rep = plan.reposition
            cyc.coupling.append(coupling_measure(self.planner.model.dynamics.mass_matrix(sample.position),
                                                 rep.joint))
            if k == plan.end_step:
                self._end_reposition(sup, m, k, sample, cyc)
        if self.track is not None and m.stage == Stage.EMERGENCY:  # stage II ends when the brake holds
            self.track.stage_two(sup, m, k, sample, cyc, self.recovery_steps)
        if k == cyc.emergency_end_step - 1:
            self._plan(cyc, m, sample)
        if k == cyc.emergency_end_step:
            self._apply(sup, m, k, sample, cyc)
        elif k == m.recovery_end_step and m.stage == Stage.RECOVERY:
            sup.emit(k, Event.RECOVERY_END, path_time_offset_s=round(m.path_time_offset_s, 9))
            m.stage = Stage.DEGRADED

    def _apply(self, sup: Any, m: SupervisorOutput, k: int, sample: JointSample, cyc: Cycle) -> None:
        plan = self._plan(cyc, m, sample)  # made at k - 1 unless the emergency lasts less than a step
        sup.emit(k, Event.EMERGENCY_END)
        if plan.kind == "reposition":
            rep = plan.reposition
            j = rep.joint
            m.brake[j] = False
            m.stage = Stage.REPOSITION
            cyc.repositioned = True
            cyc.tasks = (rep.task,)
            cyc.target_for = constant_target(plan.target_path_time_s)
            cyc.coupling = []
            sup.emit(k, Event.REPOSITION_START, joint=sup.joint_names[j], **rep.event_fields(),
                     reason=plan.problem)
            return
        for j in np.flatnonzero(m.brake & ~m.lock):
            m.lock[j] = True
            sup.emit(k, Event.JOINT_LOCKED, joint=sup.joint_names[j])
        if plan.kind == "refuse":
            sup.safe_stop(m, k, f"recovery impossible: {plan.problem}")
            return
        m.recovery_end_step = plan.end_step
        m.target_path_time_s = plan.target_path_time_s
        m.path_time_offset_s = plan.path_time_offset_s
        fields: dict[str, Any] = {"target_path_time_s": round(plan.target_path_time_s, 9), "task": plan.task,
                                  "recovery_s": round((plan.end_step - plan.start_step) * self.dt_s, 9),
                                  "stretch": round(plan.stretch, 6)}
        if math.isfinite(plan.predicted_peak_torque_ratio):
            fields["predicted_peak_torque_ratio"] = round(plan.predicted_peak_torque_ratio, 6)
        if plan.task_problems:
            fields["task_problems"] = plan.task_problems
        sup.emit(k, Event.RECOVERY_START, **fields)
        m.stage = Stage.RECOVERY

    def _end_reposition(self, sup: Any, m: SupervisorOutput, k: int, sample: JointSample, cyc: Cycle) -> None:
        rep = cyc.plan.reposition
        j = rep.joint
        reached = float(sample.position[j])
        coupling = np.array(cyc.coupling) if cyc.coupling else np.array([math.nan])
        sup.emit(k, Event.REPOSITION_END, joint=sup.joint_names[j], target_rad=round(rep.target_rad, 9),
                 reached_rad=round(reached, 9), error_rad=round(reached - rep.target_rad, 9),
                 speed_rad_s=round(float(sample.velocity[j]), 9),
                 time_s_taken=round((k - cyc.plan.start_step) * self.dt_s, 9),
                 coupling_min=round(float(np.min(coupling)), 6), coupling_mean=round(float(np.mean(coupling)), 6))
        # brake and lock at once: the joint is near rest (a slipping friction brake would let the
        # healthy joints' reaction torques, as they are stopped, move it off its target)
        m.brake[j] = True
        m.lock[j] = True
        sup.emit(k, Event.BRAKE_ENGAGED, joint=sup.joint_names[j])
        sup.emit(k, Event.JOINT_LOCKED, joint=sup.joint_names[j])
        m.stage = Stage.EMERGENCY
        cyc.emergency_end_step = k + self.emergency_steps
        m.emergency_end_step = cyc.emergency_end_step
        m.recovery_end_step = cyc.emergency_end_step + self.recovery_steps
