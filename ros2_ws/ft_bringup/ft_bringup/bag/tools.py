"""``ft info`` (like ``ros2 bag info``) and ``ft recover`` (finalize a truncated bag) sub-commands."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from . import msgdefs, qos_yaml
from .reader import ScanState, bag_info, scan
from .writer import EXTRA_METADATA_NAME, BagWriter

_LABEL = 19  # width of the label column, as ros2 bag info prints it


def _resolve(path_arg: str) -> Path:
    """A bag file, or a bag directory holding exactly one .mcap file."""
    path = Path(path_arg)
    if path.is_dir():
        files = sorted(path.glob('*.mcap'))
        if len(files) != 1:
            raise ValueError(f'{path}: directory holds {len(files)} .mcap files, expected 1')
        return files[0]
    return path


def _fmt_size(size: int) -> str:
    value = float(size)
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if value < 1024.0 or unit == 'GiB':
            return f'{value:.1f} {unit}' if unit != 'B' else f'{size} B'
        value /= 1024.0
    return f'{size} B'


def _fmt_time(ns: int | None) -> str:
    if ns is None:
        return '-'
    sec, nsec = divmod(ns, 1_000_000_000)
    stamp = time.strftime('%b %e %Y %H:%M:%S', time.gmtime(sec))
    return f'{stamp}.{nsec:09d} ({sec}.{nsec:09d})'


def _fmt_duration(ns: int) -> str:
    sec, nsec = divmod(ns, 1_000_000_000)
    return f'{sec}.{nsec:09d}s'


def format_info(info: dict[str, Any]) -> str:
    """The text ``ft info`` prints for a ``bag_info`` dict (times in UTC)."""
    def line(label: str, value: str) -> str:
        return f'{label + ":":<{_LABEL}}{value}'

    lines = [
        line('Files', Path(info['path']).name),
        line('Bag size', _fmt_size(info['size_bytes'])),
        line('Storage id', info['storage_identifier']),
        line('ROS Distro', info['ros_distro'] or 'unknown'),
        line('Duration', _fmt_duration(info['duration_ns'])),
        line('Start', _fmt_time(info['start_ns'])),
        line('End', _fmt_time(info['end_ns'])),
        line('Messages', str(info['message_count'])),
    ]
    topics = info['topics']
    if not topics:
        lines.append(line('Topic information', ''))
    for i, topic in enumerate(topics):
        text = (f"Topic: {topic['name']} | Type: {topic['type']} | Count: {topic['count']} | "
                f"Serialization Format: {topic['serialization_format']}")
        lines.append(line('Topic information', text) if i == 0 else ' ' * _LABEL + text)
    footer = 'yes' if info['has_footer'] else 'no (writer did not finish; use ft recover)'
    lines.append(line('Finalized', footer))
    return '\n'.join(lines)


def add_info_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``ft info``: BAG [--json]."""
    parser.add_argument('bag', help='MCAP bag file (or a bag directory with one .mcap file)')
    parser.add_argument('--json', action='store_true', help='print the bag_info dict as JSON')


def run_info(args: argparse.Namespace) -> int:
    """Print bag information; 0 on success, 2 if the file is missing or not a readable MCAP file."""
    try:
        path = _resolve(args.bag)
        info = bag_info(path)
    except (OSError, ValueError) as exc:
        print(f'ft info: cannot read {args.bag}: {exc}', file=sys.stderr)
        return 2
    if getattr(args, 'json', False):
        print(json.dumps(info, indent=2, sort_keys=True, default=str))
    else:
        print(format_info(info))
    if info['truncated']:
        print(f'ft info: {path} is truncated ({info["error"]}); shown is what is readable', file=sys.stderr)
    return 0


def add_recover_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``ft recover``: LOG -o OUT [--force]."""
    parser.add_argument('log', help='possibly truncated MCAP file (e.g. from a killed run)')
    parser.add_argument('-o', '--output', required=True, help='path of the clean, finalized copy')
    parser.add_argument('--force', action='store_true', help='overwrite OUT if it exists')
    parser.add_argument('--allow-partial', action='store_true',
                        help='exit 0 although the input was truncated or corrupt (what is missing is still said)')


def _type_hash(channel: Any, type_name: str) -> str:
    value = channel.metadata.get('topic_type_hash', '')
    if value.startswith('RIHS01_'):
        return value
    try:
        return msgdefs.type_hash(type_name)
    except ValueError:
        return value


def recover(src: str | os.PathLike, dst: str | os.PathLike, *, force: bool = False) -> dict[str, Any]:
    """Copy every readable message of ``src`` into a finalized bag ``dst`` (same schemas, channels,
    QoS, type hashes, extra metadata, the other metadata records and the attachments read whole; fresh
    rosbag2 metadata). Returns counts and time span (ns).
    Raises FileExistsError if ``dst`` exists and not ``force``; ValueError if ``src`` is not MCAP.
    """
    src, dst = Path(src), Path(dst)
    if dst.exists() and not force:
        raise FileExistsError(f'{dst} exists (use --force to overwrite)')
    if dst.exists() and src.exists() and dst.resolve() == src.resolve():
        raise ValueError(f'{dst}: output must differ from the input')
    state = ScanState(src)
    messages = scan(src, state)
    first = next(messages, None)  # raises before writing anything if src is unreadable
    extra = state.metadata.get(EXTRA_METADATA_NAME)
    tmp = dst.with_name(dst.name + '.partial')
    out = BagWriter(tmp, metadata_extra=extra, sync_period_s=3600.0)
    mapped: dict[int, int] = {}
    skipped = 0

    def register_known() -> None:
        for cid, channel in sorted(state.channels.items()):
            if cid in mapped:
                continue
            schema = state.schemas.get(channel.schema_id)
            if schema is None:
                continue
            try:
                qos = qos_yaml.parse_profiles(channel.metadata.get('offered_qos_profiles', ''))
            except (ValueError, yaml.YAMLError):  # keep the messages even if the QoS text is damaged
                qos = []
            mapped[cid] = out._add_channel(channel.topic, schema.name, schema.encoding, bytes(schema.data),
                                           qos, _type_hash(channel, schema.name))

    count, start, end = 0, None, None
    try:
        msg = first
        while msg is not None:
            if msg.channel_id not in mapped:
                register_known()
            cid = mapped.get(msg.channel_id)
            if cid is None:
                skipped += 1
            else:
                topic = state.channels[msg.channel_id].topic
                out.write(topic, bytes(msg.data), msg.log_time, msg.publish_time)
                count += 1
                start = msg.log_time if start is None else min(start, msg.log_time)
                end = msg.log_time if end is None else max(end, msg.log_time)
            msg = next(messages, None)
        register_known()
        for name, record in state.metadata.items():  # e.g. the recorder's accounting
            if name not in ('rosbag2', EXTRA_METADATA_NAME):
                out.add_metadata(name, record)
        for name, (media_type, data) in state.attachments.items():  # e.g. the summary's inputs
            out.add_attachment(name, media_type, data)
        out.close()
        os.replace(tmp, dst)
    except BaseException:
        out.close()
        tmp.unlink(missing_ok=True)
        raise
    return {'messages': count, 'skipped': skipped, 'start_ns': start, 'end_ns': end,
            'source_truncated': state.truncated, 'source_had_footer': state.has_footer, 'error': state.error,
            'topics': len(mapped), 'attachments': len(state.attachments), 'output': str(dst)}


def run_recover(args: argparse.Namespace) -> int:
    """``ft recover LOG -o OUT``: 0 on a whole input; 1 on a truncated or corrupt one (the copy holds what
    was readable; 0 with ``--allow-partial``) and when not one message was recoverable (nothing is
    written); 2 on a missing/unreadable input or a bad OUT."""
    from ft_bringup.output_paths import OutputPathError, check_out_file

    try:
        check_out_file(args.output, option='-o')
    except OutputPathError as exc:
        print(f'ft recover: {exc}', file=sys.stderr)
        return 2
    try:
        result = recover(args.log, args.output, force=args.force)
    except FileExistsError as exc:
        print(f'ft recover: {exc}', file=sys.stderr)
        return 2
    except (OSError, ValueError) as exc:
        print(f'ft recover: cannot recover {args.log}: {exc}', file=sys.stderr)
        return 2
    span = 'no messages'
    if result['start_ns'] is not None:
        span = (f"{result['start_ns'] / 1e9:.9f} s .. {result['end_ns'] / 1e9:.9f} s "
                f"({(result['end_ns'] - result['start_ns']) / 1e9:.3f} s)")
    state = 'truncated' if result['source_truncated'] or not result['source_had_footer'] else 'complete'
    if result['messages'] == 0:
        Path(result['output']).unlink(missing_ok=True)
        print(f"ft recover: {args.log}: no recoverable message ({result.get('error') or state}); nothing written",
              file=sys.stderr)
        return 1
    attached = f" and {result['attachments']} attachment(s)" if result['attachments'] else ''
    print(f"recovered {result['messages']} messages on {result['topics']} topics{attached} from {args.log} "
          f"({state}); span {span}; wrote {result['output']}")
    if result['skipped']:
        print(f"ft recover: skipped {result['skipped']} messages on channels without schema", file=sys.stderr)
    if result['source_truncated']:
        print(f"ft recover: {args.log}: unreadable from a record on ({result.get('error')}): what followed it is "
              f"lost; the copy ends at {span}" + ('' if args.allow_partial else ' (exit 1; --allow-partial to '
                                                   'accept it)'), file=sys.stderr)
        return 0 if args.allow_partial else 1
    return 0
