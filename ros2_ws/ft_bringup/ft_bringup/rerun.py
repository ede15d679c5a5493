"""``ft replay LOG --rerun supervisor``: the supervisor core re-run offline on a log, decision by decision.

A regression check for detector and state-machine changes. The core is built from the log's embedded
scenario (optionally changed with ``--set key.path=value``) and fed, step by step, exactly what the
supervisor got in the run: sample k from the logged ``/joint_states``, truth k from the logged
``/ft/fault_truth`` and the logged command of step k-1 (zeros at step 0). Its mode row of each step is
compared bit for bit (NaN equal to NaN) with the logged ``/ft/supervisor/mode`` row, and its events
with the logged supervisor events (those without ``source: simulator``). The plant is not re-simulated:
after the first differing decision the logged states no longer follow from the new decisions, so only
the first difference is meaningful as a cause; the rest is reported as "differs from step k on".

Exit codes: 0 every decision identical, 1 some differ, 2 bad log or bad ``--set``.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ft_bringup.run_record import RunLogError, RunRecord, load_run
from ft_msgs_py import topics as T
from ft_msgs_py.layouts import supervisor_layout
from ft_msgs_py.samples import FaultTruth, JointSample
from ft_scenario.model import Scenario

TIMELINE_KEYS = ("joint", "failure", "detected", "emergency_end", "recovery_end")


@dataclass
class RerunResult:
    """The comparison of a re-run with its log.

    ``first_step``: first step whose mode row differs (None: all equal); ``fields``: the mode fields
    that differ there; ``logged_timeline`` / ``rerun_timeline``: per detected full failure, joint and
    stage times [s sim] (``summary.failure_timeline``); ``logged_events`` / ``rerun_events``: the
    supervisor events; ``event_diff``: index of the first differing event (None: equal).
    """

    path: Path
    n: int
    steps: int  # steps compared (all of the log's, or all but a last step cut short)
    first_step: int | None
    fields: list[str]
    logged_row: np.ndarray | None
    rerun_row: np.ndarray | None
    differing_steps: int
    logged_timeline: list[dict[str, Any]]
    rerun_timeline: list[dict[str, Any]]
    logged_events: list[dict[str, Any]]
    rerun_events: list[dict[str, Any]]
    event_diff: int | None
    overrides: list[str] = field(default_factory=list)
    logged_steps: int = 0
    damage: str | None = None  # what the log is missing (``RunRecord.damage``)

    @property
    def identical(self) -> bool:
        return self.first_step is None and self.event_diff is None


def _scenario_with(scenario: Scenario, overrides: Sequence[str], source: str) -> Scenario:
    from ft_scenario.scenario import apply_override, validate_scenario  # noqa: PLC0415

    if not overrides:
        return scenario
    raw = scenario.to_dict()
    for item in overrides:
        apply_override(raw, item, source)
    return validate_scenario(raw, f"{source} (with --set)")


def _logged_truths(path: Path, n: int, steps: int) -> dict[int, FaultTruth]:
    from ft_bringup.bag import decode, read_messages  # noqa: PLC0415
    from ft_msgs_py.convert import msg_to_truth  # noqa: PLC0415

    type_name = T.TOPIC_BY_NAME[T.FAULT_TRUTH].type_name
    truths: dict[int, FaultTruth] = {}
    try:
        for m in read_messages(path, [T.FAULT_TRUTH]):
            truth = msg_to_truth(decode(type_name, m.data), n)
            truths[truth.step] = truth
    except ValueError as exc:
        raise RunLogError(f"{path}: {T.FAULT_TRUTH}: {exc}") from None
    return truths


def _usable_steps(rec: RunRecord, truths: dict[int, FaultTruth]) -> int:
    """Leading steps with every input (sample, truth, previous command) and a logged mode row."""
    steps = rec.time_s.shape[0]
    for k in range(steps):
        no_cmd = k > 0 and not np.all(np.isfinite(rec.command[k - 1]))
        if k not in truths or np.isnan(rec.mode[k, 0]) or no_cmd:
            return k
    return steps


def _first_steps(rec: RunRecord, steps: int) -> RunRecord:
    """The record cut to its first ``steps`` steps (events after them dropped)."""
    cut = {name: getattr(rec, name)[:steps] for name in
           ("time_s", "position", "velocity", "effort", "command", "ee_pose", "mode", "desired")}
    events = [e for e in rec.events if int(e.get("step", 0)) < steps]
    return dataclasses.replace(rec, events=events, complete=False, **cut)


def _plain_event(event: dict[str, Any]) -> dict[str, Any]:
    """An event as it reads back from the log (JSON round trip)."""
    return json.loads(json.dumps(event, sort_keys=True))


def supervisor_events(events: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The supervisor's events of a log (the simulator's carry ``source: simulator``)."""
    return [e for e in events if e.get("source") != "simulator"]


def _timeline(rec: RunRecord, mode: np.ndarray, events: list[dict[str, Any]]) -> list[dict[str, Any]]:
    from ft_bringup.summary import failure_timeline  # noqa: PLC0415

    view = dataclasses.replace(rec, mode=mode, events=events)
    return [{k: f[k] for k in TIMELINE_KEYS} for f in failure_timeline(view)]


def rerun_supervisor(path: str | Path, overrides: Sequence[str] = ()) -> RerunResult:
    """Re-run the supervisor core on the log at ``path``; RunLogError / ScenarioError on bad input."""
    from ft_supervisor.supervisor_core import build_supervisor_core  # noqa: PLC0415

    p = Path(path)
    rec = load_run(p)
    logged_steps, n, dt = rec.time_s.shape[0], rec.n, rec.dt_s
    scenario = _scenario_with(rec.scenario, overrides, str(p))
    truths = _logged_truths(p, n, logged_steps)
    steps = _usable_steps(rec, truths)
    if steps == 0:
        raise RunLogError(f"{p}: step 0 lacks {T.FAULT_TRUTH} or {T.SUPERVISOR_MODE}: nothing to re-run")
    if steps < logged_steps - 1:  # only the step being written when a run was cut may be partial
        raise RunLogError(f"{p}: step {steps} of {logged_steps} lacks its {T.FAULT_TRUTH}, "
                          f"{T.SUPERVISOR_MODE} or previous {T.COMMANDS} message")
    if steps < logged_steps:
        rec = _first_steps(rec, steps)
    core = build_supervisor_core(scenario)
    if core.n != n:
        raise RunLogError(f"{p}: the scenario has {core.n} joints, /joint_states has {n}")
    rows = np.empty_like(rec.mode)
    events: list[dict[str, Any]] = []
    for k in range(steps):
        sample = JointSample(k, k * dt, rec.position[k].copy(), rec.velocity[k].copy(), rec.effort[k].copy())
        tau_prev = np.zeros(n) if k == 0 else rec.command[k - 1].copy()
        rows[k] = core.update(sample, truths[k], tau_prev).to_array()
        events.extend(_plain_event(e) for e in core.pop_events())
    same = np.array([np.array_equal(rows[k], rec.mode[k], equal_nan=True) for k in range(steps)])
    first = None if same.all() else int(np.flatnonzero(~same)[0])
    fields: list[str] = []
    if first is not None:
        for name, sl in supervisor_layout(n).slices().items():
            if not np.array_equal(rows[first, sl], rec.mode[first, sl], equal_nan=True):
                fields.append(name)
    logged_events = supervisor_events(rec.events)
    event_diff = None
    for i in range(max(len(events), len(logged_events))):
        if i >= len(events) or i >= len(logged_events) or events[i] != logged_events[i]:
            event_diff = i
            break
    return RerunResult(
        p, n, steps, first, fields,
        None if first is None else rec.mode[first].copy(), None if first is None else rows[first].copy(),
        int((~same).sum()), _timeline(rec, rec.mode, logged_events), _timeline(rec, rows, events),
        logged_events, events, event_diff, list(overrides), logged_steps, rec.damage,
    )


def _fmt_timeline(timeline: list[dict[str, Any]]) -> str:
    if not timeline:
        return "no failure detected"
    parts = []
    for f in timeline:
        times = ", ".join(f"{k} {f[k]:.4f} s" if f[k] is not None else f"{k} -" for k in TIMELINE_KEYS[1:])
        parts.append(f"joint {f['joint']}: {times}")
    return "; ".join(parts)


def _fmt_event(event: dict[str, Any] | None) -> str:
    return "(none)" if event is None else json.dumps(event, sort_keys=True)


def format_result(res: RerunResult) -> str:
    """The human-readable report of ``ft replay --rerun supervisor``."""
    cut = f" of {res.logged_steps}, the last one cut short" if res.logged_steps > res.steps else ""
    lines = [f"rerun supervisor on {res.path} ({res.steps} steps{cut}"
             + (f", with --set {' '.join(res.overrides)}" if res.overrides else "") + ")"]
    if res.identical:
        lines.append(f"identical: all {res.steps} mode rows and {len(res.rerun_events)} supervisor events "
                     "match the log")
        lines.append(f"  stages: {_fmt_timeline(res.rerun_timeline)}")
        return "\n".join(lines)
    if res.first_step is not None:
        assert res.logged_row is not None and res.rerun_row is not None
        sl = supervisor_layout(res.n).slices()
        lines.append(f"DIFFERENT: mode rows differ from step {res.first_step} on "
                     f"({res.differing_steps} of {res.steps} steps differ); at step {res.first_step}:")
        for name in res.fields:
            lines.append(f"  {name}: log {res.logged_row[sl[name]].tolist()}  "
                         f"rerun {res.rerun_row[sl[name]].tolist()}")
    if res.event_diff is not None:
        i = res.event_diff
        logged = res.logged_events[i] if i < len(res.logged_events) else None
        new = res.rerun_events[i] if i < len(res.rerun_events) else None
        lines.append(f"DIFFERENT: supervisor event #{i} ({len(res.logged_events)} logged, "
                     f"{len(res.rerun_events)} re-run):")
        lines.append(f"  log   {_fmt_event(logged)}")
        lines.append(f"  rerun {_fmt_event(new)}")
    lines.append(f"  stages, log:   {_fmt_timeline(res.logged_timeline)}")
    lines.append(f"  stages, rerun: {_fmt_timeline(res.rerun_timeline)}")
    return "\n".join(lines)


def run_rerun(path: str, overrides: Sequence[str] = (), quiet: bool = False, allow_partial: bool = False) -> int:
    """CLI entry: print the comparison; 0 identical, 1 different or a damaged log (unless
    ``allow_partial``: then only what is missing is said), 2 bad log or override."""
    from ft_scenario.scenario import ScenarioError  # noqa: PLC0415

    try:
        res = rerun_supervisor(path, overrides)
    except (RunLogError, ScenarioError) as exc:
        print(f"ft replay --rerun supervisor: {exc}", file=sys.stderr)
        return 2
    if not quiet or not res.identical:
        print(format_result(res))
    if res.damage:
        print(f"ft replay --rerun supervisor: {path}: damaged log: {res.damage}; compared only the steps it holds"
              + ("" if allow_partial else " (exit 1; --allow-partial to accept it)"), file=sys.stderr)
        if not allow_partial:
            return 1
    return 0 if res.identical else 1
