"""Detection scored against the truth: latency, isolation and false alarms of a run (summary.json).

The truth is the scenario's fault schedule as the simulator applies it (``ft_sim.actuators``: a fault
acts from step round(time_s / dt)), carried in the log's metadata, which is what ``/ft/fault_truth``
publishes step by step. A detection is a ``FAILURE_DETECTED`` event (joint, kind, effectiveness) or a
safe stop for an alarm no actuator explained (``failure detected but not isolated``, joint null).

Matching, in detection order: a detection at step k is matched to the earliest unmatched true failure
with onset <= k on the same joint (isolation right); else to the earliest unmatched one on another joint
(isolation wrong); else, if it is a further detection of a joint already matched (a partial failure's
effectiveness refined, or a partial found full), it belongs to that failure; else it is a false alarm:
a detection with no failure behind it. A fault with effectiveness 1 delivers the full torque: it is
no failure and is never counted as missed.

A detection after the run's first safe stop (``SAFE_STOP``, any source) is neither: from then on the
plant is braked and held and ignores every command, so what the detector reads is the standstill, not
an actuator. It matters when the simulator stopped the plant by itself (a diverged state, an invalid
command, a lost peer), which the supervisor is not told: its detector goes on, and its findings are
listed with ``after_safe_stop: true`` and no truth.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ft_scenario.model import Scenario

UNISOLATED_PREFIX = "failure detected but not isolated"


def true_failures(scenario: Scenario) -> list[dict[str, Any]]:
    """The scenario's faults as the plant applies them, by onset step."""
    dt = scenario.run.dt_s
    out = []
    for f, k in zip(scenario.faults, scenario.onset_steps, strict=True):
        eff = 0.0 if f.kind == "full" else float(f.effectiveness)
        out.append({"joint": f.joint, "kind": f.kind, "effectiveness": eff, "onset_step": k,
                    "onset_time_s": round(k * dt, 9), "is_failure": eff < 1.0})
    return sorted(out, key=lambda x: x["onset_step"])


def detections(events: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The run's detections, in order: joint (None if not isolated), kind, step, time, effectiveness."""
    out = []
    for ev in events:
        name = ev.get("event")
        if name == "FAILURE_DETECTED":
            out.append({"joint": ev["joint"], "kind": ev.get("detected_kind", ev.get("kind", "full")),
                        "handled_as": ev.get("kind", "full"), "step": int(ev["step"]), "time_s": ev["time_s"],
                        "effectiveness": ev.get("effectiveness")})
        elif name == "SAFE_STOP" and str(ev.get("reason", "")).startswith(UNISOLATED_PREFIX):
            out.append({"joint": None, "kind": "unisolated", "handled_as": "safe_stop", "step": int(ev["step"]),
                        "time_s": ev["time_s"], "effectiveness": None})
    return out


def score(scenario: Scenario, events: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Per true failure its first detection, and the false alarms (see the module docstring)."""
    dt = scenario.run.dt_s
    truth = [t for t in true_failures(scenario) if t["is_failure"]]
    first: dict[int, dict[str, Any]] = {}
    owner: dict[str, int] = {}
    false_alarms: list[dict[str, Any]] = []
    matched: list[tuple[dict[str, Any], int | None]] = []  # every detection and its true failure
    stops = [int(ev["step"]) for ev in events if ev.get("event") == "SAFE_STOP"]
    stopped_at = min(stops) if stops else None
    after_stop: set[tuple[int, str | None]] = set()
    for det in detections(events):
        if stopped_at is not None and det["step"] > stopped_at:
            after_stop.add((det["step"], det["joint"]))
            matched.append((det, None))
            continue
        open_ = [i for i, t in enumerate(truth) if i not in first and t["onset_step"] <= det["step"]]
        same = [i for i in open_ if truth[i]["joint"] == det["joint"]]
        if same or open_:
            i = (same or open_)[0]
            first[i] = det
            if det["joint"] is not None:
                owner.setdefault(det["joint"], i)
            matched.append((det, i))
        elif det["joint"] in owner:
            matched.append((det, owner[det["joint"]]))  # a further detection of a failure already found
        else:
            false_alarms.append(det)
            matched.append((det, None))
    by_step = {}
    for det, i in matched:
        t = None if i is None else truth[i]
        by_step[(det["step"], det["joint"])] = {
            "true_joint": None if t is None else t["joint"],
            "true_onset_s": None if t is None else t["onset_time_s"],
            "true_effectiveness": None if t is None else t["effectiveness"],
            "detection_latency_s": None if t is None else round((det["step"] - t["onset_step"]) * dt, 9),
            "isolation_correct": None if t is None else det["joint"] == t["joint"],
            "false_alarm": t is None,
        }
        if (det["step"], det["joint"]) in after_stop:
            by_step[(det["step"], det["joint"])].update(false_alarm=False, after_safe_stop=True)
    per_failure = []
    for i, t in enumerate(truth):
        det = first.get(i)
        per_failure.append({
            "joint": t["joint"], "kind": t["kind"], "effectiveness": t["effectiveness"],
            "onset_time_s": t["onset_time_s"],
            "detected_time_s": None if det is None else det["time_s"],
            "detection_latency_s": None if det is None else round((det["step"] - t["onset_step"]) * dt, 9),
            "isolated_joint": None if det is None else det["joint"],
            "isolation_correct": None if det is None else det["joint"] == t["joint"],
            "detected_kind": None if det is None else det["kind"],
            "effectiveness_estimated": None if det is None else det["effectiveness"],
        })
    return {"true_failures": per_failure, "false_alarms": false_alarms, "by_detection": by_step}
