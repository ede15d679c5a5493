"""The paper's force-redundant five-bar (Level II/IV): two planar 2R legs whose tips meet.

World frame: x right, y up (vertical plane, gravity 9.81 m/s^2 along -y), z out of the plane.
Leg 1 has its base joint ``leg1_phi1`` at A = (0, 0), leg 2 its base joint ``leg2_phi1`` at
B = (base_separation_m, 0). Joint angles are relative (the elbow joint ``legX_phi2`` from its
proximal link, the base joint from +x) [rad]. Joint order everywhere:
``('leg1_phi1', 'leg1_phi2', 'leg2_phi1', 'leg2_phi2')`` = indices 0, 1, 2, 3.

Loop closure: c(q) = tip1(q0, q1) - tip2(q2, q3) = 0 [m], A = dc/dq (2, 4). For an active
(independent) pair ``a`` with passive pair ``p``: qd_p = G_a^p qd_a with G_a^p = -A_p^-1 A_a, and
qd = S qd_a where S (4, 2) holds I in the active rows and G_a^p in the passive rows. The closed-chain
dynamics in the active coordinates are M_c qdd_a + h_c = S^T tau (paper eq. 1 projected), and the
paper's eq. 2-4 distributes a generalised torque tau_c onto the four actuators with G = S^T.

Choices the paper leaves open (docs/PARALLEL.md): base separation 0.5 m, leg 2 elbow branch +1
(leg2_phi2 in (0, pi)), leg 1 elbow branch -1 (the paper's start has leg1_phi2 = -90 deg).

Dynamics of each leg come from Pinocchio (``RobotDynamics`` of the URDF by ``planar_chain_urdf``);
the kinematics of the 2R legs (tip, Jacobian, Jdot qd) are ``PlanarChain``'s closed form, which the
tests check against Pinocchio's tip frame.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace

import numpy as np
import pinocchio as pin

from ft_robot_models.planar_kinematics import PlanarChain, two_link_angles
from ft_robot_models.robot_model import GRAVITY_M_S2, RobotDynamics
from ft_robot_models.urdf import PlanarLink, planar_chain_urdf, slender_rod_mass

FIVEBAR_JOINT_NAMES = ("leg1_phi1", "leg1_phi2", "leg2_phi1", "leg2_phi2")
PAPER_FIVEBAR_LENGTHS_M = (1.0, 0.8, 1.0, 0.8)
PAPER_FIVEBAR_IZZ_KG_M2 = (0.25, 0.1, 0.25, 0.1)
PAPER_BASE_SEPARATION_M = 0.5
PAPER_LEG2_ELBOW = 1
PAPER_LEG1_ELBOW = -1
PAPER_Q0_ACTIVE_DEG = (120.0, -90.0)  # leg1_phi1, leg1_phi2 at t = 0
PAPER_QF_ACTIVE_DEG = (60.0, -30.0)  # at t = 10 s (4-5-6 polynomial)
PAPER_SECOND_FAILURE_TIME_S = 6.5  # leg1_phi2 fails (the paper does not say when; docs/PARALLEL.md)
PAPER_FIRST_FAILURE_TIME_S = 4.7  # leg2_phi2 fails

_NEWTON_TOL_M = 1e-13
_NEWTON_MAX_ITER = 60
_NEWTON_MAX_STEP_RAD = 0.5
_RANK_TOL = 1e-9  # relative singular value below which a matrix counts as rank deficient


def _four(name: str, value: Sequence[float], positive: bool = True) -> tuple[float, ...]:
    vals = tuple(float(v) for v in value)
    if len(vals) != 4:
        raise ValueError(f"FiveBarGeometry.{name} needs 4 values (joint order), got {value!r}")
    for v in vals:
        if not math.isfinite(v) or (positive and v <= 0.0):
            raise ValueError(
                f"FiveBarGeometry.{name} must be finite{' and > 0' if positive else ''}, got {value!r}"
            )
    return vals


@dataclass(frozen=True)
class FiveBarGeometry:
    """Five-bar parameters, per-link tuples in joint order (link i is the link driven by joint i).

    lengths [m], izz about the link CoM [kg m^2], masses [kg], com_fractions (CoM distance from the
    link's joint / length), base_separation_m (B - A along +x) [m], leg elbow branches (+1: the elbow
    joint angle in (0, pi), -1: in (-pi, 0)), gravity [m/s^2] along -y.
    """

    lengths: tuple[float, float, float, float] = PAPER_FIVEBAR_LENGTHS_M
    izz: tuple[float, float, float, float] = PAPER_FIVEBAR_IZZ_KG_M2
    masses: tuple[float, float, float, float] = field(
        default_factory=lambda: tuple(
            slender_rod_mass(i, L)
            for i, L in zip(PAPER_FIVEBAR_IZZ_KG_M2, PAPER_FIVEBAR_LENGTHS_M, strict=True)
        )
    )
    com_fractions: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 0.5)
    base_separation_m: float = PAPER_BASE_SEPARATION_M
    leg2_elbow: int = PAPER_LEG2_ELBOW
    leg1_elbow: int = PAPER_LEG1_ELBOW
    joint_names: tuple[str, str, str, str] = FIVEBAR_JOINT_NAMES
    gravity_m_s2: float = GRAVITY_M_S2

    def __post_init__(self) -> None:
        object.__setattr__(self, "lengths", _four("lengths", self.lengths))
        object.__setattr__(self, "izz", _four("izz", self.izz))
        object.__setattr__(self, "masses", _four("masses", self.masses))
        fr = _four("com_fractions", self.com_fractions, positive=False)
        if any(not 0.0 <= f <= 1.0 for f in fr):
            raise ValueError(f"FiveBarGeometry.com_fractions must be in [0, 1], got {self.com_fractions!r}")
        object.__setattr__(self, "com_fractions", fr)
        if not math.isfinite(self.base_separation_m):
            raise ValueError(
                f"FiveBarGeometry.base_separation_m must be finite, got {self.base_separation_m!r}"
            )
        for name in ("leg1_elbow", "leg2_elbow"):
            if getattr(self, name) not in (1, -1):
                raise ValueError(f"FiveBarGeometry.{name} must be +1 or -1, got {getattr(self, name)!r}")
        names = tuple(str(n) for n in self.joint_names)
        if len(names) != 4 or len(set(names)) != 4:
            raise ValueError(
                f"FiveBarGeometry.joint_names must be 4 distinct names, got {self.joint_names!r}"
            )
        object.__setattr__(self, "joint_names", names)
        if not math.isfinite(self.gravity_m_s2) or self.gravity_m_s2 < 0.0:
            raise ValueError(
                f"FiveBarGeometry.gravity_m_s2 must be finite and >= 0, got {self.gravity_m_s2!r}"
            )


def paper_fivebar_geometry(**overrides: object) -> FiveBarGeometry:
    """The paper's five-bar with this project's choices (docs/PARALLEL.md); any field may be overridden.

    If ``lengths`` or ``izz`` is overridden and ``masses`` is not, the masses are the slender-rod
    masses 12 Izz / L^2 of the new values; pass ``masses`` explicitly to hold them.
    """
    known = {f.name for f in fields(FiveBarGeometry)}
    unknown = set(overrides) - known
    if unknown:
        raise ValueError(f"unknown FiveBarGeometry field(s): {sorted(unknown)}")
    geo = replace(FiveBarGeometry(), **overrides)  # type: ignore[arg-type]
    if "masses" not in overrides and ("lengths" in overrides or "izz" in overrides):
        geo = replace(
            geo, masses=tuple(slender_rod_mass(i, L) for i, L in zip(geo.izz, geo.lengths, strict=True))
        )
    return geo


def _check_pair(active: Sequence[int], name: str = "active") -> tuple[tuple[int, int], tuple[int, int]]:
    """Validate an independent pair; return (active, passive), both sorted."""
    try:
        pair = tuple(int(i) for i in active)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be two joint indices in 0..3, got {active!r}") from None
    if len(pair) != 2 or pair[0] == pair[1] or any(not 0 <= i <= 3 for i in pair):
        raise ValueError(f"{name} must be two distinct joint indices in 0..3, got {active!r}")
    a = (min(pair), max(pair))
    p = tuple(i for i in range(4) if i not in a)
    return a, (p[0], p[1])


def _vec(name: str, value: object, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have {n} entries, got shape {np.shape(value)}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr


def leg_ik(base_x: float, l1: float, l2: float, x: float, y: float, elbow: int) -> tuple[float, float]:
    """Joint angles (phi1, phi2) [rad] of a 2R leg reaching (x, y) on the ``elbow`` branch; ValueError if
    the point is out of reach."""
    dx, dy = x - base_x, y
    c2 = (dx * dx + dy * dy - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if not -1.0 - 1e-12 <= c2 <= 1.0 + 1e-12:
        raise ValueError(
            f"point ({x:.6g}, {y:.6g}) m is out of reach of the leg based at ({base_x:.6g}, 0) "
            f"(distance {math.hypot(dx, dy):.6g} m, reach {abs(l1 - l2):.6g}..{l1 + l2:.6g} m)"
        )
    return two_link_angles(dx, dy, l1, l2, min(1.0, max(-1.0, c2)), elbow)


def _wrap_near(angle: float, ref: float) -> float:
    """``angle`` + 2 pi k closest to ``ref``."""
    return angle + 2.0 * math.pi * round((ref - angle) / (2.0 * math.pi))


class FiveBarModel:
    """Kinematics and closed-chain dynamics of the five-bar (see the module docstring)."""

    n = 4

    def __init__(self, geometry: FiveBarGeometry | None = None) -> None:
        geo = paper_fivebar_geometry() if geometry is None else geometry
        self.geometry = geo
        self.joint_names = list(geo.joint_names)
        links = [
            PlanarLink(
                length=geo.lengths[i], mass=geo.masses[i], izz=geo.izz[i], com_fraction=geo.com_fractions[i]
            )
            for i in range(4)
        ]
        self.leg_urdfs = (
            planar_chain_urdf("fivebar_leg1", links[0:2], geo.joint_names[0:2]),
            planar_chain_urdf(
                "fivebar_leg2", links[2:4], geo.joint_names[2:4], base_xyz=(geo.base_separation_m, 0.0, 0.0)
            ),
        )
        self.legs = tuple(RobotDynamics.from_urdf(u, gravity_m_s2=geo.gravity_m_s2) for u in self.leg_urdfs)
        #: The legs' kinematics: leg 1 based at A = (0, 0), leg 2 at B = (base_separation_m, 0).
        self.leg_chains = (
            PlanarChain(geo.lengths[0:2]),
            PlanarChain(geo.lengths[2:4], base_xy=(geo.base_separation_m, 0.0)),
        )
        self._l = geo.lengths
        self._bx = geo.base_separation_m

    # --- kinematics -------------------------------------------------------------------------
    def _kin(
        self, q: Sequence[float], qd: Sequence[float] | None = None
    ) -> tuple[tuple[float, ...], tuple[float, ...]]:
        leg1, leg2 = self.leg_chains
        if qd is None:
            return leg1.two_link_terms(q[0], q[1]), leg2.two_link_terms(q[2], q[3])
        return leg1.two_link_terms(q[0], q[1], qd[0], qd[1]), leg2.two_link_terms(q[2], q[3], qd[2], qd[3])

    def closure(self, q: np.ndarray) -> np.ndarray:
        """Loop-closure residual tip1 - tip2 (2,) [m]."""
        k1, k2 = self._kin(_vec("q", q, 4))
        return np.array([k1[0] - k2[0], k1[1] - k2[1]])

    def closure_jacobian(self, q: np.ndarray) -> np.ndarray:
        """A = d(tip1 - tip2)/dq (2, 4) [m/rad]."""
        k1, k2 = self._kin(_vec("q", q, 4))
        return np.array([[k1[2], k1[3], -k2[2], -k2[3]], [k1[4], k1[5], -k2[4], -k2[5]]])

    def closure_jacobian_dot_qd(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Adot qd (2,) [m/s^2]: the closure acceleration at zero joint acceleration."""
        k1, k2 = self._kin(_vec("q", q, 4), _vec("qd", qd, 4))
        return np.array([k1[6] - k2[6], k1[7] - k2[7]])

    def ee_position(self, q: np.ndarray) -> np.ndarray:
        """End-effector (leg 1 tip) position (x, y) [m] in the world."""
        k1, _ = self._kin(_vec("q", q, 4))
        return np.array([k1[0], k1[1]])

    def tip_pose(self, q: np.ndarray) -> np.ndarray:
        """(x [m], y [m], 0.0): the end effector has no orientation task (phi unused, 0)."""
        x, y = self.ee_position(q)
        return np.array([x, y, 0.0])

    def ee_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Leg 1 tip Jacobian with respect to all four joints (2, 4) [m/rad] (zeros for leg 2)."""
        k1, _ = self._kin(_vec("q", q, 4))
        return np.array([[k1[2], k1[3], 0.0, 0.0], [k1[4], k1[5], 0.0, 0.0]])

    def ee_jacobian_dot_qd(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Leg 1 tip Jdot qd (2,) [m/s^2]."""
        k1, _ = self._kin(_vec("q", q, 4), _vec("qd", qd, 4))
        return np.array([k1[6], k1[7]])

    def solve_dependent(
        self, q_active_values: Sequence[float], active: Sequence[int], q_guess: np.ndarray
    ) -> np.ndarray:
        """All four joints [rad] with the ``active`` joints at ``q_active_values`` (in the order of
        ``active``) and the passive ones closing the loop, by Newton from ``q_guess`` (the branch of the
        guess). ValueError if the loop cannot close (out of reach or singular)."""
        pair = tuple(int(i) for i in active) if np.ndim(active) else active
        a, p = _check_pair(pair)
        vals = _vec("q_active_values", q_active_values, 2)
        q = _vec("q_guess", q_guess, 4).copy()
        q[list(pair)] = vals
        pl = list(p)
        r = self.closure(q)
        for _ in range(_NEWTON_MAX_ITER):
            if math.hypot(r[0], r[1]) < _NEWTON_TOL_M:
                return q
            ap = self.closure_jacobian(q)[:, pl]
            det = ap[0, 0] * ap[1, 1] - ap[0, 1] * ap[1, 0]
            if abs(det) < 1e-14:
                break
            step = -np.array([ap[1, 1] * r[0] - ap[0, 1] * r[1], -ap[1, 0] * r[0] + ap[0, 0] * r[1]]) / det
            biggest = float(np.max(np.abs(step)))
            if biggest > _NEWTON_MAX_STEP_RAD:
                step *= _NEWTON_MAX_STEP_RAD / biggest
            q[pl] += step
            r = self.closure(q)
        if math.hypot(r[0], r[1]) < 1e-10:
            return q
        raise ValueError(
            f"solve_dependent: loop does not close with joints {a} at {vals} rad from guess {q_guess} "
            f"(residual {math.hypot(r[0], r[1]):.3g} m): out of reach or a singular passive set"
        )

    def ik(self, xy: Sequence[float], q_guess: np.ndarray | None = None) -> np.ndarray:
        """All four joint angles [rad] with both leg tips at ``xy`` [m], on the configured elbow
        branches; each angle is the 2 pi multiple nearest ``q_guess`` (if given).
        ValueError if out of reach."""
        x, y = _vec("xy", xy, 2)
        ln, g = self._l, self.geometry
        q = np.array(
            [
                *leg_ik(0.0, ln[0], ln[1], x, y, g.leg1_elbow),
                *leg_ik(self._bx, ln[2], ln[3], x, y, g.leg2_elbow),
            ]
        )
        if q_guess is not None:
            ref = _vec("q_guess", q_guess, 4)
            q = np.array([_wrap_near(float(v), float(r)) for v, r in zip(q, ref, strict=True)])
        return q

    def configuration_from_active(
        self, values: Sequence[float], active: Sequence[int], q_guess: np.ndarray | None = None
    ) -> np.ndarray:
        """All four joint angles [rad] with the ``active`` joints at ``values`` (in the order of
        ``active``), the passive ones closing the loop on the configured elbow branches (closed form).

        With both joints of one leg given, the other leg is solved by ``leg_ik`` on its branch (unique).
        Otherwise the end effector is an intersection of two circles (two assembly modes); the modes
        whose computed elbow angles lie on the configured branches are kept, then the one nearest
        ``q_guess`` (if given) or else the one with the higher end effector (larger y). Computed angles
        are in (-pi, pi] (the 2 pi multiple nearest ``q_guess`` if given). ValueError if the loop cannot
        close on the configured branches.
        """
        try:
            pair = tuple(int(i) for i in active)
        except (TypeError, ValueError):
            raise ValueError(f"active must be two joint indices in 0..3, got {active!r}") from None
        _check_pair(pair)
        vals = _vec("values", values, 2)
        ref = None if q_guess is None else _vec("q_guess", q_guess, 4)
        given = dict(zip(pair, (float(v) for v in vals), strict=True))
        ln, bx, g = self._l, self._bx, self.geometry
        bases = (0.0, bx)
        elbows = (g.leg1_elbow, g.leg2_elbow)
        for leg in (0, 1):
            i, j = 2 * leg, 2 * leg + 1
            if i in given and j in given:  # this leg is fully known: the other by its IK
                x, y = self.leg_chains[leg].two_link_terms(given[i], given[j])[:2]
                o = 1 - leg
                q = np.empty(4)
                q[i], q[j] = given[i], given[j]
                q[2 * o], q[2 * o + 1] = leg_ik(bases[o], ln[2 * o], ln[2 * o + 1], x, y, elbows[o])
                return self._near(q, ref, keep=pair)
        # one joint of each leg: each leg puts the end effector on a circle (centre, radius)
        circles = []
        for leg in (0, 1):
            i, j = 2 * leg, 2 * leg + 1
            if i in given:  # proximal angle known: circle about the elbow, radius of the distal link
                a = given[i]
                circles.append((bases[leg] + ln[i] * math.cos(a), ln[i] * math.sin(a), ln[j]))
            else:  # elbow angle known: circle about the base
                b = given[j]
                reach = math.hypot(ln[i] + ln[j] * math.cos(b), ln[j] * math.sin(b))
                circles.append((bases[leg], 0.0, reach))
        (x1, y1, r1), (x2, y2, r2) = circles
        dx, dy = x2 - x1, y2 - y1
        d = math.hypot(dx, dy)
        if d == 0.0 or d > r1 + r2 + 1e-12 or d < abs(r1 - r2) - 1e-12:
            raise ValueError(
                f"configuration_from_active: the loop cannot close with joints {pair} at {vals} rad "
                f"(circles of radius {r1:.6g}, {r2:.6g} m at distance {d:.6g} m)"
            )
        along = (d * d + r1 * r1 - r2 * r2) / (2.0 * d)
        h = math.sqrt(max(r1 * r1 - along * along, 0.0))
        mx, my = x1 + along * dx / d, y1 + along * dy / d
        candidates = []
        for sgn in (1.0, -1.0):
            px, py = mx - sgn * h * dy / d, my + sgn * h * dx / d
            q = np.empty(4)
            ok = True
            for leg in (0, 1):
                i, j = 2 * leg, 2 * leg + 1
                ex, ey = px - bases[leg], py
                if i in given:
                    q[i] = given[i]
                    link = math.atan2(ey - ln[i] * math.sin(q[i]), ex - ln[i] * math.cos(q[i]))
                    q[j] = _wrap_near(link - q[i], 0.0)
                    ok = ok and (q[j] * elbows[leg] > 0.0)
                else:
                    q[j] = given[j]
                    offset = math.atan2(ln[j] * math.sin(q[j]), ln[i] + ln[j] * math.cos(q[j]))
                    q[i] = _wrap_near(math.atan2(ey, ex) - offset, 0.0)
            if ok:
                candidates.append((py, q))
        if not candidates:
            raise ValueError(
                f"configuration_from_active: no assembly with joints {pair} at {vals} rad has its elbows on "
                f"the configured branches (leg1_elbow {g.leg1_elbow:+d}, leg2_elbow {g.leg2_elbow:+d})"
            )
        if ref is not None:
            best = min(candidates, key=lambda c: float(np.sum((self._near(c[1], ref, pair) - ref) ** 2)))[1]
        else:
            best = max(candidates, key=lambda c: c[0])[1]
        return self._near(best, ref, keep=pair)

    @staticmethod
    def _near(q: np.ndarray, ref: np.ndarray | None, keep: Sequence[int]) -> np.ndarray:
        """q with every computed angle (not in ``keep``) moved by 2 pi k nearest ``ref``."""
        if ref is None:
            return q
        out = q.copy()
        for i in range(4):
            if i not in keep:
                out[i] = _wrap_near(float(q[i]), float(ref[i]))
        return out

    def dependent_velocity_map(self, q: np.ndarray, active: Sequence[int]) -> np.ndarray:
        """S (4, 2) with qd = S qd_active; qd_active in increasing joint order of ``active``.
        ValueError if the passive block of A is singular."""
        s, _ = self._velocity_map(_vec("q", q, 4), active)
        return s

    def passive_acceleration(self, q: np.ndarray, qd: np.ndarray, active: Sequence[int]) -> np.ndarray:
        """Sdot qd_a (4,) [rad/s^2]: the joint acceleration at zero active acceleration, zero in the active
        rows and -A_p^-1 Adot qd in the passive ones, so that qdd = S qdd_a + Sdot qd_a satisfies
        A qdd = -Adot qd (``qd`` must satisfy A qd = 0). ValueError if the passive block of A is singular."""
        return self._velocity_map(_vec("q", q, 4), active, _vec("qd", qd, 4))[1]

    def _velocity_map(
        self, q: np.ndarray, active: Sequence[int], qd: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(S, Sdot qd_a) for the active pair; Sdot qd_a is zero without ``qd``."""
        a, p = _check_pair(active)
        k1, k2 = self._kin(q, qd)
        cols = ((k1[2], k1[4]), (k1[3], k1[5]), (-k2[2], -k2[4]), (-k2[3], -k2[5]))  # columns of A
        (p00, p10), (p01, p11) = cols[p[0]], cols[p[1]]
        det = p00 * p11 - p01 * p10
        scale = max(abs(p00), abs(p01), abs(p10), abs(p11))
        if scale == 0.0 or abs(det) <= _RANK_TOL * scale * scale:
            raise ValueError(f"active set {a} is singular at q = {q} (passive block of A has det {det:.3g})")
        i00, i01, i10, i11 = p11 / det, -p01 / det, -p10 / det, p00 / det
        s = np.zeros((4, 2))
        s[a[0], 0] = 1.0
        s[a[1], 1] = 1.0
        for c, j in enumerate(a):
            ax, ay = cols[j]
            s[p[0], c] = -(i00 * ax + i01 * ay)
            s[p[1], c] = -(i10 * ax + i11 * ay)
        sdot_qd = np.zeros(4)
        if qd is not None:
            adot_qd = np.array([k1[6] - k2[6], k1[7] - k2[7]])
            sdot_qd[list(p)] = -np.array([[i00, i01], [i10, i11]]) @ adot_qd
        return s, sdot_qd

    def active_set_condition(self, q: np.ndarray, active: Sequence[int]) -> float:
        """2-norm condition number of the passive (dependent-joint) block of A; inf if singular."""
        _, p = _check_pair(active)
        sv = np.linalg.svd(self.closure_jacobian(q)[:, list(p)], compute_uv=False)
        if sv[1] <= 1e-15 * max(sv[0], 1e-300):
            return math.inf
        return float(sv[0] / sv[1])

    # --- dynamics ---------------------------------------------------------------------------
    def _leg_terms(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Block-diagonal M (4, 4) and h = C qd + G (4,) of the two unconstrained legs."""
        m = np.zeros((4, 4))
        h = np.empty(4)
        for i, leg in enumerate(self.legs):
            sl = slice(2 * i, 2 * i + 2)
            mi = pin.crba(leg.model, leg.data, q[sl])
            m[sl, sl] = [[mi[0, 0], mi[0, 1]], [mi[0, 1], mi[1, 1]]]
            h[sl] = pin.nonLinearEffects(leg.model, leg.data, q[sl], qd[sl])
        return m, h

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Block-diagonal inertia matrix of the two unconstrained legs (4, 4) [kg m^2]."""
        q = _vec("q", q, 4)
        return self._leg_terms(q, np.zeros(4))[0]

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, qd) qd + G(q) of the two unconstrained legs (4,) [N m]."""
        return self._leg_terms(_vec("q", q, 4), _vec("qd", qd, 4))[1]

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q) of the two unconstrained legs (4,) [N m]."""
        return self.bias(q, np.zeros(4))

    def kinetic_energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        """Kinetic energy [J]."""
        qd = _vec("qd", qd, 4)
        return float(0.5 * qd @ self.mass_matrix(q) @ qd)

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential energy [J], zero at y = 0."""
        q = _vec("q", q, 4)
        return sum(leg.potential_energy(q[2 * i : 2 * i + 2]) for i, leg in enumerate(self.legs))

    def controlled_dynamics(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        controlled: Sequence[int],
        locked: Mapping[int, float] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(M_c (2, 2) [kg m^2], h_c (2,) [N m]) with M_c qdd_a + h_c = S^T tau on the closed chain.

        M_c = S^T M S, h_c = S^T (M Sdot qd_a + h); ``controlled`` is the active pair (increasing
        joint order in the result), ``qd`` the full joint velocity (assumed to satisfy A qd = 0).
        The five-bar never locks a joint: ``locked`` must be empty.
        """
        if locked:
            raise ValueError(
                f"the five-bar has no locked joints (it never brakes), got locked = {dict(locked)}"
            )
        q = _vec("q", q, 4)
        qd = _vec("qd", qd, 4)
        s, c = self._velocity_map(q, controlled, qd)  # c = Sdot qd_a
        m, h = self._leg_terms(q, qd)
        mc = s.T @ m @ s
        return 0.5 * (mc + mc.T), s.T @ (m @ c + h)

    def distribute(
        self,
        tau_c: np.ndarray,
        q: np.ndarray,
        controlled: Sequence[int],
        weights: Sequence[float] | np.ndarray,
        epsilon: np.ndarray | None = None,
    ) -> np.ndarray:
        """Actuator torques tau (4,) [N m] with S^T tau = tau_c, by the paper's eq. 2-4.

        G = S^T = [I : (G_a^p)^T] (columns in joint order), tau = W^-1 G^T (G W^-1 G^T)^-1 tau_c
        + (I - G^+ G) epsilon, W = diag(weights). A weight of 0 marks a failed actuator: its W^-1
        entry is 0 and its torque is exactly 0.0 (also in the homogeneous term). ValueError if the
        remaining actuators cannot produce tau_c (G W^-1 G^T rank deficient).
        """
        tau_c = _vec("tau_c", tau_c, 2)
        w = _vec("weights", weights, 4)
        if (w < 0.0).any():
            raise ValueError(f"weights must be >= 0 (0 = failed actuator), got {w}")
        q = _vec("q", q, 4)
        s, _ = self._velocity_map(q, controlled)
        g = s.T
        failed = w == 0.0
        winv = np.where(failed, 0.0, 1.0 / np.where(failed, 1.0, w))
        gw = g * winv  # G W^-1
        k = gw @ g.T
        # eigenvalues of the symmetric 2x2 K are the squared singular values of G W^-1/2
        half_trace, det = 0.5 * (k[0, 0] + k[1, 1]), k[0, 0] * k[1, 1] - k[0, 1] * k[1, 0]
        lam_max = half_trace + math.sqrt(max(half_trace * half_trace - det, 0.0))
        if lam_max <= 0.0 or det <= (_RANK_TOL * lam_max) ** 2:
            working = [self.joint_names[j] for j in range(4) if not failed[j]]
            raise ValueError(
                f"the working actuators {working} cannot produce every generalised torque for the active set "
                f"{_check_pair(controlled)[0]} at q = {q} (G W^-1 G^T is rank deficient, eigenvalues "
                f"{lam_max:.3g}, {det / lam_max if lam_max > 0.0 else 0.0:.3g})"
            )
        k_inv = np.array([[k[1, 1], -k[0, 1]], [-k[1, 0], k[0, 0]]]) / det
        g_plus = gw.T @ k_inv  # (4, 2)
        tau = g_plus @ tau_c
        if epsilon is not None:
            eps = _vec("epsilon", epsilon, 4).copy()
            eps[failed] = 0.0
            tau = tau + eps - g_plus @ (g @ eps)
        tau[failed] = 0.0
        return tau
