"""Read MCAP bags written by ``BagWriter`` or rosbag2, including files cut short by a crash.

``read_messages`` always scans forward (file order = write order) without seeking, so a file without
summary and footer (killed writer) reads up to its last complete chunk; scanning stops quietly at the
first truncated or corrupt record.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import yaml
from mcap.exceptions import InvalidMagic
from mcap.records import Attachment, Channel, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from . import msgdefs, qos_yaml


class BagMessage(NamedTuple):
    """One recorded message; times in ns, data = CDR bytes with encapsulation header."""

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


@dataclass
class ScanState:
    """What a forward scan has seen so far (filled while iterating ``scan``)."""

    path: Path
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    #: name -> (media type, data) of every attachment read whole (CRC checked)
    attachments: dict[str, tuple[str, bytes]] = field(default_factory=dict)
    has_footer: bool = False
    truncated: bool = False
    error: str | None = None

    def type_name(self, channel: Channel) -> str:
        schema = self.schemas.get(channel.schema_id)
        return schema.name if schema is not None else ''


def _open_stream(path: Path) -> Any:
    fh = open(path, 'rb')  # closed by the caller
    try:
        magic = fh.read(8)
        if magic[:5] != b'\x89MCAP':
            raise ValueError(f'{path}: not an MCAP file (bad magic {magic!r})')
        fh.seek(0)
    except BaseException:
        fh.close()
        raise
    return fh


def scan(path: str | os.PathLike, state: ScanState | None = None) -> Iterator[Message]:
    """Yield raw MCAP Message records in file order, updating ``state`` with schemas, channels etc.

    Raises FileNotFoundError or ValueError (not MCAP) before the first record; after that a truncated
    or corrupt record ends the scan quietly (``state.truncated`` / ``state.error`` tell).
    """
    path = Path(path)
    state = state if state is not None else ScanState(path)
    fh = _open_stream(path)
    try:
        records = StreamReader(fh, validate_crcs=True).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except InvalidMagic as exc:  # bad trailing magic after the footer
                state.error = f'bad magic: {exc}'
                break
            except Exception as exc:  # any parse failure (EndOfFile, struct.error, CRC...) = truncation
                state.truncated = True
                state.error = f'{type(exc).__name__}: {exc}' if str(exc) else type(exc).__name__
                break
            if isinstance(record, Message):
                yield record
            elif isinstance(record, Channel):
                state.channels[record.id] = record
            elif isinstance(record, Schema):
                state.schemas[record.id] = record
            elif isinstance(record, Metadata):
                state.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Attachment):
                state.attachments[record.name] = (record.media_type, bytes(record.data))
            elif isinstance(record, Header):
                state.header = record
            elif isinstance(record, Footer):
                state.has_footer = True
    finally:
        fh.close()


def read_messages(path: str | os.PathLike, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
    """Messages of ``path`` (all, or those on ``topics``) in file order; works on files without footer."""
    wanted = None if topics is None else set(topics)
    state = ScanState(Path(path))
    names: dict[int, tuple[str, str] | None] = {}
    for msg in scan(path, state):
        info = names.get(msg.channel_id, False)
        if info is False:
            channel = state.channels.get(msg.channel_id)
            if channel is None or (wanted is not None and channel.topic not in wanted):
                info = None
            else:
                info = (channel.topic, state.type_name(channel))
            if channel is not None:
                names[msg.channel_id] = info
        if info is None:
            continue
        yield BagMessage(info[0], info[1], msg.log_time, msg.publish_time, bytes(msg.data))


def decode(type_name: str, data: bytes) -> Any:
    """Deserialize CDR ``data`` into the rclpy message class of ``type_name``."""
    from rclpy.serialization import deserialize_message

    return deserialize_message(data, msgdefs.message_class(type_name))


def _channel_qos(channel: Channel) -> list[dict[str, Any]]:
    try:
        return qos_yaml.parse_profiles(channel.metadata.get('offered_qos_profiles', ''))
    except (ValueError, yaml.YAMLError):
        return []


def bag_info(path: str | os.PathLike) -> dict[str, Any]:
    """Summary of a bag by a full forward scan (so it also works on truncated files).

    Keys: path, size_bytes, storage_identifier ('mcap'), profile, library, ros_distro, has_footer,
    truncated, error, message_count, start_ns, end_ns, duration_ns (end - start, 0 if empty),
    topics (list of dicts: name, type, count, serialization_format, qos (list of profiles), type_hash),
    metadata (MCAP metadata records by name). Raises FileNotFoundError / ValueError (not MCAP).
    """
    path = Path(path)
    state = ScanState(path)
    counts: dict[int, int] = {}
    start: int | None = None
    end: int | None = None
    total = 0
    for msg in scan(path, state):
        counts[msg.channel_id] = counts.get(msg.channel_id, 0) + 1
        total += 1
        t = msg.log_time
        if start is None or t < start:
            start = t
        if end is None or t > end:
            end = t
    topics = []
    for cid, channel in sorted(state.channels.items()):
        topics.append({
            'name': channel.topic,
            'type': state.type_name(channel),
            'count': counts.get(cid, 0),
            'serialization_format': channel.message_encoding,
            'qos': _channel_qos(channel),
            'type_hash': channel.metadata.get('topic_type_hash', ''),
        })
    ros_distro = None
    serialized = state.metadata.get('rosbag2', {}).get('serialized_metadata')
    if serialized:
        try:
            ros_distro = (yaml.safe_load(serialized) or {}).get('ros_distro')
        except yaml.YAMLError:
            ros_distro = None
    return {
        'path': str(path),
        'size_bytes': path.stat().st_size,
        'storage_identifier': 'mcap',
        'profile': state.header.profile if state.header else None,
        'library': state.header.library if state.header else None,
        'ros_distro': ros_distro,
        'has_footer': state.has_footer,
        'truncated': state.truncated,
        'error': state.error,
        'message_count': total,
        'start_ns': start,
        'end_ns': end,
        'duration_ns': (end - start) if start is not None and end is not None else 0,
        'topics': topics,
        'metadata': state.metadata,
    }
