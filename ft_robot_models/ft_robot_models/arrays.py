"""Small array conversions shared by the cores' per-step code."""

from __future__ import annotations

import numpy as np

_FLOAT = np.dtype(float)


def float_copy(values: np.ndarray | object) -> np.ndarray:
    """A new float64 array of ``values``: a float array's own ``copy()`` (the cheap path of a plant's
    state), anything else through ``np.array(values, dtype=float)``; the same values either way."""
    if type(values) is np.ndarray and values.dtype == _FLOAT:
        return values.copy()
    return np.array(values, dtype=float)
