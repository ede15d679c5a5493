"""The serial recovery grid: every joint fails at every onset, per strategy; a table of the outcomes.

Run from the repository root (the full grid is 152 cases x 3 strategies, about 20 to 40 minutes on a
loaded 2-core machine with ``--jobs 2``)::

    .venv/bin/python benchmarks/serial_recovery_grid.py --jobs 2 --json runs/grid.json
    .venv/bin/python benchmarks/serial_recovery_grid.py --joints phi3 --onsets 4.7 --latencies 0.2

Cases: ``serial_paper_gain1`` (gain set I, 1 % model error) with a full failure of each joint at each
onset (0.5 to 9.5 s every 0.5 s) and each detection latency (0.2 and 0.02 s). Strategies:

- ``paper``: the paper's scheme: brake, lock, recover to the failure point, follow the full pose;
- ``relaxed``: the same with ``recovery.task: auto`` (the position alone where the pose is infeasible);
- ``reposition``: ``recovery.strategy: reposition`` with ``recovery.task: auto``.

Each run goes through the direct runner (``simulate``, no log) and its summary is computed from the
run's own record by ``ft_bringup.summary.compute_summary`` (success: no safe stop, final EE error
<= 1 cm, RMS after the recovery <= 1 cm; the issue's stricter 5 mm RMS is shown as a second count). A
run the supervisor stops safely is unsuccessful whatever follows (the summary's definition), so it is
ended at that decision and its reason kept: the arm would only stand braked for the rest of the run.
A failure's reason comes from the supervisor's safe stop: out of reach (locked arm, or even with
repositioning), coupling too weak, torque limits, steering does not arrive; or, without a safe
stop, the tracking errors.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

STRATEGIES: dict[str, list[str]] = {
    "paper": ["recovery.task=pose", "recovery.strategy=failure_point"],
    "relaxed": ["recovery.task=auto", "recovery.strategy=failure_point"],
    "reposition": ["recovery.task=auto", "recovery.strategy=reposition"],
}
JOINTS = ("phi1", "phi2", "phi3", "phi4")
ONSETS = tuple(round(0.5 * i, 1) for i in range(1, 20))
LATENCIES = (0.2, 0.02)
STRICT_RMS_M = 0.005


def reason(summary: dict[str, Any]) -> str:
    """A short reason for an unsuccessful run."""
    stop = summary["safe_stop"]
    if stop:
        for key, short in (("out of reach even with repositioning", "out of reach even with repositioning"),
                           ("coupling too weak", "coupling too weak"),
                           ("torque limits", "torque limits"),
                           ("does not arrive", "steering does not arrive"),
                           ("steers one failed joint", "more than one failed joint"),
                           ("lets the inverse kinematics follow", "no lock angle with the margin passes the IK check")):
            if key in stop:
                return short
        if "near singular" in stop or "singular" in stop:
            return "singular on the path (locked arm)"
        if "not finite" in stop:
            return "the arm diverged during the drift"
        if stop.startswith("crash"):
            return stop[:80]
        if "unreachable" in stop:
            return "out of reach (locked arm)"
        return stop[:60]
    rms, final = summary["ee_rms_error_after_recovery_m"], summary["final_ee_error_m"]

    def fmt(x: float | None) -> str:
        return "n/a" if x is None else f"{1000 * x:.1f} mm"

    return f"tracking: rms {fmt(rms)}, final {fmt(final)}"


class SafeStop(Exception):
    """The supervisor stopped the arm: the run cannot succeed (its reason is the message)."""


def _stop_at_safe_stop() -> None:
    from ft_supervisor.supervisor_core import SupervisorCore  # noqa: PLC0415

    def safe_stop(self: Any, m: Any, k: int, reason: str) -> None:
        raise SafeStop(reason)

    SupervisorCore._safe_stop = safe_stop  # type: ignore[method-assign]


def run_case(case: tuple[str, str, float, float]) -> dict[str, Any]:
    """One run: (strategy, joint, onset [s], latency [s]) -> its outcome."""
    from ft_bringup.direct_runner import simulate  # noqa: PLC0415
    from ft_bringup.summary import compute_summary  # noqa: PLC0415
    from ft_scenario.scenario import load_scenario  # noqa: PLC0415

    _stop_at_safe_stop()
    strategy, joint, onset, latency = case
    overrides = [*STRATEGIES[strategy], f"faults.0.joint={joint}", f"faults.0.time_s={onset}",
                 f"detection.latency_s={latency}"]
    scenario = load_scenario("serial_paper_gain1", overrides)
    t0 = time.perf_counter()
    try:
        arrays = simulate(scenario)
    except Exception as exc:  # noqa: BLE001 -- a crash is an outcome of the grid, reported as such
        stop = str(exc) if isinstance(exc, SafeStop) else f"crash: {type(exc).__name__}: {exc}"
        return {"strategy": strategy, "joint": joint, "onset_s": onset, "latency_s": latency,
                "success": False, "reason": reason({"safe_stop": stop}), "safe_stop": stop,
                "rms_m": None, "final_m": None, "task": None, "reposition_s": None, "skipped_path_s": None,
                "coupling_min": None, "wall_s": round(time.perf_counter() - t0, 2)}
    s = compute_summary(arrays.record(scenario))
    rec = s["recovery"]["failures"][0] if s["recovery"]["failures"] else {}
    rep = rec.get("reposition") or {}
    return {"strategy": strategy, "joint": joint, "onset_s": onset, "latency_s": latency,
            "success": s["success"], "reason": "" if s["success"] else reason(s), "safe_stop": s["safe_stop"],
            "rms_m": s["ee_rms_error_after_recovery_m"], "final_m": s["final_ee_error_m"],
            "task": rec.get("task"), "reposition_s": rep.get("time_s_taken"),
            "skipped_path_s": rep.get("skipped_path_s"),
            "coupling_min": rep.get("coupling_min"), "wall_s": round(time.perf_counter() - t0, 2)}


def strict(r: dict[str, Any]) -> bool:
    return bool(r["success"] and r["rms_m"] is not None and r["rms_m"] <= STRICT_RMS_M)


def print_tables(results: list[dict[str, Any]], strategies: list[str]) -> None:
    by = {(r["strategy"], r["joint"], r["onset_s"], r["latency_s"]): r for r in results}
    for latency in sorted({r["latency_s"] for r in results}, reverse=True):
        cases = sorted({(r["joint"], r["onset_s"]) for r in results if r["latency_s"] == latency})
        print(f"\n### detection latency {latency * 1000:.0f} ms ({len(cases)} cases)\n")
        print("| joint | onset [s] | " + " | ".join(strategies) + " |")
        print("|---|---|" + "---|" * len(strategies))
        for joint, onset in cases:
            cells = []
            for st in strategies:
                r = by.get((st, joint, onset, latency))
                if r is None:
                    cells.append("")
                elif r["success"]:
                    extra = f", {r['task']}" if r["task"] and st != "paper" else ""
                    rep = f", steered {r['reposition_s']:g} s" if r["reposition_s"] else ""
                    if r.get("skipped_path_s"):
                        rep += f", rejoined {r['skipped_path_s']:g} s later"
                    cells.append(f"ok (rms {1000 * r['rms_m']:.1f} mm{extra}{rep})")
                else:
                    cells.append(r["reason"])
            print(f"| {joint} | {onset:g} | " + " | ".join(cells) + " |")
        print()
        for st in strategies:
            rs = [by[(st, j, o, latency)] for j, o in cases if (st, j, o, latency) in by]
            ok = sum(r["success"] for r in rs)
            skipped = sum(bool(r["success"] and r.get("skipped_path_s")) for r in rs)
            print(f"- {st}: {ok}/{len(rs)} succeed ({100 * ok / max(1, len(rs)):.0f} %), "
                  f"{sum(strict(r) for r in rs)} with RMS <= 5 mm, {skipped} of them rejoining the path later "
                  f"(part of the path skipped)")
        best = [any(by.get((st, j, o, latency), {}).get("success") for st in strategies) for j, o in cases]
        best_strict = [any(strict(by[(st, j, o, latency)]) for st in strategies if (st, j, o, latency) in by)
                       for j, o in cases]
        print(f"- best strategy: {sum(best)}/{len(cases)} ({100 * sum(best) / max(1, len(cases)):.0f} %), "
              f"{sum(best_strict)} with RMS <= 5 mm")
        reasons: dict[str, int] = {}
        for (j, o), b in zip(cases, best, strict=True):
            if not b:
                r = by.get((strategies[-1], j, o, latency))
                key = r["reason"] if r else "?"
                key = "tracking errors" if key.startswith("tracking") else key
                reasons[key] = reasons.get(key, 0) + 1
        if reasons:
            print("- cases no strategy recovers, by the last strategy's reason: "
                  + "; ".join(f"{k}: {v}" for k, v in sorted(reasons.items(), key=lambda kv: -kv[1])))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--joints", nargs="+", default=list(JOINTS))
    ap.add_argument("--onsets", nargs="+", type=float, default=list(ONSETS))
    ap.add_argument("--latencies", nargs="+", type=float, default=list(LATENCIES))
    ap.add_argument("--strategies", nargs="+", default=list(STRATEGIES), choices=list(STRATEGIES))
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--json", type=Path, help="write every run's outcome here (and, as they come, to "
                    "JSON.partial.jsonl)")
    ap.add_argument("--tables-from", type=Path, help="only print the tables of a saved --json or .partial.jsonl")
    args = ap.parse_args(argv)
    if args.tables_from:
        text = args.tables_from.read_text()
        saved = json.loads(text) if text.lstrip().startswith("[") else [json.loads(x) for x in text.splitlines() if x]
        print_tables(saved, [st for st in STRATEGIES if any(r["strategy"] == st for r in saved)])
        return 0
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.with_suffix(".partial.jsonl").write_text("")
    cases = [(st, j, o, lat) for lat in args.latencies for j in args.joints for o in args.onsets
             for st in args.strategies]
    t0 = time.perf_counter()
    results: list[dict[str, Any]] = []
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for i, r in enumerate(pool.map(run_case, cases, chunksize=1)):
            results.append(r)
            if args.json:
                with args.json.with_suffix(".partial.jsonl").open("a") as f:
                    f.write(json.dumps(r) + "\n")
            print(f"[{i + 1}/{len(cases)}] {r['strategy']} {r['joint']} {r['onset_s']:g} s "
                  f"{r['latency_s'] * 1000:.0f} ms: {'ok' if r['success'] else r['reason']}",
                  file=sys.stderr, flush=True)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=1))
    print_tables(results, args.strategies)
    print(f"\n{len(cases)} runs in {time.perf_counter() - t0:.0f} s wall ({args.jobs} jobs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
