"""A free-swinging joint of the 4R steered to a target angle through the coupling with the healthy
joints (``coupling_control``), in the plant (no model error in the plant, 1 % in the controller),
without gravity and with it; and the supervisor's prediction of that steering."""

from __future__ import annotations

import numpy as np
import pytest

from ft_controller.coupling_control import steering_command
from ft_controller.gains import gains_from_config
from ft_robot_models.robots import build_manipulator, serial_dynamics
from ft_scenario.model import ModelError
from ft_scenario.scenario import load_scenario
from ft_sim.actuators import ActuatorBank, ActuatorFault
from ft_sim.serial_plant import SerialPlant
from ft_supervisor.reposition import Repositioner, steering_segment

DT = 1e-3
Q0 = np.radians([13.0, 9.0, 26.0, 9.0])
NO_BRAKE = np.zeros(4, dtype=bool)


def steer(gravity: float, joint: int, delta_rad: float, duration_s: float, control: bool = True):
    robot = load_scenario("serial_nominal", [f"robot.gravity_m_s2={gravity}"]).robot
    plant = SerialPlant(serial_dynamics(robot), Q0, np.zeros(4), DT,
                        ActuatorBank(4, DT, [ActuatorFault(joint, 0.0, "full")]))
    model = build_manipulator(robot, ModelError(inertia=0.01, com=0.01, mass=0.0))
    gains = gains_from_config("I", 4)
    target = float(Q0[joint]) + delta_rad
    seg = steering_segment(0.0, duration_s, float(Q0[joint]), 0.0, target)
    q_d, zero = Q0.copy(), np.zeros(4)
    peak = 0.0
    for k in range(int(round((duration_s + 0.05) / DT))):
        p, v, a = seg.evaluate(k * DT)
        q_d[joint] = p[0]
        qd_d, qdd_d = zero.copy(), zero.copy()
        qd_d[joint], qdd_d[joint] = v[0], a[0]
        tau = np.zeros(4)
        if control:
            m, h = model.controlled_dynamics(plant.q, plant.qd, (0, 1, 2, 3), {})
            tau = steering_command(m, h, joint, plant.q, plant.qd, q_d, qd_d, qdd_d, gains.kv, gains.kp)
        peak = max(peak, float(np.abs(tau).max()))
        plant.step(tau, NO_BRAKE)
        assert plant.applied_torque[joint] == 0.0
    return plant, target, peak, model, gains


@pytest.mark.parametrize("gravity", [0.0, 9.81])
@pytest.mark.parametrize(("joint", "delta"), [(2, -1.0), (3, 0.8), (0, 0.5)])
def test_free_joint_reaches_its_target_through_the_coupling(gravity: float, joint: int, delta: float) -> None:
    plant, target, peak, _, _ = steer(gravity, joint, delta, 0.8)
    assert abs(plant.q[joint] - target) < np.radians(0.5), np.degrees(plant.q[joint] - target)
    assert abs(plant.qd[joint]) < 0.05
    assert peak < 1e3


def test_without_the_steering_the_free_joint_does_not_go_there() -> None:
    """No gravity, no torque: the arm stays at rest; with gravity the free joint falls elsewhere."""
    plant, target, _, _, _ = steer(0.0, 2, -1.0, 0.8, control=False)
    assert np.allclose(plant.q, Q0)
    plant, target, _, _, _ = steer(9.81, 2, -1.0, 0.8, control=False)
    assert abs(plant.q[2] - target) > np.radians(20.0)


def test_prediction_matches_the_plant() -> None:
    """The supervisor's rollout (the controller's model as the plant, 2 ms steps) ends within 1 deg of
    where the real plant ends, with the same coupling measure at the start."""
    plant, target, peak, model, gains = steer(9.81, 2, -1.0, 0.8)
    rep = Repositioner(model, gains.kv, gains.kp, DT, 1.5, 0.05, 0.05, None)
    pred = rep.rollout(2, Q0, np.zeros(4), target, 0.8)
    assert pred["problem"] == ""
    assert abs(pred["error"] - (plant.q[2] - target)) < np.radians(1.0)
    assert max(pred["peak"]) == pytest.approx(peak, rel=0.2)
