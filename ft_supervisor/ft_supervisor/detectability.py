"""Whether a lost actuator torque is detectable at all under the detector's own declared bound.

The criterion that scopes the detection targets ("where the failed actuator was carrying torque",
docs/DECISIONS.md), fixed before the grid was scored against it. An actuator j that stops delivering
the share (1 - e) of its command tau_j leaves the generalized torque

    F = S^T[:, j] (1 - e) tau_j   [N m, the observer's coordinates]

unexplained; held, the first-order residual converges to r = F. The momentum observer alarms when
|r_a,i| exceeds its bound b_i = floor + z rho K sigma_v |row i of M_c N| + E_i (N m) or |(M_c^-1 r_a)_i|
exceeds b_white,i (the metric M_c^-1): the declared model-error envelope E (``model_uncertainty``
through the observer's filter), z sigma of one sample's velocity noise and the floor. A loss with
|F_i| <= b_i and |(M_c^-1 F)_i| <= b_white,i in every monitored coordinate is one the declared model
uncertainty plus one sample's noise can explain: the first-order test never sees it, however long it
lasts, and the detector keeps zero false alarms only because it does not alarm on such residuals.
The margin is max_i max(|F_i| / b_i, |(M_c^-1 F)_i| / b_white,i): detectable when > 1.

Only the E + floor part is a hard limit (the model error may cancel F exactly); the noise part is the
limit of a single filtered sample, which longer windows (the ramp test) can average below, so a loss
with margin <= 1 may still be found. The grid reports those separately.
"""

from __future__ import annotations

import numpy as np

from ft_supervisor.momentum_observer import MomentumObserver


def lost_generalized_torque(observer: MomentumObserver, joint: int, lost_nm: float) -> np.ndarray:
    """F = S^T[:, joint] lost_nm [N m] in the observer's coordinates at its last sample."""
    t = observer.terms
    if t is None:
        raise ValueError("the observer has no sample yet")
    return t.s_t[:, int(joint)] * float(lost_nm)


def loss_margin(observer: MomentumObserver, joint: int, lost_nm: float) -> float:
    """max over monitored coordinates and both tests of |F| / bound (see the module docstring), at the
    observer's last sample; ``lost_nm`` is the joint torque the actuator no longer delivers [N m]."""
    f = lost_generalized_torque(observer, joint, lost_nm)
    t = observer.terms
    assert t is not None
    monitored = np.ones(f.shape[0], dtype=bool) if observer.locked is None else ~observer.locked
    f = np.where(monitored, f, 0.0)
    white = np.linalg.solve(observer.metric_mass(t.mass), f)
    ratios = np.concatenate([np.abs(f) / observer.bound, np.abs(white) / observer.bound_white])
    return float(np.max(ratios))
