"""The model interface both robots offer to the controller, and the serial robot's implementation.

``controlled_dynamics(q, qd, controlled, locked) -> (M_c, h_c)``: the equations of motion in the
controlled coordinates, M_c qdd_c + h_c = tau_c [N m]. ``distribute(tau_c, q, controlled, weights)``:
the actuator torques of all n joints that produce tau_c [N m]. Joint vectors are in joint order.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol

import numpy as np

from ft_robot_models.arrays import float_copy
from ft_robot_models.friction import COULOMB_SMOOTHING_RAD_S
from ft_robot_models.robot_model import RobotDynamics


class Manipulator(Protocol):
    n: int
    joint_names: list[str]

    def controlled_dynamics(
        self, q: np.ndarray, qd: np.ndarray, controlled: tuple[int, ...], locked: Mapping[int, float]
    ) -> tuple[np.ndarray, np.ndarray]: ...

    def distribute(
        self, tau_c: np.ndarray, q: np.ndarray, controlled: tuple[int, ...], weights: np.ndarray
    ) -> np.ndarray: ...


class SerialManipulator:
    """A serial chain: the controlled coordinates are its free (unlocked) joints.

    With joints locked the dynamics are those of ``RobotDynamics.reduced(locked)`` (Pinocchio's
    ``buildReducedModel`` at the given lock angles), cached per locked set and angles.
    """

    def __init__(self, dynamics: RobotDynamics, friction_viscous: Sequence[float] | None = None,
                 friction_coulomb: Sequence[float] | None = None) -> None:
        self.dynamics = dynamics
        self.n = dynamics.n
        self.joint_names = dynamics.joint_names
        self._viscous = None if friction_viscous is None else np.asarray(friction_viscous, dtype=float)
        self._coulomb = None if friction_coulomb is None else np.asarray(friction_coulomb, dtype=float)
        self._all = tuple(range(self.n))
        self._reduced_key: tuple | None = None
        self._reduced: RobotDynamics = dynamics

    def _model_for(self, locked: Mapping[int, float]) -> RobotDynamics:
        key = tuple(sorted(locked.items()))
        if key != self._reduced_key:
            self._reduced = self.dynamics.reduced(dict(locked))
            self._reduced_key = key
        return self._reduced

    def controlled_dynamics(
        self, q: np.ndarray, qd: np.ndarray, controlled: tuple[int, ...], locked: Mapping[int, float]
    ) -> tuple[np.ndarray, np.ndarray]:
        if not locked:  # the healthy arm: every joint free, the full model, no gathers
            if tuple(controlled) != self._all:
                raise ValueError(f"serial robot: controlled joints {controlled} must be the free joints {self._all}")
            if self._viscous is None and self._coulomb is None:  # ``_full_dynamics`` without friction
                return self.dynamics.mass_matrix_and_bias(q, qd)
            return self._full_dynamics(q, qd)
        free = tuple(i for i in range(self.n) if i not in locked)
        if tuple(controlled) != free:
            raise ValueError(f"serial robot: controlled joints {controlled} must be the free joints {free}")
        model = self._model_for(locked)
        idx = list(free)
        qf, qdf = q[idx], qd[idx]
        m = model.mass_matrix(qf)
        h = model.bias(qf, qdf)
        if self._viscous is not None:
            h = h + self._viscous[idx] * qdf
        if self._coulomb is not None:
            h = h + self._coulomb[idx] * np.tanh(qdf / COULOMB_SMOOTHING_RAD_S)
        return m, h

    def _full_dynamics(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``controlled_dynamics`` with nothing locked (the same numbers as with the gathers)."""
        m, h = self.dynamics.mass_matrix_and_bias(q, qd)
        if self._viscous is not None:
            h = h + self._viscous * qd
        if self._coulomb is not None:
            h = h + self._coulomb * np.tanh(qd / COULOMB_SMOOTHING_RAD_S)
        return m, h

    def distribute(
        self, tau_c: np.ndarray, q: np.ndarray, controlled: tuple[int, ...], weights: np.ndarray
    ) -> np.ndarray:
        if tuple(controlled) == self._all:  # every joint controlled: a copy
            return float_copy(tau_c)
        tau = np.zeros(self.n)
        tau[list(controlled)] = tau_c
        return tau
