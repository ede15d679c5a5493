"""Plain records of what the simulator publishes each step (pure Python + numpy)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class JointSample:
    """The measured state of step ``step`` at ``time_s`` = step * dt [s] (``/joint_states``).

    position [rad] and velocity [rad/s] of all n joints (a locked joint has velocity 0); effort [N m]:
    the actuator torque actually applied over [t_{k-1}, t_k) after faults and limits (0 at step 0).
    """

    step: int
    time_s: float
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


@dataclass
class FaultTruth:
    """Ground truth of the actuators at ``step`` (``/ft/fault_truth``): one ``ActuatorHealth`` per joint.

    Only the simulator knows it; the paper's latency detector reads it, a model-based detector must not.
    """

    step: int
    health: np.ndarray
