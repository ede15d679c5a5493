"""The ``recovery`` part of summary.json: how each failure was recovered, from the supervisor's events.

Per full failure (in detection order): ``task`` of the recovery ('pose' or 'position'; null when none
started), ``recovery_s`` and ``stretch`` (its duration over ``recovery.recovery_s``, > 1 when stretched
for the torque limits; for strategy ``track`` over the blend's duration from its acceleration budget),
``predicted_peak_torque_ratio`` (max |tau| / limit along the recovery polynomial by the controller's
model), ``task_problems`` (why the tasks before it were not taken), and
``reposition`` (null, or the steering's target, reached angle, error [rad], time taken [s] and the
coupling measure ||M_pa|| / M_pp at its start, minimum and mean along the way; ``skipped_path_s``:
the path time skipped when it rejoins beyond the failure point). ``torque_limits``:
the limits [N m] and, per joint, the peak |command| and |applied torque| over the run [N m].
"""

from __future__ import annotations

from typing import Any

import numpy as np

START_KEYS = ("task", "recovery_s", "stretch", "predicted_peak_torque_ratio", "task_problems")
REPOSITION_START_KEYS = ("target_rad", "from_rad", "duration_s", "coupling_start", "margin_m", "task",
                         "predicted_peak_torque_nm", "rejoin_path_time_s", "skipped_path_s", "reason")
REPOSITION_END_KEYS = ("reached_rad", "error_rad", "time_s_taken", "coupling_min", "coupling_mean")


def recovery_summary(rec: Any) -> dict[str, Any]:
    failures: list[dict[str, Any]] = []
    for ev in rec.events:
        name = ev.get("event")
        if name == "FAILURE_DETECTED" and ev.get("kind", "full") == "full":
            failures.append({"joint": ev["joint"], "task": None, "recovery_s": None, "stretch": None,
                             "reposition": None})
        elif not failures:
            continue
        elif name == "RECOVERY_START":
            failures[-1].update({k: ev[k] for k in START_KEYS if k in ev})
        elif name == "REPOSITION_START":
            failures[-1]["reposition"] = {k: ev.get(k) for k in REPOSITION_START_KEYS}
        elif name == "REPOSITION_END" and failures[-1]["reposition"] is not None:
            failures[-1]["reposition"].update({k: ev.get(k) for k in REPOSITION_END_KEYS})
    limits = rec.scenario.robot.torque_limits_nm
    names = rec.scenario.robot.joint_names
    out: dict[str, Any] = {"failures": failures, "torque_limits": None}
    if limits is not None:
        cmd = np.nanmax(np.abs(rec.command), axis=0)
        eff = np.nanmax(np.abs(rec.effort), axis=0)
        out["torque_limits"] = {
            "limits_nm": dict(zip(names, [float(x) for x in limits], strict=True)),
            "peak_command_nm": {j: round(float(x), 6) for j, x in zip(names, cmd, strict=True)},
            "peak_applied_nm": {j: round(float(x), 6) for j, x in zip(names, eff, strict=True)},
            "within": bool(np.all(cmd <= np.asarray(limits) * (1 + 1e-9))),
        }
    return out
