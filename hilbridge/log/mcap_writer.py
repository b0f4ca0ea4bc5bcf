"""A streaming MCAP writer whose memory does not grow with the number of chunks.

Written from the MCAP specification (https://mcap.dev/spec, records and serialization). Every
chunk is followed by a Message Index record per channel in it, and :meth:`McapWriter.finish`
writes the complete summary: Schema, Channel, Statistics, Chunk Index, Attachment Index and
Metadata Index groups, a Summary Offset per group, and the Footer with the summary CRC.

Why hilbridge has its own writer: an MCAP summary lists every chunk, and both well-kept
writers hold that list in memory until the end. Measured with ``python
benchmarks/bench_mcap_writer.py --memory`` (20,000 flushed chunks of one small message on each
of 50 channels, message indexes on; resident memory growth fitted over the second half, and
the peak above it while the summary is written):

* ``mcap`` 1.6.0 (``mcap.writer.Writer``): +4.3 KB per chunk (a ChunkIndex object with a dict
  of message-index offsets), 29 MiB per hour at the live recorder's 2 chunks/s, and the
  summary built whole in memory (+11 MiB at the end of those 20,000 chunks);
* ``foxglove-sdk`` 0.30.3 (``foxglove.open_mcap``, Rust): +1.5 KB per chunk, 10.6 MiB per
  hour, +25 MiB at the summary; it also cannot write a publish time other than the log time
  (hilbridge's publish_time is the wall clock);
* this writer: no growth (0 B per chunk), +0.2 MiB at the summary.

Here each finished chunk's Chunk Index record (with its message-index offsets) is serialised
into a temporary file next to the log, as are the attachment and metadata indexes, and
streamed out in fixed-size blocks at :meth:`~McapWriter.finish` with the summary CRC computed
as it goes: memory is O(channels + schemas), never O(chunks), including at the summary.

Per message the work is one ``struct.pack``, two ``bytearray`` appends and two ``array``
appends (the message index, kept as packed (log_time, offset) pairs); chunk start/end times and
per-channel counts are taken from those arrays once per chunk. :meth:`McapWriter.appender`
gives a channel's own function for that, which numbers its messages too (a Recorder's path:
no lookup per message). Schema and Channel records go
into the data section (before any chunk that uses them), so a chunk holds only messages.

An ended chunk is compressed, checksummed and written on a background thread (one per writer,
at most two chunks queued: :class:`_ChunkThread`), off the producer's path (about 1.3 µs of a
physics step of ``hilbridge sim``); :meth:`McapWriter.flush`, :meth:`McapWriter.finish` and
every record written between chunks wait for it first, so the file is byte for byte the one
written inline (``background=False``).

A process killed while writing leaves every record written before the kill intact: the file
is a valid MCAP prefix that streaming readers read up to the last whole record (the chunks
still queued, like the open one, are lost; :meth:`McapWriter.flush` writes them).
"""

from __future__ import annotations

import queue
import struct
import sys
import tempfile
import threading
import zlib
from array import array
from collections.abc import Callable, Mapping
from typing import IO, Any, Final

import lz4.frame
import zstandard
from mcap.opcode import Opcode

from hilbridge.errors import LogError

__all__ = ["COMPRESSIONS", "MAGIC", "McapWriter"]

MAGIC: Final = b"\x89MCAP0\r\n"

_HEADER: Final = int(Opcode.HEADER)
_FOOTER: Final = int(Opcode.FOOTER)
_SCHEMA: Final = int(Opcode.SCHEMA)
_CHANNEL: Final = int(Opcode.CHANNEL)
_MESSAGE: Final = int(Opcode.MESSAGE)
_CHUNK: Final = int(Opcode.CHUNK)
_MESSAGE_INDEX: Final = int(Opcode.MESSAGE_INDEX)
_CHUNK_INDEX: Final = int(Opcode.CHUNK_INDEX)
_ATTACHMENT: Final = int(Opcode.ATTACHMENT)
_ATTACHMENT_INDEX: Final = int(Opcode.ATTACHMENT_INDEX)
_STATISTICS: Final = int(Opcode.STATISTICS)
_METADATA: Final = int(Opcode.METADATA)
_METADATA_INDEX: Final = int(Opcode.METADATA_INDEX)
_SUMMARY_OFFSET: Final = int(Opcode.SUMMARY_OFFSET)
_DATA_END: Final = int(Opcode.DATA_END)

_OP_LEN: Final = struct.Struct("<BQ")  # every record: opcode, content length
_U16: Final = struct.Struct("<H")
_U32: Final = struct.Struct("<I")
_U64: Final = struct.Struct("<Q")
# Message: channel_id u16, sequence u32, log_time u64, publish_time u64, then the data
_MESSAGE_HEAD: Final = struct.Struct("<BQHIQQ")
_MESSAGE_FIXED: Final = 2 + 4 + 8 + 8
# Chunk: message_start_time, message_end_time, uncompressed_size, uncompressed_crc, then
# compression (String) and records (uint64-prefixed bytes)
_CHUNK_HEAD: Final = struct.Struct("<BQQQQI")
# Message Index: channel_id u16, records Array<Tuple<Timestamp, uint64>> (u32 byte length)
_MESSAGE_INDEX_HEAD: Final = struct.Struct("<BQHI")
_CHANNEL_OFFSET: Final = struct.Struct("<HQ")  # one entry of Map<uint16, uint64>
# Statistics: message_count u64, schema_count u16, channel_count u32, attachment_count u32,
# metadata_count u32, chunk_count u32, message_start_time, message_end_time, then the map
_STATISTICS_HEAD: Final = struct.Struct("<QHIIIIQQ")
_SUMMARY_OFFSET_RECORD: Final = struct.Struct("<BQBQQ")
_FOOTER_HEAD: Final = struct.Struct("<BQQQ")  # opcode, length 20, summary_start, offset_start
_DATA_END_RECORD: Final = struct.Struct("<BQI")

_U16_MAX: Final = 0xFFFF
_U32_MASK: Final = 0xFFFFFFFF
#: bytes of a spooled index group kept in memory before it moves to its temporary file
_SPOOL_IN_MEMORY: Final = 64 << 10
#: block size when the spooled groups are copied into the summary
_COPY_BLOCK: Final = 256 << 10
#: ended chunks waiting for the background thread: beyond these, ending one waits (memory
#: stays at a few chunks however far the producer runs ahead)
_QUEUED_CHUNKS: Final = 2

if array("Q").itemsize != 8:  # pragma: no cover - every platform CPython supports today
    raise ImportError("hilbridge.log.mcap_writer needs an 8-byte array('Q')")
_BIG_ENDIAN: Final = sys.byteorder == "big"

#: zstd's level 1, not its default 3: on a run's chunks (JSON of the truth and the sensors) it
#: compressed 1.6x faster and smaller (7.2:1 against 6.6:1), 0.5 us less per physics step
ZSTD_LEVEL: Final = 1

#: compression name (as hilbridge spells it) -> (the Chunk record's name, a new compressor;
#: one per writer: a ZstdCompressor must not be shared between threads)
COMPRESSIONS: Final[dict[str, tuple[str, Callable[[], Callable[[bytes], bytes]]]]] = {
    "zstd": ("zstd", lambda: zstandard.ZstdCompressor(level=ZSTD_LEVEL).compress),
    "lz4": ("lz4", lambda: lz4.frame.compress),
    "none": ("", lambda: bytes),
}


def _string(value: str) -> bytes:
    data = value.encode()
    return _U32.pack(len(data)) + data


def _record(opcode: int, content: bytes) -> bytes:
    return _OP_LEN.pack(opcode, len(content)) + content


def _string_map(values: Mapping[str, str]) -> bytes:
    body = b"".join(_string(k) + _string(v) for k, v in values.items())
    return _U32.pack(len(body)) + body


class _Spool:
    """Serialised summary records of one group, on disk once they outgrow a small buffer."""

    def __init__(self, directory: str | None) -> None:
        self._file = tempfile.SpooledTemporaryFile(  # noqa: SIM115 - closed by close()
            max_size=_SPOOL_IN_MEMORY, prefix=".hilbridge-index-", dir=directory
        )
        self.size = 0

    def append(self, record: bytes) -> None:
        self._file.write(record)
        self.size += len(record)

    def blocks(self) -> _Blocks:
        """The records written so far, in blocks of :data:`_COPY_BLOCK` bytes."""
        self._file.seek(0)
        return _Blocks(self._file)

    def close(self) -> None:
        self._file.close()


class _Blocks:
    def __init__(self, f: IO[bytes]) -> None:
        self._f = f

    def __iter__(self) -> _Blocks:
        return self

    def __next__(self) -> bytes:
        block = self._f.read(_COPY_BLOCK)
        if not block:
            raise StopIteration
        return block


class McapWriter:
    """Writes one MCAP stream: header at once, then chunks, then the summary at :meth:`finish`.

    :param stream: binary stream positioned at its start (file offsets count from there).
    :param chunk_size: uncompressed bytes after which a chunk is ended.
    :param compression: ``"zstd"``, ``"lz4"`` or ``"none"``.
    :param profile: the Header's profile (``""``: none of the well-known ones).
    :param library: the Header's library string.
    :param spool_dir: directory for the temporary index files (the log's own directory is
        best: ``/tmp`` may be a RAM disk); ``None`` uses the system's temporary directory.
    :param background: compress, checksum and write ended chunks on a background thread
        (:class:`_ChunkThread`); the file is byte for byte the same.
    :param name: what errors call the stream (the Recorder's path).

    Times are integer nanoseconds (uint64), ids and sequences range-checked by ``struct``.
    """

    def __init__(
        self,
        stream: IO[bytes],
        *,
        chunk_size: int = 1 << 20,
        compression: str = "zstd",
        profile: str = "",
        library: str = "hilbridge",
        spool_dir: str | None = None,
        background: bool = True,
        name: str = "MCAP stream",
    ) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(
                f"compression must be one of {sorted(COMPRESSIONS)}, got {compression!r}"
            )
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be > 0, got {chunk_size}")
        self._stream = stream
        self._chunk_size = chunk_size
        record_name, compressor = COMPRESSIONS[compression]
        self._compress = compressor()
        self._compression_field = _string(record_name)
        self._pos = 0
        self._data_crc = 0
        self._finished = False
        self._schemas: list[bytes] = []  # serialised Schema records, id = index + 1
        self._channels: list[bytes] = []  # serialised Channel records, id = index + 1
        # the open chunk: its records, and per channel the packed (log_time, offset) pairs
        self._chunk = bytearray()
        self._indexes: dict[int, array[int]] = {}
        self._message_counts: dict[int, int] = {}
        self._message_start = 0
        self._message_end = 0
        self._chunk_count = 0
        self._attachment_count = 0
        self._metadata_count = 0
        self._chunk_index = _Spool(spool_dir)
        self._attachment_index = _Spool(spool_dir)
        self._metadata_index = _Spool(spool_dir)
        self._name = name
        #: started with the first ended chunk (a writer that ends none has no thread)
        self._thread: _ChunkThread | None = None
        self._background = background
        self._write_data(MAGIC + _record(_HEADER, _string(profile) + _string(library)))

    # -- properties -------------------------------------------------------------------------

    @property
    def chunk_count(self) -> int:
        """Chunks written to the stream so far."""
        return self._chunk_count

    @property
    def message_count(self) -> int:
        """Messages added so far, in written chunks and in the open one."""
        pending = sum(len(pairs) >> 1 for pairs in self._indexes.values())
        return sum(self._message_counts.values()) + pending

    # -- registration -----------------------------------------------------------------------

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Write a Schema record; returns its id (1, 2, …)."""
        self._check_open()
        self._drain()  # the chunks ended before this record go first
        schema_id = len(self._schemas) + 1
        if schema_id > _U16_MAX:
            raise LogError(f"more than {_U16_MAX} schemas")
        body = _U16.pack(schema_id) + _string(name) + _string(encoding)
        record = _record(_SCHEMA, body + _U32.pack(len(data)) + bytes(data))
        self._schemas.append(record)
        self._write_data(record)
        return schema_id

    def register_channel(
        self,
        topic: str,
        message_encoding: str,
        schema_id: int,
        metadata: Mapping[str, str] | None = None,
    ) -> int:
        """Write a Channel record; returns its id (1, 2, …). ``schema_id`` 0 means none."""
        self._check_open()
        self._drain()  # the chunks ended before this record go first
        if not 0 <= schema_id <= len(self._schemas):
            raise LogError(f"channel {topic!r}: unknown schema id {schema_id}")
        channel_id = len(self._channels) + 1
        if channel_id > _U16_MAX:
            raise LogError(f"more than {_U16_MAX} channels")
        body = (
            _U16.pack(channel_id)
            + _U16.pack(schema_id)
            + _string(topic)
            + _string(message_encoding)
            + _string_map(metadata or {})
        )
        record = _record(_CHANNEL, body)
        self._channels.append(record)
        self._indexes[channel_id] = array("Q")
        self._message_counts[channel_id] = 0
        self._write_data(record)
        return channel_id

    # -- writing ----------------------------------------------------------------------------

    def add_message(
        self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0
    ) -> None:
        """Append a Message record to the open chunk (ends the chunk when it is full)."""
        index = self._index_of(channel_id)
        buf = self._chunk
        offset = len(buf)
        try:  # (free in CPython ≥ 3.11 unless it raises)
            buf += _MESSAGE_HEAD.pack(
                _MESSAGE, _MESSAGE_FIXED + len(data), channel_id, sequence, log_time, publish_time
            )
            buf += data
        except (struct.error, TypeError) as exc:
            del buf[offset:]  # the chunk stays as it was
            raise _not_writable(channel_id, log_time, exc) from None
        index.append(log_time)
        index.append(offset)
        if len(buf) >= self._chunk_size:
            self._end_chunk()

    def _index_of(self, channel_id: int) -> array[int]:
        """The message index of a registered channel (LogError for an unknown id)."""
        try:
            return self._indexes[channel_id]
        except KeyError:
            raise LogError(f"unknown channel id {channel_id}") from None

    def appender(self, channel_id: int) -> Callable[[int, bytes, int], None]:
        """``append(log_time, data, publish_time)``: :meth:`add_message` on ``channel_id``
        with the sequence numbers 1, 2, … (mod 2³²) counted here, one function per channel
        (ask once per channel: each appender counts its own). A bad time or id raises
        :class:`LogError` and leaves the chunk and the count as they were.

        The Recorder writes every message through one: the channel's index and the chunk
        are bound in the function, not looked up per message (the simulator logs about two
        messages a physics step)."""
        index = self._index_of(channel_id)
        buf = self._chunk  # the same bytearray for the writer's life (cleared, never replaced)
        pack, chunk_size, end_chunk = _MESSAGE_HEAD.pack, self._chunk_size, self._end_chunk
        add_index = index.append
        sequence = 0

        def append(log_time: int, data: bytes, publish_time: int) -> None:
            nonlocal buf, sequence
            offset = len(buf)
            next_sequence = (sequence + 1) & _U32_MASK
            try:
                buf += pack(
                    _MESSAGE,
                    _MESSAGE_FIXED + len(data),
                    channel_id,
                    next_sequence,
                    log_time,
                    publish_time,
                )
                buf += data
            except (struct.error, TypeError) as exc:
                del buf[offset:]  # the chunk stays as it was
                raise _not_writable(channel_id, log_time, exc) from None
            sequence = next_sequence
            add_index(log_time)
            add_index(offset)
            if len(buf) >= chunk_size:
                end_chunk()

        return append

    def add_metadata(self, name: str, values: Mapping[str, str]) -> None:
        """Write a Metadata record (in the data section, between chunks)."""
        self._check_open()
        self._drain()  # the chunks ended before this record go first
        record = _record(_METADATA, _string(name) + _string_map(values))
        offset = self._pos
        self._write_data(record)
        self._metadata_count += 1
        self._metadata_index.append(
            _record(_METADATA_INDEX, _U64.pack(offset) + _U64.pack(len(record)) + _string(name))
        )

    def add_attachment(
        self,
        name: str,
        data: bytes,
        *,
        media_type: str = "application/octet-stream",
        log_time: int = 0,
        create_time: int = 0,
    ) -> None:
        """Write an Attachment record (with its CRC) and index it in the summary."""
        self._check_open()
        self._drain()  # the chunks ended before this record go first
        data = bytes(data)
        body = (
            _U64.pack(log_time)
            + _U64.pack(create_time)
            + _string(name)
            + _string(media_type)
            + _U64.pack(len(data))
            + data
        )
        record = _record(_ATTACHMENT, body + _U32.pack(zlib.crc32(body)))
        offset = self._pos
        self._write_data(record)
        self._attachment_count += 1
        self._attachment_index.append(
            _record(
                _ATTACHMENT_INDEX,
                _U64.pack(offset)
                + _U64.pack(len(record))
                + _U64.pack(log_time)
                + _U64.pack(create_time)
                + _U64.pack(len(data))
                + _string(name)
                + _string(media_type),
            )
        )

    def flush(self) -> None:
        """End the open chunk (if it holds messages), wait until the background thread has
        written every ended chunk, and flush the stream."""
        self._check_open()
        self._end_chunk()
        self._drain()
        self._stream.flush()

    def finish(self) -> None:
        """End the last chunk, write DataEnd, the summary and the footer; flush the stream.

        The stream stays open (its owner closes it). Idempotent.
        """
        if self._finished:
            return
        try:
            self._end_chunk()
            self._drain()
            self._finished = True
            self._write_raw(_DATA_END_RECORD.pack(_DATA_END, 4, self._data_crc))
            summary = _SummaryWriter(self)
            summary.group(_SCHEMA, self._schemas)
            summary.group(_CHANNEL, self._channels)
            summary.group(_STATISTICS, [self._statistics()])
            summary.group(_CHUNK_INDEX, self._chunk_index.blocks())
            summary.group(_ATTACHMENT_INDEX, self._attachment_index.blocks())
            summary.group(_METADATA_INDEX, self._metadata_index.blocks())
            summary.end()
            self._stream.flush()
        finally:
            self._finished = True
            self.close()

    def close(self) -> None:
        """Stop the background thread (the chunks it holds are written first) and release
        the temporary index files (after :meth:`finish`, or to abandon the file)."""
        self._finished = True
        thread, self._thread = self._thread, None
        if thread is not None:
            thread.stop()
        for spool in (self._chunk_index, self._attachment_index, self._metadata_index):
            spool.close()

    # -- internals --------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._finished:
            raise LogError("the MCAP writer is finished")

    def _drain(self) -> None:
        """Wait until every ended chunk is in the stream (before anything else writes to it);
        raise what failed on the background thread."""
        if self._thread is not None:
            self._thread.drain()

    def _write_data(self, data: bytes) -> None:
        self._stream.write(data)
        self._pos += len(data)
        self._data_crc = zlib.crc32(data, self._data_crc)

    def _write_raw(self, data: bytes) -> None:
        self._stream.write(data)
        self._pos += len(data)

    def _end_chunk(self) -> None:
        """End the open chunk: its records and message indexes taken from the buffers (which
        the appenders keep), its counts and times kept here; compressed and written by
        :meth:`_write_chunk`, on the background thread if there is one."""
        buf = self._chunk
        if not buf:
            return
        # per channel in the chunk: its (log_time, offset) pairs, first and last time
        used: list[tuple[int, array[int]]] = [
            (cid, pairs) for cid, pairs in self._indexes.items() if pairs
        ]
        start = min(min(pairs[0::2]) for _, pairs in used)
        end = max(max(pairs[0::2]) for _, pairs in used)
        indexes: list[tuple[int, bytes]] = []
        for cid, pairs in used:
            if _BIG_ENDIAN:  # pragma: no cover - MCAP is little-endian
                pairs = array("Q", pairs)
                pairs.byteswap()
            indexes.append((cid, pairs.tobytes()))
            self._message_counts[cid] += len(pairs) >> 1
        self._message_start = min(self._message_start, start) if self._chunk_count else start
        self._message_end = max(self._message_end, end)
        self._chunk_count += 1
        records = bytes(buf)
        buf.clear()
        for _, pairs in used:
            del pairs[:]
        if not self._background:
            self._write_chunk(records, start, end, indexes)
            return
        if self._thread is None:
            self._thread = _ChunkThread(self._write_chunk, self._name)
        self._thread.put((records, start, end, indexes))

    def _write_chunk(
        self, records: bytes, start: int, end: int, indexes: list[tuple[int, bytes]]
    ) -> None:
        """Compress one chunk and write it, its Message Index records and its Chunk Index
        (spooled); the only writer of the stream while chunks are queued."""
        compressed = self._compress(records)
        tail = self._compression_field + _U64.pack(len(compressed))
        head = _CHUNK_HEAD.pack(
            _CHUNK,
            8 + 8 + 8 + 4 + len(tail) + len(compressed),
            start,
            end,
            len(records),
            zlib.crc32(records),
        )
        chunk_start = self._pos
        self._write_data(head + tail)
        self._write_data(compressed)
        chunk_length = self._pos - chunk_start

        index_start = self._pos
        index_records: list[bytes] = []
        offsets: list[bytes] = []
        at = index_start
        for cid, entries in indexes:
            record = (
                _MESSAGE_INDEX_HEAD.pack(_MESSAGE_INDEX, 2 + 4 + len(entries), cid, len(entries))
                + entries
            )
            offsets.append(_CHANNEL_OFFSET.pack(cid, at))
            index_records.append(record)
            at += len(record)
        self._write_data(b"".join(index_records))
        offset_map = b"".join(offsets)
        self._chunk_index.append(
            _record(
                _CHUNK_INDEX,
                _U64.pack(start)
                + _U64.pack(end)
                + _U64.pack(chunk_start)
                + _U64.pack(chunk_length)
                + _U32.pack(len(offset_map))
                + offset_map
                + _U64.pack(self._pos - index_start)
                + self._compression_field
                + _U64.pack(len(compressed))
                + _U64.pack(len(records)),
            )
        )

    def _statistics(self) -> bytes:
        counts = {cid: n for cid, n in self._message_counts.items() if n}
        count_map = b"".join(_CHANNEL_OFFSET.pack(cid, n) for cid, n in counts.items())
        return _record(
            _STATISTICS,
            _STATISTICS_HEAD.pack(
                sum(counts.values()),
                len(self._schemas),
                len(self._channels),
                self._attachment_count,
                self._metadata_count,
                self._chunk_count,
                self._message_start,
                self._message_end,
            )
            + _U32.pack(len(count_map))
            + count_map,
        )


class _ChunkThread:
    """Runs a writer's ``_write_chunk`` for each ended chunk, in order, on one daemon thread.

    What it does there mostly runs without the GIL: zstd's and lz4's one-shot compress, CRC-32
    of a large buffer and the file's write release it (python-zstandard and python-lz4 wrap
    their C calls in Py_BEGIN_ALLOW_THREADS; CPython's zlib.crc32 does for inputs over 5 KiB),
    so on a second core the producer keeps running while a chunk is compressed. The queue holds
    at most :data:`_QUEUED_CHUNKS`; the first failure is kept and raised (naming the stream) by
    every later :meth:`put` (the next write that ends a chunk) and :meth:`drain` (flush,
    finish, a record written between chunks); nothing is written after it.
    """

    def __init__(self, work: Callable[..., None], name: str) -> None:
        self._work = work
        self._name = name
        self._queue: queue.Queue[tuple[Any, ...] | None] = queue.Queue(_QUEUED_CHUNKS)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="hilbridge-mcap", daemon=True)
        self._thread.start()

    def put(self, chunk: tuple[Any, ...]) -> None:
        self._raise()
        self._queue.put(chunk)  # waits while the queue is full

    def drain(self) -> None:
        self._queue.join()
        self._raise()

    def stop(self) -> None:
        """Write what is queued, then end the thread (what failed was raised by drain)."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()

    def _raise(self) -> None:
        exc = self._error
        if exc is not None:
            raise LogError(f"{self._name}: cannot write a chunk: {exc}") from exc

    def _run(self) -> None:
        while True:
            chunk = self._queue.get()
            try:
                if chunk is None:
                    return
                if self._error is None:
                    self._work(*chunk)
            except BaseException as exc:  # kept: the producer raises it
                self._error = exc
            finally:
                self._queue.task_done()


class _SummaryWriter:
    """Writes the summary groups in order, each with its Summary Offset, CRC as it goes."""

    def __init__(self, writer: McapWriter) -> None:
        self._w = writer
        self.start = writer._pos
        self._crc = 0
        self._groups: list[tuple[int, int, int]] = []

    def _write(self, data: bytes) -> None:
        self._w._write_raw(data)
        self._crc = zlib.crc32(data, self._crc)

    def group(self, opcode: int, records: list[bytes] | _Blocks) -> None:
        start = self._w._pos
        for data in records:
            self._write(data)
        if self._w._pos > start:
            self._groups.append((opcode, start, self._w._pos - start))

    def end(self) -> None:
        offsets_start = self._w._pos
        for opcode, start, length in self._groups:
            self._write(_SUMMARY_OFFSET_RECORD.pack(_SUMMARY_OFFSET, 17, opcode, start, length))
        head = _FOOTER_HEAD.pack(_FOOTER, 20, self.start, offsets_start)
        self._write(head)
        self._w._write_raw(_U32.pack(self._crc) + MAGIC)


def _not_writable(channel_id: int, log_time: object, exc: Exception) -> LogError:
    """What add_message and an appender raise for a message struct cannot pack."""
    return LogError(f"message on channel {channel_id} at {log_time!r}: not writable: {exc}")
