"""Benchmark: what a whole ``ft run`` process costs beside its own simulation loop, and ``ft report``.

Run from the repository root (about half a minute)::

    .venv/bin/python benchmarks/run_overhead.py [--scenario serial_paper_gain1] [--repeat 3]

Each repeat starts ``.venv/bin/ft run SCENARIO --no-figures --quiet`` as a fresh process and times it
from outside (wall clock, start to exit); the loop's own time is the ``wall_time_s`` the run wrote into
its summary.json. Target (issue 13): process <= loop + 1 s. One run first warms the fault-free twin's
disk cache (a temporary ``FT_TWIN_CACHE``; that cold run is printed too: it simulates the twin). Then
``ft report`` of the last log is timed the same way, and its summary compared with the run's.
The machine's ``uptime`` is printed beside the numbers: on a shared machine they move with the load.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

FT = str(Path(sys.executable).with_name("ft"))


def _timed(cmd: list[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="serial_paper_gain1")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "FT_TWIN_CACHE": str(Path(tmp) / "twins")}
        out = Path(tmp) / "run"
        run = [FT, "run", args.scenario, "--no-figures", "--quiet", "--out", str(out)]
        cold = _timed(run, env)
        cold_loop = json.loads((out / "summary.json").read_text())["wall_time_s"]
        print(f"cold twin cache: process {cold:.2f} s, loop {cold_loop:.2f} s (the twin is simulated once)")
        rows = []
        for _ in range(args.repeat):
            proc = _timed(run, env)
            loop = json.loads((out / "summary.json").read_text())["wall_time_s"]
            rows.append((proc, loop))
            print(f"ft run {args.scenario} --no-figures: process {proc:.2f} s, in-loop {loop:.2f} s, "
                  f"overhead {proc - loop:.2f} s")
        over = statistics.median(p - loop for p, loop in rows)
        verdict = "met" if over <= 1.0 else "NOT met"
        print(f"median overhead {over:.2f} s; target process <= in-loop + 1 s: {verdict}")
        report = _timed([FT, "report", str(out / "run.mcap"), "--out", str(Path(tmp) / "again"), "--no-figures"],
                        env)
        same = json.loads((out / "summary.json").read_text()) == json.loads(
            (Path(tmp) / "again" / "summary.json").read_text())
        print(f"ft report of the log: process {report:.2f} s, summary equal to the run's: {same}")
    print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    return 0


if __name__ == "__main__":
    sys.exit(main())
