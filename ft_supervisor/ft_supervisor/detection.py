"""Fault detection and isolation: the detector interface, the paper's latency detector and the
generalized-momentum detector.

A detector sees, each step, the measured sample, the previous torque command and (the latency
detector only: ``needs_truth``) the simulator's fault ground truth, and reports each failed actuator.
``MomentumDetector`` (``detection.method: momentum``) reads no truth: the residual of
``ft_supervisor.momentum_observer`` on the controller's model, a debounced time-varying bound, and the
signature matching of ``ft_supervisor.isolation``.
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
    kind: str  # 'full' | 'partial' | 'unisolated' (joint -1: an alarm no single actuator explains)
    failure_step: int
    detected_step: int
    effectiveness: float = 0.0
    reason: str = ""


class FailureDetector(Protocol):
    needs_truth: bool

    def update(self, sample: JointSample, truth: FaultTruth | None, tau_prev: np.ndarray) -> list[Detection]: ...


_HEALTHY, _PARTIAL = int(ActuatorHealth.HEALTHY), int(ActuatorHealth.PARTIAL)
_FULL = (int(ActuatorHealth.FAILED), int(ActuatorHealth.LOCKED))


class LatencyDetector:
    """The paper's assumption: a failure is reported ``latency_steps`` after it happens (default 200 ms).

    It reads the ground truth: a joint whose truth turns FAILED or PARTIAL at step k_f is reported at
    the first step k >= k_f + latency_steps. A partial failure is reported with the effectiveness the
    truth schedule gives it (``effectiveness[j]``, the scenario's fault: the oracle knows it too).
    """

    needs_truth = True

    def __init__(self, n: int, latency_steps: int, effectiveness: dict[int, float] | None = None) -> None:
        if latency_steps < 0:
            raise ValueError(f"latency_steps must be >= 0 (got {latency_steps})")
        self.latency_steps = latency_steps
        self.effectiveness = dict(effectiveness or {})
        self._onset: dict[int, tuple[int, str]] = {}
        self._reported: set[int] = set()
        self.n = n
        self._health_seen: np.ndarray | None = None

    def update(self, sample: JointSample, truth: FaultTruth | None, tau_prev: np.ndarray) -> list[Detection]:
        if truth is None:
            raise ValueError("LatencyDetector reads the fault truth: it was not given one")
        health = truth.health
        if len(self._onset) < self.n and health is not self._health_seen:
            # a read-only health array seen once holds nothing new (the simulator shares it while it holds)
            self._health_seen = None if health.flags.writeable else health
            for j, h in enumerate(health.tolist()):
                if j in self._onset or h == _HEALTHY:
                    continue
                if h in _FULL:
                    self._onset[j] = (truth.step, "full")
                elif h == _PARTIAL:
                    self._onset[j] = (truth.step, "partial")
        if len(self._reported) == len(self._onset):
            return []  # nothing known and not yet reported
        out = []
        for j, (k_f, kind) in sorted(self._onset.items()):
            if j not in self._reported and sample.step >= k_f + self.latency_steps:
                self._reported.add(j)
                eff = self.effectiveness.get(j, 0.0) if kind == "partial" else 0.0
                out.append(Detection(j, kind, k_f, sample.step, eff))
        return out
