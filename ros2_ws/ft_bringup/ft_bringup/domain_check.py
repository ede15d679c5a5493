"""A forced ``--domain-id`` already used by another graph is refused (two graphs on one domain take
each other's readiness reports and messages)."""

from __future__ import annotations

import time
from typing import Any

from ft_node_runtime import lockstep

#: Wall seconds the runner listens on a forced domain before starting anything: discovery on loopback
#: usually takes 50 ms, but when a new participant's first announcements are missed the others find
#: it with their periodic one (every 3 s); measured misses of 1.5 s.
LISTEN_S = 3.5
GRAPH_NAMES = frozenset((*lockstep.GRAPH_NODES, "ft_graph_runner", "ft_composed", "ft_player"))


class DomainInUseError(ValueError):
    """The domain has another graph's nodes on it (bad input: exit 2)."""


def graph_nodes_on(node: Any, spin: Any, listen_s: float = LISTEN_S) -> list[str]:
    """Graph node names other than ``node`` seen on its domain within ``listen_s`` (``spin(dt)`` runs
    its executor meanwhile)."""
    deadline = time.monotonic() + listen_s
    found: set[str] = set()
    while time.monotonic() < deadline:
        spin(0.1)
        names = node.get_node_names_and_namespaces()
        found |= {f"{ns.rstrip('/')}/{n}" for n, ns in names if n in GRAPH_NAMES}
        found.discard(f"{node.get_namespace().rstrip('/')}/{node.get_name()}")
        if found:
            break
    return sorted(found)


def refuse_if_in_use(domain_id: int, node: Any, spin: Any) -> None:
    others = graph_nodes_on(node, spin)
    if others:
        raise DomainInUseError(f"--domain-id {domain_id}: in use by another graph ({', '.join(others)}); "
                               f"choose another id, or omit --domain-id for a free one")
