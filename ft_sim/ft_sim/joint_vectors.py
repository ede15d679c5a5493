"""Checked per-joint vectors and the friction law shared by the plants and the controller's model."""

from __future__ import annotations

import numpy as np

# Coulomb friction is smoothed, tau = -c tanh(qd / COULOMB_SMOOTHING_RAD_S), so that the right-hand side
# of the dynamics stays continuous for the integrator.
COULOMB_SMOOTHING_RAD_S = 1e-3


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
