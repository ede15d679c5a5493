"""The model's inertial-parameter error, identified online from the healthy motion (for isolation).

The observer's momentum and drift are linear in the links' dynamic parameters theta (Pinocchio's
[m, m c, I about the joint frame] per link): p = P(q, xd) theta and beta = B(q, qd) theta + (terms
that hold no inertial parameter: friction). The residual recursion
r_k = K (p_k - p_0 - sum_{i<k} (S^T tau_i + 0.5 (beta_i + beta_i+1) + r_i) dt) is linear too, so the
residual of the same measurements computed with parameters theta_c + delta is r + Phi delta, where Phi
(m, n_theta) is the regressor through the same recursion:

    Phi_k = K (P_k - P_0 - sum_{i<k} (0.5 (B_i + B_i+1) + Phi_i) dt).

With the plant's parameters theta_c + Delta the healthy residual is (integration error and noise aside)
r = -Phi Delta: the parameter error is a least-squares fit of the healthy residual on Phi, and
r - Phi c (c the fit) is the residual of the identified model. A failure's own acceleration times the
inertia error, which spills into every coordinate and is what the declared uncertainty leaves
unexplained for the right actuator, is in Phi (it is built from the measured motion) and so leaves
the corrected residual too.

The velocity noise enters r and Phi together (r's noise is Phi's noise times theta_c: through
p = M_c xd and P(q, xd)), which biases a plain least-squares fit towards the model's own parameters
(measured: the first links' Izz fitted 2.5 times their value with a 1e-3 rad/s encoder noise). Both go
through the same first-order low-pass (``FIT_FILTER_PER_S``) before the fit: the relation r = -Phi Delta
is linear so it holds for the filtered pair, while the white noise's share drops to about
``FIT_FILTER_PER_S`` dt / 2 of its variance against the slow motion's signal.

The fit is ridge regression (a Gaussian prior on c: zero mean, one standard deviation = the declared
uncertainty of each parameter, ``prior_std``), on the steps at least ``delay_steps`` old, so that the
first steps of a failure are not in it when its alarm opens; the detector freezes it while an alarm
window is open and drops the steps not yet taken in whenever the residual is suspect (alarm, hold).
Only the isolation uses the corrected residual: the alarm keeps the declared bound (no false alarm is
bought by trusting the fit).
"""

from __future__ import annotations

from collections import deque

import numpy as np
import pinocchio as pin

from ft_scenario.model import ModelUncertainty
from ft_supervisor.momentum_observer import closed_chain_velocity_map

_FD_EPS = 1e-6  # forward-difference step of dM/dq . qd [s]
FIT_FILTER_PER_S = 2.0  # the low-pass both r and Phi go through before the fit [1/s]


class ChainRegressor:
    """Inertial-parameter regressors of one serial chain (Pinocchio model, nq = nv, revolute joints):
    M(q) v, C(q, v) v, g(q) and Mdot(q, v) v, each as Y theta (nv, 10 x joints)."""

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.data = model.createData()
        self.n = model.nv
        self._zero = np.zeros(self.n)

    def theta(self) -> np.ndarray:
        """The model's own dynamic parameters (10 per joint, Pinocchio's order)."""
        return np.concatenate([self.model.inertias[i].toDynamicParameters() for i in range(1, self.model.njoints)])

    def _y(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        return pin.computeJointTorqueRegressor(self.model, self.data, q, v, a).copy()

    def _mass_times(self, q: np.ndarray, w: np.ndarray) -> np.ndarray:
        return self._y(q, self._zero, w) - self._y(q, self._zero, self._zero)

    def terms(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(Y_Mv, Y_Cv, Y_g, Y_Mdot_v) at (q [rad], v [rad/s])."""
        z = self._zero
        y_g = self._y(q, z, z)
        y_mv = self._y(q, z, v) - y_g
        y_cv = self._y(q, v, z) - y_g
        e = _FD_EPS
        y_mdot_v = (self._mass_times(q + e * v, v) - y_mv) / e  # forward difference: error O(e |v|^3)
        return y_mv, y_cv, y_g, y_mdot_v


def _prior_std_chain(chain: ChainRegressor, uncertainty: ModelUncertainty, d_m: float) -> np.ndarray:
    """One standard deviation of each dynamic parameter of a chain from the declared uncertainty: mass
    e_m m, first moments ((1 + e_m)(1 + e_c) - 1) |m c|, inertias d_M |I| (about the joint frame)."""
    e_c, e_m = abs(float(uncertainty.com)), abs(float(uncertainty.mass))
    out = []
    for i in range(1, chain.model.njoints):
        th = chain.model.inertias[i].toDynamicParameters()
        m = abs(th[0])
        mc = float(np.linalg.norm(th[1:4]))
        d_g = (1 + e_m) * (1 + e_c) - 1
        inertia = float(np.max(np.abs(th[4:10])))
        out.append(np.concatenate([[e_m * m], np.full(3, d_g * mc), np.full(6, d_m * inertia)]))
    return np.concatenate(out)


class SerialParameterRegressor:
    """P, B of a serial chain in joint coordinates: p = M qd, beta = Mdot qd - C qd - g (- friction)."""

    def __init__(self, model: pin.Model) -> None:
        self.chains = (ChainRegressor(model),)

    def regressors(self, q: np.ndarray, qd: np.ndarray, coords: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        y_mv, y_cv, y_g, y_mdot_v = self.chains[0].terms(q, qd)
        return y_mv, y_mdot_v - y_cv - y_g


class FiveBarParameterRegressor:
    """P, B of the five-bar in the coordinates of an active pair, qd = S xd (the legs' parameters
    stacked, leg 1 first): p = S^T M S xd, beta = Sdot^T M qd + S^T (C^T qd - g), C^T qd = Mdot qd - C qd."""

    def __init__(self, fivebar) -> None:  # noqa: ANN001 -- ft_robot_models.fivebar.FiveBarModel
        self.fb = fivebar
        self.chains = tuple(ChainRegressor(leg.model) for leg in fivebar.legs)

    def regressors(self, q: np.ndarray, qd: np.ndarray, coords: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        fb = self.fb
        s = fb.dependent_velocity_map(q, coords)
        v = s @ (closed_chain_velocity_map(s) @ qd)  # the observer's xd (FiveBarMomentumModel)
        e = _FD_EPS
        s_dot = (fb.dependent_velocity_map(q + e * v, coords) - fb.dependent_velocity_map(q - e * v, coords)) / (2 * e)
        widths = [10 * (c.model.njoints - 1) for c in self.chains]
        y_mv = np.zeros((4, sum(widths)))
        y_rest = np.zeros((4, sum(widths)))  # Mdot v - C v - g
        col = 0
        for i, (chain, w) in enumerate(zip(self.chains, widths, strict=True)):
            sl = slice(2 * i, 2 * i + 2)
            mv, cv, g, mdv = chain.terms(q[sl], v[sl])
            y_mv[sl, col:col + w] = mv
            y_rest[sl, col:col + w] = mdv - cv - g
            col += w
        return s.T @ y_mv, s_dot.T @ y_mv + s.T @ y_rest


class ParameterErrorFit:
    """Phi by the observer's recursion, and the ridge fit of the healthy residual on it.

    ``update`` once per observer sample (after the observer's own update, with the same restart);
    ``take_in`` the step's residual once it is trusted healthy (it enters the fit ``delay_steps`` later);
    ``drop_pending`` forgets the steps not yet taken in; ``correction()`` is Phi c of this step."""

    def __init__(self, regressor, gain_per_s: float, dt_s: float, prior_std: np.ndarray,  # noqa: ANN001
                 noise_std_nm: float, delay_steps: int) -> None:
        self.reg = regressor
        self.k = float(gain_per_s)
        self.dt = float(dt_s)
        theta = np.concatenate([c.theta() for c in regressor.chains])
        # the columns a planar motion can move (the rest never enter p or beta)
        self.columns = np.flatnonzero(prior_std > 0.0)
        self.theta_c = theta[self.columns]
        self._prior = 1.0 / np.asarray(prior_std, float)[self.columns] ** 2
        self._w = 1.0 / max(float(noise_std_nm), 1e-9) ** 2
        n = self.columns.size
        self._a = np.diag(self._prior)
        self._b = np.zeros(n)
        self.delay = int(delay_steps)
        self._alpha = min(1.0, FIT_FILTER_PER_S * self.dt)
        self._rf: np.ndarray | None = None  # the filtered residual and regressor of the steps taken in
        self._phif: np.ndarray | None = None
        self._pending: deque = deque()
        self.c = np.zeros(n)
        self.steps_in = 0
        self.phi = np.zeros((0, n))
        self._coords: tuple[int, ...] | None = None
        self._p0 = np.zeros((0, n))
        self._integral = np.zeros((0, n))
        self._b_prev = np.zeros((0, n))

    def reset(self) -> None:
        self._coords = None

    def update(self, q: np.ndarray, qd: np.ndarray, coords: tuple[int, ...]) -> np.ndarray:
        """Phi at this sample (zeros on the first sample after a restart)."""
        p_all, b_all = self.reg.regressors(q, qd, coords)
        p, b = p_all[:, self.columns], b_all[:, self.columns]
        if self._coords != coords:
            self._coords = coords
            self._p0 = p.copy()
            self._integral = np.zeros_like(p)
            self.phi = np.zeros_like(p)
        else:
            self._integral += (0.5 * (self._b_prev + b) + self.phi) * self.dt
            self.phi = self.k * (p - self._p0 - self._integral)
        self._b_prev = b
        return self.phi

    def take_in(self, r: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Queue this step's (Phi, r) (rows in ``mask`` only); the step that is ``delay_steps`` old
        enters the normal equations."""
        phi = self.phi if mask is None else self.phi[mask]
        res = r if mask is None else r[mask]
        self._pending.append((phi.copy(), np.asarray(res, float).copy()))
        while len(self._pending) > self.delay:
            ph, rr = self._pending.popleft()
            if self._rf is None or self._rf.shape != rr.shape:
                self._rf, self._phif = np.zeros_like(rr), np.zeros_like(ph)
            a = self._alpha
            self._rf = (1.0 - a) * self._rf + a * rr
            self._phif = (1.0 - a) * self._phif + a * ph
            self._a += self._w * self._phif.T @ self._phif
            self._b += self._w * self._phif.T @ self._rf
            self.steps_in += 1

    def drop_pending(self) -> None:
        self._pending.clear()

    def solve(self) -> np.ndarray:
        """The fit c (the negative of the parameter error) from the steps taken in so far."""
        self.c = np.linalg.solve(self._a, self._b)
        return self.c

    def correction(self, phi: np.ndarray | None = None) -> np.ndarray:
        """Phi c [N m]: the part of the residual the identified parameter error explains."""
        return (self.phi if phi is None else phi) @ self.c

    def parameter_error(self) -> np.ndarray:
        """The identified error theta_plant - theta_c of the movable parameters (= -c)."""
        return -self.c


def build_parameter_fit(robot_kind: str, ctl_model, gain_per_s: float, dt_s: float,  # noqa: ANN001
                        uncertainty: ModelUncertainty, d_m: float, noise_std_nm: float,
                        delay_steps: int) -> ParameterErrorFit:
    """The fit of a robot's momentum model (``ctl_model``: the controller's manipulator)."""
    if robot_kind == "serial":
        reg = SerialParameterRegressor(ctl_model.dynamics.model)
    else:
        reg = FiveBarParameterRegressor(ctl_model)
    prior = np.concatenate([_prior_std_chain(c, uncertainty, d_m) for c in reg.chains])
    # the columns a motion can move: nonzero in some chain regressor at random states
    rng = np.random.default_rng(0)
    moved = []
    for chain in reg.chains:
        hit = np.zeros(10 * (chain.model.njoints - 1), dtype=bool)
        for _ in range(3):
            q, v = rng.uniform(-1, 1, chain.n), rng.uniform(-1, 1, chain.n)
            for y in chain.terms(q, v):
                hit |= (np.abs(y) > 1e-12).any(axis=0)
        moved.append(hit)
    moved = np.concatenate(moved)
    prior = np.where(moved & (prior > 0.0), prior, 0.0)
    return ParameterErrorFit(reg, gain_per_s, dt_s, prior, noise_std_nm, delay_steps)

