"""The simulator core's guard: a NaN (or a wrong-length) command never reaches the plant."""

from __future__ import annotations

import numpy as np
import pytest

from ft_msgs_py.codes import Strategy
from ft_msgs_py.layouts import SupervisorOutput
from ft_scenario.scenario import load_scenario
from ft_sim.simulator_core import build_simulator_core


@pytest.mark.parametrize("bad", [np.array([1.0, np.nan, 0.0, 0.0]), np.array([1.0, 2.0]),
                                 np.array([np.inf, 0.0, 0.0, 0.0])])
def test_invalid_command_brakes_and_holds_instead_of_integrating(bad):
    core = build_simulator_core(load_scenario("serial_nominal"))
    mode = SupervisorOutput.initial(core.n, Strategy.FAILURE_POINT)
    core.step(np.array([40.0, 25.0, 12.0, 3.0]), mode)  # a sane step first: the arm moves
    q_before = core.plant.q.copy()
    core.step(bad, mode)
    events = [e["event"] for e in core.pop_events()]
    assert "INVALID_COMMAND" in events and "SAFE_STOP" in events
    assert core.safe_stopped
    for _ in range(5):
        core.step(np.array([1e3, 1e3, 1e3, 1e3]), mode)  # nothing moves the held arm any more
    sample = core.sample()
    assert np.array_equal(sample.position, q_before)
    assert np.all(sample.velocity == 0.0) and np.all(sample.effort == 0.0)
    assert sample.step == 7
