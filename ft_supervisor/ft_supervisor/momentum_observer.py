"""Generalized-momentum residual (De Luca and Mattone, ICRA 2003) on the controller's own model.

In the observer's coordinates x (serial arm: all n joints; five-bar: the active pair of the closed
chain, qd = S xd) the robot obeys dp/dt = S^T tau + beta(q, qd), p = M_c(q) xd, with
beta = Mdot_c xd - h_c (= C^T qd - g - friction for a serial chain). The residual

    r_k = K (p_k - p_0 - sum_{i<k} (S^T tau_exp,i + beta_i + r_i) dt)

(beta by the trapezoid rule over each control interval, the commanded torque held over it) follows
dr/dt = K (f - r): a first-order filter, gain K [1/s], of every generalized torque the model does not
explain, f = S^T (tau_applied - tau_exp) + model error. ``tau_exp`` is the torque the supervisor expects
the actuators to deliver: the command scaled by each actuator's known effectiveness (0 once failed).

Inputs are the measured q [rad], qd [rad/s] and the commanded torques [N m] only; M, C, g come from
Pinocchio on the controller's model (``controller.model_error`` included).

``bound`` is the time-varying threshold per coordinate [N m] of the alarm statistic r_a (r, or r through
a second low-pass): floor + z rho K sigma_v |row of M_c| (velocity noise through p; rho from
``alarm_noise_ratio``) + E, E the model-error envelope d_M |S^T tau_cmd - h_c| + d_C |h_c - g_c| + d_g |g_c|
through the same filters as r_a: the model error of each term (inertial, velocity, gravity) taken
proportional to it, d_M, d_C, d_g from the declared parameter uncertainty (``uncertainty_factors``). The
inertial term is the one the command asks of the model (M_c xdd_c), not the measured one: a failure's own
acceleration would raise the bound with the residual. ``bound_white`` is the same test on M_c^-1 r_a,
where the velocity noise is white (docs/DECISIONS.md). Proportional errors are an approximation: with one
link's inertia wrong the error can exceed it where M_c is ill-conditioned.

``sequential`` (a ``ramp_test.RampOnsetTest``, optional) gets the mismatch e = p - p_0 - sum (S^T tau_exp +
beta) dt (r without its feedback), its integral Psi from the measured positions and the envelope of each
interval; ``over`` is then also its test.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ft_scenario.model import ModelUncertainty
from ft_supervisor.ramp_test import RampOnsetTest

_MDOT_EPS = 1e-6  # finite-difference step of the directional derivative dM_c/dq . qd [s]


@dataclass(frozen=True)
class MomentumTerms:
    """The model's terms at one measured state, in the observer's coordinates (dimension m)."""

    p: np.ndarray  # generalized momentum M_c xd [kg m^2/s]
    beta: np.ndarray  # dp/dt - S^T tau [N m]
    mass: np.ndarray  # M_c (m, m)
    gravity: np.ndarray  # g_c = S^T g (m,)
    coriolis: np.ndarray  # h_c - g_c (m,)
    s_t: np.ndarray  # S^T (m, n): the generalized torque of each actuator's unit torque
    # xd's noise per unit white noise of the n measured joint velocities (m, n); None: xd is measured
    noise_map: np.ndarray | None = None


def uncertainty_factors(uncertainty: ModelUncertainty) -> tuple[float, float, float]:
    """(d_M, d_C, d_g): relative bounds on the inertia, velocity and gravity terms from the declared
    relative errors of link inertia Izz, CoM distance and mass. A link's joint-space inertia holds Izz and
    m c^2 (error (1 + e_c)^2 - 1), its gravity and velocity terms m c (error e_c); mass scales all."""
    e_i, e_c, e_m = (abs(float(v)) for v in (uncertainty.inertia, uncertainty.com, uncertainty.mass))
    d_m = (1 + e_m) * max(1 + e_i, (1 + e_c) ** 2) - 1
    d_c = (1 + e_m) * (1 + e_c) ** 2 - 1
    d_g = (1 + e_m) * (1 + e_c) - 1
    return d_m, d_c, d_g


class SerialMomentumModel:
    """A serial chain's terms by Pinocchio (CRBA, Coriolis matrix, gravity), coordinates = all joints.

    A locked joint keeps its row (qd = 0 there, its constraint torque appears only in its own residual,
    which the detector ignores), so the model never changes with a lock."""

    def __init__(self, model: pin.Model, viscous: np.ndarray | None = None, coulomb: np.ndarray | None = None,
                 coulomb_smoothing_rad_s: float = 1e-3) -> None:
        self.model = model
        self.data = model.createData()
        self.n = model.nv
        self._viscous = viscous
        self._coulomb = coulomb
        self._smooth = coulomb_smoothing_rad_s
        self._eye = np.eye(self.n)
        self._lower = np.tril_indices(self.n, -1)

    def coordinates(self, active: np.ndarray) -> tuple[int, ...]:
        return tuple(range(self.n))

    def terms(self, q: np.ndarray, qd: np.ndarray, coords: tuple[int, ...]) -> MomentumTerms:
        mod, dat = self.model, self.data
        m = pin.crba(mod, dat, q).copy()
        m[self._lower] = m.T[self._lower]
        c = pin.computeCoriolisMatrix(mod, dat, q, qd).copy()
        g = pin.computeGeneralizedGravity(mod, dat, q).copy()
        friction = np.zeros(self.n)
        if self._viscous is not None:
            friction += self._viscous * qd
        if self._coulomb is not None:
            friction += self._coulomb * np.tanh(qd / self._smooth)
        beta = c.T @ qd - g - friction
        return MomentumTerms(m @ qd, beta, m, g, c @ qd + friction, self._eye)


class FiveBarMomentumModel:
    """The five-bar's closed-chain terms in the coordinates of an active pair, qd = S xd: the legs'
    M, C, g by Pinocchio, p = S^T M S xd and beta = Sdot^T M qd + S^T (C^T qd - g) (the loop's
    constraint forces do no work along S), Sdot by a central difference of S along qd. xd is the
    least-squares fit of all four measured joint velocities (``closed_chain_velocity_map``), not the
    active pair's alone: every encoder measures the same two-dimensional motion."""

    def __init__(self, fivebar) -> None:  # noqa: ANN001 -- ft_robot_models.fivebar.FiveBarModel
        self.fb = fivebar
        self.n = 4
        self._datas = [leg.model.createData() for leg in fivebar.legs]

    def coordinates(self, active: np.ndarray) -> tuple[int, ...]:
        return tuple(int(i) for i in np.flatnonzero(active))

    def _legs(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        m = np.zeros((4, 4))
        c = np.zeros((4, 4))
        g = np.empty(4)
        for i, (leg, data) in enumerate(zip(self.fb.legs, self._datas, strict=True)):
            sl = slice(2 * i, 2 * i + 2)
            mi = pin.crba(leg.model, data, q[sl])
            m[sl, sl] = [[mi[0, 0], mi[0, 1]], [mi[0, 1], mi[1, 1]]]
            c[sl, sl] = pin.computeCoriolisMatrix(leg.model, data, q[sl], qd[sl])
            g[sl] = pin.computeGeneralizedGravity(leg.model, data, q[sl])
        return m, c, g

    def terms(self, q: np.ndarray, qd: np.ndarray, coords: tuple[int, ...]) -> MomentumTerms:
        fb = self.fb
        s = fb.dependent_velocity_map(q, coords)
        lsq = closed_chain_velocity_map(s)
        xd = lsq @ qd
        v = s @ xd  # the joint velocity on the loop
        e = _MDOT_EPS
        s_dot = (fb.dependent_velocity_map(q + e * v, coords) - fb.dependent_velocity_map(q - e * v, coords)) / (2 * e)
        m, c, g = self._legs(q, v)
        mv = m @ v
        mc = s.T @ m @ s
        mc = 0.5 * (mc + mc.T)
        beta = s_dot.T @ mv + s.T @ (c.T @ v - g)
        coriolis = s.T @ (m @ (s_dot @ xd) + c @ v)
        return MomentumTerms(s.T @ mv, beta, mc, s.T @ g, coriolis, s.T, lsq)


def closed_chain_velocity_map(s: np.ndarray) -> np.ndarray:
    """(S^T S)^-1 S^T (m, n): the least-squares independent velocities xd from all n measured joint
    velocities, qd_measured = S xd + noise. Each joint's encoder is independent, so xd's noise is
    sigma_v (S^T S)^-1 S^T n, at most that of the m active joints' own velocities (S^T S >= I; on the
    paper's five-bar about 0.7 of it) and p = M_c xd's noise about half of it."""
    return np.linalg.solve(s.T @ s, s.T)


class MomentumObserver:
    """The residual r, its alarm statistic r_a and the bound of r_a, one ``update`` per step (sample k
    with the command of step k-1).

    ``r`` is the observer's residual (the signature fits use it: its noise is white, per step
    ``noise_std``). The alarm compares ``r_alarm``, r through a second first-order low-pass of gain
    ``alarm_filter_per_s`` (0: none), with ``bound``: floor + z x (the noise std of r_alarm) + the
    model-error envelope through both filters. Filtering the envelope as r is filtered keeps it a bound
    of the filtered model error (|F(e)| <= F(|e|) for a positive filter), and lets it rise only as fast
    as the residual can; the second filter takes the velocity noise (white in p, so in r) down by
    ``alarm_noise_ratio`` while a step in f is delayed by about 1 / ``alarm_filter_per_s``."""

    def __init__(self, model, gain_per_s: float, dt_s: float, velocity_noise_std: float,  # noqa: ANN001
                 noise_sigmas: float, floor_nm: float, factors: Sequence[float],
                 alarm_filter_per_s: float = 0.0, sequential: RampOnsetTest | None = None) -> None:
        self.model = model
        self.sequential = sequential  # the windowed slope test on the unfiltered mismatch (ramp_test)
        self.k = float(gain_per_s)
        self.dt = float(dt_s)
        self.sigma_v = float(velocity_noise_std)
        self.z = float(noise_sigmas)
        self.floor = float(floor_nm)
        self.d_m, self.d_c, self.d_g = (float(x) for x in factors)
        self.alarm_alpha = min(1.0, max(0.0, float(alarm_filter_per_s) * self.dt)) if alarm_filter_per_s > 0 else 1.0
        self.alarm_noise_ratio = alarm_noise_ratio(self.k * self.dt, self.alarm_alpha)
        self.coords: tuple[int, ...] | None = None
        self.r = np.zeros(0)
        self.r_alarm = np.zeros(0)
        self.bound = np.zeros(0)
        self.envelope = np.zeros(0)  # the model-error envelope through the observer's filter [N m]
        self.noise_std = np.zeros(0)  # per-step noise of r from the velocity noise [N m]
        self.terms: MomentumTerms | None = None
        self._p0 = np.zeros(0)
        self._integral = np.zeros(0)
        self._drive = np.zeros(0)  # sum (S^T tau_exp + beta) dt: the mismatch's integral, without r
        self.mismatch = np.zeros(0)  # e = p - p_0 - that sum [N m s] (r = K (e - sum r dt))
        self.mismatch_integral = np.zeros(0)  # Psi: e's integral with int p dt from the positions [N m s^2]
        self._pi = np.zeros(0)  # int p dt = sum (M_c,n + M_c,n+1) (x_n+1 - x_n) / 2 [N m s^2]
        self._drive2 = np.zeros(0)  # the drive's double integral (trapezoid of _drive) [N m s^2]
        self._x = np.zeros(0)  # the measured joint positions at the last sample [rad]
        self._steps = 0  # samples since the restart
        self._env_alarm = np.zeros(0)
        self.r_white = np.zeros(0)  # M_c^-1 r_alarm [1/s^2 x kg m^2 / (kg m^2)] = generalized acceleration
        self.locked: np.ndarray | None = None  # coordinates held by a brake (set by the detector)
        self.bound_white = np.zeros(0)

    def reset(self) -> None:
        """Start again from the next sample (new coordinates, or after a known transient)."""
        self.coords = None

    def update(self, q: np.ndarray, qd: np.ndarray, tau_exp_prev: np.ndarray, coords: tuple[int, ...],
               tau_cmd_prev: np.ndarray | None = None) -> np.ndarray:
        """The residual at this sample [N m] (zeros on the first sample after a reset). ``tau_exp_prev``:
        the torque expected delivered over the last interval, ``tau_cmd_prev`` the command (for the
        bound; default the expected torque)."""
        t = self.model.terms(q, qd, coords)
        tau_cmd = tau_exp_prev if tau_cmd_prev is None else tau_cmd_prev
        kdt, a = self.k * self.dt, self.alarm_alpha
        if self.coords != coords or self.terms is None:
            self.coords = coords
            self._p0 = t.p.copy()
            self._integral = np.zeros_like(t.p)
            self._drive = np.zeros_like(t.p)
            self.mismatch = np.zeros_like(t.p)
            self.mismatch_integral = np.zeros_like(t.p)
            self._pi = np.zeros_like(t.p)
            self._drive2 = np.zeros_like(t.p)
            self._steps = 0
            instant = np.zeros_like(t.p)
            columns = None
            if self.sequential is not None:
                self.sequential.restart(t.p.shape[0], t.s_t.shape[1])
            self.r = np.zeros_like(t.p)
            self.r_alarm = np.zeros_like(t.p)
            self.envelope = np.zeros_like(t.p)
            self._env_alarm = np.zeros_like(t.p)
        else:
            prev = self.terms
            drive = prev.s_t @ tau_exp_prev + 0.5 * (prev.beta + t.beta)
            self._integral += (drive + self.r) * self.dt
            drive_before = self._drive.copy()
            self._drive += drive * self.dt
            self.mismatch = t.p - self._p0 - self._drive
            if self.sequential is not None:
                dq = np.asarray(q, dtype=float) - self._x
                # the coordinates' increment: the five-bar's from all four encoders, as xd is
                dx = dq[list(coords)] if t.noise_map is None else 0.5 * (prev.noise_map + t.noise_map) @ dq
                self._pi += 0.5 * (prev.mass + t.mass) @ dx
                self._drive2 += 0.5 * (drive_before + self._drive) * self.dt
                self._steps += 1
                self.mismatch_integral = self._pi - self._p0 * (self._steps * self.dt) - self._drive2
            self.r = self.k * (t.p - self._p0 - self._integral)
            # r_k = (1 - K dt) r_{k-1} + K dt f_{k-1}: the envelope of f_{k-1} through the same filter
            instant = self._model_error(prev, tau_cmd)
            columns = prev.s_t * tau_exp_prev[None, :]
            self.envelope = (1.0 - kdt) * self.envelope + kdt * instant
            self.r_alarm = (1.0 - a) * self.r_alarm + a * self.r
            self._env_alarm = (1.0 - a) * self._env_alarm + a * self.envelope
        self.terms = t
        m = t.mass
        n_map = m if t.noise_map is None else m @ t.noise_map  # p's noise per unit velocity noise
        self.noise_std = self.k * self.sigma_v * np.sqrt((n_map * n_map).sum(axis=1))
        self.bound = self.floor + self.z * self.alarm_noise_ratio * self.noise_std + self._env_alarm
        # the same test on M_c^-1 r_a, where the velocity noise is xd's own (white and equal in every
        # coordinate when xd is measured)
        m_inv = np.linalg.inv(self.metric_mass(m))
        self.r_white = m_inv @ self.r_alarm
        white = 1.0 if t.noise_map is None else np.sqrt((t.noise_map * t.noise_map).sum(axis=1))
        self.bound_white = (np.abs(m_inv) @ (self.floor + self._env_alarm)
                            + self.z * self.alarm_noise_ratio * self.k * self.sigma_v * white)
        if self.sequential is not None:
            self._x = np.array(q, dtype=float)
            e_row = np.sqrt((n_map * n_map).sum(axis=1))
            self.sequential.update(self.mismatch, self.mismatch_integral, instant, e_row,
                                   white * np.ones(len(coords)), m_inv, columns)
        return self.r

    def metric_mass(self, m: np.ndarray) -> np.ndarray:
        """The inertia whose inverse is the residual's metric: M_c with the ``locked`` coordinates cut
        off (their rows hold the lock's constraint torque; the free joints obey M_ff xdd_f + ... =
        tau_f), the identity on them."""
        if self.locked is None or not self.locked.any():
            return m
        out = m.copy()
        out[self.locked, :] = 0.0
        out[:, self.locked] = 0.0
        out[self.locked, self.locked] = 1.0
        return out

    def over(self) -> np.ndarray:
        """Per coordinate: the alarm statistic beyond its bound, in N m (|r_a| > bound) or in the
        metric M_c^-1 (|M_c^-1 r_a| > bound_white)."""
        out = (np.abs(self.r_alarm) > self.bound) | (np.abs(self.r_white) > self.bound_white)
        return out if self.sequential is None else out | self.sequential.over()

    def alarm_ratio(self) -> float:
        """The largest ratio of an alarm statistic to its bound at this step (every test, every
        coordinate; locked ones included)."""
        ratio = max(float(np.max(np.abs(self.r_alarm) / self.bound)),
                    float(np.max(np.abs(self.r_white) / self.bound_white)))
        return ratio if self.sequential is None else max(ratio, self.sequential.ratio())

    def _model_error(self, t: MomentumTerms, tau_cmd: np.ndarray) -> np.ndarray:
        """The envelope of the model's error in f at a step [N m]: each term's error taken proportional
        to the term, the inertial term being the one the command asks for (S^T tau_cmd - h_c = M_c
        xdd_c): a failure's own acceleration would otherwise raise the bound with the residual."""
        inertial = t.s_t @ tau_cmd - t.gravity - t.coriolis
        return self.d_m * np.abs(inertial) + self.d_c * np.abs(t.coriolis) + self.d_g * np.abs(t.gravity)


def alarm_noise_ratio(kdt: float, alpha: float, steps: int = 4000) -> float:
    """The std of the alarm statistic r_a over K sigma_p (sigma_p: the white noise of p per step): the
    impulse response of r_k = K (n_k - dt sum_{i<k} r_i) and then r_a,k = (1 - alpha) r_a,k-1 + alpha r_k,
    summed in square."""
    r_prev_sum = 0.0
    ra = 0.0
    total = 0.0
    for k in range(steps):
        r = (1.0 if k == 0 else 0.0) - kdt * r_prev_sum  # in units of K sigma_p
        r_prev_sum += r
        ra = (1.0 - alpha) * ra + alpha * r
        total += ra * ra
    return float(np.sqrt(total))
