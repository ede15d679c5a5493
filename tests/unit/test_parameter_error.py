"""The online fit of the model's inertial-parameter error (ft_supervisor.parameter_error) and the
five-bar isolation on the residual it corrects."""

from __future__ import annotations

import numpy as np
import pytest
from lockstep_by_hand import steps_by_hand

from ft_robot_models.robots import build_manipulator, initial_joint_positions
from ft_scenario.scenario import load_scenario
from ft_supervisor.momentum_observer import (
    FiveBarMomentumModel,
    MomentumObserver,
    SerialMomentumModel,
    uncertainty_factors,
)
from ft_supervisor.parameter_error import build_parameter_fit

MOMENTUM = ["detection.method=momentum"]
BIG_ERROR = ["controller.model_error.inertia=0.1", "controller.model_error.com=0.05"]


def _fit(scenario, model_error=None):  # noqa: ANN001
    ctl = build_manipulator(scenario.robot, scenario.controller.model_error if model_error is None else model_error)
    det = scenario.detection
    fit = build_parameter_fit(scenario.robot.kind, ctl, det.observer_gain_per_s, scenario.run.dt_s,
                              det.model_uncertainty, uncertainty_factors(det.model_uncertainty)[0], 0.04, 50)
    return ctl, fit


@pytest.mark.parametrize("name", ["parallel_nominal", "serial_nominal"])
def test_the_regressors_reproduce_the_observers_momentum_and_drift(name: str) -> None:
    """p = P theta and beta = B theta (+ friction, no inertial parameter) with the model's own theta."""
    s = load_scenario(name, MOMENTUM)
    ctl, fit = _fit(s)
    rng = np.random.default_rng(3)
    if s.robot.kind == "serial":
        model = SerialMomentumModel(ctl.dynamics.model)
        q, qd, coords = rng.uniform(-1, 1, 4), rng.uniform(-2, 2, 4), (0, 1, 2, 3)
    else:
        model = FiveBarMomentumModel(ctl)
        q, coords = initial_joint_positions(s), (0, 2)
        qd = ctl.dependent_velocity_map(q, coords) @ rng.uniform(-1, 1, 2)
    t = model.terms(q, qd, coords)
    p_reg, b_reg = fit.reg.regressors(q, qd, coords)
    theta = np.concatenate([c.theta() for c in fit.reg.chains])
    np.testing.assert_allclose(p_reg @ theta, t.p, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(b_reg @ theta, t.beta, rtol=1e-6, atol=1e-6)  # Mdot qd by a central difference


def test_the_residual_of_other_parameters_is_r_plus_phi_delta_and_the_fit_finds_the_plants() -> None:
    """On the five-bar's nominal motion with 5 % CoM / 10 % inertia model error: the residual that the
    plant's own parameters give equals the model's r + Phi (theta_plant - theta_c) (the recursion is
    linear), and the fit of the healthy residual removes most of it (measured: about 1/7 left)."""
    s = load_scenario("parallel_nominal", [*MOMENTUM, *BIG_ERROR])
    ctl, fit = _fit(s)
    exact = FiveBarMomentumModel(build_manipulator(s.robot))
    _, exact_fit = _fit(s, model_error=type(s.controller.model_error)())
    det = s.detection
    factors = uncertainty_factors(det.model_uncertainty)
    obs_c = MomentumObserver(FiveBarMomentumModel(ctl), det.observer_gain_per_s, s.run.dt_s, 0.0, 5.0, 0.2, factors)
    obs_t = MomentumObserver(exact, det.observer_gain_per_s, s.run.dt_s, 0.0, 5.0, 0.2, factors)
    delta = exact_fit.theta_c - fit.theta_c
    coords = (0, 1)
    raw, left = [], []
    for k, sample, cmd_prev, _ in steps_by_hand(s, 2500):
        r_c = obs_c.update(sample.position, sample.velocity, cmd_prev, coords)
        r_t = obs_t.update(sample.position, sample.velocity, cmd_prev, coords)
        phi = fit.update(sample.position, sample.velocity, coords)
        np.testing.assert_allclose(r_c + phi @ delta, r_t, atol=2e-4)
        fit.take_in(r_c)
        if k >= 2000:
            raw.append(np.abs(r_c))
            left.append(np.abs(r_c - phi @ fit.solve()))
        assert np.abs(r_t).max() < 0.05  # the plant's parameters explain the motion
    assert np.mean(raw) > 0.2  # the model error is there
    assert np.mean(left) < 0.25 * np.mean(raw)


@pytest.mark.parametrize("fit", ["auto", "never"])
def test_a_partial_five_bar_failure_with_large_model_error_is_isolated_with_its_effectiveness(fit: str) -> None:
    """leg1_phi1 at half torque at 1 s (3.9 N m commanded), 5 % / 10 % model error, exact sensors: on the
    corrected residual it is found within 50 ms with its effectiveness within 0.05; without the fit the
    model error of the motion itself leaves too much unexplained (before: no actuator isolated)."""
    s = load_scenario("parallel_nominal", [*MOMENTUM, *BIG_ERROR, f"detection.parameter_fit={fit}",
                                           "faults=[{joint: leg1_phi1, time_s: 1.0, kind: partial, "
                                           "effectiveness: 0.5}]"])
    sup = None
    for _, _, _, sup in steps_by_hand(s, 1060):
        if sup.detections:
            break
    assert sup is not None
    found = [d for d in sup.detections if d.joint == 0 and d.kind == "partial"]
    good = bool(found) and found[0].detected_step - 1000 <= 50 and abs(found[0].effectiveness - 0.5) <= 0.05
    assert good == (fit == "auto"), sup.detections


def test_the_fit_leaves_the_alarm_alone() -> None:
    """The alarm statistic and its bound are the declared-uncertainty ones with or without the fit (it
    acts only on the isolation after an alarm), so the false-alarm record holds for both."""
    runs = {}
    for fit in ("auto", "never"):
        s = load_scenario("parallel_nominal", [*MOMENTUM, *BIG_ERROR, f"detection.parameter_fit={fit}",
                                               "sensors.velocity_noise_std_rad_s=0.001", "sensors.seed=4"])
        rows = []
        for _, _, _, sup in steps_by_hand(s, 1500):
            det = sup.detector
            rows.append(np.concatenate([det.residual, det.bound, det.alarm.astype(float)]))
        runs[fit] = np.array(rows)
        assert not sup.detections
    assert sup.detector.fit is None  # "never" builds no fit
    np.testing.assert_array_equal(runs["auto"], runs["never"])


def test_the_five_bars_independent_velocity_is_fitted_to_all_four_encoders() -> None:
    """xd = (S^T S)^-1 S^T qd: exact for a velocity on the loop, and the observer's noise term (the
    bound's) is that of the fit: each coordinate's xd noise below the one encoder's sigma_v (about 0.7
    at the paper's start), p's below that of M_c times the active pair's (measured: about half)."""
    from ft_supervisor.momentum_observer import closed_chain_velocity_map  # noqa: PLC0415

    s = load_scenario("parallel_nominal", MOMENTUM)
    ctl = build_manipulator(s.robot, s.controller.model_error)
    q, coords = initial_joint_positions(s), (0, 1)
    smap = ctl.dependent_velocity_map(q, coords)
    lsq = closed_chain_velocity_map(smap)
    x = np.array([0.4, -0.9])
    np.testing.assert_allclose(lsq @ (smap @ x), x, rtol=1e-12, atol=1e-12)
    white = np.sqrt((lsq * lsq).sum(axis=1))
    assert np.all(white < 0.8)
    det = s.detection
    obs = MomentumObserver(FiveBarMomentumModel(ctl), det.observer_gain_per_s, s.run.dt_s, 1e-3, 5.0, 0.2,
                           uncertainty_factors(det.model_uncertainty))
    obs.update(q, smap @ x, np.zeros(4), coords)
    m = obs.terms.mass
    active_only = det.observer_gain_per_s * 1e-3 * np.sqrt((m * m).sum(axis=1))
    assert np.all(obs.noise_std < 0.6 * active_only)
    np.testing.assert_allclose(obs.noise_std, det.observer_gain_per_s * 1e-3 * np.sqrt(((m @ lsq) ** 2).sum(axis=1)))
