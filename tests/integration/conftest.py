"""Integration fixtures: the real node processes on an isolated DDS domain, launch_testing style.

Vocabulary kept from launch_testing: ``LaunchedGraph.wait_for_ready`` is ReadyToTest (every node
reported on ``/ft/graph/ready`` that its endpoints are matched), ``Observer.wait_for_topics`` is
WaitForTopics, tests that look at a running graph are active tests, and ``shutdown()`` returns the exit
codes that post-shutdown tests assert. Each graph gets a free domain id (``domain_coordinator``) and
localhost-only discovery; every process is started in its own process group and reaped at teardown.
The test's own observer node lives on its own ``rclpy.Context`` outside the graph.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest

from ft_bringup import graph_runner, process_tools
from ft_node_runtime import lockstep, node_common
from ft_scenario.model import Scenario

os.environ.update(process_tools.LOCALHOST_DISCOVERY)  # the test process's own nodes: localhost only

from ft_msgs_py import topics as T  # noqa: E402

OBSERVER = "ft_test_observer"
START_TIMEOUT_S = 90.0  # 2 loaded cores: five Python processes importing rclpy and Pinocchio

#: The paper's serial failure (phi3 fails at 47 % of the path, detected 200 ms later, ...) scaled to
#: a 2 s path so that a graph test runs about 2,000 steps: every duration x 0.2.
SHORT_FAILURE = [
    "trajectory.duration_s=2.0",
    "faults.0.time_s=0.94",
    "detection.latency_s=0.04",
    "recovery.emergency_s=0.02",
    "recovery.recovery_s=0.1",
]
FAILURE_SCENARIO = "serial_paper_gain1"
#: ``FT_GRAPH_LONG=1`` (``make graph-long``): the graph tests whose failure is at the paper's 4.7 s
#: (the default suite has it earlier, with the same stage durations: about 1 min less).
LONG = os.environ.get("FT_GRAPH_LONG") == "1"
#: The paper's timeline (detected 200 ms after the failure, emergency for 100 ms, the recovery
#: polynomial for 500 ms), cut 0.1 s into the degraded stage, with the failure at 1.0 s: 1,900 steps
#: (FT_GRAPH_LONG=1: at the paper's 4.7 s, 5,600 steps). On the five-bar: the serial arm's recovery is
#: refused after 200 ms of drift (docs/RESULTS.md), the five-bar's is not.
PAPER_TIMELINE_SCENARIO = "parallel_paper"
PAPER_UNTIL_DEGRADED = (["run.duration_s=5.6", "faults=[{joint: leg2_phi2, time_s: 4.7, kind: full}]"] if LONG
                        else ["run.duration_s=1.9", "faults=[{joint: leg2_phi2, time_s: 1.0, kind: full}]"])
#: Peer timeout of the graphs that are not about a lost peer: generous, for a loaded 2-core machine.
RELAXED_PEER_TIMEOUT_S = 5.0


def load(name: str, overrides: Sequence[str] = ()) -> dict[str, Any]:
    from ft_scenario.scenario import load_scenario

    return load_scenario(name, list(overrides))


@pytest.fixture
def domain_id() -> Iterator[int]:
    """A free DDS domain id, held for the test."""
    with graph_runner.graph_domain(None) as dom:
        yield dom


class Observer:
    """An outside node (own Context): raw subscriptions to every contract topic, bytes kept per topic.

    It reports ready on ``/ft/graph/ready`` once each subscription sees a publisher, so a simulator
    with ``wait_for_nodes: [ft_test_observer]`` starts only when the observer can see step 0.
    """

    def __init__(self, domain_id: int, name: str = OBSERVER) -> None:
        from rclpy.qos import HistoryPolicy, QoSProfile

        from ft_msgs_py.message_types import message_class

        self.context = node_common.init_context([], domain_id=domain_id)
        self.node = node_common.GraphNode(name, context=self.context)
        self.executor = node_common.make_executor(self.context, "events")
        self.executor.add_node(self.node)
        self.ready = node_common.ReadyListener(self.node)
        self.readiness = node_common.Readiness(self.node)
        self.messages: dict[str, list[bytes]] = {t.name: [] for t in T.TOPICS}
        for t in T.TOPICS:
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000, reliability=t.qos.reliability,
                             durability=t.qos.durability)
            sub = self.node.create_subscription(message_class(t.type_name), t.name, self._keep(t.name), qos,
                                                raw=True)
            if t.name != T.CLOCK:
                self.readiness.expect_subscription(sub, 1)

    def _keep(self, topic: str) -> Callable[[bytes], None]:
        store = self.messages[topic]
        return store.append

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        def done() -> bool:
            self.readiness.poll()
            return predicate()

        return node_common.spin_until(self.executor, done, timeout_s)

    def wait_for_topics(self, topics: Sequence[str], timeout_s: float) -> bool:
        """WaitForTopics: at least one message on each of ``topics``."""
        return self.spin_until(lambda: all(self.messages[t] for t in topics), timeout_s)

    def decoded(self, topic: str) -> list[Any]:
        from ft_bringup.bag import decode

        return [decode(T.TOPIC_BY_NAME[topic].type_name, b) for b in self.messages[topic]]

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.context.try_shutdown()


class LaunchedGraph:
    """The separate-process graph of one scenario, started by a test (not through ``run_graph``)."""

    def __init__(self, root: Path, domain_id: int, scenario: Scenario, *, observer: bool = True,
                 peer_timeout_s: float = RELAXED_PEER_TIMEOUT_S, record: bool = True) -> None:
        from ft_scenario.scenario import dump_scenario

        self.root = root
        self.domain_id = domain_id
        self.scenario = scenario
        self.mcap_path = root / "run.mcap"
        root.mkdir(parents=True, exist_ok=True)
        dump_scenario(scenario, root / "scenario.yaml")
        self.graph_nodes = list(lockstep.GRAPH_NODES if record else lockstep.LOCKSTEP_NODES)
        common = {"extra_subscribers": 1 if observer else 0}
        overrides = {n: dict(common) for n in self.graph_nodes}
        overrides[T.SIMULATOR_NODE].update(peer_timeout_s=peer_timeout_s,
                                           wait_for_nodes=[OBSERVER] if observer else [""])
        self.params = graph_runner.write_params(root / "params", root / "scenario.yaml", self.graph_nodes,
                                                mcap_path=self.mcap_path if record else None,
                                                timing_file=root / "timing.json", overrides=overrides)
        self.observer = Observer(domain_id) if observer else None
        self.group = process_tools.ProcessGroup(env=process_tools.graph_env(domain_id), log_dir=root / "logs")
        self.codes: dict[str, int] = {}

    def start(self) -> LaunchedGraph:
        for name, argv in graph_runner._children("separate", self.graph_nodes, self.params):
            self.group.start(name, argv)
        return self

    def proc(self, name: str) -> process_tools.ManagedProcess:
        return self.group.procs[name]

    def wait_for_ready(self, timeout_s: float = START_TIMEOUT_S) -> bool:
        """ReadyToTest: every graph node (and the observer) reported ready."""
        assert self.observer is not None
        names = self.graph_nodes + [OBSERVER]
        return self.observer.spin_until(lambda: not self.observer.ready.missing(names) or self._dead(),
                                        timeout_s) and not self._dead()

    def _dead(self) -> bool:
        return any(not p.running() for p in self.group.procs.values())

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        if self.observer is not None:
            return self.observer.spin_until(predicate, timeout_s)
        deadline = time.monotonic() + timeout_s
        while not predicate() and time.monotonic() < deadline:
            time.sleep(0.05)
        return predicate()

    def wait_for_exit(self, name: str, timeout_s: float) -> int | None:
        """Exit code of ``name`` once it ends by itself (the observer keeps spinning meanwhile)."""
        p = self.proc(name)
        self.spin_until(lambda: not p.running(), timeout_s)
        return p.returncode

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Send ``sig`` to that child's own process group (only ours)."""
        os.killpg(self.proc(name).pid, sig)

    def shutdown(self) -> dict[str, int]:
        """Post-shutdown: SIGINT in the runner's order (``graph_runner.stop_graph``: the simulator, the
        other lockstep nodes, the recorder last), escalate; returns every exit code."""
        self.codes = graph_runner.stop_graph(self.group)
        if self.observer is not None:
            self.observer.close()
            self.observer = None
        return self.codes

    def logs(self) -> str:
        return "\n".join(f"--- {n} (exit {p.returncode})\n{p.tail(30)}" for n, p in self.group.procs.items())


@pytest.fixture
def launch_graph(tmp_path: Path) -> Iterator[Callable[..., LaunchedGraph]]:
    """Factory: ``launch_graph(scenario, domain_id, ...)`` starts a graph; each is torn down after the
    test."""
    graphs: list[LaunchedGraph] = []

    def start(scenario: Scenario, domain_id: int, **kwargs: Any) -> LaunchedGraph:
        g = LaunchedGraph(tmp_path / f"graph{len(graphs)}", domain_id, scenario, **kwargs)
        graphs.append(g)
        return g.start()

    yield start
    for g in graphs:
        g.shutdown()


@pytest.fixture(scope="session")
def graph_api() -> Any:
    """The helpers above for test modules (imported through a fixture, not ``from conftest import``)."""
    import types

    return types.SimpleNamespace(LaunchedGraph=LaunchedGraph, Observer=Observer, load=load, OBSERVER=OBSERVER,
                                 SHORT_FAILURE=SHORT_FAILURE, FAILURE_SCENARIO=FAILURE_SCENARIO,
                                 PAPER_UNTIL_DEGRADED=PAPER_UNTIL_DEGRADED,
                                 PAPER_TIMELINE_SCENARIO=PAPER_TIMELINE_SCENARIO, START_TIMEOUT_S=START_TIMEOUT_S,
                                 RELAXED_PEER_TIMEOUT_S=RELAXED_PEER_TIMEOUT_S, LONG=LONG)
