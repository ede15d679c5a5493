"""Crash-tolerant MCAP writer producing files laid out as rosbag2 (Jazzy, storage ``mcap``) writes them.

Layout: header profile ``ros2``; one schema per message type (encoding ``ros2msg``, the complete
``.msg`` text); one channel per topic (message encoding ``cdr``, metadata ``offered_qos_profiles`` and
``topic_type_hash``); messages with log time = receive time and publish time = send time, both in
nanoseconds, data = CDR bytes including the 4-byte encapsulation header. ``close()`` adds the metadata
record ``rosbag2`` (key ``serialized_metadata``: the bag metadata YAML, version 9), then summary and
footer. Extra metadata given at construction is also written right away as a metadata record named
``ft_bringup`` so that a recovered (killed) file keeps it.

Crash safety: chunks are small (``chunk_size``) and, at most every ``sync_period_s`` of wall time
(checked with ``time.monotonic`` every ``SYNC_CHECK_EVERY`` writes), the open chunk is closed, the file
flushed and ``os.fsync``-ed. A SIGKILL then loses at most the messages written since the last sync; the
file without footer is still readable by ``read_messages`` and repairable with ``ft recover``.
If writes stop, nothing is synced until the next write, ``sync()`` or ``close()``.

Compression: each chunk is compressed (``compression``: ``zstd`` by default, ``lz4`` or ``none``), as
rosbag2's MCAP storage does with its ``zstd_fast``/``zstd_small`` presets: compression inside the MCAP
chunks, so the bag metadata's ``compression_format`` stays empty and every MCAP reader opens the file.
A killed writer loses its open chunk either way; closed chunks stay readable.
"""

from __future__ import annotations

import json
import os
import re
import signal
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mcap
import yaml
from mcap.writer import CompressionType

from ft_msgs_py.cdr import serialize

from . import msgdefs, qos_yaml
from .fast_mcap import block_writer, message_head

SYNC_CHECK_EVERY = 32
ROS_DISTRO = 'jazzy'
METADATA_VERSION = 9
EXTRA_METADATA_NAME = 'ft_bringup'
#: Chunk compressions (``BagWriter(compression=...)``) and the default (docs/DECISIONS.md).
COMPRESSIONS = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4, 'none': CompressionType.NONE}
DEFAULT_COMPRESSION = 'zstd'
#: zstd level of the chunks (docs/DECISIONS.md, "Log compression"): 1, a third cheaper than the library's 3
ZSTD_LEVEL = 1


#: ``metadata_yaml``'s placeholders: 19-digit ints no count or time of a log reaches by chance
_SENTINEL = 7_391_846_250_000_000_000
_SENTINEL_RE = re.compile(r'\b(7391846250000000\d{3})\b')


def _dump_metadata(metadata: dict[str, Any]) -> str:
    return yaml.safe_dump(metadata, sort_keys=False, default_flow_style=False)


@dataclass
class TopicSpec:
    """A topic to record.

    topic: fully qualified name ('/joint_states'); type_name: 'sensor_msgs/msg/JointState';
    qos: offered QoS profile as rosbag2 stores it (see ``qos_yaml``), None -> reliable, keep_last,
    depth 10, volatile; type_hash: 'RIHS01_<hex>', None -> from the installed type description.
    """

    topic: str
    type_name: str
    qos: dict | None = None
    type_hash: str | None = None


@dataclass
class _Topic:
    channel_id: int
    type_name: str
    qos: list[dict[str, Any]]
    type_hash: str
    count: int = 0


def _custom_data(extra: dict | None) -> dict[str, str]:
    if extra is None:
        return {}
    if not isinstance(extra, dict):
        raise ValueError(f'metadata_extra: expected a dict, got {extra!r}')
    out: dict[str, str] = {}
    for key, value in extra.items():
        if not isinstance(key, str):
            raise ValueError(f'metadata_extra: keys must be str, got {key!r}')
        out[key] = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
    return out


class BagWriter:
    """Write one rosbag2-compatible ``.mcap`` file. Use as a context manager or call ``close()``.

    Not thread-safe: call it from one thread (e.g. a single-threaded executor's callbacks).

    Signal handling: ``finalize_on_signals()`` installs SIGINT and SIGTERM handlers (main thread only)
    that close (finalize) the file and then raise ``KeyboardInterrupt`` (SIGINT) or
    ``SystemExit(128 + signo)`` (SIGTERM) in the interrupted code. A signal arriving inside ``write()``
    is deferred until the message is stored (then that ``write()`` raises, its message is in the file),
    so the file is never finalized mid-record.
    """

    def __init__(self, path: str | os.PathLike, topics: list[TopicSpec] | None = None, *,
                 chunk_size: int = 256 * 1024, sync_period_s: float = 1.0,
                 metadata_extra: dict | None = None, compression: str = DEFAULT_COMPRESSION) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f'compression: expected one of {", ".join(COMPRESSIONS)}, got {compression!r}')
        if not isinstance(chunk_size, int) or chunk_size <= 0:
            raise ValueError(f'chunk_size: expected a positive int (bytes), got {chunk_size!r}')
        if not isinstance(sync_period_s, int | float) or not sync_period_s > 0:
            raise ValueError(f'sync_period_s: expected a positive number of seconds, got {sync_period_s!r}')
        self.path = Path(path)
        self._custom_data = _custom_data(metadata_extra)
        self._sync_period_s = float(sync_period_s)
        self.compression = compression
        self._fh = open(self.path, 'wb')  # closed in close()
        self._writer = block_writer(self._fh, chunk_size, COMPRESSIONS[compression], ZSTD_LEVEL)
        self._writer.start(profile='ros2', library=f'ft_bringup.bag (python mcap {mcap.__version__})')
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, _Topic] = {}
        self._channel_of: dict[str, int] = {}
        self._counts: list[int] = [0]  # index = channel id
        self._start_ns: int | None = None
        self._end_ns = 0
        self._since_check = 0
        self._next_sync = time.monotonic() + self._sync_period_s
        self._closed = False
        self._busy = False
        self._pending_signal: int | None = None
        self._old_handlers: dict[int, Any] = {}
        self._template_key: tuple[str, ...] | None = None
        self._template: tuple[list[str], list[int]] | None = None
        if self._custom_data:
            self._writer.add_metadata(EXTRA_METADATA_NAME, dict(self._custom_data))
        for spec in topics or []:
            self.add_topic(spec)
        self._fh.flush()  # header on disk: a writer killed before its first sync leaves a valid empty bag

    # ----------------------------------------------------------------- topics
    def add_topic(self, spec: TopicSpec) -> int:
        """Register a topic (allowed after messages were written); returns its MCAP channel id."""
        if not isinstance(spec, TopicSpec):
            raise ValueError(f'add_topic: expected a TopicSpec, got {spec!r}')
        pkg, ns, name = msgdefs.split_type_name(spec.type_name)
        type_name = f'{pkg}/{ns}/{name}'
        type_hash = spec.type_hash if spec.type_hash is not None else msgdefs.type_hash(type_name)
        if not isinstance(type_hash, str) or not type_hash.startswith('RIHS01_'):
            raise ValueError(f'type_hash for {spec.topic}: expected "RIHS01_<hex>", got {type_hash!r}')
        qos = qos_yaml.normalize_qos(spec.qos)
        if type_name not in self._schemas:
            definition = msgdefs.message_definition(type_name)
            schema_data, encoding = definition.encode('utf-8'), 'ros2msg'
        else:
            schema_data, encoding = b'', ''
        return self._add_channel(spec.topic, type_name, encoding, schema_data, [qos], type_hash)

    def _add_channel(self, topic: str, type_name: str, schema_encoding: str, schema_data: bytes,
                     qos: list[dict[str, Any]], type_hash: str) -> int:
        """Register schema (first time per type) and channel; also used by ``ft recover`` verbatim."""
        self._check_open()
        if not isinstance(topic, str) or not topic.startswith('/') or len(topic) < 2:
            raise ValueError(f'topic: expected a fully qualified name such as "/joint_states", got {topic!r}')
        if topic in self._topics:
            known = self._topics[topic]
            if known.type_name != type_name:
                raise ValueError(f'topic {topic}: already registered as {known.type_name}, not {type_name}')
            return known.channel_id
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            schema_id = self._writer.register_schema(type_name, schema_encoding, schema_data)
            self._schemas[type_name] = schema_id
        metadata = {'offered_qos_profiles': qos_yaml.dump_profiles(qos), 'topic_type_hash': type_hash}
        channel_id = self._writer.register_channel(topic, 'cdr', schema_id, metadata)
        self._topics[topic] = _Topic(channel_id, type_name, qos, type_hash)
        self._channel_of[topic] = channel_id
        while len(self._counts) <= channel_id:
            self._counts.append(0)
        return channel_id

    @property
    def topics(self) -> dict[str, str]:
        """Registered topics: name -> type name."""
        return {name: t.type_name for name, t in self._topics.items()}

    @property
    def message_count(self) -> int:
        return sum(self._counts)

    # --------------------------------------------------------------- messages
    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one serialized message (CDR incl. encapsulation header); times in ns (int >= 0)."""
        try:
            channel_id = self._channel_of[topic]
        except KeyError:
            self._check_open()
            raise ValueError(f'write: topic {topic!r} is not registered (add_topic first)') from None
        if log_time_ns < 0:
            raise ValueError(f'write {topic}: log_time_ns must be >= 0, got {log_time_ns!r}')
        if publish_time_ns is None:
            publish_time_ns = log_time_ns
        self._busy = True
        try:
            self._writer.add_message(channel_id, log_time_ns, data, publish_time_ns)
            self._counts[channel_id] += 1
            self._extend_range(log_time_ns)
        finally:
            self._busy = False
        self._after_write(1)

    def _extend_range(self, log_time_ns: int) -> None:
        if self._start_ns is None or log_time_ns < self._start_ns:
            self._start_ns = log_time_ns
        if log_time_ns > self._end_ns:
            self._end_ns = log_time_ns

    def _after_write(self, count: int) -> None:
        """After ``count`` messages: the periodic sync, then a signal deferred during the write."""
        self._since_check += count
        if self._since_check >= SYNC_CHECK_EVERY:
            self._since_check = 0
            if time.monotonic() >= self._next_sync:
                self.sync()
        if self._pending_signal is not None:
            self._deliver_pending_signal()

    def channel_id(self, topic: str) -> int:
        """The MCAP channel id of a registered topic (ValueError otherwise)."""
        try:
            return self._channel_of[topic]
        except KeyError:
            self._check_open()
            raise ValueError(f'topic {topic!r} is not registered (add_topic first)') from None

    def write_records(self, block: bytes, log_time_ns: int, records: list[tuple[int, int]]) -> None:
        """Append complete MCAP Message records at once (``FastMessageWriter.add_message_block``): all
        at ``log_time_ns``, ``records`` = (channel id, offset in ``block``). The caller builds the
        records (``run_log.StepBlock``); a signal is deferred as in ``write``."""
        self._check_open()
        if log_time_ns < 0:
            raise ValueError(f'write_records: log_time_ns must be >= 0, got {log_time_ns!r}')
        self._busy = True
        try:
            self._writer.add_message_block(block, log_time_ns, records)
            for channel_id, _ in records:
                self._counts[channel_id] += 1
            self._extend_range(log_time_ns)
        finally:
            self._busy = False
        self._after_write(len(records))

    def write_blocks(self, blocks: memoryview, size: int, log_times_ns: Sequence[int],
                     records: list[tuple[int, int]]) -> None:
        """``write_records`` of several blocks of ``size`` bytes, back to back in ``blocks``, block i
        at ``log_times_ns[i]`` (ascending), each with the same ``records``
        (``FastMessageWriter.add_message_blocks``; ``run_log.StepWriter``'s batches)."""
        self._check_open()
        if not log_times_ns:
            return
        if min(log_times_ns) < 0:
            raise ValueError(f'write_blocks: log times must be >= 0, got {min(log_times_ns)!r}')
        self._busy = True
        try:
            self._writer.add_message_blocks(blocks, size, log_times_ns, records)
            for channel_id, _ in records:
                self._counts[channel_id] += len(log_times_ns)
            self._extend_range(min(log_times_ns))
            self._extend_range(max(log_times_ns))
        finally:
            self._busy = False
        self._after_write(len(records) * len(log_times_ns))

    def write_many(self, messages: list[tuple[int, bytes]], log_time_ns: int) -> None:
        """Append serialized messages, (channel id, CDR bytes) each, all at ``log_time_ns`` (= publish
        time): the records ``write`` makes of each, written as one block (``write_records``)."""
        parts: list[bytes] = []
        records: list[tuple[int, int]] = []
        pos = 0
        for channel_id, data in messages:
            head = message_head(channel_id, len(data), log_time_ns, log_time_ns)
            records.append((channel_id, pos))
            parts += (head, data)
            pos += len(head) + len(data)
        self.write_records(b"".join(parts), log_time_ns, records)

    def write_msg(self, topic: str, msg: Any, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Serialize an rclpy message and ``write`` it (see ``serialize``)."""
        self.write(topic, serialize(msg), log_time_ns, publish_time_ns)

    def sync(self) -> None:
        """Close the open chunk, flush and fsync the file (what a crash can no longer lose)."""
        if self._closed:
            return
        self._busy = True
        try:
            self._writer.flush()
            os.fsync(self._fh.fileno())
        finally:
            self._busy = False
        self._next_sync = time.monotonic() + self._sync_period_s

    # ------------------------------------------------------------------ close
    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """An extra MCAP metadata record (string keys and values), e.g. a run's wall time at its end."""
        self._check_open()
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def add_attachment(self, name: str, media_type: str, data: bytes | Callable[[], bytes]) -> None:
        """An MCAP attachment (e.g. what a run's summary needs beyond its messages), log and create
        time 0; the open chunk is closed first. ``data``: the bytes, or a function that makes them
        (called here: the direct runner's log writer process encodes them, not its loop)."""
        self._check_open()
        if callable(data):
            data = data()
        self._busy = True
        try:
            self._writer.flush()
            self._writer.add_attachment(0, 0, name, media_type, data)
        finally:
            self._busy = False

    def rosbag2_metadata(self) -> dict[str, Any]:
        """The bag metadata (the mapping under ``rosbag2_bagfile_information`` in metadata.yaml)."""
        start = self._start_ns or 0
        duration = (self._end_ns - start) if self._start_ns is not None else 0
        return self._metadata(start, duration, self.message_count,
                              [self._counts[t.channel_id] for t in self._topics.values()])

    def _metadata(self, start: int, duration: int, count: int, counts: list[int]) -> dict[str, Any]:
        return {
            'version': METADATA_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [
                {
                    'topic_metadata': {
                        'name': name,
                        'type': t.type_name,
                        'serialization_format': 'cdr',
                        'offered_qos_profiles': t.qos,
                        'type_description_hash': t.type_hash,
                    },
                    'message_count': topic_count,
                }
                for (name, t), topic_count in zip(self._topics.items(), counts, strict=True)
            ],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self.path.name],
            'files': [{
                'path': self.path.name,
                'starting_time': {'nanoseconds_since_epoch': start},
                'duration': {'nanoseconds': duration},
                'message_count': count,
            }],
            'custom_data': dict(self._custom_data) or None,
            'ros_distro': ROS_DISTRO,
        }

    def metadata_yaml(self) -> str:
        """``yaml.safe_dump`` of ``rosbag2_metadata()`` (as ``close`` writes it), from a template dumped
        once per set of topics (``prepare_metadata``) with the counts and times filled in: the same text
        (an int is one plain YAML scalar wherever it stands: never folded, quoted or re-indented),
        about 9 ms less at the close of a run's log. Without a usable template, dumped in full."""
        start = self._start_ns or 0
        duration = (self._end_ns - start) if self._start_ns is not None else 0
        counts = [self._counts[t.channel_id] for t in self._topics.values()]
        template = self.prepare_metadata()
        if template is None:
            return _dump_metadata(self._metadata(start, duration, self.message_count, counts))
        values = [start, duration, self.message_count, *counts]
        parts, slots = template
        out = list(parts)
        for i, slot in enumerate(slots):
            out[2 * i + 1] = str(values[slot])
        return ''.join(out)

    def prepare_metadata(self) -> tuple[list[str], list[int]] | None:
        """The template of ``metadata_yaml`` for the topics registered now (made once; None if the
        sentinels are not each where they belong)."""
        key = tuple(self._topics)
        if self._template_key == key:
            return self._template
        n = len(self._topics)
        sentinels = [_SENTINEL + i for i in range(3 + n)]
        text = _dump_metadata(self._metadata(*sentinels[:3], sentinels[3:]))
        pieces = _SENTINEL_RE.split(text)  # text, sentinel, text, sentinel, ..., text
        slots = [int(v) - _SENTINEL for v in pieces[1::2]]
        expected = sorted([0, 0, 1, 1, 2, 2, *range(3, 3 + n)])  # start, duration and count are there twice
        self._template = (pieces, slots) if sorted(slots) == expected else None
        self._template_key = key
        return self._template

    def close(self) -> None:
        """Write the rosbag2 metadata record, summary and footer, and close the file. Idempotent."""
        if self._closed:
            return
        self._busy = True
        try:
            self._writer.flush()
            serialized = self.metadata_yaml()
            self._writer.add_metadata('rosbag2', {'serialized_metadata': serialized})
            self._writer.finish()
            self._fh.flush()
            os.fsync(self._fh.fileno())
        finally:
            self._closed = True
            self._channel_of = {}  # write() after close -> ValueError via _check_open
            self._fh.close()
            self._busy = False
            self._restore_signals()
        if self._pending_signal is not None:
            self._deliver_pending_signal()

    @property
    def closed(self) -> bool:
        return self._closed

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f'{self.path}: BagWriter is closed')

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---------------------------------------------------------------- signals
    def finalize_on_signals(self) -> None:
        """On SIGINT/SIGTERM: close the file, then raise KeyboardInterrupt / SystemExit(128 + signo).

        Must be called from the main thread. The previous handlers are restored by ``close()``.
        """
        for signo in (signal.SIGINT, signal.SIGTERM):
            if signo not in self._old_handlers:
                self._old_handlers[signo] = signal.signal(signo, self._on_signal)

    def _on_signal(self, signo: int, _frame: Any) -> None:
        self._pending_signal = signo
        if not self._busy:
            self._deliver_pending_signal()

    def _deliver_pending_signal(self) -> None:
        signo, self._pending_signal = self._pending_signal, None
        if signo is None:
            return
        self.close()
        if signo == signal.SIGINT:
            raise KeyboardInterrupt
        raise SystemExit(128 + signo)

    def _restore_signals(self) -> None:
        for signo, handler in self._old_handlers.items():
            try:
                signal.signal(signo, handler)
            except (ValueError, TypeError):  # not main thread / handler not restorable
                pass
        self._old_handlers.clear()
