"""Bulk encoding for MCAP logs: protobuf messages built column by column with NumPy, and an
MCAP writer that takes whole batches of encoded messages.

Why: a 600 s run logs about half a million messages. Building each one as a protobuf object
and handing it to ``mcap.writer.Writer.add_message`` costs several microseconds of Python
per message, a sizeable part of the run. Here every message of a batch has the same layout
(the same fields, the same repeated counts), so each field is one NumPy column and a whole
batch of messages is a few array operations.

* :class:`Rows` builds ``n`` protobuf encodings at once from columns (proto3 wire format:
  fields in field-number order, packed repeated scalars, implicit-presence scalars left out
  when zero, explicit-presence ones always written). Tests compare its output with
  ``SerializeToString`` of the same messages.
* :class:`BulkMcapWriter` writes an MCAP file (the records of ``mcap.records``, chunked and
  indexed like ``mcap.writer.Writer``; schema and channel records sit in the data section
  before the first chunk) and takes a chunk's message records at once, built column-wise
  like the messages (:func:`message_records`). Within a chunk the records are grouped by
  channel, each channel in log-time order (MCAP readers order messages by the message
  indexes, written per channel after each chunk). Chunks are compressed and appended by a
  background thread, so a run that stops keeps every chunk written so far.

Nothing here reads a clock: the same input gives the same bytes.
"""

from __future__ import annotations

import struct
import time
import zlib
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import IO

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

__all__ = [
    "MCAP_MAGIC",
    "BulkMcapWriter",
    "MessageRecords",
    "Rows",
    "message_records",
    "message_records_of",
    "timestamp_rows",
    "varint_bytes",
]

#: the 8 magic bytes at both ends of an MCAP file
MCAP_MAGIC = b"\x89MCAP0\r\n"

_VARINT, _I64, _LEN = 0, 1, 2  # protobuf wire types


def varint_bytes(value: int) -> bytes:
    """The protobuf varint of a non-negative integer."""
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def _key(field: int, wire: int) -> bytes:
    return varint_bytes((field << 3) | wire)


def _varint_columns(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Varints of ``values`` (uint64, shape [n]): bytes [n, width] and lengths [n]."""
    v = values.astype(np.uint64, copy=False)
    top = int(v.max()) if v.size else 0
    width = max(1, (top.bit_length() + 6) // 7)
    out = np.empty((v.size, width), np.uint8)
    lens = np.ones(v.size, np.int64)
    for i in range(width):
        rest = v >> np.uint64(7 * (i + 1))
        more = rest != 0
        out[:, i] = ((v >> np.uint64(7 * i)) & np.uint64(0x7F)).astype(np.uint8) | (
            more.astype(np.uint8) << 7
        )
        lens += more
    return out, lens


class Rows:
    """The protobuf encodings of ``n`` messages of one layout, built field by field.

    Each call appends one field (in increasing field-number order, as protobuf serializes);
    values are columns of length ``n``. :meth:`encode` returns the concatenated encodings
    and their lengths. Internally a row is a sequence of blocks: constant bytes (the same
    on every row), full columns (``n`` x ``w`` bytes) and partial columns whose rows use
    only their first ``lens[i]`` bytes (left-out fields, varints).
    """

    def __init__(self, n: int):
        self.n = int(n)
        # (constant bytes, None, None) or (None, [n, w] uint8, lens [n] or None = full)
        self._blocks: list[tuple[bytes | None, np.ndarray | None, np.ndarray | None]] = []

    # -- building blocks -----------------------------------------------------------------
    def raw(self, data: bytes) -> None:
        """The same bytes on every row (already encoded)."""
        if not data:
            return
        if self._blocks and self._blocks[-1][0] is not None:  # merge with the constant before
            self._blocks[-1] = (self._blocks[-1][0] + data, None, None)
        else:
            self._blocks.append((data, None, None))

    def column(self, block: np.ndarray, lengths: np.ndarray | None = None) -> None:
        """Bytes that differ per row: ``block`` [n, w] uint8, of which row i uses the first
        ``lengths[i]`` bytes (all w when ``lengths`` is None)."""
        self._blocks.append((None, block, lengths))

    def blocks(self) -> tuple[tuple[bytes | None, np.ndarray | None, np.ndarray | None], ...]:
        """The blocks so far: (constant bytes, None, None) or (None, [n, w] bytes, lengths)."""
        return tuple(self._blocks)

    def extend(self, other: Rows) -> None:
        """Append the blocks of ``other`` (same row count), e.g. a message's fields after a
        prefix; ``other`` is left unchanged and may be used again."""
        if other.n != self.n:
            raise ValueError(f"the rows to append have {other.n} rows, expected {self.n}")
        for const, block, lens in other.blocks():
            if const is not None:
                self.raw(const)
            else:
                self.column(block, lens)

    def lengths(self) -> np.ndarray:
        """Encoded length of every row [bytes]."""
        total = np.zeros(self.n, np.int64)
        fixed = 0
        for const, block, lens in self._blocks:
            if const is not None:
                fixed += len(const)
            elif lens is None:
                fixed += block.shape[1]
            else:
                total += lens
        return total + fixed

    # -- fields --------------------------------------------------------------------------
    def double(self, field: int, values: np.ndarray, *, present: bool | np.ndarray | None = None) -> None:
        """A ``double`` field. ``present=None``: proto3 implicit presence (left out where the
        value's bits are all zero, i.e. +0.0; -0.0 and NaN are written); ``True``: always
        written (explicit presence, set); an array: written where true."""
        v = np.ascontiguousarray(values, dtype="<f8").reshape(self.n)
        raw = v.view(np.uint8).reshape(self.n, 8)
        key = _key(field, _I64)
        if present is True:
            self.raw(key)
            self.column(raw, None)
            return
        mask = v.view(np.uint64) != 0 if present is None else np.asarray(present, bool).reshape(self.n)
        if mask.all():
            self.raw(key)
            self.column(raw, None)
            return
        block = np.empty((self.n, 9), np.uint8)
        block[:, 0] = key[0]
        block[:, 1:] = raw
        self.column(block, 9 * mask.astype(np.int64))

    def varint(self, field: int, values: np.ndarray) -> None:
        """An integer field (non-negative; int32/int64/uint), implicit presence."""
        v = np.asarray(values).reshape(self.n)
        if v.size and v.min() < 0:
            raise ValueError("Rows.varint takes non-negative integers only")
        data, lens = _varint_columns(v.astype(np.uint64))
        key = _key(field, _VARINT)
        lens = (lens + len(key)) * (v != 0)
        if lens.size and lens.min() == lens.max() == len(key) + data.shape[1]:  # all of one width
            self.raw(key)
            self.column(data, None)
            return
        block = np.empty((self.n, len(key) + data.shape[1]), np.uint8)
        block[:, : len(key)] = np.frombuffer(key, np.uint8)
        block[:, len(key) :] = data
        self.column(block, lens)

    def string(self, field: int, text: str) -> None:
        """The same string on every row (implicit presence: empty strings are left out)."""
        data = text.encode()
        if data:
            self.raw(_key(field, _LEN) + varint_bytes(len(data)) + data)

    def strings(self, field: int, texts: Sequence[str]) -> None:
        """A repeated string field, the same strings on every row."""
        for text in texts:
            data = text.encode()
            self.raw(_key(field, _LEN) + varint_bytes(len(data)) + data)

    def packed_doubles(self, field: int, values: np.ndarray) -> None:
        """A repeated ``double`` field (packed), ``values`` of shape [n, m]; left out when
        m = 0."""
        v = np.ascontiguousarray(values, dtype="<f8").reshape(self.n, -1)
        m = v.shape[1]
        if m == 0:
            return
        self.raw(_key(field, _LEN) + varint_bytes(8 * m))
        self.column(v.view(np.uint8).reshape(self.n, 8 * m), None)

    def constant_message(self, field: int, encoded: bytes) -> None:
        """A sub-message field with the same (already encoded) content on every row."""
        self.raw(_key(field, _LEN) + varint_bytes(len(encoded)) + encoded)

    def message(self, field: int, sub: Rows) -> None:
        """A sub-message field (always written, also when empty); ``sub`` may be given to
        several fields (its blocks are shared, not copied)."""
        if sub.n != self.n:
            raise ValueError(f"sub-message has {sub.n} rows, expected {self.n}")
        lens = sub.lengths()
        key = _key(field, _LEN)
        if lens.size == 0 or lens.min() == lens.max():  # the usual case: one constant prefix
            self.raw(key + varint_bytes(int(lens[0]) if lens.size else 0))
        else:
            data, vlens = _varint_columns(lens)
            block = np.empty((self.n, len(key) + data.shape[1]), np.uint8)
            block[:, : len(key)] = np.frombuffer(key, np.uint8)
            block[:, len(key) :] = data
            self.column(block, vlens + len(key))
        self.extend(sub)

    def timestamp(self, field: int, t_ns: np.ndarray) -> None:
        """A ``google.protobuf.Timestamp`` sub-message from integer nanoseconds."""
        self.message(field, timestamp_rows(t_ns))

    # -- result --------------------------------------------------------------------------
    def encode(self) -> tuple[bytes, np.ndarray]:
        """The encodings of all rows, concatenated, and the length of each [bytes]."""
        n = self.n
        widths = [len(c) if c is not None else b.shape[1] for c, b, _ in self._blocks]
        total = int(sum(widths))
        data = np.empty((n, total), np.uint8)
        mask = None
        at = 0
        for (const, block, lens), w in zip(self._blocks, widths, strict=True):
            if const is not None:
                data[:, at : at + w] = np.frombuffer(const, np.uint8)
            else:
                data[:, at : at + w] = block
                if lens is not None:
                    if mask is None:
                        mask = np.ones((n, total), bool)
                    mask[:, at : at + w] = np.arange(w)[None, :] < lens[:, None]
            at += w
        if mask is None:
            return data.tobytes(), np.full(n, total, np.int64)
        return data[mask].tobytes(), mask.sum(axis=1)


def timestamp_rows(t_ns: np.ndarray) -> Rows:
    """``google.protobuf.Timestamp`` contents (seconds, nanos) from integer nanoseconds; give
    the result to :meth:`Rows.message`, also to several fields."""
    t = np.asarray(t_ns, np.int64).reshape(-1)
    ts = Rows(len(t))
    ts.varint(1, t // 1_000_000_000)
    ts.varint(2, t % 1_000_000_000)
    return ts


@dataclass(frozen=True)
class MessageRecords:
    """MCAP message records of one channel (or several), ready to go into a chunk.

    Attributes:
        channel: channel id of every record.
        log_times: [n] log times [ns] (the publish times are the same).
        lengths: [n] record lengths [bytes] (header included).
        data: the records, concatenated.
    """

    channel: int
    log_times: np.ndarray
    lengths: np.ndarray
    data: bytes

    @property
    def count(self) -> int:
        return len(self.log_times)


def message_records(
    channel: int, log_times: np.ndarray, sequences: np.ndarray, payload: Rows
) -> MessageRecords:
    """The MCAP message records (opcode, record length, channel, sequence, log and publish
    time, then the message) of the ``payload`` rows, built column-wise like the payload."""
    n = payload.n
    t = np.ascontiguousarray(log_times, "<u8").reshape(n)
    rec = Rows(n)
    rec.raw(struct.pack("<B", int(Opcode.MESSAGE)))
    body = payload.lengths() + 2 + 4 + 8 + 8
    if n and body.min() == body.max():
        rec.raw(struct.pack("<Q", int(body[0])))
    else:
        rec.column(np.ascontiguousarray(body, "<u8").view(np.uint8).reshape(n, 8))
    rec.raw(struct.pack("<H", channel))
    rec.column(np.ascontiguousarray(sequences, "<u4").view(np.uint8).reshape(n, 4))
    times = t.view(np.uint8).reshape(n, 8)
    rec.column(times)  # log time
    rec.column(times)  # publish time
    rec.extend(payload)
    data, lengths = rec.encode()
    return MessageRecords(
        channel=channel, log_times=np.asarray(log_times, np.int64), lengths=lengths, data=data
    )


def message_records_of(
    channel: int, log_times: Sequence[int], sequences: Sequence[int], payloads: Sequence[bytes]
) -> MessageRecords:
    """The MCAP message records of a few messages encoded one by one (e.g. ``/log`` lines)."""
    data = b"".join(
        struct.pack("<BQHIQQ", int(Opcode.MESSAGE), 22 + len(p), channel, seq, t, t) + p
        for t, seq, p in zip(log_times, sequences, payloads, strict=True)
    )
    lengths = np.array([31 + len(p) for p in payloads], np.int64)
    return MessageRecords(
        channel=channel, log_times=np.asarray(log_times, np.int64), lengths=lengths, data=data
    )


# ---------------------------------------------------------------------------------------
# The writer
# ---------------------------------------------------------------------------------------
_INDEX_ENTRY = np.dtype([("time", "<u8"), ("offset", "<u8")])


def _compressor(compression: str, level: int):
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdCompressor(level=level).compress
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.compress
    if compression == "":
        return None
    raise ValueError(f"unknown MCAP chunk compression {compression!r}: zstd, lz4 or '' (none)")


class BulkMcapWriter:
    """An MCAP writer taking batches of encoded messages (see the module docstring).

    Chunks are compressed and written by one background thread, in the order they were
    given (the compressors release the GIL, so the caller goes on meanwhile); the file's
    bytes do not depend on the timing. :meth:`finish` waits for them and writes the summary.

    Args:
        stream: a binary file open for writing (positioned at 0).
        compression: chunk compression, ``"zstd"``, ``"lz4"`` or ``""``.
        zstd_level: zstd compression level (1: fast; the data are mostly doubles, which
            higher levels hardly shrink further).
        background: compress and write chunks in a background thread.
    """

    def __init__(
        self,
        stream: IO[bytes],
        *,
        compression: str = "zstd",
        zstd_level: int = 1,
        background: bool = True,
    ):
        self._stream = stream
        self._compression = compression
        self._compress = _compressor(compression, zstd_level)
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._channel_counts: dict[int, int] = {}
        self._message_count = 0
        self._start_time: int | None = None
        self._end_time = 0
        self._offset = 0
        self._finished = False
        self._pool = (
            ThreadPoolExecutor(max_workers=1, thread_name_prefix="mcap-chunks") if background else None
        )
        self._pending: list[Future] = []
        #: CPU time spent compressing and writing chunks [s] (in whichever thread did it)
        self.chunk_cpu_seconds = 0.0

    # -- records outside chunks ----------------------------------------------------------
    def _write(self, data: bytes) -> int:
        """Append raw bytes; returns their offset in the file."""
        at = self._offset
        self._stream.write(data)
        self._offset += len(data)
        return at

    def _record(self, record) -> tuple[int, int]:
        self._drain()
        builder = RecordBuilder()
        record.write(builder)
        data = builder.end()
        return self._write(data), len(data)

    def _drain(self) -> None:
        """Wait for the chunks in flight (re-raising their errors)."""
        pending, self._pending = self._pending, []
        for future in pending:
            future.result()

    def start(self, *, profile: str = "", library: str = "") -> None:
        self._write(MCAP_MAGIC)
        self._record(Header(profile=profile, library=library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._record(schema)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata={},
        )
        self._channels.append(channel)
        self._channel_counts[channel.id] = 0
        self._record(channel)
        return channel.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        offset, length = self._record(Metadata(name=name, metadata=dict(data)))
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))

    def add_attachment(
        self, name: str, media_type: str, data: bytes, *, log_time: int, create_time: int
    ) -> None:
        record = Attachment(
            create_time=create_time, log_time=log_time, name=name, media_type=media_type, data=data
        )
        offset, length = self._record(record)
        self._attachment_indexes.append(
            AttachmentIndex(
                offset=offset,
                length=length,
                create_time=create_time,
                log_time=log_time,
                data_size=len(data),
                name=name,
                media_type=media_type,
            )
        )

    # -- messages ------------------------------------------------------------------------
    def write_chunk(self, parts: Sequence[MessageRecords]) -> None:
        """Write one chunk holding the message records of ``parts`` (one per channel or
        several; each in log-time order), in that order, and its message indexes."""
        parts = [p for p in parts if p.count]
        if not parts:
            return
        for future in [f for f in self._pending if f.done()]:  # an error shows at once
            future.result()
            self._pending.remove(future)
        raw = b"".join(p.data for p in parts)
        offsets, channels, times = [], [], []
        at = 0
        for p in parts:
            ends = np.cumsum(p.lengths)
            offsets.append(at + ends - p.lengths)
            at += int(ends[-1])
            channels.append(np.full(p.count, p.channel, np.int64))
            times.append(p.log_times)
            self._channel_counts[p.channel] += p.count
            self._message_count += p.count
        args = (raw, np.concatenate(offsets), np.concatenate(channels), np.concatenate(times))
        lo, hi = int(args[3].min()), int(args[3].max())
        self._start_time = lo if self._start_time is None else min(self._start_time, lo)
        self._end_time = max(self._end_time, hi)
        if self._pool is None:
            self._write_chunk(*args)
        else:
            self._pending.append(self._pool.submit(self._write_chunk, *args))

    def _write_chunk(self, raw: bytes, offsets: np.ndarray, channels: np.ndarray, times: np.ndarray) -> None:
        cpu0 = time.thread_time()
        packed = self._compress(raw) if self._compress is not None else raw
        chunk = Chunk(
            compression=self._compression,
            data=packed,
            message_start_time=int(times.min()),
            message_end_time=int(times.max()),
            uncompressed_crc=zlib.crc32(raw),
            uncompressed_size=len(raw),
        )
        builder = RecordBuilder()
        chunk.write(builder)
        chunk_bytes = builder.end()
        chunk_offset = self._write(chunk_bytes)
        # message indexes: one record per channel, entries in time order
        index_offsets: dict[int, int] = {}
        index_start = self._offset
        parts = []
        pos = index_start
        for cid in np.unique(channels).tolist():
            sel = np.flatnonzero(channels == cid)
            sel = sel[np.argsort(times[sel], kind="stable")]
            entries = np.zeros(len(sel), _INDEX_ENTRY)
            entries["time"] = times[sel]
            entries["offset"] = offsets[sel]
            body = struct.pack("<HI", cid, entries.nbytes) + entries.tobytes()
            record = struct.pack("<BQ", int(Opcode.MESSAGE_INDEX), len(body)) + body
            index_offsets[cid] = pos
            pos += len(record)
            parts.append(record)
        self._write(b"".join(parts))
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=chunk.message_start_time,
                message_end_time=chunk.message_end_time,
                chunk_start_offset=chunk_offset,
                chunk_length=len(chunk_bytes),
                message_index_offsets=index_offsets,
                message_index_length=pos - index_start,
                compression=self._compression,
                compressed_size=len(packed),
                uncompressed_size=len(raw),
            )
        )
        self.chunk_cpu_seconds += time.thread_time() - cpu0

    # -- end -----------------------------------------------------------------------------
    def close_pool(self) -> None:
        """Wait for the chunks in flight and stop the background thread."""
        try:
            self._drain()
        finally:
            if self._pool is not None:
                self._pool.shutdown(wait=True)
                self._pool = None

    def finish(self) -> None:
        """Write the data end, the summary (schemas, channels, statistics, indexes, offsets)
        and the footer. The stream is flushed, not closed."""
        if self._finished:
            return
        self.close_pool()
        self._finished = True
        self._record(DataEnd(data_section_crc=0))
        summary_start = self._offset
        builder = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(opcode: Opcode, records: Sequence) -> None:
            if not records:
                return
            begin = builder.count
            for rec in records:
                rec.write(builder)
            offsets.append(
                SummaryOffset(
                    group_opcode=opcode, group_start=summary_start + begin, group_length=builder.count - begin
                )
            )

        stats = Statistics(
            message_count=self._message_count,
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=len(self._attachment_indexes),
            metadata_count=len(self._metadata_indexes),
            chunk_count=len(self._chunk_indexes),
            message_start_time=self._start_time or 0,
            message_end_time=self._end_time,
            channel_message_counts={cid: n for cid, n in self._channel_counts.items() if n},
        )
        group(Opcode.SCHEMA, self._schemas)
        group(Opcode.CHANNEL, self._channels)
        group(Opcode.STATISTICS, [stats])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, self._attachment_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + builder.count
        for off in offsets:
            off.write(builder)
        summary = builder.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(
            struct.pack("<BQQQ", int(Opcode.FOOTER), 20, summary_start, summary_offset_start), crc
        )
        self._write(summary)
        self._record(
            Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc)
        )
        self._write(MCAP_MAGIC)
        self._stream.flush()
