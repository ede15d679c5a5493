"""The one-process layout: the same nodes in one process on one executor, as a ROS 2 component
container holds components, with intra-process communication as rclcpp offers it there.

``python -m ft_bringup.composed --ros-args --params-file FILE`` (FILE holds one section per node, as
``graph_runner`` writes it). The contract topics published and subscribed in the process go through
one ``ft_node_runtime.local_bus.LocalBus``: the same serialized bytes reach the same callbacks without
crossing DDS, with the record they were serialized from, which the nodes read instead of decoding;
DDS gets a copy whenever an outside node subscribes, so outside nodes still see every topic.
``/clock`` on the bus drives the nodes' one shared clock (``ft_node_runtime.shared_clock``). Flags
(before ``--ros-args``): ``--no-intra-process``: every message over DDS instead, the nodes sharing one
``/clock`` subscription (``share_clock``); ``--read-only-records``: the shared records read-only, so
that a node changing one raises (a check for changed cores). The process ends when the simulator
finishes (its exit code), or with 0 on SIGINT/SIGTERM; the recorder drains before the file is closed.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from rclpy.context import Context

from ft_msgs_py import topics as T
from ft_node_runtime import local_bus, node_common
from ft_node_runtime.local_bus import LocalBus
from ft_node_runtime.lockstep import GRAPH_NODES, check_graph_nodes, publishers_of
from ft_node_runtime.shared_clock import drive_clocks, share_clock

#: Command-line flag of the composed process: every message over DDS (no ``LocalBus``).
NO_INTRA_PROCESS_FLAG = "--no-intra-process"
#: Command-line flag of the composed process: the records shared in-process are read-only, so a node
#: that changed one (its own output, or an input) raises (a check for changed cores; slower).
READ_ONLY_RECORDS_FLAG = "--read-only-records"
FLAGS = (NO_INTRA_PROCESS_FLAG, READ_ONLY_RECORDS_FLAG)


def process_flags(intra_process: bool = True, read_only_records: bool = False) -> list[str]:
    """The command-line flags of the composed process for these options."""
    return ([] if intra_process else [NO_INTRA_PROCESS_FLAG]) + ([READ_ONLY_RECORDS_FLAG] if read_only_records
                                                                  else [])


def build_nodes(context: Context, graph_nodes: Sequence[str], intra_process: bool = True,
                read_only_records: bool = False) -> list[node_common.GraphNode]:
    """The nodes of ``graph_nodes`` in one context (the simulator last, so the rest are up first);
    ``intra_process``: their contract topics on one ``LocalBus`` (else over DDS only), whose shared
    records are read-only with ``read_only_records``."""
    from ft_bringup.recorder_node import RecorderNode
    from ft_controller.controller_node import ControllerNode
    from ft_sim.simulator_node import SimulatorNode
    from ft_supervisor.planner_node import PlannerNode
    from ft_supervisor.supervisor_node import SupervisorNode

    makers = {
        T.RECORDER_NODE: RecorderNode,
        T.CONTROLLER_NODE: ControllerNode,
        T.SUPERVISOR_NODE: SupervisorNode,
        T.PLANNER_NODE: PlannerNode,
        T.SIMULATOR_NODE: SimulatorNode,
    }
    nodes: list[node_common.GraphNode] = []
    bus = (local_bus.attach(context, LocalBus(bus_topics(graph_nodes), read_only_records=read_only_records))
           if intra_process else None)
    try:
        for name in makers:
            if name in graph_nodes:
                nodes.append(makers[name](context))
    except Exception:
        for node in nodes:
            node.close()
            node.destroy_node()
        raise
    if bus is not None:
        drive_clocks(bus, nodes)
    else:
        share_clock(nodes)
    return nodes


def bus_topics(graph_nodes: Sequence[str]) -> list[str]:
    """The contract topics whose every publisher of the graph is one of ``graph_nodes`` (all of them
    when the process holds the whole graph)."""
    return [t.name for t in T.TOPICS if publishers_of(t.name, graph_nodes) > 0
            and publishers_of(t.name, graph_nodes) == publishers_of(t.name, GRAPH_NODES)]


USAGE = f"""usage: python -m ft_bringup.composed [{NO_INTRA_PROCESS_FLAG}] [{READ_ONLY_RECORDS_FLAG}] \\
           --ros-args --params-file FILE

The graph's nodes in one process (FILE: one section per node, as ft run --runner graph writes it
under OUT/graph/params/all_nodes.yaml; the simulator's graph_nodes says which nodes).
  {NO_INTRA_PROCESS_FLAG}   every message over DDS (no in-process delivery)
  {READ_ONLY_RECORDS_FLAG}  the records the nodes share are read-only: a node that changes one raises"""


def main(argv: list[str] | None = None) -> int:
    """Entry of the composed process; the node set is the ``graph_nodes`` parameter of the simulator's
    section (default: all five)."""
    argv = list(sys.argv if argv is None else argv)
    ros_at = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    if {"-h", "--help"} & set(argv[1:ros_at]):
        print(USAGE)
        return 0
    unknown = [a for a in argv[1:ros_at] if a not in FLAGS]
    if unknown:
        print(f"ft_bringup.composed: error: unknown option(s) {' '.join(unknown)}\n{USAGE}", file=sys.stderr)
        return node_common.EXIT_ERROR
    intra_process = NO_INTRA_PROCESS_FLAG not in argv[:ros_at]
    read_only_records = READ_ONLY_RECORDS_FLAG in argv[:ros_at]
    argv = [a for i, a in enumerate(argv) if not (i < ros_at and a in FLAGS)]

    def build(context: Context) -> list[node_common.GraphNode]:
        names = _graph_nodes_from_args(argv)
        return build_nodes(context, check_graph_nodes(names), intra_process=intra_process,
                           read_only_records=read_only_records)

    return node_common.run_nodes(build, argv)


def _graph_nodes_from_args(argv: Sequence[str]) -> list[str]:
    """``graph_nodes`` of the simulator's section of the ``--params-file`` given (default: all five)."""
    import yaml

    from ft_node_runtime.lockstep import GRAPH_NODES

    args = list(argv)
    for i, a in enumerate(args[:-1]):
        if a == "--params-file":
            data = yaml.safe_load(open(args[i + 1], encoding="utf-8")) or {}
            for key in (T.SIMULATOR_NODE, f"/{T.SIMULATOR_NODE}", "/**"):
                params = (data.get(key) or {}).get("ros__parameters") or {}
                if "graph_nodes" in params:
                    return list(params["graph_nodes"])
    return list(GRAPH_NODES)


if __name__ == "__main__":
    sys.exit(main())
