"""The exit codes of every ``ft`` command (the README's table) and what counts as a failed run.

- 0 done: the run went as its scenario says. Its outcome, even a refused recovery and the
  supervisor's safe stop, is in summary.json (``success``, ``safe_stop``).
- 1 the run failed: a lost peer, the graph never ready, a node error, the plant's own safe stop on an
  invalid (NaN or wrong-length) command, a log that is incomplete or damaged (``report``, ``replay
  --rerun`` and ``recover`` unless ``--allow-partial``), no recoverable message, lost log messages.
- 2 bad input (scenario, arguments, output path, a log that is no run log): one line naming the file,
  field and value.
- 130 interrupted (Ctrl-C / SIGTERM), also ``ft launch`` and ``ft replay --loop`` ended that way.

The node processes use their own codes (3 lost peer, 4 never ready, 5 a node raised:
``ft_node_runtime.node_common``); ``ft`` maps every one of them to 1.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

OK = 0
FAILED = 1
USAGE = 2
INTERRUPTED = 130
TABLE = {OK: "done", FAILED: "the run failed", USAGE: "bad input", INTERRUPTED: "interrupted"}


def from_graph(code: int) -> int:
    """An ``ft`` exit code from a graph runner's or a node's code."""
    if code in (OK, INTERRUPTED):
        return code
    return FAILED


def run_failure(summary: Mapping[str, Any]) -> str | None:
    """Why a completed run counts as failed (exit 1), or None: the plant stopped itself on an invalid
    command, or the recorder lost messages (``ft_bringup.run_integrity``)."""
    if summary.get("log_damage"):
        return f"the log is damaged: {summary['log_damage']}"
    if summary.get("plant_safe_stop"):
        return f"the simulator stopped the plant: {summary['plant_safe_stop']}"
    lost = summary.get("recorder_lost_messages")
    if lost:
        return f"the log lost messages: {lost}"
    return None
