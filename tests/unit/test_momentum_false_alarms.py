"""The short version of ``benchmarks/false_alarms.py`` (the full one: 100 noise seeds x every shipped
fault-free scenario x both model-error levels): one seed each, the first 2 s of the motion. No detection,
no alarm opened, and the alarm statistics stay below their bounds with a margin."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from false_alarms import ERRORS, fault_free_scenarios, run_one  # noqa: E402


def test_the_fault_free_scenarios_are_the_nominal_ones():
    assert fault_free_scenarios() == ["parallel_nominal", "serial_nominal"]


@pytest.mark.parametrize("error", list(ERRORS))
@pytest.mark.parametrize("name", ["serial_nominal", "parallel_nominal"])
def test_no_false_alarm_with_encoder_noise(name, error):
    r = run_one(name, error, seed=7, duration_s=2.0)
    assert r.detections == 0 and r.alarms == 0
    assert r.max_ratio < 0.95
