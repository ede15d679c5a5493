"""Compensation of detected partial actuator failures in the controller (issue 14).

The supervisor's mode carries in ``weights`` each actuator's estimated effectiveness e (1 healthy,
0 failed). An actuator with 0 < e < 1 delivers e times its command, so the controller commands the
torque it wants delivered divided by e, clipped to the joint's torque limit. On the five-bar the
delivered torques are first redistributed away from the weakened actuator: the distribution's cost
weight of actuator j is 1 / e_j (eq. 2-4 minimise sum w_j tau_j^2), 0 for a failed one.
"""

from __future__ import annotations

import numpy as np


def distribution_weights(effectiveness: np.ndarray) -> np.ndarray:
    """W of eq. 2-4 from the effectiveness: 1 / e for 0 < e <= 1, 0 (failed) for e = 0."""
    e = np.asarray(effectiveness, dtype=float)
    if (e == 1.0).all():
        return e
    return np.where(e > 0.0, 1.0 / np.where(e > 0.0, e, 1.0), 0.0)


def compensate(tau: np.ndarray, effectiveness: np.ndarray, limits: np.ndarray | None) -> np.ndarray:
    """Commands [N m] that deliver ``tau`` through actuators of this effectiveness, within +-limits."""
    e = np.asarray(effectiveness, dtype=float)
    if (e == 1.0).all():
        return tau
    weak = (e > 0.0) & (e < 1.0)
    if not weak.any():
        return tau
    out = tau.copy()
    out[weak] = tau[weak] / e[weak]
    if limits is not None:
        out[weak] = np.clip(out[weak], -limits[weak], limits[weak])
    return out
