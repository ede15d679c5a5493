"""The reduced robot (RobotDynamics.reduced) equals the paper's 4R with one joint held.

For each joint j locked at angle q_j, with f the other joints: M_red(q_f) == M_full(q)[f][:, f],
bias_red(q_f, qd_f) == bias_full(q, qd with qd_j = 0)[f], and the reduced forward dynamics equals the
solution of M_ff qdd = tau_f - h_f. Bound: 1e-10 * (1 + |reference|) (round-off only; the reduced
model re-expresses the fixed joint's placement, so bitwise equality is not expected).
"""

import numpy as np
import pytest
from pinocchio_frames import pinocchio_tip_pose

from ft_robot_models.serial_robot import serial_dynamics

TOL = 1e-10


def _close(actual: np.ndarray, ref: np.ndarray) -> bool:
    return bool(np.all(np.abs(actual - ref) <= TOL * (1.0 + np.abs(ref))))


@pytest.mark.parametrize("j", range(4))
def test_reduced_equals_held_joint(j: int) -> None:
    full = serial_dynamics()
    rng = np.random.default_rng(10 + j)
    q = rng.uniform(-2.0, 2.0, 4)
    qd = rng.uniform(-2.0, 2.0, 4)
    qd[j] = 0.0
    free = [i for i in range(4) if i != j]
    red = full.reduced({j: q[j]})
    assert red.n == 3
    assert red.joint_names == [full.joint_names[i] for i in free]
    qf, qdf = q[free], qd[free]
    m_full = full.mass_matrix(q)
    m_ff = m_full[np.ix_(free, free)]
    assert _close(red.mass_matrix(qf), m_ff)
    h_f = full.bias(q, qd)[free]
    assert _close(red.bias(qf, qdf), h_f)
    assert _close(red.gravity(qf), full.gravity(q)[free])
    tau_f = rng.uniform(-10.0, 10.0, 3)
    assert _close(red.forward_dynamics(qf, qdf, tau_f), np.linalg.solve(m_ff, tau_f - h_f))
    assert _close(pinocchio_tip_pose(red, qf), pinocchio_tip_pose(full, q))
    assert red.kinetic_energy(qf, qdf) == pytest.approx(full.kinetic_energy(q, qd), rel=1e-12)


def test_two_joints_locked() -> None:
    """Locking phi2 and phi4 together gives the 2-joint chain of phi1 and phi3."""
    full = serial_dynamics()
    q = np.array([0.2, -0.7, 1.1, 0.4])
    qd = np.array([0.5, 0.0, -1.3, 0.0])
    red = full.reduced({1: q[1], 3: q[3]})
    free = [0, 2]
    assert red.joint_names == ["phi1", "phi3"]
    assert _close(red.mass_matrix(q[free]), full.mass_matrix(q)[np.ix_(free, free)])
    assert _close(red.bias(q[free], qd[free]), full.bias(q, qd)[free])


def test_reduced_rejects_bad_index() -> None:
    with pytest.raises(ValueError, match="out of range"):
        serial_dynamics().reduced({4: 0.0})
