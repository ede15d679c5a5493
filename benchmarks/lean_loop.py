"""Benchmark: the direct runner's loop against a lean hand-written Pinocchio loop of the same run.

Run from the repository root (about half a minute)::

    .venv/bin/python benchmarks/lean_loop.py [--repeat 3] [--scenario serial_nominal]

The lean loop is the least a 1 kHz computed-torque simulation of the scenario's 4R arm can do in
Python with Pinocchio: per step the 4-5-6 reference of every joint (numpy), one RNEA for the
computed torque (exact model, PD on the error), and one RK4 step of the plant with four ABA calls;
no supervisor, planner, log or bookkeeping. It runs as many steps as the scenario. The direct runner
runs the scenario with its MCAP log into a temporary directory (``direct_runner.simulate``); both in
this one process, alternately, ``--repeat`` times; the best of each is compared. Target (issue 13):
direct runner with log <= 2x the lean loop. ``uptime`` is printed beside the numbers.

What is counted for the direct runner: its wall time from the loop's start until the log is closed
(``SimulationArrays.log_closed_s``: the loop, the summary's inputs attached to the log, and the wait
for the log's writer process to finish the file), as the lean loop's excludes building its model; the
whole ``simulate`` call (building the cores, opening the log) is printed beside it. Its CPU time is
``time.process_time`` around ``simulate`` plus the CPU of the writer process it forked and reaped
(``resource.getrusage(RUSAGE_CHILDREN)`` before and after); on a machine shared with other work the
CPU ratio moves less with the load than the wall times do.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from ft_bringup import direct_runner
from ft_robot_models.robots import serial_dynamics
from ft_scenario.model import Scenario
from ft_scenario.scenario import load_scenario


def lean_loop(scenario: Scenario) -> float:
    """Wall time [s] of the lean loop for the scenario's steps (``lean_loop.cpu_s``: its CPU time)."""
    dyn = serial_dynamics(scenario.robot)
    model, data = dyn.model, dyn.model.createData()
    dt = scenario.run.dt_s
    steps = scenario.num_steps
    q0 = np.deg2rad(scenario.trajectory.start_deg)
    q1 = np.deg2rad(scenario.trajectory.end_deg)
    duration = scenario.trajectory.duration_s
    kp, kv = 74.0, 15.0
    q, v = q0.copy(), np.zeros_like(q0)
    rnea, aba = pin.rnea, pin.aba
    t_start, cpu_start = time.perf_counter(), time.process_time()
    for k in range(steps):
        s = min(k * dt / duration, 1.0)
        p = s ** 4 * (35 - 84 * s + 70 * s * s - 20 * s ** 3)
        pd = 140 * s ** 3 * (1 - s) ** 3 / duration
        pdd = 420 * s ** 2 * (1 - s) ** 2 * (1 - 2 * s) / duration ** 2
        dq = q1 - q0
        qr, vr, ar = q0 + p * dq, pd * dq, pdd * dq
        tau = rnea(model, data, q, v, ar + kv * (vr - v) + kp * (qr - q)).copy()
        a1 = aba(model, data, q, v, tau).copy()
        a2 = aba(model, data, q + 0.5 * dt * v, v + 0.5 * dt * a1, tau).copy()
        a3 = aba(model, data, q + 0.5 * dt * (v + 0.5 * dt * a1), v + 0.5 * dt * a2, tau).copy()
        a4 = aba(model, data, q + dt * (v + 0.5 * dt * a2), v + dt * a3, tau).copy()
        q = q + dt * v + dt * dt / 6.0 * (a1 + a2 + a3)
        v = v + dt / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
    wall = time.perf_counter() - t_start
    lean_loop.cpu_s = time.process_time() - cpu_start
    if not np.all(np.isfinite(q)) or np.max(np.abs(q - q1)) > 1e-2:
        raise RuntimeError(f"lean loop did not track: final q {q}, target {q1}")
    return wall


def children_cpu_s() -> float:
    """User + system CPU time [s] of this process's reaped children (the log's writer processes)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="serial_nominal")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    scenario = load_scenario(args.scenario)
    if scenario.robot.kind != "serial":
        raise SystemExit("lean_loop: the lean loop is written for the serial arm")
    print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    lean, direct, call, lean_cpu, direct_cpu = [], [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            lean.append(lean_loop(scenario))
            lean_cpu.append(lean_loop.cpu_s)
            cpu, children, t0 = time.process_time(), children_cpu_s(), time.perf_counter()
            arrays = direct_runner.simulate(scenario, Path(tmp) / f"run{i}.mcap")
            call.append(time.perf_counter() - t0)
            direct_cpu.append(time.process_time() - cpu + children_cpu_s() - children)
            direct.append(arrays.log_closed_s)
            print(f"run {i + 1}: lean loop {lean[-1]:.3f} s (CPU {lean_cpu[-1]:.3f} s), direct runner with log "
                  f"{direct[-1]:.3f} s to the log closed (loop {arrays.wall_time_s:.3f} s, whole call "
                  f"{call[-1]:.3f} s; CPU {direct_cpu[-1]:.3f} s, of which its log writer "
                  f"{arrays.log_writer_cpu_s:.3f} s)")
    ratio = min(direct) / min(lean)
    verdict = "met" if ratio <= 2.0 else "NOT met"
    steps = scenario.num_steps
    print(f"{args.scenario}, {steps} steps: best lean {min(lean):.3f} s ({1e6 * min(lean) / steps:.0f} us/step), "
          f"best direct with log {min(direct):.3f} s ({1e6 * min(direct) / steps:.0f} us/step); "
          f"ratio {ratio:.2f}, target <= 2: {verdict}; whole call {min(call) / min(lean):.2f}; CPU time ratio "
          f"{min(direct_cpu) / min(lean_cpu):.2f} (best lean {min(lean_cpu):.3f} s, best direct with log "
          f"{min(direct_cpu):.3f} s)")
    print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    return 0


if __name__ == "__main__":
    sys.exit(main())
