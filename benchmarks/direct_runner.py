"""Benchmark of the direct runner: wall time per step, with and without the MCAP log, and where it goes.

Run from the repository root (about a minute on a loaded 2-core machine)::

    .venv/bin/python benchmarks/direct_runner.py                 # every case, best of 3
    .venv/bin/python benchmarks/direct_runner.py --repeat 5 --case serial_paper_gain1+latency

Cases: ``serial_nominal`` and ``serial_paper_gain1``, each with the shipped settings and with
``detection.latency_s=0.02`` (suffix ``+latency``). Each case runs through
``ft_bringup.direct_runner.simulate`` without a log and with one (into a temporary directory), ``--repeat``
times; the table shows the best (lowest) ``wall_time_s`` of the runs, the step count and microseconds per
step. Those runs are not instrumented.

The breakdown runs the same case again with ``perf_counter`` timers wrapped around the cores' methods
(here, not in the runner): plant = simulator ``sample``/``truth``/``ee_pose``/``step``/``pop_events``,
controller = ``compute``, supervisor = ``update``/``diagnostics_due``/``pop_events``, planner =
``desired``, logging = ``StepWriter.write_step``/``write_initial_desired``, the diagnostics message and the
log's ``close``; other = the rest of the loop (arrays, loop overhead, timers). The breakdown of the
fastest of ``--repeat`` instrumented runs is shown; the timers add about 1 us per call.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ft_bringup import direct_runner, run_log
from ft_msgs_py import convert
from ft_scenario.scenario import load_scenario

LATENCY = ["detection.latency_s=0.02"]
CASES: dict[str, tuple[str, list[str]]] = {
    "serial_nominal": ("serial_nominal", []),
    "serial_nominal+latency": ("serial_nominal", LATENCY),
    "serial_paper_gain1": ("serial_paper_gain1", []),
    "serial_paper_gain1+latency": ("serial_paper_gain1", LATENCY),
}
PARTS = ("plant", "controller", "supervisor", "planner", "logging")
TIMED_METHODS = {
    "build_simulator_core": ("plant", ("sample", "truth", "ee_pose", "step", "pop_events")),
    "build_controller_core": ("controller", ("compute",)),
    "build_supervisor_core": ("supervisor", ("update", "diagnostics_due", "pop_events")),
    "build_planner_core": ("planner", ("desired",)),
}


def _timed(fn: Callable[..., Any], totals: dict[str, float], part: str) -> Callable[..., Any]:
    def call(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            totals[part] += time.perf_counter() - t0

    return call


@contextmanager
def instrumented(totals: dict[str, float]) -> Iterator[None]:
    """Wrap the cores built by the direct runner, its log writer and the diagnostics builder in timers."""
    saved: list[tuple[Any, str, Any]] = []

    def patch(owner: Any, name: str, value: Any) -> None:
        saved.append((owner, name, getattr(owner, name)))
        setattr(owner, name, value)

    def timed_factory(factory: Callable[..., Any], part: str, methods: tuple[str, ...]) -> Callable[..., Any]:
        def build(scenario: Any) -> Any:
            core = factory(scenario)
            for method in methods:
                setattr(core, method, _timed(getattr(core, method), totals, part))
            return core

        return build

    def timed_open(path: Any, scenario: Any) -> Any:
        writer = open_log(path, scenario)
        writer.close = _timed(writer.close, totals, "logging")
        return writer

    open_log = direct_runner.open_run_log
    for factory_name, (part, methods) in TIMED_METHODS.items():
        patch(direct_runner, factory_name, timed_factory(getattr(direct_runner, factory_name), part, methods))
    patch(direct_runner, "open_run_log", timed_open)
    patch(convert, "diagnostics_msg", _timed(convert.diagnostics_msg, totals, "logging"))
    for method in ("write_step", "write_initial_desired"):
        patch(run_log.StepWriter, method, _timed(getattr(run_log.StepWriter, method), totals, "logging"))
    try:
        yield
    finally:
        for owner, name, value in reversed(saved):
            setattr(owner, name, value)


def run_once(scenario: Any, log_dir: Path | None) -> tuple[float, int]:
    """One ``simulate``; returns (wall_time_s, steps)."""
    path = None if log_dir is None else log_dir / "run.mcap"
    arrays = direct_runner.simulate(scenario, path)
    return arrays.wall_time_s, arrays.time_s.shape[0] - 1


def best_breakdown(scenario: Any, log_dir: Path | None, repeat: int) -> tuple[float, dict[str, float]]:
    best: tuple[float, dict[str, float]] | None = None
    for _ in range(repeat):
        totals = dict.fromkeys(PARTS, 0.0)
        with instrumented(totals):
            wall, _ = run_once(scenario, log_dir)
        if best is None or wall < best[0]:
            best = (wall, totals)
    assert best is not None
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per measurement; the best counts")
    parser.add_argument("--case", action="append", choices=sorted(CASES), help="case(s) to run (default all)")
    parser.add_argument("--no-breakdown", action="store_true", help="skip the instrumented runs")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error(f"--repeat: expected an int >= 1, got {args.repeat}")
    names = args.case or list(CASES)
    header = f"{'case':28s} {'log':>4s} {'steps':>6s} {'wall [s]':>9s} {'us/step':>8s}"
    if not args.no_breakdown:
        header += "  breakdown [us/step]: " + " ".join(f"{p:>10s}" for p in (*PARTS, "other"))
    print(header)
    with tempfile.TemporaryDirectory(prefix="ft_bench_") as tmp:
        for name in names:
            scenario_name, overrides = CASES[name]
            scenario = load_scenario(scenario_name, overrides)
            for with_log in (False, True):
                log_dir = Path(tmp) if with_log else None
                runs = [run_once(scenario, log_dir) for _ in range(args.repeat)]
                wall = min(w for w, _ in runs)
                steps = runs[0][1]
                line = f"{name:28s} {'yes' if with_log else 'no':>4s} {steps:6d} {wall:9.3f} {1e6 * wall / steps:8.1f}"
                if not args.no_breakdown:
                    iwall, totals = best_breakdown(scenario, log_dir, args.repeat)
                    other = iwall - sum(totals.values())
                    parts = [1e6 * totals[p] / steps for p in PARTS] + [1e6 * other / steps]
                    line += "                      " + " ".join(f"{v:10.1f}" for v in parts)
                print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
