"""The direct runner's lockstep written out by hand over the four cores, for tests that look inside the
supervisor step by step (imported by the unit tests as a plain module)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from ft_controller.controller_core import build_controller_core
from ft_sim.simulator_core import build_simulator_core
from ft_supervisor.planner_core import build_planner_core
from ft_supervisor.supervisor_core import build_supervisor_core


def steps_by_hand(scenario: Any, steps: int, offset: np.ndarray | None = None,
                  offset_from: int = 0, with_truth: bool = False) -> Iterator[tuple[int, Any, np.ndarray, Any]]:
    """Yields (k, sample k, command of step k - 1, supervisor) after the supervisor's update of step k
    (its mode of step k is ``supervisor.mode``). ``offset`` [N m] is added to the torque the plant gets
    (not to the command the supervisor sees) from step ``offset_from`` on; ``with_truth``: the
    supervisor is handed the simulator's fault truth, as the direct runner does for ``latency``."""
    sim, ctl = build_simulator_core(scenario), build_controller_core(scenario)
    sup, plan = build_supervisor_core(scenario), build_planner_core(scenario)
    mode_prev = sup.initial_mode()
    sample = sim.sample()
    desired = plan.desired(0, sample, mode_prev)
    cmd_prev = np.zeros(sim.n)
    for k in range(steps):
        if k > 0:
            sample = sim.sample()
        truth = sim.truth() if with_truth else None
        cmd = ctl.compute(sample, desired, mode_prev)
        mode = sup.update(sample, truth, cmd_prev)
        yield k, sample, cmd_prev, sup
        desired_next = plan.desired(k + 1, sample, mode_prev)
        applied = cmd if offset is None or k < offset_from else cmd + offset
        sim.step(applied, mode_prev)
        mode_prev, desired, cmd_prev = mode, desired_next, cmd
