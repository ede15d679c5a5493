"""Planner-side kinematics of the five-bar: end-effector and joint path derivatives (pure numpy).

End effector = leg 1's tip (x, y) [m] in the world frame. Joint order and conventions are those of
``ft_robot_models.fivebar`` (indices 0..3 = leg1_phi1, leg1_phi2, leg2_phi1, leg2_phi2, relative angles [rad]).
Joint rates and accelerations returned here satisfy the closure to first and second order:
A qd = 0 and A qdd = -Adot qd.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ft_robot_models.fivebar import FiveBarModel


def ee_derivatives(
    model: FiveBarModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(xy [m], vel [m/s], acc [m/s^2]) of the end effector from the joint state of all four joints."""
    jac = model.ee_jacobian(q)
    qd = np.asarray(qd, dtype=float)
    qdd = np.asarray(qdd, dtype=float)
    return model.ee_position(q), jac @ qd, jac @ qdd + model.ee_jacobian_dot_qd(q, qd)


def ik_derivatives(
    model: FiveBarModel,
    xy: Sequence[float],
    vel: Sequence[float],
    acc: Sequence[float],
    active: Sequence[int],
    q_guess: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, qd, qdd) of all four joints for the end-effector point, velocity and acceleration.

    q by ``model.ik`` (configured elbow branches, angles nearest ``q_guess``); qd and qdd through the
    ``active`` pair: qd = S qd_a with (J_ee S) qd_a = vel, qdd = S qdd_a + Sdot qd_a. ValueError if the
    active set or the end-effector map is singular there.
    """
    q = model.ik(xy, q_guess)
    vel = np.asarray(vel, dtype=float).reshape(-1)
    acc = np.asarray(acc, dtype=float).reshape(-1)
    if vel.shape != (2,) or acc.shape != (2,) or not (np.isfinite(vel).all() and np.isfinite(acc).all()):
        raise ValueError(f"vel and acc must be 2 finite values each, got {vel!r}, {acc!r}")
    s = model.dependent_velocity_map(q, active)
    jac = model.ee_jacobian(q)
    ja = jac @ s
    if abs(np.linalg.det(ja)) < 1e-12:
        raise ValueError(f"end-effector map is singular at q = {q} for the active set {tuple(active)}")
    qd = s @ np.linalg.solve(ja, vel)
    c = model.passive_acceleration(q, qd, active)  # Sdot qd_a
    qdd_a = np.linalg.solve(ja, acc - model.ee_jacobian_dot_qd(q, qd) - jac @ c)
    return q, qd, s @ qdd_a + c
