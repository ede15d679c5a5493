"""One clock for the nodes of one process (the composed layout): the ``use_sim_time`` nodes stop
taking ``/clock`` each; one clock, set once a step, serves them all.

``drive_clocks``: the clock follows ``/clock`` on the process's ``LocalBus``; ``share_clock``: one
node's TimeSource (its DDS ``/clock`` subscription) drives the others' clocks. Both reach into rclpy's
private node state (``_time_source``, ``_clock``), which is why they live here, beside the node base.
"""

from __future__ import annotations

from collections.abc import Sequence

from ft_msgs_py import topics as T
from ft_node_runtime import node_common
from ft_node_runtime.local_bus import LocalBus


def drive_clocks(bus: LocalBus, nodes: Sequence[node_common.GraphNode]) -> int:
    """The ``use_sim_time`` nodes share one clock, which follows ``/clock`` on the bus; their
    TimeSources' DDS subscriptions are removed. Returns how many nodes the bus's clock serves.

    Their clocks would all be set from the same message anyway: one clock set a step instead of five
    (``get_clock()`` of each node returns the shared one; rclpy keeps a node's clock private)."""
    sim_time = [n for n in nodes if n.get_clock().ros_time_is_active]
    if not bus.carries(T.CLOCK):
        share_clock(nodes)
        return 0
    for node in sim_time:
        node._time_source.detach_node()  # noqa: SLF001 -- destroys that node's /clock subscription
    if sim_time:
        shared = sim_time[0].get_clock()
        for node in sim_time[1:]:
            node._clock = shared  # noqa: SLF001 -- get_clock(), timers and rates use it
        bus.drive_clocks([shared])
    return len(sim_time)


def share_clock(nodes: Sequence[node_common.GraphNode]) -> int:
    """One ``/clock`` subscription for the process: the first sim-time node's TimeSource drives the
    clocks of the others, whose own subscriptions are removed. Returns how many were removed.

    Each ``use_sim_time`` node otherwise takes every /clock message itself (rclpy's TimeSource); at
    1 kHz that was a quarter of the composed process's time. The recorder still records /clock
    through its own subscription. Setting ``use_sim_time`` on a node at run time is not supported
    here (its TimeSource has no node any more).
    """
    sim_time = [n for n in nodes if n.get_clock().ros_time_is_active]
    if len(sim_time) < 2:
        return 0
    driver = sim_time[0]._time_source  # noqa: SLF001 -- rclpy keeps a node's TimeSource private
    for node in sim_time[1:]:
        node._time_source.detach_node()  # noqa: SLF001 -- destroys that node's /clock subscription
        driver.attach_clock(node.get_clock())
    return len(sim_time) - 1
