"""The five-bar plant: two legs with the loop-closure constraint, actuator faults and friction.

Same public interface as ``serial_plant.SerialPlant``. One ``step`` holds the commanded torque over
[t_k, t_k+1) (zero-order hold), passes it through the actuator bank and integrates the constrained
dynamics of the two legs (joint order leg1_phi1, leg1_phi2, leg2_phi1, leg2_phi2)

    M qdd = tau + tau_f - h + A^T lambda,      A qdd = -Adot qd

(M, h of each leg from Pinocchio; A the closure Jacobian, lambda the closure force [N]) by RK4 with
``substeps`` sub-steps. Drift control: after every RK4 sub-step q is projected onto c(q) = 0 by
minimum-norm Newton (to 1e-13 m) and qd onto A qd = 0 (minimum-norm), so the closure error stays at
round-off level. Friction as the serial plant: tau_f = -viscous qd - coulomb tanh(qd / 1e-3 rad/s).

The five-bar never brakes (the paper redistributes torque instead): brake commands are ignored,
``locked`` and ``brake_torque`` stay all False / zero and ``force_lock`` raises.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ft_robot_models.fivebar import FiveBarModel
from ft_robot_models.friction import COULOMB_SMOOTHING_RAD_S
from ft_sim.actuators import ActuatorBank
from ft_sim.joint_vectors import check_plant_timing, joint_vector
from ft_sim.plant_guard import check_new_state

_PROJECTION_TOL_M = 1e-13
_PROJECTION_MAX_ITER = 8


class FiveBarPlant:
    """Simulated five-bar: state (q, qd) of all four joints on the closure manifold, faults, friction."""

    def __init__(
        self,
        model: FiveBarModel,
        q0: Sequence[float] | np.ndarray,
        qd0: Sequence[float] | np.ndarray,
        dt_s: float,
        actuators: ActuatorBank,
        brake: object | None = None,
        substeps: int = 1,
        viscous_friction: np.ndarray | None = None,
        coulomb_friction: np.ndarray | None = None,
        max_speed_rad_s: float = math.inf,
    ) -> None:
        n = model.n
        check_plant_timing(n, dt_s, substeps, actuators)
        self.model = model
        self._chains = model.leg_chains
        self.n = n
        self.joint_names = list(model.joint_names)
        self.dt_s = float(dt_s)
        self.substeps = int(substeps)
        self.actuators = actuators
        self.brake = brake  # kept for interface parity; never used
        self.max_speed_rad_s = float(max_speed_rad_s)  # plant_guard: a faster step is refused
        self.viscous_friction = joint_vector(
            "viscous_friction", 0.0 if viscous_friction is None else viscous_friction, n, nonneg=True
        )
        self.coulomb_friction = joint_vector(
            "coulomb_friction", 0.0 if coulomb_friction is None else coulomb_friction, n, nonneg=True
        )
        q = joint_vector("q0", q0, n)
        qd = joint_vector("qd0", qd0, n)
        closure = float(np.linalg.norm(model.closure(q)))
        if closure > 1e-6:
            raise ValueError(f"q0 = {q} does not close the loop (closure error {closure:.3g} m > 1e-6 m)")
        rate = float(np.linalg.norm(model.closure_jacobian(q) @ qd))
        if rate > 1e-6:
            raise ValueError(f"qd0 = {qd} violates the closure (|A qd0| = {rate:.3g} m/s > 1e-6 m/s)")
        ql, qdl = self._project(q.tolist(), qd.tolist())
        self.q = np.array(ql)
        self.qd = np.array(qdl)
        self.step_index = 0
        self.locked = np.zeros(n, dtype=bool)
        self.braked = np.zeros(n, dtype=bool)
        self.applied_torque = np.zeros(n)
        self.brake_torque = np.zeros(n)
        self.events: list[tuple[int, str, int]] = []
        self._onsets: dict[int, list[int]] = {}
        for k, j in actuators.onset_steps():
            self._onsets.setdefault(k, []).append(j)
        self._last_lambda = np.zeros(2)

    # --- state --------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """t = step_index * dt_s [s]."""
        return self.step_index * self.dt_s

    def health(self) -> np.ndarray:
        """ActuatorHealth per joint at the current step (never LOCKED on the five-bar)."""
        return self.actuators.health(self.step_index)

    def tip_pose(self) -> np.ndarray:
        """(x [m], y [m], 0.0) of the end effector (leg 1 tip)."""
        return self.model.tip_pose(self.q)

    def energy(self) -> float:
        """Kinetic + gravitational potential energy [J]."""
        return self.model.kinetic_energy(self.q, self.qd) + self.model.potential_energy(self.q)

    def closure_error(self) -> float:
        """|tip1 - tip2| [m] of the current state."""
        return float(np.linalg.norm(self.model.closure(self.q)))

    def closure_force(self) -> np.ndarray:
        """Closure force lambda (2,) [N] on leg 1's tip (the reaction on leg 2 is -lambda), at the
        start of the last step (first RK4 stage)."""
        return self._last_lambda.copy()

    def force_lock(self, joint: int) -> None:
        """Not supported: the five-bar redistributes torque and never brakes or locks a joint."""
        raise NotImplementedError(
            f"FiveBarPlant.force_lock({joint!r}): the five-bar never locks a joint (a failed actuator is "
            "handled by torque redistribution, paper section 3)"
        )

    # --- dynamics -----------------------------------------------------------------------
    def _accel(self, q: list[float], qd: list[float], tau: list[float]) -> tuple[list[float], float, float]:
        """Constrained joint acceleration (4 floats) and the closure force (lx, ly) [N]."""
        leg1, leg2 = self.model.legs
        chain1, chain2 = self._chains
        qa = np.array(q)
        va = np.array(qd)
        m1 = pin.crba(leg1.model, leg1.data, qa[0:2])
        a11, a12, a22 = float(m1[0, 0]), float(m1[0, 1]), float(m1[1, 1])
        m2 = pin.crba(leg2.model, leg2.data, qa[2:4])
        b11, b12, b22 = float(m2[0, 0]), float(m2[0, 1]), float(m2[1, 1])
        h1 = pin.nonLinearEffects(leg1.model, leg1.data, qa[0:2], va[0:2]).tolist()
        h2 = pin.nonLinearEffects(leg2.model, leg2.data, qa[2:4], va[2:4]).tolist()
        f0, f1 = tau[0] - h1[0], tau[1] - h1[1]
        f2, f3 = tau[2] - h2[0], tau[3] - h2[1]
        _, _, j00, j01, j10, j11, d1x, d1y = chain1.two_link_terms(q[0], q[1], qd[0], qd[1])
        _, _, k00, k01, k10, k11, d2x, d2y = chain2.two_link_terms(q[2], q[3], qd[2], qd[3])
        # leg inverses
        da = a11 * a22 - a12 * a12
        i11, i12, i22 = a22 / da, -a12 / da, a11 / da
        db = b11 * b22 - b12 * b12
        n11, n12, n22 = b22 / db, -b12 / db, b11 / db
        # unconstrained accelerations
        u0, u1 = i11 * f0 + i12 * f1, i12 * f0 + i22 * f1
        u2, u3 = n11 * f2 + n12 * f3, n12 * f2 + n22 * f3
        # Minv A^T: leg 1 rows Minv1 J1^T, leg 2 rows -Minv2 J2^T
        p00, p01 = i11 * j00 + i12 * j01, i11 * j10 + i12 * j11
        p10, p11 = i12 * j00 + i22 * j01, i12 * j10 + i22 * j11
        r00, r01 = -(n11 * k00 + n12 * k01), -(n11 * k10 + n12 * k11)
        r10, r11 = -(n12 * k00 + n22 * k01), -(n12 * k10 + n22 * k11)
        # K = A Minv A^T
        c00 = j00 * p00 + j01 * p10 - k00 * r00 - k01 * r10
        c01 = j00 * p01 + j01 * p11 - k00 * r01 - k01 * r11
        c11 = j10 * p01 + j11 * p11 - k10 * r01 - k11 * r11
        # rhs = -Adot qd - A u
        e0 = -(d1x - d2x) - (j00 * u0 + j01 * u1 - k00 * u2 - k01 * u3)
        e1 = -(d1y - d2y) - (j10 * u0 + j11 * u1 - k10 * u2 - k11 * u3)
        dk = c00 * c11 - c01 * c01
        lx = (c11 * e0 - c01 * e1) / dk
        ly = (-c01 * e0 + c00 * e1) / dk
        return (
            [
                u0 + p00 * lx + p01 * ly,
                u1 + p10 * lx + p11 * ly,
                u2 + r00 * lx + r01 * ly,
                u3 + r10 * lx + r11 * ly,
            ],
            lx,
            ly,
        )

    def _project(self, q: list[float], qd: list[float]) -> tuple[list[float], list[float]]:
        """Minimum-norm projection of q onto c(q) = 0 (Newton) and of qd onto A qd = 0."""
        chain1, chain2 = self._chains
        for it in range(_PROJECTION_MAX_ITER + 1):
            t1x, t1y, j00, j01, j10, j11, _, _ = chain1.two_link_terms(q[0], q[1])
            t2x, t2y, k00, k01, k10, k11, _, _ = chain2.two_link_terms(q[2], q[3])
            rx, ry = t1x - t2x, t1y - t2y
            a = (j00, j01, -k00, -k01)
            b = (j10, j11, -k10, -k11)
            g00 = j00 * j00 + j01 * j01 + k00 * k00 + k01 * k01
            g01 = j00 * j10 + j01 * j11 + k00 * k10 + k01 * k11
            g11 = j10 * j10 + j11 * j11 + k10 * k10 + k11 * k11
            det = g00 * g11 - g01 * g01
            if abs(rx) + abs(ry) < _PROJECTION_TOL_M or it == _PROJECTION_MAX_ITER:
                break
            yx = (g11 * rx - g01 * ry) / det
            yy = (-g01 * rx + g00 * ry) / det
            q = [q[i] - a[i] * yx - b[i] * yy for i in range(4)]
        vx = sum(a[i] * qd[i] for i in range(4))
        vy = sum(b[i] * qd[i] for i in range(4))
        yx = (g11 * vx - g01 * vy) / det
        yy = (-g01 * vx + g00 * vy) / det
        qd = [qd[i] - a[i] * yx - b[i] * yy for i in range(4)]
        return q, qd

    # --- stepping -----------------------------------------------------------------------
    def step(self, tau_cmd: np.ndarray, brake_cmd: np.ndarray | None = None, *, checked: bool = False) -> None:
        """Advance one control period with ``tau_cmd`` [N m] held; ``brake_cmd`` is ignored (the
        five-bar never brakes) but, if given, must have one entry per joint. ValueError on a wrong
        shape or a non-finite torque; ``plant_guard.PlantDiverged`` (state unchanged) if the step would make
        the state non-finite or a joint faster than ``max_speed_rad_s``. ``checked``: as the serial
        plant's (a float array of n finite values, checked by the simulator core)."""
        n = self.n
        tau = tau_cmd if checked else np.asarray(tau_cmd, dtype=float)
        if not checked and tau.shape != (n,):
            raise ValueError(f"tau_cmd must have shape ({n},), got {tau.shape}")
        if not checked and not np.isfinite(tau).all():
            raise ValueError(f"tau_cmd must be finite, got {tau}")
        if brake_cmd is not None and np.shape(brake_cmd) != (n,):
            raise ValueError(f"brake_cmd must have shape ({n},), got {np.shape(brake_cmd)}")
        k = self.step_index
        for j in self._onsets.get(k, ()):
            self.events.append((k, "fault_onset", j))
        applied = self.actuators.deliver_checked(tau, k)
        self.applied_torque = applied
        tau_l = applied.tolist()
        visc = self.viscous_friction.tolist()
        coul = self.coulomb_friction.tolist()
        friction = any(visc) or any(coul)
        accel = self._accel

        def f(qs: list[float], vs: list[float]) -> tuple[list[float], float, float]:
            if not friction:
                return accel(qs, vs, tau_l)
            t = [
                tau_l[i] - visc[i] * vs[i] - coul[i] * math.tanh(vs[i] / COULOMB_SMOOTHING_RAD_S)
                for i in range(4)
            ]
            return accel(qs, vs, t)

        q, qd = self.q.tolist(), self.qd.tolist()
        h = self.dt_s / self.substeps
        h2, h6 = 0.5 * h, h / 6.0
        r = range(4)
        for sub in range(self.substeps):
            a1, lx, ly = f(q, qd)
            if sub == 0:
                self._last_lambda = np.array([lx, ly])
            v2 = [qd[i] + h2 * a1[i] for i in r]
            a2, _, _ = f([q[i] + h2 * qd[i] for i in r], v2)
            v3 = [qd[i] + h2 * a2[i] for i in r]
            a3, _, _ = f([q[i] + h2 * v2[i] for i in r], v3)
            v4 = [qd[i] + h * a3[i] for i in r]
            a4, _, _ = f([q[i] + h * v3[i] for i in r], v4)
            qn = [q[i] + h6 * (qd[i] + 2.0 * (v2[i] + v3[i]) + v4[i]) for i in r]
            qdn = [qd[i] + h6 * (a1[i] + 2.0 * (a2[i] + a3[i]) + a4[i]) for i in r]
            q, qd = self._project(qn, qdn)
        check_new_state(q, qd, k, self.joint_names, self.max_speed_rad_s)  # PlantDiverged, state unchanged
        self.q = np.array(q)
        self.qd = np.array(qd)
        self.step_index = k + 1
