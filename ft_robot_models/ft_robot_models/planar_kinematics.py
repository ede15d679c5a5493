"""Kinematics of planar serial chains of revolute joints, with and without locked joints.

Frames and conventions: the chain lies in the world x-y plane; every link lies along its own +x axis.
Joint angles are relative [rad]: joint i is measured from link i-1, the base joint from the base frame,
which is at ``base_xy`` [m] rotated by ``base_angle`` [rad] from the world +x axis. The tip pose is
(x [m], y [m], phi [rad]) of the end of the last link, with phi = base_angle + sum(q) NOT wrapped.
Velocities are per second, accelerations per second squared.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import reduce
from itertools import accumulate
from operator import add, mul

import numpy as np
from numpy.typing import ArrayLike

_REACH_TOL = 1e-10  # relative slack on the two-link reach before a pose counts as unreachable
_POLISH_TOL = 1e-12  # pose residual [m, rad] where Newton polishing stops
_ACCEPT_TOL = 1e-9  # residual above which ik reports failure


class IKError(ValueError):
    """Inverse kinematics has no (well-conditioned) solution."""


def _wrap(a: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def _checked(name: str, v: ArrayLike, n: int) -> np.ndarray:
    """``v`` as a float array of shape (n,); ValueError naming ``name`` if the shape is wrong or a value is
    not finite."""
    arr = np.asarray(v, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr


def _tail_sums(v: Sequence[float]) -> list[float]:
    """out[j] = v[j] + ... + v[n-1], summed from the last entry."""
    return list(accumulate(reversed(v)))[::-1]


def two_link_angles(dx: float, dy: float, l0: float, l1: float, cos_elbow: float, elbow: int) -> tuple[float, float]:
    """The two-link closed form: (angle of link 0 from +x, elbow angle) [rad] of links ``l0``, ``l1`` [m]
    whose tip is at (dx, dy) [m] from the first joint, on the ``elbow`` (+1 or -1) branch.

    ``cos_elbow`` is the elbow angle's cosine, already clamped to [-1, 1] by the caller (who also
    decides what counts as out of reach). Shared by ``LockedChain.ik`` and the five-bar's legs.
    """
    g = elbow * math.acos(cos_elbow)
    return math.atan2(dy, dx) - math.atan2(l1 * math.sin(g), l0 + l1 * math.cos(g)), g


def inverse_3x3(m: np.ndarray) -> tuple[np.ndarray | None, float]:
    """(A^-1, ||A||_F ||A^-1||_F) of a 3x3 matrix from its cofactors (A^-1 = adj(A) / det A);
    (None, inf) if singular.

    A few dozen flops instead of LAPACK's call overhead (``np.linalg.solve`` costs ~10 us here). The
    Frobenius condition number bounds the 2-norm one: cond_2(A) <= cond_F(A) <= 3 cond_2(A).
    """
    (a, b, c), (d, e, f), (g, h, i) = m.tolist()
    c00, c01, c02 = e * i - f * h, f * g - d * i, d * h - e * g
    c10, c11, c12 = c * h - b * i, a * i - c * g, b * g - a * h
    c20, c21, c22 = b * f - c * e, c * d - a * f, a * e - b * d
    det = a * c00 + b * c01 + c * c02
    if det == 0.0 or not math.isfinite(det):
        return None, math.inf
    norm_a = math.sqrt(a * a + b * b + c * c + d * d + e * e + f * f + g * g + h * h + i * i)
    norm_adj = math.sqrt(c00 * c00 + c01 * c01 + c02 * c02 + c10 * c10 + c11 * c11 + c12 * c12
                         + c20 * c20 + c21 * c21 + c22 * c22)
    inv = np.array([[c00, c10, c20], [c01, c11, c21], [c02, c12, c22]]) / det
    return inv, norm_a * norm_adj / abs(det)


def condition_estimate_3x3(m: np.ndarray) -> float:
    """Frobenius condition number ||A||_F ||A^-1||_F of a 3x3 matrix (inf if singular); see
    ``inverse_3x3``."""
    return inverse_3x3(m)[1]


class PlanarChain:
    """Planar serial chain of ``n`` revolute joints with link lengths ``lengths`` [m].

    The project's one planar kinematics: the serial arm, the five-bar's legs, the plants' tip pose, the
    arm view and the planner use it. Closed form on Python floats (for a few links several times faster
    than numpy's per-call overhead): link i has the absolute angle phi_i = base_angle + (q_0 + ... + q_i)
    and the vector v_i = L_i (cos phi_i, sin phi_i); the tip is the base plus v_0, v_1, ... in that order;
    column j of the position Jacobian is the tail sum v_j + ... + v_{n-1} (summed from the tip) turned by
    +90 deg; Jdot qd = -sum_i (v_i W_i) W_i with the absolute rates W_i = qd_0 + ... + qd_i.
    """

    def __init__(
        self, lengths: Sequence[float], base_xy: Sequence[float] = (0.0, 0.0), base_angle: float = 0.0
    ) -> None:
        lengths_arr = np.array(lengths, dtype=float, ndmin=1)
        if lengths_arr.ndim != 1 or lengths_arr.size == 0:
            raise ValueError(f"lengths must be a non-empty 1-D sequence, got {lengths!r}")
        if not np.all(np.isfinite(lengths_arr)) or np.any(lengths_arr <= 0.0):
            raise ValueError(f"lengths must be finite and > 0, got {lengths_arr}")
        base = np.array(base_xy, dtype=float)
        if base.shape != (2,) or not np.all(np.isfinite(base)):
            raise ValueError(f"base_xy must be 2 finite numbers, got {base_xy!r}")
        if not math.isfinite(float(base_angle)):
            raise ValueError(f"base_angle must be finite, got {base_angle}")
        self.lengths = lengths_arr
        self.base_xy = base
        self.base_angle = float(base_angle)
        self.n = int(lengths_arr.size)
        self._lengths = tuple(lengths_arr.tolist())
        self._bx, self._by = base.tolist()

    def _check(self, name: str, v: ArrayLike) -> np.ndarray:
        return _checked(name, v, self.n)

    # --- the closed form, on floats (unchecked) -------------------------------------------------
    def _links(self, q: Sequence[float]) -> tuple[list[float], list[float], float]:
        """(x and y components of every link vector v_i [m], the last link's angle phi [rad])."""
        base = self.base_angle
        phi = [base + total for total in accumulate(q)]
        return ([length * math.cos(p) for length, p in zip(self._lengths, phi, strict=True)],
                [length * math.sin(p) for length, p in zip(self._lengths, phi, strict=True)], phi[-1])

    def _tip(self, lc: Sequence[float], ls: Sequence[float]) -> tuple[float, float]:
        """The tip (x, y) [m]: the base plus the link vectors, base first."""
        return reduce(add, lc, self._bx), reduce(add, ls, self._by)

    def two_link_terms(
        self, a1: float, a2: float, w1: float = 0.0, w2: float = 0.0
    ) -> tuple[float, float, float, float, float, float, float, float]:
        """The closed form of a two-link chain written out (the five-bar's legs; the plant's inner loop):
        (x, y, J00, J01, J10, J11, ax, ay) = the tip [m], the position Jacobian [m/rad] and Jdot qd
        = -sum_i (v_i W_i) W_i [m/s^2] at angles (a1, a2) [rad] and rates (w1, w2) [rad/s]. Floats,
        unchecked; the tip and the Jacobian by the same operations in the same order as ``fk`` and
        ``jacobian`` (tested bit for bit)."""
        l1, l2 = self._lengths
        base = self.base_angle
        p1, p2 = base + a1, base + (a1 + a2)
        c1, s1 = l1 * math.cos(p1), l1 * math.sin(p1)
        c2, s2 = l2 * math.cos(p2), l2 * math.sin(p2)
        w12 = w1 + w2
        return (self._bx + c1 + c2, self._by + s1 + s2, -(s2 + s1), -s2, c2 + c1, c2,
                -(c1 * w1 * w1) - c2 * w12 * w12, -(s1 * w1 * w1) - s2 * w12 * w12)

    # The underscored ``_fk``, ``_jacobian``, ``_jacobian_dot`` take checked float arrays (internal use).
    def _fk(self, q: np.ndarray) -> np.ndarray:
        lc, ls, phi = self._links(q.tolist())
        return np.array([*self._tip(lc, ls), phi])

    def fk(self, q: ArrayLike) -> np.ndarray:
        """Tip pose (x, y, phi), shape (3,)."""
        return self._fk(self._check("q", q))

    def _links_many(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``_links`` of the rows of a float array q (m, n): the link vectors' x and y components (m, n)
        [m] and the link angles (m, n) [rad], row i bit for bit ``_links(q[i])`` (cumulative sums along
        the row, ``math.cos``/``math.sin`` of each angle, the same products)."""
        phi = self.base_angle + q.cumsum(axis=1)
        flat = phi.ravel().tolist()
        lengths = self.lengths
        lc = lengths * np.array([math.cos(p) for p in flat]).reshape(phi.shape)
        ls = lengths * np.array([math.sin(p) for p in flat]).reshape(phi.shape)
        return lc, ls, phi

    def _tips_many(self, lc: np.ndarray, ls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``_tip`` of each row: the base plus the link vectors, base first [m]."""
        x, y = np.full(lc.shape[0], self._bx), np.full(lc.shape[0], self._by)
        for i in range(self.n):
            x = x + lc[:, i]
            y = y + ls[:, i]
        return x, y

    def fk_many(self, q: np.ndarray) -> np.ndarray:
        """Tip poses (x, y, phi) of the rows of a float array q (m, n), shape (m, 3): row i bit for bit
        ``fk(q[i])``; unchecked."""
        lc, ls, phi = self._links_many(q)
        return np.column_stack([*self._tips_many(lc, ls), phi[:, -1]])

    def joint_positions(self, q: ArrayLike, *, validate: bool = True) -> np.ndarray:
        """World (x, y) of the base, of each further joint and of the tip, shape (n+1, 2).
        ``validate=False``: ``q`` is a list of n floats, unchecked."""
        lc, ls, _ = self._links(self._check("q", q).tolist() if validate else q)
        return np.array([list(accumulate(lc, initial=self._bx)), list(accumulate(ls, initial=self._by))]).T

    def _jacobian(self, q: np.ndarray) -> np.ndarray:
        lc, ls, _ = self._links(q.tolist())
        return np.array([[-t for t in _tail_sums(ls)], _tail_sums(lc), [1.0] * self.n])

    def jacobian(self, q: ArrayLike) -> np.ndarray:
        """d(x, y, phi)/dq, shape (3, n)."""
        return self._jacobian(self._check("q", q))

    def _jacobian_dot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        lc, ls, _ = self._links(q.tolist())
        w = list(accumulate(qd.tolist()))  # absolute link angular velocities
        return np.array([[-t for t in _tail_sums(list(map(mul, lc, w)))],
                         [-t for t in _tail_sums(list(map(mul, ls, w)))], [0.0] * self.n])

    def jacobian_dot(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """Time derivative of the Jacobian along joint velocity ``qd`` [rad/s], shape (3, n)."""
        return self._jacobian_dot(self._check("q", q), self._check("qd", qd))

    def ee_derivatives(
        self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, *, validate: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tip (pose, vel, acc): vel = J qd = sum_i W_i v_i turned by +90 deg, acc = J qdd + Jdot qd,
        each shape (3,). The sums over the links are numpy dot products.

        ``validate=False`` skips the shape and finiteness checks, for callers whose inputs are float
        arrays of shape (n,) by construction (the planner's nominal motion).
        """
        if validate:
            q = self._check("q", q)
            qd = self._check("qd", qd)
            qdd = self._check("qdd", qdd)
        lcl, lsl, phi = self._links(q.tolist())
        lc, ls = np.array(lcl), np.array(lsl)
        w = qd.cumsum()
        al = qdd.cumsum()
        w2 = w * w
        pose = np.array([*self._tip(lcl, lsl), phi])
        vel = np.array([-(ls @ w), lc @ w, w[-1]])
        acc = np.array([-(lc @ w2) - ls @ al, -(ls @ w2) + lc @ al, al[-1]])
        return pose, vel, acc

    def ee_derivatives_many(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``ee_derivatives`` of m states at once: float arrays of shape (m, n) in, (pose, vel, acc) of
        shape (m, 3) out, row i bit for bit ``ee_derivatives(q[i], qd[i], qdd[i], validate=False)``:
        the same operations in the same order (the link angles' cosines and sines by ``math``, the sums
        over the links as the same numpy dot products of each row: ``np.vecdot`` of two (m, n) arrays
        is the dot product of each pair of rows, by the same kernel), unchecked."""
        lc, ls, phi = self._links_many(q)
        w = qd.cumsum(axis=1)
        al = qdd.cumsum(axis=1)
        w2 = w * w
        x, y = self._tips_many(lc, ls)
        # np.vecdot of two rows is the numpy dot product of those rows (the same dot kernel, row by row)
        c_w, s_w, c_w2, s_w2, c_a, s_a = (np.vecdot(a, b) for a, b in ((lc, w), (ls, w), (lc, w2), (ls, w2),
                                                                         (lc, al), (ls, al)))
        pose = np.column_stack([x, y, phi[:, -1]])
        vel = np.column_stack([-s_w, c_w, w[:, -1]])
        acc = np.column_stack([-c_w2 - s_a, -s_w2 + c_a, al[:, -1]])
        return pose, vel, acc


class LockedChain:
    """A ``PlanarChain`` with the joints in ``locked`` (0-based index -> angle [rad]) held fixed.

    The free coordinates ``qf`` are the remaining joint angles in chain order (``free`` gives their
    indices). With the merged rigid links, the tip is
    p = b + sum_k R(Theta_k) S_k,  phi = phi_off + Theta_{nf-1},  Theta_k = qf_0 + ... + qf_k,
    with a fixed base offset ``b`` and fixed segment vectors ``S_k`` (world frame at qf = 0).
    """

    def __init__(self, chain: PlanarChain, locked: Mapping[int, float]) -> None:
        q_fixed = np.zeros(chain.n)
        for i, angle in locked.items():
            if not (isinstance(i, int | np.integer) and 0 <= i < chain.n):
                raise ValueError(f"locked joint index {i!r} out of range 0..{chain.n - 1}")
            if not math.isfinite(float(angle)):
                raise ValueError(f"locked angle of joint {i} must be finite, got {angle}")
            q_fixed[int(i)] = float(angle)
        self.chain = chain
        self.locked = {int(i): float(a) for i, a in locked.items()}
        self.free = tuple(i for i in range(chain.n) if i not in self.locked)
        self.nf = len(self.free)
        if self.nf == 0:
            raise ValueError("every joint is locked: no free coordinates")
        self._free_idx = np.array(self.free)
        self._q_fixed = q_fixed
        # Segment decomposition: absolute angle of link i at qf = 0 is base_angle + sum of locked angles
        # up to i; link i belongs to segment k = (number of free joints <= i) - 1 (k = -1: the base offset).
        off = chain.base_angle + np.cumsum(q_fixed)
        vec = chain.lengths[:, None] * np.column_stack([np.cos(off), np.sin(off)])
        seg_of_link = np.cumsum(np.isin(np.arange(chain.n), self._free_idx)) - 1
        self.base_offset = chain.base_xy + vec[seg_of_link < 0].sum(axis=0)
        self.segments = np.array([vec[seg_of_link == k].sum(axis=0) for k in range(self.nf)])  # (nf, 2)
        self.phi_offset = float(off[-1])  # phi = phi_offset + sum(qf)
        self._seg_len = np.hypot(self.segments[:, 0], self.segments[:, 1])  # [m]
        self._seg_angle = np.arctan2(self.segments[:, 1], self.segments[:, 0])  # [rad] at qf = 0
        self._scale = float(chain.lengths.sum())  # [m]

    def _check(self, name: str, v: ArrayLike) -> np.ndarray:
        return _checked(name, v, self.nf)

    # The underscored ``_full``, ``_fk``, ``_jacobian``, ``_jacobian_dot`` take checked arrays.
    def _full(self, qf: np.ndarray) -> np.ndarray:
        q = self._q_fixed.copy()
        q[self._free_idx] = qf
        return q

    def full(self, qf: ArrayLike) -> np.ndarray:
        """All n joint angles [rad]: the locked values with ``qf`` in the free slots."""
        return self._full(self._check("qf", qf))

    def _full_rate(self, qfd: np.ndarray) -> np.ndarray:
        qd = np.zeros(self.chain.n)
        qd[self._free_idx] = qfd
        return qd

    def _fk(self, qf: np.ndarray) -> np.ndarray:
        return self.chain._fk(self._full(qf))

    def fk(self, qf: ArrayLike) -> np.ndarray:
        """Tip pose (x, y, phi), shape (3,)."""
        return self._fk(self._check("qf", qf))

    def _jacobian(self, qf: np.ndarray) -> np.ndarray:
        return self.chain._jacobian(self._full(qf))[:, self._free_idx]

    def jacobian(self, qf: ArrayLike) -> np.ndarray:
        """d(x, y, phi)/dqf, shape (3, nf)."""
        return self._jacobian(self._check("qf", qf))

    def _jacobian_dot(self, qf: np.ndarray, qfd: np.ndarray) -> np.ndarray:
        return self.chain._jacobian_dot(self._full(qf), self._full_rate(qfd))[:, self._free_idx]

    def jacobian_dot(self, qf: ArrayLike, qfd: ArrayLike) -> np.ndarray:
        """Time derivative of ``jacobian`` along ``qfd`` [rad/s], shape (3, nf)."""
        return self._jacobian_dot(self._check("qf", qf), self._check("qfd", qfd))

    def ik(self, pose: ArrayLike, qf_guess: ArrayLike) -> np.ndarray:
        """Free joint angles reaching ``pose`` = (x, y, phi); needs exactly 3 free joints.

        Closed form (wrist point, then the two-link part, both elbow branches); the branch nearest to
        ``qf_guess`` is taken and every angle is shifted by 2 pi multiples to lie within pi of the guess,
        then up to 3 Newton steps polish the pose. phi is therefore matched modulo 2 pi.
        Raises ``IKError`` when the pose is out of reach or a merged segment has zero length.
        """
        if self.nf != 3:
            raise ValueError(f"ik needs exactly 3 free joints, this chain has {self.nf} (free={self.free})")
        pose = np.asarray(pose, dtype=float)
        if pose.shape != (3,) or not np.isfinite(pose).all():
            raise ValueError(f"pose must be 3 finite numbers (x, y, phi), got {pose}")
        guess = self._check("qf_guess", qf_guess)
        seg_len, alpha, scale = self._seg_len, self._seg_angle, self._scale
        l0, l1 = float(seg_len[0]), float(seg_len[1])
        if min(l0, l1) <= 1e-12 * scale:
            raise IKError(f"merged segment length is zero ({seg_len[:2]}) for locked={self.locked}: "
                          "the position does not depend on one free joint")
        theta2 = pose[2] - self.phi_offset
        c2, s2 = math.cos(theta2), math.sin(theta2)
        seg2 = self.segments[2]
        wrist = pose[:2] - np.array([c2 * seg2[0] - s2 * seg2[1], s2 * seg2[0] + c2 * seg2[1]])
        d = wrist - self.base_offset
        r = math.hypot(d[0], d[1])
        r_max, r_min = l0 + l1, abs(l0 - l1)
        cos_g = (r * r - l0 * l0 - l1 * l1) / (2.0 * l0 * l1)
        if abs(cos_g) > 1.0:
            if r > r_max * (1.0 + _REACH_TOL):
                raise IKError(f"pose {pose} out of reach: wrist point is {r - r_max:.6g} m beyond the outer "
                              f"reach {r_max:.6g} m (distance {r:.6g} m from the base offset)")
            if r < r_min * (1.0 - _REACH_TOL) - _REACH_TOL * scale:
                raise IKError(f"pose {pose} out of reach: wrist point is {r_min - r:.6g} m inside the inner "
                              f"reach {r_min:.6g} m (distance {r:.6g} m from the base offset)")
            cos_g = max(-1.0, min(1.0, cos_g))
        best, best_dist = None, math.inf
        for elbow in (1, -1):
            beta0, g = two_link_angles(float(d[0]), float(d[1]), l0, l1, cos_g, elbow)
            th0 = beta0 - alpha[0]
            th1 = beta0 + g - alpha[1]
            cand = np.array([th0, th1 - th0, theta2 - th1])
            cand = guess + _wrap(cand - guess)
            diff = cand - guess
            dist = math.sqrt(float(diff.dot(diff)))  # what np.linalg.norm computes for a vector
            if dist < best_dist:
                best, best_dist = cand, dist
        assert best is not None
        return self._polish(pose, best)

    def _residual(self, pose: np.ndarray, qf: np.ndarray) -> np.ndarray:
        err = pose - self._fk(qf)
        err[2] = float(_wrap(err[2]))
        return err

    def _polish(self, pose: np.ndarray, qf: np.ndarray) -> np.ndarray:
        err = self._residual(pose, qf)
        norm = float(np.abs(err).max())
        for _ in range(3):
            if norm <= _POLISH_TOL:
                break
            inv, _ = inverse_3x3(self._jacobian(qf))
            if inv is None:
                break
            step = inv @ err
            trial = qf + step
            trial_err = self._residual(pose, trial)
            trial_norm = float(np.abs(trial_err).max())
            if not trial_norm < norm:
                break
            qf, err, norm = trial, trial_err, trial_norm
        if norm > _ACCEPT_TOL * max(1.0, self._scale):
            raise IKError(f"ik did not converge for pose {pose}: residual {norm:.3g}")
        return qf

    def ik_derivatives(
        self,
        pose: ArrayLike,
        vel: ArrayLike,
        acc: ArrayLike,
        qf_guess: ArrayLike,
        max_condition: float = 1e8,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(qf, qfd, qfdd) for tip (pose, vel, acc): qfd = J^-1 vel, qfdd = J^-1 (acc - Jdot qfd).

        Raises ``IKError`` near a singularity: when the Frobenius condition number of J
        (``condition_estimate_3x3``, between cond_2(J) and 3 cond_2(J)) exceeds ``max_condition``.
        """
        vel = np.asarray(vel, dtype=float)
        acc = np.asarray(acc, dtype=float)
        for name, v in (("vel", vel), ("acc", acc)):
            if v.shape != (3,) or not np.isfinite(v).all():
                raise ValueError(f"{name} must be 3 finite numbers, got {v}")
        qf = self.ik(pose, qf_guess)
        inv, cond = inverse_3x3(self._jacobian(qf))
        if inv is None or not cond <= max_condition:
            raise IKError(f"Jacobian near singular at qf={qf}: condition number (Frobenius) {cond:.3g} "
                          f"> max_condition {max_condition:.3g}")
        qfd = inv @ vel
        qfdd = inv @ (acc - self._jacobian_dot(qf, qfd) @ qfd)
        return qf, qfd, qfdd
