"""The simulator core: plant + actuators + faults + brake + sensors, one step per control period.

``sample()`` is the measured state of the current step k (effort = actuator torque applied over the
previous interval), ``truth()`` the actuators' ground truth, ``step(tau_cmd, mode)`` integrates
[t_k, t_{k+1}) with the command of step k under the supervisor's mode of step k-1 (brake commands
and required locks).

NaN guard: a command that is not n finite numbers never reaches the plant. The simulator records
an ``INVALID_COMMAND`` event and goes to a safe stop: every joint is braked to a standstill at once
and held (an ideal holding brake: the plant is no longer integrated, its velocities read 0).
``safe_stop(reason)`` does the same for a lost peer. State guard (``plant_guard``): a step whose new
state would be non-finite or faster than ``MAX_JOINT_SPEED_RAD_S`` is refused by the plant (its state stays
that of the step before); the simulator records a ``PLANT_DIVERGED`` event (joint, speed, command) and
goes to the same safe stop, the reason naming step, joint and speed.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

import numpy as np

from ft_msgs_py.codes import ActuatorHealth, Event
from ft_msgs_py.layouts import SupervisorOutput
from ft_msgs_py.samples import FaultTruth, JointSample
from ft_robot_models.robots import initial_joint_positions
from ft_scenario.model import Scenario
from ft_sim.actuators import ActuatorBank, ActuatorFault
from ft_sim.brake import BrakeModel
from ft_sim.plant_guard import MAX_JOINT_SPEED_RAD_S, PlantDiverged, all_finite
from ft_sim.sensors import SensorModel


class SimulatorCore:
    """One simulated robot. ``num_steps`` steps of ``dt_s`` make the run."""

    def __init__(self, plant: Any, sensor_model: SensorModel, num_steps: int) -> None:
        self.plant = plant
        self.sensor = sensor_model.make()
        self.n = plant.n
        self.joint_names = list(plant.joint_names)
        self.dt_s = plant.dt_s
        self.num_steps = num_steps
        self.step_index = 0
        self.safe_stopped = False
        self.safe_stop_reason = ""
        self._events: list[dict[str, Any]] = []
        self._plant_events_seen = 0
        self._frozen_effort = np.zeros(self.n)
        self._shape = (self.n,)
        # a mode's arrays never change once the supervisor returned it (``SupervisorOutput``): whether its
        # brake and lock masks have a joint set is looked at once per array
        self._brake_seen: np.ndarray | None = None
        self._brake_any = False
        self._lock_seen: np.ndarray | None = None
        self._lock_any = False
        # the truth's health changes only at a fault's onset step and with a plant event (a lock, a
        # release): kept, read-only, from one step to the next while neither happens
        self._onset_steps = {k for k, _ in plant.actuators.onset_steps()}
        self._health: np.ndarray | None = None
        self._health_step = -2
        self._health_events = -1

    @property
    def time_s(self) -> float:
        return self.step_index * self.dt_s

    def sample(self) -> JointSample:
        qd_true = np.zeros(self.n) if self.safe_stopped else self.plant.qd
        q, qd = self.sensor.measure(self.plant.q, qd_true)
        effort = self._frozen_effort if self.safe_stopped else self.plant.applied_torque
        k = self.step_index
        return JointSample(k, k * self.dt_s, q, qd, effort.copy())

    def truth(self) -> FaultTruth:
        """The actuators' ground truth now; its health array is read-only (shared by the steps over which
        it does not change)."""
        k, events = self.step_index, len(self.plant.events)
        if not (k == self._health_step + 1 and events == self._health_events and k not in self._onset_steps):
            health = self.plant.health().astype(int, copy=False)  # health(): a new array
            health.flags.writeable = False
            self._health, self._health_events = health, events
        self._health_step = k
        return FaultTruth(k, self._health)

    def ee_pose(self) -> np.ndarray:
        """True end-effector pose (x, y, phi) in the world frame."""
        return self.plant.tip_pose()

    def true_position(self) -> np.ndarray:
        """The plant's joint positions now [rad] (its state; copy before keeping it)."""
        return self.plant.q

    @property
    def has_ee_poses(self) -> bool:
        """Whether ``ee_poses`` works for this plant (the serial arm; the five-bar's pose is per step)."""
        return hasattr(self.plant, "tip_poses")

    def ee_poses(self, positions: np.ndarray) -> np.ndarray:
        """``ee_pose`` of each row of true joint positions (m, n) [rad] (``true_position`` kept at each
        step), shape (m, 3), bit for bit (``has_ee_poses`` plants only)."""
        return self.plant.tip_poses(positions)

    def pop_events(self) -> list[dict[str, Any]]:
        if not self._events and len(self.plant.events) == self._plant_events_seen:
            return []  # nothing new (most steps)
        new = self.plant.events[self._plant_events_seen:]
        self._plant_events_seen = len(self.plant.events)
        for step, what, joint in new:
            self._events.append(self._event_dict(step, what.upper(), joint=self.joint_names[joint]))
        out, self._events = self._events, []
        return out

    def _event_dict(self, step: int, event: str, **fields: Any) -> dict[str, Any]:
        return {"step": step, "time_s": round(step * self.dt_s, 9), "event": event, "source": "simulator",
                **fields}

    def safe_stop(self, reason: str) -> None:
        """Brake every joint to a standstill now and hold it (idempotent)."""
        if self.safe_stopped:
            return
        self.safe_stopped = True
        self.safe_stop_reason = reason
        self._frozen_effort = np.zeros(self.n)
        self._events.append(self._event_dict(self.step_index, Event.SAFE_STOP.name, reason=reason))

    def step(self, tau_cmd: np.ndarray, mode: SupervisorOutput) -> None:
        """Integrate [t_k, t_{k+1}) with command k under mode k-1."""
        tau = np.asarray(tau_cmd, dtype=float)
        # all_finite(tau), its finite sum first
        if not self.safe_stopped and (tau.shape != self._shape or not (
                math.isfinite(sum(tau.tolist())) or all_finite(tau))):
            self._events.append(self._event_dict(self.step_index, Event.INVALID_COMMAND.name,
                                                 command=[repr(float(x)) for x in np.ravel(tau)[: self.n]]))
            self.safe_stop(f"invalid torque command at step {self.step_index}: {np.ravel(tau).tolist()}")
        if mode.safe_stop and not self.safe_stopped:
            self.safe_stop(f"supervisor safe stop at step {mode.step}")
        if self.safe_stopped:
            self.step_index += 1
            return
        brake, lock = mode.brake, mode.lock
        if brake is not self._brake_seen:
            self._brake_seen, self._brake_any = brake, any(brake.tolist())
        if lock is not self._lock_seen:
            self._lock_seen, self._lock_any = lock, any(lock.tolist())
        if any(self.plant.locked.tolist()):
            released = self.plant.locked & ~brake & ~lock
            for j in np.flatnonzero(released):  # repositioning: the supervisor released a locked joint's brake
                self.plant.release(int(j))
        for j in np.flatnonzero(lock & ~self.plant.locked) if self._lock_any else ():
            speed = float(abs(self.plant.qd[j]))
            self.plant.force_lock(int(j))
            if speed > 0.0:
                self._events.append(self._event_dict(self.step_index, "FORCED_LOCK",
                                                     joint=self.joint_names[j], speed_rad_s=speed))
        try:
            # tau: n finite floats, checked above; the mode's brake mask n bools (None: no joint braked)
            self.plant.step(tau, brake if self._brake_any else None, checked=True)
        except PlantDiverged as exc:  # the plant kept the state before the step
            joint = self.joint_names[exc.joint] if exc.joint >= 0 else None
            self._events.append(self._event_dict(self.step_index, "PLANT_DIVERGED", joint=joint,
                                                 speed_rad_s=exc.speed_rad_s if np.isfinite(exc.speed_rad_s)
                                                 else None, command=[repr(float(x)) for x in tau]))
            self.safe_stop(f"plant state diverged at step {self.step_index}: {exc.detail} "
                           f"(command up to {float(np.max(np.abs(tau))):.4g} N m)")
        self.step_index += 1

    def locked_health(self) -> np.ndarray:
        h = self.plant.health().astype(int)
        h[self.plant.locked] = int(ActuatorHealth.LOCKED)
        return h


def faults_from_config(scenario: Scenario) -> list[ActuatorFault]:
    return [
        ActuatorFault(
            joint=j,
            time_s=f.time_s,
            kind=f.kind,
            effectiveness=f.effectiveness,
            torque_limit_nm=f.torque_limit_nm,
        )
        for f, j in zip(scenario.faults, scenario.fault_joints, strict=True)
    ]


def build_simulator_core(scenario: Scenario) -> SimulatorCore:
    """The simulator of a validated scenario (the TRUE robot: no model error)."""
    robot, run = scenario.robot, scenario.run
    dt = run.dt_s
    n = len(robot.joint_names)
    limits = robot.torque_limits_nm
    actuators = ActuatorBank(n, dt, faults_from_config(scenario),
                             None if limits is None else np.asarray(limits, dtype=float))
    brake = BrakeModel(**asdict(scenario.brake))
    viscous = robot.viscous_friction_nms_per_rad
    coulomb = robot.coulomb_friction_nm
    viscous = None if viscous is None else np.asarray(viscous, float)
    coulomb = None if coulomb is None else np.asarray(coulomb, float)
    q0 = initial_joint_positions(scenario)
    qd0 = np.zeros(n)
    if robot.kind == "serial":
        from ft_robot_models.robots import serial_dynamics  # noqa: PLC0415
        from ft_sim.serial_plant import SerialPlant  # noqa: PLC0415

        plant = SerialPlant(serial_dynamics(robot), q0, qd0, dt, actuators, brake=brake,
                            substeps=run.substeps, viscous_friction=viscous, coulomb_friction=coulomb,
                            max_speed_rad_s=MAX_JOINT_SPEED_RAD_S)
    else:
        from ft_robot_models.robots import build_manipulator  # noqa: PLC0415
        from ft_sim.fivebar_plant import FiveBarPlant  # noqa: PLC0415

        plant = FiveBarPlant(build_manipulator(robot), q0, qd0, dt, actuators, brake=brake,
                             substeps=run.substeps, viscous_friction=viscous, coulomb_friction=coulomb,
                            max_speed_rad_s=MAX_JOINT_SPEED_RAD_S)
    return SimulatorCore(plant, SensorModel(**asdict(scenario.sensors)), scenario.num_steps)
