"""Position-only inverse kinematics of a planar chain with locked joints (the task relaxed to (x, y)).

With one joint of the 4R locked, the reduced arm has three free joints; a position task (x [m], y [m])
leaves one degree of redundancy. The posture chosen (docs/DECISIONS.md, "Task relaxation"):

- position: Gauss-Newton with the minimum-norm step, qf <- qf + J+ (p - fk(qf)), started from the
  previous reference ``qf_guess``, each step at most 0.2 rad long (a far target, such as a recovery
  target, is approached along a continuous path, not by a jump to an arbitrary branch); the result is
  wrapped to within pi of the guess per joint. Each step is the smallest joint change that removes the
  residual to first order, so the solution is (to first order) the one nearest the previous
  reference: along a path the joints move the least, and the posture is continuous.
- velocity and acceleration: qfd = J+ v, qfdd = J+ (a - Jdot qfd) (minimum-norm rates, no self-motion).
- singularities: refused, not approached: a point whose 2 x nf position Jacobian has a condition number
  (sigma_max / sigma_min) above ``max_condition`` raises ``IKError`` (the supervisor's feasibility check
  then refuses the relaxed task there).

Frames as in ``planar_kinematics``: world x-y plane, angles relative, radians.
"""

from __future__ import annotations

import math

import numpy as np

from ft_robot_models.planar_kinematics import IKError, LockedChain, _wrap

POSITION_MAX_CONDITION = 1e3  # sigma_max / sigma_min of the 2 x nf position Jacobian
_TOL = 1e-12  # position residual [m] where Gauss-Newton stops
_ACCEPT = 1e-9  # residual [m, relative to the chain's length] above which the IK reports failure
_MAX_ITER = 200
_MAX_STEP_RAD = 0.2  # longest Gauss-Newton step: far targets are approached along a continuous path


def position_reach(lc: LockedChain) -> tuple[float, float]:
    """(inner, outer) radius [m] of the annulus the tip can reach around ``lc.base_offset``."""
    seg = [float(x) for x in lc._seg_len]
    outer = sum(seg)
    inner = max(0.0, 2.0 * max(seg) - outer)
    return inner, outer


def reach_margin(lc: LockedChain, xy: np.ndarray) -> np.ndarray:
    """Signed distance [m] of each point ``xy`` (shape (N, 2)) inside the reachable annulus: > 0 inside."""
    inner, outer = position_reach(lc)
    d = np.hypot(xy[:, 0] - lc.base_offset[0], xy[:, 1] - lc.base_offset[1])
    return np.minimum(outer - d, d - inner) if inner > 0.0 else outer - d


def _pinv_and_condition(jac: np.ndarray) -> tuple[np.ndarray, float]:
    """(J+, sigma_max / sigma_min) of a 2 x m Jacobian (m >= 2), from J J^T."""
    jjt = jac @ jac.T
    a, b, d = float(jjt[0, 0]), float(jjt[0, 1]), float(jjt[1, 1])
    det = a * d - b * b
    tr = a + d
    disc = math.sqrt(max(0.0, 0.25 * tr * tr - det))
    lam_max, lam_min = 0.5 * tr + disc, 0.5 * tr - disc
    if det <= 0.0 or lam_min <= 0.0:
        return np.zeros(jac.T.shape), math.inf
    inv = np.array([[d, -b], [-b, a]]) / det
    return jac.T @ inv, math.sqrt(lam_max / lam_min)


def position_ik(lc: LockedChain, xy: np.ndarray, qf_guess: np.ndarray,
                max_condition: float = POSITION_MAX_CONDITION) -> np.ndarray:
    """Free joint angles [rad] putting the tip at ``xy`` (x, y) [m], nearest ``qf_guess`` (see the module)."""
    xy = np.asarray(xy, dtype=float)
    if xy.shape != (2,) or not np.isfinite(xy).all():
        raise ValueError(f"xy must be 2 finite numbers, got {xy}")
    guess = np.array(qf_guess, dtype=float)
    qf = guess.copy()
    if qf.shape != (lc.nf,) or not np.isfinite(qf).all():
        raise ValueError(f"qf_guess must be {lc.nf} finite numbers, got {qf_guess}")
    if lc.nf < 2:
        raise IKError(f"position task needs 2 free joints, the chain has {lc.nf}")
    inner, outer = position_reach(lc)
    r = math.hypot(xy[0] - lc.base_offset[0], xy[1] - lc.base_offset[1])
    if r > outer or r < inner:
        raise IKError(f"position {xy} out of reach: {r:.6g} m from the base offset, reachable "
                      f"[{inner:.6g}, {outer:.6g}] m")
    scale = max(1.0, float(lc.chain.lengths.sum()))
    err = xy - lc._fk(qf)[:2]
    norm = float(np.abs(err).max())
    cond = math.inf
    for _ in range(_MAX_ITER):
        pinv, cond = _pinv_and_condition(lc._jacobian(qf)[:2])
        if norm <= _TOL * scale or not math.isfinite(cond):
            break
        step = pinv @ err
        size = math.sqrt(float(step @ step))
        qf = qf + (step if size <= _MAX_STEP_RAD else step * (_MAX_STEP_RAD / size))
        err = xy - lc._fk(qf)[:2]
        norm = float(np.abs(err).max())
    if norm > _ACCEPT * scale:
        raise IKError(f"position ik did not converge for {xy}: residual {norm:.3g} m")
    if not cond <= max_condition:
        raise IKError(f"position Jacobian near singular at qf={qf}: condition number {cond:.3g} "
                      f"> {max_condition:.3g}")
    return guess + _wrap(qf - guess)


def position_ik_derivatives(lc: LockedChain, pose: np.ndarray, vel: np.ndarray, acc: np.ndarray,
                            qf_guess: np.ndarray, max_condition: float = POSITION_MAX_CONDITION
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(qf, qfd, qfdd) following the (x, y) of ``pose``, ``vel``, ``acc`` (phi ignored), minimum-norm rates."""
    qf = position_ik(lc, np.asarray(pose, dtype=float)[:2], qf_guess, max_condition)
    pinv, _ = _pinv_and_condition(lc._jacobian(qf)[:2])
    qfd = pinv @ np.asarray(vel, dtype=float)[:2]
    qfdd = pinv @ (np.asarray(acc, dtype=float)[:2] - lc._jacobian_dot(qf, qfd)[:2] @ qfd)
    return qf, qfd, qfdd
