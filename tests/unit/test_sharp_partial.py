"""A partial failure is decided as soon as its effectiveness estimate is sharp, not always after the
full effectiveness window (``MomentumDetector._sharp_partial``)."""

from __future__ import annotations

from lockstep_by_hand import steps_by_hand

from ft_scenario.scenario import load_scenario

ERROR_5_10 = ["controller.model_error.inertia=0.1", "controller.model_error.com=0.05"]


def test_fivebar_partial_found_late_by_the_alarm_is_decided_within_50_ms():
    """leg1_phi2 loses half of 3.8 N m at 5.5 s on the five-bar, exact sensors, 5 % CoM / 10 % inertia
    error (margin 1.23): the alarm comes 32 ms after the onset; the estimate is sharp from the alarm's
    first steps (the identified model's residual, no noise), so the decision comes within 50 ms of the
    onset (61 ms with the window always counted from the alarm), partial and within 0.05 of 0.5."""
    joint, index, onset_s = "leg1_phi2", 1, 5.5
    end_s = onset_s + 0.06
    s = load_scenario("parallel_nominal", [
        "detection.method=momentum", *ERROR_5_10, f"run.duration_s={end_s}",
        f"faults=[{{joint: {joint}, time_s: {onset_s}, kind: partial, effectiveness: 0.5}}]"])
    k_f = int(round(onset_s / s.run.dt_s))
    for _, _, _, sup in steps_by_hand(s, k_f + 61):
        if sup.detections:
            break
    (d,) = sup.detections
    assert (d.joint, d.kind) == (index, "partial")
    assert 0 < d.detected_step - k_f <= 50
    assert abs(d.effectiveness - 0.5) <= 0.05
