"""SerialPlant on the paper's 4R: faults, brake and lock, reduced-model switch, bookkeeping, bad input.

Exact comparisons (==) where the plant promises exactness (fault torque, locked joint, time);
stated bounds elsewhere.
"""

import numpy as np
import pytest
from pinocchio_frames import pinocchio_tip_pose

from ft_msgs_py.codes import ActuatorHealth
from ft_robot_models.serial_robot import serial_dynamics, serial_urdf, shipped_serial_urdf
from ft_robot_models.urdf import PlanarLink
from ft_sim.actuators import ActuatorBank, ActuatorFault
from ft_sim.integrators import rk4_second_order
from ft_sim.serial_plant import SerialPlant

DT = 1e-3
Q0 = np.radians([13.0, 9.0, 26.0, 9.0])  # about the paper's pose at 4.7 s
NO_BRAKE = np.zeros(4, dtype=bool)


def _plant(faults=(), **kwargs) -> SerialPlant:
    return SerialPlant(serial_dynamics(), Q0, np.zeros(4), DT, ActuatorBank(4, DT, faults), **kwargs)


def test_shipped_urdf_is_generated() -> None:
    assert shipped_serial_urdf() == serial_urdf()


def test_full_fault_zero_torque_from_onset_and_bookkeeping() -> None:
    plant = _plant([ActuatorFault(2, 4.7, "full")])
    tau = np.array([1.0, 2.0, 3.0, 4.0])
    for k in range(4710):
        assert plant.step_index == k and plant.time_s == k * DT
        plant.step(tau, NO_BRAKE)
        expected = 0.0 if k >= 4700 else 3.0
        assert plant.applied_torque[2] == expected, k
        assert np.array_equal(plant.applied_torque[[0, 1, 3]], tau[[0, 1, 3]])
    assert plant.step_index == 4710 and plant.time_s == 4710 * DT
    assert plant.events == [(4700, "fault_onset", 2)]
    assert plant.health()[2] == ActuatorHealth.FAILED


def test_partial_fault_in_plant() -> None:
    plant = _plant([ActuatorFault(0, 0.0, "partial", effectiveness=0.4, torque_limit_nm=2.0)])
    plant.step(np.array([4.0, 1.0, 1.0, 1.0]), NO_BRAKE)
    assert plant.applied_torque[0] == 1.6
    plant.step(np.array([-10.0, 1.0, 1.0, 1.0]), NO_BRAKE)
    assert plant.applied_torque[0] == -2.0
    assert plant.health()[0] == ActuatorHealth.PARTIAL


def test_brake_stops_and_locks_swinging_failed_joint() -> None:
    """After 0.2 s free swing (the paper's stage I) phi3 moves at several rad/s; the default brake locks
    it within 0.1 s (measured: 39 ms). Afterwards qd3 == 0 exactly and q3 stays at its lock angle."""
    drift = 200
    plant = _plant([ActuatorFault(2, 0.0, "full")])
    dyn = plant.dynamics
    for _ in range(drift):
        plant.step(dyn.gravity(plant.q), NO_BRAKE)
    assert abs(plant.qd[2]) > 1.0, "phi3 must be swinging when the brake engages"
    sign = np.sign(plant.qd[2])
    brake = np.array([False, False, True, False])
    plant.step(dyn.gravity(plant.q), brake)
    assert plant.brake_torque[2] == -sign * 100.0  # saturated: the brake's full capacity
    assert np.array_equal(plant.brake_torque[[0, 1, 3]], np.zeros(3))
    lock_step = None
    for _ in range(99):
        if plant.locked[2]:
            break
        plant.step(dyn.gravity(plant.q), brake)
    assert plant.locked[2], "phi3 not locked within 0.1 s of braking"
    lock_step = plant.step_index
    q_lock = plant.q[2]
    assert plant.qd[2] == 0.0
    assert plant.health()[2] == ActuatorHealth.LOCKED
    for _ in range(300):
        plant.step(dyn.gravity(plant.q), brake)
        assert plant.qd[2] == 0.0 and plant.q[2] == q_lock and plant.brake_torque[2] == 0.0
    assert np.any(np.abs(plant.qd) > 1e-3), "the other joints keep moving"
    expected = [(0, "fault_onset", 2), (drift, "brake_engaged", 2), (lock_step, "joint_locked", 2)]
    assert plant.events == expected


def test_brake_on_resting_failed_joint_locks_at_once() -> None:
    """Released at rest with phi3 failed and braked from step 0: phi3 locks at once and never moves."""
    plant = _plant([ActuatorFault(2, 0.0, "full")])
    brake = np.array([False, False, True, False])
    for _ in range(100):
        plant.step(plant.dynamics.gravity(plant.q), brake)
        assert plant.q[2] == Q0[2] and plant.qd[2] == 0.0
    assert plant.events == [(0, "fault_onset", 2), (0, "brake_engaged", 2), (0, "joint_locked", 2)]
    # with phi3 locked, full-model gravity compensation holds the reduced robot: all at rest (round-off)
    assert np.max(np.abs(plant.qd)) < 1e-12


def test_brake_ignored_on_healthy_joint() -> None:
    a, b = _plant(), _plant()
    tau = np.array([5.0, 2.0, 0.5, 0.2])
    for _ in range(50):
        a.step(tau, NO_BRAKE)
        b.step(tau, np.ones(4, dtype=bool))
    assert np.array_equal(a.q, b.q) and np.array_equal(a.qd, b.qd)
    assert b.events == [] and not b.locked.any() and np.array_equal(b.brake_torque, np.zeros(4))


def test_brake_acts_on_partial_joint() -> None:
    """A partially failed joint is braked too; at 20 rad/s the first step stays saturated (-100 N m)."""
    plant = SerialPlant(serial_dynamics(), Q0, np.array([0.0, 0.0, 20.0, 0.0]), DT,
                        ActuatorBank(4, DT, [ActuatorFault(2, 0.0, "partial", effectiveness=0.5)]))
    plant.step(np.zeros(4), np.array([False, False, True, False]))
    assert plant.brake_torque[2] == -100.0
    assert plant.events == [(0, "fault_onset", 2), (0, "brake_engaged", 2)]


def test_locked_plant_integrates_reduced_robot() -> None:
    """phi3 locked at rest: the free joints follow RK4 of the reduced 3-joint robot (1e-12 rad)."""
    plant = _plant()
    plant.force_lock(2)
    assert plant.events == [(0, "joint_locked", 2)]
    red = plant.dynamics.reduced({2: Q0[2]})
    q, qd = Q0[[0, 1, 3]], np.zeros(3)
    tau = np.array([1.0, 0.5, -0.3, 0.2])
    for _ in range(200):
        plant.step(tau, NO_BRAKE)
        q, qd = rk4_second_order(lambda a, b: red.forward_dynamics(a, b, tau[[0, 1, 3]]), q, qd, DT)
    assert np.allclose(plant.q[[0, 1, 3]], q, atol=1e-12, rtol=0)
    assert np.allclose(plant.qd[[0, 1, 3]], qd, atol=1e-12, rtol=0)
    assert plant.q[2] == Q0[2] and plant.qd[2] == 0.0
    np.testing.assert_allclose(plant.tip_pose(), pinocchio_tip_pose(plant.dynamics, plant.q), rtol=0, atol=1e-14)


def test_force_lock_keeps_free_joint_momentum() -> None:
    """Locking a moving joint is an inelastic impact: M[free, :] qd is kept (1e-12), qd_j := 0."""
    qd0 = np.array([0.4, -0.8, 1.5, 0.3])
    plant = SerialPlant(serial_dynamics(), Q0, qd0, DT, ActuatorBank(4, DT))
    m = plant.dynamics.mass_matrix(Q0)
    plant.force_lock(1)
    free = [0, 2, 3]
    assert plant.qd[1] == 0.0
    assert np.allclose(m[free] @ plant.qd, m[free] @ qd0, atol=1e-12, rtol=0)
    plant.force_lock(1)  # already locked: no second event
    assert plant.events == [(0, "joint_locked", 1)]
    with pytest.raises(ValueError, match="joint"):
        plant.force_lock(4)


def test_substeps_converge() -> None:
    """0.2 s of free swing: 1 vs 4 RK4 sub-steps differ (measured 4.2e-12 rad), bound 5e-11 rad."""
    a, b = _plant(), _plant(substeps=4)
    for _ in range(200):
        a.step(np.zeros(4), NO_BRAKE)
        b.step(np.zeros(4), NO_BRAKE)
    diff = np.max(np.abs(a.q - b.q))
    assert 0.0 < diff < 5e-11


def _one_link_plant(qd0: float, **kwargs) -> SerialPlant:
    links = [PlanarLink(1.0, 0.6, 0.05)]
    dyn = serial_dynamics(links, joint_names=("j1",), gravity_m_s2=0.0)
    return SerialPlant(dyn, [0.0], [qd0], DT, ActuatorBank(1, DT), **kwargs)


def test_coulomb_friction_constant_deceleration() -> None:
    """One link, no gravity, qd = 2 rad/s: Coulomb 0.1 N m decelerates at 0.1 / I_joint (I_joint =
    0.05 + 0.6 * 0.5^2 = 0.2 kg m^2); tanh(qd / 1e-3) is 1.0 there, RK4 is exact: 1e-12 after 0.1 s."""
    plant = _one_link_plant(2.0, coulomb_friction=np.array([0.1]))
    for _ in range(100):
        plant.step(np.zeros(1), np.zeros(1, dtype=bool))
    assert plant.qd[0] == pytest.approx(2.0 - 0.1 / 0.2 * 0.1, abs=1e-12)


def test_viscous_friction_exponential_decay() -> None:
    """One link, no gravity: viscous 0.4 N m s/rad gives qd = qd0 exp(-0.4 t / 0.2); 1e-12 after 0.5 s."""
    plant = _one_link_plant(2.0, viscous_friction=np.array([0.4]))
    for _ in range(500):
        plant.step(np.zeros(1), np.zeros(1, dtype=bool))
    assert plant.qd[0] == pytest.approx(2.0 * np.exp(-2.0 * 0.5), abs=1e-12)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_command_raises(bad: float) -> None:
    plant = _plant()
    with pytest.raises(ValueError, match="tau_cmd must be finite"):
        plant.step(np.array([0.0, bad, 0.0, 0.0]), NO_BRAKE)
    assert plant.step_index == 0


def test_bad_shapes_and_parameters() -> None:
    plant = _plant()
    with pytest.raises(ValueError, match="tau_cmd"):
        plant.step(np.zeros(3), NO_BRAKE)
    with pytest.raises(ValueError, match="brake_cmd"):
        plant.step(np.zeros(4), np.zeros(2, dtype=bool))
    dyn = serial_dynamics()
    with pytest.raises(ValueError, match="dt_s"):
        SerialPlant(dyn, Q0, np.zeros(4), DT, ActuatorBank(4, 2 * DT))
    with pytest.raises(ValueError, match="q0"):
        SerialPlant(dyn, Q0[:3], np.zeros(4), DT, ActuatorBank(4, DT))
    with pytest.raises(ValueError, match="viscous_friction"):
        SerialPlant(dyn, Q0, np.zeros(4), DT, ActuatorBank(4, DT), viscous_friction=-np.ones(4))
    with pytest.raises(ValueError, match="substeps"):
        SerialPlant(dyn, Q0, np.zeros(4), DT, ActuatorBank(4, DT), substeps=0)


def test_energy_and_tip_pose() -> None:
    plant = _plant()
    dyn = plant.dynamics
    assert plant.energy() == dyn.kinetic_energy(Q0, np.zeros(4)) + dyn.potential_energy(Q0)
    np.testing.assert_allclose(plant.tip_pose(), pinocchio_tip_pose(dyn, Q0), rtol=0, atol=1e-14)
