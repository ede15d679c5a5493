"""Benchmark: memory of a 10,000-point campaign (client, scheduler, nannies and workers), and the
campaign throughput of 10 s scenarios.

Run from the repository root::

    .venv/bin/python benchmarks/campaign_memory.py [--points 10000] [--workers 2]
    .venv/bin/python benchmarks/campaign_memory.py --throughput [--points 100]

Memory (default): a generated spec of ``--points`` Monte Carlo samples of the serial arm's model error,
each a 10 ms run (so the 10,000 points take minutes, not hours: the memory of a campaign is the
scheduler's and the client's bookkeeping per point, plus the workers, not the length of each run),
through ``ft campaign`` on a LocalCluster. ``ft campaign`` prints the peak resident memory of the whole
process tree, sampled every 2 s; target (issue 13): under 2 GiB in all.

``--throughput``: ``--points`` runs of the shipped ``serial_paper_gain1`` (10.8 s each, no per-run log)
with the failure onset spread over the path; ``ft campaign`` prints runs/hour; target >= 5,000 on 2
cores. Both print ``uptime``: with other work on the machine the numbers are lower than its own.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

FT = str(Path(sys.executable).with_name("ft"))

MEMORY_SPEC = """name: memory_{points}
base: serial_paper_gain1
set: [run.duration_s=0.01, faults.0.time_s=0.005]
samples:
  count: {points}
  seed: 1
  fields:
    controller.model_error.com: {{uniform: [-0.05, 0.05]}}
"""

THROUGHPUT_SPEC = """name: throughput_{points}
base: serial_paper_gain1
axes:
  faults.0.time_s: {{start: 0.1, stop: {stop}, step: {step}}}
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=None)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--throughput", action="store_true")
    args = ap.parse_args()
    points = args.points or (100 if args.throughput else 10_000)
    if args.throughput:
        step = round(9.5 / points, 6)
        text = THROUGHPUT_SPEC.format(points=points, stop=round(0.1 + step * (points - 1), 6), step=step)
    else:
        text = MEMORY_SPEC.format(points=points)
    print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(), flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "spec.yaml"
        spec.write_text(text)
        env = {**os.environ, "FT_TWIN_CACHE": str(Path(tmp) / "twins")}
        code = subprocess.run([FT, "campaign", str(spec), "--out", str(Path(tmp) / "out"), "--workers",
                               str(args.workers), "--no-figures"], env=env).returncode
    print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    return code


if __name__ == "__main__":
    sys.exit(main())
