"""What the planner needs of a robot's kinematics: the nominal joint motion, the original end-effector
path, and joint references that follow that path with the robot as it is now (locked joints, active set).

Poses are (x [m], y [m], phi [rad]) in the world frame; the five-bar has no phi (0).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol

import numpy as np

from ft_msgs_py.layouts import SupervisorOutput, desired_layout
from ft_robot_models.planar_kinematics import LockedChain, PlanarChain
from ft_robot_models.robots import nominal_endpoints
from ft_scenario.model import Scenario
from ft_supervisor.position_ik import position_ik_derivatives
from ft_supervisor.trajectories import Poly456Trajectory


class PlannerKinematics(Protocol):
    n: int

    def nominal(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def path(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def locked_angles(self, mode: SupervisorOutput, q: np.ndarray) -> dict[int, float]: ...

    def track(self, pose: np.ndarray, vel: np.ndarray, acc: np.ndarray, controlled: Sequence[int],
              locked: Mapping[int, float], q_guess: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


PATH_CHECK_PERIOD_S = 0.01


def track_task(kin: PlannerKinematics, pose: np.ndarray, vel: np.ndarray, acc: np.ndarray,
               controlled: Sequence[int], locked: Mapping[int, float], q_guess: np.ndarray,
               task: str = "pose") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``kin.track`` for the task 'pose' (x, y, phi) or 'position' (x, y; serial arm only)."""
    if task == "pose":
        return kin.track(pose, vel, acc, controlled, locked, q_guess)
    return kin.track(pose, vel, acc, controlled, locked, q_guess, task=task)


def check_path(kin: PlannerKinematics, tau_from: float, tau_to: float, controlled: Sequence[int],
               locked: Mapping[int, float], q_guess: np.ndarray, max_condition: float = np.inf,
               task: str = "pose") -> str | None:
    """Whether the robot as it is now (locked joints, controlled set) can follow the original path from
    path time ``tau_from`` to ``tau_to`` [s], checked every 10 ms by the same inverse kinematics the planner
    uses and, where the kinematics reports one (``condition(q, controlled)``: the five-bar's active set),
    the conditioning of the controlled set; None if it can, else what stops it."""
    condition = getattr(kin, "condition", None)
    q = np.asarray(q_guess, dtype=float)
    count = max(1, int(np.ceil((tau_to - tau_from) / PATH_CHECK_PERIOD_S)))
    for tau in np.linspace(tau_from, tau_to, count + 1):
        pose, vel, acc = kin.path(float(tau))
        try:
            q, _, _ = track_task(kin, pose, vel, acc, controlled, locked, q, task)
        except ValueError as exc:  # IKError is a ValueError
            return (f"path point at path time {tau:.3f} s unreachable for the reconfigured robot "
                    f"({task} task): {exc}")
        if condition is not None:
            cond = condition(q, tuple(controlled))
            if not cond <= max_condition:
                return (f"controlled joints {list(controlled)} ill-conditioned at path time {tau:.3f} s: "
                        f"condition number {cond:.3g} > {max_condition:.3g}")
    return None


AHEAD_STEPS = 250
"""Steps of the nominal motion and path a ``NominalAhead`` block holds (the first block of a run 8)."""

NominalRow = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""(q, qd, qdd) [rad, rad/s, rad/s^2] of the nominal joint motion and (pose, vel, acc) of the tip on the
original path at one path time; read-only views of a block."""


class NominalAhead:
    """The nominal 4-5-6 joint motion and the original path (its tip pose and derivatives) of a serial
    arm for a block of consecutive steps, evaluated in one pass of array operations
    (``Poly456Trajectory.evaluate_many``, ``PlanarChain.ee_derivatives_many``) instead of one step at a
    time: both are known functions of the path time. Row i of a block is bit for bit what
    ``evaluate`` and ``ee_derivatives`` give at tau_i = step_i dt - offset (``test_nominal_ahead``).
    The planner asks for consecutive steps; a step outside the block, another dt or offset starts a
    new block there (8 steps long unless it continues the last one)."""

    def __init__(self, nominal: Poly456Trajectory, chain: PlanarChain, steps: int = AHEAD_STEPS) -> None:
        self._nominal = nominal
        self._chain = chain
        self._steps = steps
        self._start = self._end = 0
        self._key: tuple[float, float] | None = None
        self._controlled = b""
        self._rows: list[tuple[np.ndarray, ...]] = []

    def row(self, step: int, dt_s: float, offset_s: float) -> NominalRow:
        return self.row_and_flat(step, dt_s, offset_s)[:6]

    def row_and_flat(self, step: int, dt_s: float, offset_s: float, controlled: np.ndarray | None = None,
                     mask: bytes | None = None) -> tuple[np.ndarray, ...]:
        """``row`` and, seventh, the step's flat ``desired_layout(n)`` row (read-only): the step, the six
        vectors, the path time and ``controlled`` (bool (n,), None: zeros) in their places, i.e. the
        ``DesiredState.to_array()`` of the planner's nominal phase. Another ``controlled`` than the
        block's starts a new block (the rows handed out never change). ``mask``: ``controlled.tobytes()``
        where the caller has it."""
        key = (dt_s, offset_s)
        if mask is None:
            mask = b"" if controlled is None else controlled.tobytes()
        if not (self._start <= step < self._end and key == self._key and mask == self._controlled):
            count = self._steps if step == self._end and key == self._key else min(8, self._steps)
            self._fill(step, count, dt_s, offset_s, controlled)
        return self._rows[step - self._start]

    def _fill(self, step: int, count: int, dt_s: float, offset_s: float, controlled: np.ndarray | None) -> None:
        steps = np.arange(step, step + count)
        tau = steps * dt_s - offset_s  # as step * dt - offset on floats
        blocks = [*self._nominal.evaluate_many(tau)]
        blocks += self._chain.ee_derivatives_many(*blocks)
        n = blocks[0].shape[1]
        flat = np.zeros((count, desired_layout(n).size))  # the layout's order: step, q, qd, qdd, controlled, ...
        flat[:, 0] = steps
        for i, b in enumerate(blocks[:3]):
            flat[:, 1 + i * n:1 + (i + 1) * n] = b
        if controlled is not None:
            flat[:, 1 + 3 * n:1 + 4 * n] = controlled
        flat[:, 1 + 4 * n] = tau
        for i, b in enumerate(blocks[3:]):
            flat[:, 2 + 4 * n + 3 * i:5 + 4 * n + 3 * i] = b
        for b in (*blocks, flat):
            b.flags.writeable = False  # shared rows: read them, do not modify them
        self._rows = list(zip(*blocks, flat, strict=True))
        self._start, self._end, self._key = step, step + count, (dt_s, offset_s)
        self._controlled = b"" if controlled is None else controlled.tobytes()


class SerialPlannerKinematics:
    """The planar serial arm: nominal 4-5-6 motion of every joint; after a failure the arm with its
    failed joints locked (``LockedChain``) follows the path by closed-form inverse kinematics."""

    def __init__(self, chain: PlanarChain, nominal: Poly456Trajectory, duration_s: float) -> None:
        self.chain = chain
        self.n = chain.n
        self._nominal = nominal
        self.duration_s = duration_s
        self._locked_key: tuple | None = None
        self._locked_chain: LockedChain | None = None
        self._motion_tau = float("nan")
        self._motion: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._ahead = NominalAhead(nominal, chain)
        self.nominal_ahead = self._ahead  # the planner's nominal phase reads its rows (``ahead``)

    def _joint_motion(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The nominal (q, qd, qdd) at ``tau``, kept for the last tau (the planner asks ``nominal`` and
        ``path`` at the same path time in one step); shared arrays, copied before they leave."""
        if self._motion is None or tau != self._motion_tau:
            self._motion = self._nominal.evaluate(tau)
            self._motion_tau = tau
        return self._motion

    def nominal(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q, qd, qdd = self._joint_motion(tau)
        return q.copy(), qd.copy(), qdd.copy()

    def path(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.chain.ee_derivatives(*self._joint_motion(tau), validate=False)

    def ahead(self, step: int, dt_s: float, offset_s: float) -> NominalRow:
        """``nominal(tau)`` and ``path(tau)`` at tau = step dt_s - offset_s [s] (the planner's nominal
        phase), bit for bit, from a block of ``AHEAD_STEPS`` consecutive steps evaluated at once
        (``NominalAhead``)."""
        return self._ahead.row(step, dt_s, offset_s)

    def locked_angles(self, mode: SupervisorOutput, q: np.ndarray) -> dict[int, float]:
        return {j: float(q[j]) for j in mode.failed.nonzero()[0].tolist()}

    def _chain_for(self, locked: Mapping[int, float]) -> LockedChain:
        key = tuple(sorted(locked.items()))
        if key != self._locked_key:
            self._locked_chain = LockedChain(self.chain, dict(locked))
            self._locked_key = key
        return self._locked_chain

    def track(self, pose: np.ndarray, vel: np.ndarray, acc: np.ndarray, controlled: Sequence[int],
              locked: Mapping[int, float], q_guess: np.ndarray, task: str = "pose"
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint (q, qd, qdd) following the tip reference: the full pose (closed form), or with
        ``task='position'`` its (x, y) only (``position_ik``: the posture nearest ``q_guess``)."""
        if not locked:
            raise ValueError("serial robot: path tracking by inverse kinematics needs a locked joint "
                             "(the healthy 4R is redundant)")
        lc = self._chain_for(locked)
        free = list(lc.free)
        if task == "pose":
            qf, qfd, qfdd = lc.ik_derivatives(pose, vel, acc, q_guess[free])
        else:
            qf, qfd, qfdd = position_ik_derivatives(lc, pose, vel, acc, q_guess[free])
        q = lc.full(qf)
        qd = np.zeros(self.n)
        qdd = np.zeros(self.n)
        qd[free], qdd[free] = qfd, qfdd
        return q, qd, qdd


def build_planner_kinematics(scenario: Scenario) -> PlannerKinematics:
    robot, traj = scenario.robot, scenario.trajectory
    if robot.kind == "serial":
        s_active, e_active, idx = nominal_endpoints(scenario)
        start = np.zeros(len(robot.joint_names))
        end = np.zeros(len(robot.joint_names))
        start[idx], end[idx] = s_active, e_active
        nominal = Poly456Trajectory(start, end, traj.duration_s)
        return SerialPlannerKinematics(PlanarChain(robot.lengths_m), nominal, traj.duration_s)
    if robot.kind == "fivebar":
        from ft_supervisor.fivebar_planning import FiveBarPlannerKinematics  # noqa: PLC0415

        return FiveBarPlannerKinematics.from_scenario(scenario)
    raise ValueError(f"robot.kind: unknown robot kind {robot.kind!r}")
