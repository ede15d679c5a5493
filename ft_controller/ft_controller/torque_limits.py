"""Actuator torque limits in the computed-torque law: scale the commanded acceleration, keep its direction.

With tau(s) = M (s a) + h (a: the commanded acceleration of eq. 6, h: the bias torques), every joint's
torque is affine in s. The controller applies the largest s in [0, 1] with |tau_i(s)| <= limit_i for
every controlled joint i: the acceleration keeps its direction in joint space (the end effector keeps
its direction of correction) and only its size shrinks. Where even s = 0 (gravity and velocity terms
alone) exceeds a limit, that joint is clipped to its limit. Torques [N m], accelerations [rad/s^2].
"""

from __future__ import annotations

import numpy as np


def acceleration_scale(tau_accel: np.ndarray, tau_bias: np.ndarray, limits: np.ndarray) -> float:
    """The largest s in [0, 1] with |s tau_accel + tau_bias| <= limits for every joint where that is
    possible at s = 0 (joints whose bias alone exceeds the limit do not constrain s)."""
    s = 1.0
    for a, b, lim in zip(tau_accel.tolist(), tau_bias.tolist(), limits.tolist(), strict=True):
        if abs(b) > lim or a == 0.0:
            continue
        bound = (lim - b) / a if a > 0.0 else (lim + b) / -a
        if bound < s:
            s = bound
    return max(0.0, s)


def limited_computed_torque(m_c: np.ndarray, accel: np.ndarray, h_c: np.ndarray,
                            limits: np.ndarray | None) -> tuple[np.ndarray, float]:
    """(tau_c, s): tau_c = M_c (s accel) + h_c within ``limits`` (see the module); s = 1 without limits
    or when the unscaled torque is within them."""
    tau_a = m_c.dot(accel)  # ndarray.dot: matmul's numbers at half its call cost
    tau = tau_a + h_c
    if limits is None or bool(np.all(np.abs(tau) <= limits)):
        return tau, 1.0
    s = acceleration_scale(tau_a, h_c, limits)
    tau = s * tau_a + h_c
    np.clip(tau, -limits, limits, out=tau)
    return tau, s
