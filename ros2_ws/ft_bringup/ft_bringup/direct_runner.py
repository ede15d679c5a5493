"""The direct runner: the four cores stepped in one loop in one process, no middleware.

The loop is the lockstep of docs/ARCHITECTURE.md, step for step what the graph does, so both runners
give the same numbers. ``run_direct`` writes ``run.mcap`` (the same topics the graph records);
``simulate`` runs without a log and returns the arrays (the no-failure twin of a report uses it).
"""

from __future__ import annotations

import gc
import sys
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ft_bringup.run_log import StepWriter, open_run_log
from ft_controller.controller_core import build_controller_core
from ft_msgs_py import convert
from ft_msgs_py.topics import DIAGNOSTICS_PERIOD_STEPS
from ft_sim.simulator_core import build_simulator_core
from ft_supervisor.planner_core import build_planner_core
from ft_supervisor.supervisor_core import build_supervisor_core, health_from_mode

Progress = Callable[[int, int, str], None]


@dataclass
class SimulationArrays:
    """Per-step arrays of a run: time [s], measured position [rad], applied effort [N m] (of the
    interval before each step), command [N m], true end-effector pose."""

    time_s: np.ndarray
    position: np.ndarray
    effort: np.ndarray
    command: np.ndarray
    ee_pose: np.ndarray
    wall_time_s: float
    safe_stop_reason: str


def simulate(scenario: Mapping[str, Any], log_path: str | Path | None = None,
             progress: Progress | None = None) -> SimulationArrays:
    """Run the scenario; write the MCAP log to ``log_path`` if given."""
    sim = build_simulator_core(scenario)
    ctl = build_controller_core(scenario)
    sup = build_supervisor_core(scenario)
    plan = build_planner_core(scenario)
    n, steps, dt = sim.n, sim.num_steps, sim.dt_s
    names = sim.joint_names
    out_t = np.arange(steps + 1) * dt
    out_q = np.zeros((steps + 1, n))
    out_e = np.zeros((steps + 1, n))
    out_c = np.zeros((steps + 1, n))
    out_x = np.zeros((steps + 1, 3))
    writer = open_run_log(log_path, scenario) if log_path is not None else None
    if writer is not None and threading.current_thread() is threading.main_thread():
        # Ctrl-C / SIGTERM inside an MCAP write would finalise a half-written chunk: the writer holds the
        # signal until the message is stored, closes the file, then raises KeyboardInterrupt / SystemExit.
        writer.finalize_on_signals()
    step_writer = StepWriter(writer, names, dt) if writer is not None else None
    # the loop's garbage collections need not rescan what existed before the run (a sweep's or the
    # paper run's earlier results and figures made them up to 15 % slower, measured)
    gc.freeze()
    t_start = time.perf_counter()
    try:
        mode_prev = sup.initial_mode()
        sample = sim.sample()
        desired = plan.desired(0, sample, mode_prev)
        if step_writer is not None:
            step_writer.write_initial_desired(desired)
        cmd_prev = np.zeros(n)
        report_every = max(1, steps // 10)
        for k in range(steps + 1):
            if k > 0:  # step 0's sample is the one the planner's desired 0 came from (one sensor draw a step)
                sample = sim.sample()
            truth = sim.truth()
            cmd = ctl.compute(sample, desired, mode_prev)
            mode = sup.update(sample, truth, cmd_prev)
            desired_next = plan.desired(k + 1, sample, mode_prev)
            ee = sim.ee_pose()
            out_q[k], out_e[k], out_c[k], out_x[k] = sample.position, sample.effort, cmd, ee
            if step_writer is not None:
                events = sim.pop_events() + sup.pop_events()
                diag = None
                if sup.diagnostics_due(mode, DIAGNOSTICS_PERIOD_STEPS):
                    diag = convert.diagnostics_msg(k * step_writer.dt_ns, names, health_from_mode(mode),
                                                   mode.stage, values=sup.diagnostics_values(mode, sample))
                step_writer.write_step(sample, truth, ee, cmd, mode, desired_next, events, diag)
            if k == steps:
                break
            sim.step(cmd, mode_prev)
            mode_prev, desired, cmd_prev = mode, desired_next, cmd
            if progress is not None and k % report_every == 0:
                progress(k, steps, mode.stage.name)
        wall = time.perf_counter() - t_start
        if step_writer is not None:
            step_writer.write_event(convert.run_end_event(steps, dt, "direct", wall))
    finally:
        gc.unfreeze()
        if writer is not None:
            writer.close()
    return SimulationArrays(out_t, out_q, out_e, out_c, out_x, wall, sim.safe_stop_reason)


def stderr_progress(label: str) -> Progress:
    """Progress on stderr: one updating line on a terminal, a line per 10 % otherwise."""
    tty = sys.stderr.isatty()

    def show(k: int, steps: int, stage: str) -> None:
        text = f"{label}: {100 * k / steps:5.1f} %  step {k}/{steps}  stage {stage:<9}"
        if tty:
            print(f"\r{text}", end="", file=sys.stderr, flush=True)
            if k + max(1, steps // 10) > steps:
                print(file=sys.stderr)
        else:
            print(text, file=sys.stderr, flush=True)

    return show


def run_direct(scenario: Mapping[str, Any], out_dir: str | Path, progress: Progress | None = None) -> float:
    """Run into ``out_dir/run.mcap``; returns the loop's wall time [s]."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    arrays = simulate(scenario, out / "run.mcap", progress)
    return arrays.wall_time_s
