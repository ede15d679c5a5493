"""The planner's view of the five-bar (``PlannerKinematics``): nominal motion, path, path tracking.

Nominal motion: the 4-5-6 polynomial of the scenario's trajectory joints (the initial active set,
paper: leg1_phi1 120 -> 60 deg, leg1_phi2 -90 -> -30 deg over 10 s); the two other joints close the
loop on the configured elbow branches, their rates and accelerations from the closure
(qd = S qd_a, qdd = S qdd_a + Sdot qd_a), so A qd = 0 and A qdd = -Adot qd hold for all four joints.
Path: the end effector (leg 1 tip) (x [m], y [m], 0) in the world frame with its first and second
time derivatives (the five-bar has no orientation task). Tracking: closed-form inverse kinematics of
the end-effector point on the configured branches (``fivebar_kinematics.ik_derivatives``); the
five-bar never locks a joint, so ``locked_angles`` is empty and a non-empty ``locked`` is an error.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ft_msgs_py.layouts import SupervisorOutput
from ft_robot_models.fivebar import FiveBarModel
from ft_robot_models.fivebar_kinematics import ee_derivatives, ik_derivatives
from ft_robot_models.robots import build_manipulator, nominal_endpoints
from ft_scenario.model import Scenario
from ft_supervisor.trajectories import Poly456Trajectory


class FiveBarPlannerKinematics:
    """``PlannerKinematics`` of the five-bar; ``active`` is the nominal active pair (joint indices)."""

    n = 4

    def __init__(self, model: FiveBarModel, nominal: Poly456Trajectory, active: Sequence[int]) -> None:
        pair = [int(i) for i in active]
        if len(pair) != 2 or len(set(pair)) != 2 or any(not 0 <= i < 4 for i in pair):
            raise ValueError(f"trajectory.joints: the five-bar's nominal motion needs two distinct joints "
                             f"(an active pair), got indices {list(active)}")
        if nominal.q_start.shape != (2,):
            raise ValueError(f"nominal trajectory must move the 2 active joints, got {nominal.q_start.shape}")
        order = np.argsort(pair)
        self.model = model
        self.active = tuple(sorted(pair))
        self._order = order  # trajectory order -> increasing joint order
        self._nominal = nominal
        self._cache_tau: float | None = None
        self._cache: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._q_start = model.configuration_from_active(nominal.q_start[order], self.active)
        model.dependent_velocity_map(self._q_start, self.active)  # ValueError if singular at the start

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> FiveBarPlannerKinematics:
        """From a validated scenario: the TRUE geometry (the model error affects only mass properties)."""
        robot = scenario.robot
        if robot.kind != "fivebar":
            raise ValueError(f"robot.kind: FiveBarPlannerKinematics needs 'fivebar', got {robot.kind!r}")
        start, end, idx = nominal_endpoints(scenario)
        nominal = Poly456Trajectory(start, end, scenario.trajectory.duration_s)
        return cls(build_manipulator(robot), nominal, idx)

    def condition(self, q: np.ndarray, controlled: Sequence[int]) -> float:
        """Condition number of the controlled (active) set at q (inf if singular)."""
        return self.model.active_set_condition(q, tuple(controlled))

    def nominal(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) of all four joints at path time ``tau`` [s] (rad, rad/s, rad/s^2)."""
        tau = float(tau)
        if tau == self._cache_tau and self._cache is not None:
            q, qd, qdd = self._cache
            return q.copy(), qd.copy(), qdd.copy()
        pa, va, aa = self._nominal.evaluate(tau)
        o = self._order
        model = self.model
        q = model.configuration_from_active(pa[o], self.active, self._q_start)
        s = model.dependent_velocity_map(q, self.active)
        qd = s @ va[o]
        qdd = s @ aa[o] + model.passive_acceleration(q, qd, self.active)
        self._cache_tau, self._cache = tau, (q, qd, qdd)
        return q.copy(), qd.copy(), qdd.copy()

    def path(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """End effector (x, y, 0) [m], velocity [m/s] and acceleration [m/s^2] on the nominal path."""
        xy, v, a = ee_derivatives(self.model, *self.nominal(tau))
        return np.append(xy, 0.0), np.append(v, 0.0), np.append(a, 0.0)

    def locked_angles(self, mode: SupervisorOutput, q: np.ndarray) -> dict[int, float]:
        """The five-bar never locks a joint (a failed actuator swings freely in the closed chain)."""
        return {}

    def track(self, pose: np.ndarray, vel: np.ndarray, acc: np.ndarray, controlled: Sequence[int],
              locked: Mapping[int, float], q_guess: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) of all four joints putting the end effector at ``pose[:2]`` with ``vel[:2]``,
        ``acc[:2]``; ValueError if out of reach or the ``controlled`` set is singular there."""
        if locked:
            raise ValueError(f"the five-bar never locks a joint, got locked = {dict(locked)}")
        p = np.asarray(pose, dtype=float)
        v = np.asarray(vel, dtype=float)
        a = np.asarray(acc, dtype=float)
        return ik_derivatives(self.model, p[:2], v[:2], a[:2], controlled, q_guess)
