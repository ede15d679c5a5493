"""The paper report's section on the serial recovery strategies beyond the paper's own scheme.

The paper's serial cases (gain sets I, II, III, the large model error; 200 ms detection as shipped)
run with each strategy: ``paper`` (brake, lock, full pose; ``recovery.task: pose``), ``relaxed``
(``recovery.task: auto``: the position alone where the pose is infeasible) and ``reposition``
(``recovery.strategy: reposition``, task auto). Then the torque-limited cases: limits of twice the
nominal run's peak torque per joint, the phi3 case at 20 ms detection (paper scheme) and at 200 ms
(reposition).
"""

from __future__ import annotations

import re
from typing import Any

STRATEGY_SETS: dict[str, list[str]] = {
    "paper": ["recovery.task=pose", "recovery.strategy=failure_point"],
    "relaxed": ["recovery.task=auto", "recovery.strategy=failure_point"],
    "reposition": ["recovery.task=auto", "recovery.strategy=reposition"],
}
BASES = ("serial_paper_gain1", "serial_paper_gain2", "serial_gain3", "serial_model_error_large")


def strategy_plan(overrides: list[str]) -> list[tuple[str, str, list[str]]]:
    """(label, scenario, overrides) of every strategy run."""
    return [(f"{base}_{st}", base, [*overrides, *sets]) for base in BASES for st, sets in STRATEGY_SETS.items()]


def limits_plan(nominal: dict[str, Any] | None, overrides: list[str]) -> list[tuple[str, str, list[str]]]:
    """The torque-limited runs, with limits of twice ``nominal``'s peak torque per joint."""
    if nominal is None:
        return []
    limits = [round(2.0 * v, 6) for v in nominal["max_abs_torque_nm"].values()]
    lim = f"robot.torque_limits_nm={limits}"
    return [("serial_paper_gain1_latency20ms_limits", "serial_paper_gain1",
             [*overrides, *STRATEGY_SETS["paper"], "detection.latency_s=0.02", lim]),
            ("serial_paper_gain1_reposition_limits", "serial_paper_gain1",
             [*overrides, *STRATEGY_SETS["reposition"], lim])]


def _mm(x: float | None) -> str:
    return "n/a" if x is None else f"{1000 * x:.3g} mm"


def _how(s: dict[str, Any]) -> str:
    """What the recovery did: task, stretch, repositioning."""
    fails = (s.get("recovery") or {}).get("failures") or []
    if not fails:
        return ""
    f = fails[0]
    parts = []
    if f.get("task"):
        parts.append(f"task {f['task']}")
    if f.get("stretch") and f["stretch"] != 1.0:
        parts.append(f"recovery stretched x{f['stretch']:g} to {f['recovery_s']:g} s")
    rep = f.get("reposition")
    if rep:
        reached = rep.get("reached_rad", float("nan"))
        text = (f"{f.get('joint', 'the joint')} steered {rep.get('from_rad', 0):.3f} -> {reached:.3f} rad "
                f"(target {rep.get('target_rad', 0):.3f}) in {rep.get('time_s_taken')} s, coupling min "
                f"{rep.get('coupling_min')}")
        if rep.get("skipped_path_s"):
            text += f", rejoined {rep['skipped_path_s']:g} s of path later"
        parts.append(text)
    return "; ".join(parts)


def _short_reason(stop: str) -> str:
    """The reason of a safe stop, shortened for a table cell: a repositioning's own reason, else per task
    where the path is first out of reach and by how much."""
    if "; repositioning refused: " in stop:
        return stop.split("; repositioning refused: ")[-1][:160].replace("|", "/")
    found = re.findall(r"(pose|position): path point at path time ([\d.]+) s unreachable[^:]*: (?:\w+ )?"
                       r"\[[^\]]*\] out of reach: ([^;]*)", stop)
    if found:
        return "; ".join(f"{task} out of reach from path time {t} s ({detail.split(' (')[0][:90]})"
                         for task, t, detail in found)
    return stop[:160].replace("|", "/")


def _cell(s: dict[str, Any] | None) -> str:
    if s is None:
        return "not run"
    if s["success"]:
        return (f"recovers: RMS after recovery {_mm(s['ee_rms_error_after_recovery_m'])}, "
                f"final {_mm(s['final_ee_error_m'])}")
    if s["safe_stop"]:
        return "refused: " + _short_reason(s["safe_stop"])
    return (f"fails: RMS after recovery {_mm(s['ee_rms_error_after_recovery_m'])}, "
            f"final {_mm(s['final_ee_error_m'])}")


def strategy_section(s: dict[str, dict[str, Any]]) -> list[str]:
    """Markdown lines of the section."""
    lines = ["", "## Serial recovery strategies beyond the paper (200 ms detection)", "",
             "paper: brake, lock, the full pose (the paper's scheme); relaxed: the position alone where the pose "
             "is infeasible; reposition: the failed joint steered through the coupling to a lock angle that keeps "
             "the path feasible (docs/DECISIONS.md). Success: no safe stop, RMS after recovery and final error "
             "<= 1 cm.", "",
             "| case | " + " | ".join(STRATEGY_SETS) + " | how (reposition) |",
             "|---|" + "---|" * (len(STRATEGY_SETS) + 1)]
    for base in BASES:
        runs = [s.get(f"{base}_{st}") for st in STRATEGY_SETS]
        if all(r is None for r in runs):
            continue
        rep = s.get(f"{base}_reposition")
        lines.append(f"| {base} | " + " | ".join(_cell(r) for r in runs) + f" | {_how(rep) if rep else ''} |")
    limited = [(k, s.get(k)) for k in ("serial_paper_gain1_latency20ms_limits", "serial_paper_gain1_reposition_limits")]
    limited = [(k, r) for k, r in limited if r is not None]
    if limited:
        lines += ["", "### With torque limits of twice the nominal run's peak torque per joint", "",
                  "| run | outcome | how | peak command within the limits |", "|---|---|---|---|"]
        for k, r in limited:
            tl = (r.get("recovery") or {}).get("torque_limits") or {}
            lines.append(f"| {k} | {_cell(r)} | {_how(r)} | {_fmt_bool(tl.get('within'))} |")
    return lines


def _fmt_bool(x: Any) -> str:
    return "n/a" if x is None else ("yes" if x else "no")
