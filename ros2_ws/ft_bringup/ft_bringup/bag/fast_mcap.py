"""``mcap.writer.Writer`` with a cheaper ``add_message`` for chunked files: the same bytes, fewer calls.

The library writes a Message record field by field (a dataclass, eight ``struct.pack`` calls and a
seek back for the length); at seven messages a 1 kHz step that is most of the run log's cost. Here
the record's head is one ``struct.pack`` and the statistics, the chunk's time range and its message
index are updated as the library does (``mcap`` 1.6.0, pinned: the subclass reads the writer's
private chunk builder and statistics and refuses other versions). ``test_fast_log_paths`` checks that
a file written this way equals, byte for byte, one written by the library.

Measured on its own (``benchmarks/fast_mcap.py``; docs/DECISIONS.md, "bag.fast_mcap measured on its
own"): it saves about 0.6 s of a 10 s run's log (written in blocks, 2 us a message against 10), so it
is kept. On another mcap version ``block_writer_class`` gives ``LibraryBlockWriter`` instead: the
library's own Writer, its public ``add_message`` for each record of a block (the same records,
slower), never a refusal.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Sequence
from itertools import chain

import mcap
import zstandard
from mcap.opcode import Opcode
from mcap.records import Chunk, ChunkIndex, MessageIndex
from mcap.writer import CompressionType, IndexType, Writer

#: The mcap versions whose Writer internals this subclass mirrors.
SUPPORTED_MCAP_VERSIONS = ("1.6.0",)
# opcode, record length, channel id, sequence, log time, publish time
MESSAGE_HEAD = struct.Struct("<BQHIQQ")
MESSAGE_OPCODE = 0x05
_MESSAGE_FIXED_LEN = 2 + 4 + 8 + 8
#: Byte offsets of the log time and the publish time in a Message record.
LOG_TIME_OFFSET, PUBLISH_TIME_OFFSET = 15, 23


def message_head(channel_id: int, data_length: int, log_time: int, publish_time: int, sequence: int = 0) -> bytes:
    """The head of an MCAP Message record (opcode, length, channel, sequence, times) for a payload of
    ``data_length`` bytes: the record is this head followed by the payload."""
    return MESSAGE_HEAD.pack(MESSAGE_OPCODE, _MESSAGE_FIXED_LEN + data_length, channel_id, sequence, log_time,
                             publish_time)


def _extend_time_range(owner: object, empty: bool, log_time: int) -> None:
    """The message start/end times of the file's statistics or of a chunk, as mcap updates them."""
    if empty or log_time < owner.message_start_time:
        owner.message_start_time = log_time
    if log_time > owner.message_end_time:
        owner.message_end_time = log_time


class BulkMessageIndex(MessageIndex):
    """A chunk's MessageIndex written with one ``struct.pack`` for all its entries (the library
    writes two ``write8`` calls an entry); the same bytes."""

    def write(self, stream) -> None:  # noqa: ANN001 -- mcap's RecordBuilder
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(len(self.records) * 16)
        stream.write(struct.pack(f"<{2 * len(self.records)}Q", *chain.from_iterable(self.records)))
        stream.finish_record()


#: The zstd level of the library's chunks (``zstandard.compress``'s default).
LIBRARY_ZSTD_LEVEL = 3


class FastMessageWriter(Writer):
    """An mcap Writer; with chunking on, ``add_message`` takes the fast path (identical output).
    ``zstd_level``: the level of zstd chunks (the library's 3 by default: the library's bytes)."""

    def __init__(self, *args, zstd_level: int = LIBRARY_ZSTD_LEVEL, **kwargs) -> None:  # noqa: ANN002, ANN003
        if mcap.__version__ not in SUPPORTED_MCAP_VERSIONS:
            raise RuntimeError(f"FastMessageWriter mirrors mcap {', '.join(SUPPORTED_MCAP_VERSIONS)}, "
                               f"not {mcap.__version__}: use mcap.writer.Writer")
        super().__init__(*args, **kwargs)
        self._zstd = None if zstd_level == LIBRARY_ZSTD_LEVEL else zstandard.ZstdCompressor(level=zstd_level)

    def _Writer__finalize_chunk(self) -> None:  # noqa: N802 -- overrides mcap's private Writer.__finalize_chunk
        """``Writer.__finalize_chunk`` (mcap 1.6.0) with zstd at ``zstd_level``: the same records."""
        builder = self._Writer__chunk_builder
        if self._zstd is None or self._Writer__compression != CompressionType.ZSTD:
            Writer._Writer__finalize_chunk(self)
            return
        if not builder or builder.num_messages == 0:
            return
        self._Writer__statistics.chunk_count += 1
        data = builder.end()
        compressed = self._zstd.compress(data)
        chunk = Chunk(compression="zstd", data=compressed, message_start_time=builder.message_start_time,
                      message_end_time=builder.message_end_time,
                      uncompressed_crc=zlib.crc32(data) if self._Writer__enable_crcs else 0,
                      uncompressed_size=len(data))
        flush, records, stream = self._Writer__flush, self._Writer__record_builder, self._Writer__stream
        flush()
        chunk_start_offset = stream.tell()
        chunk.write(records)
        chunk_index = ChunkIndex(message_start_time=chunk.message_start_time, message_end_time=chunk.message_end_time,
                                 chunk_start_offset=chunk_start_offset, chunk_length=records.count,
                                 message_index_offsets={}, message_index_length=0, compression="zstd",
                                 compressed_size=len(compressed), uncompressed_size=chunk.uncompressed_size)
        flush()
        message_index_start_offset = stream.tell()
        if self._Writer__index_types & IndexType.MESSAGE:
            for channel_id, index in builder.message_indices.items():
                chunk_index.message_index_offsets[channel_id] = message_index_start_offset + records.count
                index.write(records)
        chunk_index.message_index_length = records.count
        flush()
        self._Writer__chunk_indices.append(chunk_index)
        builder.reset()

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        if not self._Writer__chunk_builder:
            super().add_message(channel_id, log_time, data, publish_time, sequence)
            return
        head = message_head(channel_id, len(data), log_time, publish_time, sequence)
        self.add_message_block(head + data, log_time, ((channel_id, 0),))

    def add_message_block(self, block: bytes, log_time: int, records: Sequence[tuple[int, int]]) -> None:
        """Append several complete Message records at once (chunked files only): ``block`` holds
        them back to back, all with log time ``log_time``; ``records`` lists (channel id, offset of
        the record in ``block``). Statistics and the chunk's message index are updated as
        ``add_message`` would; the chunk is closed after the block, not between its records."""
        chunk = self._Writer__chunk_builder
        if not chunk:
            raise RuntimeError("add_message_block: needs a chunked writer")
        stats = self._Writer__statistics
        _extend_time_range(stats, stats.message_count == 0, log_time)
        _extend_time_range(chunk, chunk.num_messages == 0, log_time)
        buffer = chunk.record_writer._buffer
        start = buffer.tell()
        counts, indices = stats.channel_message_counts, chunk.message_indices
        for channel_id, offset in records:
            counts[channel_id] += 1
            index = indices.get(channel_id)
            if index is None:
                index = indices[channel_id] = BulkMessageIndex(channel_id=channel_id, records=[])
            index.records.append((log_time, start + offset))
        stats.message_count += len(records)
        chunk.num_messages += len(records)
        buffer.write(block)
        if start + len(block) > self._Writer__chunk_size:
            self._Writer__finalize_chunk()

    def add_message_blocks(self, blocks: memoryview, size: int, log_times: Sequence[int],
                           records: Sequence[tuple[int, int]]) -> None:
        """``add_message_block`` of ``len(log_times)`` blocks of ``size`` bytes each, back to back in
        ``blocks``, block i at ``log_times[i]``, every block with the same ``records``: the same
        bytes, statistics, message indices and chunks, with the bookkeeping done once per run of
        blocks that share a chunk."""
        count = len(log_times)
        if len(blocks) != count * size:
            raise ValueError(f"add_message_blocks: {len(blocks)} bytes for {count} blocks of {size}")
        stats = self._Writer__statistics
        counts = stats.channel_message_counts
        chunk_size = self._Writer__chunk_size
        i = 0
        while i < count:
            chunk = self._Writer__chunk_builder
            if not chunk:
                raise RuntimeError("add_message_blocks: needs a chunked writer")
            buffer = chunk.record_writer._buffer
            start = buffer.tell()
            # the blocks up to the first one that ends past the chunk size, which closes the chunk
            run = min(count - i, max(1, (chunk_size - start) // size + 1))
            times = log_times[i:i + run]
            first, last = min(times), max(times)
            for owner, empty in ((stats, stats.message_count == 0), (chunk, chunk.num_messages == 0)):
                _extend_time_range(owner, empty, first)
                _extend_time_range(owner, False, last)
            indices = chunk.message_indices
            for channel_id, offset in records:
                counts[channel_id] += run
                index = indices.get(channel_id)
                if index is None:
                    index = indices[channel_id] = BulkMessageIndex(channel_id=channel_id, records=[])
                index.records.extend(zip(times, range(start + offset, start + offset + run * size, size), strict=True))
            stats.message_count += run * len(records)
            chunk.num_messages += run * len(records)
            buffer.write(blocks[i * size:(i + run) * size])
            if start + run * size > chunk_size:
                self._Writer__finalize_chunk()
            i += run

class LibraryBlockWriter(Writer):
    """The library's Writer with ``add_message_block`` through its public ``add_message``: each record
    of the block split back into a message (the same records; a chunk may close inside a block)."""

    def add_message_block(self, block: bytes, log_time: int, records: Sequence[tuple[int, int]]) -> None:
        view = memoryview(block)
        for channel_id, offset in records:
            _, length, _, sequence, log, publish = MESSAGE_HEAD.unpack_from(block, offset)
            start = offset + MESSAGE_HEAD.size
            self.add_message(channel_id, log, bytes(view[start:start + length - _MESSAGE_FIXED_LEN]), publish,
                             sequence)

    def add_message_blocks(self, blocks: memoryview, size: int, log_times: Sequence[int],
                           records: Sequence[tuple[int, int]]) -> None:
        if len(blocks) != len(log_times) * size:
            raise ValueError(f"add_message_blocks: {len(blocks)} bytes for {len(log_times)} blocks of {size}")
        for i, log_time in enumerate(log_times):
            self.add_message_block(blocks[i * size:(i + 1) * size], log_time, records)


def block_writer(stream: object, chunk_size: int, compression: CompressionType, zstd_level: int) -> Writer:
    """A writer of ``block_writer_class``; ``zstd_level`` where it is ``FastMessageWriter`` (the library's
    writer compresses at its own level)."""
    cls = block_writer_class()
    extra = {"zstd_level": zstd_level} if cls is FastMessageWriter else {}
    return cls(stream, chunk_size=chunk_size, compression=compression, **extra)


def block_writer_class() -> type[Writer]:
    """``FastMessageWriter`` on the mcap version it mirrors, else ``LibraryBlockWriter``."""
    return FastMessageWriter if mcap.__version__ in SUPPORTED_MCAP_VERSIONS else LibraryBlockWriter
