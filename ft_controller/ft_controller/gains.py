"""PID gains of the computed-torque law: the paper's named sets or explicit diagonals."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ft_scenario.model import GAIN_SETS
from ft_scenario.model import Gains as GainSpec


@dataclass(frozen=True)
class Gains:
    """Diagonal gains per joint: kv [1/s], kp [1/s^2], ki [1/s^3] (error dynamics s^3 + kv s^2 + kp s + ki)."""

    kv: np.ndarray
    kp: np.ndarray
    ki: np.ndarray

    def poles(self, joint: int = 0) -> np.ndarray:
        """Closed-loop poles of one joint's error dynamics with a perfect model [1/s]."""
        return np.sort_complex(np.roots([1.0, self.kv[joint], self.kp[joint], self.ki[joint]]))


def gains_from_config(spec: str | GainSpec, n: int) -> Gains:
    """A named set (``'I'``, ``'II'``, ``'III'``) or the scenario's explicit ``Gains`` (each a number or
    one value per joint)."""
    kv, kp, ki = GAIN_SETS[spec] if isinstance(spec, str) else (spec.kv, spec.kp, spec.ki)

    def vec(v: Any) -> np.ndarray:
        arr = np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()
        if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
            raise ValueError(f"gains must be finite and > 0 (got {v!r})")
        return arr

    return Gains(vec(kv), vec(kp), vec(ki))
