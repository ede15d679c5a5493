"""Computed torque + PID (paper eq. 6) on the controlled joints, with the controller's own model.

tau_c = M^_c(q) (qdd_d + Kv e_dot + Kp e + KI int e) + h^_c(q, qd), e = q_d - q, on the controlled
coordinates of the current mode (serial: the free joints; five-bar: the active set), then
distributed onto all actuators by the model (serial: scatter; five-bar: eq. 2-4 with W). ``^`` is the
controller's model, built with the scenario's model error; with joints locked it is the reduced model
of that erroneous model.

First step after a detection: the mode of detection step k_d reaches the controller at step k_d + 1,
but the planner sees it only from step k_d + 2 (docs/ARCHITECTURE.md), so desired k_d + 1 still follows
the pre-failure plan. For that one step the controller takes the measured state as its reference
(position and velocity, zero acceleration: no feedback action), and the planner's stage II reference
starts from that state on the next step.

Integral term: e is integrated by the rectangle rule, int_k = int_{k-1} + e_k dt. It is reset to zero
whenever the controlled set, the set of joints treated as locked or the recovery stage changes (when
``controller.reset_integral_on_switch``, the default): the old integral belongs to another robot and
another reference. A joint treated as locked contributes nothing.

Torque limits (``robot.torque_limits_nm``): the commanded acceleration is scaled so that every
controlled joint stays within its limit (``torque_limits``); while it is scaled the integral is not
advanced (conditional integration, no wind-up). ``saturated_steps`` counts the steps it was scaled.
During a repositioning stage the serial arm's free joint is steered through the coupling
(``coupling_control``).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ft_controller.coupling_control import steering_command
from ft_controller.gains import Gains, gains_from_config
from ft_controller.partial_compensation import compensate, distribution_weights
from ft_controller.torque_limits import limited_computed_torque
from ft_msgs_py.codes import Stage
from ft_msgs_py.layouts import DesiredState, SupervisorOutput
from ft_msgs_py.samples import JointSample
from ft_robot_models.manipulator import Manipulator
from ft_robot_models.robots import build_manipulator
from ft_scenario.model import Scenario

_REPOSITION = Stage.REPOSITION


class ControllerCore:
    """One controller: call ``compute`` once per step with sample k, desired k and mode k-1."""

    def __init__(self, model: Manipulator, gains: Gains, dt_s: float, locks_failed_joints: bool,
                 reset_integral_on_switch: bool = True, distribution_epsilon: np.ndarray | None = None,
                 torque_limits: np.ndarray | None = None) -> None:
        self.model = model
        self.gains = gains
        self.dt_s = dt_s
        self.n = model.n
        self.locks_failed_joints = locks_failed_joints
        self.reset_integral_on_switch = reset_integral_on_switch
        # the homogeneous term's epsilon (five-bar, eq. 3); None = no secondary criterion (the paper's case)
        self._distribute_kw = {} if distribution_epsilon is None else {"epsilon": np.asarray(distribution_epsilon)}
        self.integral = np.zeros(self.n)
        self.torque_limits = None if torque_limits is None else np.asarray(torque_limits, dtype=float)
        self.saturated_steps = 0
        self._signature: tuple | None = None
        self._signature_of: tuple = (None, None)  # the plan and stage ``_signature`` was last checked for
        self.integral_resets: list[int] = []
        # per mode (failed, active, weights) and gains object: what compute derives from them (_plan)
        self._plan_key: tuple | None = None
        self._plan: _ModePlan | None = None

    def _plan_for(self, mode: SupervisorOutput) -> _ModePlan:
        """The mode's controlled set, failed joints, gains on the controlled set and distribution
        weights, rebuilt only when the mode's masks, weights or the gains object change."""
        plan = self._plan
        if plan is not None and mode.failed is plan.arrays[0] and mode.active is plan.arrays[1] and (
                mode.weights is plan.arrays[2]):  # the arrays the plan was made from (a mode's never change)
            if plan.gains is self.gains and plan.torque_limits is self.torque_limits:
                return plan
            key = self._plan_key
        else:
            key = (mode.failed.tobytes(), mode.active.tobytes(), mode.weights.tobytes())
        if key != self._plan_key or plan.gains is not self.gains or plan.torque_limits is not self.torque_limits:
            self._plan = _ModePlan(mode, self.gains, self.n, self.locks_failed_joints, self.torque_limits, self.dt_s)
            self._plan_key = key
        self._plan.arrays = (mode.failed, mode.active, mode.weights)
        return self._plan

    def compute(self, sample: JointSample, desired: DesiredState, mode: SupervisorOutput) -> np.ndarray:
        """Torque command [N m] for all n joints (0 for failed actuators)."""
        q, qd = sample.position, sample.velocity
        if mode.safe_stop:
            return np.zeros(self.n)
        if mode.detected_step >= 0 and desired.step <= mode.detected_step + 1:
            desired = replace(desired, position=q.copy(), velocity=qd.copy(), acceleration=np.zeros(self.n))
        if mode.stage == _REPOSITION and self.locks_failed_joints:
            return self._steer(sample, desired, mode)
        plan = self._plan_for(mode)
        failed, controlled = plan.failed, plan.controlled
        locked = {j: float(q[j]) for j in plan.failed_list} if self.locks_failed_joints and plan.failed_list else {}
        stage = mode.stage
        if plan is not self._signature_of[0] or stage is not self._signature_of[1]:  # else the same signature
            signature = (controlled, plan.locked_joints, int(stage))
            if signature != self._signature:
                if self.reset_integral_on_switch and self._signature is not None:
                    self.integral[:] = 0.0
                    self.integral_resets.append(sample.step)
                self._signature = signature
            self._signature_of = (plan, stage)
        idx, kv, kp, ki, dt = plan.idx, plan.kv, plan.kp, plan.ki, plan.dt
        if idx is None:  # every joint controlled: the same numbers without the gathers
            e = desired.position - q
            e_dot = desired.velocity - qd
            self.integral += e * dt
            accel = desired.acceleration + kv * e_dot + kp * e + ki * self.integral
        else:
            e = desired.position[idx] - q[idx]
            e_dot = desired.velocity[idx] - qd[idx]
            self.integral[idx] += e * dt
            accel = desired.acceleration[idx] + kv * e_dot + kp * e + ki * self.integral[idx]
        m_c, h_c = self.model.controlled_dynamics(q, qd, controlled, locked)
        if self.torque_limits is not None and self.locks_failed_joints:
            tau_c, scale = limited_computed_torque(m_c, accel, h_c, plan.limits)
            if scale < 1.0:
                if idx is None:
                    self.integral -= e * dt
                else:
                    self.integral[idx] -= e * dt
                self.saturated_steps += 1
        else:
            tau_c = m_c.dot(accel) + h_c  # ndarray.dot: matmul's numbers at half its call cost
        # weights = each actuator's estimated effectiveness; partial failures compensated
        tau = self.model.distribute(tau_c, q, controlled, plan.distribution, **self._distribute_kw)
        if not plan.healthy_weights:
            tau = compensate(tau, mode.weights, self.torque_limits)
        if plan.failed_list:
            tau[failed] = 0.0
        if self.torque_limits is not None and not self.locks_failed_joints:
            np.clip(tau, -self.torque_limits, self.torque_limits, out=tau)
        return tau


    def _steer(self, sample: JointSample, desired: DesiredState, mode: SupervisorOutput) -> np.ndarray:
        """Repositioning (serial): the failed joint whose brake is released is steered through the
        coupling (``coupling_control``); a failed joint still braked counts as locked."""
        q, qd = sample.position, sample.velocity
        passive = int(np.flatnonzero(mode.failed & ~mode.brake)[0])
        self._signature = ("reposition",)  # the next stage resets the integral (and records it)
        self._signature_of = (None, None)
        self.integral[:] = 0.0
        m, h = self.model.controlled_dynamics(q, qd, tuple(range(self.n)), {})
        tau = steering_command(m, h, passive, q, qd, desired.position, desired.velocity, desired.acceleration,
                               self.gains.kv, self.gains.kp, self.torque_limits)
        tau[mode.failed] = 0.0
        return tau


class _ModePlan:
    """What ``ControllerCore.compute`` derives from a mode's masks and weights and the gains: the
    failed joints, the controlled tuple, its indices (None when every joint is controlled), the gains
    and torque limits on it, the distribution weights and whether every actuator is at full strength;
    ``dt`` the period [s] as a vector on the controlled set (an array times an array of equal entries is
    the array times the scalar, element for element, at less cost)."""

    def __init__(self, mode: SupervisorOutput, gains: Gains, n: int, locks_failed_joints: bool,
                 torque_limits: np.ndarray | None, dt_s: float) -> None:
        self.failed = mode.failed.nonzero()[0]
        self.failed_list = self.failed.tolist()
        self.controlled = tuple(mode.active.nonzero()[0].tolist())
        self.locked_joints = tuple(sorted(self.failed_list)) if locks_failed_joints else ()
        all_joints = self.controlled == tuple(range(n))
        idx = np.array(self.controlled, dtype=int)
        self.idx = None if all_joints else idx
        self.kv, self.kp, self.ki = gains.kv[idx], gains.kp[idx], gains.ki[idx]
        self.dt = np.full(idx.shape[0], float(dt_s))
        self.gains, self.torque_limits = gains, torque_limits
        self.limits = None if torque_limits is None else torque_limits[idx]
        self.distribution = distribution_weights(mode.weights.copy())
        self.healthy_weights = bool((mode.weights == 1.0).all())
        self.arrays = (mode.failed, mode.active, mode.weights)  # the mode arrays last found to give this plan


def build_controller_core(scenario: Scenario) -> ControllerCore:
    """The controller of a validated scenario: its model carries ``controller.model_error``."""
    robot = scenario.robot
    ctl = scenario.controller
    model = build_manipulator(robot, ctl.model_error)
    gains = gains_from_config(ctl.gains, model.n)
    return ControllerCore(
        model,
        gains,
        scenario.run.dt_s,
        locks_failed_joints=robot.kind == "serial",
        reset_integral_on_switch=ctl.reset_integral_on_switch,
        distribution_epsilon=ctl.distribution_epsilon_nm if robot.kind == "fivebar" else None,
        torque_limits=robot.torque_limits_nm,
    )
