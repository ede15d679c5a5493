"""One point of a campaign, as a Dask worker runs it: the direct runner, the summary from its arrays,
one flat result row. Whatever goes wrong becomes the row's status and error, never an exception.

Row columns: ``point`` (the point's id), ``status`` (``ok``; ``non_finite``: the run produced a
non-finite state or torque; ``error``: the run raised), ``error`` (text, None if ok), every
summary.json measure flattened to dotted names (``stages.failure``, ``internal_shock_nm.phi1``; lists
such as ``failures`` as JSON text), ``point_s``, the worker's wall time for the point [s], and
``point_cpu_s``, the CPU time of the worker's process over the point [s] (what the point costs
whatever else the machine runs). The
summary equals that of ``ft run`` of the same scenario (``test_campaign``).
"""

from __future__ import annotations

import json
import time
import traceback
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ft_scenario.model import Scenario

STATUS_OK, STATUS_NON_FINITE, STATUS_ERROR = "ok", "non_finite", "error"


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mappings to dotted keys; lists as JSON text; scalars as they are."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, f"{name}."))
        elif isinstance(value, (list, tuple)):
            out[name] = json.dumps(value, sort_keys=True)
        else:
            out[name] = value
    return out


def _non_finite(arrays: Any) -> str | None:
    """Where the run's state, torque or pose first stops being finite, or None."""
    for name in ("position", "velocity", "effort", "command", "ee_pose"):
        values = getattr(arrays, name)
        if values is None:
            continue
        bad = ~np.isfinite(values).all(axis=1)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            return f"non-finite {name} from step {k} (t = {arrays.time_s[k]:.3f} s)"
    return None


def run_point(scenario: Scenario, point: str, log_dir: str | None = None) -> dict[str, Any]:
    """Run one filled scenario; ``log_dir``: keep its run.mcap, summary.json and scenario.yaml there."""
    from ft_bringup.direct_runner import simulate  # noqa: PLC0415
    from ft_bringup.summary import compute_summary  # noqa: PLC0415

    t0, cpu0 = time.perf_counter(), time.process_time()
    row: dict[str, Any] = {"point": point, "status": STATUS_OK, "error": None}
    try:
        out = Path(log_dir) if log_dir is not None else None
        log = None
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            log = out / "run.mcap"
        arrays = simulate(scenario, log)
        record = arrays.record(scenario, log)
        if out is not None:
            from ft_bringup.run_pipeline import write_run_outputs  # noqa: PLC0415

            summary = write_run_outputs(out, scenario, arrays.wall_time_s, "direct", figures=False, record=record)
        else:
            summary = compute_summary(record, arrays.wall_time_s, "direct")
        row.update(flatten(summary))
        problem = _non_finite(arrays)
        if problem is not None:
            row["status"], row["error"] = STATUS_NON_FINITE, problem
    except Exception as exc:  # noqa: BLE001 -- a failing point is a row, never the end of the campaign
        frame = traceback.extract_tb(exc.__traceback__)[-1]
        row["status"] = STATUS_ERROR
        row["error"] = f"{type(exc).__name__}: {exc} (at {Path(frame.filename).name}:{frame.lineno})"
    row["point_s"] = round(time.perf_counter() - t0, 4)
    row["point_cpu_s"] = round(time.process_time() - cpu0, 4)
    return row
