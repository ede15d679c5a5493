"""Steering a free-swinging joint through the dynamic coupling (non-collocated partial feedback
linearization, after Spong 1994 and Arai and Tachi 1991), for the serial arm with one failed actuator.

Equations of motion of the whole arm, partitioned into the passive joint p (no torque) and the active
joints a:  M_pp qdd_p + M_pa qdd_a + h_p = 0,  M_ap qdd_p + M_aa qdd_a + h_a = tau_a.

The passive joint is given the outer-loop acceleration v_p = qdd_p,d + kv e_p' + kp e_p. Its row of
the equations is one linear constraint on the active accelerations: M_pa qdd_a = -(M_pp v_p + h_p).
Of the accelerations that satisfy it, the one nearest (Euclidean) the active joints' own outer loop
v_a = qdd_a,d + kv e_a' + kp e_a is taken:

    qdd_a = v_a + M_pa^T (-(M_pp v_p + h_p) - M_pa v_a) / (M_pa M_pa^T)

so the active joints keep tracking their reference in the directions orthogonal to M_pa^T and move
along M_pa^T only as much as the passive joint needs. Then tau_a = M_aa qdd_a + M_ap v_p + h_a, from the
controller's (erroneous) model; with torque limits each active torque is clipped. The motion of the
active joints along M_pa^T is not controlled (the zero dynamics): the supervisor's feasibility check
predicts it (``ft_supervisor.reposition``). Units: rad, rad/s, rad/s^2, N m.
"""

from __future__ import annotations

import numpy as np


def coupling_torque(m: np.ndarray, h: np.ndarray, passive: int, v_p: float, v_a: np.ndarray,
                    limits: np.ndarray | None = None) -> np.ndarray:
    """Torques [N m] of all n joints (0 at ``passive``) that give the passive joint the acceleration
    ``v_p`` through the coupling, the active joints (in joint order, without ``passive``) the nearest
    accelerations to ``v_a``; ``m``, ``h``: mass matrix and bias torques of the whole arm."""
    n = m.shape[0]
    act = np.array([i for i in range(n) if i != passive])
    m_pa = m[passive, act]
    norm2 = float(m_pa @ m_pa)
    qdd_a = v_a.copy()
    if norm2 > 0.0:
        qdd_a += m_pa * ((-(m[passive, passive] * v_p + h[passive]) - float(m_pa @ v_a)) / norm2)
    tau = np.zeros(n)
    tau[act] = m[np.ix_(act, act)] @ qdd_a + m[act, passive] * v_p + h[act]
    if limits is not None:
        tau[act] = np.clip(tau[act], -limits[act], limits[act])
    return tau


def steering_command(m: np.ndarray, h: np.ndarray, passive: int, q: np.ndarray, qd: np.ndarray,
                     q_d: np.ndarray, qd_d: np.ndarray, qdd_d: np.ndarray, kv: np.ndarray, kp: np.ndarray,
                     limits: np.ndarray | None = None) -> np.ndarray:
    """``coupling_torque`` with the PD outer loops of every joint on the reference (q_d, qd_d, qdd_d)."""
    v = qdd_d + kv * (qd_d - qd) + kp * (q_d - q)
    act = [i for i in range(m.shape[0]) if i != passive]
    return coupling_torque(m, h, passive, float(v[passive]), v[act], limits)
