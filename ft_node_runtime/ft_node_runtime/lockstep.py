"""The lockstep protocol of the graph (docs/ARCHITECTURE.md, docs/GRAPH.md): who publishes and
subscribes what, the per-step input joins of each node, and the helpers every node shell shares.

Step k (t_k = k dt):
1. simulator publishes /clock t_k, /joint_states k, /ft/fault_truth k, /ft/ee_pose k;
2. controller: sample k + desired k + mode k-1 -> /effort_controller/commands k;
3. supervisor: sample k + truth k + command k-1 -> /ft/supervisor/mode k (+ /diagnostics, /ft/events);
4. planner: sample k + mode k-1 -> /ft/desired_state k+1 (on sample 0 it first publishes desired 0);
5. simulator: once it holds command k, mode k and desired k+1 it integrates [t_k, t_{k+1}) with
   command k under mode k-1 and publishes step k+1.
Mode -1 is the supervisor's initial mode, known to every node from the scenario (``Scenario.initial_mode``);
command -1 is zero. Messages with a step (JointState stamps, mode, desired, truth) are matched by step;
commands carry theirs in their layout's label (``ft_msgs_py.foreign``); a message of a step the
lockstep cannot send now, or a second one for a step, is foreign: rejected, counted and reported.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import numpy as np

from ft_msgs_py import foreign
from ft_msgs_py import topics as T
from ft_msgs_py.message_types import message_class
from ft_msgs_py.wire import WireEncoder, decode_joint_state, float64_multiarray_data
from ft_node_runtime import local_bus, node_common
from ft_node_runtime.foreign_guard import ForeignGuard
from ft_scenario.model import Scenario

V = TypeVar("V")

#: The node names of a full graph, in start order.
GRAPH_NODES = (T.SIMULATOR_NODE, T.CONTROLLER_NODE, T.SUPERVISOR_NODE, T.PLANNER_NODE, T.RECORDER_NODE)
#: The four lockstep nodes (a graph without recorder is still a complete run).
LOCKSTEP_NODES = GRAPH_NODES[:4]


@dataclass(frozen=True)
class Endpoints:
    """Topics a node publishes and subscribes to (the recorder subscribes to every topic)."""

    publishes: tuple[str, ...]
    subscribes: tuple[str, ...]


CONTRACT: dict[str, Endpoints] = {
    T.SIMULATOR_NODE: Endpoints(
        (T.CLOCK, T.JOINT_STATES, T.FAULT_TRUTH, T.EE_POSE, T.EVENTS, T.DIAGNOSTICS, T.ARM_MARKERS),
        (T.COMMANDS, T.SUPERVISOR_MODE, T.DESIRED_STATE),
    ),
    T.CONTROLLER_NODE: Endpoints((T.COMMANDS, T.EVENTS), (T.JOINT_STATES, T.DESIRED_STATE, T.SUPERVISOR_MODE)),
    T.SUPERVISOR_NODE: Endpoints((T.SUPERVISOR_MODE, T.DIAGNOSTICS, T.EVENTS, T.RESIDUALS),
                                 (T.JOINT_STATES, T.FAULT_TRUTH, T.COMMANDS)),
    T.PLANNER_NODE: Endpoints((T.DESIRED_STATE, T.EVENTS), (T.JOINT_STATES, T.SUPERVISOR_MODE)),
    T.RECORDER_NODE: Endpoints((), tuple(t.name for t in T.TOPICS)),
}

#: Topics whose matching readiness does not wait for (the status topics: nobody's step depends on them).
NOT_AWAITED = frozenset({T.CLOCK, T.EVENTS, T.DIAGNOSTICS})


def check_graph_nodes(graph_nodes: Iterable[str]) -> list[str]:
    """Validate a ``graph_nodes`` parameter: known names, the four lockstep nodes present."""
    names = [n for n in graph_nodes if n]
    unknown = [n for n in names if n not in CONTRACT]
    if unknown:
        raise ValueError(f"graph_nodes: unknown node(s) {unknown} (known: {list(CONTRACT)})")
    missing = [n for n in LOCKSTEP_NODES if n not in names]
    if missing:
        raise ValueError(f"graph_nodes: the lockstep needs {missing} too (got {names})")
    return names


def subscriptions(node: str, scenario: Scenario | None = None) -> tuple[str, ...]:
    """The topics ``node`` subscribes to in a run of ``scenario``: the supervisor reads the fault truth
    only with the latency detector (``detection.method: latency``, the default without a scenario)."""
    subs = CONTRACT[node].subscribes
    if node == T.SUPERVISOR_NODE and scenario is not None and scenario.detection.method != "latency":
        subs = tuple(t for t in subs if t != T.FAULT_TRUTH)
    return subs


def subscribers_of(topic: str, graph_nodes: Iterable[str], scenario: Scenario | None = None) -> int:
    """How many nodes of the graph subscribe to ``topic``."""
    return sum(1 for n in graph_nodes if topic in subscriptions(n, scenario))


def publishers_of(topic: str, graph_nodes: Iterable[str]) -> int:
    """How many nodes of the graph publish ``topic``."""
    return sum(1 for n in graph_nodes if topic in CONTRACT[n].publishes)


def expected_subscribers(topic: str, graph_nodes: Iterable[str], scenario: Scenario | None = None) -> int:
    """Matched subscriptions a publisher of ``topic`` waits for before it is ready."""
    return 0 if topic in NOT_AWAITED else subscribers_of(topic, graph_nodes, scenario)


def expected_publishers(topic: str, graph_nodes: Iterable[str]) -> int:
    """Matched publishers a subscription to ``topic`` waits for before it is ready."""
    return 0 if topic in NOT_AWAITED else publishers_of(topic, graph_nodes)




@dataclass
class ArrayMessage:
    """Stands in for a std_msgs/Float64MultiArray in ``ft_msgs_py.convert.msg_to_*`` (they read ``data``)."""

    data: np.ndarray


class StepBuffer(Generic[V]):
    """Values keyed by step; ``pop`` consumes one, values of steps already consumed are refused."""

    def __init__(self, what: str) -> None:
        self.what = what
        self._values: dict[int, V] = {}
        self.consumed_below = -(2**62)
        self.has: Callable[[int], bool] = self._values.__contains__  # is a value of this step held?

    def put(self, step: int, value: V) -> bool:
        """Store ``value`` for ``step``; False (ignored) if that step was consumed already or is held."""
        if step < self.consumed_below or step in self._values:
            return False
        self._values[step] = value
        return True

    def pop(self, step: int) -> V:
        value = self._values.pop(step)
        if step >= self.consumed_below:
            self.consumed_below = step + 1
        if self._values:  # usually empty: the next step's value has not come yet
            for s in [s for s in self._values if s < self.consumed_below]:
                del self._values[s]
        return value

    def steps(self) -> list[int]:
        return sorted(self._values)

    def __len__(self) -> int:
        return len(self._values)


class CountedBuffer(Generic[V]):
    """Values without a step (commands): the i-th ``put`` is value i (i from 0)."""

    def __init__(self, what: str) -> None:
        self.what = what
        self.received = 0
        self._values: dict[int, V] = {}
        self.has: Callable[[int], bool] = self._values.__contains__  # is value ``index`` held?

    def put(self, value: V) -> int:
        index = self.received
        self._values[index] = value
        self.received += 1
        return index

    def pop(self, index: int) -> V:
        value = self._values.pop(index)
        if self._values:
            for i in [i for i in self._values if i < index]:
                del self._values[i]
        return value


@dataclass
class StepTiming:
    """Wall-time bookkeeping of the simulator's loop (for progress and ``ft bench``)."""

    start_wall: float = 0.0
    end_wall: float = 0.0
    steps: int = 0

    @property
    def loop_wall_s(self) -> float:
        return max(0.0, self.end_wall - self.start_wall)


class LockstepNode(node_common.GraphNode):
    """Base of the four lockstep nodes: parameters, the scenario, contract endpoints with readiness.

    Parameters (all nodes): ``scenario_file`` (the resolved scenario YAML, required unless a scenario
    is passed in), ``graph_nodes`` (the nodes of this graph; readiness waits for their endpoints),
    ``extra_subscribers`` (outside subscriptions each contract publisher also waits for, default 0: a
    test's observer), ``use_sim_time`` (true in every shipped parameter file).
    """

    def __init__(self, name: str, context: Any, scenario: Scenario | None = None) -> None:
        super().__init__(name, context=context)
        scenario_file = str(self.param("scenario_file", ""))
        self.graph_nodes = check_graph_nodes(self.param("graph_nodes", list(GRAPH_NODES)))
        if scenario is None:
            if not scenario_file:
                raise ValueError(f"{name}: parameter scenario_file is empty (path to the scenario YAML)")
            from ft_scenario.scenario import load_scenario

            scenario = load_scenario(scenario_file, [])
        self.scenario = scenario
        if not self.get_parameter("use_sim_time").value:
            self.get_logger().warning("use_sim_time is false: the graph's nodes are meant to run on /clock")
        self.joint_names = list(scenario.robot.joint_names)
        self.n = len(self.joint_names)
        self.dt_s = float(scenario.run.dt_s)
        self.extra_subscribers = int(self.param("extra_subscribers", 0))
        if self.extra_subscribers < 0:
            raise ValueError(f"extra_subscribers: must be >= 0 (got {self.extra_subscribers})")
        self.readiness = node_common.Readiness(self)
        self.next_step = 0
        self.wire = WireEncoder(self.joint_names, self.dt_s)  # the per-step messages as CDR bytes
        self.foreign = ForeignGuard(self)  # rejected messages (ft_msgs_py.foreign)

    def contract_publisher(self, topic: str):  # noqa: ANN201
        """A publisher of a contract topic; readiness waits for its subscribers in the graph plus
        ``extra_subscribers`` outside ones (not on /clock)."""
        info = T.TOPIC_BY_NAME[topic]
        pub = self.create_publisher(message_class(info.type_name), topic, info.qos)
        if self.bus is not None and self.bus.carries(topic):
            pub = self.bus.publisher(pub)
        extra = 0 if topic == T.CLOCK else self.extra_subscribers
        self.readiness.expect_publisher(pub, expected_subscribers(topic, self.graph_nodes, self.scenario) + extra)
        return pub

    def contract_subscription(self, topic: str, callback: Any, raw: bool = False):  # noqa: ANN201
        """A subscription to a contract topic (``raw``: the callback gets the CDR bytes); in-process
        (no DDS endpoint) when the node is on a bus that carries ``topic`` (raw only)."""
        info = T.TOPIC_BY_NAME[topic]
        if raw and self.bus is not None and self.bus.carries(topic):
            sub = self.bus.subscribe(topic, callback)
        else:
            sub = self.create_subscription(message_class(info.type_name), topic, callback, info.qos, raw=raw)
        self.readiness.expect_subscription(sub, expected_publishers(topic, self.graph_nodes))
        return sub

    def publish_record(self, pub: Any, data: bytes, record: Any) -> None:
        """Publish ``data``, the CDR bytes of ``record``: subscribers in this process (the bus) read
        ``record`` itself (``local_bus.publish``), DDS subscribers the bytes. Nobody may change it."""
        local_bus.publish(pub, data, record)

    # --- inputs joined by step: every node's subscriptions go through these ---------------------
    def advance(self) -> None:
        """Compute and publish every step whose inputs are all in (each node's own)."""
        raise NotImplementedError

    def _record_of(self) -> Callable[[str, bytes], Any]:
        """``record_of(topic, cdr)``: the record a publisher in this process put on the bus with these
        very bytes (or that another subscriber decoded from them), else None; over DDS always None
        (every subscription decodes its own bytes)."""
        return (lambda topic, cdr: None) if self.bus is None else self.bus.record_of

    def _keep_record(self, topic: str, cdr: bytes, record: V) -> V:
        """``record`` decoded from ``cdr``: on a bus, shared with the process's other subscribers."""
        return record if self.bus is None else self.bus.keep_record(topic, cdr, record)

    def accept(self, topic: str, step: int, put: Callable[[int, Any], bool], value: Any) -> bool:
        """Keep ``value`` of ``step`` if the lockstep can send that step now and none is held or
        consumed; otherwise it is a foreign message: counted and reported, never applied
        (``ft_msgs_py.foreign``)."""
        if not foreign.in_window(step, self.next_step):
            self.foreign.reject(topic, f"step {step} while at step {self.next_step}")
            return False
        if not put(step, value):
            self.foreign.reject(topic, f"a second message for step {step}")
            return False
        return True

    def subscribe_samples(self, buffer: StepBuffer) -> None:
        """``/joint_states`` (raw CDR, ``wire.decode_joint_state``) into ``buffer`` by step, then ``advance()``."""
        topic = T.JOINT_STATES
        record_of, put, advance, accept = self._record_of(), buffer.put, self.advance, self.accept

        def on_cdr(cdr: bytes) -> None:
            sample = record_of(topic, cdr)
            if sample is None:
                try:
                    sample = self._keep_record(topic, cdr, decode_joint_state(cdr, self.dt_s))
                except ValueError as exc:
                    self.foreign.reject(topic, f"malformed: {exc}")
                    return
            if accept(topic, sample.step, put, sample):
                advance()

        self.contract_subscription(T.JOINT_STATES, on_cdr, raw=True)

    def subscribe_stepped(self, topic: str, buffer: StepBuffer, decode: Any, min_step: int = -1) -> None:
        """A labelled Float64MultiArray topic (mode, desired state, fault truth; raw CDR) into ``buffer``
        by the step it carries, decoded by ``decode(msg, n)``; steps below ``min_step`` are not kept."""
        record_of, put, advance, accept = self._record_of(), buffer.put, self.advance, self.accept

        def on_cdr(cdr: bytes) -> None:
            item = record_of(topic, cdr)
            if item is None:
                msg = self.array_message(cdr, topic)
                if msg is None:
                    return
                try:
                    item = self._keep_record(topic, cdr, decode(msg, self.n))
                except ValueError as exc:
                    self.foreign.reject(topic, f"malformed: {exc}")
                    return
            if item.step < min_step:
                return
            if accept(topic, item.step, put, item):
                advance()

        self.contract_subscription(topic, on_cdr, raw=True)

    def subscribe_commands(self, buffer: StepBuffer) -> None:
        """``/effort_controller/commands`` into ``buffer`` by the step in their layout's label
        (``ft_msgs_py.foreign``). A command of the graph's controller with a wrong length still counts,
        as NaNs, which the simulator core's guard turns into a safe stop; one without a step is foreign."""
        from ft_msgs_py import convert

        topic = T.COMMANDS
        record_of, put, accept = self._record_of(), buffer.put, self.accept

        def on_cdr(cdr: bytes) -> None:
            step = foreign.command_step(cdr)
            if step is None:
                self.foreign.reject(topic, "no step in its layout (not the graph's controller)")
                return
            command = record_of(topic, cdr)
            if command is None:
                msg = self.array_message(cdr, topic)
                command = np.full(self.n, np.nan) if msg is None else self._keep_record(
                    topic, cdr, convert.msg_to_command(msg, self.n))
            if accept(topic, step, put, command):
                self.advance()

        self.contract_subscription(T.COMMANDS, on_cdr, raw=True)

    def array_message(self, cdr: bytes, topic: str) -> ArrayMessage | None:
        """A raw Float64MultiArray as ``ArrayMessage`` for ``convert``; None (counted as foreign) if malformed."""
        try:
            return ArrayMessage(float64_multiarray_data(cdr))
        except ValueError as exc:
            self.foreign.reject(topic, f"malformed: {exc}")
            return None

    def tick(self) -> None:
        self.readiness.poll()
        if self.foreign.counts:
            self.foreign.tick()

    def flush_publishers(self, timeout_s: float = 1.0) -> None:
        """The last FOREIGN_MESSAGE counts first, then wait for the acknowledgements."""
        if self.foreign.counts:
            self.foreign.tick(final=True)
        super().flush_publishers(timeout_s)
