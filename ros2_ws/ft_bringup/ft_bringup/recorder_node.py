"""The graph's recorder: subscribes to every contract topic with ``raw=True`` and writes the serialized
bytes, untouched, into a rosbag2-grade MCAP file (``ft_bringup.bag.BagWriter``).

Times: log time = publish time = the recorder's sim clock at reception: the latest sim time it has
seen, from ``/clock`` and from the stamps of the stamped topics (/joint_states, /ft/ee_pose,
/diagnostics), read straight from the CDR bytes. That is the rosbag2 ``--use-sim-time`` rule (log time =
the recorder's /clock at reception) made independent of how late the node's own /clock subscription
is processed, and it keeps sim time monotonic: a message of step k is never logged before t_k. rclpy's
EventsExecutor cannot hand out message info (source timestamps), so the publish time repeats it.

Subscriptions keep all history (KEEP_ALL, same reliability and durability as the publishers) so that a
recorder behind the lockstep loses nothing; the offered QoS written into the channel metadata is the
publisher's contract profile.
Messages of one log time are appended together (``BATCH_MAX``, at the latest every tick of 10 ms).
On SIGINT/SIGTERM the node keeps draining until no message arrived for ``drain_idle_s`` (at most
``drain_max_s``), then attaches what the run's summary needs beyond its messages (a whole run only:
``ft_bringup.summary_inputs``, from the log so far) and closes the file (summary, footer, rosbag2
metadata).

What it lost is in the log itself: at close it adds the MCAP metadata record ``ft_recorder``
(``recorder_accounting``): ``steps`` (the distinct step stamps it saw on ``/clock``,
``/joint_states`` and ``/ft/ee_pose``), ``received.<topic>`` for every topic, and ``lost.<topic>``
for each topic that carries exactly one message per step (``ONE_PER_STEP``): steps minus received.

Parameters: ``output_path`` (required, the .mcap file), ``scenario_file`` (the filled scenario goes into
the bag's custom data ``scenario_yaml``, as the direct runner writes it),
``graph_nodes`` (the nodes whose publishers it waits for), ``drain_idle_s`` (0.3 s wall),
``drain_max_s`` (30 s wall).
"""

from __future__ import annotations

import copy
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from rclpy.context import Context
from rclpy.qos import HistoryPolicy, QoSProfile

from ft_bringup.bag import BagWriter, TopicSpec
from ft_bringup.bag.qos_yaml import qos_from_rclpy
from ft_bringup.run_log import scenario_metadata
from ft_msgs_py import topics as T
from ft_msgs_py.cdr import stamp_ns
from ft_msgs_py.message_types import message_class
from ft_node_runtime import lockstep, node_common
from ft_scenario.model import Scenario

NODE_NAME = "ft_recorder"
#: The recorder appends the messages of one log time together (one block of MCAP records: the same
#: records, a third of the cost); at most this many, and at the latest at the next tick (10 ms wall).
BATCH_MAX = 64
#: Topics whose CDR starts with a builtin_interfaces/Time (Clock, or a std_msgs/Header first).
STAMPED_TOPICS = frozenset({T.CLOCK, T.JOINT_STATES, T.EE_POSE, T.DIAGNOSTICS})
#: MarkerArray: the first marker's header stamp follows the sequence length. A marker may arrive before
#: the /clock of its step (topics are not ordered among each other), so it moves the clock too: no
#: message is logged before its own stamp.
MARKER_TOPICS = frozenset({T.ARM_MARKERS})
#: Topics with exactly one message per step (so a missing one is a lost one).
ONE_PER_STEP = (T.CLOCK, T.JOINT_STATES, T.FAULT_TRUTH, T.EE_POSE, T.SUPERVISOR_MODE)
ACCOUNTING_RECORD = "ft_recorder"

def recorder_accounting(received: Mapping[str, int], steps: int) -> dict[str, str]:
    """The ``ft_recorder`` metadata record: steps seen, messages received per topic, and lost per
    one-per-step topic (steps minus received, never negative)."""
    out = {"steps": str(steps)}
    out.update({f"received.{t}": str(n) for t, n in sorted(received.items())})
    out.update({f"lost.{t}": str(max(0, steps - int(received.get(t, 0)))) for t in ONE_PER_STEP})
    return out


@dataclass(frozen=True)
class RecordedTopic:
    """One topic to record: name, ROS type name ('pkg/msg/Type'), the publisher's QoS, and how many
    publishers readiness must see (0: do not wait for it)."""

    topic: str
    type_name: str
    qos: QoSProfile
    publishers: int = 1


class RecorderNode(node_common.GraphNode):
    """Raw subscriptions to ``topics`` -> one MCAP file."""

    def __init__(self, context: Context, topics: Sequence[RecordedTopic] | None = None, *,
                 name: str = NODE_NAME, output_path: str | None = None,
                 scenario: Scenario | None = None) -> None:
        super().__init__(name, context=context)
        path = str(self.param("output_path", output_path or ""))
        if not path:
            raise ValueError("output_path: the recorder needs a file path (parameter output_path)")
        self.drain_idle_s = float(self.param("drain_idle_s", 0.3))
        self.drain_max_s = float(self.param("drain_max_s", 30.0))
        self.drain_budget_s = self.drain_max_s
        scenario_file = str(self.param("scenario_file", ""))
        graph_nodes = [n for n in self.param("graph_nodes", [""]) if n]
        if topics is None:

            topics = recorded_topics(graph_nodes)
        if scenario is None and scenario_file:
            from ft_scenario.scenario import load_scenario

            scenario = load_scenario(scenario_file, [])
        extra = {"recorder": name} if scenario is None else scenario_metadata(scenario)
        self.scenario = scenario
        self._inputs_logged = False
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        specs = [TopicSpec(t.topic, t.type_name, qos_from_rclpy(t.qos)) for t in topics]
        self.writer = BagWriter(path, specs, metadata_extra=extra)
        self._pending: list[tuple[int, bytes]] = []  # (channel, bytes) of one log time, not yet written
        self._pending_t = 0
        self.sim_time_ns = 0
        self.last_message_wall = time.monotonic()
        self.readiness = node_common.Readiness(self)
        self.received: dict[str, int] = dict.fromkeys((t.topic for t in topics), 0)
        self.step_stamps: set[int] = set()  # the distinct stamps of /clock, /joint_states, /ft/ee_pose
        self._subs = []
        for t in topics:
            qos = copy.copy(t.qos)
            qos.history = HistoryPolicy.KEEP_ALL  # a recorder behind the lockstep queues, never drops
            if self.bus is not None and self.bus.carries(t.topic):  # composed: the nodes' bytes in-process
                sub = self.bus.subscribe(t.topic, self._callback(t.topic))
            else:
                sub = self.create_subscription(message_class(t.type_name), t.topic, self._callback(t.topic), qos,
                                               raw=True)
            self._subs.append(sub)
            self.readiness.expect_subscription(sub, t.publishers)

    def _callback(self, topic: str):  # noqa: ANN202
        channel = self.writer.channel_id(topic)
        pending = self._pending
        stamped = topic in STAMPED_TOPICS
        marker = topic in MARKER_TOPICS
        per_step = topic in (T.CLOCK, T.JOINT_STATES, T.EE_POSE)
        received = self.received
        stamps = self.step_stamps

        def on_message(data: bytes) -> None:
            received[topic] += 1
            if stamped:
                stamp = stamp_ns(data)
                if per_step:
                    stamps.add(stamp)
                if stamp > self.sim_time_ns:
                    self.sim_time_ns = stamp
            elif marker and len(data) >= 16 and data[4:8] != b"\0\0\0\0":  # a non-empty array
                stamp = stamp_ns(data, 8)
                if stamp > self.sim_time_ns:
                    self.sim_time_ns = stamp
            t = self.sim_time_ns
            if pending and (t != self._pending_t or len(pending) >= BATCH_MAX):
                self.flush()
            self._pending_t = t
            pending.append((channel, data))

        return on_message

    def flush(self) -> None:
        """Append the messages held back (those of the latest log time) to the file; the time of the
        last message is taken here (at most one tick late)."""
        if not self._pending:
            return
        if not self.writer.closed:
            self.writer.write_many(self._pending, self._pending_t)
        self._pending.clear()
        self.last_message_wall = time.monotonic()

    def tick(self) -> None:
        self.flush()
        self.readiness.poll()

    def draining(self, since_stop_s: float) -> bool:
        """Keep spinning after a stop request while messages still arrive."""
        self.flush()
        if self.writer.closed or since_stop_s >= self.drain_max_s:
            return False
        if time.monotonic() - self.last_message_wall < self.drain_idle_s:
            return True
        self.log_summary_inputs()
        return False

    def log_summary_inputs(self) -> None:
        """Once, when the drain ends: what the run's summary needs beyond its messages, computed from the
        log written so far (``ft_bringup.summary_inputs``), attached to it. Only for a whole run of a
        known scenario; otherwise (or if it fails: said on stderr) ``ft report`` computes it."""
        if self._inputs_logged or self.scenario is None or self.writer.closed:
            return
        self._inputs_logged = True
        try:
            from ft_bringup.run_record import load_run
            from ft_bringup.summary_inputs import log_summary_inputs

            self.writer.sync()  # every message so far in closed chunks, on disk
            rec = load_run(self.writer.path)
            if rec.time_s.shape[0] == rec.scenario.num_steps + 1:
                log_summary_inputs(self.writer, rec)
        except Exception as exc:  # noqa: BLE001 -- the log itself must still be closed
            print(f"[{self.get_name()}] the summary's inputs were not logged ({type(exc).__name__}: {exc}); "
                  "ft report computes them", file=sys.stderr, flush=True)

    def close(self) -> None:
        self.flush()
        if not self.writer.closed:
            self.writer.add_metadata(ACCOUNTING_RECORD, recorder_accounting(self.received, len(self.step_stamps)))
        self.writer.close()


def recorded_topics(graph_nodes: Iterable[str]) -> list[RecordedTopic]:
    """The recorder's topic list: every contract topic, in ``topics.TOPICS`` order."""
    nodes = list(graph_nodes) or list(lockstep.GRAPH_NODES)
    return [RecordedTopic(t.name, t.type_name, t.qos, lockstep.expected_publishers(t.name, nodes)) for t in T.TOPICS]


def main(argv: list[str] | None = None) -> int:
    """Console entry ``ft_recorder_node --ros-args --params-file FILE``."""
    return node_common.run_nodes(lambda ctx: [RecorderNode(ctx)], argv)


if __name__ == "__main__":
    sys.exit(main())
