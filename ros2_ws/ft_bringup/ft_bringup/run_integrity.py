"""What a run's log says about the run's integrity (summary.json keys; ``ft_bringup.exit_codes``
decides which of them fail a run).

- ``foreign_messages``: messages the graph's nodes rejected as not their peers' (``ft_msgs_py.foreign``).
- ``plant_safe_stop``: why the simulator stopped the plant by itself (an invalid, NaN or wrong-length,
  torque command: its own guard, not a supervisor decision), or null.
- ``log_damage``: what the log is missing (truncated or corrupt file, steps not recorded), or null.
- ``recorder_lost_messages``: per-step messages of the steps the log holds that are not in it (one
  ``/clock``, ``/ft/ee_pose``, mode and desired state per step), by topic; empty when none.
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
            "log_damage": getattr(rec, "damage", None), "recorder_lost_messages": lost_messages(rec)}


def lost_messages(rec: Any) -> dict[str, int]:
    """Per-step messages missing from the log among the steps it holds (see the module docstring)."""
    import numpy as np  # noqa: PLC0415

    from ft_msgs_py import topics as T  # noqa: PLC0415

    steps = int(rec.time_s.shape[0])
    lost = {T.EE_POSE: int(np.isnan(rec.ee_pose).any(axis=1).sum()),
            T.SUPERVISOR_MODE: int(np.isnan(rec.mode).all(axis=1).sum()),
            T.DESIRED_STATE: int(np.isnan(rec.desired).all(axis=1).sum())}
    clock = getattr(rec, "clock_count", -1)
    if clock >= 0:
        lost[T.CLOCK] = max(0, steps - clock)
    return {topic: n for topic, n in lost.items() if n}
