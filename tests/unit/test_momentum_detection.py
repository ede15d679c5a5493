"""The generalized-momentum detector (detection.method: momentum): residual, bound, isolation, and
runs that detect the paper's failures from what the supervisor measures only."""

from __future__ import annotations

import numpy as np
import pytest
from lockstep_by_hand import steps_by_hand

from ft_bringup.direct_runner import simulate
from ft_msgs_py import topics as T
from ft_node_runtime import lockstep
from ft_scenario.scenario import ScenarioError, load_scenario
from ft_sim.simulator_core import build_simulator_core
from ft_supervisor.isolation import SignatureWindow, isolate
from ft_supervisor.momentum_detector import MomentumDetector
from ft_supervisor.planner_core import build_planner_core
from ft_supervisor.supervisor_core import build_supervisor_core

MOMENTUM = ["detection.method=momentum"]
NO_ERROR = ["controller.model_error.inertia=0", "controller.model_error.com=0"]


def run_cores(scenario, steps: int, offset: np.ndarray | None = None, offset_from: int = 0):
    """The direct runner's lockstep by hand (``lockstep_by_hand``); ``offset`` [N m] is added to the torque
    the plant gets (not to the command the supervisor sees) from step ``offset_from`` on. Returns the
    supervisor and the residual and bound of every step."""
    residuals, bounds, sup = [], [], None
    for _, _, _, sup in steps_by_hand(scenario, steps, offset, offset_from):
        residuals.append(sup.detector.residual.copy())
        bounds.append(sup.detector.bound.copy())
    return sup, np.array(residuals), np.array(bounds)


def test_residual_follows_an_injected_torque_through_the_first_order_filter():
    """Exact model: a constant torque offset the command does not contain appears in the residual as
    offset (1 - (1 - K dt)^k) -- the observer's filter -- and nowhere else. The detector's alarms
    are disabled (a huge bound floor) so that nothing reconfigures the robot."""
    s = load_scenario("serial_nominal", [*MOMENTUM, *NO_ERROR, "detection.threshold_floor_nm=1000000000.0"])
    offset = np.array([0.0, 0.8, 0.0, -0.3])
    k0, steps = 200, 400
    _, r, _ = run_cores(s, steps, offset, k0)
    gain_dt = s.detection.observer_gain_per_s * s.run.dt_s
    assert np.abs(r[:k0]).max() < 1e-3  # exact model: the residual is the discretisation alone
    for k in (k0 + 5, k0 + 20, k0 + 50, steps - 1):
        expected = offset * (1.0 - (1.0 - gain_dt) ** (k - k0))
        assert np.abs(r[k] - expected).max() < 0.01 * np.abs(offset).max() + 1e-3, (k, r[k], expected)
    assert np.abs(r[-1] - offset).max() < 0.01


@pytest.mark.parametrize(("name", "error"), [("serial_nominal", (0.01, 0.01)), ("serial_nominal", (0.1, 0.05)),
                                             ("parallel_nominal", (0.1, 0.05))])
def test_no_alarm_in_a_nominal_run_with_model_error(name, error):
    """The whole fault-free motion with the paper's 1 % error and the large 5 % CoM / 10 % inertia
    error: the residual stays inside its bound at every step, and well inside."""
    s = load_scenario(name, [*MOMENTUM, f"controller.model_error.inertia={error[0]}",
                             f"controller.model_error.com={error[1]}"])
    steps = int(round(s.run.duration_s / s.run.dt_s)) + 1
    sup, r, b = run_cores(s, steps)
    assert not sup.detections
    assert not [e for e in sup.pop_events() if e["event"].startswith("RESIDUAL")]
    coords = b[1:] > 0.0  # the five-bar's residual lives in its two active coordinates
    assert coords.any(axis=1).all()
    assert float(np.max(np.abs(r[1:][coords]) / b[1:][coords])) < 0.8


def synthetic_window(s_t: np.ndarray, tau: np.ndarray, joint: int, effectiveness: float, steps: int = 10,
                     gain: float = 100.0, dt: float = 0.001) -> SignatureWindow:
    """A window fed with the residual an actuator of this effectiveness produces (the filter of
    (e - 1) S^T[:, j] tau_j from zero), constant S^T and torques."""
    window = SignatureWindow(np.zeros(s_t.shape[0]), range(s_t.shape[1]), gain, dt)
    r = np.zeros(s_t.shape[0])
    f = (effectiveness - 1.0) * s_t[:, joint] * tau[joint]
    for _ in range(steps):
        r = (1 - gain * dt) * r + gain * dt * f
        window.add(r, s_t, tau)
    return window


def test_isolation_on_the_serial_arm_is_per_joint():
    tau = np.array([40.0, 25.0, 12.0, 4.0])
    for joint in range(4):
        for eff in (0.0, 0.5):
            result = isolate(synthetic_window(np.eye(4), tau, joint, eff).fits(), 0.5, 0.97)
            assert result.status == "isolated"
            assert result.consistent[0].joint == joint
            assert result.consistent[0].effectiveness == pytest.approx(eff, abs=1e-9)


def test_isolation_on_the_fivebar_reports_near_parallel_signatures_as_ambiguous():
    """Four actuators in two independent coordinates: two actuators whose S^T columns are (nearly)
    parallel explain the same residual and the result is an ambiguity, not a guess; distinct columns
    isolate."""
    tau = np.array([10.0, 8.0, -6.0, 5.0])
    distinct = np.array([[1.0, 0.0, 0.6, -0.8], [0.0, 1.0, 0.8, 0.6]])
    result = isolate(synthetic_window(distinct, tau, 3, 0.0).fits(), 0.5, 0.97)
    assert result.status == "isolated" and result.consistent[0].joint == 3
    parallel = distinct.copy()
    parallel[:, 2] = [0.79, -0.61]  # actuator 2's column nearly along actuator 3's (its torque has the other sign)
    result = isolate(synthetic_window(parallel, tau, 3, 0.0).fits(), 0.5, 0.97)
    assert result.status == "ambiguous"
    assert {c.joint for c in result.consistent} == {2, 3}
    # no actuator fits a residual orthogonal to the signatures it could come from
    window = SignatureWindow(np.zeros(2), range(4), 100.0, 0.001)
    for k in range(10):
        window.add(np.array([0.0, 0.1 * k]), np.array([[1.0, 1.0, 1.0, 1.0], [0.0, 0.0, 0.0, 0.0]]), tau)
    assert isolate(window.fits(), 0.5, 0.97).status == "unexplained"


def test_supervisor_reads_no_truth_with_the_momentum_detector():
    """The node does not subscribe to /ft/fault_truth and the direct runner hands the core none; the
    latency detector refuses to run without it."""
    s = load_scenario("serial_paper_gain1", MOMENTUM)
    assert T.FAULT_TRUTH not in lockstep.subscriptions(T.SUPERVISOR_NODE, s)
    assert T.FAULT_TRUTH in lockstep.subscriptions(T.SUPERVISOR_NODE, load_scenario("serial_paper_gain1"))
    assert lockstep.expected_subscribers(T.FAULT_TRUTH, lockstep.GRAPH_NODES, s) == 1  # the recorder
    sup = build_supervisor_core(s)
    assert not sup.needs_truth and isinstance(sup.detector, MomentumDetector)
    latency = build_supervisor_core(load_scenario("serial_paper_gain1"))
    assert latency.needs_truth
    sim = build_simulator_core(s)
    with pytest.raises(ValueError, match="fault truth"):
        latency.update(sim.sample(), None, np.zeros(4))


def test_serial_observer_detects_isolates_and_recovers(direct_arrays):
    """serial_observer_gain1: phi3 fails at 4.7 s; found and isolated within 10 ms from q, qd and the
    commands, and the arm recovers onto the path (the 200 ms oracle's arm cannot). The truth handed to
    the simulator's log is not the supervisor's business: the same run with a garbage truth (every
    actuator FAILED at every step) gives the same motion."""
    from ft_bringup.detection_scores import score  # noqa: PLC0415

    s = load_scenario("serial_observer_gain1")
    arrays = direct_arrays(s)  # also test_track_recovery's; its events as the log reads them back
    (failure,) = score(s, arrays.events)["true_failures"]
    assert failure["isolated_joint"] == "phi3" and failure["detected_kind"] == "full"
    assert 0.0 < failure["detection_latency_s"] <= 0.010
    assert not score(s, arrays.events)["false_alarms"]
    names = [e["event"] for e in arrays.events]
    assert "SAFE_STOP" not in names and "RECOVERY_END" in names
    end = build_planner_core(s).path(s.trajectory.duration_s)[0]
    assert np.linalg.norm(arrays.ee_pose[-1, :2] - end[:2]) < 1e-3
    assert float(np.abs(arrays.command).max()) < 200.0

    from ft_sim import simulator_core  # noqa: PLC0415

    real_truth = simulator_core.SimulatorCore.truth
    try:
        def garbage(self):  # noqa: ANN001, ANN202
            t = real_truth(self)
            return type(t)(t.step, np.full_like(t.health, 2))
        simulator_core.SimulatorCore.truth = garbage
        again = simulate(s)
    finally:
        simulator_core.SimulatorCore.truth = real_truth
    assert np.array_equal(again.position, arrays.position)


def test_a_fault_that_delivers_the_full_torque_is_not_detected():
    """A partial failure with effectiveness 1.0 changes nothing physical: the truth says PARTIAL, but
    the momentum detector reads the physics and finds nothing (the latency oracle would report it)."""
    s = load_scenario("serial_paper_gain1", [*MOMENTUM, "faults.0.kind=partial", "faults.0.effectiveness=1.0",
                                             "run.duration_s=5.5"])
    steps = int(round(s.run.duration_s / s.run.dt_s)) + 1
    sup, _, _ = run_cores(s, steps)
    assert not sup.detections
    assert not [e for e in sup.pop_events() if e["event"] in ("RESIDUAL_ALARM", "FAILURE_DETECTED")]


def test_partial_failure_is_isolated_with_its_effectiveness():
    s = load_scenario("serial_paper_gain1", [*MOMENTUM, "faults.0.kind=partial", "faults.0.effectiveness=0.5",
                                             "faults.0.joint=phi2", "faults.0.time_s=3.1", "run.duration_s=3.3"])
    steps = int(round(s.run.duration_s / s.run.dt_s)) + 1
    sup, _, _ = run_cores(s, steps)
    (det,) = sup.detections
    assert det.joint == 1 and det.kind == "partial"
    assert abs(det.effectiveness - 0.5) <= 0.05
    assert 0 < det.detected_step - 3100 <= 50


def test_momentum_fields_are_validated():
    with pytest.raises(ScenarioError, match=r"detection\.method"):
        load_scenario("serial_nominal", ["detection.method=oracle"])
    with pytest.raises(ScenarioError, match=r"detection\.observer_gain_per_s"):
        load_scenario("serial_nominal", ["detection.observer_gain_per_s=0"])
    with pytest.raises(ScenarioError, match=r"detection\.debounce_steps"):
        load_scenario("serial_nominal", ["detection.debounce_steps=0"])


def test_second_failure_after_reconfiguration_is_found():
    """Serial arm: phi3 fails, is braked and locked; the detector goes on (the locked joint's row holds
    the brake and lock torques and is left out) and finds phi4's failure 2.3 s later."""
    s = load_scenario("serial_observer_gain1", ["faults=[{joint: phi3, time_s: 4.7, kind: full}, "
                                                "{joint: phi4, time_s: 7.0, kind: full}]", "run.duration_s=7.03"])
    steps = int(round(s.run.duration_s / s.run.dt_s)) + 1
    sup, _, _ = run_cores(s, steps)
    assert [(d.joint, d.kind) for d in sup.detections] == [(2, "full"), (3, "full")]
    assert 0 < sup.detections[0].detected_step - 4700 <= 10
    assert 0 < sup.detections[1].detected_step - 7000 <= 20


def test_a_false_alarm_is_acted_on_and_counted(tmp_path):
    """A detector told the model is exact (no declared uncertainty, no floor) while the controller's
    model is 5 % / 10 % wrong: the model error itself crosses the bound in a fault-free run. The
    supervisor acts on the alarm as on a failure (brake and lock, or a safe stop if no actuator explains
    it) and the summary counts it as a false alarm."""
    from ft_bringup.run_record import load_run  # noqa: PLC0415
    from ft_bringup.summary import compute_summary  # noqa: PLC0415

    s = load_scenario("serial_nominal", [*MOMENTUM, "controller.model_error.inertia=0.1",
                                         "controller.model_error.com=0.05", "detection.model_uncertainty.inertia=0",
                                         "detection.model_uncertainty.com=0", "detection.threshold_floor_nm=0",
                                         "run.duration_s=0.5"])
    simulate(s, tmp_path / "run.mcap")
    rec = load_run(tmp_path / "run.mcap")
    summary = compute_summary(rec)
    assert summary["false_alarms"] >= 1
    (first, *_) = summary["false_alarm_detections"]
    names = [e["event"] for e in rec.events]
    if first["joint"] is None:
        assert summary["safe_stop"].startswith("failure detected but not isolated")
    else:
        assert "BRAKE_ENGAGED" in names and summary["failures"][0]["false_alarm"] is True
    assert summary["success"] is False or summary["failures"]


def test_detections_after_the_plants_own_safe_stop_are_no_false_alarms(tmp_path):
    """Gains that blow the plant up in two steps: the simulator's state guard brakes and holds every
    joint (the supervisor is not told), its detector then reads the standstill against the commands and
    reports failures. The summary lists them after the safe stop, never as false alarms."""
    from ft_bringup.detection_scores import score  # noqa: PLC0415
    from ft_bringup.run_record import load_run  # noqa: PLC0415
    from ft_bringup.summary import compute_summary  # noqa: PLC0415

    s = load_scenario("serial_nominal", [*MOMENTUM, "controller.gains={kp: 1.0e+8, ki: 1.0, kv: 1.0e+6}",
                                         "run.duration_s=0.4"])
    simulate(s, tmp_path / "run.mcap")
    rec = load_run(tmp_path / "run.mcap")
    summary = compute_summary(rec)
    assert summary["safe_stop"].startswith("plant state diverged at step")
    stop_step = next(e["step"] for e in rec.events if e["event"] == "SAFE_STOP")
    later = [e for e in rec.events if e["event"] == "FAILURE_DETECTED"]
    assert later and all(e["step"] > stop_step for e in later)  # the detector went on
    assert summary["false_alarms"] == 0 and summary["false_alarm_detections"] == []
    assert summary["failures"] and all(f["after_safe_stop"] and f["false_alarm"] is False
                                       for f in summary["failures"])
    # the same detections without the safe stop in the log would be false alarms
    without = [e for e in rec.events if e["event"] != "SAFE_STOP"]
    assert len(score(s, without)["false_alarms"]) == len(later)


def test_a_weak_partial_failure_is_refined_until_its_standard_error_is_small():
    """Five-bar, encoder noise, 1 % error: half of leg2_phi1's 1.35 N m lost at 2 s. The first estimate
    is noise-limited (a standard error of about 0.07 at 47 ms); the degraded stage's refinement goes on
    until its standard error is <= 0.01 (or 0.6 s) and the supervisor then acts on 0.5 +- 0.02."""
    fault = "faults=[{joint: leg2_phi1, time_s: 2.0, kind: partial, effectiveness: 0.5}]"
    s = load_scenario("parallel_nominal", [*MOMENTUM, "controller.model_error.inertia=0.01",
                                           "controller.model_error.com=0.01", "sensors.position_quantum_rad=6.0e-6",
                                           "sensors.velocity_noise_std_rad_s=0.001", "run.duration_s=3.3", fault])
    steps = int(round(s.run.duration_s / s.run.dt_s)) + 1
    sup, _, _ = run_cores(s, steps)
    first, refined = sup.detections
    assert (first.joint, first.kind, refined.joint, refined.kind) == (2, "partial", 2, "partial")
    assert 0 < first.detected_step - 2000 <= 50
    assert "refined" in refined.reason and refined.detected_step - 2000 <= 1300
    assert abs(refined.effectiveness - 0.5) <= 0.02
    assert sup.mode.weights[2] == refined.effectiveness
