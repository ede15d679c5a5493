"""Position-only inverse kinematics of the reduced serial arm: round trips, the redundancy choice
(the posture nearest the previous reference), minimum-norm rates, refusals."""

from __future__ import annotations

import numpy as np
import pytest

from ft_robot_models.planar_kinematics import IKError, LockedChain, PlanarChain
from ft_supervisor.position_ik import position_ik, position_ik_derivatives, position_reach, reach_margin

CHAIN = PlanarChain([1.0, 1.0, 1.0, 1.0])
RNG = np.random.default_rng(12)


@pytest.mark.parametrize("locked_joint", [0, 1, 2, 3])
def test_round_trip_from_random_postures(locked_joint: int) -> None:
    """fk(ik(p)) = p to 1e-9 m from a guess up to 0.3 rad per joint away from a true posture."""
    for _ in range(40):
        q = RNG.uniform(-np.pi, np.pi, 4)
        lc = LockedChain(CHAIN, {locked_joint: float(q[locked_joint])})
        qf_true = q[list(lc.free)]
        xy = lc.fk(qf_true)[:2]
        try:
            qf = position_ik(lc, xy, qf_true + RNG.uniform(-0.3, 0.3, 3))
        except IKError:  # a near-singular posture is refused, not approached
            continue
        assert np.abs(lc.fk(qf)[:2] - xy).max() < 1e-9


def test_redundancy_choice_is_the_solution_nearest_the_previous_reference() -> None:
    """For a target close to the previous reference's tip, the solution is (to within 1e-4 rad) the
    nearest member of the one-parameter family of solutions, enumerated by the tip angle phi through
    the closed-form pose IK on a fine grid."""
    lc = LockedChain(CHAIN, {2: -0.6})
    guess = np.array([0.3, 0.5, 0.4])
    xy = lc.fk(guess)[:2] + np.array([0.03, -0.04])
    qf = position_ik(lc, xy, guess)
    best = np.inf
    for phi in np.linspace(-np.pi, np.pi, 20001):
        try:
            cand = lc.ik(np.array([xy[0], xy[1], phi]), guess)
        except IKError:
            continue
        best = min(best, float(np.linalg.norm(cand - guess)))
    dist = float(np.linalg.norm(qf - guess))
    assert dist <= best + 1e-4, (dist, best)
    assert dist > 0.0


def test_rates_are_minimum_norm_and_follow_the_tip() -> None:
    lc = LockedChain(CHAIN, {1: 0.4})
    guess = np.array([0.2, -0.3, 0.5])
    pose = lc.fk(guess)
    vel, acc = np.array([0.1, -0.2, 7.0]), np.array([0.3, 0.1, -5.0])  # phi rates ignored
    qf, qfd, qfdd = position_ik_derivatives(lc, pose, vel, acc, guess)
    jac = lc.jacobian(qf)[:2]
    assert np.allclose(jac @ qfd, vel[:2], atol=1e-12)
    assert np.allclose(jac @ qfdd + lc.jacobian_dot(qf, qfd)[:2] @ qfd, acc[:2], atol=1e-12)
    null = np.linalg.svd(jac)[2][-1]  # the self-motion direction
    assert abs(float(null @ qfd)) < 1e-12 and abs(float(null @ qfdd)) < 1e-12


def test_out_of_reach_and_singular_points_are_refused() -> None:
    lc = LockedChain(CHAIN, {2: np.pi / 2})
    inner, outer = position_reach(lc)
    assert inner == 0.0 and outer == pytest.approx(1.0 + np.sqrt(2.0) + 1.0)
    with pytest.raises(IKError, match="out of reach"):
        position_ik(lc, np.array([outer + 0.01, 0.0]) + lc.base_offset, np.zeros(3))
    stretched = np.array([0.0, -np.pi / 4, -np.pi / 4])  # the three segments aligned: rank 1
    assert np.linalg.norm(lc.fk(stretched)[:2] - lc.base_offset) == pytest.approx(outer)
    with pytest.raises(IKError, match="singular"):
        position_ik(lc, lc.fk(stretched)[:2], stretched)
    margins = reach_margin(lc, np.array([[0.5, 0.0], [outer - 0.2, 0.0]]))
    assert margins == pytest.approx([outer - 0.5, 0.2])
