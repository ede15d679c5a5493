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
subscription callbacks). A publisher may hand over with the bytes the record it serialized them
from (``publish(data, record)``): the nodes' subscribers then take that record instead of decoding
the bytes (``record_of``), as rclcpp's intra-process subscriptions take the message object and the
direct runner's cores take each other's records; the recorder and outside subscribers get the bytes.
The record is shared, so no node may change it (nor the producer what it returned): the cores never
do, and ``LocalBus(read_only_records=True)`` (``ft_bringup.composed --read-only-records``) makes its
arrays read-only to check it, a change then raising. ``/clock`` on the bus drives the one clock the
process's ``use_sim_time`` nodes share (``drive_clocks``; their TimeSources are detached).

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

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.publisher import Publisher
from rclpy.task import Future

from ft_msgs_py.cdr import HEADER, TIME
from ft_msgs_py.cdr import serialize as exact_bytes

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

    def __init__(self, topics: Iterable[str], read_only_records: bool = False) -> None:
        self.topics = frozenset(topics)
        self.read_only_records = read_only_records
        self._subscribers: dict[str, tuple[Callback, ...]] = {t: () for t in self.topics}  # what a message reaches
        self._publishers: dict[str, list[LocalPublisher]] = {t: [] for t in self.topics}
        self._queue: deque[tuple[tuple[Callback, ...], bytes]] = deque()  # (its callbacks, bytes) per message
        self._wake: Future | None = None
        self._records: dict[str, tuple[bytes, Any]] = {}  # topic -> (bytes, record) of its last message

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
        self._subscribers[topic] += (callback,)
        return LocalSubscription(self, topic)

    def subscriber_count(self, topic: str) -> int:
        return len(self._subscribers[topic])

    # --- records ------------------------------------------------------------------------------
    def keep_record(self, topic: str, data: bytes, record: Any) -> Any:
        """Remember ``record`` as what the message ``data`` of ``topic`` holds (its arrays made
        read-only if the bus checks ``read_only_records``)."""
        self._records[topic] = (data, read_only(record) if self.read_only_records else record)
        return record

    def record_of(self, topic: str, data: bytes) -> Any:
        """The record of this very bytes object (the topic's last message on the bus), or None."""
        hit = self._records.get(topic)
        return hit[1] if hit is not None and hit[0] is data else None

    def publisher_count(self, topic: str) -> int:
        return len(self._publishers[topic])

    def drive_clocks(self, clocks: Iterable[Clock]) -> None:
        """Set each of ``clocks`` (``use_sim_time`` ROSClocks) to every ``/clock`` message on the bus."""
        targets = list(clocks)
        handles = [clock.handle for clock in targets]
        ros_time = ClockType.ROS_TIME

        def on_clock(cdr: bytes) -> None:  # ROSClock.set_ros_time_override, without a Time object
            sec, nanosec = TIME.unpack_from(cdr, HEADER)  # rosgraph_msgs/Clock: its Time (little endian)
            point = _rclpy.rcl_time_point_t(sec * 1_000_000_000 + nanosec, ros_time)
            for handle in handles:  # single-threaded: the nodes, and their clocks, outlive the drain loop
                handle.set_ros_time_override(point)

        if targets:
            self.subscribe("/clock", on_clock)

    # --- delivery -----------------------------------------------------------------------------
    def deliver(self, topic: str, data: bytes) -> None:
        """Queue ``data`` for the callbacks subscribed to ``topic`` now."""
        callbacks = self._subscribers[topic]
        if not callbacks:
            return
        queue = self._queue
        if not queue and self._wake is not None and not self._wake.done():
            self._wake.set_result(None)  # the executor's slice ends: the loop drains the bus
        queue.append((callbacks, data))

    def pending(self) -> int:
        """Messages queued (each for one or more callbacks)."""
        return len(self._queue)

    def wake_future(self) -> Future:
        """A future completed by the next message queued on an empty bus (spin on it while idle)."""
        self._wake = Future()
        if self._queue:
            self._wake.set_result(None)
        return self._wake

    def drain(self, deadline: float) -> int:
        """Run the queued messages' callbacks in order (each may queue more) until empty or
        ``deadline`` (``time.monotonic()``, checked every 16 messages); returns how many callbacks ran."""
        queue = self._queue
        popleft = queue.popleft
        ran = messages = 0
        while queue:
            callbacks, data = popleft()
            for callback in callbacks:
                callback(data)
            ran += len(callbacks)
            messages += 1
            if not messages & 15 and time.monotonic() >= deadline:
                break
        return ran


#: Per record class, the attributes that held arrays in its first instance (checked on every use).
_ARRAY_ATTRS: dict[type, tuple[str, ...]] = {}


def read_only(record: Any) -> Any:
    """``record`` (an array, or an object whose attributes are) with its numpy arrays made read-only."""
    if isinstance(record, np.ndarray):
        record.setflags(write=False)
        return record
    names = _ARRAY_ATTRS.get(type(record))
    if names is None:
        names = _ARRAY_ATTRS[type(record)] = tuple(k for k, v in vars(record).items() if isinstance(v, np.ndarray))
    for name in names:
        value = getattr(record, name)
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
    return record


def publish(pub: Any, data: bytes, record: Any) -> None:
    """Publish the CDR bytes ``data`` of ``record``: on a bus the in-process subscribers read
    ``record`` itself; a DDS publisher sends the bytes."""
    if isinstance(pub, LocalPublisher):
        pub.publish(data, record)
    else:
        pub.publish(data)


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

    def publish(self, msg: Any, record: Any = None) -> None:
        """Queue ``msg`` (bytes or a ROS message) for the in-process subscribers, with ``record`` (what
        ``msg`` was serialized from, if given) as what they read of it; to DDS if watched outside."""
        if self.bus.subscriber_count(self.topic_name):
            data = msg if isinstance(msg, bytes) else exact_bytes(msg)
            if record is not None:
                self.bus.keep_record(self.topic_name, data, record)
            self.bus.deliver(self.topic_name, data)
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
