"""Joint sensor model: additive Gaussian noise and position quantisation, exact by default.

measured q = quantum * round((q + n_q) / quantum) (no rounding when quantum = 0), n_q ~ N(0, std_q^2);
measured qd = qd + n_v, n_v ~ N(0, std_v^2). Units rad, rad/s. The noise comes from one seeded
``numpy.random.Generator`` per ``Sensor``, so a run is reproducible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ft_robot_models.arrays import float_copy


@dataclass(frozen=True)
class SensorModel:
    """Sensor parameters: noise standard deviations, position quantum, RNG seed."""

    position_noise_std_rad: float = 0.0
    velocity_noise_std_rad_s: float = 0.0
    position_quantum_rad: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("position_noise_std_rad", "velocity_noise_std_rad_s", "position_quantum_rad"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"SensorModel.{name} must be finite and >= 0, got {value!r}")

    @property
    def exact(self) -> bool:
        """True when the sensor returns the true state unchanged."""
        return self.position_noise_std_rad == 0.0 and self.velocity_noise_std_rad_s == 0.0 and (
            self.position_quantum_rad == 0.0
        )

    def make(self) -> Sensor:
        """A new sensor with its own RNG seeded by ``seed``."""
        return Sensor(self)


class Sensor:
    """Stateful sensor (owns the RNG); build it with ``SensorModel.make()``."""

    def __init__(self, model: SensorModel) -> None:
        self.model = model
        self._rng = np.random.default_rng(model.seed)
        self._exact = model.exact

    def measure(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measured (q [rad], qd [rad/s]); new arrays, exact copies when the model is exact."""
        q_m, qd_m = float_copy(q), float_copy(qd)
        if self._exact:
            return q_m, qd_m
        m = self.model
        if m.position_noise_std_rad > 0.0:
            q_m += self._rng.normal(0.0, m.position_noise_std_rad, q_m.shape)
        if m.velocity_noise_std_rad_s > 0.0:
            qd_m += self._rng.normal(0.0, m.velocity_noise_std_rad_s, qd_m.shape)
        if m.position_quantum_rad > 0.0:
            q_m = m.position_quantum_rad * np.round(q_m / m.position_quantum_rad)
        return q_m, qd_m
