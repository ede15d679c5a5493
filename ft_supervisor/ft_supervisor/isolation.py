"""Isolation of a failed actuator from the momentum residual, by matching actuator signatures.

An actuator j that delivers effectiveness e_j of the torque expected of it adds the generalized torque
(e_j - 1) s_j, s_j = S^T[:, j] tau_exp,j (its signature: its column of S^T times its expected torque),
to the observer's input f; the residual is f through the first-order filter dr/dt = K (f - r). From a
reference step k0 on (the last step before the alarm), the increments

    dr_k = r_k - (1 - K dt)^(k - k0) r_k0,   ds_j,k = the same filter of s_j started from 0 at k0

obey the same linear recursion, so with the fault active from k0 on dr = (e_j - 1) ds_j exactly.
For each candidate a least-squares fit over the window gives a_j = <dr, ds_j> / <ds_j, ds_j> (the
effectiveness estimate 1 + a_j) and the fraction of the residual's energy it leaves unexplained,
u_j = |dr - a_j ds_j|^2 / |dr|^2 summed over the window.

The inner product is <x, y> = x^T M_c^-1 y (M_c: the model's inertia in the observer's coordinates at
each step; the identity if none is given). With the model's inertia wrong by Delta M, an actuator's
torque change Delta tau shows in the residual as M_c M^-1 Delta tau = Delta tau + Delta M M^-1 Delta tau:
its failure's own acceleration times the inertia error spills into every coordinate (on an
ill-conditioned serial arm, 10 % inertia error, more than the signal itself, measured). If
-d M <= Delta M <= d M (Loewner order: each link's inertia within the declared relative error), that
spill is at most d of the signal in the M_c^-1 norm, so in this metric the right actuator leaves at most
about d^2 of the energy unexplained, and its effectiveness fit a_j = (M^-1)_jj / (M_c^-1)_jj (e_j - 1)
(serial arm) is off by at most d |1 - e_j|. In the Euclidean metric neither holds. A candidate is consistent when u_j <=
``max_unexplained`` and 1 + a_j lies in [-0.2, ``max_effectiveness``]. One consistent candidate:
isolated. Several: ambiguous (on the five-bar several actuators can explain a residual in the two
independent coordinates when their signatures are near parallel). None: unexplained.

On the serial arm S = I, so the signatures are per joint and the residual is decoupled.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

MIN_EFFECTIVENESS_FIT = -0.2  # a fit below this is no single actuator's failure


@dataclass(frozen=True)
class Candidate:
    """One actuator's fit: joint, estimated effectiveness, unexplained fraction (0..1)."""

    joint: int
    effectiveness: float
    unexplained: float


@dataclass(frozen=True)
class IsolationResult:
    """``status``: 'isolated' | 'ambiguous' | 'unexplained'; ``consistent``: the consistent candidates,
    best first; ``fits``: every candidate's fit."""

    status: str
    consistent: tuple[Candidate, ...]
    fits: tuple[Candidate, ...]


class SignatureWindow:
    """The filtered increments dr and ds_j from a reference step on, accumulated step by step."""

    def __init__(self, r0: np.ndarray, candidates: Sequence[int], gain_per_s: float, dt_s: float,
                 onset_step: int = -1) -> None:
        self.onset_step = int(onset_step)  # the first step the fault is assumed active (k0 + 1)
        self.decay = 1.0 - gain_per_s * dt_s
        self.kdt = gain_per_s * dt_s
        self.candidates = tuple(int(j) for j in candidates)
        self._r0 = np.array(r0, dtype=float)
        self._r0_now = self._r0.copy()
        m = self._r0.shape[0]
        self._ds = np.zeros((len(self.candidates), m))
        self._sum_rr = 0.0
        self._sum_rs = np.zeros(len(self.candidates))
        self._sum_ss = np.zeros(len(self.candidates))
        self.sum_ss_euclid = np.zeros(len(self.candidates))  # sum |ds_j|^2 (for the noise's standard error)
        self.sum_noise_trace = 0.0  # sum of tr(M_c) (Euclidean: m): the noise energy per unit (K sigma_v)^2
        self.steps = 0

    def add(self, r: np.ndarray, s_t: np.ndarray, tau_exp_prev: np.ndarray, mass: np.ndarray | None = None) -> None:
        """One step: the residual now and the S^T, expected torques and model inertia M_c of the interval
        before it (the metric M_c^-1; None: Euclidean)."""
        # the same recursion as the observer's r: r_k = (1 - K dt) r_{k-1} + K dt f_{k-1}
        cols = s_t[:, list(self.candidates)] * tau_exp_prev[list(self.candidates)]  # (m, c)
        self._ds = self.decay * self._ds + self.kdt * cols.T
        self._r0_now = self.decay * self._r0_now
        dr = r - self._r0_now
        w_dr = dr if mass is None else np.linalg.solve(mass, dr)
        w_ds = self._ds if mass is None else np.linalg.solve(mass, self._ds.T).T
        self._sum_rr += float(dr @ w_dr)
        self._sum_rs += self._ds @ w_dr
        self._sum_ss += np.einsum("ij,ij->i", self._ds, w_ds)
        self.sum_ss_euclid += np.einsum("ij,ij->i", self._ds, self._ds)
        self.sum_noise_trace += float(np.trace(mass)) if mass is not None else float(dr.shape[0])
        self.steps += 1

    def noise_fraction(self, noise_per_step: float) -> float:
        """The share of the window's residual energy (metric M_c^-1) the velocity noise is expected to
        carry: noise K sigma_v M_c n (n white, unit) has energy (K sigma_v)^2 tr(M_c) a step."""
        return noise_per_step ** 2 * self.sum_noise_trace / self._sum_rr if self._sum_rr > 0.0 else 1.0

    def effectiveness_standard_error(self, joint: int, noise_per_step: float) -> float:
        """Standard error of a candidate's effectiveness fit when the residual's per-step noise is
        ``noise_per_step`` x M_c n (n white, unit: the velocity noise through p = M_c xd): in the
        metric M_c^-1, sqrt(sum |ds|^2) / sum <ds, ds> x noise_per_step."""
        i = self.candidates.index(joint)
        ss = float(self._sum_ss[i])
        return noise_per_step * float(np.sqrt(self.sum_ss_euclid[i])) / ss if ss > 0.0 else np.inf

    def best_explained(self) -> float:
        """The largest residual energy one candidate explains, max_j <dr, ds_j>^2 / <ds_j, ds_j>."""
        ok = self._sum_ss > 0.0
        return float(np.max(self._sum_rs[ok] ** 2 / self._sum_ss[ok])) if ok.any() else 0.0

    def fits(self) -> tuple[Candidate, ...]:
        out = []
        for i, j in enumerate(self.candidates):
            ss = self._sum_ss[i]
            if ss <= 0.0 or self._sum_rr <= 0.0:
                out.append(Candidate(j, 1.0, 1.0))
                continue
            a = self._sum_rs[i] / ss
            unexplained = max(0.0, self._sum_rr - a * self._sum_rs[i]) / self._sum_rr
            out.append(Candidate(j, float(1.0 + a), float(unexplained)))
        return tuple(out)


def isolate(fits: Sequence[Candidate], max_unexplained: float, max_effectiveness: float,
            max_by_joint: Mapping[int, float] | None = None, ambiguity_margin: float = 0.1) -> IsolationResult:
    """Classify the fits (see the module docstring); ``max_by_joint`` overrides ``max_effectiveness``
    for some joints (a known partial failure's fit is relative to its known effectiveness)."""
    ordered = tuple(sorted(fits, key=lambda c: c.unexplained))
    top = dict(max_by_joint or {})
    ok = tuple(c for c in ordered
               if c.unexplained <= max_unexplained
               and MIN_EFFECTIVENESS_FIT <= c.effectiveness <= top.get(c.joint, max_effectiveness))
    if ok:  # the candidates that explain the residual about as well as the best one
        ok = tuple(c for c in ok if c.unexplained <= ok[0].unexplained + ambiguity_margin)
    status = "isolated" if len(ok) == 1 else ("ambiguous" if ok else "unexplained")
    return IsolationResult(status, ok, ordered)
