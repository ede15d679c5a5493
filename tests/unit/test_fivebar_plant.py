"""FiveBarPlant: closure held, energy, faults, and agreement with the projected model dynamics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ft_robot_models.fivebar import PAPER_Q0_ACTIVE_DEG, FiveBarModel, paper_fivebar_geometry
from ft_sim.actuators import ActuatorBank, ActuatorFault
from ft_sim.fivebar_plant import FiveBarPlant

DT = 1e-3


@pytest.fixture(scope="module")
def model() -> FiveBarModel:
    return FiveBarModel(paper_fivebar_geometry())


@pytest.fixture(scope="module")
def q0(model: FiveBarModel) -> np.ndarray:
    qa = np.radians(PAPER_Q0_ACTIVE_DEG)
    return model.ik(model.ee_position(np.r_[qa, 0.0, 0.0]))


def make(model, q0, qd0=None, dt=DT, faults=(), **kw) -> FiveBarPlant:
    return FiveBarPlant(model, q0, np.zeros(4) if qd0 is None else qd0, dt, ActuatorBank(4, dt, faults), **kw)


def test_free_fall_keeps_closure_and_energy(model, q0) -> None:
    plant = make(model, q0)
    e0 = plant.energy()
    worst = 0.0
    for _ in range(2000):  # 2 s, zero torque: the mechanism swings down
        plant.step(np.zeros(4), None)
        worst = max(worst, plant.closure_error())
    assert worst < 1e-9
    assert np.max(np.abs(plant.q - q0)) > 0.5  # it really moved
    assert abs(plant.energy() - e0) < 1e-3
    assert plant.step_index == 2000 and plant.time_s == pytest.approx(2.0)
    np.testing.assert_allclose(model.closure_jacobian(plant.q) @ plant.qd, 0.0, atol=1e-12)


def test_viscous_friction_dissipates(model, q0) -> None:
    plant = make(model, q0, viscous_friction=np.full(4, 0.5))
    e = [plant.energy()]
    for _ in range(500):
        plant.step(np.zeros(4), None)
        e.append(plant.energy())
    assert np.all(np.diff(e) <= 1e-12)
    assert e[-1] < e[0] - 0.1


@pytest.mark.parametrize(
    ("active", "weights", "faults"),
    [
        ((0, 1), (1.0, 1.0, 1.0, 1.0), ()),
        ((0, 1), (1.0, 1.0, 1.0, 0.0), (ActuatorFault(3, 0.0, "full"),)),
        ((0, 2), (1.0, 0.0, 1.0, 0.0), (ActuatorFault(3, 0.0, "full"), ActuatorFault(1, 0.0, "full"))),
    ],
)
def test_gravity_compensation_holds_the_pose(model, q0, active, weights, faults) -> None:
    plant = make(model, q0, faults=faults)
    for _ in range(300):
        _, hc = model.controlled_dynamics(plant.q, plant.qd, active, {})
        plant.step(model.distribute(hc, plant.q, active, weights), None)
        assert plant.closure_error() < 1e-9
    np.testing.assert_allclose(plant.q, q0, atol=1e-9)
    for j, w in enumerate(weights):
        if w == 0.0:
            assert plant.applied_torque[j] == 0.0


@pytest.mark.parametrize("active", [(0, 1), (0, 2)])
def test_plant_acceleration_matches_projected_dynamics(model, q0, active) -> None:
    s = model.dependent_velocity_map(q0, active)
    qd0 = s @ np.array([0.3, -0.5])
    a = np.array([1.5, -2.0])
    mc, hc = model.controlled_dynamics(q0, qd0, active, {})
    weights = (1.0, 1.0, 1.0, 0.0)
    tau = model.distribute(mc @ a + hc, q0, active, weights)
    est = []
    for dt in (2e-5, 1e-5):
        plant = make(model, q0, qd0, dt=dt)
        plant.step(tau, None)
        est.append((plant.qd[list(active)] - qd0[list(active)]) / dt)
    richardson = 2.0 * est[1] - est[0]  # O(dt^2) estimate of the initial acceleration
    np.testing.assert_allclose(richardson, a, atol=1e-6)


def test_fault_events_health_and_applied_torque(model, q0) -> None:
    plant = make(model, q0, faults=(ActuatorFault(3, 0.002, "full"),))
    for _ in range(4):
        plant.step(np.full(4, 0.5), None)
    assert plant.events == [(2, "fault_onset", 3)]
    assert list(plant.health()) == [0, 0, 0, 2]
    np.testing.assert_array_equal(plant.applied_torque, [0.5, 0.5, 0.5, 0.0])


def test_brakes_are_ignored_and_locks_refused(model, q0) -> None:
    a, b = make(model, q0), make(model, q0)
    for _ in range(50):
        a.step(np.zeros(4), np.ones(4, dtype=bool))
        b.step(np.zeros(4), None)
    np.testing.assert_array_equal(a.q, b.q)
    assert not a.locked.any() and not a.brake_torque.any()
    with pytest.raises(NotImplementedError, match="never locks"):
        a.force_lock(1)


def test_bad_inputs(model, q0) -> None:
    plant = make(model, q0)
    with pytest.raises(ValueError, match="finite"):
        plant.step(np.array([0.0, math.inf, 0.0, 0.0]), None)
    with pytest.raises(ValueError, match="shape"):
        plant.step(np.zeros(3), None)
    with pytest.raises(ValueError, match="close the loop"):
        make(model, q0 + np.array([0.1, 0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="qd0"):
        make(model, q0, qd0=np.array([1.0, 0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="substeps"):
        make(model, q0, substeps=0)
    assert plant.step_index == 0


def test_substeps_agree(model, q0) -> None:
    a, b = make(model, q0), make(model, q0, substeps=4)
    for _ in range(200):
        a.step(np.zeros(4), None)
        b.step(np.zeros(4), None)
    np.testing.assert_allclose(a.q, b.q, atol=1e-8)
    assert b.closure_error() < 1e-12
