"""What a run's log says about the run's integrity (summary.json keys; ``ft_bringup.exit_codes``
decides which of them fail a run).

- ``foreign_messages``: messages the graph's nodes rejected as not their peers' (``ft_msgs_py.foreign``).
- ``plant_safe_stop``: why the simulator stopped the plant by itself (an invalid, NaN or wrong-length,
  torque command: its own guard, not a supervisor decision), or null.
- ``log_damage``: what the log is missing (truncated or corrupt file, steps not recorded), or null.
"""

from __future__ import annotations

from typing import Any

from ft_msgs_py.foreign import count_foreign


def plant_safe_stop(events: list[dict[str, Any]]) -> str | None:
    for ev in events:
        if ev.get("event") == "INVALID_COMMAND":
            return f"invalid torque command at step {ev.get('step')} ({ev.get('command')})"
    return None


def integrity_summary(rec: Any) -> dict[str, Any]:
    """The integrity keys of summary.json for the run record ``rec``."""
    return {"foreign_messages": count_foreign(rec.events), "plant_safe_stop": plant_safe_stop(rec.events),
            "log_damage": getattr(rec, "damage", None)}
