"""A run's outputs beside its log: ``scenario.yaml``, ``summary.json`` and ``figures/``.

``write_run_outputs`` is what ``ft run`` (both runners) and ``ft report`` call: everything is rebuilt
from ``run.mcap``, so a report from a log alone is identical to the run's own.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ft_bringup.figures import run_figures
from ft_bringup.run_record import load_run
from ft_bringup.summary import compute_summary
from ft_msgs_py.scenario import dump_scenario

LOG_NAME = "run.mcap"


def write_run_outputs(out_dir: str | Path, scenario: Mapping[str, Any] | None = None,
                      wall_time_s: float | None = None, runner: str | None = None, figures: bool = True,
                      log_path: str | Path | None = None) -> dict[str, Any]:
    """Write summary.json, scenario.yaml and figures/ into ``out_dir`` from its run.mcap (or ``log_path``);
    returns the summary. ``scenario`` defaults to the one embedded in the log; runner and wall time to the
    log's RUN_END event when the log has one."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rec = load_run(log_path if log_path is not None else out / LOG_NAME)
    if wall_time_s is None and "wall_time_s" in rec.run_info:
        wall_time_s = float(rec.run_info["wall_time_s"])
    runner = runner or rec.run_info.get("runner", "unknown")
    summary = compute_summary(rec, wall_time_s, runner)
    dump_scenario(scenario if scenario is not None else rec.scenario, out / "scenario.yaml")
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if figures:
        run_figures([rec], out / "figures")
    return summary
