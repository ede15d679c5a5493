"""``ft replay``: republish a run log on live topics with its recorded timing, like ``ros2 bag play``.

Each message goes out as its recorded CDR bytes (``Publisher.publish(bytes)``) on its recorded topic,
with the QoS recorded in the channel metadata (``offered_qos_profiles``), at wall time
``start + (log_time - first_log_time) / rate``. A message ahead of its time waits; a message that is
due (the player fell behind) is published at once; nothing is ever dropped or skipped. The progress
line on stderr shows the achieved real-time factor (sim seconds replayed per wall second). Measured
here (2 cores, one raw subscriber): the 10.8 s paper log (75,726 messages, 7 k per sim second)
replays at factor 1.00 at ``--rate 1``; flat out (``--rate 100``) the player reaches about 100 k
messages/s (factor ~15). Subscribers whose QoS keeps fewer messages than they lag behind lose the
oldest ones: the recorded ``/clock`` is reliable with depth 1, so a slow ``/clock`` subscriber sees
only the latest time (as with any ``/clock`` publisher); the lockstep topics keep 1000.

``/clock`` (``--clock``): ``auto`` (default) republishes the recorded ``/clock`` messages if the log
has that topic, otherwise it publishes a generated ``rosgraph_msgs/Clock`` = log time before the
first message of each new log time (what rosbag2's player does with ``--clock``); never both.
``recorded`` / ``generated`` force one, ``off`` publishes no ``/clock``. ``--topics`` selects the
other topics (``/clock`` follows ``--clock`` whether listed or not). ``--loop`` repeats (the clock
jumps back at each pass) until SIGINT/SIGTERM.

No executor is needed: the player has no subscriptions, and publishing and endpoint matching run in
the middleware's threads. ``--wait-for-subscribers TOPIC`` (repeatable, or ``all``) holds the first
message until each named topic has a matched subscription; at the end the player waits (up to
``--ack-timeout``) until reliable subscribers acknowledged everything, so a finite replay is complete.

Exit codes (``ft_bringup.exit_codes``): 0 done; 130 stopped by SIGINT/SIGTERM (also ``--loop``); 1 no
subscriber within ``--wait-timeout``;
2 missing/corrupt log or bad arguments (one line on stderr). ``--rerun supervisor`` re-runs the
supervisor core offline instead (``ft_bringup.rerun``).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ft_bringup.bag import qos_yaml
from ft_bringup.bag.reader import ScanState, scan

CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
CLOCK_MODES = ("auto", "recorded", "generated", "off")
PROGRESS_PERIOD_S = 0.5  # wall time between progress lines
SLEEP_SLICE_S = 0.05  # longest sleep between checks of the stop flag [s wall]


class ReplayError(ValueError):
    """A log that cannot be replayed, or bad arguments (one line)."""


@dataclass
class LoggedTopic:
    """A recorded channel: name, ROS type ('pkg/msg/Type') and its offered QoS profiles (dicts)."""

    name: str
    type_name: str
    qos: list[dict[str, Any]]


@dataclass
class ReplayLog:
    """The messages of a log in log-time order (file order for equal times): (topic, log time [ns],
    CDR bytes)."""

    path: Path
    topics: dict[str, LoggedTopic]
    messages: list[tuple[str, int, bytes]]
    truncated: bool = False
    error: str | None = None
    counts: dict[str, int] = field(default_factory=dict)
    clock: str = "auto"  # the --clock mode the log was loaded for

    @property
    def start_ns(self) -> int:
        return min(t for _, t, _ in self.messages)

    @property
    def end_ns(self) -> int:
        return max(t for _, t, _ in self.messages)


def load_replay_log(path: str | Path, topics: list[str] | None = None, clock: str = "auto") -> ReplayLog:
    """Read the messages of ``path`` on ``topics`` (None: all) plus, for ``clock`` auto/recorded, the
    recorded ``/clock`` (for off/generated it is left out, even if listed). ReplayError if the file is
    missing, not MCAP, holds no readable message on the selected topics, or lacks a listed topic."""
    p = Path(path)
    if not p.is_file():
        raise ReplayError(f"{p}: no such file")
    if clock not in CLOCK_MODES:
        raise ReplayError(f"--clock: expected one of {', '.join(CLOCK_MODES)}, got {clock!r}")
    state = ScanState(p)
    wanted = None if topics is None else set(topics) | {CLOCK_TOPIC}
    excluded = {CLOCK_TOPIC} if clock in ("off", "generated") else set()
    messages: list[tuple[str, int, bytes]] = []
    topic_of: dict[int, str | None] = {}
    try:
        for msg in scan(p, state):
            topic = topic_of.get(msg.channel_id, "")
            if topic == "":
                ch = state.channels.get(msg.channel_id)
                keep = ch is not None and (wanted is None or ch.topic in wanted) and ch.topic not in excluded
                topic = ch.topic if keep else None
                topic_of[msg.channel_id] = topic
            if topic is not None:
                messages.append((topic, int(msg.log_time), bytes(msg.data)))
    except (OSError, ValueError) as exc:
        raise ReplayError(f"{p}: cannot read the log ({exc})") from None
    logged: dict[str, LoggedTopic] = {}
    for ch in state.channels.values():
        try:
            qos = qos_yaml.parse_profiles(ch.metadata.get("offered_qos_profiles", ""))
        except (ValueError, yaml.YAMLError) as exc:
            raise ReplayError(f"{p}: topic {ch.topic}: bad offered_qos_profiles ({exc})") from None
        logged[ch.topic] = LoggedTopic(ch.topic, state.type_name(ch), qos)
    if topics is not None:
        missing = sorted(set(topics) - set(logged))
        if missing:
            raise ReplayError(f"{p}: --topics {', '.join(missing)}: not in the log (it has "
                              f"{', '.join(sorted(logged)) or 'no topics'})")
    if not messages:
        why = f" ({state.error})" if state.error else ""
        raise ReplayError(f"{p}: no messages to replay{why}")
    for name in {t for t, _, _ in messages}:
        if not logged[name].type_name:
            raise ReplayError(f"{p}: topic {name}: no schema (message type unknown)")
    messages.sort(key=lambda m: m[1])  # log-time order, as rosbag2 plays (stable: file order for ties)
    counts: dict[str, int] = {}
    for t, _, _ in messages:
        counts[t] = counts.get(t, 0) + 1
    return ReplayLog(p, {k: v for k, v in logged.items() if k in counts}, messages,
                     truncated=state.truncated or not state.has_footer, error=state.error, counts=counts,
                     clock=clock)


def qos_to_rclpy(profiles: list[dict[str, Any]]) -> Any:
    """One rclpy QoSProfile for the recorded offers (as rosbag2's player adapts them): reliable only if
    every offer was, transient local only if every offer was, the deepest history; defaults if none."""
    from rclpy.duration import Duration  # noqa: PLC0415
    from rclpy.qos import (  # noqa: PLC0415
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    offers = [qos_yaml.normalize_qos(p) for p in profiles] or [qos_yaml.default_qos()]
    first = offers[0]

    def duration(d: dict[str, int]) -> Any:
        ns = d["sec"] * 1_000_000_000 + d["nsec"]
        return Duration() if ns >= qos_yaml.INFINITE_NS else Duration(nanoseconds=ns)

    reliability = first["reliability"]
    if len(offers) > 1:
        reliability = "reliable" if all(o["reliability"] == "reliable" for o in offers) else "best_effort"
    durability = first["durability"]
    if len(offers) > 1:
        durability = "transient_local" if all(o["durability"] == "transient_local" for o in offers) \
            else "volatile"
    return QoSProfile(
        history=HistoryPolicy[first["history"].upper()],
        depth=max(max(o["depth"] for o in offers), 1),
        reliability=ReliabilityPolicy[reliability.upper()],
        durability=DurabilityPolicy[durability.upper()],
        deadline=duration(first["deadline"]),
        lifespan=duration(first["lifespan"]),
        liveliness=LivelinessPolicy[first["liveliness"].upper()],
        liveliness_lease_duration=duration(first["liveliness_lease_duration"]),
        avoid_ros_namespace_conventions=first["avoid_ros_namespace_conventions"],
    )


def clock_source(log: ReplayLog, mode: str) -> str:
    """'recorded', 'generated' or 'off' for ``--clock mode`` on this log."""
    if mode not in CLOCK_MODES:
        raise ReplayError(f"--clock: expected one of {', '.join(CLOCK_MODES)}, got {mode!r}")
    has = log.counts.get(CLOCK_TOPIC, 0) > 0
    if mode == "auto":
        return "recorded" if has else "generated"
    if mode == "recorded" and not has:
        raise ReplayError(f"{log.path}: --clock recorded: the log has no {CLOCK_TOPIC} messages")
    return mode


def _clock_bytes(t_ns: int) -> bytes:
    from rclpy.serialization import serialize_message  # noqa: PLC0415

    from ft_msgs_py.convert import clock_msg  # noqa: PLC0415

    return serialize_message(clock_msg(t_ns))


@dataclass
class ReplayStats:
    """What one replay did: messages published, passes, wall time [s], sim time replayed [s]."""

    published: int = 0
    passes: int = 0
    wall_s: float = 0.0
    sim_s: float = 0.0

    @property
    def real_time_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("nan")


class Player:
    """Publishes a ReplayLog on a node; ``run`` blocks until done or ``stop.requested``."""

    def __init__(self, node: Any, log: ReplayLog, *, rate: float = 1.0, progress: bool = True) -> None:
        from ft_msgs_py.message_types import message_class  # noqa: PLC0415

        if not rate > 0.0:
            raise ReplayError(f"--rate: expected a number > 0, got {rate!r}")
        self.node = node
        self.log = log
        self.rate = float(rate)
        self.clock = clock_source(log, log.clock)
        self.progress = progress
        self.publishers: dict[str, Any] = {}
        for name, count in log.counts.items():
            if name == CLOCK_TOPIC and self.clock != "recorded":
                continue
            topic = log.topics[name]
            if count:
                self.publishers[name] = node.create_publisher(message_class(topic.type_name), name,
                                                              qos_to_rclpy(topic.qos))
        if self.clock == "generated":
            from ft_msgs_py.topics import CLOCK_QOS  # noqa: PLC0415

            self.publishers[CLOCK_TOPIC] = node.create_publisher(message_class(CLOCK_TYPE), CLOCK_TOPIC,
                                                                 CLOCK_QOS)
        self.schedule = [m for m in log.messages if m[0] in self.publishers]
        if not self.schedule:
            raise ReplayError(f"{log.path}: nothing to replay (topics {', '.join(sorted(log.counts))}, "
                              f"--clock {log.clock})")
        self.stats = ReplayStats()

    def wait_for_subscribers(self, topics: list[str], timeout_s: float, stop: Any) -> list[str]:
        """Wait until each of ``topics`` ('all' = every published topic) has a matched subscription;
        returns the topics still without one (empty = all matched)."""
        names = list(self.publishers) if "all" in topics else list(topics)
        unknown = [t for t in names if t not in self.publishers]
        if unknown:
            raise ReplayError(f"--wait-for-subscribers {', '.join(unknown)}: not a replayed topic "
                              f"(replayed: {', '.join(self.publishers)})")
        deadline = time.monotonic() + timeout_s
        while True:
            missing = [t for t in names if self.publishers[t].get_subscription_count() < 1]
            if not missing or stop.requested or time.monotonic() >= deadline:
                return missing
            time.sleep(0.02)

    def run(self, stop: Any, loop: bool = False) -> ReplayStats:
        """Publish the log (once, or until stopped with ``loop``); returns the stats."""
        wall0 = time.monotonic()
        while not stop.requested:
            self._one_pass(stop, wall0)
            if not loop:
                break
        self.stats.wall_s = time.monotonic() - wall0
        if self.progress:
            self._show(final=True)
        return self.stats

    def _one_pass(self, stop: Any, wall_start: float) -> None:
        t0 = self.log.start_ns
        pass_wall0 = time.monotonic()
        sim_before = self.stats.sim_s
        scale = 1e-9 / self.rate
        generated = self.clock == "generated"
        clock_pub = self.publishers.get(CLOCK_TOPIC)
        last_clock = None
        next_show = pass_wall0 + PROGRESS_PERIOD_S
        pubs = self.publishers
        total = len(self.schedule)
        for i, (topic, t_ns, data) in enumerate(self.schedule):
            due = pass_wall0 + (t_ns - t0) * scale
            now = time.monotonic()
            while now < due:
                if stop.requested:
                    return
                time.sleep(min(due - now, SLEEP_SLICE_S))
                now = time.monotonic()
            if stop.requested:
                return
            if generated and t_ns != last_clock:
                clock_pub.publish(_clock_bytes(t_ns))
                last_clock = t_ns
                self.stats.published += 1
            pubs[topic].publish(data)
            self.stats.published += 1
            self.stats.sim_s = sim_before + (t_ns - t0) * 1e-9
            if self.progress and now >= next_show:
                self.stats.wall_s = now - wall_start
                self._show(done=(i + 1) / total)
                next_show = now + PROGRESS_PERIOD_S
        self.stats.passes += 1

    def _show(self, done: float | None = None, final: bool = False) -> None:
        s = self.stats
        wall = max(s.wall_s, 1e-9)
        pct = "" if done is None else f"{100 * done:5.1f} %  "
        line = (f"replay {self.log.path.name}: {pct}pass {s.passes + (0 if final else 1)}  "
                f"{s.published} msgs  sim {s.sim_s:.3f} s in {wall:.2f} s wall  "
                f"real-time factor {s.sim_s / wall:.3g} (requested {self.rate:g})")
        print("\r" + line, end="\n" if final else "", file=sys.stderr, flush=True)

    def wait_for_acks(self, timeout_s: float) -> bool:
        """Wait until reliable subscribers acknowledged everything published (True if all did)."""
        from rclpy.duration import Duration  # noqa: PLC0415

        ok = True
        deadline = time.monotonic() + timeout_s
        for pub in self.publishers.values():
            left = max(0.0, deadline - time.monotonic())
            ok = bool(pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))) and ok
        return ok


def add_replay_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", help="a run.mcap (or any rosbag2 MCAP file)")
    parser.add_argument("--rate", type=float, default=1.0,
                        help="time scale: 2 = twice as fast as recorded (default 1); when the "
                        "player cannot keep up it publishes flat out (about 100 k messages/s here) "
                        "and never drops; the progress line shows the real-time factor reached")
    parser.add_argument("--topics", nargs="+", default=None, metavar="TOPIC",
                        help="replay only these topics (default all); /clock follows --clock")
    parser.add_argument("--loop", action="store_true", help="repeat until Ctrl-C")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS_DOMAIN_ID (default: the environment's)")
    parser.add_argument("--clock", choices=CLOCK_MODES, default="auto",
                        help="/clock: auto = the recorded /clock if the log has it, else generated from "
                        "each message's log time; recorded; generated; off")
    parser.add_argument("--wait-for-subscribers", action="append", default=[], metavar="TOPIC",
                        help="before the first message, wait until TOPIC has a subscriber (repeatable; "
                        "'all' = every replayed topic)")
    parser.add_argument("--wait-timeout", type=float, default=60.0,
                        help="seconds to wait for --wait-for-subscribers (then exit 1)")
    parser.add_argument("--ack-timeout", type=float, default=5.0,
                        help="seconds to wait at the end until reliable subscribers received everything")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    parser.add_argument("--rerun", choices=("supervisor",), default=None,
                        help="supervisor: feed the log to the supervisor core offline and report "
                        "the decisions (first differing step, stage times, detected joint) that "
                        "differ from the log; exit 0 identical, 1 different, 2 bad log")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE",
                        help="--rerun: override a field of the log's scenario, e.g. detection.latency_s=0.1")
    parser.add_argument("--allow-partial", action="store_true",
                        help="--rerun: exit 0 on a truncated or corrupt log too (what is missing is still said)")


def run_replay(args: argparse.Namespace) -> int:
    """``ft replay``; returns the exit code (see the module docstring)."""
    if args.rerun == "supervisor":
        from ft_bringup.rerun import run_rerun  # noqa: PLC0415

        return run_rerun(args.log, args.overrides, quiet=args.quiet, allow_partial=args.allow_partial)
    if args.overrides:
        print("ft replay: --set applies to --rerun only", file=sys.stderr)
        return 2
    try:
        log = load_replay_log(args.log, args.topics, args.clock)
        if not args.rate > 0.0:
            raise ReplayError(f"--rate: expected a number > 0, got {args.rate!r}")
        if args.domain_id is not None and not 0 <= args.domain_id <= 232:
            raise ReplayError(f"--domain-id: expected 0..232, got {args.domain_id!r}")
    except ReplayError as exc:
        print(f"ft replay: {exc}", file=sys.stderr)
        return 2
    if log.truncated and not args.quiet:
        print(f"ft replay: {log.path}: no footer (writer killed?): replaying the {len(log.messages)} "
              "messages that read back", file=sys.stderr)
    from ft_node_runtime import node_common  # noqa: PLC0415

    stop = node_common.StopRequest().install()
    context = node_common.init_context([], domain_id=args.domain_id)
    node = None
    try:
        from rclpy.node import Node  # noqa: PLC0415

        node = Node("ft_player", context=context)
        try:
            player = Player(node, log, rate=args.rate, progress=not args.quiet)
            missing = player.wait_for_subscribers(args.wait_for_subscribers, args.wait_timeout, stop)
        except ReplayError as exc:
            print(f"ft replay: {exc}", file=sys.stderr)
            return 2
        if stop.requested:
            return 130
        if missing:
            print(f"ft replay: no subscriber on {', '.join(missing)} after {args.wait_timeout:g} s",
                  file=sys.stderr)
            return 1
        player.run(stop, loop=args.loop)
        if not stop.requested and not player.wait_for_acks(args.ack_timeout) and not args.quiet:
            print(f"ft replay: not every reliable subscriber acknowledged within {args.ack_timeout:g} s",
                  file=sys.stderr)
        return 130 if stop.requested else 0
    finally:
        if node is not None:
            node.destroy_node()
        context.try_shutdown()
        stop.restore()
