"""The detectability criterion of the detection targets (ft_supervisor.detectability): a held loss whose
margin stays under 1 never opens the first-order alarm, one with margin well over 1 does; and the margin
is the detector's own bound, in N m and in the metric M_c^-1. The criterion is the first-order test's
bound, so these runs switch the ramp test off (it may find a loss of margin < 1: docs/DECISIONS.md)."""

from __future__ import annotations

import numpy as np
import pytest
from lockstep_by_hand import steps_by_hand

from ft_scenario.scenario import load_scenario
from ft_supervisor.detectability import loss_margin, lost_generalized_torque

SERIAL = ["detection.method=momentum", "controller.model_error.inertia=0.01", "controller.model_error.com=0.01",
          "detection.ramp_test=never"]
K0, AFTER = 1000, 150  # the offset's onset step and the steps watched after it


def _margins_and_alarms(scale: float) -> tuple[list[float], list[dict]]:
    """A torque offset on phi2 sized to ``scale`` x the margin of a unit loss at the onset; the margin of
    that loss at every step after the onset and the detector's alarm events."""
    s = load_scenario("serial_nominal", SERIAL)
    unit = None
    for k, _, _, sup in steps_by_hand(s, K0):
        if k == K0 - 1:
            unit = loss_margin(sup.detector.obs, 1, 1.0)
    size = scale / unit
    offset = np.array([0.0, size, 0.0, 0.0])
    margins, events = [], []
    for k, _, _, sup in steps_by_hand(s, K0 + AFTER, offset, K0):
        if k >= K0:
            margins.append(loss_margin(sup.detector.obs, 1, size))
        events += [e for e in sup.pop_events() if e["event"] == "RESIDUAL_ALARM"]
    return margins, events


@pytest.mark.parametrize("scale", [0.6, 0.9])
def test_a_held_loss_under_the_bound_opens_no_alarm(scale):
    margins, events = _margins_and_alarms(scale)
    assert max(margins) < 1.0  # the loss stays one the declared uncertainty explains
    assert not events


def test_a_held_loss_beyond_the_bound_opens_the_alarm():
    margins, events = _margins_and_alarms(2.0)
    assert min(margins[:20]) > 1.2
    assert events and K0 < events[0]["step"] <= K0 + 40  # r reaches F (1 - 1/2) after ln 2 / K = 7 ms


def test_the_margin_is_the_largest_ratio_to_the_bounds_in_both_metrics():
    s = load_scenario("parallel_nominal", ["detection.method=momentum"])
    *_, (_, _, _, sup) = steps_by_hand(s, 300)
    obs = sup.detector.obs
    f = lost_generalized_torque(obs, 2, 1.5)
    assert f.shape == (2,) and np.allclose(f, obs.terms.s_t[:, 2] * 1.5)
    white = np.linalg.solve(obs.terms.mass, f)
    expected = max(np.max(np.abs(f) / obs.bound), np.max(np.abs(white) / obs.bound_white))
    assert loss_margin(obs, 2, 1.5) == pytest.approx(expected, rel=1e-12)
    assert loss_margin(obs, 2, -3.0) == pytest.approx(2.0 * expected, rel=1e-12)  # |F|, linear in the loss
