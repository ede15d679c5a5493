"""A sequential test for the onset of an unexplained generalized torque, on the unfiltered momentum
mismatch and its integral from the measured positions.

The observer's mismatch, its residual without the feedback (r = K (e - sum r dt)),

    e_k = p_k - p_0 - D1_k,   D1_k = sum_{n<k} (S^T tau_exp,n + beta_n) dt   [N m s],

grows like F (t - t_f) once a generalized torque F the model does not know appears at t_f, while the
velocity noise stays in it white: sigma_e = sigma_v |row of M_c N| a sample (N: xd's noise map). Its
integral is taken from the measured positions x of the observer's coordinates,

    Psi_k = Pi_k - p_0 t_k - sum_{n<k} (D1_n + D1_n+1) dt / 2,   Pi_k = sum_{n<k} (M_c,n + M_c,n+1) (x_n+1 - x_n) / 2

(Pi: the integral of p = M_c xd; on the five-bar x's increment is N (q_n+1 - q_n), N the least-squares
map of all four encoders, as for xd), which grows like F (t - t_f)^2 / 2 with the position noise
sigma_Psi = sigma_q |row of M_c N| a sample (sigma_q^2 = position noise^2 + quantum^2 / 12): a 20-bit
encoder's position says about as much about a few milliseconds of lost torque as its velocity does.

The first-order residual compares one filtered sample with the bound, so F crosses it after about
z sigma_e / F whatever K is. Here, for each window length L of ``WINDOWS`` (onset k0 = k - L, with
``reference`` samples up to k0 before it), a weighted least-squares fit of

    e_s = b + F (t_s - t_0)+,   Psi_s = a + b t_s + F (t_s - t_0)+^2 / 2

(weights 1 / sigma_v^2 and 1 / sigma_q^2) gives F_L = w_e . e + w_Psi . Psi [N m], whose velocity and
position noise give its std sigma_L = sqrt(sigma_e^2 |w_e|^2 + sigma_Psi^2 |w_Psi|^2). A ramp is found
after a time that scales like F^(-2/3) (velocities) or F^(-1/2) (positions) instead of F^(-1). The
model error m of the drive (|m_n| <= E_n, the observer's envelope of interval n: the declared parameter
uncertainty, each term's error proportional to it) enters F_L as sum_n c_n m_n, c_n = dt sum_{s > n}
(w_e,s + w_Psi,s (t_s - t_n - dt / 2)) (the weights annihilate a and b, so only the window's own
intervals count); its share is at most sum |c_n| E_n. The test, per window and coordinate:

    |F_L| > floor + z sigma_L + sum |c| E   (N m),
    |(M_c^-1 F_L)| > |M_c^-1| (floor + sum |c| E) + z sigma_L,w   (the metric M_c^-1, where the noise is
    xd's own, sigma_v |row of N|, and the positions' own, sigma_q),

with M_c the current step's (a window is some tens of ms). Windows start after the observer's last
restart (``restart``). The quadrature of Pi and of the drive is taken as exact (its error is of order
dt^3 a step and smooth, so the fitted a and b take it).

``signature_fits`` fits each candidate actuator's signature s_j = S^T[:, j] tau_exp,j, integrated from an
onset once (in e) and twice (in Psi), to the last samples, with each coordinate's a, b and a drift c of
its own (e = b + c t, Psi = a + b t + c t^2 / 2: a constant model error) taken out (``SignatureFits``):
the detector calls a full failure on it (docs/DECISIONS.md).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

WINDOWS = (2, 3, 4, 6, 8, 11, 16, 23, 32)  # window lengths L after the assumed onset [steps]
REFERENCE_STEPS = 8  # samples before the onset in each window (at most L of them)
HISTORY_STEPS = 64  # samples kept for the signature fits (an alarm's lookback and effectiveness window)
_TINY_V = 1e-9  # [rad/s] and
_TINY_Q = 1e-12  # [rad]: the fit's weights when a sensor is exact


def window_weights(length: int, reference: int, dt_s: float, sigma_v: float,
                   sigma_q: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(w_e, w_Psi, c) of one window over its ``reference + length`` samples, oldest first: F_L = w_e . e
    + w_Psi . Psi [1/s, 1/s^2], and c_s the coefficient of the model error of the interval ending at
    sample s (c_0 = 0) [1]."""
    n = reference + length
    t = (np.arange(n) - (reference - 1)) * dt_s  # 0 at the onset sample k0
    tp = np.maximum(t, 0.0)
    a_e = np.column_stack([np.zeros(n), np.ones(n), tp])
    a_p = np.column_stack([np.ones(n), t, 0.5 * tp * tp])
    w_e_row = 1.0 / (sigma_v * sigma_v + _TINY_V ** 2)
    w_p_row = 1.0 / (sigma_q * sigma_q + _TINY_Q ** 2)
    normal = w_e_row * a_e.T @ a_e + w_p_row * a_p.T @ a_p
    row = np.linalg.solve(normal, np.array([0.0, 0.0, 1.0]))  # the row of (A^T W A)^-1 for F
    w_e = w_e_row * a_e @ row
    w_p = w_p_row * a_p @ row
    c = np.zeros(n)
    for s in range(1, n):  # the interval (s - 1, s), midpoint t_s - dt / 2
        mid = t[s] - 0.5 * dt_s
        c[s] = dt_s * float(np.sum(w_e[s:] + w_p[s:] * (t[s:] - mid)))
    return w_e, w_p, c


class RampOnsetTest:
    """The windowed ramp fit on the mismatch e and its position integral Psi (see the module
    docstring), one ``update`` a step."""

    def __init__(self, dt_s: float, noise_sigmas: float, floor_nm: float, velocity_noise_std: float,
                 position_noise_std: float, windows: Sequence[int] = WINDOWS,
                 reference_steps: int = REFERENCE_STEPS, history_steps: int = HISTORY_STEPS) -> None:
        self.dt = float(dt_s)
        self.z = float(noise_sigmas)
        self.floor = float(floor_nm)
        self.sigma_v = float(velocity_noise_std)
        self.sigma_q = float(position_noise_std)
        self.windows = tuple(int(w) for w in windows)
        refs = [min(int(reference_steps), w) for w in self.windows]
        self.span = max(w + r for w, r in zip(self.windows, refs, strict=True))  # samples of the alarm's windows
        self.keep = max(self.span, int(history_steps))  # samples kept (the signature fits)
        shape = (len(self.windows), self.span)
        self._w_e, self._w_p, self._c = np.zeros(shape), np.zeros(shape), np.zeros(shape)
        for i, (w, r) in enumerate(zip(self.windows, refs, strict=True)):
            a, b, c = window_weights(w, r, self.dt, self.sigma_v, self.sigma_q)
            self._w_e[i, self.span - (w + r):] = a
            self._w_p[i, self.span - (w + r):] = b
            self._c[i, self.span - (w + r):] = np.abs(c)
        self._needs = np.array([w + r for w, r in zip(self.windows, refs, strict=True)])
        self._we2 = (self._w_e ** 2).sum(axis=1)[:, None]
        self._wp2 = (self._w_p ** 2).sum(axis=1)[:, None]
        self._e = np.zeros((0, 0))
        self._psi = np.zeros((0, 0))
        self._big = np.zeros((0, 0))
        self._cols = np.zeros((0, 0, 0))  # S^T column x expected torque of each actuator, per interval [N m]
        self.count = 0
        self.slope = np.zeros((0, 0))  # F_L per window and coordinate [N m]
        self.bound = np.zeros((0, 0))
        self.slope_white = np.zeros((0, 0))
        self.bound_white = np.zeros((0, 0))
        self.valid = np.zeros(0, dtype=bool)  # the windows that fit since the last restart

    def restart(self, m: int, n: int) -> None:
        """Forget the history (new coordinates, a restart of the observer); ``m`` coordinates, ``n``
        actuators."""
        self._cols = np.zeros((self.keep, m, n))
        self._e = np.zeros((self.keep, m))
        self._psi = np.zeros((self.keep, m))
        self._big = np.zeros((self.keep, m))
        self.count = 0
        self.slope = self.bound = self.slope_white = self.bound_white = np.zeros((len(self.windows), m))
        self.valid = np.zeros(len(self.windows), dtype=bool)

    def update(self, e: np.ndarray, psi: np.ndarray, envelope: np.ndarray, e_row: np.ndarray,
               white_row: np.ndarray, metric_inv: np.ndarray, columns: np.ndarray | None = None) -> None:
        """One sample: the mismatch e [N m s] and its position integral Psi [N m s^2], the model-error
        envelope of the interval before it [N m], |row of M_c N| and |row of N| (the coordinates' noise
        per unit joint noise, for velocities and positions alike), the metric's inverse M_c^-1 and the
        actuators' signatures of the interval before it, S^T diag(tau_exp) (m, n) [N m]."""
        for buf, val in ((self._e, e), (self._psi, psi), (self._big, envelope), (self._cols, columns)):
            buf[:-1] = buf[1:]
            buf[-1] = 0.0 if val is None else val
        self.count += 1
        self.valid = self._needs <= self.count
        span = self.span
        self.slope = self._w_e @ self._e[-span:] + self._w_p @ self._psi[-span:]
        env = self._c @ self._big[-span:]
        sq = self.sigma_q * self.sigma_q
        var_e = (self.sigma_v * e_row) ** 2
        var_p = sq * e_row * e_row
        self.bound = self.floor + self.z * np.sqrt(self._we2 * var_e[None, :] + self._wp2 * var_p[None, :]) + env
        self.slope_white = self.slope @ metric_inv.T
        var_w = white_row * white_row
        self.bound_white = ((self.floor + env) @ np.abs(metric_inv).T
                            + self.z * np.sqrt(var_w[None, :] * (self._we2 * self.sigma_v ** 2 + self._wp2 * sq)))

    def over(self) -> np.ndarray:
        """Per coordinate: some valid window's fit beyond its bound, in N m or in the metric M_c^-1."""
        if not self.valid.any():
            return np.zeros(self.slope.shape[1], dtype=bool)
        hit = (np.abs(self.slope) > self.bound) | (np.abs(self.slope_white) > self.bound_white)
        return (hit & self.valid[:, None]).any(axis=0)

    def ratio(self) -> float:
        """The largest |statistic| / bound over the valid windows and coordinates (0 if none)."""
        if not self.valid.any():
            return 0.0
        v = self.valid
        return float(max(np.max(np.abs(self.slope[v]) / self.bound[v]),
                         np.max(np.abs(self.slope_white[v]) / self.bound_white[v])))

    def signature_fits(self, length: int, back: int, candidates: Sequence[int], metric_inv: np.ndarray,
                       noise_map: np.ndarray | None, monitored: np.ndarray) -> SignatureFits | None:
        """Each candidate actuator's fit over the last ``length`` samples (as many as there are since the
        restart) with the onset ``back`` samples ago: the fault acting from the interval after sample
        k - back (see ``SignatureFits``); None unless ``REFERENCE_STEPS`` samples precede the onset."""
        n = min(int(length), self.count, self.keep)
        if back < 1 or n - back < REFERENCE_STEPS:  # the drift needs samples before the onset
            return None
        dt = self.dt
        t = (np.arange(n) - (n - 1)) * dt  # 0 now
        mask = np.asarray(monitored, dtype=float)[None, :]
        e, psi = self._e[-n:] * mask, self._psi[-n:] * mask
        cols = self._cols[-n:][:, :, list(candidates)] * mask[:, :, None]  # (n, m, c)
        cols[:n - back] = 0.0  # the intervals up to the onset sample
        g = np.cumsum(cols, axis=0) * dt  # e's signature: its integral from the onset
        big_g = np.zeros_like(g)  # Psi's: the trapezoid of g, as Psi integrates e
        big_g[1:] = np.cumsum(0.5 * (g[1:] + g[:-1]), axis=0) * dt
        sv = max(self.sigma_v, _TINY_V)
        sq = max(self.sigma_q, _TINY_Q)
        zero, one = np.zeros(n), np.ones(n)
        # the nuisances of every coordinate (the same design for all): a, b and the window's own drift c
        design = np.vstack([np.column_stack([zero, one, t]) / sv, np.column_stack([one, t, 0.5 * t * t]) / sq])
        basis, _ = np.linalg.qr(design)
        y = np.vstack([e / sv, psi / sq])  # (2n, m), whitened
        gs = np.concatenate([g / sv, big_g / sq], axis=0)  # (2n, m, c)
        y = y - basis @ (basis.T @ y)
        gs = gs - np.einsum("rk,kmc->rmc", basis, np.einsum("rk,rmc->kmc", basis, gs))
        wy = y @ metric_inv.T
        num = np.einsum("rmc,rm->c", gs, wy)
        den = np.einsum("rmc,mk,rkc->c", gs, metric_inv, gs)
        yy = float(np.einsum("rm,rm->", y, wy))
        n_gs = gs if noise_map is None else np.einsum("rmc,mj->rjc", gs, noise_map)
        var = np.einsum("rjc,rjc->c", n_gs, n_gs)
        return SignatureFits(tuple(int(j) for j in candidates), num, den, yy, np.sqrt(var),
                             float(2 * n - 3) * _noise_trace(metric_inv, noise_map))


def _noise_trace(metric_inv: np.ndarray, noise_map: np.ndarray | None) -> float:
    """tr(N^T M_c N): a whitened sample's expected noise energy in the metric M_c^-1."""
    mass = np.linalg.inv(metric_inv)
    return float(np.trace(mass)) if noise_map is None else float(np.trace(noise_map.T @ mass @ noise_map))


class SignatureFits:
    """Every candidate's least-squares fit of its signature to a ramp window, in the metric M_c^-1 and
    whitened by the sensors' noise: e's signature is the integral of s_j = S^T[:, j] tau_exp,j from the
    onset, Psi's its integral again, each coordinate's a and b taken out. a_j = <g_j, y> / <g_j, g_j>,
    effectiveness 1 + a_j, unexplained (|y|^2 - a_j <g_j, y>) / |y|^2, standard error sqrt(sum |N^T
    g_j|^2) / <g_j, g_j> (the noise M_c N n of a whitened sample); the noise's expected share of |y|^2
    from (2 n - 2) tr(N^T M_c N)."""

    def __init__(self, candidates: tuple[int, ...], num: np.ndarray, den: np.ndarray, yy: float,
                 noise_num: np.ndarray, noise_energy: float) -> None:
        self.candidates = candidates
        self._num, self._den, self._yy = num, den, yy
        self._se = np.where(den > 0.0, noise_num / np.where(den > 0.0, den, 1.0), np.inf)
        self.noise_energy = noise_energy

    def best_explained(self) -> float:
        ok = self._den > 0.0
        return float(np.max(self._num[ok] ** 2 / self._den[ok])) if ok.any() else 0.0

    def noise_fraction(self) -> float:
        return self.noise_energy / self._yy if self._yy > 0.0 else 1.0

    def standard_error(self, joint: int) -> float:
        return float(self._se[self.candidates.index(joint)])

    def fits(self) -> tuple[tuple[int, float, float], ...]:
        """(joint, effectiveness, unexplained) of every candidate."""
        out = []
        for i, j in enumerate(self.candidates):
            if self._den[i] <= 0.0 or self._yy <= 0.0:
                out.append((j, 1.0, 1.0))
                continue
            a = self._num[i] / self._den[i]
            out.append((j, float(1.0 + a), float(max(0.0, self._yy - a * self._num[i]) / self._yy)))
        return tuple(out)
