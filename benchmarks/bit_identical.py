"""Fingerprints of direct runs, to show that a speed change moves no number (issue 13).

Run from the repository root, once on the code before the change and once after::

    .venv/bin/python benchmarks/bit_identical.py dump before.json [--quick]
    .venv/bin/python benchmarks/bit_identical.py dump after.json [--quick]
    .venv/bin/python benchmarks/bit_identical.py compare before.json after.json

``dump`` runs every shipped scenario and the variants below with ``direct_runner.simulate`` and its
log, and writes per run the SHA-256 of each array (time, position, velocity, effort, command, true tip
pose, mode rows, desired rows: their bytes, NaNs included), of the events (RUN_END without its wall
time), the summary inputs the log carries, the safe-stop reason, and of the log's messages per topic
(topic, log and publish time, payload; /diagnostics, /ft/residuals and /ft/events decoded first, since
rclpy leaves their CDR padding uninitialised; RUN_END without its wall time). ``compare`` prints each
run and field that differ and exits 1 if any does. ``--quick`` runs the variants 3 s long. A whole dump
takes a few minutes; ``FT_LOG_WRITER=inline`` writes the logs in the loop's process.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from ft_bringup import direct_runner
from ft_bringup.bag import read_messages
from ft_bringup.bag.reader import decode
from ft_msgs_py import topics as T
from ft_scenario.scenario import load_scenario, shipped_scenarios

#: (label, base scenario, --set overrides): what the shipped scenarios do not reach on their own
VARIANTS: list[tuple[str, str, list[str]]] = [
    ("noise", "serial_paper_gain1", ["sensors.position_noise_std_rad=1e-4", "sensors.velocity_noise_std_rad_s=1e-3",
                                     "sensors.position_quantum_rad=1e-5", "sensors.seed=3"]),
    ("torque_limits", "serial_paper_gain1", ["robot.torque_limits_nm=[60, 40, 20, 10]"]),
    ("torque_limits_fivebar", "parallel_paper", ["robot.torque_limits_nm=[8, 8, 8, 8]"]),
    ("friction", "serial_paper_gain1", ["robot.viscous_friction_nms_per_rad=[0.1, 0.1, 0.05, 0.05]",
                                        "robot.coulomb_friction_nm=[0.05, 0.05, 0.02, 0.02]"]),
    ("friction_fivebar", "parallel_paper", ["robot.viscous_friction_nms_per_rad=[0.05, 0.05, 0.05, 0.05]"]),
    ("partial", "serial_paper_gain1", ["faults.0.kind=partial", "faults.0.effectiveness=0.5"]),
    ("latency_20ms", "serial_paper_gain1", ["detection.latency_s=0.02"]),
    ("substeps2", "serial_paper_gain1", ["run.substeps=2"]),
    ("fault_at_2s", "serial_paper_gain1", ["faults.0.time_s=2.0"]),
    ("phi4_at_2s", "serial_paper_gain1", ["faults.0.joint=phi4", "faults.0.time_s=2.0"]),
    ("phi2_at_6s", "serial_paper_gain1", ["faults.0.joint=phi2", "faults.0.time_s=6.0"]),
    ("reposition", "serial_paper_gain1", ["recovery.strategy=reposition"]),
    ("rejoin", "serial_paper_gain1", ["recovery.strategy=rejoin"]),
    ("track", "serial_paper_gain1", ["recovery.strategy=track"]),
    ("substeps2_recovers", "serial_paper_gain1", ["run.substeps=2", "detection.latency_s=0.02"]),
    ("friction_recovers", "serial_paper_gain1", ["detection.latency_s=0.02",
                                                 "robot.viscous_friction_nms_per_rad=[0.1, 0.1, 0.05, 0.05]",
                                                 "robot.coulomb_friction_nm=[0.05, 0.05, 0.02, 0.02]"]),
    ("decelerate", "serial_paper_gain1", ["recovery.emergency_reference=decelerate"]),
    ("momentum_noise", "serial_observer_gain1", ["sensors.velocity_noise_std_rad_s=1e-3", "sensors.seed=5"]),
]

ARRAYS = ("time_s", "position", "velocity", "effort", "command", "ee_pose", "mode", "desired")
DECODED = (T.EVENTS, T.DIAGNOSTICS, T.RESIDUALS)


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def fingerprint(scenario_name: str, sets: list[str], log_path: Path) -> dict[str, str]:
    scenario = load_scenario(scenario_name, sets)
    arrays = direct_runner.simulate(scenario, log_path)
    out = {}
    for name in ARRAYS:
        a = np.ascontiguousarray(getattr(arrays, name))
        out[name] = _sha(str((a.dtype.str, a.shape)).encode() + a.tobytes())
    events = [e for e in arrays.events if e.get("event") != "RUN_END"]
    out["events"] = _sha(json.dumps(events, sort_keys=True).encode())
    out["events_count"] = str(len(events))
    out["summary_inputs"] = _sha(arrays.summary_inputs.to_bytes())
    out["safe_stop_reason"] = arrays.safe_stop_reason
    digests: dict[str, hashlib._Hash] = {}
    counts: dict[str, int] = {}
    for m in read_messages(log_path):
        data: object = m.data
        if m.topic in DECODED:
            data = decode(m.type_name, m.data)
            if m.topic == T.EVENTS and "RUN_END" in data.data:
                data = "RUN_END"
            data = repr(data).encode()
        h = digests.setdefault(m.topic, hashlib.sha256())
        h.update(f"{m.log_time_ns} {m.publish_time_ns} ".encode())
        h.update(bytes(data))
        counts[m.topic] = counts.get(m.topic, 0) + 1
    for topic in sorted(digests):
        out[f"log {topic}"] = f"{counts[topic]} {digests[topic].hexdigest()}"
    return out


def dump(path: Path, quick: bool) -> None:
    runs = [(name, name, []) for name in shipped_scenarios()]
    runs += [(label, base, sets + (["run.duration_s=3.0"] if quick else [])) for label, base, sets in VARIANTS]
    result = {}
    with tempfile.TemporaryDirectory() as tmp:
        for i, (label, base, sets) in enumerate(runs):
            result[label] = fingerprint(base, sets, Path(tmp) / f"run{i}.mcap")
            print(f"{label}: {result[label]['events_count']} events, stop {result[label]['safe_stop_reason']!r}",
                  flush=True)
    path.write_text(json.dumps(result, indent=1, sort_keys=True))


def compare(a: Path, b: Path) -> int:
    left, right = json.loads(a.read_text()), json.loads(b.read_text())
    bad = 0
    for label in sorted(set(left) | set(right)):
        if label not in left or label not in right:
            print(f"{label}: only in {'the first' if label in left else 'the second'}")
            bad += 1
            continue
        for key in sorted(set(left[label]) | set(right[label])):
            if left[label].get(key) != right[label].get(key):
                print(f"{label}: {key} differs")
                bad += 1
    print(f"{len(left)} runs compared, {bad} differences")
    return 1 if bad else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("dump")
    d.add_argument("out", type=Path)
    d.add_argument("--quick", action="store_true")
    c = sub.add_parser("compare")
    c.add_argument("a", type=Path)
    c.add_argument("b", type=Path)
    args = ap.parse_args()
    if args.cmd == "dump":
        dump(args.out, args.quick)
        return 0
    return compare(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
