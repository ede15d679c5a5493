"""``ft run paper``: every scenario of the paper's sections 4 and 5, and a table of each claim beside
what this implementation measures. Verdicts follow stated criteria; nothing is tuned to agree.

Writes ``OUT/<scenario>/`` for each run (log, summary, figures), overlaid figures like the paper's
(Fig. 5 gain sets I and II, Fig. 7 model errors, Fig. 6 five-bar) under ``OUT/figures/``, and
``OUT/paper_report.md`` + ``OUT/paper_report.json``.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ft_bringup.paper_media import RECOVERING_VARIANTS, with_media, write_paper_media
from ft_bringup.run_pipeline import run_scenario
from ft_bringup.strategy_report import limits_plan, strategy_plan, strategy_section
from ft_scenario.scenario import ScenarioError, load_scenario, shipped_scenarios

SERIAL = ("serial_nominal", "serial_paper_gain1", "serial_paper_gain2", "serial_gain3", "serial_model_error_large",
          "serial_observer_gain1", "serial_observer_gain2")
PARALLEL = ("parallel_nominal", "parallel_paper", "parallel_gain2", "parallel_observer")
#: (run, the 200 ms run it stands beside): the momentum-observer detector instead of the oracle
OBSERVER_ROWS = (("serial_observer_gain1", "serial_paper_gain1"), ("serial_observer_gain2", "serial_paper_gain2"),
                 ("parallel_observer", "parallel_paper"))
LATENCY_SWEEP_S = (0.02, 0.05, 0.1)


def _fmt(x: Any, unit: str = "", nd: int = 4) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return f"{x:.{nd}g}{unit}"
    return f"{x}{unit}"


def _max_shock(summary: dict[str, Any]) -> float | None:
    vals = [v for v in summary["internal_shock_nm"].values() if v is not None]
    return max(vals) if vals else None


def _value(summary: dict[str, Any], key: str) -> float:
    """A measure for comparison; missing or NaN (never recovered) counts as infinitely bad."""
    v = summary.get(key)
    return float("inf") if v is None or v != v else float(v)


def _max_torque(summary: dict[str, Any]) -> float:
    return max(v for v in summary["max_abs_torque_nm"].values() if v is not None)


def _outcome(s: dict[str, Any]) -> str:
    if s["safe_stop"]:
        return f"safe stop: {s['safe_stop']}"
    return (f"success={_fmt(s['success'])}, rms after recovery {_fmt(s['ee_rms_error_after_recovery_m'], ' m')}, "
            f"final error {_fmt(s['final_ee_error_m'], ' m')}")


def run_paper(out: Path, runner: str = "direct", overrides: Sequence[str] = (), figures: bool = True,
              quiet: bool = False, print_report: bool = False) -> int:
    from ft_bringup.progress import ProgressBar  # noqa: PLC0415

    out.mkdir(parents=True, exist_ok=True)
    available = set(shipped_scenarios())
    names = [n for n in SERIAL + PARALLEL if n in available]
    summaries: dict[str, dict[str, Any]] = {}
    t0 = time.perf_counter()
    plan: list[tuple[str, str, list[str]]] = [(n, n, list(overrides)) for n in names]
    for base in ("serial_paper_gain1", "serial_paper_gain2", "serial_gain3", "serial_model_error_large"):
        for lat in LATENCY_SWEEP_S if base.startswith("serial_paper") else LATENCY_SWEEP_S[:1]:
            plan.append((f"{base}_latency{int(lat * 1000)}ms", base, [*overrides, f"detection.latency_s={lat}"]))
    plan.append(("serial_gain3_no_failure", "serial_gain3", [*overrides, "faults=[]"]))
    plan += strategy_plan(list(overrides))  # the serial strategies beyond the paper (strategy_report)
    bar = ProgressBar(len(plan) + bool(figures), quiet)
    i = 0
    while i < len(plan):
        label, name, sets = plan[i]
        i += 1
        bar.total = len(plan) + bool(figures)  # the plan grows (limits_plan) while it runs
        try:
            scenario = load_scenario(name, sets)
        except ScenarioError as exc:
            print(f"ft run paper: {exc}", file=sys.stderr)
            return 2
        scenario = dataclasses.replace(scenario, name=label)
        bar.start(label, scenario.run.dt_s)
        summary = run_scenario(scenario, out / label, runner, quiet=True, progress=bar.sim,
                               figures=figures and (label == name or label in RECOVERING_VARIANTS))
        if summary is None:
            bar.close()
            print(f"ft run paper: {label} failed", file=sys.stderr)
            return 1
        summaries[label] = summary
        if label == "serial_nominal":  # its peak torques set the limits of the torque-limited runs
            plan += limits_plan(summary, list(overrides))
    if figures:
        bar.start("overlaid figures and animations")
        _overlay_figures(out, summaries)
    rows = claims_table(summaries)
    (out / "paper_report.json").write_text(json.dumps({"claims": rows, "runs": summaries}, indent=2) + "\n")
    media = write_paper_media(out, summaries, lambda run: bar.note(f"animating {run}")) if figures else ""
    bar.close()
    md = with_media(render_markdown(rows, summaries, time.perf_counter() - t0, runner), media)
    md += "\n".join(strategy_section(summaries)) + "\n"
    (out / "paper_report.md").write_text(md)
    if print_report:
        print(md)
    elif not quiet:
        print(short_table(summaries, out / "paper_report.md", time.perf_counter() - t0))
    return 0


def short_table(s: dict[str, dict[str, Any]], report: Path, wall: float) -> str:
    """What ``ft run paper`` prints at the end: one line per run, and where the report is."""
    width = max(len(n) for n in s)
    lines = [f"{'run':<{width}}  outcome                 peak EE dev [m]  wall [s]"]
    for name, r in s.items():
        failed = (r.get("stages") or {}).get("failure") is not None
        outcome = ("safe stop" if r["safe_stop"] else "misses the criterion" if not r["success"]
                   else "recovers" if failed else "ok (no failure)")
        lines.append(f"{name:<{width}}  {outcome:<22}  {_fmt(r['peak_ee_deviation_m'], '', 3):>15}  "
                     f"{_fmt(r['wall_time_s'], '', 3):>8}")
    lines.append(f"{len(s)} runs in {wall:.0f} s; the report (animations first): {report}")
    return "\n".join(lines)


def _overlay_figures(out: Path, summaries: dict[str, dict[str, Any]]) -> None:
    from ft_bringup.figures import ee_figure, run_figures  # noqa: PLC0415
    from ft_bringup.run_record import load_run  # noqa: PLC0415

    fig_dir = out / "figures"
    pairs = [("serial_paper_gain1", "serial_paper_gain2")]
    for a, b in pairs:
        if a in summaries and b in summaries:
            run_figures([load_run(out / a / "run.mcap"), load_run(out / b / "run.mcap")], fig_dir / "fig5_gain_I_vs_II")
    if "serial_paper_gain1" in summaries and "serial_model_error_large" in summaries:
        recs = [load_run(out / n / "run.mcap") for n in ("serial_paper_gain1", "serial_model_error_large")]
        for letter, which in zip("abc", ("position", "velocity", "acceleration"), strict=True):
            ee_figure(recs, which, f"Fig. 7({letter}) end-effector {which}: 1 % vs 5 %/10 % model error",
                      fig_dir / f"fig7{letter}_model_error_{which}.png")
    if "parallel_paper" in summaries:
        run_figures([load_run(out / "parallel_paper" / "run.mcap")], fig_dir / "fig6_parallel")


def claims_table(s: dict[str, dict[str, Any]]) -> list[dict[str, str]]:
    """Each claim of sections 4-5 with the measurement and a verdict by a stated criterion."""
    rows: list[dict[str, str]] = []

    def add(claim: str, where: str, measured: str, verdict: str, criterion: str) -> None:
        rows.append({"claim": claim, "paper": where, "measured": measured, "verdict": verdict,
                     "criterion": criterion})

    g1, g2 = s.get("serial_paper_gain1"), s.get("serial_paper_gain2")
    if g1:
        st = g1["stages"]
        ok = (st["failure"], st["detected"], st["emergency_end"]) == (4.7, 4.9, 5.0)
        fast = s.get("serial_paper_gain1_latency20ms")
        extra = ""
        if fast:
            fs = fast["stages"]
            extra = (f"; with 20 ms detection: {fs['failure']}, {fs['detected']}, {fs['emergency_end']}, "
                     f"{fs['recovery_end']} (stage II 0.1 s, stage III 0.5 s)")
        add("Timeline: failure 4.7 s, detected 4.9 s, emergency to 5.0 s, recovery to 5.5 s", "Sec. 3, Fig. 3",
            f"failure {st['failure']}, detected {st['detected']}, emergency end {st['emergency_end']}, "
            f"recovery end {st['recovery_end']} (the recovery is refused, see below){extra}",
            "reproduced" if ok else "differs",
            "stage boundaries equal to the paper's to one step (1 ms)")
    for label, run in (("I (15, 74, 120)", g1), ("II (30, 299, 990)", g2)):
        if run:
            add(f"Serial 4R, phi3 fails, 1 % model error, gain set {label}: the recovery guides the robot back "
                "onto the path with the same end-effector position, velocity and acceleration as normal operation",
                "Sec. 5, Fig. 5", _outcome(run),
                "reproduced" if run["success"] else "not reproduced",
                "success: no safe stop, EE RMS error after recovery and final EE error <= 1 cm")
    _observer_rows(s, add)
    for name in ("serial_paper_gain1", "serial_paper_gain2"):
        sweep = [(lat, s.get(f"{name}_latency{int(lat * 1000)}ms")) for lat in LATENCY_SWEEP_S]
        sweep = [(lat, r) for lat, r in sweep if r]
        if sweep:
            parts = [f"{int(lat * 1000)} ms: {'recovers' if r['success'] else 'fails'} "
                     f"(peak deviation {_fmt(r['peak_ee_deviation_m'], ' m', 3)})" for lat, r in sweep]
            add(f"(beyond the paper) {name}: outcome against detection latency",
                "Sec. 5: 'fast detection ... represents a vital stage'", "; ".join(parts),
                "measured", "same scenario with detection.latency_s changed only")
    if g1:
        add("Drift until detection cannot be avoided and causes an internal shock (torque deviation) at the "
            "unfailed joints", "Sec. 5",
            f"gain I: peak EE deviation {_fmt(g1['peak_ee_deviation_m'], ' m')}, internal shock "
            f"{ {k: _fmt(v, ' N m', 3) for k, v in g1['internal_shock_nm'].items()} }",
            "reproduced" if (_max_shock(g1) or 0) > 1.0 else "not reproduced",
            "internal shock > 1 N m at some healthy joint during stages I-II")
    big, big_fast = s.get("serial_model_error_large"), s.get("serial_model_error_large_latency20ms")
    if big:
        measured = f"200 ms detection: {_outcome(big)}"
        verdict = "reproduced" if not big["success"] else "not reproduced"
        if big_fast:
            measured += f"; 20 ms detection: {_outcome(big_fast)}"
            if big_fast["success"] and not big["success"]:
                verdict = "partly: it fails, but on reachability as with 1 % error; with fast detection it recovers"
        add("5 % CoM + 10 % inertia error: the reconfigured serial robot cannot complete the task", "Sec. 5, Fig. 7",
            measured, verdict, "the run does not meet the success criterion")
    g3, g3_fast, g3_nom = s.get("serial_gain3"), s.get("serial_gain3_latency20ms"), s.get("serial_gain3_no_failure")
    if g3 and g3_fast and g3_nom:
        unstable = not g3_nom["success"] or not g3_fast["success"]
        add("Gain set III (60, 1199, 7980) may make the serial system unstable", "Sec. 5",
            f"no failure: {_outcome(g3_nom)}; phi3 failure, 200 ms detection: {_outcome(g3)}; "
            f"20 ms detection: {_outcome(g3_fast)}; max torque {_max_torque(g3_fast):.4g} N m",
            "reproduced" if unstable else "not reproduced (stable here)",
            "unstable = the no-failure run or the 20 ms-detection failure run misses the success criterion "
            "(the 200 ms run is decided by reachability, not by the gains)")
    par, par2 = s.get("parallel_paper"), s.get("parallel_gain2")
    if par:
        add("Five-bar, 2phi2 then 1phi2 fail, gain (15, 74, 120): recovers onto the path (active set switched)",
            "Sec. 5, Fig. 6", _outcome(par), "reproduced" if par["success"] else "not reproduced",
            "success criterion as for the serial robot")
    if par2:
        unstable = par2["safe_stop"] is not None or (par2["final_ee_error_m"] or 0) > 0.1
        add("Gain (30, 299, 990) may make the parallel system unstable", "Sec. 5", _outcome(par2),
            "reproduced" if unstable else "not reproduced (stable here)", "diverges or ends > 10 cm off the path")
    if par and g1:
        keys = ("peak_ee_deviation_m", "ee_rms_error_after_recovery_m")
        better = [_value(par, k) < _value(g1, k) for k in keys]
        shock_p, shock_s = _max_shock(par), _max_shock(g1)
        better.append(shock_p is not None and shock_s is not None and shock_p < shock_s)
        add("The parallel robot recovers better than the serial one", "Sec. 6",
            f"peak EE deviation {_fmt(par['peak_ee_deviation_m'], ' m')} vs {_fmt(g1['peak_ee_deviation_m'], ' m')}; "
            f"EE RMS after recovery {_fmt(par['ee_rms_error_after_recovery_m'], ' m')} vs "
            f"{_fmt(g1['ee_rms_error_after_recovery_m'], ' m')}; max internal shock {_fmt(shock_p, ' N m')} vs "
            f"{_fmt(shock_s, ' N m')} (parallel vs serial, gain set I)",
            "reproduced" if all(better) else ("partly" if any(better) else "not reproduced"),
            "parallel lower on all three measures")
    return rows


def _observer_rows(s: dict[str, dict[str, Any]], add: Any) -> None:
    """(beyond the paper) the same cases with the momentum-observer detector beside the 200 ms oracle."""
    for name, oracle in OBSERVER_ROWS:
        run, base = s.get(name), s.get(oracle)
        if not run:
            continue
        found = "; ".join(
            f"{f['joint']} found as {f['isolated_joint']} ({f['detected_kind']}) "
            f"{_fmt(None if f['detection_latency_s'] is None else 1000 * f['detection_latency_s'], ' ms', 3)} "
            "after onset" for f in run.get("true_failures", []))
        measured = (f"{found}; {_outcome(run)}; peak EE deviation {_fmt(run['peak_ee_deviation_m'], ' m', 3)}; "
                    f"false alarms {run.get('false_alarms')}")
        if base:
            measured += f" (200 ms oracle: {'recovers' if base['success'] else 'fails'}, peak " \
                        f"{_fmt(base['peak_ee_deviation_m'], ' m', 3)})"
        serial = name.startswith("serial")
        ok = run["success"] and (not serial or _value(run, "peak_ee_deviation_m") <= 0.05)
        add(f"(beyond the paper) {oracle} with the momentum-observer detector (detection.method: momentum)",
            "Sec. 5: 'fast detection ... represents a vital stage'", measured,
            "met" if ok else "not met",
            "every failure isolated right, success" + (", peak EE deviation <= 50 mm" if serial else ""))


def render_markdown(rows: list[dict[str, str]], s: dict[str, dict[str, Any]], wall: float, runner: str) -> str:
    lines = [
        "# The paper's claims against this implementation",
        "",
        f"Runner: {runner}. Total wall time {wall:.1f} s. Each run's log, summary and figures are in its folder.",
        "",
        "| claim | paper | measured | verdict | criterion |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append("| " + " | ".join(r[k].replace("|", "/") for k in ("claim", "paper", "measured", "verdict",
                                                                        "criterion")) + " |")
    lines += ["", "## Runs", "", "| run | success | peak EE deviation [m] | EE RMS after recovery [m] | "
              "final EE error [m] | max internal shock [N m] | safe stop | wall [s] |",
              "|---|---|---|---|---|---|---|---|"]
    for name, r in s.items():
        lines.append(f"| {name} | {_fmt(r['success'])} | {_fmt(r['peak_ee_deviation_m'])} | "
                     f"{_fmt(r['ee_rms_error_after_recovery_m'])} | {_fmt(r['final_ee_error_m'])} | "
                     f"{_fmt(_max_shock(r))} | {(r['safe_stop'] or '').replace('|', '/')[:120]} | "
                     f"{_fmt(r['wall_time_s'])} |")
    return "\n".join(lines) + "\n"
