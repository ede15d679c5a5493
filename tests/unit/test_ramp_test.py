"""The ramp test on the unfiltered momentum mismatch and its position integral (ft_supervisor.ramp_test,
``detection.ramp_test``): the window fit, its model-error kernel and noise, and runs with encoder noise."""

from __future__ import annotations

import numpy as np
import pytest
from lockstep_by_hand import steps_by_hand

from ft_scenario.scenario import ScenarioError, load_scenario
from ft_supervisor.momentum_observer import alarm_noise_ratio
from ft_supervisor.ramp_test import WINDOWS, RampOnsetTest, window_weights

DT = 0.001
ENCODER = ["sensors.position_quantum_rad=6.0e-6", "sensors.velocity_noise_std_rad_s=0.001"]
SIGMA_V, SIGMA_Q = 1e-3, 6.0e-6 / np.sqrt(12.0)


def window_series(n: int, ref: int) -> np.ndarray:
    return (np.arange(n) - (ref - 1)) * DT


@pytest.mark.parametrize(("length", "ref", "sigma_q"), [(2, 2, SIGMA_Q), (8, 8, SIGMA_Q), (23, 8, SIGMA_Q),
                                                         (6, 6, 1e-3), (11, 8, 1e-12)])
def test_window_fit_returns_the_ramp_and_ignores_offset_and_slope(length, ref, sigma_q):
    """e = b + F (t - t0)+ and Psi = a + b t + F (t - t0)+^2 / 2: the fit returns F whatever a and b."""
    w_e, w_p, _ = window_weights(length, ref, DT, SIGMA_V, sigma_q)
    t = window_series(length + ref, ref)
    tp = np.maximum(t, 0.0)
    for a, b, f in ((0.0, 0.0, 1.0), (0.3, -2.0, 4.0), (-1e-3, 0.7, -0.5)):
        e = b + f * tp
        psi = a + b * t + 0.5 * f * tp * tp
        assert w_e @ e + w_p @ psi == pytest.approx(f, rel=1e-6, abs=1e-6)


def test_model_error_kernel_bounds_every_drift_and_is_reached():
    """A piecewise-constant model error |m_n| <= E_n moves e by sum m dt and Psi by its trapezoid: its
    share of the fit is sum c_n m_n, at most sum |c_n| E_n, and m_n = sign(c_n) E_n reaches it."""
    length, ref = 11, 8
    n = length + ref
    w_e, w_p, c = window_weights(length, ref, DT, SIGMA_V, SIGMA_Q)
    rng = np.random.default_rng(3)
    big = rng.uniform(0.1, 2.0, n)
    big[0] = 0.0

    def fit_of(m: np.ndarray) -> float:
        e = np.cumsum(m) * DT  # m[s]: the interval ending at sample s
        psi = np.concatenate([[0.0], np.cumsum(0.5 * (e[1:] + e[:-1]) * DT)])
        return float(w_e @ e + w_p @ psi)

    limit = float(np.abs(c) @ big)
    for _ in range(200):
        m = big * rng.uniform(-1.0, 1.0, n)
        assert abs(fit_of(m)) <= limit + 1e-12
    assert fit_of(np.sign(c) * big) == pytest.approx(limit, rel=1e-9)


def test_noise_std_of_every_window_matches_a_monte_carlo_run():
    """White velocity noise in e (sigma_v |row|) and position noise in Psi (sigma_q |row|): the empirical
    std of each window's fit over 6,000 samples is the bound's sigma_L (within 10 %)."""
    test = RampOnsetTest(DT, 5.0, 0.0, SIGMA_V, SIGMA_Q)
    rows = np.array([2.0, 0.5])  # |row of M_c N| of two coordinates [kg m^2]
    test.restart(2, 1)
    rng = np.random.default_rng(11)
    metric_inv = np.diag(1.0 / rows)
    slopes, sigmas = [], None
    for _ in range(6000):
        e = SIGMA_V * rows * rng.standard_normal(2)
        psi = SIGMA_Q * rows * rng.standard_normal(2)
        test.update(e, psi, np.zeros(2), rows, np.ones(2), metric_inv)
        if test.valid.all():
            slopes.append(test.slope.copy())
            sigmas = (test.bound - test.floor) / test.z
    measured = np.std(np.array(slopes), axis=0)
    assert np.allclose(measured, sigmas, rtol=0.1), (measured, sigmas)


def test_a_torque_step_is_found_within_the_computed_time():
    """A generalized torque F from step k0 on, in the noise of a 20-bit encoder: over 20 noise seeds the
    alarm is never raised before k0 and always by the shortest window whose sigma_L puts F 4 sigma beyond
    the bound (floor + z sigma_L); the first-order residual (K = 100 /s, bound z rho K sigma_e) would
    cross its bound more than twice as late, noise-free."""
    z, floor, f, row, k0 = 5.0, 0.2, 4.0, 7.0, 200
    test = RampOnsetTest(DT, z, floor, SIGMA_V, SIGMA_Q)
    sigma_l = np.sqrt(test._we2[:, 0] * (SIGMA_V * row) ** 2 + test._wp2[:, 0] * (SIGMA_Q * row) ** 2)
    ok = [w for w, s in zip(WINDOWS, sigma_l, strict=True) if f > floor + (z + 4.0) * s]
    expected = ok[0]  # steps after k0
    k_gain = 100.0
    first_order = -np.log(1.0 - z * alarm_noise_ratio(k_gain * DT, 1.0) * k_gain * SIGMA_V * row / f) / k_gain
    assert expected * DT <= 0.5 * first_order
    for seed in range(20):
        rng = np.random.default_rng(seed)
        test.restart(1, 1)
        alarm = None
        for k in range(k0 + 40):
            tp = max(k - k0, 0) * DT
            e = f * tp + SIGMA_V * row * rng.standard_normal(1)
            psi = 0.5 * f * tp * tp + SIGMA_Q * row * rng.standard_normal(1)
            test.update(e, psi, np.zeros(1), np.array([row]), np.ones(1), np.array([[1.0 / row]]))
            if test.over().any():
                alarm = k
                break
        assert alarm is not None and k0 < alarm <= k0 + expected, (seed, alarm, expected)


def test_ramp_test_field_is_validated_on_by_default_and_auto_follows_the_velocity_noise():
    with pytest.raises(ScenarioError, match=r"detection\.ramp_test"):
        load_scenario("parallel_nominal", ["detection.method=momentum", "detection.ramp_test=maybe"])
    from ft_supervisor.momentum_detector import build_momentum_detector  # noqa: PLC0415

    def has_ramp(sets: list[str]) -> bool:
        return build_momentum_detector(load_scenario("parallel_nominal", ["detection.method=momentum",
                                                                          *sets])).obs.sequential is not None

    assert has_ramp([]) and has_ramp(ENCODER) and has_ramp(["detection.ramp_test=always"])
    assert not has_ramp(["detection.ramp_test=auto"]) and has_ramp([*ENCODER, "detection.ramp_test=auto"])
    assert not has_ramp([*ENCODER, "detection.ramp_test=never"])


def test_nominal_noisy_run_keeps_the_ramp_statistic_at_its_noise_level():
    """The five-bar's fault-free motion with the encoder and an exact model, 1.2 s: the shortest window's
    fit is noise (its empirical std within 25 % of the bound's sigma_L, which rests on the noise map
    of xd and the four encoders' positions), and no window reaches its bound."""
    s = load_scenario("parallel_nominal", ["detection.method=momentum", *ENCODER,
                                           "controller.model_error.inertia=0", "controller.model_error.com=0"])
    ratios, ratio_max = [], 0.0
    for _, _, _, sup in steps_by_hand(s, 1200):
        seq = sup.detector.obs.sequential
        if seq.valid.all():
            sigma = (seq.bound[0] - seq.floor - seq._c[0] @ seq._big[-seq.span:]) / seq.z
            ratios.append(seq.slope[0] / sigma)
            ratio_max = max(ratio_max, seq.ratio())
    assert not sup.detections
    assert 0.75 < float(np.std(np.array(ratios), axis=0).max()) < 1.25
    assert 0.75 < float(np.std(np.array(ratios), axis=0).min()) < 1.25
    assert ratio_max < 1.0


def test_fivebar_full_failure_with_encoder_noise_is_found_within_ten_ms():
    """leg1_phi1 fails at 1.0 s (3.9 N m) with the encoder and 1 % model error: the slowest case of the
    third pass (20 ms). Found, isolated right and full within 10 ms."""
    s = load_scenario("parallel_nominal", ["detection.method=momentum", *ENCODER, "run.duration_s=1.03",
                                           "faults=[{joint: leg1_phi1, time_s: 1.0, kind: full}]"])
    for _, _, _, sup in steps_by_hand(s, 1031):
        if sup.detections:
            break
    (d,) = sup.detections
    assert (d.joint, d.kind) == (0, "full")
    assert 0 < d.detected_step - 1000 <= 10


@pytest.mark.parametrize(("name", "faults", "end_s"), [
    ("serial_observer_gain1", [("phi3", 3.0), ("phi4", 4.5)], 4.52),
    ("parallel_observer", [("leg2_phi2", 1.0), ("leg1_phi2", 2.0)], 2.02)])
def test_second_failure_after_reconfiguration_with_encoder_noise(name, faults, end_s):
    """With the encoder the ramp test goes on after a locked joint (serial: its row left out) and an
    active-set switch (five-bar: new coordinates, its history restarted): both failures are found, each
    isolated right and full within 10 ms."""
    spec = ", ".join(f"{{joint: {j}, time_s: {t}, kind: full}}" for j, t in faults)
    s = load_scenario(name, [*ENCODER, f"faults=[{spec}]", f"run.duration_s={end_s}"])
    *_, (_, _, _, sup) = steps_by_hand(s, int(round(end_s / s.run.dt_s)) + 1)
    names = s.robot.joint_names
    assert [(names[d.joint], d.kind) for d in sup.detections] == [(j, "full") for j, _ in faults]
    for d, (_, t) in zip(sup.detections, faults, strict=True):
        assert 0 < d.detected_step - round(t / s.run.dt_s) <= 10
