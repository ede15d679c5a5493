"""Joint brake: a friction brake of capacity ``max_torque_nm`` that ends in a mechanical lock.

While slipping, the brake torque on an engaged, unlocked joint is

    tau_b = -clip(b * qd, -max_torque, max_torque)            [N m]

i.e. Coulomb friction of capacity ``max_torque`` regularised by a linear zone of slope ``b`` for
|qd| < max_torque / b. At the end of a control step a braked joint locks (qd := 0, the plant becomes
the reduced robot) when |qd| < ``lock_speed_rad_s`` or when qd changed sign over the step (the joint
passed through rest inside the step, where a real friction brake grips); a joint already slower than
the lock speed when its brake engages locks at once. The lock is mechanical: it holds any load.

Why the default slope is stiff: a joint under a static load tau_L (gravity) creeps at tau_L / b in
the linear zone and never gets below the lock speed unless b > tau_L / lock_speed. Measured on the
paper's 4R (phi1, phi2, phi4 locked, phi3 braked from -1 rad/s, tau_L up to 14 N m): b = 50 N m s/rad
still creeps at 0.08 rad/s after 10 s; b = 1e5 locks it after 27 ms. The
default b = 1e5 = max_torque / lock_speed makes the linear zone exactly the lock zone, so the brake
acts with its full capacity until the joint reaches rest, and the sign-change rule catches the step
where it does (that one stiff step stays bounded: |tau_b| <= max_torque).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BrakeModel:
    """Brake parameters shared by every joint: slope b [N m s/rad], capacity [N m], lock speed [rad/s]."""

    viscous_nms_per_rad: float = 1.0e5
    max_torque_nm: float = 100.0
    lock_speed_rad_s: float = 1e-3

    def __post_init__(self) -> None:
        for name in ("viscous_nms_per_rad", "max_torque_nm", "lock_speed_rad_s"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"BrakeModel.{name} must be finite and > 0, got {value!r}")

    def torque(self, qd: np.ndarray) -> np.ndarray:
        """Brake torque [N m] on engaged joints moving at ``qd`` [rad/s] (a new array)."""
        out = -self.viscous_nms_per_rad * qd
        np.maximum(out, -self.max_torque_nm, out=out)
        np.minimum(out, self.max_torque_nm, out=out)
        return out
