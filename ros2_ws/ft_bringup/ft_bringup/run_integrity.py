"""What a run's log says about the run's integrity (summary.json): messages rejected as foreign
(``ft_msgs_py.foreign``)."""

from __future__ import annotations

from typing import Any

from ft_msgs_py.foreign import count_foreign


def integrity_summary(rec: Any) -> dict[str, Any]:
    """``foreign_messages``: messages the graph's nodes rejected (not from the graph's own nodes)."""
    return {"foreign_messages": count_foreign(rec.events)}
