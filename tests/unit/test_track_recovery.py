"""Strategy ``track`` (ft_supervisor.track_recovery): stage II ends when the brake holds, then a blend
onto the moving path on the original clock; its duration comes from the measured mismatch."""

from __future__ import annotations

import numpy as np
import pytest

from ft_bringup.direct_runner import simulate
from ft_bringup.summary import compute_summary
from ft_msgs_py.samples import JointSample
from ft_scenario.scenario import ScenarioError, load_scenario
from ft_supervisor.track_recovery import MIN_BLEND_STEPS, RestWatch, blend_duration
from ft_supervisor.trajectories import QuinticSegment

DT = 0.001


def peak_offset_accel(e0: np.ndarray, ev0: np.ndarray, steps: int) -> float:
    """max |e''| of the blend over ``steps``, sampled finely (independently of blend_duration's grid)."""
    z = np.zeros_like(e0)
    seg = QuinticSegment(0.0, steps * DT, e0, ev0, z, z, z, z)
    return max(float(np.max(np.abs(seg.evaluate(t)[2]))) for t in np.linspace(0.0, steps * DT, 2001))


@pytest.mark.parametrize(("e0", "ev0"), [([0.0, 0.0], [0.2, -0.1]), ([0.003, -0.002], [0.07, -0.15]),
                                         ([0.3, 0.0], [0.0, 0.0]), ([-0.05, 0.02], [0.4, 0.1])])
def test_blend_is_the_shortest_within_the_acceleration_budget(e0, ev0):
    e0, ev0 = np.array(e0), np.array(ev0)
    a_max = 2.0
    steps = blend_duration(e0, ev0, a_max, DT, MIN_BLEND_STEPS, 2000)
    assert MIN_BLEND_STEPS < steps < 2000
    assert peak_offset_accel(e0, ev0, steps) <= a_max * 1.01  # sampling of the rule: 101 points
    # the candidate before it (5 % shorter) breaks the budget
    assert peak_offset_accel(e0, ev0, int(steps / 1.06)) > a_max


def test_blend_duration_scales_with_the_mismatch():
    """A pure velocity mismatch: T = c |ev0| / a (c = 4.6 for the 4-5-6 offset); a pure position one:
    T = sqrt(c' |e0| / a)."""
    t1 = blend_duration(np.zeros(1), np.array([0.1]), 2.0, DT, 1, 100000)
    t2 = blend_duration(np.zeros(1), np.array([0.2]), 2.0, DT, 1, 100000)
    t4 = blend_duration(np.zeros(1), np.array([0.2]), 4.0, DT, 1, 100000)
    assert t2 / t1 == pytest.approx(2.0, rel=0.06) and t4 / t2 == pytest.approx(0.5, rel=0.06)
    assert t1 * DT == pytest.approx(4.63 * 0.1 / 2.0, rel=0.06)
    p1 = blend_duration(np.array([0.1]), np.zeros(1), 2.0, DT, 1, 100000)
    p4 = blend_duration(np.array([0.4]), np.zeros(1), 2.0, DT, 1, 100000)
    assert p4 / p1 == pytest.approx(2.0, rel=0.06)
    # bounds: a tiny mismatch gets the floor, a huge one the cap
    assert blend_duration(np.array([1e-9]), np.zeros(1), 2.0, DT, MIN_BLEND_STEPS, 500) == MIN_BLEND_STEPS
    assert blend_duration(np.array([10.0]), np.zeros(1), 2.0, DT, MIN_BLEND_STEPS, 500) == 500


def sample(step: int, qd: list[float]) -> JointSample:
    v = np.array(qd, dtype=float)
    return JointSample(step, step * DT, np.zeros(v.size), v, np.zeros(v.size))


def test_rest_watch_needs_consecutive_samples_after_the_detection():
    watch = RestWatch(0.01, steps=3)
    failed = np.array([False, False, True, False])
    assert not watch.at_rest_after(sample(100, [1, 1, 0, 1]), 100, failed)  # the detection's own sample
    assert not watch.at_rest_after(sample(101, [1, 1, 0.0, 1]), 100, failed)
    assert not watch.at_rest_after(sample(102, [1, 1, 0.005, 1]), 100, failed)
    assert not watch.at_rest_after(sample(103, [1, 1, 0.02, 1]), 100, failed)  # moving again: count restarts
    assert not watch.at_rest_after(sample(104, [1, 1, 0.0, 1]), 100, failed)
    assert not watch.at_rest_after(sample(105, [1, 1, -0.009, 1]), 100, failed)
    assert not watch.at_rest_after(sample(105, [1, 1, 0.0, 1]), 100, failed)  # the same step counts once
    assert watch.at_rest_after(sample(106, [5, 5, 0.0, 5]), 100, failed)  # healthy joints may move
    assert not watch.at_rest_after(sample(201, [0, 0, 0, 0]), 200, failed)  # a new detection: a new count


@pytest.fixture(scope="module")
def tracked(direct_arrays):
    """The paper's phi3 case with the momentum detector, gain sets I and II, strategy track."""
    out = {}
    for gains in ("1", "2"):
        s = load_scenario(f"serial_observer_gain{gains}", ["recovery.strategy=track"])
        arrays = direct_arrays(s)  # gain set I: also test_momentum_detection's
        out[gains] = (s, arrays, compute_summary(arrays.record(s)))
    return out


@pytest.mark.parametrize("gains", ["1", "2"])
def test_track_recovers_the_phi3_case_within_50_mm(tracked, gains):
    s, arrays, summary = tracked[gains]
    assert summary["success"] and summary["safe_stop"] is None
    assert summary["peak_ee_deviation_m"] <= 0.05  # issue 11's target (failure_point: 64 / 80 mm)
    assert summary["final_ee_error_m"] < 1e-3 and summary["ee_rms_error_after_recovery_m"] < 2e-3
    st = summary["stages"]
    # stage II ends once the brake holds: phi3 locks 3 ms after the detection, + 3 samples at rest
    assert 0.003 < st["emergency_end"] - st["detected"] <= 0.01
    # nothing is delayed: the run is the path's 10 s and the path clock is the original one
    assert s.run.duration_s == pytest.approx(10.0)
    start = next(e for e in arrays.events if e["event"] == "RECOVERY_START")
    assert start["target_path_time_s"] == pytest.approx(st["recovery_end"], abs=1e-9)
    assert 0.1 < start["recovery_s"] < 0.6 and start["stretch"] == 1.0
    end = next(e for e in arrays.events if e["event"] == "RECOVERY_END")
    assert end["path_time_offset_s"] == 0.0


def test_track_blend_follows_the_moving_path(tracked):
    """During the blend the end effector stays near the moving path point: at the blend's middle the
    deviation is a few mm, not the tens of mm of a joint-space interpolation (rejoin) or of a stop."""
    s, arrays, summary = tracked["1"]
    st = summary["stages"]
    t = arrays.time_s
    mid = int(round(0.5 * (st["emergency_end"] + st["recovery_end"]) / s.run.dt_s))
    from ft_supervisor.planner_core import build_planner_core  # noqa: PLC0415

    pose = build_planner_core(s).path(float(t[mid]))[0]
    assert np.linalg.norm(arrays.ee_pose[mid, :2] - pose[:2]) < 0.01


def test_a_brake_that_is_overcome_is_locked_at_once():
    """phi4 at 3 s (the arm near full extension): the stage II hold drives the braked phi4 faster instead
    of the brake stopping it. The supervisor sees the speed rise and locks it at once (it would otherwise
    slip until the 100 ms stage II ends, 0.9 rad/s at the forced lock), and the arm stays on the path."""
    s = load_scenario("serial_observer_gain1", ["recovery.strategy=track", "faults.0.joint=phi4",
                                                "faults.0.time_s=3.0", "run.duration_s=3.4"])
    arrays = simulate(s)
    summary = compute_summary(arrays.record(s))
    (lock,) = [e for e in arrays.events if e["event"] == "JOINT_LOCKED" and "reason" in e]
    assert lock["reason"].startswith("brake overcome") and lock["step"] - 3004 <= 3
    assert summary["stages"]["emergency_end"] - summary["stages"]["detected"] <= 0.01
    assert summary["success"] and summary["peak_ee_deviation_m"] < 0.01


def test_track_is_refused_on_the_fivebar():
    with pytest.raises(ScenarioError, match=r"recovery\.strategy: 'track'"):
        load_scenario("parallel_paper", ["recovery.strategy=track"])
