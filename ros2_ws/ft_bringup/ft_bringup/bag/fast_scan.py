"""A forward scan of an MCAP file into per-channel message payloads, at a few microseconds a message.

``scan`` (``reader``) goes through the ``mcap`` library's StreamReader, which builds a record object
per message: about 20 us each, a second and a half for a 10 s run's 75,000 messages. ``scan_payloads``
reads the file in one piece, walks its top-level records and each chunk's records with
``struct.unpack_from`` and keeps, per channel, the payloads (CDR bytes) in file order. It reads what
``scan`` reads: a file without footer (killed writer) up to its last complete record, stopping quietly
at the first truncated or corrupt one (chunk CRCs checked); chunks stored without compression, or
with zstd or lz4 (through the ``mcap`` library's own dependencies).
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

MAGIC = b"\x89MCAP0\r\n"
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_ATTACHMENT, _OP_METADATA = (
    1, 2, 3, 4, 5, 6, 9, 12)
_HEAD = struct.Struct("<BQ")
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_CHUNK_HEAD = struct.Struct("<QQQI")
_MESSAGE_FIXED = 2 + 4 + 8 + 8  # channel, sequence, log time, publish time


@dataclass
class Payloads:
    """What a scan found: per channel id its topic, schema name and payloads (file order)."""

    path: Path
    topics: dict[int, str] = field(default_factory=dict)
    schema_of_channel: dict[int, int] = field(default_factory=dict)
    schema_names: dict[int, str] = field(default_factory=dict)
    messages: dict[int, list[bytes]] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)  # name -> data (CRC checked)
    has_footer: bool = False
    truncated: bool = False
    error: str | None = None

    def by_topic(self, topic: str) -> list[bytes]:
        """Every payload on ``topic`` in file order (all channels of that topic)."""
        ids = [cid for cid, name in self.topics.items() if name == topic]
        if len(ids) == 1:
            return self.messages.get(ids[0], [])
        return [m for cid in ids for m in self.messages.get(cid, [])]


def _string(buf: bytes | memoryview, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise ValueError("string past the end of its record")
    return bytes(buf[pos + 4:end]).decode(), end


def _string_map(buf: bytes | memoryview, pos: int) -> tuple[dict[str, str], int]:
    (size,) = _U32.unpack_from(buf, pos)
    pos += 4
    end = pos + size
    out: dict[str, str] = {}
    while pos < end:
        key, pos = _string(buf, pos)
        out[key], pos = _string(buf, pos)
    return out, end


def _decompress(kind: str, data: bytes, size: int) -> bytes:
    if kind == "":
        return data
    if kind == "zstd":
        import zstandard  # noqa: PLC0415

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if kind == "lz4":
        import lz4.frame  # noqa: PLC0415

        return lz4.frame.decompress(data)
    raise ValueError(f"unknown chunk compression {kind!r}")


def _records(out: Payloads, buf: bytes, pos: int, end: int, in_chunk: bool) -> None:
    """Walk the records of ``buf[pos:end]``; raises on a truncated or corrupt record."""
    messages = out.messages
    unpack_head, unpack_u16 = _HEAD.unpack_from, _U16.unpack_from
    while pos < end:
        if pos + 9 > end:
            raise ValueError("record head cut short")
        op, length = unpack_head(buf, pos)
        body = pos + 9
        nxt = body + length
        if nxt > end:
            raise ValueError(f"record (opcode {op}) cut short")
        if op == _OP_MESSAGE:
            (channel,) = unpack_u16(buf, body)
            lst = messages.get(channel)
            if lst is None:
                lst = messages[channel] = []
            lst.append(buf[body + _MESSAGE_FIXED:nxt])
        elif op == _OP_CHUNK and not in_chunk:
            _, _, size, crc = _CHUNK_HEAD.unpack_from(buf, body)
            kind, p = _string(buf, body + _CHUNK_HEAD.size)
            (n,) = _U64.unpack_from(buf, p)
            data = _decompress(kind, buf[p + 8:p + 8 + n], size)
            if len(data) != size or (crc and zlib.crc32(data) != crc):
                raise ValueError("chunk CRC or size mismatch")
            _records(out, data, 0, len(data), True)
        elif op == _OP_CHANNEL:
            cid, sid = struct.unpack_from("<HH", buf, body)
            topic, _ = _string(buf, body + 4)
            out.topics[cid] = topic
            out.schema_of_channel[cid] = sid
        elif op == _OP_SCHEMA:
            (sid,) = unpack_u16(buf, body)
            out.schema_names[sid], _ = _string(buf, body + 2)
        elif op == _OP_METADATA:
            name, p = _string(buf, body)
            out.metadata[name], _ = _string_map(buf, p)
        elif op == _OP_ATTACHMENT and not in_chunk:
            name, p = _string(buf, body + 16)
            _, p = _string(buf, p)  # media type
            (n,) = _U64.unpack_from(buf, p)
            if p + 8 + n + 4 > nxt:
                raise ValueError("attachment data past the end of its record")
            (crc,) = _U32.unpack_from(buf, p + 8 + n)
            if crc and zlib.crc32(buf[body:p + 8 + n]) != crc:
                raise ValueError(f"attachment {name!r}: CRC mismatch")
            out.attachments[name] = bytes(buf[p + 8:p + 8 + n])
        elif op == _OP_FOOTER:
            out.has_footer = True
        pos = nxt


def scan_payloads(path: str | Path) -> Payloads:
    """Scan ``path``; raises FileNotFoundError, or ValueError if it is not MCAP."""
    p = Path(path)
    buf = p.read_bytes()
    if buf[:5] != MAGIC[:5]:
        raise ValueError(f"{p}: not an MCAP file (bad magic {buf[:8]!r})")
    out = Payloads(p)
    end = len(buf)
    if end >= 16 and buf[-8:] == MAGIC:
        end -= 8  # the trailing magic
    try:
        _records(out, buf, 8, end, False)
    except (struct.error, ValueError, UnicodeDecodeError, zlib.error) as exc:
        out.truncated = True
        out.error = f"{type(exc).__name__}: {exc}"
    except Exception as exc:  # noqa: BLE001 -- a decompressor's own error type: a corrupt chunk
        out.truncated = True
        out.error = f"{type(exc).__name__}: {exc}"
    return out
