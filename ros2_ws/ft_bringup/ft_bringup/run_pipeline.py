"""The run pipeline: run a scenario with either runner, then its outputs beside its log
(``scenario.yaml``, ``summary.json`` and ``figures/``).

``run_scenario`` is what ``ft run`` and ``ft run paper`` (``paper``) call; ``write_run_outputs`` what
``ft run`` (both runners), ``ft report`` and the campaigns' points call. The direct runner hands it the
record of the arrays it already holds; the graph runner and ``ft report`` read ``run.mcap``
(``load_run``). Both records give the same summary (``test_fast_report``).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ft_bringup import exit_codes
from ft_scenario.model import Scenario
from ft_scenario.scenario import dump_scenario

if TYPE_CHECKING:  # the CLI imports this module: the log reader, rclpy and the cores only when used
    from ft_bringup.run_record import RunRecord

LOG_NAME = "run.mcap"


def write_run_outputs(out_dir: str | Path, scenario: Scenario | None = None,
                      wall_time_s: float | None = None, runner: str | None = None, figures: bool = True,
                      log_path: str | Path | None = None, record: RunRecord | None = None) -> dict[str, Any]:
    """Write summary.json, scenario.yaml and figures/ into ``out_dir`` from ``record`` (the run's own
    arrays) or else its run.mcap (or ``log_path``); returns the summary. ``scenario`` defaults to the
    one embedded in the log; runner and wall time to the log's RUN_END event when the log has one.
    What the summary needs beyond the messages comes from the log (``summary_inputs``); a log without
    it (written before logs carried it) has it recomputed, said in one line on stderr."""
    from ft_bringup.run_record import load_run  # noqa: PLC0415
    from ft_bringup.summary import compute_summary  # noqa: PLC0415

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rec = record if record is not None else load_run(log_path if log_path is not None else out / LOG_NAME)
    if wall_time_s is None and "wall_time_s" in rec.run_info:
        wall_time_s = float(rec.run_info["wall_time_s"])
    runner = runner or rec.run_info.get("runner", "unknown")
    logged = rec.summary_inputs
    summary = compute_summary(rec, wall_time_s, runner)
    if record is None and rec.summary_inputs is not logged:  # an old log: say what was recomputed
        why = "the log carries none" if logged is None else "the log's do not match its messages"
        twin = " and the fault-free twin (a simulation)" if rec.summary_inputs.twin_rows else ""
        print(f"{rec.path}: the summary's inputs: {why}: the reference path{twin} recomputed from its scenario",
              file=sys.stderr)
    dump_scenario(scenario if scenario is not None else rec.scenario, out / "scenario.yaml")
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if figures:
        from ft_bringup.figures import run_figures  # noqa: PLC0415 -- matplotlib only when drawing

        run_figures([rec], out / "figures")
    return summary


def run_scenario(scenario: Scenario, out: Path, runner: str = "direct", *, domain_id: int | None = None,
                 processes: str = "separate", figures: bool = True, quiet: bool = False,
                 progress: Callable[[int, int, str], None] | None = None) -> dict | None:
    """Run one scenario with either runner and write its outputs; returns the summary (None if the run
    failed before producing a complete log). ``progress``: the direct runner's (step, steps, stage)
    callback (default: a line on stderr unless ``quiet``)."""
    out.mkdir(parents=True, exist_ok=True)
    dump_scenario(scenario, out / "scenario.yaml")
    if runner == "direct":
        from ft_bringup.direct_runner import run_direct_arrays, stderr_progress  # noqa: PLC0415

        if progress is None and not quiet:
            progress = stderr_progress(scenario.name or "run")
        arrays = run_direct_arrays(scenario, out, progress)
        return write_run_outputs(out, scenario, arrays.wall_time_s, runner, figures=figures,
                                 record=arrays.record(scenario, out / LOG_NAME))
    else:
        from ft_bringup.graph_runner import run_graph  # noqa: PLC0415

        code = run_graph(scenario, out, domain_id=domain_id, processes=processes, check_domain=True)
        if code == exit_codes.INTERRUPTED:
            print(f"ft run: what was recorded before the interruption is in {out}/run.mcap", file=sys.stderr)
            raise KeyboardInterrupt
        if code != 0:
            print(f"ft run: the graph run failed (exit code {code}); what was recorded is in {out}/run.mcap",
                  file=sys.stderr)
            return None
        return json.loads((out / "summary.json").read_text())
