"""When a detected partial failure is compensated and when it counts as a full one (issue 14).

A partial failure of estimated effectiveness e >= ``min_effectiveness`` is compensated: the supervisor
puts e into the mode's ``weights`` and the controller commands its torque / e, within the joint's torque
limit (``ft_controller.partial_compensation``). Below ``min_effectiveness``, or once the compensated
command has stayed at the torque limit for ``saturation_steps`` steps (the remaining torque does not
suffice), the failure is handled as a full one (brake and lock, or weight 0 and an active-set switch).
"""

from __future__ import annotations

import math

import numpy as np

from ft_msgs_py.layouts import SupervisorOutput
from ft_scenario.model import Scenario
from ft_supervisor.detection import Detection


class PartialFailurePolicy:
    """The compensation rule of one robot (see the module docstring)."""

    def __init__(self, n: int, min_effectiveness: float = 0.3, torque_limits_nm: np.ndarray | None = None,
                 saturation_steps: int = 20) -> None:
        self.n = n
        self.min_effectiveness = float(min_effectiveness)
        self.limits = np.full(n, math.inf) if torque_limits_nm is None else np.asarray(torque_limits_nm, float)
        self.saturation_steps = int(saturation_steps)
        self._saturated = np.zeros(n, dtype=int)
        self._limited = bool(np.isfinite(self.limits).any())

    def compensable(self, effectiveness: float) -> bool:
        return effectiveness >= self.min_effectiveness

    def escalations(self, mode: SupervisorOutput, tau_prev: np.ndarray, step: int) -> list[Detection]:
        """Full-failure detections of compensated joints whose command has stayed at the limit."""
        if not self._limited:
            return []  # no torque limit: the compensation never saturates
        compensated = (mode.weights > 0.0) & (mode.weights < 1.0) & ~mode.failed
        at_limit = compensated & (np.abs(np.asarray(tau_prev, float)) >= self.limits * (1.0 - 1e-9))
        self._saturated = np.where(at_limit, self._saturated + 1, 0)
        out = []
        for j in np.flatnonzero(self._saturated >= self.saturation_steps):
            out.append(Detection(int(j), "full", step, step, 0.0,
                                 f"compensated command at the torque limit {self.limits[j]:.6g} N m for "
                                 f"{self.saturation_steps} steps"))
            self._saturated[j] = 0
        return out


def build_partial_policy(scenario: Scenario) -> PartialFailurePolicy:
    rec = scenario.recovery
    limits = scenario.robot.torque_limits_nm
    return PartialFailurePolicy(len(scenario.robot.joint_names), rec.partial_min_effectiveness,
                                None if limits is None else np.asarray(limits, float),
                                max(1, scenario.steps(rec.partial_saturation_s)))
