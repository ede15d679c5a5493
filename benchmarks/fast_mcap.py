"""What ``bag.fast_mcap`` saves on its own: a run log's records written by the ``mcap`` library's Writer
against ``FastMessageWriter`` (the same file, byte for byte), with nothing else in the loop.

Run from the repository root (about a minute)::

    .venv/bin/python benchmarks/fast_mcap.py                     # serial_paper_gain1, 10 s, 5 repeats
    .venv/bin/python benchmarks/fast_mcap.py --log runs/g1/run.mcap --repeats 3

The messages of one run log (made by the direct runner unless ``--log`` is given) are read into memory
once, in file order, then written to an in-memory file, zstd chunks of 256 KiB as ``BagWriter`` does,
by each way (best of ``--repeats``):

- ``library add_message``: ``mcap.writer.Writer.add_message`` for every message (what ``BagWriter.write``
  would cost without the subclass);
- ``library, blocks split``: the runs of records of one log time (a step's block, the recorder's batch)
  split back into messages and given to ``Writer.add_message`` (what ``BagWriter.write_records`` would
  cost without the subclass);
- ``fast add_message``: ``FastMessageWriter.add_message`` for every message;
- ``fast add_message_block``: ``FastMessageWriter.add_message_block`` for each run of one log time
  (what the direct runner's ``StepBlock`` and the recorder's ``write_many`` do).

Prints each time [s] per run log and per message [us], and the direct runner's whole run with its log
for scale. Prints ``uptime`` first and last: the machine may be shared, and a loaded machine is slower.
"""

from __future__ import annotations

import argparse
import io
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from ft_bringup.bag.fast_mcap import MESSAGE_HEAD, FastMessageWriter, message_head

CHUNK_SIZE = 256 * 1024  # BagWriter's default


def _uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def read_log(path: Path) -> tuple[list[tuple[str, str, bytes]], list[tuple[int, str, dict[str, str]]],
                                  list[tuple[int, int, int, bytes]]]:
    """Schemas (name, encoding, data), channels (schema index, topic, metadata) and messages (channel
    index, log time, publish time, data) of ``path`` in file order."""
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    schema_list: list[tuple[str, str, bytes]] = []
    channel_list: list[tuple[int, str, dict[str, str]]] = []
    messages: list[tuple[int, int, int, bytes]] = []
    with open(path, "rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages(log_time_order=False):
            if schema.id not in schemas:
                schemas[schema.id] = len(schema_list)
                schema_list.append((schema.name, schema.encoding, schema.data))
            if channel.id not in channels:
                channels[channel.id] = len(channel_list)
                channel_list.append((schemas[schema.id], channel.topic, dict(channel.metadata)))
            messages.append((channels[channel.id], message.log_time, message.publish_time, message.data))
    return schema_list, channel_list, messages


def _start(cls: type, schemas: list, channels: list) -> tuple[Writer, io.BytesIO, list[int]]:
    out = io.BytesIO()
    w = cls(out, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
    w.start(profile="ros2", library="benchmark")
    sids = [w.register_schema(n, e, d) for n, e, d in schemas]
    cids = [w.register_channel(topic, "cdr", sids[s], meta) for s, topic, meta in channels]
    return w, out, cids


def _groups(messages: list, cids: list[int]) -> list[tuple[int, bytes, tuple[tuple[int, int], ...]]]:
    """Runs of consecutive messages of one log time (publish time = log time in our logs) as blocks
    of complete records: (log time, block, ((channel id, offset), ...))."""
    out = []
    i = 0
    while i < len(messages):
        t = messages[i][1]
        parts, records, pos = [], [], 0
        while i < len(messages) and messages[i][1] == t and messages[i][2] == t:
            c, _, pub, data = messages[i]
            head = message_head(cids[c], len(data), t, pub)
            records.append((cids[c], pos))
            parts += (head, data)
            pos += len(head) + len(data)
            i += 1
        if not records:  # a message whose publish time differs: a block of its own
            c, _, pub, data = messages[i]
            head = message_head(cids[c], len(data), t, pub)
            parts, records = [head, data], [(cids[c], 0)]
            i += 1
        out.append((t, b"".join(parts), tuple(records)))
    return out


def _records(data: bytes) -> list[tuple[int, int, int, bytes]]:
    """Every message of an in-memory MCAP file in file order: (channel, log time, publish time, data)."""
    return [(c.id, m.log_time, m.publish_time, m.data)
            for _, c, m in make_reader(io.BytesIO(data)).iter_messages(log_time_order=False)]


def _timed(writer: type, schemas: list, channels: list, prepare: Callable[[Any, dict], Callable[[], None]]
           ) -> tuple[float, bytes]:
    """Time one way of writing: ``prepare(writer, channel ids)`` (untimed) returns the timed work; the
    file's finish is timed too. Returns (seconds, the file's bytes)."""
    w, out, cids = _start(writer, schemas, channels)
    work = prepare(w, cids)
    t0 = time.perf_counter()
    work()
    w.finish()
    return time.perf_counter() - t0, out.getvalue()


def _one_by_one(messages: list) -> Callable[[Any, dict], Callable[[], None]]:
    def prepare(w: Any, cids: dict) -> Callable[[], None]:
        def work() -> None:
            add = w.add_message
            for c, t, pub, data in messages:
                add(cids[c], t, data, pub)
        return work
    return prepare


def library_messages(schemas: list, channels: list, messages: list) -> tuple[float, bytes]:
    return _timed(Writer, schemas, channels, _one_by_one(messages))


def library_blocks_split(schemas: list, channels: list, messages: list) -> tuple[float, bytes]:
    def prepare(w: Any, cids: dict) -> Callable[[], None]:
        groups = _groups(messages, cids)

        def work() -> None:
            add, head_size, unpack = w.add_message, MESSAGE_HEAD.size, MESSAGE_HEAD.unpack_from
            for _t, block, records in groups:
                for channel, offset in records:
                    _, length, _, _, log_time, pub = unpack(block, offset)
                    start = offset + head_size
                    add(channel, log_time, block[start:start + length - 22], pub)
        return work
    return _timed(Writer, schemas, channels, prepare)


def fast_messages(schemas: list, channels: list, messages: list) -> tuple[float, bytes]:
    return _timed(FastMessageWriter, schemas, channels, _one_by_one(messages))


def fast_blocks(schemas: list, channels: list, messages: list) -> tuple[float, bytes]:
    def prepare(w: Any, cids: dict) -> Callable[[], None]:
        groups = _groups(messages, cids)

        def work() -> None:
            add = w.add_message_block
            for t, block, records in groups:
                add(block, t, records)
        return work
    return _timed(FastMessageWriter, schemas, channels, prepare)


WAYS: dict[str, Callable[[list, list, list], tuple[float, bytes]]] = {
    "library add_message": library_messages,
    "library, blocks split": library_blocks_split,
    "fast add_message": fast_messages,
    "fast add_message_block": fast_blocks,
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="serial_paper_gain1")
    parser.add_argument("--log", type=Path, default=None, help="a run.mcap (default: run --scenario directly)")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print("uptime:", _uptime(), flush=True)
    run_s = None
    with tempfile.TemporaryDirectory() as tmp:
        log = args.log
        if log is None:
            from ft_bringup.direct_runner import simulate  # noqa: PLC0415
            from ft_scenario.scenario import load_scenario  # noqa: PLC0415

            log = Path(tmp) / "run.mcap"
            scenario = load_scenario(args.scenario, [])
            t0 = time.perf_counter()
            simulate(scenario, log)
            run_s = time.perf_counter() - t0
        schemas, channels, messages = read_log(log)
    n = len(messages)
    print(f"{n} messages on {len(channels)} channels" + ("" if run_s is None else
          f"; the direct run with its log took {run_s:.3f} s"), flush=True)
    best: dict[str, float] = {}
    files: dict[str, bytes] = {}
    for _ in range(args.repeats):
        for name, way in WAYS.items():
            dt, data = way(schemas, channels, messages)
            best[name] = min(best.get(name, float("inf")), dt)
            files[name] = data
    same_msg = files["library add_message"] == files["fast add_message"]
    same_block = _records(files["library, blocks split"]) == _records(files["fast add_message_block"])
    print(f"{'way':<24} {'s per log':>10} {'us per msg':>11}")
    for name, dt in best.items():
        print(f"{name:<24} {dt:>10.3f} {1e6 * dt / n:>11.2f}")
    saved_msg = best["library add_message"] - best["fast add_message"]
    saved_block = best["library, blocks split"] - best["fast add_message_block"]
    print(f"saved by the subclass: {saved_msg:.3f} s per log message by message, {saved_block:.3f} s per log "
          f"in blocks" + ("" if run_s is None else f" ({100 * saved_block / run_s:.1f} % of the direct run)"))
    print(f"message by message, the two files are identical: {same_msg}; in blocks, the two files hold the same "
          f"records: {same_block} (a block closes its chunk after its last record, the library may close one "
          "inside a block: other chunk boundaries)")
    print("uptime:", _uptime(), flush=True)
    return 0 if same_msg and same_block else 1


if __name__ == "__main__":
    raise SystemExit(main())
