"""Shared helpers of the graph's nodes: context and signal handling, the executor loop, readiness.

Every node process runs ``run_nodes``: a private ``rclpy.Context`` initialised from the command line
(``--ros-args --params-file ...``) with rclpy's own signal handlers disabled; SIGINT and SIGTERM only
set a flag, the loop notices it within one ``TICK_PERIOD_S`` slice of spinning (the executor handles
every event of the slice without returning to Python: a ``spin_once`` per message cost the composed
process about a fifth of its time; ``SliceTimer`` ends a slice that events would keep going; in the
composed process the slices deliver the ``LocalBus``'s messages), marks every node ``stopping``,
drains, waits for its reliable subscribers' acknowledgements, destroys the nodes, shuts the context
down and returns 0. A node ends the process earlier by setting ``finished`` / ``exit_code``.

Readiness (the graph's ReadyToTest): a node is ready once each of its publishers is matched with at
least the subscriptions the graph contract expects, and each of its subscriptions with at least one
publisher; it then publishes its name once on ``READY_TOPIC`` (reliable, transient local, so late
joiners see it). The simulator starts step 0 only when every node of ``graph_nodes`` reported ready.
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from rclpy.task import Future
from std_msgs.msg import String

from ft_node_runtime.local_bus import LocalPublisher, LocalSubscription, bus_of

#: Readiness reports of the graph's nodes (std_msgs/String, data = node name).
READY_TOPIC = "/ft/graph/ready"
READY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=32,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: Exit codes of the node processes and of ``ft run --runner graph``.
EXIT_OK = 0
EXIT_PEER_TIMEOUT = 3  # a peer stopped answering: safe brake, run aborted
EXIT_STARTUP_TIMEOUT = 4  # the graph never became ready
EXIT_ERROR = 5  # an exception in a node (bad parameter, core error)

#: spin_once timeout [s wall]: the longest a SIGINT/SIGTERM waits to be noticed.
SPIN_TIMEOUT_S = 0.05
#: Period [s wall] of the nodes' ``tick()`` (peer timeouts, readiness) in the executor loop.
TICK_PERIOD_S = 0.01
#: While in-process messages keep the loop busy (``LocalBus``), how often [s wall] it still lets DDS
#: events in (outside nodes, services): one ``spin_once`` per period.
BUS_DDS_PERIOD_S = 0.1
#: Longest wait [s wall] at the end for the reliable subscribers (the recorder) to acknowledge what a
#: node published: a sample not yet acknowledged is lost with its writer. A recorder behind a loaded
#: machine can be a second or more behind; below the teardown watchdog's budget.
FLUSH_TIMEOUT_S = 4.0
#: Longest teardown [s wall] once the loop (and a recorder's drain) ended: publishers flushed, files
#: closed, executor and nodes destroyed, context shut down. DDS teardown can block in C, where no
#: signal reaches Python; past this the watchdog prints where it hung and ends the process with the
#: code it would have returned. Below the orchestrator's 10 s wait before it escalates to SIGTERM.
TEARDOWN_WATCHDOG_S = 6.0


class TeardownWatchdog:
    """Ends the process (``os._exit(code)``) when a deadline passes before ``done()``; ``phase`` names
    the step in progress, printed with every thread's Python stack when it fires.

    ``arm(timeout_s)`` sets the deadline to now + ``timeout_s`` unless an earlier one is set. The
    node loop arms it when the loop ends; ``arm_on_signals`` also arms it from a thread woken by
    SIGINT/SIGTERM through ``signal.set_wakeup_fd``, which works while the main thread is blocked in
    C code (where Python signal handlers never run).

    A C call can also block while holding the GIL (Fast DDS's participant teardown waiting for a
    callback that waits for the GIL), and then no Python thread runs. So every ``arm`` also sets two
    deadlines that need no interpreter: ``faulthandler`` prints every thread's stack at the deadline
    + ``NATIVE_GRACE_S`` / 2, and a POSIX timer (``native_exit_timer``) calls ``_exit(code)`` at the
    deadline + ``NATIVE_GRACE_S``.
    """

    #: How long after the Python deadline the interpreter-free exit comes [s].
    NATIVE_GRACE_S = 1.0

    def __init__(self, label: str) -> None:
        import threading

        from ft_node_runtime.native_exit_timer import NativeExitTimer

        self.label = label
        self.phase = "loop"
        self._code = EXIT_OK
        self._cond = threading.Condition()
        self._deadline: float | None = None
        self._armed_for = 0.0
        self._done = False
        self._native = NativeExitTimer()
        self._thread = threading.Thread(target=self._watch, name="teardown-watchdog", daemon=True)
        self._thread.start()

    @property
    def code(self) -> int:
        """The exit code a forced exit ends the process with."""
        return self._code

    @code.setter
    def code(self, value: int) -> None:
        with self._cond:
            changed = value != self._code
            self._code = value
            if changed and self._deadline is not None and not self._done:
                self._arm_native()

    def arm(self, timeout_s: float) -> None:
        with self._cond:
            deadline = time.monotonic() + timeout_s
            if self._deadline is None or deadline < self._deadline:
                self._deadline, self._armed_for = deadline, timeout_s
                self._cond.notify_all()
                self._arm_native()

    def _arm_native(self) -> None:
        """The interpreter-free stack dump and exit for the current deadline and code (under _cond)."""
        import faulthandler

        assert self._deadline is not None
        left = max(self._deadline - time.monotonic(), 0.0)
        try:
            faulthandler.dump_traceback_later(left + self.NATIVE_GRACE_S / 2, exit=False, file=sys.stderr)
        except (ValueError, OSError, AttributeError):  # no usable stderr (closed, replaced by an object)
            pass
        self._native.arm(left + self.NATIVE_GRACE_S, self._code)

    def arm_on_signals(self, timeout_s: float) -> bool:
        """Arm with ``timeout_s`` when SIGINT or SIGTERM arrives (main thread only; False elsewhere)."""
        import os
        import threading

        if threading.current_thread() is not threading.main_thread():
            return False
        read_fd, write_fd = os.pipe()
        os.set_blocking(write_fd, False)
        signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)

        def wait_for_signal() -> None:
            try:
                os.read(read_fd, 1)
            except OSError:
                return
            self.arm(timeout_s)

        threading.Thread(target=wait_for_signal, name="teardown-watchdog-signal", daemon=True).start()
        return True

    def _watch(self) -> None:
        import faulthandler
        import os

        with self._cond:
            while not self._done:
                if self._deadline is None:
                    self._cond.wait()
                    continue
                left = self._deadline - time.monotonic()
                if left <= 0:
                    break
                self._cond.wait(left)
            if self._done:
                return
        print(f"{self.label}: warning: stopping took more than {self._armed_for:g} s (hung in {self.phase}); "
              f"forcing exit with code {self._code}", file=sys.stderr, flush=True)
        faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
        sys.stderr.flush()
        sys.stdout.flush()
        os._exit(self._code)

    def done(self) -> None:
        import faulthandler

        with self._cond:
            self._done = True
            self._cond.notify_all()
            self._native.cancel()
            if self._deadline is not None:
                faulthandler.cancel_dump_traceback_later()


class StopRequest:
    """Set by SIGINT/SIGTERM (``install``); the executor loops poll it."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, object] = {}

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def _handler(self, signum: int, _frame: FrameType | None) -> None:
        self.signum = signum

    def install(self) -> StopRequest:
        """Take over SIGINT and SIGTERM (main thread only; elsewhere a no-op: only ``signum`` works)."""
        import threading

        if threading.current_thread() is not threading.main_thread():
            return self
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._handler)
        return self

    def restore(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)  # type: ignore[arg-type]
        self._previous.clear()


def init_context(args: Sequence[str] | None = None, domain_id: int | None = None) -> Context:
    """A fresh, initialised ``Context`` (``args`` may hold ``--ros-args ...``); no rclpy signal handlers."""
    context = Context()
    rclpy.init(args=list(args) if args is not None else None, context=context, domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    return context


def make_executor(context: Context, kind: str = "events") -> Executor:
    """``events``: rclpy's EventsExecutor (driven by ``spin_once`` only); ``single``: SingleThreaded."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    if kind == "single":
        return SingleThreadedExecutor(context=context)
    raise ValueError(f"executor: expected 'events' or 'single', got {kind!r}")


def spin_until(executor: Executor, predicate: Callable[[], bool], timeout_s: float,
               stop: StopRequest | None = None, spin_timeout_s: float = SPIN_TIMEOUT_S) -> bool:
    """Spin until ``predicate()`` is true (returns True), ``timeout_s`` wall passed or a stop request."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if (stop is not None and stop.requested) or time.monotonic() >= deadline:
            return predicate()
        executor.spin_once(timeout_sec=spin_timeout_s)
    return True


@dataclass
class Expectation:
    """What one endpoint needs to be matched: a publisher with >= ``count`` subscriptions, or a
    subscription with >= ``count`` publishers."""

    endpoint: Publisher | Subscription | LocalPublisher | LocalSubscription
    count: int
    topic: str

    def matched(self) -> int:
        if isinstance(self.endpoint, Publisher | LocalPublisher):
            return self.endpoint.get_subscription_count()
        return self.endpoint.get_publisher_count()

    def met(self) -> bool:
        return self.matched() >= self.count


@dataclass
class Readiness:
    """A node's readiness gate: expectations on its endpoints, then one report on ``READY_TOPIC``."""

    node: Node
    expectations: list[Expectation] = field(default_factory=list)
    reported: bool = False
    publisher: Publisher | None = None

    def expect_publisher(self, pub: Publisher | LocalPublisher, subscribers: int) -> None:
        if subscribers > 0:
            self.expectations.append(Expectation(pub, subscribers, pub.topic_name))

    def expect_subscription(self, sub: Subscription | LocalSubscription, publishers: int = 1) -> None:
        if publishers > 0:
            self.expectations.append(Expectation(sub, publishers, sub.topic_name))

    def unmet(self) -> list[str]:
        return [f"{e.topic} ({e.matched()}/{e.count})" for e in self.expectations if not e.met()]

    def poll(self) -> bool:
        """True once every expectation is met; reports readiness (once) at that moment."""
        if self.reported:
            return True
        if self.unmet():
            return False
        if self.publisher is None:
            self.publisher = self.node.create_publisher(String, READY_TOPIC, READY_QOS)
        self.publisher.publish(String(data=self.node.get_name()))
        self.reported = True
        return True


class ReadyListener:
    """Collects the names reported on ``READY_TOPIC`` (the graph's ReadyToTest)."""

    def __init__(self, node: Node) -> None:
        self.names: set[str] = set()
        self.sub = node.create_subscription(String, READY_TOPIC, self._on_ready, READY_QOS)

    def _on_ready(self, msg: String) -> None:
        self.names.add(msg.data)

    def missing(self, required: Iterable[str]) -> list[str]:
        return sorted(set(required) - self.names)


class GraphNode(Node):
    """Base of the graph's nodes: ``finished``/``exit_code`` end the process; ``tick()`` runs every
    ``TICK_PERIOD_S`` from the executor loop (timeouts, readiness polling)."""

    def __init__(self, name: str, *, context: Context, **kwargs: object) -> None:
        super().__init__(name, context=context, **kwargs)  # type: ignore[arg-type]
        self.finished = False
        self.exit_code = EXIT_OK
        #: Set by the loop when it ends (a signal, or a node finished): from then on a node only drains
        #: what is in flight and starts no new work (the simulator publishes no further step).
        self.stopping = False
        #: In-process delivery of the contract topics (the composed layout), or None (DDS only).
        self.bus = bus_of(context)

    def tick(self) -> None:
        """Called by the executor loop every TICK_PERIOD_S (override)."""

    #: Longest ``draining`` after a stop request [s wall] (the teardown watchdog allows it on top).
    drain_budget_s = 0.0

    def draining(self, since_stop_s: float) -> bool:
        """After a stop request: True while the node still needs to spin (a recorder draining)."""
        return False

    def flush_publishers(self, timeout_s: float = 1.0) -> None:
        """Wait (bounded) until every reliable subscriber acknowledged what this node published."""
        from rclpy.duration import Duration

        deadline = time.monotonic() + timeout_s
        for pub in list(self.publishers):
            left = deadline - time.monotonic()
            if left <= 0:
                break
            try:
                pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
            except Exception:  # noqa: BLE001 -- best effort publishers, destroyed handles
                pass

    def close(self) -> None:
        """Release what the node holds (files) before it is destroyed (override)."""

    def finish(self, exit_code: int = EXIT_OK) -> None:
        self.finished = True
        self.exit_code = exit_code

    def param(self, name: str, default: object) -> object:
        """Declare (if needed) and read one parameter."""
        if not self.has_parameter(name):
            from rcl_interfaces.msg import ParameterDescriptor

            self.declare_parameter(name, default, ParameterDescriptor(dynamic_typing=True))
        value = self.get_parameter(name).value
        if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if value is None or (default is not None and type(value) is not type(default)
                             and not (isinstance(default, list) and isinstance(value, list | tuple))):
            raise ValueError(f"parameter {name}: expected {type(default).__name__}, got {value!r}")
        return value


class SliceTimer:
    """Ends each executor slice within ``period_s`` wall, even while events keep coming.

    rclpy's EventsExecutor checks the timeout of ``spin_until_future_complete`` only when it runs out
    of events: in a process whose nodes keep each other busy (the composed layout over DDS) one call
    lasted the whole run, so no signal, tick or peer timeout was seen until it ended. A steady-clock
    timer of the process completes the slice's future instead.
    """

    def __init__(self, node: Node, period_s: float) -> None:
        from rclpy.clock import Clock, ClockType

        self.future = Future()
        self.timer = node.create_timer(period_s, self._fire, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _fire(self) -> None:
        if not self.future.done():
            self.future.set_result(None)

    def next(self, future: Future | None = None) -> Future:
        """The future of the next slice (``future``, e.g. the bus's wake-up, or a new one)."""
        self.future = Future() if future is None else future
        return self.future


def run_nodes(build: Callable[[Context], list[GraphNode]], argv: Sequence[str] | None = None, *,
              executor_kind: str = "events", finish_when: str = "any") -> int:
    """The main loop of a node process: returns the exit code (0 on SIGINT/SIGTERM).

    ``build(context)`` makes the nodes; ``finish_when``: ``any`` = end when one node finished (the
    largest exit code wins), ``never`` = only on a signal.
    """
    argv = list(sys.argv if argv is None else argv)
    stop = StopRequest().install()
    context = init_context(argv)
    nodes: list[GraphNode] = []
    executor: Executor | None = None
    code = EXIT_OK
    watchdog = TeardownWatchdog(Path(argv[0]).name if argv else "node")
    try:
        nodes = build(context)
        drain_s = max((n.drain_budget_s for n in nodes), default=0.0)
        watchdog.arm_on_signals(TEARDOWN_WATCHDOG_S + drain_s)
        executor = make_executor(context, executor_kind)
        for node in nodes:
            executor.add_node(node)
        next_tick = 0.0
        # spin for at most TICK_PERIOD_S at a time: the events between stay in the executor
        slices = SliceTimer(nodes[0], TICK_PERIOD_S) if nodes else None
        bus = bus_of(context)
        next_dds = 0.0
        while not stop.requested:
            if bus is None:
                executor.spin_until_future_complete(slices.next() if slices else Future(),
                                                    timeout_sec=TICK_PERIOD_S)
            elif bus.pending():  # in-process messages for a slice; what came over DDS now and then
                bus.refresh_outside()
                bus.drain(time.monotonic() + TICK_PERIOD_S)
                if time.monotonic() >= next_dds:  # a spin_once costs up to 0.6 ms here
                    next_dds = time.monotonic() + BUS_DDS_PERIOD_S
                    executor.spin_once(timeout_sec=0)
            else:  # idle: DDS events until a callback queues an in-process message
                wake = bus.wake_future()
                executor.spin_until_future_complete(slices.next(wake) if slices else wake,
                                                    timeout_sec=TICK_PERIOD_S)
            now = time.monotonic()
            if now >= next_tick:  # timeouts and readiness need no finer grain than TICK_PERIOD_S
                next_tick = now + TICK_PERIOD_S
                for node in nodes:
                    node.tick()
            if finish_when == "any" and any(n.finished for n in nodes):
                code = max(n.exit_code for n in nodes if n.finished)
                break
        for node in nodes:
            node.stopping = True
        watchdog.code = code
        watchdog.phase = "drain"
        watchdog.arm(TEARDOWN_WATCHDOG_S + drain_s)
        stopped_at = time.monotonic()
        if bus is not None:  # what the nodes published last still reaches the recorder
            bus.drain(stopped_at + TEARDOWN_WATCHDOG_S / 2)
        while any(n.draining(time.monotonic() - stopped_at) for n in nodes):
            if bus is not None and bus.pending():
                bus.drain(time.monotonic() + SPIN_TIMEOUT_S)
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
        watchdog.phase = "flush_publishers"
        watchdog.arm(TEARDOWN_WATCHDOG_S)
        for node in nodes:
            node.flush_publishers(FLUSH_TIMEOUT_S)
    except Exception as exc:  # noqa: BLE001 -- report, then exit non-zero
        import traceback

        if not isinstance(exc, ValueError):  # bad input says it all in one line; a bug needs the trace
            traceback.print_exc()
        print(f"{Path(argv[0]).name}: error: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
        code = EXIT_ERROR
    finally:
        watchdog.code = code
        watchdog.arm(TEARDOWN_WATCHDOG_S)
        watchdog.phase = "close"
        for node in nodes:
            try:
                node.close()
            except Exception as exc:  # noqa: BLE001
                print(f"[{node.get_name()}] close failed: {exc}", file=sys.stderr, flush=True)
        watchdog.phase = "executor.shutdown"
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        watchdog.phase = "destroy_node"
        for node in nodes:
            node.destroy_node()
        watchdog.phase = "context shutdown"
        if context.ok():
            context.try_shutdown()
        watchdog.done()
        # the handlers stay: a second SIGINT/SIGTERM during the interpreter's exit must not turn exit 0
        # into a KeyboardInterrupt or a death by signal
    return code
