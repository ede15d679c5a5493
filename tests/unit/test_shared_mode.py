"""The supervisor's mode shared between steps (``SupervisorCore.mode_unchanged``).

While nothing but the step changes, a step's mode shares the arrays of the mode before it; the
controller, the diagnostics check and the direct runner's mode rows rely on it. Checked over the whole
lockstep of a failing serial run and a partial failure: a mode flagged unchanged equals the one before
but for its step and shares its arrays, no mode returned is ever changed afterwards, and a detection
is never flagged unchanged.
"""

from __future__ import annotations

import pytest
from lockstep_by_hand import steps_by_hand

from ft_scenario.scenario import load_scenario

ARRAYS = ("failed", "brake", "lock", "active", "weights")


@pytest.mark.parametrize("sets", [["run.duration_s=6.0"],
                                  ["run.duration_s=6.0", "faults.0.kind=partial", "faults.0.effectiveness=0.5"],
                                  ["run.duration_s=6.0", "detection.latency_s=0.02"]])
def test_a_shared_mode_is_the_mode_before_and_no_mode_changes_later(sets: list[str]) -> None:
    scenario = load_scenario("serial_paper_gain1", sets)
    modes, rows, flags = [], [], []
    for _, _, _, sup in steps_by_hand(scenario, scenario.num_steps, with_truth=True):
        modes.append(sup.mode)
        rows.append(sup.mode.to_array().tobytes())
        flags.append(sup.mode_unchanged)
    assert [m.to_array().tobytes() for m in modes] == rows  # nothing changed a mode after its step
    detected = {d.detected_step for d in sup.detections}
    assert detected and not any(flags[k] for k in detected)
    assert all(flags[:min(detected)])
    for k in range(1, len(modes)):
        if flags[k]:
            before, now = modes[k - 1].to_array(), modes[k].to_array()
            assert now[0] == k and now[1:].tobytes() == before[1:].tobytes()
            assert all(getattr(modes[k], a) is getattr(modes[k - 1], a) for a in ARRAYS)
