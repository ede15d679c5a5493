"""The recovery state machine of the paper's Fig. 3, for one failure after another.

normal -> (failure, stage I drift: not yet known) -> detected: stage II emergency for
``recovery.emergency_s`` -> stage III recovery polynomial for ``recovery.recovery_s`` -> degraded
tracking of the original end-effector path. Each detection starts this cycle again.

Emergency functions: serial robot: brake the failed joint; it is held locked from the end of stage II
(the simulator forces the lock if the brake has not stopped it) and the controller uses the reduced
robot. Five-bar: the failed actuator's weight in W becomes 0 (its torque exactly 0); if it was in the
active (independent) set, the active set switches to a set without failed joints, the best
conditioned one that keeps the surviving active joints; a switch into a set whose condition number
exceeds ``recovery.min_active_set_condition`` is refused and the robot is brought to a safe stop.

Path time after recovery (what point of the original path the robot follows at time t):
``failure_point`` (A -> B -> A'): the recovery ends at the failure point, so the rest of the path is
delayed by t_recovery_end - t_failure: path time tau = t - offset with offset += that delay.
``rejoin`` (A -> B -> C): the recovery ends at the path point of time t_recovery_end + rejoin_lead_s
(on the original clock), offset = t_recovery_end - tau_C. ``track`` (serial, ``track_recovery``): the
arm blends onto the moving path once the brake holds; the offset stays that of the earlier failures.
"""

from __future__ import annotations

from itertools import combinations
from typing import Any

import numpy as np

from ft_msgs_py.codes import ActuatorHealth, Event, Stage, Strategy
from ft_msgs_py.layouts import SupervisorOutput
from ft_msgs_py.residuals import residual_data
from ft_msgs_py.samples import FaultTruth, JointSample
from ft_scenario.model import Scenario
from ft_supervisor.detection import Detection, FailureDetector, LatencyDetector
from ft_supervisor.partial_failures import PartialFailurePolicy, build_partial_policy
from ft_supervisor.planner_kinematics import build_planner_kinematics


class SupervisorCore:
    """Call ``update`` once per step with sample k, truth k and the command of step k-1."""

    def __init__(
        self,
        joint_names: list[str],
        dt_s: float,
        detector: FailureDetector,
        strategy: Strategy,
        emergency_steps: int,
        recovery_steps: int,
        rejoin_lead_s: float,
        kind: str,
        initial_active: np.ndarray,
        model: Any = None,
        min_condition: float = 1e6,
        trajectory_end_s: float = 10.0,
        kinematics: Any = None,
        serial_stages: Any = None,
        partial: PartialFailurePolicy | None = None,
    ) -> None:
        self.joint_names = list(joint_names)
        self.n = len(joint_names)
        self.dt_s = dt_s
        self.detector = detector
        self.emergency_steps = emergency_steps
        self.recovery_steps = recovery_steps
        self.rejoin_lead_s = rejoin_lead_s
        self.kind = kind
        self.model = model
        self.min_condition = min_condition
        self.trajectory_end_s = trajectory_end_s
        self.kinematics = kinematics
        # serial arm: task choice, stretched recovery, repositioning (ft_supervisor.serial_recovery)
        self.serial_stages = serial_stages
        self.partial = partial if partial is not None else PartialFailurePolicy(self.n)
        self._escalates = bool(np.isfinite(self.partial.limits).any())  # else ``escalations`` finds none
        self.needs_truth = bool(getattr(detector, "needs_truth", True))
        self.mode = SupervisorOutput.initial(self.n, strategy, initial_active)
        self._initial = SupervisorOutput.initial(self.n, strategy, initial_active)
        self._events: list[dict[str, Any]] = []
        self.detections: list[Detection] = []
        self._diag_key: tuple | None = None
        self._diag_arrays: tuple = ()
        self._diag_stage: Any = None
        #: whether the last ``update``'s mode is the one before it but for its step: then it shares that
        #: mode's arrays (``failed`` ... ``weights``; a mode's arrays are never changed once it is returned)
        self.mode_unchanged = False

    def initial_mode(self) -> SupervisorOutput:
        """The mode in force before the first update (step -1)."""
        return self._initial

    def diagnostics_values(self, mode: SupervisorOutput, sample: JointSample) -> dict[str, str]:
        """Extra /diagnostics key/values of the stage: the active (controlled) joints and, for the
        five-bar, the condition number of that set at the measured configuration."""
        active = [self.joint_names[i] for i in np.flatnonzero(mode.active)]
        out = {"active_joints": ",".join(active)}
        if self.kind == "fivebar" and self.model is not None:
            cond = self.model.active_set_condition(sample.position, tuple(int(i) for i in np.flatnonzero(mode.active)))
            out["active_set_condition"] = f"{cond:.6g}"
        if self.serial_stages is not None:
            out.update(self.serial_stages.diagnostics_values(mode))
        return out

    def diagnostics_due(self, mode: SupervisorOutput, period_steps: int) -> bool:
        """Whether /diagnostics goes out at this mode's step: every ``period_steps`` and whenever the
        stage or an actuator's health changes."""
        # health_from_mode is a function of these three masks: compare them, not the health vector (the
        # same array objects as at the last call: the same masks, ``mode_unchanged``)
        old = self._diag_arrays
        if old and mode.failed is old[0] and mode.lock is old[1] and mode.weights is old[2] and (
                mode.stage is self._diag_stage):  # the key of the last call
            return mode.step % period_steps == 0
        self._diag_stage = mode.stage
        arrays = (mode.failed, mode.lock, mode.weights)
        if old and arrays[0] is old[0] and arrays[1] is old[1] and arrays[2] is old[2]:
            key = (int(mode.stage), *self._diag_key[1:])
        else:
            key = (int(mode.stage), mode.failed.tobytes(), mode.lock.tobytes(), (mode.weights < 1.0).tobytes())
            self._diag_arrays = arrays
        due = key != self._diag_key or mode.step % period_steps == 0
        self._diag_key = key
        return due

    def pop_events(self) -> list[dict[str, Any]]:
        out, self._events = self._events, []
        return out

    def emit(self, step: int, event: Event, **fields: Any) -> None:
        """Record ``event`` at ``step`` with ``fields`` (the recovery stages call it too)."""
        self._events.append({"step": step, "time_s": round(step * self.dt_s, 9), "event": event.name, **fields})

    def update(self, sample: JointSample, truth: FaultTruth | None, tau_prev: np.ndarray) -> SupervisorOutput:
        """The decision of step ``sample.step`` (``truth`` None for a detector that reads none)."""
        k = sample.step
        prev = self.mode
        m = _next_mode(prev, k)  # prev's arrays, copied before anything may change them (_own_arrays)
        unchanged = True
        if not m.safe_stop:
            detections = self.detector.update(sample, truth, tau_prev)
            if self._escalates:  # a compensated joint can reach a torque limit
                detections += self.partial.escalations(m, tau_prev, k)
            if detections or m.detected_step >= 0:  # the handlers below may change the mode
                _own_arrays(m)
                unchanged = False
            for det in detections:
                self.detections.append(det)
                self._on_detection(m, det, sample)
            self._advance_stage(m, k, sample)
        self.mode_unchanged = unchanged
        observe = getattr(self.detector, "observe_mode", None)
        if observe is not None:
            observe(m)
            self._events.extend(self.detector.pop_events())
        self.mode = m
        return m

    @property
    def has_residual(self) -> bool:
        """Whether the detector has a residual (``residual_row`` is not None)."""
        return hasattr(self.detector, "residual")

    def residual_row(self) -> np.ndarray | None:
        """``/ft/residuals`` of the last step (``ft_msgs_py.residuals``), or None for a detector
        without a residual."""
        d = self.detector
        if not hasattr(d, "residual"):
            return None
        return residual_data(d.step, d.residual, d.bound, d.alarm, d.coordinates)

    # --- detection -> emergency ---------------------------------------------------------------
    def _on_detection(self, m: SupervisorOutput, det: Detection, sample: JointSample) -> None:
        k, j = det.detected_step, det.joint
        if det.kind == "unisolated":
            self.safe_stop(m, k, f"failure detected but not isolated: {det.reason}")
            return
        name = self.joint_names[j]
        kind = det.kind
        if kind == "partial" and not self.partial.compensable(det.effectiveness):
            kind = "full"
        if kind == "partial" and 0.0 < m.weights[j] < 1.0:  # a known partial failure, better estimated
            m.weights[j] = det.effectiveness
            self._events.append({"step": k, "time_s": round(k * self.dt_s, 9), "event": "EFFECTIVENESS_UPDATED",
                                 "joint": name, "effectiveness": round(float(det.effectiveness), 6)})
            return
        if m.failed[j]:
            return
        extra = {"effectiveness": round(float(det.effectiveness), 6)} if det.kind == "partial" else {}
        if kind != det.kind:
            extra["detected_kind"] = det.kind
        self.emit(k, Event.FAILURE_DETECTED, joint=name, kind=kind,
                  failure_step=det.failure_step, failure_time_s=round(det.failure_step * self.dt_s, 9), **extra)
        # a partial failure is compensated (the controller commands torque / effectiveness) and gets the
        # same stages: stop, recovery polynomial back to the path, the rest of the path (delayed)
        if kind == "partial":
            m.weights[j] = det.effectiveness
        else:
            m.failed[j] = True
            m.weights[j] = 0.0
        m.failure_count += 1
        m.failure_step = det.failure_step
        m.detected_step = k
        m.emergency_end_step = k + self.emergency_steps
        m.recovery_end_step = m.emergency_end_step + self.recovery_steps
        t_f = det.failure_step * self.dt_s
        t_r = m.recovery_end_step * self.dt_s
        offset_prev = m.path_time_offset_s
        if m.strategy in (Strategy.FAILURE_POINT, Strategy.REPOSITION):
            tau_target = min(t_f - offset_prev, self.trajectory_end_s)
        elif m.strategy == Strategy.TRACK:  # the path goes on on its clock (ft_supervisor.track_recovery)
            tau_target = min(t_r - offset_prev, self.trajectory_end_s)
        else:
            tau_target = min(t_r + self.rejoin_lead_s - offset_prev, self.trajectory_end_s)
        m.target_path_time_s = tau_target
        m.path_time_offset_s = offset_prev if m.strategy == Strategy.TRACK else t_r - tau_target
        m.stage = Stage.EMERGENCY
        if kind == "partial":
            return
        if self.kind == "serial":
            m.brake[j] = True
            m.active[j] = False
            self.emit(k, Event.BRAKE_ENGAGED, joint=name)
        elif m.active[j]:
            self._switch_active_set(m, sample, k, j)

    def _switch_active_set(self, m: SupervisorOutput, sample: JointSample, k: int, failed_joint: int) -> None:
        q = sample.position
        keep = [i for i in np.flatnonzero(m.active) if i != failed_joint]
        healthy = [i for i in range(self.n) if not m.failed[i]]
        n_active = int(m.active.sum())
        candidates = []
        for combo in combinations(healthy, n_active):
            if all(i in combo for i in keep):
                candidates.append((self.model.active_set_condition(q, combo), combo))
        if not candidates:
            candidates = [(self.model.active_set_condition(q, c), c) for c in combinations(healthy, n_active)]
        candidates.sort()
        if not candidates or not np.isfinite(candidates[0][0]) or candidates[0][0] > self.min_condition:
            best = candidates[0] if candidates else (float("inf"), ())
            names = [self.joint_names[i] for i in best[1]]
            reason = (
                f"no active set without failed joints is well conditioned: best {names} has condition "
                f"{best[0]:.3g} > {self.min_condition:.3g}; switch refused"
            )
            self.safe_stop(m, k, reason)
            return
        cond, combo = candidates[0]
        old = [self.joint_names[i] for i in np.flatnonzero(m.active)]
        m.active[:] = False
        m.active[list(combo)] = True
        self.emit(k, Event.ACTIVE_SET_SWITCHED, old=old, new=[self.joint_names[i] for i in combo],
                  condition=round(float(cond), 6))

    def safe_stop(self, m: SupervisorOutput, k: int, reason: str) -> None:
        """Turn the mode ``m`` of step ``k`` into a safe stop (every brake on) and record why."""
        m.safe_stop = True
        m.stage = Stage.SAFE_STOP
        m.brake[:] = True
        self.emit(k, Event.SAFE_STOP, reason=reason)

    # --- stage timeline -------------------------------------------------------------------------
    def _advance_stage(self, m: SupervisorOutput, k: int, sample: JointSample) -> None:
        if m.detected_step < 0:
            return
        if self.serial_stages is not None and m.failed.any():  # partial failures only, compensated: below
            self.serial_stages.advance(self, m, k, sample)
            return
        if k == m.emergency_end_step:
            self.emit(k, Event.EMERGENCY_END)
            if self.kind == "serial":
                for j in np.flatnonzero(m.brake & ~m.lock):
                    m.lock[j] = True
                    self.emit(k, Event.JOINT_LOCKED, joint=self.joint_names[j])
            problem = self._check_remaining_path(m, sample)
            if problem:
                self.safe_stop(m, k, f"recovery impossible: {problem}")
                return
            self.emit(k, Event.RECOVERY_START, target_path_time_s=round(m.target_path_time_s, 9))
            m.stage = Stage.RECOVERY
        elif k == m.recovery_end_step:
            self.emit(k, Event.RECOVERY_END, path_time_offset_s=round(m.path_time_offset_s, 9))
            m.stage = Stage.DEGRADED


    def _check_remaining_path(self, m: SupervisorOutput, sample: JointSample) -> str | None:
        """Can the reconfigured robot reach the recovery target and follow the rest of the path?"""
        if self.kinematics is None or not m.failed.any():
            return None  # no failed actuator (partial failures compensated): the robot is the healthy one
        from ft_supervisor.planner_kinematics import check_path  # noqa: PLC0415

        locked = self.kinematics.locked_angles(m, sample.position)
        controlled = [int(i) for i in np.flatnonzero(m.active)]
        return check_path(self.kinematics, m.target_path_time_s, self.trajectory_end_s, controlled, locked,
                          sample.position, self.min_condition)


def _next_mode(prev: SupervisorOutput, step: int) -> SupervisorOutput:
    """A mode of ``step`` with every other field of ``prev`` (its arrays shared): the dataclass's fields
    copied at once instead of through its ``__init__``."""
    m = object.__new__(SupervisorOutput)
    m.__dict__.update(prev.__dict__)
    m.step = step
    return m


def _own_arrays(m: SupervisorOutput) -> None:
    """Give the mode its own copies of the arrays it shares with the mode before it."""
    m.failed, m.brake, m.lock = m.failed.copy(), m.brake.copy(), m.lock.copy()
    m.active, m.weights = m.active.copy(), m.weights.copy()


def health_from_mode(mode: SupervisorOutput, truth_locked: np.ndarray | None = None) -> np.ndarray:
    """The supervisor's view of each actuator (for /diagnostics)."""
    h = np.full(mode.failed.shape[0], int(ActuatorHealth.HEALTHY))
    h[mode.weights < 1.0] = int(ActuatorHealth.PARTIAL)
    h[mode.failed] = int(ActuatorHealth.FAILED)
    h[mode.lock] = int(ActuatorHealth.LOCKED)
    return h


def build_supervisor_core(scenario: Scenario) -> SupervisorCore:
    """The supervisor of a validated scenario."""
    robot = scenario.robot
    names = robot.joint_names
    dt = scenario.run.dt_s
    rec = scenario.recovery
    det = scenario.detection
    if det.method == "momentum":
        from ft_supervisor.momentum_detector import build_momentum_detector  # noqa: PLC0415

        detector: FailureDetector = build_momentum_detector(scenario)
    else:
        partial_eff = {j: f.effectiveness
                       for f, j in zip(scenario.faults, scenario.fault_joints, strict=True) if f.kind == "partial"}
        detector = LatencyDetector(len(names), scenario.steps(det.latency_s), partial_eff)
    active = np.array(scenario.initial_active)
    model = None
    kinematics = build_planner_kinematics(scenario)
    stages = None
    if robot.kind == "serial":
        from ft_supervisor.recovery_plan import build_recovery_planner  # noqa: PLC0415
        from ft_supervisor.serial_recovery import SerialRecoveryStages  # noqa: PLC0415
        from ft_supervisor.track_recovery import build_track_recovery  # noqa: PLC0415

        stages = SerialRecoveryStages(build_recovery_planner(scenario, kinematics),
                                      Strategy.from_name(rec.strategy), scenario.steps(rec.emergency_s),
                                      scenario.steps(rec.recovery_s), dt, scenario.trajectory.duration_s,
                                      track=build_track_recovery(scenario))
    if robot.kind == "fivebar":
        model = kinematics.model  # the planner kinematics' five-bar (the true geometry): one model
    return SupervisorCore(
        names,
        dt,
        detector,
        Strategy.from_name(rec.strategy),
        scenario.steps(rec.emergency_s),
        scenario.steps(rec.recovery_s),
        rec.rejoin_lead_s,
        robot.kind,
        active,
        model=model,
        min_condition=rec.min_active_set_condition,
        trajectory_end_s=scenario.trajectory.duration_s,
        kinematics=kinematics,
        serial_stages=stages,
        partial=build_partial_policy(scenario),
    )
