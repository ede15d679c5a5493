"""False alarms of the momentum detector (issue 11): every shipped fault-free scenario x both model-error
levels x ``--seeds`` encoder-noise seeds, each the whole run. Prints a table and the closest approach of
the alarm statistics to their bounds.

Per run: detections (a false alarm each: there is no failure), alarms opened (a residual beyond its bound
that the isolation dismissed), and the largest ratio of an alarm statistic to its bound over the run
(|r_a| / b and |M_c^-1 r_a| / b_white, docs/DECISIONS.md): below 1 no alarm opened. The noise and model
errors are those of ``benchmarks/detection.py`` (a 20-bit encoder and 1e-3 rad/s velocity noise;
1 % and 5 % CoM / 10 % inertia). Runs go to ``--jobs`` worker processes.

Usage: ``.venv/bin/python benchmarks/false_alarms.py [--seeds 100] [--jobs 2] [--duration S]``
(the issue's check is the default: 100 seeds; the unit suite runs a short version,
tests/unit/test_momentum_false_alarms.py).
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from detection import ERRORS, NOISY, Loop  # noqa: E402

from ft_scenario.scenario import load_scenario, shipped_scenarios  # noqa: E402


@dataclass
class RunResult:
    scenario: str
    error: str
    seed: int
    detections: int
    alarms: int
    max_ratio: float
    wall_s: float


def fault_free_scenarios() -> list[str]:
    """The shipped scenarios without a failure."""
    return [name for name in shipped_scenarios() if not load_scenario(name).faults]


def run_one(name: str, error: str, seed: int, duration_s: float | None = None,
            extra: tuple[str, ...] = ()) -> RunResult:
    """One fault-free run with the momentum detector, encoder noise of ``seed`` and model error ``error``."""
    t0 = time.perf_counter()
    overrides = ["detection.method=momentum", *ERRORS[error], *NOISY, f"sensors.seed={seed}", *extra]
    if duration_s is not None:
        overrides.append(f"run.duration_s={duration_s}")
    loop = Loop(load_scenario(name, overrides))
    obs = loop.sup.detector.obs
    worst = 0.0
    for _ in range(loop.sim.num_steps + 1):
        loop.step()
        if obs.bound.size and obs.terms is not None:
            ratio = obs.alarm_ratio()
            worst = max(worst, ratio)
    alarms = sum(1 for e in loop.sup.pop_events() if e["event"] == "RESIDUAL_ALARM")
    return RunResult(name, error, seed, len(loop.sup.detections), alarms, worst, time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=100, help="noise seeds per scenario and error level (default 100)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--duration", type=float, default=None, help="run.duration_s of every run [s]")
    ap.add_argument("--scenarios", default=None, help="comma-separated (default: every shipped fault-free one)")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="an override of every run")
    args = ap.parse_args(argv)
    names = args.scenarios.split(",") if args.scenarios else fault_free_scenarios()
    jobs = [(n, e, s) for n in names for e in ERRORS for s in range(args.seeds)]
    t0 = time.perf_counter()
    results: list[RunResult] = []
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        futures = [pool.submit(run_one, n, e, s, args.duration, tuple(args.set)) for n, e, s in jobs]
        for i, f in enumerate(futures, 1):
            r = f.result()
            results.append(r)
            print(f"  [{i}/{len(jobs)}] {r.scenario} {r.error} seed {r.seed}: {r.detections} detection(s), "
                  f"{r.alarms} alarm(s), max ratio {r.max_ratio:.3f} ({r.wall_s:.0f} s)", file=sys.stderr, flush=True)
    print(f"\n{len(results)} fault-free runs, encoder noise, {args.seeds} seeds each\n")
    print("| scenario | model error | runs | false alarms (detections) | alarms opened and dismissed | "
          "max alarm ratio (worst run) | median of the runs' max ratio |")
    print("|---|---|---|---|---|---|---|")
    for n in names:
        for e in ERRORS:
            sel = [r for r in results if (r.scenario, r.error) == (n, e)]
            ratios = [r.max_ratio for r in sel]
            print(f"| {n} | {e} | {len(sel)} | {sum(r.detections for r in sel)} | {sum(r.alarms for r in sel)} | "
                  f"{max(ratios):.3f} | {float(np.median(ratios)):.3f} |")
    print(f"wall {time.perf_counter() - t0:.0f} s with {args.jobs} job(s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
