"""Fixed-step classical Runge-Kutta (RK4) for second-order systems qdd = f(q, qd).

The input is held constant over the step (zero-order hold is the caller's closure).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Accel = Callable[[np.ndarray, np.ndarray], np.ndarray]


def rk4_second_order(accel: Accel, q: np.ndarray, qd: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """One RK4 step of length ``h`` [s] from (q, qd); returns new (q, qd) arrays.

    ``accel(q, qd)`` is called four times, in stage order, with the stage states
    (q, qd), (q + h/2 qd, qd + h/2 a1), (q + h/2 v2, qd + h/2 a2), (q + h v3, qd + h a3); it must
    return a fresh array each call (it is kept until the step ends).
    """
    h2 = 0.5 * h
    a1 = accel(q, qd)
    v2 = qd + h2 * a1
    a2 = accel(q + h2 * qd, v2)
    v3 = qd + h2 * a2
    a3 = accel(q + h2 * v2, v3)
    v4 = qd + h * a3
    a4 = accel(q + h * v3, v4)
    h6 = h / 6.0
    q_new = q + h6 * (qd + 2.0 * (v2 + v3) + v4)
    qd_new = qd + h6 * (a1 + 2.0 * (a2 + a3) + a4)
    return q_new, qd_new


RK4_WEIGHTS = np.array([1.0, 2.0, 2.0, 1.0]) / 6.0
"""Weights of the four stage evaluations: the RK4 mean of a stage quantity is RK4_WEIGHTS @ stages."""
