"""A lockstep node's side of the foreign-message rule (``ft_msgs_py.foreign``, docs/GRAPH.md):
count each rejected message per topic and report it as a ``FOREIGN_MESSAGE`` event, naming the
publishers of that topic the graph does not know."""

from __future__ import annotations

import json
import time
from typing import Any

from std_msgs.msg import String

from ft_msgs_py import topics as T

#: Wall seconds between two FOREIGN_MESSAGE events of one topic (the first is published at once).
EVENT_PERIOD_S = 1.0


class ForeignGuard:
    """Counts one node's rejected messages per topic and reports them as FOREIGN_MESSAGE events.

    ``node`` is a ``LockstepNode``: its ``pub_events`` publishes, its ``next_step`` and ``dt_s`` date
    the event, ``get_publishers_info_by_topic`` names the publishers."""

    def __init__(self, node: Any) -> None:
        self.node = node
        self.counts: dict[str, int] = {}
        self._reported: dict[str, int] = {}
        self._last_event: dict[str, float] = {}
        self._reasons: dict[str, str] = {}

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def reject(self, topic: str, reason: str) -> None:
        """Count one rejected message of ``topic``; the first one of a topic is reported at once."""
        self.counts[topic] = self.counts.get(topic, 0) + 1
        self._reasons.setdefault(topic, reason)
        if topic not in self._reported:
            self._report(topic, reason)

    def outsiders(self, topic: str) -> list[str]:
        """The publishers of ``topic`` that are not the contract's (node name, GID); all of them when
        the names are the contract's but there are more than one."""
        owner = T.TOPIC_BY_NAME[topic].publisher
        try:
            infos = self.node.get_publishers_info_by_topic(topic)
        except Exception:  # noqa: BLE001 -- a node being destroyed: report without names
            return []

        def name(info: Any) -> str:
            ns = info.node_namespace.rstrip("/")
            gid = bytes(info.endpoint_gid).hex()
            return f"{ns}/{info.node_name} (gid {gid})"

        foreign = [name(i) for i in infos if i.node_name != owner]
        if not foreign and len(infos) > 1:
            foreign = [name(i) for i in infos]
        return foreign

    def _report(self, topic: str, reason: str) -> None:
        pub = getattr(self.node, "pub_events", None)
        self._reported[topic] = self.counts[topic]
        self._last_event[topic] = time.monotonic()
        publishers = self.outsiders(topic)
        k = int(self.node.next_step)
        event = {"step": k, "time_s": round(k * self.node.dt_s, 9), "event": "FOREIGN_MESSAGE",
                 "source": self.node.get_name(), "topic": topic, "count": self.counts[topic],
                 "reason": reason, "publishers": publishers}
        self.node.get_logger().warning(
            f"rejected {self.counts[topic]} foreign message(s) on {topic} ({reason}); publishers outside "
            f"the graph: {', '.join(publishers) or 'unknown (gone)'}")
        if pub is not None:
            pub.publish(String(data=json.dumps(event)))

    def tick(self, final: bool = False) -> None:
        """Report the topics whose count grew since their last event (every EVENT_PERIOD_S, or now)."""
        now = time.monotonic()
        for topic, count in self.counts.items():
            if count != self._reported.get(topic) and (final or now - self._last_event[topic] >= EVENT_PERIOD_S):
                self._report(topic, self._reasons[topic])
