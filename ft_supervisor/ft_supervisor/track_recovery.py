"""Strategy ``track`` (serial arm): keep following the moving path with the healthy joints once the failed
joint is locked, without first stopping the arm.

Stage II ends when the measured state says the brake has done its work: the first step after
``REST_STEPS`` consecutive samples (taken after the detection) in which every failed joint reads
|qd| <= the rest speed; ``recovery.emergency_s`` stays the longest stage II (the joint is then forced
locked, as for the other strategies). The rest speed is the brake's lock speed plus
``noise_sigmas`` standard deviations of the velocity sensor noise (a locked joint reads its noise).

Stage III is a blend onto the path on the original clock (path time tau = t - offset, the offset of the
earlier failures; nothing is delayed): the joint reference is the locked arm's inverse kinematics of
the moving path point plus a joint offset e(t) that starts at the measured mismatch (position
extrapolated by one step, velocity; zero offset acceleration) and ends at zero with zero rates
(``QuinticSegment``, the 4-5-6 form of the recovery polynomial, applied to the offset). The end
effector is then off the moving path point by J e(t) only, not by a joint-space interpolation between
two of its points.

Blend duration, from the measured mismatch: the shortest T (at least ``MIN_BLEND_STEPS`` control
periods, at most ``recovery.max_recovery_s``) whose offset keeps |e''| <= ``recovery.
track_max_accel_rad_s2`` on every joint (``blend_duration``): a small mismatch blends fast, a large one
slowly. With ``robot.torque_limits_nm`` it is then stretched like the recovery polynomial until the
controller's model predicts torques within ``TORQUE_MARGIN`` x the limits along it. If the locked arm
cannot follow the path from the blend's start to its end (``check_path``, every task allowed), the
plan is a refusal with the reason (safe stop), as for the other strategies.

Both the supervisor and the planner evaluate the rest rule on the same samples (``RestWatch``, fed the
samples after the detection step) and make the same plan from the same sample, as for the other
strategies (docs/ARCHITECTURE.md: the planner hears of a decision one step after the controller).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import cache
from typing import Any

import numpy as np

from ft_msgs_py.codes import Event
from ft_msgs_py.layouts import SupervisorOutput
from ft_msgs_py.samples import JointSample
from ft_scenario.model import Scenario
from ft_supervisor.planner_kinematics import track_task
from ft_supervisor.recovery_plan import STRETCH_FACTOR, TORQUE_MARGIN, RecoveryPlan, RecoveryPlanner
from ft_supervisor.trajectories import QuinticSegment

REST_STEPS = 3  # consecutive samples at rest that end stage II (the momentum detector's debounce)
MIN_BLEND_STEPS = 10  # the shortest blend [control periods]
STEP_FACTOR = 1.05  # blend durations tried: each 5 % longer than the last
ACCEL_SAMPLES = 101


class RestWatch:
    """Counts the consecutive samples after a detection in which every failed joint reads at rest."""

    def __init__(self, rest_speed_rad_s: float, steps: int = REST_STEPS) -> None:
        self.rest_speed_rad_s = rest_speed_rad_s
        self.steps = steps
        self._key = -1
        self._count = 0
        self._last_step = -1

    def at_rest_after(self, sample: JointSample, detected_step: int, failed: np.ndarray) -> bool:
        """Feed sample k (k > ``detected_step``); True when samples k - steps + 1 .. k all read the failed
        joints at rest (stage II may end at step k + 1). Feeding a step twice counts it once."""
        if detected_step != self._key:
            self._key, self._count, self._last_step = detected_step, 0, -1
        k = sample.step
        if k <= detected_step or k == self._last_step:
            return self._count >= self.steps
        self._last_step = k
        v = sample.velocity[failed]
        if v.size and np.all(np.abs(v) <= self.rest_speed_rad_s):
            self._count += 1
        else:
            self._count = 0
        return self._count >= self.steps


class PathOffsetSegment:
    """The blend: joints ``idx`` follow ik(tau(t)) + e(t), e a ``QuinticSegment`` from the measured
    mismatch to zero over [t0, t0 + T]."""

    def __init__(self, offset: QuinticSegment, path_offset_s: float) -> None:
        self.offset = offset
        self.path_offset_s = path_offset_s
        self.t0_s = offset.t0_s
        self.t_end_s = offset.t_end_s

    def path_time(self, t: float) -> float:
        return t - self.path_offset_s


@cache
def _unit_offset_accelerations() -> tuple[np.ndarray, np.ndarray]:
    """d2e/dx2 at ``ACCEL_SAMPLES`` points of x = (t - t0) / T in [0, 1] of the blend over T = 1 s from a
    unit position offset and from a unit velocity offset: e''(t) = e0 A(x) / T^2 + ev0 B(x) / T."""
    x = np.linspace(0.0, 1.0, ACCEL_SAMPLES)
    a = QuinticSegment(0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    b = QuinticSegment(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    # evaluate is clamped at the ends: x = 1 gives the end state (acceleration 0, as the polynomial)
    return (np.array([float(a.evaluate(float(t))[2][0]) for t in x]),
            np.array([float(b.evaluate(float(t))[2][0]) for t in x]))


def blend_duration(e0: np.ndarray, ev0: np.ndarray, max_accel_rad_s2: float, dt_s: float, min_steps: int,
                   max_steps: int) -> int:
    """The shortest blend [steps] in [``min_steps``, ``max_steps``] whose offset e(t) (from ``e0`` [rad],
    ``ev0`` [rad/s], zero acceleration, to rest at zero) keeps |e''| <= ``max_accel_rad_s2`` on every joint
    (``max_steps`` if none does). Candidates grow by ``STEP_FACTOR``; e'' is sampled at ``ACCEL_SAMPLES``
    points of each candidate."""
    shape_e0, shape_v0 = _unit_offset_accelerations()
    steps = max(1, min_steps)
    while steps < max_steps:
        t = steps * dt_s
        acc = (np.outer(e0, shape_e0) / t + np.outer(ev0, shape_v0)) / t
        if float(np.max(np.abs(acc))) <= max_accel_rad_s2:
            return steps
        steps = min(max_steps, max(steps + 1, int(math.ceil(steps * STEP_FACTOR))))
    return max_steps


def track_plan(planner: RecoveryPlanner, sample: JointSample, failed: np.ndarray, active: np.ndarray,
               start_step: int, path_offset_s: float, max_accel_rad_s2: float,
               tasks: Sequence[str] | None = None) -> RecoveryPlan:
    """The ``track`` plan for the emergency end ``start_step`` from the sample of step ``start_step - 1``:
    the blend onto the path at tau = t - ``path_offset_s``, or a refusal with its reason."""
    q, qd = sample.position, sample.velocity
    dt = planner.dt_s
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
        return RecoveryPlan("refuse", start_step, start_step,
                            problem="the measured state is not finite (the arm diverged before the plan)")
    locked = {int(j): float(q[j]) for j in np.flatnonzero(failed)}
    idx = [int(i) for i in np.flatnonzero(active)]
    tau0 = min(start_step * dt - path_offset_s, planner.trajectory_end_s)
    task, problems = planner.choose_task(tau0, idx, locked, q, tasks)
    if task is None:
        reason = "; ".join(f"{t}: {p}" for t, p in problems.items())
        return RecoveryPlan("refuse", start_step, start_step, problem=reason, task_problems=problems)
    pose, vel, acc = planner.kin.path(tau0)
    q_ik, qd_ik, qdd_ik = track_task(planner.kin, pose, vel, acc, idx, locked, q, task)
    e0 = q[idx] + qd[idx] * dt - q_ik[idx]
    ev0 = qd[idx] - qd_ik[idx]
    steps = first = blend_duration(e0, ev0, max_accel_rad_s2, dt, MIN_BLEND_STEPS, planner.max_recovery_steps)
    z = np.zeros(len(idx))
    while True:
        seg = QuinticSegment(start_step * dt, steps * dt, e0, ev0, z, z, z, z)
        ratio = _peak_torque_ratio(planner, seg, idx, locked, q, path_offset_s, task, q_ik)
        if not ratio > TORQUE_MARGIN or steps >= planner.max_recovery_steps:
            break
        steps = min(planner.max_recovery_steps, int(math.ceil(steps * STRETCH_FACTOR)))
    end = start_step + steps
    tau_end = min(end * dt - path_offset_s, planner.trajectory_end_s)
    return RecoveryPlan("recover", start_step, end, task=task, idx=idx,
                        segment=PathOffsetSegment(seg, path_offset_s), target_path_time_s=tau_end,
                        path_time_offset_s=path_offset_s, stretch=steps / first,
                        predicted_peak_torque_ratio=ratio, task_problems=problems)


def blend_reference(kin: object, seg: PathOffsetSegment, t: float, idx: Sequence[int],
                    locked: Mapping[int, float], q_guess: np.ndarray, task: str
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(q, qd, qdd) of the blend at time t [s] (joints ``idx``: ik + offset; locked joints at their
    angle) and the inverse kinematics' own q (the next step's guess)."""
    pose, vel, acc = kin.path(seg.path_time(t))
    q, qd, qdd = track_task(kin, pose, vel, acc, idx, locked, q_guess, task)
    q_ik = q.copy()
    e, ev, ea = seg.offset.evaluate(t)
    q[idx] += e
    qd[idx] += ev
    qdd[idx] += ea
    return q, qd, qdd, q_ik


def _peak_torque_ratio(planner: RecoveryPlanner, seg: QuinticSegment, idx: list[int],
                       locked: Mapping[int, float], q_full: np.ndarray, path_offset_s: float, task: str,
                       q_ik0: np.ndarray) -> float:
    """max |tau_i| / limit_i along the blend by the controller's model (nan without limits)."""
    if planner.torque_limits is None or planner.model is None:
        return math.nan
    from ft_supervisor.recovery_plan import TORQUE_SAMPLES  # noqa: PLC0415

    lim = planner.torque_limits[idx]
    blend = PathOffsetSegment(seg, path_offset_s)
    guess = q_ik0.copy()
    worst = 0.0
    ctl = tuple(idx)
    for t in np.linspace(seg.t0_s, seg.t_end_s, TORQUE_SAMPLES):
        q, qd, qdd, guess = blend_reference(planner.kin, blend, float(t), idx, locked, guess, task)
        m_c, h_c = planner.model.controlled_dynamics(q, qd, ctl, locked)
        worst = max(worst, float(np.max(np.abs(m_c @ qdd[idx] + h_c) / lim)))
    return worst


class TrackRecovery:
    """The ``track`` strategy of one consumer (the supervisor's stages or the planner; each holds its own
    rest counter, fed the same samples): stage II's end and the plan. ``emergency_steps``: the longest
    wait for the brake before the joint is forced locked; stage II ends at the latest ``emergency_steps``
    after that."""

    def __init__(self, rest_speed_rad_s: float, max_accel_rad_s2: float, emergency_steps: int) -> None:
        self.rest = RestWatch(rest_speed_rad_s)
        self.max_accel_rad_s2 = max_accel_rad_s2
        self.emergency_steps = emergency_steps
        self._speed: np.ndarray | None = None  # |qd| of the last sample in stage II

    def longest_end(self, detected_step: int) -> int:
        """The latest emergency end of a detection at ``detected_step``."""
        return detected_step + 2 * self.emergency_steps

    def at_rest_after(self, sample: JointSample, detected_step: int, failed: np.ndarray) -> bool:
        return self.rest.at_rest_after(sample, detected_step, failed)

    def stage_two(self, sup: Any, m: SupervisorOutput, k: int, sample: JointSample, cyc: Any,
                  recovery_steps: int) -> None:
        """The supervisor's stage II at step k: the failed joints are forced locked ``emergency_steps``
        after the detection if the brake has not stopped them; stage II ends at k + 1 once the samples
        read them at rest."""
        speed = np.abs(sample.velocity)
        slipping = self._speed is not None and k > cyc.detected_step + 1
        for j in np.flatnonzero(m.brake & ~m.lock):
            if k == cyc.detected_step + self.emergency_steps:
                reason = "brake did not stop it"
            elif slipping and speed[j] > self._speed[j] and speed[j] > self.rest.rest_speed_rad_s:
                reason = "brake overcome: the joint speeds up"
            else:
                continue
            m.lock[j] = True
            sup.emit(k, Event.JOINT_LOCKED, joint=sup.joint_names[j], reason=reason,
                     speed_rad_s=round(float(sample.velocity[j]), 9))
        self._speed = speed
        if k < cyc.emergency_end_step - 1 and self.at_rest_after(sample, cyc.detected_step, m.failed):
            cyc.emergency_end_step = m.emergency_end_step = k + 1
            m.recovery_end_step = k + 1 + recovery_steps

    def plan(self, planner: RecoveryPlanner, sample: JointSample, failed: np.ndarray, active: np.ndarray,
             start_step: int, path_offset_s: float) -> RecoveryPlan:
        return track_plan(planner, sample, failed, active, start_step, path_offset_s, self.max_accel_rad_s2)


def build_track_recovery(scenario: Scenario) -> TrackRecovery | None:
    """The ``track`` strategy of a validated scenario (None for another strategy). Rest speed: the brake's
    lock speed + ``detection.noise_sigmas`` x the velocity sensor noise (a locked joint reads its noise)."""
    rec = scenario.recovery
    if rec.strategy != "track":
        return None
    speed = (scenario.brake.lock_speed_rad_s
             + scenario.detection.noise_sigmas * scenario.sensors.velocity_noise_std_rad_s)
    return TrackRecovery(speed, rec.track_max_accel_rad_s2, scenario.steps(rec.emergency_s))
