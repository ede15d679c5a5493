"""Actuator and fault models: what torque each joint's actuator actually delivers.

A fault is step-exact: it is active on every control interval [t_k, t_k+1) with
k >= k_f = round(time_s / dt_s); no float time comparison is ever made. Faults on one joint
compose: a 'full' fault delivers zero torque; partial faults multiply their effectiveness and the
smallest torque limit wins. A per-joint actuator saturation (``torque_limits_nm``) acts on every
joint, healthy or not. Torques in N m, times in s.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ft_msgs_py.codes import ActuatorHealth

FAULT_KINDS = ("full", "partial")


@dataclass(frozen=True)
class ActuatorFault:
    """One actuator fault of joint ``joint`` (0-based) from ``time_s`` [s] on.

    kind 'full': zero torque (free-swinging joint). kind 'partial': delivered =
    ``effectiveness`` * command, 0 <= effectiveness <= 1, then clipped to +-``torque_limit_nm``.
    """

    joint: int
    time_s: float
    kind: str
    effectiveness: float = 0.0
    torque_limit_nm: float = math.inf

    def __post_init__(self) -> None:
        if isinstance(self.joint, bool) or not isinstance(self.joint, int | np.integer) or self.joint < 0:
            raise ValueError(f"ActuatorFault.joint must be a non-negative int, got {self.joint!r}")
        if not math.isfinite(self.time_s) or self.time_s < 0.0:
            raise ValueError(f"ActuatorFault.time_s must be finite and >= 0, got {self.time_s!r}")
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"ActuatorFault.kind must be one of {FAULT_KINDS}, got {self.kind!r}")
        if not 0.0 <= self.effectiveness <= 1.0:
            raise ValueError(f"ActuatorFault.effectiveness must be in [0, 1], got {self.effectiveness!r}")
        if math.isnan(self.torque_limit_nm) or self.torque_limit_nm < 0.0:
            raise ValueError(f"ActuatorFault.torque_limit_nm must be >= 0, got {self.torque_limit_nm!r}")

    def onset_step(self, dt_s: float) -> int:
        """k_f = round(time_s / dt_s): the first control step the fault acts on."""
        return int(round(self.time_s / dt_s))


class ActuatorBank:
    """The n actuators of one robot with their scheduled faults."""

    def __init__(
        self,
        n: int,
        dt_s: float,
        faults: Sequence[ActuatorFault] = (),
        torque_limits_nm: np.ndarray | None = None,
    ) -> None:
        if n < 1:
            raise ValueError(f"ActuatorBank.n must be >= 1, got {n!r}")
        if not math.isfinite(dt_s) or dt_s <= 0.0:
            raise ValueError(f"ActuatorBank.dt_s must be finite and > 0, got {dt_s!r}")
        self.n = int(n)
        self.dt_s = float(dt_s)
        self.faults = tuple(faults)
        for f in self.faults:
            if f.joint >= self.n:
                raise ValueError(f"ActuatorFault.joint {f.joint} out of range 0..{self.n - 1}")
        if torque_limits_nm is None:
            limits = np.full(self.n, math.inf)
        else:
            limits = np.array(torque_limits_nm, dtype=float).reshape(-1)
            if limits.shape != (self.n,) or np.isnan(limits).any() or (limits <= 0.0).any():
                raise ValueError(f"torque_limits_nm must be {self.n} values > 0, got {torque_limits_nm!r}")
        self.torque_limits_nm = limits
        order = sorted(range(len(self.faults)), key=lambda i: self.faults[i].onset_step(self.dt_s))
        self._sorted = [self.faults[i] for i in order]
        self._steps = [f.onset_step(self.dt_s) for f in self._sorted]
        self._cache: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, bool]] = {}
        # the steps [lo, hi) of the last state looked up (no onset between them), and that state
        self._range = (0, 0)
        self._range_state: tuple[np.ndarray, np.ndarray, np.ndarray, bool] | None = None

    def onset_steps(self) -> list[tuple[int, int]]:
        """(onset step, joint) of every fault, by onset step."""
        return [(k, f.joint) for k, f in zip(self._steps, self._sorted, strict=True)]

    def _state(self, step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        """(effectiveness, limit, health, passthrough) for the faults active at ``step``."""
        count = bisect.bisect_right(self._steps, step)
        cached = self._cache.get(count)
        if cached is not None:
            return cached
        eff = np.ones(self.n)
        lim = self.torque_limits_nm.copy()
        health = np.full(self.n, int(ActuatorHealth.HEALTHY), dtype=int)
        for f in self._sorted[:count]:
            if f.kind == "full":
                eff[f.joint] = 0.0
                health[f.joint] = int(ActuatorHealth.FAILED)
            else:
                eff[f.joint] *= f.effectiveness
                lim[f.joint] = min(lim[f.joint], f.torque_limit_nm)
                if health[f.joint] != ActuatorHealth.FAILED:
                    health[f.joint] = int(ActuatorHealth.PARTIAL)
        passthrough = bool((eff == 1.0).all() and np.isinf(lim).all())
        for a in (eff, lim, health):
            a.setflags(write=False)
        self._cache[count] = (eff, lim, health, passthrough)
        return self._cache[count]

    def deliver(self, tau_cmd: np.ndarray, step: int) -> np.ndarray:
        """Torque [N m] actually applied over [t_step, t_step+1): faults and limits applied (a new array)."""
        tau = np.asarray(tau_cmd, dtype=float)
        if tau.shape != (self.n,):
            raise ValueError(f"tau_cmd must have shape ({self.n},), got {tau.shape}")
        return self.deliver_checked(tau, step)

    def deliver_checked(self, tau: np.ndarray, step: int) -> np.ndarray:
        """``deliver`` of a float array of shape (n,) its caller has checked (the plants)."""
        lo, hi = self._range
        if lo <= step < hi:  # the same faults act as at the last step looked up
            eff, lim, _, passthrough = self._range_state
        else:
            eff, lim, _, passthrough = self._state(step)
            count = bisect.bisect_right(self._steps, step)
            self._range = (self._steps[count - 1] if count else -math.inf,
                           self._steps[count] if count < len(self._steps) else math.inf)
            self._range_state = self._cache[count]
        if passthrough:
            return tau.copy()
        out = eff * tau
        np.maximum(out, -lim, out=out)
        np.minimum(out, lim, out=out)
        return out

    def health(self, step: int) -> np.ndarray:
        """ActuatorHealth per joint at ``step`` (HEALTHY, PARTIAL or FAILED; int array, a copy)."""
        return self._state(step)[2].copy()
