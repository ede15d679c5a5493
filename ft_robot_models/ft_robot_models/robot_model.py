"""Rigid-body dynamics of a planar chain, by Pinocchio.

``RobotDynamics`` wraps one Pinocchio model and its data. Joint order is the URDF's; all vectors
are in joint space: q [rad], qd [rad/s], qdd [rad/s^2], tau [N m]. The chain's kinematics are
``planar_chain()`` (``PlanarChain``, read from the model's joint placements).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pinocchio as pin

from ft_robot_models.planar_kinematics import PlanarChain

GRAVITY_M_S2 = 9.81


class RobotDynamics:
    """Dynamics of one serial chain; ``reduced()`` gives the chain with joints locked."""

    def __init__(
        self,
        model: pin.Model,
        joint_names: list[str],
        tip_frame: str = "tool0",
    ) -> None:
        self.model = model
        self.data = model.createData()
        self.joint_names = list(joint_names)
        self.n = model.nq
        self.tip_frame = tip_frame
        self._tip_id = model.getFrameId(tip_frame)

    @classmethod
    def from_urdf(
        cls, urdf_xml: str, gravity_m_s2: float = GRAVITY_M_S2, tip_frame: str = "tool0"
    ) -> RobotDynamics:
        """Build from URDF text; gravity acts along world -y."""
        model = pin.buildModelFromXML(urdf_xml)
        model.gravity.linear = np.array([0.0, -gravity_m_s2, 0.0])
        names = [model.names[i] for i in range(1, model.njoints)]
        if model.nq != len(names):
            raise ValueError("every joint must be revolute (nq = 1 per joint)")
        return cls(model, names, tip_frame)

    # --- dynamics ---------------------------------------------------------------------------
    # Pinocchio's Python functions return new arrays (by value, not views of ``data``), and its ``crba``
    # fills the lower triangle from the upper one (``test_dynamics_two_link``): nothing to copy here.
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q), symmetric (n, n)."""
        return pin.crba(self.model, self.data, q)

    def mass_matrix_and_bias(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``mass_matrix(q)`` and ``bias(q, qd)``, in that order, in one call."""
        model, data = self.model, self.data
        return pin.crba(model, data, q), pin.nonLinearEffects(model, data, q, qd)

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, qd) qd + G(q) [N m]."""
        return pin.nonLinearEffects(self.model, self.data, q, qd)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q) [N m]."""
        return pin.computeGeneralizedGravity(self.model, self.data, q)

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """tau = M qdd + C qd + G (RNEA) [N m]."""
        return pin.rnea(self.model, self.data, q, qd, qdd)

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """qdd = M^-1 (tau - C qd - G) (ABA) [rad/s^2]."""
        return pin.aba(self.model, self.data, q, qd, tau)

    def kinetic_energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        """Kinetic energy [J]."""
        return float(0.5 * qd @ self.mass_matrix(q) @ qd)

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential energy [J], zero at y = 0."""
        return float(pin.computePotentialEnergy(self.model, self.data, q))

    # --- kinematics -------------------------------------------------------------------------
    def planar_chain(self) -> PlanarChain:
        """The chain's kinematics read from the model: the base at joint 1's placement, link i from joint
        i to the next joint (the last one to the tip frame), each along its own +x, as
        ``urdf.planar_chain_urdf`` writes them. ValueError if the model is not such a chain."""
        m = self.model
        tip = m.frames[self._tip_id]
        links = [m.jointPlacements[i] for i in range(2, m.njoints)] + [tip.placement]
        straight = all(p.translation[0] > 0.0 and not p.translation[1:].any()
                       and np.array_equal(p.rotation, np.eye(3)) for p in links)
        if tip.parentJoint != m.njoints - 1 or not straight:
            raise ValueError(f"{self.tip_frame}: the model is not a planar chain of links along +x")
        base = m.jointPlacements[1]
        rot = base.rotation
        return PlanarChain([float(p.translation[0]) for p in links], base.translation[:2],
                           math.atan2(rot[1, 0], rot[0, 0]))

    # --- reduction --------------------------------------------------------------------------
    def reduced(self, locked: Mapping[int, float]) -> RobotDynamics:
        """The chain with joint index i (0-based, URDF order) locked at angle ``locked[i]`` [rad]."""
        if not locked:
            return self
        q_ref = pin.neutral(self.model)
        for i, angle in locked.items():
            if not 0 <= i < self.n:
                raise ValueError(f"joint index {i} out of range 0..{self.n - 1}")
            q_ref[i] = angle
        joint_ids = sorted(i + 1 for i in locked)  # Pinocchio joint 0 is the universe
        reduced = pin.buildReducedModel(self.model, joint_ids, q_ref)
        reduced.gravity = self.model.gravity
        names = [reduced.names[i] for i in range(1, reduced.njoints)]
        return RobotDynamics(reduced, names, self.tip_frame)
