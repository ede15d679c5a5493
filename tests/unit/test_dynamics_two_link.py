"""Pinocchio dynamics of a planar 2-link arm against the hand-derived textbook formulas.

Links: masses m_i, lengths l_i, CoM at l_ci from joint i, inertia I_i about the CoM, relative joint
angles, gravity g along -y. Bound: every entry of M(q), C(q, qd) qd and G(q) within
1e-12 * (1 + |reference|) of the formula (pure double-precision round-off; the URDF's 1e-6
out-of-plane inertias never act in-plane).
"""

import math

import numpy as np
import pytest

from ft_robot_models.robot_model import RobotDynamics
from ft_robot_models.urdf import PlanarLink, planar_chain_urdf

M1, M2 = 1.7, 0.9
L1, L2 = 1.2, 0.8
LC1, LC2 = 0.35 * L1, 0.6 * L2
I1, I2 = 0.11, 0.045
G = 9.81
TOL = 1e-12


def _dyn() -> RobotDynamics:
    links = [PlanarLink(L1, M1, I1, LC1 / L1), PlanarLink(L2, M2, I2, LC2 / L2)]
    return RobotDynamics.from_urdf(planar_chain_urdf("two_link", links, ["j1", "j2"]), gravity_m_s2=G)


def _formulas(q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
    m11 = I1 + I2 + M1 * LC1**2 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2)
    m12 = I2 + M2 * (LC2**2 + L1 * LC2 * c2)
    m22 = I2 + M2 * LC2**2
    h = M2 * L1 * LC2 * s2
    cqd = np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])
    grav = np.array([(M1 * LC1 + M2 * L1) * G * c1 + M2 * LC2 * G * c12, M2 * LC2 * G * c12])
    return np.array([[m11, m12], [m12, m22]]), cqd, grav


def _close(actual: np.ndarray, ref: np.ndarray) -> bool:
    return bool(np.all(np.abs(actual - ref) <= TOL * (1.0 + np.abs(ref))))


@pytest.mark.parametrize("seed", range(5))
def test_mass_coriolis_gravity_match_formulas(seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-math.pi, math.pi, 2)
    qd = rng.uniform(-3.0, 3.0, 2)
    dyn = _dyn()
    m_ref, cqd_ref, g_ref = _formulas(q, qd)
    assert _close(dyn.mass_matrix(q), m_ref)
    assert _close(dyn.gravity(q), g_ref)
    assert _close(dyn.bias(q, qd) - dyn.gravity(q), cqd_ref)
    qdd = rng.uniform(-5.0, 5.0, 2)
    assert _close(dyn.inverse_dynamics(q, qd, qdd), m_ref @ qdd + cqd_ref + g_ref)


def test_zero_pose_values() -> None:
    """At q = 0 the arm is horizontal: gravity torque is the full static moment, no Coriolis term."""
    dyn = _dyn()
    q, qd = np.zeros(2), np.array([1.0, -2.0])
    _, cqd_ref, g_ref = _formulas(q, qd)
    assert np.all(cqd_ref == 0.0)
    assert g_ref[1] == pytest.approx(M2 * LC2 * G)
    assert _close(dyn.bias(q, qd), g_ref)


def test_results_are_new_arrays_and_the_mass_matrix_symmetric() -> None:
    """What ``RobotDynamics`` relies on to skip copies: every result is a new array (a later call does
    not change it) and ``crba``'s lower triangle is its upper one, bit for bit."""
    dyn = _dyn()
    rng = np.random.default_rng(11)
    q, qd, v = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
    calls = [lambda x: dyn.mass_matrix(x), lambda x: dyn.bias(x, qd), lambda x: dyn.gravity(x),
             lambda x: dyn.inverse_dynamics(x, qd, v), lambda x: dyn.forward_dynamics(x, qd, v)]
    for call in calls:
        first = call(q)
        kept = first.copy()
        call(q + 0.7)
        assert first.tobytes() == kept.tobytes()
    for _ in range(50):
        m = dyn.mass_matrix(rng.uniform(-7, 7, 2))
        assert m.tobytes() == m.T.copy().tobytes()
