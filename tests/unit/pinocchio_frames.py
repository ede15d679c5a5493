"""Pinocchio's own placement of a chain's tip frame: the reference the closed-form kinematics
(``PlanarChain``) are tested against."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ft_robot_models.robot_model import RobotDynamics


def pinocchio_tip_pose(dyn: RobotDynamics, q: np.ndarray) -> np.ndarray:
    """(x [m], y [m], phi [rad] in (-pi, pi]) of ``dyn``'s tip frame in the world, by Pinocchio."""
    pin.forwardKinematics(dyn.model, dyn.data, q)
    h = pin.updateFramePlacement(dyn.model, dyn.data, dyn.model.getFrameId(dyn.tip_frame)).homogeneous
    return np.array((h[0, 3], h[1, 3], np.arctan2(h[1, 0], h[0, 0])))
