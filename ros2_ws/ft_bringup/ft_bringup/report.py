"""A run's outputs beside its log: ``scenario.yaml``, ``summary.json`` and ``figures/``.

``write_run_outputs`` is what ``ft run`` (both runners) and ``ft report`` call. The direct runner hands
it the record of the arrays it already holds; the graph runner and ``ft report`` read ``run.mcap``
(``load_run``). Both records give the same summary (``test_fast_report``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ft_bringup.run_record import RunRecord, load_run
from ft_bringup.summary import compute_summary
from ft_msgs_py.scenario import dump_scenario

LOG_NAME = "run.mcap"


def write_run_outputs(out_dir: str | Path, scenario: Mapping[str, Any] | None = None,
                      wall_time_s: float | None = None, runner: str | None = None, figures: bool = True,
                      log_path: str | Path | None = None, record: RunRecord | None = None) -> dict[str, Any]:
    """Write summary.json, scenario.yaml and figures/ into ``out_dir`` from ``record`` (the run's own
    arrays) or else its run.mcap (or ``log_path``); returns the summary. ``scenario`` defaults to the
    one embedded in the log; runner and wall time to the log's RUN_END event when the log has one."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rec = record if record is not None else load_run(log_path if log_path is not None else out / LOG_NAME)
    if wall_time_s is None and "wall_time_s" in rec.run_info:
        wall_time_s = float(rec.run_info["wall_time_s"])
    runner = runner or rec.run_info.get("runner", "unknown")
    summary = compute_summary(rec, wall_time_s, runner)
    dump_scenario(scenario if scenario is not None else rec.scenario, out / "scenario.yaml")
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if figures:
        from ft_bringup.figures import run_figures  # noqa: PLC0415 -- matplotlib only when drawing

        run_figures([rec], out / "figures")
    return summary
