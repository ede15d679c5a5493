"""The trajectory planner: nominal 4-5-6 motion, emergency hold, recovery polynomial, path tracking.

``desired(step, sample, mode)`` gives the desired joint state of ``step`` from the sample of step - 1
and the supervisor's mode of step - 2 (docs/ARCHITECTURE.md). Per phase of the latest failure
(steps k_d detected, k_e emergency end, k_r recovery end, all known from the mode):

- no failure known: the nominal 4-5-6 joint motion (the original path, path time tau = t);
- k_d < step < k_e (stage II): ``recovery.emergency_reference``: 'hold' the controlled joints where
  they were (zero velocity), or 'decelerate' them to rest smoothly by the emergency end;
- k_e <= step < k_r (stage III): a polynomial in the controlled joint space from the state measured
  one step before k_e (position extrapolated one step, velocity as measured, acceleration 0) to the
  joint state that puts the end effector on the path at the mode's target path time, with the path's
  velocity and acceleration there. Form: p0 + v0 x + a0 x^2/2 + c4 x^4 + c5 x^5 + c6 x^6 (x = (t - t0)/T),
  the paper's eq. 8 with its start matched; it is the 4-5-6 polynomial when the end derivatives vanish;
- step >= k_r: inverse kinematics of the disabled robot along the original path at tau = t - offset,
  velocities and accelerations through the Jacobian (``PlannerKinematics.track``).
"""

from __future__ import annotations

import math

import numpy as np

from ft_msgs_py.codes import Strategy
from ft_msgs_py.layouts import DesiredState, SupervisorOutput
from ft_msgs_py.samples import JointSample
from ft_scenario.model import Scenario
from ft_supervisor.planner_kinematics import PlannerKinematics, build_planner_kinematics, track_task
from ft_supervisor.recovery_plan import RecoveryPlanner, build_recovery_planner
from ft_supervisor.serial_recovery import Cycle, constant_target, target_function
from ft_supervisor.track_recovery import PathOffsetSegment, TrackRecovery, blend_reference, build_track_recovery
from ft_supervisor.trajectories import QuinticSegment

EMERGENCY_REFERENCES = ("hold", "decelerate")


class PlannerCore:
    """One planner per run. ``path(tau)`` is the original end-effector path (also used by reports)."""

    def __init__(self, kinematics: PlannerKinematics, dt_s: float, emergency_reference: str = "hold",
                 recovery: RecoveryPlanner | None = None, strategy: Strategy = Strategy.FAILURE_POINT,
                 emergency_steps: int = 0, track: TrackRecovery | None = None) -> None:
        if emergency_reference not in EMERGENCY_REFERENCES:
            raise ValueError(f"recovery.emergency_reference: one of {EMERGENCY_REFERENCES} "
                             f"(got {emergency_reference!r})")
        self.kin = kinematics
        self.n = kinematics.n
        self.dt_s = dt_s
        self.emergency_reference = emergency_reference
        self._hold_for = -1
        self._hold = np.zeros(self.n)
        self._stop: QuinticSegment | None = None
        self._poly_for = -1
        self._poly: QuinticSegment | None = None
        self._poly_idx: list[int] = []
        self._poly_locked: dict[int, float] = {}
        self._last = kinematics.nominal(0.0)[0]
        self.problem = ""  # why the planner could not follow the path (empty while it can)
        self._ref_tau = float("nan")
        self._ref: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        # serial arm: the same plans as the supervisor's (ft_supervisor.recovery_plan)
        self.recovery = recovery
        self.strategy = strategy
        self.emergency_steps = emergency_steps
        self._cycle: Cycle | None = None
        self.track = track  # strategy track: stage II ends when the brake holds (track_recovery)
        self._track_ik: np.ndarray | None = None
        # NominalAhead rows (and their flat desired rows), where the kinematics has them
        ahead = getattr(kinematics, "nominal_ahead", None)
        self._ahead = None if ahead is None else ahead.row_and_flat
        self._active_seen: np.ndarray | None = None
        self._active_mask = b""

    def path(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pose, velocity, acceleration) of the end effector on the original path at path time tau [s]."""
        return self.kin.path(tau)

    def _reference(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``path(tau)``, kept for the last tau asked: tracking needs it twice per step (inverse
        kinematics and the desired state's end-effector reference), holding and recovery ask for the
        same target path time over many steps. The arrays are shared: read them, do not modify them."""
        if self._ref is None or tau != self._ref_tau:
            self._ref = self.kin.path(tau)
            self._ref_tau = tau
        return self._ref

    def desired(self, step: int, sample: JointSample, mode: SupervisorOutput) -> DesiredState:
        t = step * self.dt_s
        controlled = mode.active.copy()
        if mode.safe_stop:
            q = sample.position.copy()
            zeros = np.zeros(self.n)
            return self._out(step, q, zeros, zeros, controlled, float("nan"))
        if mode.detected_step < 0:
            tau = t - mode.path_time_offset_s
            if self._ahead is not None:  # the nominal motion and path evaluated in blocks (same numbers)
                if mode.active is not self._active_seen:  # a mode's arrays never change: its mask once
                    self._active_seen, self._active_mask = mode.active, mode.active.tobytes()
                q, qd, qdd, pose, vel, acc, flat = self._ahead(step, self.dt_s, mode.path_time_offset_s, controlled,
                                                               self._active_mask)
                self._last = q
                out = DesiredState(step, q, qd, qdd, controlled, float(tau), pose, vel, acc)
                out.flat = flat  # the block's flat row of this step: its to_array()
                return out
            q, qd, qdd = self.kin.nominal(tau)
            self._last = q
            return self._out(step, q, qd, qdd, controlled, tau)
        zeros = np.zeros(self.n)
        idx = controlled.nonzero()[0].tolist()
        locked = self.kin.locked_angles(mode, sample.position)
        k_d, k_e, k_r = mode.detected_step, mode.emergency_end_step, mode.recovery_end_step
        if self.recovery is not None and mode.failed.any():  # (partial failures only: below)
            return self._serial_after_detection(step, sample, mode, controlled, locked)
        if step < k_e:
            if self._hold_for != k_d:
                self._plan_emergency(step, sample, k_e)
                self._hold_for = k_d
            if self._stop is not None:
                q, qd, qdd = self._stop.evaluate(t)
                q, qd, qdd = q.copy(), qd.copy(), qdd.copy()
            else:
                q, qd, qdd = self._hold.copy(), zeros, zeros
            for j, a in locked.items():
                q[j], qd[j], qdd[j] = a, 0.0, 0.0
            return self._out(step, q, qd, qdd, controlled, mode.target_path_time_s)
        if step < k_r:
            if self._poly_for != k_d:
                try:
                    self._plan_recovery(sample, mode, idx, locked)
                except ValueError as exc:  # target unreachable: hold (the supervisor stops the robot)
                    return self._hold_reference(step, sample, controlled, locked, k_d, str(exc))
            if self._poly is None:
                return self._hold_reference(step, sample, controlled, locked, k_d, self.problem)
            return self._on_segment(step, sample, self._poly.evaluate(t), self._poly_idx, locked, controlled,
                                    mode.target_path_time_s)
        tau = t - mode.path_time_offset_s
        if not mode.failed.any():  # partial failures only, compensated: the nominal joint motion, delayed
            q, qd, qdd = self.kin.nominal(tau)
            self._last = q
            return self._out(step, q, qd, qdd, controlled, tau)
        pose, vel, acc = self._reference(tau)
        try:
            q, qd, qdd = self.kin.track(pose, vel, acc, idx, locked, self._last)
        except ValueError as exc:
            return self._hold_reference(step, sample, controlled, locked, k_d, str(exc))
        self._last = q
        return self._out(step, q, qd, qdd, controlled, tau)

    def _emergency(self, step: int, sample: JointSample, key: tuple[int, int], k_e: int, controlled: np.ndarray,
                   locked: dict[int, float], tau: float) -> DesiredState:
        """Stage II reference (``recovery.emergency_reference``), planned at the stage's first step."""
        if self._hold_for != key:
            self._plan_emergency(step, sample, k_e)
            self._hold_for = key
        if self._stop is not None:
            q, qd, qdd = self._stop.evaluate(step * self.dt_s)
            q, qd, qdd = q.copy(), qd.copy(), qdd.copy()
        else:
            q, qd, qdd = self._hold.copy(), np.zeros(self.n), np.zeros(self.n)
        for j, a in locked.items():
            q[j], qd[j], qdd[j] = a, 0.0, 0.0
        return self._out(step, q, qd, qdd, controlled, tau)

    def _serial_after_detection(self, step: int, sample: JointSample, mode: SupervisorOutput,
                                controlled: np.ndarray, locked: dict[int, float]) -> DesiredState:
        """Stages II, III (and a repositioning) of the serial arm by the supervisor's plan, which the
        planner makes itself from the same sample (``recovery_plan``)."""
        cyc = self._cycle
        if cyc is None or cyc.detected_step != mode.detected_step:
            cyc = self._cycle = Cycle(mode.detected_step, mode.emergency_end_step,
                                      target_function(self.strategy, mode.target_path_time_s, mode.recovery_end_step,
                                                      self.dt_s, self.kin.duration_s))
            if self.track is not None:
                cyc.emergency_end_step = self.track.longest_end(mode.detected_step)
        t = step * self.dt_s
        if (self.track is not None and step < cyc.emergency_end_step
                and self.track.at_rest_after(sample, cyc.detected_step, mode.failed)):
            cyc.emergency_end_step = step  # the supervisor decides the same from this sample
        while True:
            if step < cyc.emergency_end_step:
                return self._emergency(step, sample, (cyc.detected_step, cyc.emergency_end_step),
                                       cyc.emergency_end_step, controlled, locked, mode.target_path_time_s)
            plan = cyc.plan
            if plan is None or plan.start_step != cyc.emergency_end_step:
                if self.track is not None:
                    plan = cyc.plan = self.track.plan(self.recovery, sample, mode.failed, mode.active,
                                                 cyc.emergency_end_step, mode.path_time_offset_s)
                    self._track_ik = None
                else:
                    plan = cyc.plan = self.recovery.plan(sample, mode.failed, mode.active, cyc.emergency_end_step,
                                                         cyc.target_for, allow_reposition=not cyc.repositioned,
                                                         tasks=cyc.tasks)
            if plan.kind != "reposition" or step <= plan.end_step:
                break
            cyc.repositioned = True  # the brake engages at the plan's end: a second emergency stage
            cyc.tasks = (plan.reposition.task,)
            cyc.target_for = constant_target(plan.target_path_time_s)
            cyc.emergency_end_step = plan.end_step + self.emergency_steps
        if plan.kind == "refuse":
            return self._hold_reference(step, sample, controlled, locked, cyc.detected_step, plan.problem)
        if plan.kind == "reposition":
            rep = plan.reposition
            q = rep.hold.copy()
            qd, qdd = np.zeros(self.n), np.zeros(self.n)
            q[rep.joint], qd[rep.joint], qdd[rep.joint] = (float(x[0]) for x in rep.segment.evaluate(t))
            self._last = q
            return self._out(step, q, qd, qdd, controlled, plan.target_path_time_s)
        if step < plan.end_step and isinstance(plan.segment, PathOffsetSegment):
            guess = sample.position if self._track_ik is None else self._track_ik
            try:
                q, qd, qdd, self._track_ik = blend_reference(self.kin, plan.segment, t, plan.idx, locked, guess,
                                                             plan.task)
            except ValueError as exc:
                return self._hold_reference(step, sample, controlled, locked, cyc.detected_step, str(exc))
            self._last = q
            return self._out(step, q, qd, qdd, controlled, plan.segment.path_time(t))
        if step < plan.end_step:
            return self._on_segment(step, sample, plan.segment.evaluate(t), plan.idx, locked, controlled,
                                    plan.target_path_time_s)
        tau = t - plan.path_time_offset_s
        pose, vel, acc = self._reference(tau)
        try:
            q, qd, qdd = track_task(self.kin, pose, vel, acc, plan.idx, locked, self._last, plan.task)
        except ValueError as exc:
            return self._hold_reference(step, sample, controlled, locked, cyc.detected_step, str(exc))
        self._last = q
        return self._out(step, q, qd, qdd, controlled, tau)

    def _on_segment(self, step: int, sample: JointSample, pva: tuple[np.ndarray, np.ndarray, np.ndarray],
                    idx: list[int] | np.ndarray, locked: dict[int, float], controlled: np.ndarray,
                    path_time_s: float) -> DesiredState:
        """The desired state on a joint-space recovery segment: the segment's position, velocity and
        acceleration [rad, rad/s, rad/s^2] on joints ``idx``, the measured position and zero rates on
        the others, locked joints at their lock angle."""
        p, v, a = pva
        q = sample.position.copy()
        qd, qdd = np.zeros(self.n), np.zeros(self.n)
        q[idx], qd[idx], qdd[idx] = p, v, a
        for j, ang in locked.items():
            q[j] = ang
        self._last = q
        return self._out(step, q, qd, qdd, controlled, path_time_s)

    def _hold_reference(self, step: int, sample: JointSample, controlled: np.ndarray,
                        locked: dict[int, float], k_d: int, problem: str) -> DesiredState:
        """No reference can follow the path: hold the last reference still (path time NaN)."""
        if not self.problem:
            self.problem = problem
        self._poly = None
        self._poly_for = k_d
        zeros = np.zeros(self.n)
        q = self._last.copy()
        for j, a in locked.items():
            q[j] = a
        return self._out(step, q, zeros, zeros, controlled, float("nan"))

    def _plan_emergency(self, step: int, sample: JointSample, k_e: int) -> None:
        """Stage II reference from the state measured one step before ``step``: 'hold' keeps that
        position; 'decelerate' brings every joint to rest by the emergency end with a 4-5-6 polynomial
        from (position extrapolated one step, measured velocity, zero acceleration) to rest, covering half
        the distance the joint would coast."""
        dt = self.dt_s
        self._hold = sample.position.copy()
        self._stop = None
        if self.emergency_reference == "decelerate" and k_e > step:
            duration = (k_e - step) * dt
            p0 = sample.position + sample.velocity * dt
            v0 = sample.velocity.copy()
            z = np.zeros(self.n)
            self._stop = QuinticSegment(step * dt, duration, p0, v0, z, p0 + 0.5 * v0 * duration, z, z)

    def _plan_recovery(self, sample: JointSample, mode: SupervisorOutput, idx: list[int],
                       locked: dict[int, float]) -> None:
        dt = self.dt_s
        t0 = mode.emergency_end_step * dt
        duration = (mode.recovery_end_step - mode.emergency_end_step) * dt
        if not mode.failed.any():  # partial failures only, compensated: back to the nominal joint motion
            q1, qd1, qdd1 = self.kin.nominal(mode.target_path_time_s)
        else:
            pose, vel, acc = self._reference(mode.target_path_time_s)
            q1, qd1, qdd1 = self.kin.track(pose, vel, acc, idx, locked, sample.position)
        q0 = sample.position[idx] + sample.velocity[idx] * dt
        self._poly = QuinticSegment(
            t0, duration, q0, sample.velocity[idx], np.zeros(len(idx)), q1[idx], qd1[idx], qdd1[idx]
        )
        self._poly_idx = idx
        self._poly_for = mode.detected_step

    def _out(self, step: int, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, controlled: np.ndarray,
             tau: float) -> DesiredState:
        if math.isfinite(tau):
            pose, vel, acc = self._reference(tau)
        else:
            pose = vel = acc = np.full(3, np.nan)
        return DesiredState(step, q, qd, qdd, controlled, float(tau), pose, vel, acc)


def build_planner_core(scenario: Scenario) -> PlannerCore:
    """The planner of a validated scenario."""
    kin = build_planner_kinematics(scenario)
    rec, dt = scenario.recovery, scenario.run.dt_s
    return PlannerCore(kin, dt, rec.emergency_reference, recovery=build_recovery_planner(scenario, kin),
                       strategy=Strategy.from_name(rec.strategy),
                       emergency_steps=scenario.steps(rec.emergency_s), track=build_track_recovery(scenario))
