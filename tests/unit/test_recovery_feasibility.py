"""The serial recovery's feasibility decisions: the task choice, the recovery stretched for torque
limits, the acceleration scaling under limits, and when a repositioning is planned or refused."""

from __future__ import annotations

import numpy as np
import pytest

from ft_controller.torque_limits import acceleration_scale, limited_computed_torque
from ft_msgs_py.samples import JointSample
from ft_scenario.scenario import load_scenario
from ft_supervisor.planner_kinematics import build_planner_kinematics, check_path
from ft_supervisor.recovery_plan import TORQUE_MARGIN, build_recovery_planner

FAILED = np.array([False, False, True, False])
ACTIVE = ~FAILED
LOCK_AFTER_200MS = -4.892906871  # phi3 [rad] where the brake stops it after the paper's 200 ms drift


def planner(*overrides: str):
    s = load_scenario("serial_paper_gain1", list(overrides))
    return build_recovery_planner(s, build_planner_kinematics(s))


def sample_at(rp, t_s: float, phi3: float) -> JointSample:
    q = rp.kin.nominal(t_s)[0]
    q[2] = phi3
    return JointSample(int(round(t_s / rp.dt_s)) - 1, t_s, q, np.zeros(4), np.zeros(4))


def failure_point(end_step: int) -> float:
    return 4.7


def test_acceleration_scale_keeps_the_direction_within_limits() -> None:
    m = np.array([[2.0, 0.5], [0.5, 1.0]])
    accel, h = np.array([30.0, -20.0]), np.array([3.0, -1.0])
    limits = np.array([20.0, 10.0])
    tau, s = limited_computed_torque(m, accel, h, limits)
    assert 0.0 < s < 1.0
    assert np.all(np.abs(tau) <= limits + 1e-12) and np.max(np.abs(tau) / limits) == pytest.approx(1.0)
    assert np.allclose(np.linalg.solve(m, tau - h), s * accel)  # same direction, shorter
    assert limited_computed_torque(m, accel, h, None)[1] == 1.0
    assert acceleration_scale(np.array([1.0]), np.array([50.0]), np.array([10.0])) == 1.0  # bias alone too big


def test_auto_takes_the_pose_where_feasible_else_the_position() -> None:
    rp = planner()
    near = sample_at(rp, 4.72, rp.kin.nominal(4.72)[0][2])  # the 20 ms case: locked near the path's own angle
    task, problems = rp.choose_task(4.7, [0, 1, 3], {2: float(near.position[2])}, near.position)
    assert task == "pose" and problems == {}
    # phi4 (the wrist) locked 10 deg off its path angle: the pose is out of reach later on the path,
    # the position is not
    q = rp.kin.nominal(4.7)[0]
    locked = {3: float(q[3]) + np.radians(10.0)}
    q[3] = locked[3]
    task, problems = rp.choose_task(4.7, [0, 1, 2], locked, q)
    assert task == "position" and "unreachable" in problems["pose"]
    only_pose = planner("recovery.task=pose")
    assert only_pose.choose_task(4.7, [0, 1, 2], locked, q)[0] is None
    s = JointSample(4799, 4.799, q, np.zeros(4), np.zeros(4))
    plan = only_pose.plan(s, np.array([False, False, False, True]), np.array([True, True, True, False]), 4800,
                          failure_point, allow_reposition=False)
    assert plan.kind == "refuse" and "pose" in plan.task_problems
    plan = rp.plan(s, np.array([False, False, False, True]), np.array([True, True, True, False]), 4800,
                   failure_point, allow_reposition=False)
    assert plan.kind == "recover" and plan.task == "position"


def test_recovery_stretches_until_the_predicted_torque_fits_the_limits() -> None:
    free = planner("detection.latency_s=0.02")
    s = sample_at(free, 4.819, free.kin.nominal(4.72)[0][2])
    plan = free.plan(s, FAILED, ACTIVE, 4820, failure_point, allow_reposition=False)
    assert plan.kind == "recover" and plan.stretch == 1.0 and np.isnan(plan.predicted_peak_torque_ratio)
    tight = planner("detection.latency_s=0.02", "robot.torque_limits_nm=[91.6,55.8,29.4,9.0]")
    plan = tight.plan(s, FAILED, ACTIVE, 4820, failure_point, allow_reposition=False)
    assert plan.kind == "recover" and plan.stretch > 1.0
    assert plan.predicted_peak_torque_ratio <= TORQUE_MARGIN
    shorter = tight.recovery(s, [0, 1, 3], {2: float(s.position[2])}, 4820, failure_point, "pose")
    assert shorter.end_step == plan.end_step  # the same function gives the same plan (supervisor = planner)
    assert plan.end_step - plan.start_step <= tight.max_recovery_steps


def test_reposition_planned_where_the_brake_angle_is_infeasible() -> None:
    rp = planner("recovery.strategy=reposition")
    s = sample_at(rp, 5.0, LOCK_AFTER_200MS)
    plan = rp.plan(s, FAILED, ACTIVE, 5000, failure_point, allow_reposition=True)
    assert plan.kind == "reposition", plan.problem
    rep = plan.reposition
    assert "out of reach" in plan.problem  # why the brake's angle does not do
    assert rep.joint == 2 and rep.start_rad == LOCK_AFTER_200MS
    assert rep.margin_m >= 0.05 and rep.coupling_min >= 0.05
    assert abs(rep.predicted_error_rad) < np.radians(1.0)
    q = s.position.copy()
    q[2] = rep.target_rad
    assert check_path(rp.kin, 4.7, 10.0, [0, 1, 3], {2: LOCK_AFTER_200MS}, s.position) is not None
    assert check_path(rp.kin, 4.7, 10.0, [0, 1, 3], {2: rep.target_rad}, q, task=rep.task) is None
    assert plan.end_step == 5000 + round(rep.duration_s / rp.dt_s)


@pytest.mark.parametrize(("override", "reason"), [
    ("recovery.min_coupling=5", "coupling too weak"),
    ("robot.torque_limits_nm=[5,5,5,5]", "torque limits"),
    ("recovery.reposition_margin_m=1.5", "out of reach even with repositioning"),
])
def test_reposition_refused_with_its_reason(override: str, reason: str) -> None:
    rp = planner("recovery.strategy=reposition", override)
    plan = rp.plan(sample_at(rp, 5.0, LOCK_AFTER_200MS), FAILED, ACTIVE, 5000, failure_point,
                   allow_reposition=True)
    assert plan.kind == "refuse"
    assert "repositioning refused" in plan.problem and reason in plan.problem, plan.problem


def test_a_diverged_state_is_refused_not_planned() -> None:
    rp = planner("recovery.strategy=reposition")
    s = sample_at(rp, 5.0, LOCK_AFTER_200MS)
    s.position[1] = np.nan
    plan = rp.plan(s, FAILED, ACTIVE, 5000, failure_point, allow_reposition=True)
    assert plan.kind == "refuse" and "not finite" in plan.problem
    s.position[1] = 1e88  # finite, but a joint that spun up without bound during the drift
    plan = rp.plan(s, FAILED, ACTIVE, 5000, failure_point, allow_reposition=True)
    assert plan.kind == "refuse" and "diverged" in plan.problem
