"""The plants' state guard: a step whose new state is non-finite or absurd is never committed.

Both plants check the state their integration step produced before they store it. If a position or a
velocity is not finite, or a joint moves faster than ``MAX_JOINT_SPEED_RAD_S``, the step raises
``PlantDiverged`` and the plant keeps the state of the step before (finite and within the bound). The
simulator core turns that into a safe stop whose reason names the step, the joint and the speed
(``simulator_core``), as a real drive's speed monitor would trip; a plant never integrates into
non-finite numbers.

Why a speed bound and not only a finiteness check: an unbounded command (no ``robot.torque_limits_nm``)
from a controller that does not yet know that a joint failed can drive the arm into a finite-time
escape (docs/RESULTS.md, "Non-finite runs"); by the time a number overflows the state is meaningless for
hundreds of steps. The bound, 100 rad/s (a 1 m link's tip at 100 m/s), is far above anything a run of
this project reaches while it is physically meaningful (the paper's failing 200 ms cases peak at 35
rad/s, measured), so it changes no result that was not already absurd.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

MAX_JOINT_SPEED_RAD_S = 100.0
"""Joint speed bound [rad/s] of every simulated run (``build_simulator_core``). A plant built by hand has
none by default (``max_speed_rad_s=inf``: the physics alone, only the finiteness check): an unactuated
4R chain falling freely for 4 s does whip its last link past 100 rad/s."""


class PlantDiverged(FloatingPointError):
    """A plant step would have committed a non-finite or absurd state; the plant's state is unchanged.

    ``step`` is the step index whose interval was integrated, ``joint`` the index of the offending joint
    (or -1), ``speed_rad_s`` its speed (nan if not finite), ``detail`` a one-line reason.
    """

    def __init__(self, step: int, joint: int, speed_rad_s: float, detail: str) -> None:
        super().__init__(f"plant diverged at step {step}: {detail}")
        self.step = step
        self.joint = joint
        self.speed_rad_s = speed_rad_s
        self.detail = detail


def all_finite(values: np.ndarray) -> bool:
    """Whether every entry of the float array is finite (``np.isfinite(values).all()``): a sum of
    finite numbers is finite unless it overflows, a NaN or an infinity makes it NaN or infinite; only
    then are the entries checked one by one."""
    return math.isfinite(sum(values.tolist())) or bool(np.isfinite(values).all())


def check_new_state(q: np.ndarray | Sequence[float], qd: np.ndarray | Sequence[float], step: int,
                    joint_names: Sequence[str], max_speed_rad_s: float,
                    index: np.ndarray | None = None) -> None:
    """Raise ``PlantDiverged`` unless every q [rad] is finite and every |qd| <= ``max_speed_rad_s``.

    ``index`` maps the entries of ``q``/``qd`` to joint indices (the free joints of a locked serial arm);
    None means all joints in order.
    """
    # the fast path on Python floats: finite sums first (max() is not NaN-safe), then the fastest joint
    ql = q.tolist() if isinstance(q, np.ndarray) else list(q)
    qdl = qd.tolist() if isinstance(qd, np.ndarray) else list(qd)
    if math.isfinite(sum(ql) + sum(qdl)) and (not qdl or max(map(abs, qdl)) <= max_speed_rad_s):
        return
    speed = np.abs(np.asarray(qd, dtype=float))
    top = float(np.max(speed))
    qa = np.asarray(q, dtype=float)
    if top <= max_speed_rad_s and np.isfinite(qa).all() and math.isfinite(float(np.sum(qa))):
        return  # the norm was above the bound, no single joint is
    bad_q = ~np.isfinite(qa)
    bad_v = ~np.isfinite(speed) | (speed > max_speed_rad_s)
    local = int(np.flatnonzero(bad_v)[0]) if bad_v.any() else int(np.flatnonzero(bad_q)[0]) if bad_q.any() else -1
    joint = -1 if local < 0 else int(local if index is None else index[local])
    name = joint_names[joint] if joint >= 0 else "?"
    if bad_v.any() and np.isfinite(speed[local]):
        s = float(speed[local])
        detail = f"joint {name} at {s:.1f} rad/s exceeds the {max_speed_rad_s:g} rad/s bound"
    elif bad_v.any():
        s = float("nan")
        detail = f"joint {name} velocity became non-finite"
    elif local >= 0:
        s = float(speed[local])
        detail = f"joint {name} position became non-finite"
    else:
        s, detail = top, "the positions overflow"
    raise PlantDiverged(step, joint, s, detail)
