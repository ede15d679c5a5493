"""Energy conservation of the paper's 4R plant: zero torque, no friction, no brake.

Released at rest from a non-equilibrium pose, 2 s at dt = 1 ms, RK4, one sub-step. Measured drift
max |E(t) - E(0)| / max KE(t) = 6.5e-8 (E(0) = 22.5 J, KE peaks at 63 J, |E - E(0)| <= 4.1e-6 J);
asserted bound 7e-7, about 10x above.
"""

import numpy as np

from ft_robot_models.serial_robot import serial_dynamics
from ft_sim.actuators import ActuatorBank
from ft_sim.serial_plant import SerialPlant

DT = 1e-3
BOUND = 7e-7


def test_energy_conserved_free_swing() -> None:
    dyn = serial_dynamics()
    plant = SerialPlant(dyn, np.array([0.3, 0.5, -0.4, 0.8]), np.zeros(4), DT, ActuatorBank(4, DT))
    e0 = plant.energy()
    zero, nobrake = np.zeros(4), np.zeros(4, dtype=bool)
    energies, kinetic = [], []
    for _ in range(2000):
        plant.step(zero, nobrake)
        energies.append(plant.energy())
        kinetic.append(dyn.kinetic_energy(plant.q, plant.qd))
    assert max(kinetic) > 30.0, "the arm must actually swing for the test to mean anything"
    drift = np.max(np.abs(np.array(energies) - e0)) / max(kinetic)
    assert drift < BOUND, f"relative energy drift {drift:.3e}"


def test_viscous_friction_dissipates() -> None:
    """With viscous friction 0.5 N m s/rad on every joint the energy never rises (1e-9 J per step slack
    for RK4 round-off) and has fallen by more than 1 J after 1 s."""
    dyn = serial_dynamics()
    plant = SerialPlant(dyn, np.array([0.3, 0.5, -0.4, 0.8]), np.zeros(4), DT, ActuatorBank(4, DT),
                        viscous_friction=np.full(4, 0.5))
    e_prev = e0 = plant.energy()
    for _ in range(1000):
        plant.step(np.zeros(4), np.zeros(4, dtype=bool))
        e = plant.energy()
        assert e <= e_prev + 1e-9
        e_prev = e
    assert e_prev < e0 - 1.0
