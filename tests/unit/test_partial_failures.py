"""Partial actuator failures are compensated, not diverging (issue 14, item 2)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ft_bringup.cli import main
from ft_bringup.run_record import load_run
from ft_controller.partial_compensation import compensate, distribution_weights
from ft_msgs_py.codes import Strategy
from ft_msgs_py.layouts import SupervisorOutput
from ft_supervisor.partial_failures import PartialFailurePolicy


def test_the_readme_partial_example_no_longer_diverges(tmp_path):
    """``ft run serial_paper_gain1 --set faults.0.kind=partial --set faults.0.effectiveness=0.5``
    reached commanded torques of 2.6e37 N m. Now: detected (the 200 ms oracle), compensated (command /
    0.5), back onto the path through the recovery stages, and the summary lists the partial failure."""
    code = main(["run", "serial_paper_gain1", "--out", str(tmp_path), "--set", "faults.0.kind=partial",
                 "--set", "faults.0.effectiveness=0.5", "--no-figures", "--quiet"])
    assert code == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    (failure,) = s["failures"]
    assert failure["joint"] == "phi3" and failure["kind"] == "partial"
    assert failure["effectiveness_estimated"] == pytest.approx(0.5)
    assert failure["recovery_end"] is not None and failure["isolation_correct"] is True
    assert s["success"] is True and s["safe_stop"] is None
    rec = load_run(tmp_path / "run.mcap")
    assert np.all(np.isfinite(rec.command)) and float(np.abs(rec.command).max()) < 500.0
    phi3 = rec.scenario.robot.joint_names.index("phi3")
    late = rec.time_s > 5.0
    # the delivered torque is half the command: the controller asks twice what it wants delivered
    assert np.allclose(rec.effort[1:][late[1:], phi3], 0.5 * rec.command[:-1][late[1:], phi3])


def test_compensation_scales_within_the_torque_limit_and_redistributes():
    eff = np.array([1.0, 0.5, 0.0, 0.25])
    tau = np.array([10.0, 10.0, 10.0, -10.0])
    out = compensate(tau, eff, np.array([100.0, 15.0, 100.0, 100.0]))
    assert out.tolist() == [10.0, 15.0, 10.0, -40.0]  # 20 clipped to 15; a failed one is the caller's (0)
    assert compensate(tau, np.ones(4), None) is tau
    assert distribution_weights(eff).tolist() == [1.0, 2.0, 0.0, 4.0]


def test_a_compensation_at_the_torque_limit_becomes_a_full_failure():
    policy = PartialFailurePolicy(2, 0.3, np.array([50.0, 50.0]), saturation_steps=3)
    assert policy.compensable(0.3) and not policy.compensable(0.29)
    mode = SupervisorOutput.initial(2, Strategy.FAILURE_POINT)
    mode.weights[:] = [1.0, 0.4]
    at_limit = np.array([50.0, -50.0])
    assert policy.escalations(mode, at_limit, 10) == []
    assert policy.escalations(mode, at_limit, 11) == []
    (det,) = policy.escalations(mode, at_limit, 12)
    assert det.joint == 1 and det.kind == "full"
