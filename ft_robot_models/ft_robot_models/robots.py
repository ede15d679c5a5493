"""Robots from a scenario's ``robot`` section: the true plant model, or the controller's model with
the scenario's model error (inertia, centre-of-mass position and mass scaled by 1 + error)."""

from __future__ import annotations

import numpy as np

from ft_robot_models import serial_robot
from ft_robot_models.manipulator import SerialManipulator
from ft_robot_models.robot_model import RobotDynamics
from ft_robot_models.urdf import PlanarLink, slender_rod_mass
from ft_scenario.model import ModelError, Robot, Scenario

NO_ERROR = ModelError()


def link_parameters(robot: Robot, model_error: ModelError = NO_ERROR) -> list[PlanarLink]:
    """Links of the robot section; masses default to slender rods (12 Izz / L^2) of the TRUE inertia,
    then every parameter is scaled by its model error: Izz (1 + e_inertia), CoM (1 + e_com), m (1 + e_mass)."""
    lengths = robot.lengths_m
    izz = robot.izz_kgm2
    masses = robot.masses_kg or [slender_rod_mass(i, length) for i, length in zip(izz, lengths, strict=True)]
    com = robot.com_fraction
    e_i, e_c, e_m = float(model_error.inertia), float(model_error.com), float(model_error.mass)
    return [
        PlanarLink(length=lengths[i], mass=masses[i] * (1 + e_m), izz=izz[i] * (1 + e_i),
                   com_fraction=com[i] * (1 + e_c))
        for i in range(len(lengths))
    ]


def serial_dynamics(robot: Robot, model_error: ModelError = NO_ERROR) -> RobotDynamics:
    """Pinocchio dynamics of the serial robot of the scenario (gravity along -y)."""
    return serial_robot.serial_dynamics(link_parameters(robot, model_error), robot.joint_names,
                                        robot.gravity_m_s2)


def _friction(robot: Robot) -> tuple[np.ndarray | None, np.ndarray | None]:
    v = robot.viscous_friction_nms_per_rad
    c = robot.coulomb_friction_nm
    return (None if v is None else np.asarray(v, float), None if c is None else np.asarray(c, float))


def build_manipulator(robot: Robot, model_error: ModelError = NO_ERROR):
    """The model interface (``ft_robot_models.manipulator.Manipulator``) of the scenario's robot."""
    viscous, coulomb = _friction(robot)
    if robot.kind == "serial":
        return SerialManipulator(serial_dynamics(robot, model_error), viscous, coulomb)
    if robot.kind == "fivebar":
        from ft_robot_models.fivebar import FiveBarModel  # noqa: PLC0415 (five-bar loaded on demand)

        return FiveBarModel(fivebar_geometry(robot, model_error))
    raise ValueError(f"robot.kind: unknown robot kind {robot.kind!r}")


def fivebar_geometry(robot: Robot, model_error: ModelError = NO_ERROR):
    """The five-bar geometry of the scenario (lengths, inertias, masses with model error); leg 1's elbow
    branch is FiveBarGeometry's default (-1, the paper's start). ValueError names a missing field."""
    from ft_robot_models.fivebar import FiveBarGeometry  # noqa: PLC0415

    for key in ("base_separation_m", "leg2_elbow"):
        if getattr(robot, key) is None:
            raise ValueError(f"robot.{key}: required for the five-bar (got {getattr(robot, key)!r})")
    links = link_parameters(robot, model_error)
    return FiveBarGeometry(
        lengths=tuple(lk.length for lk in links),
        izz=tuple(lk.izz for lk in links),
        masses=tuple(lk.mass for lk in links),
        com_fractions=tuple(lk.com_fraction for lk in links),
        base_separation_m=float(robot.base_separation_m),
        leg2_elbow=int(robot.leg2_elbow),
        joint_names=tuple(robot.joint_names),
        gravity_m_s2=float(robot.gravity_m_s2),
    )


def nominal_endpoints(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Start and end [rad] of the nominal motion's joints (``trajectory.joints``) and their indices."""
    traj = scenario.trajectory
    idx = list(scenario.trajectory_indices)
    return np.deg2rad(traj.start_deg), np.deg2rad(traj.end_deg), idx


def initial_joint_positions(scenario: Scenario) -> np.ndarray:
    """All n joint angles at t = 0 [rad]: the nominal motion's start; the five-bar's dependent joints
    from the loop closure on the configured branch."""
    robot = scenario.robot
    start, _, idx = nominal_endpoints(scenario)
    if robot.kind == "serial":
        q = np.zeros(len(robot.joint_names))
        q[idx] = start
        return q
    model = build_manipulator(robot)
    return model.configuration_from_active(start, tuple(idx))
