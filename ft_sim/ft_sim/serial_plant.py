"""The serial plant: rigid-body dynamics with actuator faults, brakes, joint locks and friction.

One ``step`` advances the state by one control period dt: the commanded torque is held constant
(zero-order hold) over [t_k, t_k+1), passed through the actuator bank (faults, limits), and the free
joints are integrated by RK4 with ``substeps`` sub-steps. Joint friction on free joints is

    tau_f = -viscous * qd - coulomb * tanh(qd / 1e-3)          [N m]

(Coulomb friction smoothed by tanh over a 1 mrad/s band so the right-hand side stays continuous for
RK4; a large ``coulomb`` makes that band stiff). Brakes and locks follow ``brake.BrakeModel``. Once
joints are locked the plant integrates the reduced robot (Pinocchio ``buildReducedModel``) of the
free joints; the state vectors always hold every joint (a locked joint keeps its lock angle, qd 0).

A lock is an inelastic impact on the free joints: their generalised momentum M[free, :] qd is kept,
so qd_free := M_ff^-1 M[free, :] qd_before and then qd_locked := 0.

Event steps are the first step index whose interval or state the event governs: 'fault_onset' at
k_f, 'brake_engaged' at the first braked interval, 'joint_locked' at the step whose state first has
the joint locked: a joint braked at step k while already slower than the lock speed locks at once
(event k, no integration of that joint), one that stops during step k locks at its end (event k + 1);
``force_lock`` gives the current step.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import partial

import numpy as np
import pinocchio as pin

from ft_msgs_py.codes import ActuatorHealth
from ft_robot_models.friction import COULOMB_SMOOTHING_RAD_S
from ft_robot_models.robot_model import RobotDynamics
from ft_sim.actuators import ActuatorBank
from ft_sim.brake import BrakeModel
from ft_sim.integrators import RK4_WEIGHTS, rk4_second_order
from ft_sim.joint_vectors import check_plant_timing, joint_vector
from ft_sim.plant_guard import all_finite, check_new_state

_HEALTHY = int(ActuatorHealth.HEALTHY)
_LOCKED = int(ActuatorHealth.LOCKED)


class SerialPlant:
    """Simulated serial manipulator: state, faults, brakes, locks; all vectors in URDF joint order."""

    def __init__(
        self,
        dynamics: RobotDynamics,
        q0: Sequence[float] | np.ndarray,
        qd0: Sequence[float] | np.ndarray,
        dt_s: float,
        actuators: ActuatorBank,
        brake: BrakeModel = BrakeModel(),  # noqa: B008 - frozen dataclass, immutable default
        substeps: int = 1,
        viscous_friction: np.ndarray | None = None,
        coulomb_friction: np.ndarray | None = None,
        max_speed_rad_s: float = math.inf,
    ) -> None:
        n = dynamics.n
        check_plant_timing(n, dt_s, substeps, actuators)
        self.dynamics = dynamics
        self._chain = dynamics.planar_chain()
        self.n = n
        self.joint_names = list(dynamics.joint_names)
        self.dt_s = float(dt_s)
        self.substeps = int(substeps)
        self.actuators = actuators
        self.brake = brake
        self.q = joint_vector("q0", q0, n)
        self.qd = joint_vector("qd0", qd0, n)
        visc = 0.0 if viscous_friction is None else viscous_friction
        coul = 0.0 if coulomb_friction is None else coulomb_friction
        self.viscous_friction = joint_vector("viscous_friction", visc, n, nonneg=True)  # [N m s/rad]
        self.coulomb_friction = joint_vector("coulomb_friction", coul, n, nonneg=True)  # [N m]
        self.max_speed_rad_s = float(max_speed_rad_s)  # plant_guard: a faster step is refused
        self.step_index = 0
        self.locked = np.zeros(n, dtype=bool)
        self.braked = np.zeros(n, dtype=bool)  # brakes that acted over the last interval
        self.applied_torque = np.zeros(n)
        self.brake_torque = np.zeros(n)  # RK4-weighted mean over the last interval's stages and sub-steps
        self._no_brake = np.zeros(n, dtype=bool)
        self._no_brake_torque = np.zeros(n)
        self._no_brake.flags.writeable = self._no_brake_torque.flags.writeable = False
        self.events: list[tuple[int, str, int]] = []
        self._onsets: dict[int, list[int]] = {}
        for k, j in actuators.onset_steps():
            self._onsets.setdefault(k, []).append(j)
        self._reduced: dict[tuple[tuple[int, float], ...], RobotDynamics] = {}
        self._set_active()

    # --- state --------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """t = step_index * dt_s [s] (a product, never an accumulated sum)."""
        return self.step_index * self.dt_s

    def health(self) -> np.ndarray:
        """ActuatorHealth per joint at the current step, LOCKED for locked joints (int array)."""
        h = self.actuators.health(self.step_index)
        if any(self.locked.tolist()):
            h[self.locked] = _LOCKED
        return h

    def tip_pose(self) -> np.ndarray:
        """(x [m], y [m], phi [rad]) of the tip in the world, by the full robot's kinematics; phi wrapped
        to (-pi, pi]."""
        pose = self._chain.fk(self.q)
        pose[2] = math.atan2(math.sin(pose[2]), math.cos(pose[2]))
        return pose

    def tip_poses(self, q: np.ndarray) -> np.ndarray:
        """``tip_pose`` of the joint positions q (m, n) [rad] of m states, shape (m, 3): row i bit for
        bit what ``tip_pose`` gives with ``self.q = q[i]`` (the direct runner's poses, computed in blocks
        from the states it keeps)."""
        poses = self._chain.fk_many(q)
        poses[:, 2] = [math.atan2(math.sin(p), math.cos(p)) for p in poses[:, 2].tolist()]
        return poses

    def energy(self) -> float:
        """Kinetic + gravitational potential energy [J] of the current state."""
        return self.dynamics.kinetic_energy(self.q, self.qd) + self.dynamics.potential_energy(self.q)

    # --- locks --------------------------------------------------------------------------
    def _set_active(self) -> None:
        """Select the full or the (cached) reduced model for the current locked set."""
        self._free = np.flatnonzero(~self.locked)
        self._all_free = self._free.size == self.n
        # friction on the free joints (fixed per locked set): which terms the integration needs
        self._has_visc = bool(self.viscous_friction[self._free].any())
        self._has_coul = bool(self.coulomb_friction[self._free].any())
        self._plain = self._all_free and not (self._has_visc or self._has_coul)
        if self._all_free:
            active = self.dynamics
        else:
            key = tuple((int(j), float(self.q[j])) for j in np.flatnonzero(self.locked))
            active = self._reduced.get(key)
            if active is None:
                active = self.dynamics.reduced(dict(key))
                self._reduced[key] = active
        self._model = active.model
        self._data = active.data
        self._aba = partial(pin.aba, active.model, active.data)

    def _lock(self, joints: np.ndarray, event_step: int) -> None:
        new_locked = self.locked.copy()
        new_locked[joints] = True
        free = np.flatnonzero(~new_locked)
        if free.size:
            m = self.dynamics.mass_matrix(self.q)
            self.qd[free] = np.linalg.solve(m[np.ix_(free, free)], m[free] @ self.qd)
        self.qd[joints] = 0.0
        self.locked = new_locked
        for j in joints:
            self.events.append((event_step, "joint_locked", int(j)))
        self._set_active()

    def force_lock(self, joint: int) -> None:
        """Lock ``joint`` now at its current angle (qd_j := 0); no-op if already locked."""
        if isinstance(joint, bool) or not isinstance(joint, int | np.integer) or not 0 <= joint < self.n:
            raise ValueError(f"joint must be an int in 0..{self.n - 1}, got {joint!r}")
        if not self.locked[joint]:
            self._lock(np.array([joint]), self.step_index)

    def release(self, joint: int) -> None:
        """Release the brake's lock of ``joint``: it swings free again from rest (qd_j = 0)."""
        if self.locked[joint]:
            self.locked[joint] = False
            self.qd[joint] = 0.0
            if self.braked[joint]:
                self.braked = self.braked.copy()
                self.braked[joint] = False
            self.events.append((self.step_index, "joint_released", int(joint)))
            self._set_active()

    # --- stepping -----------------------------------------------------------------------
    def step(self, tau_cmd: np.ndarray, brake_cmd: np.ndarray | None, *, checked: bool = False) -> None:
        """Advance one control period with torque ``tau_cmd`` [N m] held and brakes ``brake_cmd`` (bool;
        None: no brake commanded).

        A brake acts only on an unlocked joint whose actuator is FAILED or PARTIAL; on a healthy
        joint the command is ignored. Raises ValueError on a wrong shape or a non-finite torque, and
        ``plant_guard.PlantDiverged`` (state unchanged) if the step would make the state non-finite
        or a joint faster than ``max_speed_rad_s``. ``checked``: ``tau_cmd`` is a float array of n
        finite values and ``brake_cmd`` None or a bool array of n values already (the simulator core
        checks every command; a mode's masks are n bools), not checked again.
        """
        n = self.n
        if checked:
            tau, bcmd = tau_cmd, brake_cmd
        else:
            tau = np.asarray(tau_cmd, dtype=float)
            if tau.shape != (n,):
                raise ValueError(f"tau_cmd must have shape ({n},), got {tau.shape}")
            if not all_finite(tau):
                raise ValueError(f"tau_cmd must be finite, got {tau}")
            bcmd = None if brake_cmd is None else np.asarray(brake_cmd, dtype=bool)
            if bcmd is not None and bcmd.shape != (n,):
                raise ValueError(f"brake_cmd must have shape ({n},), got {bcmd.shape}")
        k = self.step_index
        if k in self._onsets:
            for j in self._onsets[k]:
                self.events.append((k, "fault_onset", j))
        applied = self.actuators.deliver_checked(tau, k)
        any_brake = False
        if bcmd is not None and any(bcmd.tolist()):
            braked = bcmd & (self.actuators.health(k) != _HEALTHY) & ~self.locked
            for j in np.flatnonzero(braked & ~self.braked):
                self.events.append((k, "brake_engaged", int(j)))
            if braked.any():
                at_rest = braked & (np.abs(self.qd) < self.brake.lock_speed_rad_s)
                if at_rest.any():  # the brake grips a joint already at rest: lock before integrating
                    self._lock(np.flatnonzero(at_rest), k)
                    braked = braked & ~at_rest
                any_brake = bool(braked.any())
        else:
            braked = self._no_brake  # read-only, shared by the steps without a brake command
        self.braked = braked
        self.applied_torque = applied
        qd_start = self.qd.copy() if any_brake else self.qd
        self.brake_torque = np.zeros(n) if any_brake else self._no_brake_torque  # the same: read-only
        if self._plain and not any_brake:  # every joint free, no friction, no brake: ``_integrate``'s first case
            q, qd = self._rk4_held(self.q, self.qd, applied)
            check_new_state(q, qd, k, self.joint_names, self.max_speed_rad_s)
            self.q, self.qd = q, qd
        elif self._free.size:
            self._integrate(applied, braked, any_brake)
        self.step_index = k + 1
        if any_brake:
            lock_now = braked & (
                (np.abs(self.qd) < self.brake.lock_speed_rad_s) | (qd_start * self.qd < 0.0)
            )
            if lock_now.any():
                self._lock(np.flatnonzero(lock_now), self.step_index)

    def _rk4_held(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The substeps of one control period of the active model without friction or brake: RK4 on
        ``aba`` with ``tau`` [N m] held (q [rad], qd [rad/s] of the active model's joints)."""
        accel, h = self._aba, self.dt_s / self.substeps  # aba(model, data, q, qd, tau): tau held last
        for _ in range(self.substeps):
            q, qd = rk4_second_order(accel, q, qd, h, tau)
        return q, qd

    def _integrate(self, applied: np.ndarray, braked: np.ndarray, any_brake: bool) -> None:
        model, data, aba = self._model, self._data, pin.aba
        if self._all_free:
            q, qd, tau = self.q, self.qd, applied
            visc, coul, bmask = self.viscous_friction, self.coulomb_friction, braked
        else:
            f = self._free
            q, qd, tau = self.q[f], self.qd[f], applied[f]
            visc, coul, bmask = self.viscous_friction[f], self.coulomb_friction[f], braked[f]
        has_visc, has_coul = self._has_visc, self._has_coul
        h = self.dt_s / self.substeps
        if not (has_visc or has_coul or any_brake):
            q, qd = self._rk4_held(q, qd, tau)
        else:
            brake = self.brake
            stages: list[np.ndarray] = []

            def accel(qs: np.ndarray, vs: np.ndarray) -> np.ndarray:
                total = tau.copy()
                if has_visc:
                    total -= visc * vs
                if has_coul:
                    total -= coul * np.tanh(vs / COULOMB_SMOOTHING_RAD_S)
                if any_brake:
                    tb = brake.torque(vs) * bmask
                    stages.append(tb)
                    total += tb
                return aba(model, data, qs, vs, total)

            for _ in range(self.substeps):
                q, qd = rk4_second_order(accel, q, qd, h)
            if any_brake:
                weights = np.tile(RK4_WEIGHTS, self.substeps) / self.substeps
                mean = weights @ np.array(stages)
                if self._all_free:
                    self.brake_torque = mean
                else:
                    self.brake_torque[self._free] = mean
        check_new_state(q, qd, self.step_index, self.joint_names, self.max_speed_rad_s,
                        None if self._all_free else self._free)
        if self._all_free:
            self.q, self.qd = q, qd
        else:
            self.q[self._free] = q
            self.qd[self._free] = qd
