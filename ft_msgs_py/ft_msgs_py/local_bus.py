"""In-process delivery between the nodes of one process: rclcpp's intra-process communication for rclpy.

In the composed layout every contract topic has its publisher and its graph subscribers in the same
process. There a message need not cross DDS: the bus queues the publisher's serialized bytes for each
in-process subscription's callback (FIFO, run by the node loop, never inside ``publish``), and passes
them to DDS only when an outside subscription is matched -- what rclcpp's publisher does with
``use_intra_process_comms`` (``get_subscription_count() > intra-process count``). The nodes on the bus
create no DDS subscriptions for the bus's topics, so a DDS copy never comes back to them; outside
nodes can subscribe to every topic as in the separate layout (an outside *publisher* on a bus topic
is not heard, as it would break the lockstep anyway).

The callbacks receive exactly the bytes they would have taken from DDS (the same ``raw=True``
subscription callbacks), so the nodes' decoding, joins and results are unchanged. ``/clock`` on the
bus also drives the clocks of the process's ``use_sim_time`` nodes (their TimeSources are detached:
``drive_clocks``).

Only bytes and ROS messages are published; a message object is serialized once for the in-process
subscribers (the rare events and diagnostics), cut to its exact CDR length as DDS delivers it.
The bus is single-threaded, like the executor it runs beside. Outside subscribers are counted before
every slice of ``drain`` (``refresh_outside``): one matched during a slice gets messages from the next
slice on, as a late joiner of a volatile topic does.
"""

from __future__ import annotations

import time
import weakref
from collections import deque
from collections.abc import Callable, Iterable
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.publisher import Publisher
from rclpy.task import Future
from rclpy.time import Time

from ft_msgs_py.fixed_shape import serialize as exact_bytes

Callback = Callable[[bytes], None]

_BUSES: weakref.WeakKeyDictionary[Context, LocalBus] = weakref.WeakKeyDictionary()


def attach(context: Context, bus: LocalBus) -> LocalBus:
    """Make ``bus`` the bus of every node created in ``context`` from now on."""
    _BUSES[context] = bus
    return bus


def bus_of(context: Context) -> LocalBus | None:
    """The bus attached to ``context`` (None: the nodes talk over DDS only)."""
    return _BUSES.get(context)


class LocalBus:
    """Queues each published message for the in-process subscriptions of its topic (``topics``)."""

    def __init__(self, topics: Iterable[str]) -> None:
        self.topics = frozenset(topics)
        self._subscribers: dict[str, list[Callback]] = {t: [] for t in self.topics}
        self._publishers: dict[str, list[LocalPublisher]] = {t: [] for t in self.topics}
        self._queue: deque[tuple[Callback, bytes]] = deque()
        self._wake: Future | None = None

    def carries(self, topic: str) -> bool:
        return topic in self.topics

    # --- endpoints ----------------------------------------------------------------------------
    def publisher(self, pub: Publisher) -> LocalPublisher:
        """Wrap a node's DDS publisher of a bus topic: in-process first, DDS for outside subscribers."""
        local = LocalPublisher(self, pub)
        self._publishers[pub.topic_name].append(local)
        return local

    def refresh_outside(self) -> None:
        """Re-read how many outside subscriptions each publisher has (the loop does it before every
        slice of ``drain``: a subscription matched during a slice gets messages from the next one)."""
        for publishers in self._publishers.values():
            for local in publishers:
                local.refresh_outside()

    def subscribe(self, topic: str, callback: Callback) -> LocalSubscription:
        """An in-process subscription: ``callback(cdr_bytes)`` for every message published on ``topic``."""
        self._subscribers[topic].append(callback)
        return LocalSubscription(self, topic)

    def subscriber_count(self, topic: str) -> int:
        return len(self._subscribers[topic])

    def publisher_count(self, topic: str) -> int:
        return len(self._publishers[topic])

    def drive_clocks(self, clocks: Iterable[Clock]) -> None:
        """Set each of ``clocks`` (``use_sim_time`` ROSClocks) to every ``/clock`` message on the bus."""
        targets = list(clocks)

        def on_clock(cdr: bytes) -> None:
            sec = int.from_bytes(cdr[4:8], "little", signed=True)
            nanosec = int.from_bytes(cdr[8:12], "little")
            now = Time(seconds=sec, nanoseconds=nanosec, clock_type=ClockType.ROS_TIME)
            for clock in targets:
                clock.set_ros_time_override(now)

        if targets:
            self.subscribe("/clock", on_clock)

    # --- delivery -----------------------------------------------------------------------------
    def deliver(self, topic: str, data: bytes) -> None:
        subs = self._subscribers[topic]
        if not subs:
            return
        queue = self._queue
        if not queue and self._wake is not None and not self._wake.done():
            self._wake.set_result(None)  # the executor's slice ends: the loop drains the bus
        for callback in subs:
            queue.append((callback, data))

    def pending(self) -> int:
        return len(self._queue)

    def wake_future(self) -> Future:
        """A future completed by the next message queued on an empty bus (spin on it while idle)."""
        self._wake = Future()
        if self._queue:
            self._wake.set_result(None)
        return self._wake

    def drain(self, deadline: float) -> int:
        """Run queued callbacks in order (each may queue more) until empty or ``deadline``
        (``time.monotonic()``, checked every 64 callbacks); returns how many ran."""
        queue = self._queue
        popleft = queue.popleft
        ran = 0
        while queue:
            callback, data = popleft()
            callback(data)
            ran += 1
            if not ran & 63 and time.monotonic() >= deadline:
                break
        return ran


class LocalPublisher:
    """A bus topic's publisher: ``publish`` queues the bytes for the in-process subscriptions and
    writes to DDS only while an outside subscription is matched. Other attributes are the DDS
    publisher's."""

    def __init__(self, bus: LocalBus, pub: Publisher) -> None:
        self.bus = bus
        self.pub = pub
        self.topic_name = pub.topic_name
        self.outside = 0
        self.refresh_outside()

    def refresh_outside(self) -> None:
        self.outside = self.pub.get_subscription_count()  # the bus's nodes have no DDS subscription

    def publish(self, msg: Any) -> None:
        if self.bus.subscriber_count(self.topic_name):
            self.bus.deliver(self.topic_name, msg if isinstance(msg, bytes) else exact_bytes(msg))
        if self.outside:
            self.pub.publish(msg)

    def get_subscription_count(self) -> int:
        """In-process plus outside subscriptions (what readiness counts; re-reads the outside count)."""
        self.refresh_outside()
        return self.bus.subscriber_count(self.topic_name) + self.outside

    def __getattr__(self, name: str) -> Any:
        return getattr(self.pub, name)


class LocalSubscription:
    """An in-process subscription (no DDS endpoint): enough of ``Subscription`` for readiness."""

    def __init__(self, bus: LocalBus, topic: str) -> None:
        self.bus = bus
        self.topic_name = topic

    def get_publisher_count(self) -> int:
        return self.bus.publisher_count(self.topic_name)
