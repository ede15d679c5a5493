"""The direct runner: the four cores stepped in one loop in one process, no middleware.

The loop is the lockstep of docs/ARCHITECTURE.md, step for step what the graph does, so both runners
give the same numbers. ``run_direct`` writes ``run.mcap`` (the same topics the graph records);
``simulate`` returns the run's arrays, with or without a log; ``SimulationArrays.record`` makes them
the ``RunRecord`` that summary and figures are computed from, so a run never reads its own log back.
"""

from __future__ import annotations

import gc
import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ft_bringup.log_feed import LogFeed, open_log, shared_zeros, writer_process_possible
from ft_bringup.run_log import StepRows, StepWriter, open_run_log
from ft_bringup.run_record import RunRecord
from ft_bringup.summary_inputs import SummaryInputs, log_summary_inputs
from ft_controller.controller_core import build_controller_core
from ft_msgs_py import convert
from ft_msgs_py.layouts import desired_layout, supervisor_layout
from ft_msgs_py.topics import DIAGNOSTICS_PERIOD_STEPS
from ft_scenario.model import Scenario
from ft_sim.arm_view import build_arm_view
from ft_sim.simulator_core import build_simulator_core
from ft_supervisor.planner_core import build_planner_core
from ft_supervisor.supervisor_core import build_supervisor_core, health_from_mode

Progress = Callable[[int, int, str], None]


@dataclass
class SimulationArrays:
    """Per-step arrays of a run: time [s], measured position [rad], applied effort [N m] (of the
    interval before each step), command [N m], true end-effector pose; measured velocity [rad/s], the
    supervisor's mode rows and the planner's desired rows of each step (the flat layouts of
    ``ft_msgs_py.layouts``), and every event as it reads back from the log (RUN_END last)."""

    time_s: np.ndarray
    position: np.ndarray
    effort: np.ndarray
    command: np.ndarray
    ee_pose: np.ndarray
    wall_time_s: float
    safe_stop_reason: str
    velocity: np.ndarray | None = None
    mode: np.ndarray | None = None
    desired: np.ndarray | None = None
    events: list[dict[str, Any]] | None = None
    summary_inputs: SummaryInputs | None = None  # what its log carries for the summary (with a log)
    log_closed_s: float | None = None  # with a log: wall time [s] from the loop's start to the log closed
    log_writer_cpu_s: float | None = None  # with a log: CPU time [s] of its writer process (0: none)

    def record(self, scenario: Scenario, log_path: str | Path | None = None) -> RunRecord:
        """The run as ``load_run`` reads it from its log (the same summary; ``test_fast_report``)."""
        run_end = self.events[-1] if self.events else {}
        return RunRecord(Path(log_path or ""), scenario, float(scenario.run.dt_s), self.time_s,
                         self.position, self.velocity, self.effort, self.command, self.ee_pose, self.mode,
                         self.desired, list(self.events or []), complete=True, run_info=run_end,
                         summary_inputs=self.summary_inputs)


def _as_logged(event: dict[str, Any]) -> dict[str, Any]:
    """An event as the log gives it back (``convert.event_msg`` is JSON with sorted keys)."""
    return json.loads(json.dumps(event, sort_keys=True))


def simulate(scenario: Scenario, log_path: str | Path | None = None,
             progress: Progress | None = None) -> SimulationArrays:
    """Run the scenario; write the MCAP log to ``log_path`` if given."""
    sim = build_simulator_core(scenario)
    ctl = build_controller_core(scenario)
    sup = build_supervisor_core(scenario)
    plan = build_planner_core(scenario)
    n, steps, dt = sim.n, sim.num_steps, sim.dt_s
    names = sim.joint_names
    writer = open_run_log(log_path, scenario) if log_path is not None else None
    # with a log, the rows its writer reads are in shared memory where the writer is a process of its own
    in_process = writer is None or not writer_process_possible()
    zeros = np.zeros if in_process else shared_zeros
    # the serial arm's true tip poses are computed in blocks from the true positions kept at each step
    # (``SimulatorCore.ee_poses``, the same numbers): by the log's writer for the steps it writes (each
    # step once), or all at the end without a log
    batch_ee = sim.has_ee_poses
    out_t = np.arange(steps + 1) * dt
    out_q = zeros((steps + 1, n))
    out_e = zeros((steps + 1, n))
    out_c = zeros((steps + 1, n))
    out_x = zeros((steps + 1, 3))
    out_v = zeros((steps + 1, n))
    out_m = zeros((steps + 1, supervisor_layout(n).size))
    out_d = zeros((steps + 1, desired_layout(n).size))
    out_h = zeros((steps + 1, n), dtype=int)
    out_p = zeros((steps + 1, n)) if batch_ee else None
    events_all: list[dict[str, Any]] = []

    def fill_ee(rows: np.ndarray) -> None:
        out_x[rows] = sim.ee_poses(out_p[rows])

    mode_prev = sup.initial_mode()
    log = None
    if writer is not None:
        rows = StepRows(out_q, out_v, out_e, out_h, out_x, out_c, out_m, out_d, fill_ee if batch_ee else None)
        log = open_log(LogFeed(StepWriter(writer, names, dt, rows), build_arm_view(scenario), mode_prev),
                       in_process)
    # the loop's garbage collections need not rescan what existed before the run (a sweep's or the
    # paper run's earlier results and figures made them up to 15 % slower, measured)
    gc.freeze()
    t_start = time.perf_counter()
    try:
        sample = sim.sample()
        desired = plan.desired(0, sample, mode_prev)
        out_d[0] = desired.to_list()
        cmd_prev = np.zeros(n)
        report_every = max(1, steps // 10)
        needs_truth = sup.needs_truth
        # what the log needs at a step beyond the rows (residuals only from a detector that has them)
        residuals = log is not None and sup.has_residual
        for k in range(steps + 1):
            if k > 0:  # step 0's sample is the one the planner's desired 0 came from (one sensor draw a step)
                sample = sim.sample()
            truth = sim.truth()
            cmd = ctl.compute(sample, desired, mode_prev)
            mode = sup.update(sample, truth if needs_truth else None, cmd_prev)
            desired_next = plan.desired(k + 1, sample, mode_prev)
            if not batch_ee:
                out_x[k] = sim.ee_pose()
            else:
                out_p[k] = sim.true_position()
            out_q[k], out_e[k], out_c[k] = sample.position, sample.effort, cmd
            out_v[k], out_h[k] = sample.velocity, truth.health
            if k > 0 and sup.mode_unchanged:  # the row before with this step
                out_m[k] = out_m[k - 1]
                out_m[k, 0] = k
            else:
                out_m[k] = mode.to_list()
            if k < steps:
                flat = desired_next.flat  # the planner's own flat row where it has one (the same values)
                out_d[k + 1] = desired_next.to_list() if flat is None else flat
            events = sim.pop_events() + sup.pop_events()
            if events:
                events_all.extend(_as_logged(e) for e in events)
            if log is not None:  # the rows of step k are complete: what the log needs beyond them
                diag = None
                if sup.diagnostics_due(mode, DIAGNOSTICS_PERIOD_STEPS):
                    diag = (health_from_mode(mode), mode.stage, sup.diagnostics_values(mode, sample))
                log.step(k, events, diag, sup.residual_row() if residuals else None,
                         desired_next.to_array() if k == steps else None)
            if k == steps:
                break
            sim.step(cmd, mode_prev)
            mode_prev, desired, cmd_prev = mode, desired_next, cmd
            if progress is not None and k % report_every == 0:
                progress(k, steps, mode.stage.name)
        if batch_ee and log is None:
            out_x[:] = sim.ee_poses(out_p)
        wall = time.perf_counter() - t_start
        run_end = convert.run_end_event(steps, dt, "direct", wall)
        events_all.append(_as_logged(run_end))
        if log is not None:
            log.write_event(run_end)
        result = SimulationArrays(out_t, out_q, out_e, out_c, out_x, wall, sim.safe_stop_reason, out_v, out_m,
                                  out_d, events_all)
        if log is not None:  # the log carries what its summary needs beyond its messages
            result.summary_inputs = log_summary_inputs(log, result.record(scenario, log_path))
    finally:
        gc.unfreeze()
        if log is not None:
            log.close()  # with a writer process: waits for it to finalise the file (and out_x)
    if log is not None:
        result.log_closed_s = time.perf_counter() - t_start
        result.log_writer_cpu_s = log.writer_cpu_s
    return result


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


def run_direct(scenario: Scenario, out_dir: str | Path, progress: Progress | None = None) -> float:
    """Run into ``out_dir/run.mcap``; returns the loop's wall time [s]."""
    return run_direct_arrays(scenario, out_dir, progress).wall_time_s


def run_direct_arrays(scenario: Scenario, out_dir: str | Path,
                      progress: Progress | None = None) -> SimulationArrays:
    """Run into ``out_dir/run.mcap``; returns the run's arrays (``SimulationArrays.record``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return simulate(scenario, out / "run.mcap", progress)
