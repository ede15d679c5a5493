"""The momentum detector's statistics: the residual's noise through the alarm filter, the signature fit
in the metric M_c^-1 against the inertia error's spill, and the onset the lookback finds."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ft_robot_models.robots import build_manipulator
from ft_scenario.model import ModelError, ModelUncertainty
from ft_scenario.scenario import load_scenario
from ft_supervisor.isolation import SignatureWindow, isolate
from ft_supervisor.momentum_observer import alarm_noise_ratio, uncertainty_factors


@pytest.mark.parametrize("alpha", [1.0, 0.3])
def test_alarm_noise_ratio_is_the_std_of_the_filtered_residual_noise(alpha):
    """White noise n in p through r_k = K (n_k - dt sum_{i<k} r_i) and the alarm low-pass: the std of
    r_a over K sigma_p is what ``alarm_noise_ratio`` says (Monte Carlo, 200,000 steps, within 2 %)."""
    kdt = 0.1
    rng = np.random.default_rng(3)
    n = rng.standard_normal(200_000)
    total, ra, out = 0.0, 0.0, np.empty_like(n)
    for k, x in enumerate(n):
        r = x - kdt * total  # in units of K sigma_p
        total += r
        ra = (1 - alpha) * ra + alpha * r
        out[k] = ra
    assert np.std(out[1000:]) == pytest.approx(alarm_noise_ratio(kdt, alpha), rel=0.02)


def _mass(scenario, model_error, q):
    m = build_manipulator(scenario.robot, model_error).dynamics.model
    mm = pin.crba(m, m.createData(), q)
    return np.triu(mm) + np.triu(mm, 1).T


@pytest.mark.parametrize("q", [[0.3, 0.9, -1.2, 0.8], [1.0, -0.4, 1.5, -1.1], [-0.2, 1.6, 0.3, 1.9]])
def test_fit_in_the_metric_of_the_inverse_inertia_withstands_the_inertia_error(q):
    """A serial actuator j loses (1 - e) of its torque; the controller's model has 10 % inertia and 5 %
    CoM error, so the residual is M_c M^-1 (e - 1) tau_j e_j (the failure's acceleration times the
    inertia error spills into every joint). Fitted in the metric M_c^-1 the right joint is isolated, its
    effectiveness within d_M (1 - e) of the truth; the Euclidean fit is not held to that bound."""
    s = load_scenario("serial_nominal")
    q = np.array(q)
    m_c, m_t = _mass(s, ModelError(inertia=0.1, com=0.05), q), _mass(s, ModelError(), q)
    d_m = uncertainty_factors(ModelUncertainty(inertia=0.1, com=0.05, mass=0.0))[0]
    tau = np.array([40.0, 20.0, 8.0, 3.0])
    euclid_off = 0
    for j in range(4):
        for eff in (0.0, 0.5):
            f = m_c @ np.linalg.solve(m_t, (eff - 1.0) * tau[j] * np.eye(4)[j])
            w = SignatureWindow(np.zeros(4), range(4), 100.0, 0.001)
            e = SignatureWindow(np.zeros(4), range(4), 100.0, 0.001)
            r = np.zeros(4)
            for _ in range(10):
                r = 0.9 * r + 0.1 * f
                w.add(r, np.eye(4), tau, m_c)
                e.add(r, np.eye(4), tau)
            fit_e = next(c for c in e.fits() if c.joint == j)
            euclid_off += abs(fit_e.effectiveness - eff) > d_m * (1 - eff) or fit_e.unexplained > d_m ** 2
            res = isolate(w.fits(), 0.5, 0.97, ambiguity_margin=2 * d_m ** 2)
            assert res.status == "isolated" and res.consistent[0].joint == j, (j, eff, res)
            assert abs(res.consistent[0].effectiveness - eff) <= d_m * (1 - eff) + 1e-9, (j, eff, res)
            assert res.consistent[0].unexplained <= d_m ** 2
    assert euclid_off > 0  # the Euclidean fit of the same residuals breaks the bound somewhere


def test_the_lookback_finds_the_onset_before_the_alarm():
    """phi2 fails fully at 3.1 s on the serial arm (1 % error): the detection names the onset within
    one step, although the alarm comes steps later (the lookback's onset maximises the explained
    energy), and the failure point the recovery returns to is that of the true onset."""
    from ft_bringup.direct_runner import simulate  # noqa: PLC0415

    s = load_scenario("serial_paper_gain1", ["detection.method=momentum", "faults.0.joint=phi2",
                                             "faults.0.time_s=3.1", "run.duration_s=3.15"])
    arrays = simulate(s)
    events = [e for e in arrays.events if e["event"] == "FAILURE_DETECTED"]
    (det,) = events
    assert det["joint"] == "phi2"
    assert abs(det["failure_step"] - 3100) <= 1
    alarm = next(e for e in arrays.events if e["event"] == "RESIDUAL_ALARM")
    assert det["step"] - 3100 <= 10 and alarm["step"] >= 3100
