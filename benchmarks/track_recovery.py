"""Peak end-effector deviation of the serial recovery strategies: ``failure_point`` (the paper's) against
``track`` (blend onto the moving path once the brake holds), over joints, onsets, gain sets and detectors.

Run from the repository root::

    .venv/bin/python benchmarks/track_recovery.py --jobs 2                       # the default grid
    .venv/bin/python benchmarks/track_recovery.py --joints phi3 --onsets 4.7 --detections momentum
    .venv/bin/python benchmarks/track_recovery.py --json runs/track.json

Cases: ``serial_observer_gain1`` / ``_gain2`` (momentum detector) and ``serial_paper_gain1`` / ``_gain2``
(the 200 ms oracle) with a full failure of each joint at each onset. Each run goes through the direct
runner (no log) and its summary is ``ft_bringup.summary.compute_summary`` of the run's record, the same
numbers ``ft run`` writes: peak EE deviation [mm], success, the RMS after recovery [mm], stage II and
stage III durations [ms]. A safe stop is a result (its reason is kept short).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

BASES = {("momentum", "I"): "serial_observer_gain1", ("momentum", "II"): "serial_observer_gain2",
         ("latency", "I"): "serial_paper_gain1", ("latency", "II"): "serial_paper_gain2"}
STRATEGIES = ("failure_point", "track")
JOINTS = ("phi1", "phi2", "phi3", "phi4")
ONSETS = (3.0, 4.0, 4.7, 5.0, 6.0, 7.0, 8.0)


def run_case(case: tuple[str, str, str, str, float]) -> dict[str, Any]:
    """One run: (detection, gain set, strategy, joint, onset [s]) -> its outcome."""
    from ft_bringup.direct_runner import simulate  # noqa: PLC0415
    from ft_bringup.summary import compute_summary  # noqa: PLC0415
    from ft_scenario.scenario import load_scenario  # noqa: PLC0415

    detection, gains, strategy, joint, onset = case
    sets = [f"recovery.strategy={strategy}", f"faults.0.joint={joint}", f"faults.0.time_s={onset}"]
    scenario = load_scenario(BASES[(detection, gains)], sets)
    t0 = time.perf_counter()
    s = compute_summary(simulate(scenario).record(scenario))
    st = s["stages"]

    def ms(a: str, b: str) -> float | None:
        return None if st[a] is None or st[b] is None else round(1000 * (st[b] - st[a]), 1)

    peak, rms = s["peak_ee_deviation_m"], s["ee_rms_error_after_recovery_m"]
    return {"detection": detection, "gains": gains, "strategy": strategy, "joint": joint, "onset_s": onset,
            "peak_mm": None if peak is None else round(1000 * peak, 2), "success": s["success"],
            "rms_mm": None if rms is None else round(1000 * rms, 3),
            "stage2_ms": ms("detected", "emergency_end"), "stage3_ms": ms("emergency_end", "recovery_end"),
            "shock_nm": max((v for v in s["internal_shock_nm"].values() if v is not None), default=None),
            "false_alarms": s["false_alarms"], "detections": len(s["failures"]),
            "safe_stop": (s["safe_stop"] or "")[:70], "wall_s": round(time.perf_counter() - t0, 2)}


def fmt(r: dict[str, Any] | None) -> str:
    if r is None:
        return "-"
    if r["safe_stop"]:
        return f"stop ({r['peak_mm']:.0f})" if r["peak_mm"] is not None else "stop"
    ok = "" if r["success"] else " fail"
    alarms = f" ({r['false_alarms']} false alarm)" if r.get("false_alarms") else ""
    return f"{r['peak_mm']:.1f}{ok}{alarms}"


def table(rows: list[dict[str, Any]]) -> str:
    by = {(r["detection"], r["gains"], r["strategy"], r["joint"], r["onset_s"]): r for r in rows}
    keys = sorted({(r["detection"], r["gains"], r["joint"], r["onset_s"]) for r in rows})
    out = ["| detection | gains | joint | onset [s] | failure_point peak [mm] | track peak [mm] "
           "| track stage II / III [ms] |", "|---|---|---|---|---|---|---|"]
    for det, g, j, onset in keys:
        fp, tr = by.get((det, g, "failure_point", j, onset)), by.get((det, g, "track", j, onset))
        stages = f"{tr['stage2_ms']:g} / {tr['stage3_ms']:g}" if tr and tr["stage3_ms"] is not None else "-"
        out.append(f"| {det} | {g} | {j} | {onset:g} | {fmt(fp)} | {fmt(tr)} | {stages} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--joints", default=",".join(JOINTS))
    ap.add_argument("--onsets", default=",".join(f"{o:g}" for o in ONSETS))
    ap.add_argument("--gains", default="I,II")
    ap.add_argument("--detections", default="momentum,latency")
    ap.add_argument("--strategies", default=",".join(STRATEGIES))
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--json", default=None, help="also write the rows to this file")
    a = ap.parse_args(argv)
    cases = [(d, g, s, j, float(o)) for d in a.detections.split(",") for g in a.gains.split(",")
             for s in a.strategies.split(",") for j in a.joints.split(",") for o in a.onsets.split(",")]
    t0 = time.perf_counter()
    load = os.getloadavg()[0]
    if a.jobs > 1:
        with ProcessPoolExecutor(a.jobs) as pool:
            rows = list(pool.map(run_case, cases))
    else:
        rows = [run_case(c) for c in cases]
    print(table(rows))
    for strategy in a.strategies.split(","):
        for det in a.detections.split(","):
            rs = [r for r in rows if r["strategy"] == strategy and r["detection"] == det]
            peaks = [r["peak_mm"] for r in rs if r["success"] and r["peak_mm"] is not None]
            print(f"{strategy}, {det}: {sum(r['success'] for r in rs)}/{len(rs)} succeed; peak of those "
                  f"max {max(peaks, default=float('nan')):.1f} mm, <= 50 mm: {sum(p <= 50 for p in peaks)}")
    print(f"{len(rows)} runs, {time.perf_counter() - t0:.0f} s wall, load average {load:.1f} at the start")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
