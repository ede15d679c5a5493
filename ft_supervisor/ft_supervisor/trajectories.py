"""Smooth point-to-point trajectories: the 4-5-6 polynomial and a boundary-matched segment.

Time is in seconds; the trajectory values carry the caller's units (joint angles [rad] or end-effector
coordinates [m, rad]), their first and second time derivatives the same units per s and per s^2.
Coefficients are computed once in ``__init__``; ``evaluate`` costs one small matrix product.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

# Normalised time tau = (t - t0) / T in [0, 1]. A segment is p(tau) = p0 + V0 tau + A0 tau^2 / 2
# + sum_k c_k tau^k, with V = v T, A = a T^2 and three free powers k; the 3x3 matrices below map the
# end residuals (position, velocity, acceleration) to (c_k). Both systems have determinant 2.
_BASES: dict[str, tuple[tuple[int, int, int], np.ndarray]] = {
    # powers 4, 5, 6: zero start jerk; with zero end derivatives this is 15 x^4 - 24 x^5 + 10 x^6.
    "456": ((4, 5, 6), np.array([[15.0, -5.0, 0.5], [-24.0, 9.0, -1.0], [10.0, -4.0, 0.5]])),
    # powers 3, 4, 5: the ordinary quintic; with zero end derivatives this is 10 x^3 - 15 x^4 + 6 x^5.
    "345": ((3, 4, 5), np.array([[10.0, -4.0, 0.5], [-15.0, 7.0, -1.0], [6.0, -3.0, 0.5]])),
}


def s456(x: float) -> tuple[float, float, float]:
    """4-5-6 polynomial s(x) = 15 x^4 - 24 x^5 + 10 x^6 and its derivatives ds/dx, d2s/dx2.

    ``x`` is clamped to [0, 1]; s(0) = 0, s(1) = 1 and both derivatives vanish at either end.
    """
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"s456: x must be finite, got {x}")
    x = min(max(x, 0.0), 1.0)
    x2 = x * x
    s = x2 * x2 * (15.0 - 24.0 * x + 10.0 * x2)
    ds = 60.0 * x2 * x * (1.0 - x) ** 2
    d2s = 60.0 * x2 * (3.0 - 8.0 * x + 5.0 * x2)
    return s, ds, d2s


def s456_many(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``s456`` of each entry of the float array ``x`` (m,): element i bit for bit ``s456(x[i])``, the same
    operations in the same order on arrays (``(1 - x) ** 2`` by Python's float power, element by element)."""
    if not np.isfinite(x).all():
        raise ValueError(f"s456: x must be finite, got {x[~np.isfinite(x)][0]}")
    x = np.minimum(np.maximum(x, 0.0), 1.0)
    x2 = x * x
    s = x2 * x2 * (15.0 - 24.0 * x + 10.0 * x2)
    ds = 60.0 * x2 * x * np.array([(1.0 - v) ** 2 for v in x.tolist()])
    d2s = 60.0 * x2 * (3.0 - 8.0 * x + 5.0 * x2)
    return s, ds, d2s


def _vector(name: str, value: ArrayLike) -> np.ndarray:
    arr = np.array(value, dtype=float, ndmin=1)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a scalar or 1-D vector, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr


def _duration(duration_s: float, t0_s: float) -> tuple[float, float]:
    duration_s, t0_s = float(duration_s), float(t0_s)
    if not math.isfinite(t0_s):
        raise ValueError(f"t0_s must be finite, got {t0_s}")
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        raise ValueError(f"duration_s must be finite and > 0, got {duration_s}")
    return duration_s, t0_s


def _time(t: float) -> float:
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f"evaluate: t must be finite, got {t}")
    return t


class Poly456Trajectory:
    """q(t) = q_start + (q_end - q_start) s((t - t0) / T), with s the 4-5-6 polynomial.

    Holds ``q_start`` before ``t0_s`` and ``q_end`` after ``t0_s + duration_s`` (zero derivatives).
    """

    def __init__(self, q_start: ArrayLike, q_end: ArrayLike, duration_s: float, t0_s: float = 0.0) -> None:
        self.q_start = _vector("q_start", q_start)
        self.q_end = _vector("q_end", q_end)
        if self.q_start.shape != self.q_end.shape:
            raise ValueError(f"q_start shape {self.q_start.shape} != q_end shape {self.q_end.shape}")
        self.duration_s, self.t0_s = _duration(duration_s, t0_s)
        self.t_end_s = self.t0_s + self.duration_s
        self._delta = self.q_end - self.q_start
        self._zero = np.zeros_like(self.q_start)

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) at time ``t`` [s]."""
        t = _time(t)
        if t <= self.t0_s:
            return self.q_start.copy(), self._zero.copy(), self._zero.copy()
        if t >= self.t_end_s:
            return self.q_end.copy(), self._zero.copy(), self._zero.copy()
        s, ds, d2s = s456((t - self.t0_s) / self.duration_s)
        inv_t = 1.0 / self.duration_s
        d = self._delta
        return self.q_start + s * d, (ds * inv_t) * d, (d2s * inv_t * inv_t) * d

    def evaluate_many(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) at the finite times ``t`` [s] (shape (m,)), each of shape (m, n): row i is
        ``evaluate(t[i])`` bit for bit (``s456_many``, the rest the same operations in the same order
        on arrays)."""
        t = np.asarray(t, dtype=float)
        m, n = t.shape[0], self.q_start.shape[0]
        q = np.empty((m, n))
        qd = np.zeros((m, n))
        qdd = np.zeros((m, n))
        before, after = t <= self.t0_s, t >= self.t_end_s
        q[before] = self.q_start
        q[after] = self.q_end
        inside = ~(before | after)
        if inside.any():
            x = (t[inside] - self.t0_s) / self.duration_s
            s, ds, d2s = s456_many(x)
            inv_t = 1.0 / self.duration_s
            d = self._delta
            q[inside] = self.q_start + s[:, None] * d
            qd[inside] = (ds * inv_t)[:, None] * d
            qdd[inside] = (d2s * inv_t * inv_t)[:, None] * d
        return q, qd, qdd


class QuinticSegment:
    """Polynomial segment matching position, velocity and acceleration at both ends (per component).

    ``basis="456"`` (default) uses p0 + v0 t + a0 t^2/2 plus powers 4, 5, 6 of the normalised time: with
    zero end velocities and accelerations it is exactly the 4-5-6 polynomial (and its start jerk is zero).
    ``basis="345"`` is the ordinary quintic (powers 0..5; with zero end derivatives, 10x^3 - 15x^4 + 6x^5).
    Both are determined uniquely by the six boundary conditions.

    ``evaluate`` is clamped: before ``t0_s`` it returns (p0, v0, a0); from ``t0_s + duration_s`` on it
    returns (p1, v1, a1) exactly.
    """

    def __init__(
        self,
        t0_s: float,
        duration_s: float,
        p0: ArrayLike,
        v0: ArrayLike,
        a0: ArrayLike,
        p1: ArrayLike,
        v1: ArrayLike,
        a1: ArrayLike,
        basis: str = "456",
    ) -> None:
        if basis not in _BASES:
            raise ValueError(f"basis must be one of {sorted(_BASES)}, got {basis!r}")
        self.duration_s, self.t0_s = _duration(duration_s, t0_s)
        self.t_end_s = self.t0_s + self.duration_s
        names = ("p0", "v0", "a0", "p1", "v1", "a1")
        vals = [_vector(nm, v) for nm, v in zip(names, (p0, v0, a0, p1, v1, a1), strict=True)]
        shapes = {v.shape for v in vals}
        if len(shapes) != 1:
            raise ValueError("boundary conditions have mismatched shapes: "
                             + ", ".join(f"{nm} {v.shape}" for nm, v in zip(names, vals, strict=True)))
        self.p0, self.v0, self.a0, self.p1, self.v1, self.a1 = vals
        self.basis = basis

        T = self.duration_s
        V0, A0, V1, A1 = self.v0 * T, self.a0 * T * T, self.v1 * T, self.a1 * T * T
        residual = np.stack([self.p1 - (self.p0 + V0 + 0.5 * A0), V1 - (V0 + A0), A1 - A0])  # (3, m)
        powers, inv = _BASES[basis]
        c = np.zeros((7, self.p0.size))  # normalised-time coefficients of tau^0..tau^6
        c[0], c[1], c[2] = self.p0, V0, 0.5 * A0
        c[list(powers)] = inv @ residual
        k = np.arange(7.0)
        dc = np.zeros_like(c)
        dc[:-1] = c[1:] * k[1:, None] / T  # d/dt coefficients
        ddc = np.zeros_like(c)
        ddc[:-1] = dc[1:] * k[1:, None] / T
        self._coef = np.stack([c.T, dc.T, ddc.T])  # (3, m, 7): value, first, second derivative
        self.coefficients = c  # tau^k coefficients, (7, m), for inspection

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p, v, a) at time ``t`` [s]."""
        t = _time(t)
        if t <= self.t0_s:
            return self.p0.copy(), self.v0.copy(), self.a0.copy()
        if t >= self.t_end_s:
            return self.p1.copy(), self.v1.copy(), self.a1.copy()
        x = (t - self.t0_s) / self.duration_s
        x2 = x * x
        x3 = x2 * x
        out = self._coef @ np.array((1.0, x, x2, x3, x2 * x2, x3 * x2, x3 * x3))
        return out[0], out[1], out[2]
