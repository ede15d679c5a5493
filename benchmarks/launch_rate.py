"""Does ``ft launch`` hold real time? The node graph paced at 1 x real time, as ``ft launch`` runs it,
for a few seconds of sim time in each layout; prints the achieved steps per second.

Run from the repository root (about 20 s a layout and run)::

    .venv/bin/python benchmarks/launch_rate.py                           # composed (ft launch's default)
    .venv/bin/python benchmarks/launch_rate.py --processes composed separate --duration 5 --runs 2

Per run: steps / the simulator's lockstep loop wall time (graph/timing.json: from step 0 to the last
answer, start-up excluded), and the runner's own real-time line (``ft_bringup.rate_watch``: overruns =
0.5 s windows of sim time that took over 2 % longer than real time). The target is >= 990 steps/s at
dt = 1 ms. Prints ``uptime`` first and last: the machine is shared, and a loaded machine is slower.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from contextlib import redirect_stderr
from pathlib import Path

from ft_bringup.graph_runner import run_graph
from ft_scenario.scenario import load_scenario


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="serial_paper_gain1")
    parser.add_argument("--processes", nargs="+", default=["composed"], choices=["composed", "separate"])
    parser.add_argument("--duration", type=float, default=5.0, help="sim seconds per run (default 5)")
    parser.add_argument("--runs", type=int, default=1)
    args = parser.parse_args()
    print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(), flush=True)
    scenario = load_scenario(args.scenario, [f"run.duration_s={args.duration}"])
    dt = scenario.run.dt_s
    for layout in args.processes:
        for i in range(args.runs):
            with tempfile.TemporaryDirectory(prefix="ft_launch_rate_") as tmp:
                with open(Path(tmp) / "runner.err", "w+") as err, redirect_stderr(err):  # a real file: fileno
                    code = run_graph(scenario, tmp, processes=layout, rate=1.0, record=False, write_outputs=False)
                    err.seek(0)
                    lines = err.read().splitlines()
                timing = json.loads((Path(tmp) / "graph" / "timing.json").read_text())
            steps, wall = timing["steps"], timing["loop_wall_s"]
            watch = next((ln.split("real time: ", 1)[1] for ln in lines
                          if ": real time: " in ln), "n/a")
            print(f"{layout} run {i + 1}: exit {code}, {steps} steps in {wall:.3f} s = {steps / wall:.0f} steps/s "
                  f"(target {0.99 / dt:.0f}); {watch}", flush=True)
    print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
