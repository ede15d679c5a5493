"""Checked plant arguments and per-joint vectors."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def joint_vector(name: str, value: object, n: int, nonneg: bool = False) -> np.ndarray:
    """``value`` (a scalar for every joint, or n values) as a float array of shape (n,); ValueError
    naming ``name`` if the shape is wrong, a value is not finite, or (``nonneg``) negative."""
    arr = np.array(value, dtype=float).reshape(-1) if np.ndim(value) else np.full(n, float(value))  # type: ignore[arg-type]
    if arr.shape != (n,):
        raise ValueError(f"{name} must have {n} entries, got shape {np.shape(value)}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {arr}")
    if nonneg and (arr < 0.0).any():
        raise ValueError(f"{name} must be >= 0, got {arr}")
    return arr


def check_plant_timing(n: int, dt_s: float, substeps: int, actuators: Any) -> None:
    """The arguments every plant checks: a finite dt_s [s] > 0, an integer substeps >= 1, and an actuator
    bank of n joints on the same period."""
    if not math.isfinite(dt_s) or dt_s <= 0.0:
        raise ValueError(f"dt_s must be finite and > 0, got {dt_s!r}")
    if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be an int >= 1, got {substeps!r}")
    if actuators.n != n:
        raise ValueError(f"actuators.n = {actuators.n} but the robot has {n} joints")
    if actuators.dt_s != dt_s:
        raise ValueError(f"actuators.dt_s = {actuators.dt_s} differs from the plant's dt_s = {dt_s}")
