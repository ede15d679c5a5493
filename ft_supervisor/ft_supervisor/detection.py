"""Fault detection and isolation: the detector interface and the paper's latency detector.

A detector sees, each step, what the supervisor sees (the measured sample, the simulator's fault
ground truth, the previous torque command) and reports each failed actuator once. A model-based
detector replaces ``LatencyDetector`` by implementing the same ``update``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ft_msgs_py.codes import ActuatorHealth
from ft_msgs_py.samples import FaultTruth, JointSample


@dataclass(frozen=True)
class Detection:
    """A detected actuator failure: joint index, its kind, the step it is believed to have started at,
    the step it was detected at, and (partial) the estimated effectiveness."""

    joint: int
    kind: str  # 'full' | 'partial'
    failure_step: int
    detected_step: int
    effectiveness: float = 0.0


class FailureDetector(Protocol):
    def update(self, sample: JointSample, truth: FaultTruth, tau_prev: np.ndarray) -> list[Detection]: ...


class LatencyDetector:
    """The paper's assumption: a failure is reported ``latency_steps`` after it happens (default 200 ms).

    It reads the ground truth: a joint whose truth turns FAILED or PARTIAL at step k_f is reported at
    the first step k >= k_f + latency_steps.
    """

    def __init__(self, n: int, latency_steps: int) -> None:
        if latency_steps < 0:
            raise ValueError(f"latency_steps must be >= 0 (got {latency_steps})")
        self.latency_steps = latency_steps
        self._onset: dict[int, tuple[int, str]] = {}
        self._reported: set[int] = set()
        self.n = n

    def update(self, sample: JointSample, truth: FaultTruth, tau_prev: np.ndarray) -> list[Detection]:
        for j in range(self.n):
            if j in self._onset:
                continue
            h = int(truth.health[j])
            if h in (ActuatorHealth.FAILED, ActuatorHealth.LOCKED):
                self._onset[j] = (truth.step, "full")
            elif h == ActuatorHealth.PARTIAL:
                self._onset[j] = (truth.step, "partial")
        out = []
        for j, (k_f, kind) in sorted(self._onset.items()):
            if j not in self._reported and sample.step >= k_f + self.latency_steps:
                self._reported.add(j)
                out.append(Detection(j, kind, k_f, sample.step))
        return out
