"""Fixed-step classical Runge-Kutta (RK4) for second-order systems qdd = f(q, qd).

The input is held constant over the step (zero-order hold is the caller's closure).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Accel = Callable[..., np.ndarray]

_STEP_VECTORS: dict[tuple[int, float], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _step_vectors(n: int, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """h/2, h and h/6 [s] as read-only vectors of n entries, made once per (n, h): an array times an
    array of equal entries is the array times the scalar, element for element, at less cost."""
    key = (n, h)
    out = _STEP_VECTORS.get(key)
    if out is None:
        out = tuple(np.full(n, c) for c in (0.5 * h, h, h / 6.0))
        for a in out:
            a.flags.writeable = False
        _STEP_VECTORS[key] = out
    return out


def rk4_second_order(accel: Accel, q: np.ndarray, qd: np.ndarray, h: float,
                     *held: object) -> tuple[np.ndarray, np.ndarray]:
    """One RK4 step of length ``h`` [s] from (q, qd); returns new (q, qd) arrays.

    ``accel(q, qd, *held)`` is called four times, in stage order, with the stage states
    (q, qd), (q + h/2 qd, qd + h/2 a1), (q + h/2 v2, qd + h/2 a2), (q + h v3, qd + h a3) (``held``: inputs
    held over the step, passed on unchanged); it must return a fresh array each call (it is kept until
    the step ends). The result is
    q + h/6 (qd + 2 (v2 + v3) + v4), qd + h/6 (a1 + 2 (a2 + a3) + a4), in that order (2 x as x + x).
    """
    vectors = _STEP_VECTORS.get((q.shape[0], h))
    c2, c1, c6 = vectors if vectors is not None else _step_vectors(q.shape[0], h)
    a1 = accel(q, qd, *held)
    v2 = qd + c2 * a1
    a2 = accel(q + c2 * qd, v2, *held)
    v3 = qd + c2 * a2
    a3 = accel(q + c2 * v2, v3, *held)
    v4 = qd + c1 * a3
    a4 = accel(q + c1 * v3, v4, *held)
    v = v2 + v3
    a = a2 + a3
    return q + c6 * (qd + (v + v) + v4), qd + c6 * (a1 + (a + a) + a4)


RK4_WEIGHTS = np.array([1.0, 2.0, 2.0, 1.0]) / 6.0
"""Weights of the four stage evaluations: the RK4 mean of a stage quantity is RK4_WEIGHTS @ stages."""
