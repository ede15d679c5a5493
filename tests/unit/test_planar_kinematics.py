"""Tests of PlanarChain and LockedChain (forward, differential and inverse kinematics)."""

from __future__ import annotations

import numpy as np
import pytest
from pinocchio_frames import pinocchio_tip_pose

from ft_robot_models.planar_kinematics import IKError, LockedChain, PlanarChain

PAPER_LENGTHS = (1.0, 1.0, 1.0, 1.0)


def _fd_jacobian(f, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    cols = []
    for j in range(q.size):
        dq = np.zeros_like(q)
        dq[j] = h
        cols.append((f(q + dq) - f(q - dq)) / (2 * h))
    return np.column_stack(cols)


def test_fk_two_links_hand_formula() -> None:
    chain = PlanarChain([0.7, 0.4], base_xy=(0.2, -0.1), base_angle=0.3)
    q = np.array([0.5, -1.2])
    a1, a12 = 0.3 + 0.5, 0.3 + 0.5 - 1.2
    expected = [0.2 + 0.7 * np.cos(a1) + 0.4 * np.cos(a12), -0.1 + 0.7 * np.sin(a1) + 0.4 * np.sin(a12), a12]
    np.testing.assert_allclose(chain.fk(q), expected, atol=1e-15)
    pts = chain.joint_positions(q)
    assert pts.shape == (3, 2)
    np.testing.assert_allclose(pts[0], [0.2, -0.1], atol=0)
    np.testing.assert_allclose(pts[1], [0.2 + 0.7 * np.cos(a1), -0.1 + 0.7 * np.sin(a1)], atol=1e-15)
    np.testing.assert_allclose(pts[2], expected[:2], atol=1e-15)


def test_phi_is_not_wrapped() -> None:
    chain = PlanarChain(PAPER_LENGTHS)
    assert chain.fk([2.0, 2.0, 2.0, 2.0])[2] == pytest.approx(8.0, abs=1e-15)


def test_jacobian_and_jacobian_dot_against_finite_differences() -> None:
    rng = np.random.default_rng(3)
    chain = PlanarChain([1.0, 0.8, 0.6, 0.9], base_xy=(0.3, 0.1), base_angle=-0.4)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-np.pi, np.pi, 4), rng.normal(size=4), rng.normal(size=4)
        jac = chain.jacobian(q)
        np.testing.assert_allclose(jac, _fd_jacobian(chain.fk, q), rtol=1e-6, atol=1e-9)
        # Jdot = d/dt J(q + t qd) at t = 0
        h = 1e-6
        fd_jd = (chain.jacobian(q + h * qd) - chain.jacobian(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(chain.jacobian_dot(q, qd), fd_jd, rtol=1e-6, atol=1e-9)
        pose, vel, acc = chain.ee_derivatives(q, qd, qdd)
        np.testing.assert_allclose(pose, chain.fk(q), atol=1e-15)
        np.testing.assert_allclose(vel, jac @ qd, atol=1e-13)
        np.testing.assert_allclose(acc, jac @ qdd + chain.jacobian_dot(q, qd) @ qd, atol=1e-13)


def test_ee_acceleration_along_a_path() -> None:
    """acc is the second time derivative of fk along q(t) = q0 + qd t + qdd t^2 / 2."""
    chain = PlanarChain(PAPER_LENGTHS)
    q0, qd = np.array([0.2, 0.5, -0.7, 1.1]), np.array([0.3, -0.2, 0.9, 0.4])
    qdd = np.array([-1.0, 2.0, 0.5, 1.0])
    h = 1e-4
    fk_at = [chain.fk(q0 + qd * t + 0.5 * qdd * t * t) for t in (-h, 0.0, h)]
    _, vel, acc = chain.ee_derivatives(q0, qd, qdd)
    np.testing.assert_allclose(vel, (fk_at[2] - fk_at[0]) / (2 * h), rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(acc, (fk_at[2] - 2 * fk_at[1] + fk_at[0]) / h**2, rtol=1e-5, atol=1e-6)


def test_agrees_with_pinocchio() -> None:
    from ft_robot_models.robot_model import RobotDynamics
    from ft_robot_models.urdf import PlanarLink, planar_chain_urdf

    lengths = [1.0, 0.8, 0.6, 0.9]
    base_xy, base_yaw = (0.25, -0.4), 0.7
    links = [PlanarLink(length=ell, mass=0.5, izz=0.03) for ell in lengths]
    names = [f"j{i}" for i in range(4)]
    urdf = planar_chain_urdf("arm", links, names, (base_xy[0], base_xy[1], 0.0), base_yaw)
    dyn = RobotDynamics.from_urdf(urdf)
    chain = PlanarChain(lengths, base_xy, base_yaw)
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 4)
        ref, ours = pinocchio_tip_pose(dyn, q), chain.fk(q)
        np.testing.assert_allclose(ours[:2], ref[:2], atol=1e-12)
        assert np.angle(np.exp(1j * (ours[2] - ref[2]))) == pytest.approx(0.0, abs=1e-12)
        # the reduced Pinocchio model agrees with LockedChain too
        locked = {2: float(q[2])}
        free_q = np.delete(q, 2)
        np.testing.assert_allclose(LockedChain(chain, locked).fk(free_q)[:2],
                                   pinocchio_tip_pose(dyn.reduced(locked), free_q)[:2], atol=1e-12)


def test_robot_dynamics_reads_its_planar_chain() -> None:
    from ft_robot_models.robot_model import RobotDynamics
    from ft_robot_models.urdf import PlanarLink, planar_chain_urdf

    lengths, base_xy, base_yaw = [1.0, 0.8, 0.6], (0.25, -0.4), 0.7
    urdf = planar_chain_urdf("arm", [PlanarLink(length=ell, mass=0.5, izz=0.03) for ell in lengths],
                             ["a", "b", "c"], (base_xy[0], base_xy[1], 0.0), base_yaw)
    dyn = RobotDynamics.from_urdf(urdf)
    chain = dyn.planar_chain()
    assert chain.lengths.tolist() == lengths and chain.base_xy.tolist() == list(base_xy)
    assert chain.base_angle == pytest.approx(base_yaw, abs=1e-15)
    q = np.array([0.3, -1.1, 2.0])
    np.testing.assert_allclose(chain.fk(q), PlanarChain(lengths, base_xy, base_yaw).fk(q), atol=1e-15)
    with pytest.raises(ValueError, match="not a planar chain"):
        dyn.reduced({1: 0.4}).planar_chain()  # the locked angle turns the next link: no longer along +x


def test_two_link_terms_are_the_general_closed_form() -> None:
    """The legs' written-out two-link form: the tip and the Jacobian bit for bit those of ``fk`` and
    ``jacobian``; Jdot qd that of ``ee_derivatives`` at qdd = 0 to round-off (its sums are numpy dots)."""
    rng = np.random.default_rng(11)
    for _ in range(200):
        chain = PlanarChain(rng.uniform(0.2, 1.5, 2), rng.uniform(-1.0, 1.0, 2), rng.uniform(-1.0, 1.0))
        q, qd = rng.uniform(-4.0, 4.0, 2), 3.0 * rng.normal(size=2)
        x, y, j00, j01, j10, j11, ax, ay = chain.two_link_terms(*q.tolist(), *qd.tolist())
        pose, jac = chain.fk(q), chain.jacobian(q)
        assert (x, y) == (pose[0], pose[1])
        assert [[j00, j01], [j10, j11]] == jac[:2].tolist()
        _, _, acc = chain.ee_derivatives(q, qd, np.zeros(2))
        np.testing.assert_allclose([ax, ay], acc[:2], rtol=1e-12, atol=1e-12)


def test_planar_chain_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="lengths"):
        PlanarChain([1.0, -1.0])
    with pytest.raises(ValueError, match="lengths"):
        PlanarChain([])
    with pytest.raises(ValueError, match="base_xy"):
        PlanarChain([1.0], base_xy=(0.0,))
    chain = PlanarChain(PAPER_LENGTHS)
    with pytest.raises(ValueError, match="q must have shape"):
        chain.fk([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="qd must be finite"):
        chain.jacobian_dot(np.zeros(4), [0.0, np.nan, 0.0, 0.0])


# --- LockedChain ---------------------------------------------------------------------------------

def _random_reachable_qf(rng: np.random.Generator, locked_chain: LockedChain) -> np.ndarray:
    """Random free angles away from singularity (cond(J) < 1e3)."""
    while True:
        qf = rng.uniform(-np.pi, np.pi, locked_chain.nf)
        if np.linalg.cond(locked_chain.jacobian(qf)) < 1e3:
            return qf


@pytest.mark.parametrize("locked_index", [0, 1, 2, 3])
def test_locked_chain_structure(locked_index: int) -> None:
    chain = PlanarChain(PAPER_LENGTHS, base_xy=(0.1, 0.2), base_angle=0.3)
    lc = LockedChain(chain, {locked_index: 0.4})
    assert lc.free == tuple(i for i in range(4) if i != locked_index)
    qf = np.array([0.1, -0.5, 0.9])
    q = lc.full(qf)
    assert q[locked_index] == 0.4
    np.testing.assert_array_equal(np.delete(q, locked_index), qf)
    np.testing.assert_allclose(lc.fk(qf), chain.fk(q), atol=1e-15)
    np.testing.assert_allclose(lc.jacobian(qf), _fd_jacobian(lc.fk, qf), rtol=1e-6, atol=1e-9)
    qfd = np.array([0.3, 0.7, -0.2])
    h = 1e-6
    fd_jd = (lc.jacobian(qf + h * qfd) - lc.jacobian(qf - h * qfd)) / (2 * h)
    np.testing.assert_allclose(lc.jacobian_dot(qf, qfd), fd_jd, rtol=1e-6, atol=1e-9)
    # segment form: p = b + sum_k R(Theta_k) S_k, phi = phi_offset + sum(qf)
    theta = np.cumsum(qf)
    rot = np.array([[[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]] for t in theta])
    p = lc.base_offset + np.einsum("kij,kj->i", rot, lc.segments)
    np.testing.assert_allclose(p, lc.fk(qf)[:2], atol=1e-14)
    assert lc.phi_offset + theta[-1] == pytest.approx(lc.fk(qf)[2], abs=1e-14)


@pytest.mark.parametrize("locked_index", [0, 1, 2, 3])
def test_locked_ik_round_trip_branch_and_derivatives(locked_index: int) -> None:
    rng = np.random.default_rng(100 + locked_index)
    chain = PlanarChain(PAPER_LENGTHS)
    for _ in range(20):
        lc = LockedChain(chain, {locked_index: float(rng.uniform(-2.5, 2.5))})
        qf = _random_reachable_qf(rng, lc)
        pose = lc.fk(qf)
        # round trip, guess slightly perturbed: recover the same solution (same branch, same 2 pi shift)
        guess = qf + rng.normal(scale=0.05, size=3)
        sol = lc.ik(pose, guess)
        np.testing.assert_allclose(lc.fk(sol), pose, atol=1e-10)
        np.testing.assert_allclose(sol, qf, atol=1e-9)
        # a guess shifted by 2 pi per joint gives the 2 pi-shifted solution
        shift = 2 * np.pi * np.array([1.0, -1.0, 2.0])
        np.testing.assert_allclose(lc.ik(pose, qf + shift), qf + shift, atol=1e-9)
        # derivatives through J and Jdot
        vel, acc = rng.normal(size=3), rng.normal(size=3)
        q_ik, qfd, qfdd = lc.ik_derivatives(pose, vel, acc, guess)
        np.testing.assert_allclose(q_ik, qf, atol=1e-9)
        jac = lc.jacobian(q_ik)
        np.testing.assert_allclose(jac @ qfd, vel, atol=1e-10)
        np.testing.assert_allclose(jac @ qfdd + lc.jacobian_dot(q_ik, qfd) @ qfd, acc, atol=1e-10)


@pytest.mark.parametrize("locked_index", [0, 1, 2, 3])
def test_locked_ik_other_branch(locked_index: int) -> None:
    """Both elbow branches reach the pose; the guess decides which one is returned."""
    rng = np.random.default_rng(200 + locked_index)
    lc = LockedChain(PlanarChain(PAPER_LENGTHS), {locked_index: 0.6})
    qf = _random_reachable_qf(rng, lc)
    pose = lc.fk(qf)
    # guesses spread over the torus find both branches
    sols: dict[tuple[float, ...], np.ndarray] = {}
    for g in rng.uniform(-np.pi, np.pi, (40, 3)):
        s = lc.ik(pose, g)
        assert np.all(np.abs(s - g) <= np.pi + 1e-12)  # each angle within pi of the guess
        sols.setdefault(tuple(np.round(np.angle(np.exp(1j * s)), 6)), s)
    assert len(sols) == 2
    for s in sols.values():
        np.testing.assert_allclose(lc.fk(s)[:2], pose[:2], atol=1e-10)
        assert np.angle(np.exp(1j * (lc.fk(s)[2] - pose[2]))) == pytest.approx(0.0, abs=1e-10)
        np.testing.assert_allclose(lc.ik(pose, s + 0.01), s, atol=1e-9)


def test_ik_on_3r_arm_and_base_offset() -> None:
    chain = PlanarChain([1.0, 0.7, 0.4], base_xy=(0.5, -0.3), base_angle=0.9)
    lc = LockedChain(chain, {})
    rng = np.random.default_rng(9)
    for _ in range(10):
        qf = _random_reachable_qf(rng, lc)
        sol = lc.ik(chain.fk(qf), qf + 0.02)
        np.testing.assert_allclose(sol, qf, atol=1e-9)


@pytest.mark.parametrize("locked_index", [0, 1, 2, 3])
def test_unreachable_pose_raises(locked_index: int) -> None:
    lc = LockedChain(PlanarChain(PAPER_LENGTHS), {locked_index: 0.3})
    with pytest.raises(IKError, match="out of reach"):
        lc.ik(np.array([5.0, 0.0, 0.0]), np.zeros(3))


def test_unreachable_inner_pose_reports_distance() -> None:
    lc = LockedChain(PlanarChain([1.0, 0.5, 0.2]), {})
    # wrist point at the base: inside the inner reach 0.5 m of the two-link part
    with pytest.raises(IKError, match="0.5 m inside"):
        lc.ik(np.array([0.2, 0.0, 0.0]), np.zeros(3))


def test_ik_derivatives_singular_raises() -> None:
    lc = LockedChain(PlanarChain(PAPER_LENGTHS), {3: 0.0})
    qf = np.array([0.0, 0.0, 0.4])  # links 0 and 1 aligned: wrist on the outer boundary
    pose = lc.fk(qf)
    with pytest.raises(IKError, match="condition number"):
        lc.ik_derivatives(pose, np.zeros(3), np.zeros(3), qf + 0.01)


def test_locked_chain_rejects_bad_input() -> None:
    chain = PlanarChain(PAPER_LENGTHS)
    with pytest.raises(ValueError, match="out of range"):
        LockedChain(chain, {4: 0.0})
    with pytest.raises(ValueError, match="finite"):
        LockedChain(chain, {1: float("nan")})
    with pytest.raises(ValueError, match="every joint is locked"):
        LockedChain(PlanarChain([1.0]), {0: 0.0})
    with pytest.raises(ValueError, match="exactly 3 free joints"):
        LockedChain(chain, {}).ik(np.zeros(3), np.zeros(4))
    lc = LockedChain(chain, {2: 0.0})
    with pytest.raises(ValueError, match="qf must have shape"):
        lc.fk(np.zeros(4))
    with pytest.raises(ValueError, match="pose"):
        lc.ik([0.0, np.nan, 0.0], np.zeros(3))
    # locking joint 2 at pi folds links 1 and 2 onto each other: joint 1 no longer moves the tip
    with pytest.raises(IKError, match="zero"):
        LockedChain(chain, {2: np.pi}).ik(np.array([1.5, 0.5, 0.0]), np.zeros(3))
