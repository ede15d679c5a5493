"""``/ft/residuals``: the momentum detector's residual of one step as a labelled Float64MultiArray.

Layout ``residual_layout(n)``: step, residual (n) [N m], bound (n) [N m], alarm (n, 0/1), coordinate
(n, 0/1). Every vector is in joint order; the residual lives in the observer's coordinates (serial
arm: every joint; five-bar: the active pair), whose joints have ``coordinate`` 1; the other entries
are 0. Published by the supervisor each step with ``detection.method: momentum`` only.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np

from ft_msgs_py.layouts import Layout


@cache
def residual_layout(n: int) -> Layout:
    return Layout((("step", 1), ("residual", n), ("bound", n), ("alarm", n), ("coordinate", n)))


def residual_data(step: int, residual: np.ndarray, bound: np.ndarray, alarm: np.ndarray,
                  coordinate: np.ndarray) -> np.ndarray:
    """The flat array of ``residual_layout(n)``."""
    return np.concatenate(([float(step)], residual, bound, np.asarray(alarm, float), np.asarray(coordinate, float)))


def residual_msg(data: np.ndarray) -> Any:
    """The std_msgs/Float64MultiArray of a flat ``residual_layout`` array."""
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension  # noqa: PLC0415 (the cores stay ROS-free)

    n = (data.shape[0] - 1) // 4
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=name, size=size, stride=size)
                      for name, size in residual_layout(n).fields]
    msg.layout.data_offset = 0
    msg.data = np.asarray(data, dtype=float).tolist()
    return msg
