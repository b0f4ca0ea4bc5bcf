"""hilbridge's streaming MCAP writer, checked record by record against the specification
(https://mcap.dev/spec) and against the ``mcap`` package's reader and writer, on real files."""

from __future__ import annotations

import io
import os
import struct
import tracemalloc
import zlib
from pathlib import Path

import lz4.frame
import pytest
import zstandard
from mcap.reader import make_reader
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from hilbridge.errors import LogError
from hilbridge.log.mcap_writer import MAGIC, McapWriter
from hilbridge.log.reader import open_log

_DECOMPRESS = {
    "zstd": lambda data, size: zstandard.ZstdDecompressor().decompress(data, max_output_size=size),
    "lz4": lambda data, size: lz4.frame.decompress(data),
    "": lambda data, size: data,
}
_MCAP_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}


def _messages(n: int, channels: int) -> list[tuple[int, int, bytes, int, int]]:
    """(channel index, log_time, data, publish_time, sequence); times not sorted across
    channels (the sink's inputs are not), sizes varied."""
    out = []
    for i in range(n):
        c = (i * 7) % channels
        log_time = 1_000_000 * i + (c * 333 if i % 3 else 0)
        out.append((c, log_time, b'{"i":%d,"pad":"%s"}' % (i, b"x" * (i % 40)), log_time + 5, i))
    return out


def _write(
    path: Path,
    *,
    compression: str = "zstd",
    chunk_size: int = 2048,
    n: int = 1500,
    channels: int = 5,
    flush_every: int = 97,
    background: bool = True,
    late_records: bool = False,
) -> list[tuple[int, int, bytes, int, int]]:
    msgs = _messages(n, channels)
    with path.open("wb") as f:
        w = McapWriter(
            f,
            chunk_size=chunk_size,
            compression=compression,
            library="test",
            spool_dir=str(path.parent),
            background=background,
        )
        sid = w.register_schema("test.S", "jsonschema", b'{"type":"object"}')
        ids = [
            w.register_channel(f"/c{c}", "json", sid, {"k": str(c)} if c == 1 else None)
            for c in range(channels)
        ]
        w.register_channel("/never", "json", 0)  # registered, never written
        w.add_metadata("run", {"seed": "1"})
        for k, (c, t, data, pub, seq) in enumerate(msgs):
            w.add_message(ids[c], t, data, pub, seq)
            if k % flush_every == flush_every - 1:
                w.flush()
            if k == n // 2:
                w.add_attachment("profile.toml", b"mass_kg = 20.956\n", media_type="text/plain",
                                 log_time=t, create_time=17)  # fmt: skip
            if late_records and k == n // 3:  # records while ended chunks may be queued
                w.add_metadata("late", {"k": str(k)})
                w.add_message(w.register_channel("/late", "json", sid), t, b"{}", t, 1)
        w.finish()
    return msgs


def _records(data: bytes) -> list[tuple[int, object]]:
    """(file offset, record) of every top-level record, parsed by mcap's stream reader."""
    out: list[tuple[int, object]] = []
    pos = len(MAGIC)
    for record in StreamReader(io.BytesIO(data), emit_chunks=True).records:
        out.append((pos, record))
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        pos += 9 + length
    return out


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_every_chunk_is_followed_by_an_exact_message_index_per_channel(
    tmp_path: Path, compression: str
) -> None:
    path = tmp_path / "w.mcap"
    msgs = _write(path, compression=compression)
    data = path.read_bytes()
    records = _records(data)
    chunk_indexes = [r for _, r in records if isinstance(r, ChunkIndex)]
    chunks = [(i, off, r) for i, (off, r) in enumerate(records) if isinstance(r, Chunk)]
    assert len(chunks) > 20 and len(chunk_indexes) == len(chunks)
    seen: list[tuple[int, int]] = []
    for (i, offset, chunk), index in zip(chunks, chunk_indexes, strict=True):
        # the chunk index points at this chunk and its message indexes, byte exact
        assert (index.chunk_start_offset, data[offset]) == (offset, 0x06)
        assert index.chunk_length == records[i + 1][0] - offset
        assert index.compression == chunk.compression == {"none": ""}.get(compression, compression)
        assert (index.compressed_size, index.uncompressed_size) == (
            len(chunk.data),
            chunk.uncompressed_size,
        )
        records_bytes = _DECOMPRESS[chunk.compression](chunk.data, chunk.uncompressed_size)
        assert len(records_bytes) == chunk.uncompressed_size
        assert zlib.crc32(records_bytes) == chunk.uncompressed_crc
        indexes = []
        j = i + 1
        while j < len(records) and isinstance(records[j][1], MessageIndex):
            indexes.append(records[j])
            j += 1
        end_of_indexes = records[j][0]
        assert index.message_index_length == end_of_indexes - records[i + 1][0]
        assert index.message_index_offsets == {mi.channel_id: off for off, mi in indexes}
        # each entry points at a message of that channel at that time, inside the chunk
        in_chunk: list[tuple[int, int]] = []
        for _, mi in indexes:
            assert mi.records, "no empty message index"
            for log_time, at in mi.records:
                opcode, _, channel_id, _, t = struct.unpack_from("<BQHIQ", records_bytes, at)
                assert (opcode, channel_id, t) == (0x05, mi.channel_id, log_time)
                in_chunk.append((at, channel_id))
        # every message of the chunk is indexed exactly once
        n_in_chunk = 0
        pos = 0
        while pos < len(records_bytes):
            (length,) = struct.unpack_from("<Q", records_bytes, pos + 1)
            n_in_chunk += 1
            pos += 9 + length
        assert n_in_chunk == len(in_chunk) == len(set(in_chunk))
        times = [t for _, mi in indexes for t, _ in mi.records]
        assert (chunk.message_start_time, chunk.message_end_time) == (min(times), max(times))
        assert (index.message_start_time, index.message_end_time) == (min(times), max(times))
        seen.extend(sorted(in_chunk))
    assert len(seen) == len(msgs)


def test_summary_statistics_offsets_and_crcs(tmp_path: Path) -> None:
    path = tmp_path / "w.mcap"
    msgs = _write(path)
    data = path.read_bytes()
    assert data.startswith(MAGIC) and data.endswith(MAGIC)
    records = _records(data)
    (data_end_at,) = [off for off, r in records if isinstance(r, DataEnd)]
    data_end = records[[off for off, _ in records].index(data_end_at)][1]
    assert isinstance(data_end, DataEnd)
    # DataEnd's CRC covers every byte before it, magic and header included
    assert data_end.data_section_crc == zlib.crc32(data[:data_end_at])
    footer = records[-1][1]
    assert isinstance(footer, Footer)
    summary_start = data_end_at + 13
    assert footer.summary_start == summary_start
    footer_at = len(data) - len(MAGIC) - 29
    assert footer.summary_crc == zlib.crc32(data[summary_start : footer_at + 25])
    summary = [(off, r) for off, r in records if summary_start <= off < footer_at]
    kinds = [type(r) for _, r in summary]
    # grouped by opcode, in the order the reference writers use, then the offsets
    order = [Schema, Channel, Statistics, ChunkIndex, AttachmentIndex, MetadataIndex]
    groups = [k for i, k in enumerate(kinds) if i == 0 or kinds[i - 1] is not k]
    assert groups == [*order, SummaryOffset]
    offsets = [r for _, r in summary if isinstance(r, SummaryOffset)]
    assert footer.summary_offset_start == next(
        o for o, r in summary if isinstance(r, SummaryOffset)
    )
    for so in offsets:
        members = [
            (o, r) for o, r in summary if so.group_start <= o < so.group_start + so.group_length
        ]
        assert members and all(data[o] == so.group_opcode for o, _ in members)
        assert sum(1 for o, _ in summary if data[o] == so.group_opcode) == len(members)
    (stats,) = [r for _, r in summary if isinstance(r, Statistics)]
    assert stats.message_count == len(msgs)
    assert (stats.schema_count, stats.channel_count) == (1, 6)
    assert (stats.attachment_count, stats.metadata_count) == (1, 1)
    assert stats.chunk_count == sum(isinstance(r, Chunk) for _, r in records)
    assert stats.message_start_time == min(t for _, t, _, _, _ in msgs)
    assert stats.message_end_time == max(t for _, t, _, _, _ in msgs)
    expected_counts = {c + 1: sum(1 for m in msgs if m[0] == c) for c in range(5)}
    assert stats.channel_message_counts == expected_counts
    channels = {r.id: r for _, r in summary if isinstance(r, Channel)}
    assert channels[2].metadata == {"k": "1"} and channels[6].topic == "/never"
    (attachment_index,) = [r for _, r in summary if isinstance(r, AttachmentIndex)]
    at = attachment_index.offset
    assert data[at] == 0x09 and attachment_index.data_size == len(b"mass_kg = 20.956\n")
    (metadata_index,) = [r for _, r in summary if isinstance(r, MetadataIndex)]
    assert data[metadata_index.offset] == 0x0C and metadata_index.name == "run"
    assert isinstance(records[0][1], Header) and records[0][1].library == "test"


def test_same_messages_as_the_mcap_packages_writer(tmp_path: Path) -> None:
    ours, theirs = tmp_path / "ours.mcap", tmp_path / "theirs.mcap"
    msgs = _write(ours, n=800)
    with theirs.open("wb") as f:
        w = Writer(f, chunk_size=2048, compression=_MCAP_COMPRESSION["zstd"])
        w.start(profile="", library="test")
        sid = w.register_schema("test.S", "jsonschema", b'{"type":"object"}')
        ids = [w.register_channel(f"/c{c}", "json", sid) for c in range(5)]
        for c, t, data, pub, seq in msgs:
            w.add_message(ids[c], t, data, pub, seq)
        w.finish()

    def read(path: Path) -> tuple[list[tuple[str, int, int, int, bytes]], dict[int, int]]:
        with path.open("rb") as f:
            reader = make_reader(f, validate_crcs=True)
            got = [
                (ch.topic, m.log_time, m.publish_time, m.sequence, m.data)
                for _, ch, m in reader.iter_messages(log_time_order=True)
            ]
            summary = reader.get_summary()
            assert summary is not None and summary.statistics is not None
            return got, dict(summary.statistics.channel_message_counts)

    assert read(ours) == read(theirs)
    with ours.open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        (attachment,) = reader.iter_attachments()
        assert isinstance(attachment, Attachment)
        assert (attachment.name, attachment.media_type, attachment.data) == (
            "profile.toml",
            "text/plain",
            b"mass_kg = 20.956\n",
        )
        assert attachment.create_time == 17
        (metadata,) = reader.iter_metadata()
        assert isinstance(metadata, Metadata) and metadata.metadata == {"seed": "1"}


def test_memory_stays_flat_however_many_chunks(tmp_path: Path) -> None:
    # The live recorder ends a chunk every half second for hours: the writer must hold
    # nothing per chunk (the mcap package's would hold ~1.7 KB per chunk here).
    path = tmp_path / "long.mcap"
    with path.open("wb") as f:
        w = McapWriter(f, spool_dir=str(tmp_path))
        sid = w.register_schema("s", "jsonschema", b"{}")
        ids = [w.register_channel(f"/t{i}", "json", sid) for i in range(20)]
        t = 0

        def chunks(n: int) -> None:
            nonlocal t
            for _ in range(n):
                for cid in ids:
                    t += 1000
                    w.add_message(cid, t, b'{"x":1.25}', t, 0)
                w.flush()

        chunks(400)  # past the in-memory part of the index spool
        tracemalloc.start()
        try:
            chunks(10)
            before = tracemalloc.get_traced_memory()[0]
            chunks(1500)
            growth = tracemalloc.get_traced_memory()[0] - before
            w.finish()
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
    assert growth < 8 << 10, growth  # bytes over 1500 chunks
    assert peak - before < 1 << 20, peak - before  # the summary is streamed in blocks
    assert os.listdir(tmp_path) == ["long.mcap"]  # the spool files are unlinked
    summary = open_log(path).summary()
    assert summary.message_count == 1910 * 20
    assert summary.topics["/t7"].message_count == 1910


def test_bad_messages_change_nothing(tmp_path: Path) -> None:
    path = tmp_path / "bad.mcap"
    with path.open("wb") as f:
        w = McapWriter(f)
        cid = w.register_channel("/a", "json", 0)
        w.add_message(cid, 5, b"{}", 5, 1)
        with pytest.raises(LogError, match="unknown channel id 9"):
            w.add_message(9, 6, b"{}", 6, 2)
        with pytest.raises(LogError, match="channel 1 at -1"):
            w.add_message(cid, -1, b"{}", 0, 2)
        with pytest.raises(LogError, match="channel 1"):
            w.add_message(cid, 7, "{}", 7, 2)  # type: ignore[arg-type]
        with pytest.raises(LogError, match="channel 1"):
            w.add_message(cid, 7, b"{}", 7, 1 << 32)
        with pytest.raises(LogError, match="unknown schema id 3"):
            w.register_channel("/b", "json", 3)
        w.add_message(cid, 8, b"[]", 8, 2)
        w.finish()
        w.finish()  # idempotent
        with pytest.raises(LogError, match="finished"):
            w.register_channel("/c", "json", 0)
    got = [(m.log_time_ns, m.sequence, m.data) for m in open_log(path).iter_messages()]
    assert got == [(5, 1, {}), (8, 2, [])]


def test_an_appender_numbers_its_channels_messages_and_bad_ones_change_nothing(
    tmp_path: Path,
) -> None:
    path = tmp_path / "appended.mcap"
    with path.open("wb") as f:
        w = McapWriter(f, chunk_size=200)
        a, b = w.register_channel("/a", "json", 0), w.register_channel("/b", "json", 0)
        with pytest.raises(LogError, match="unknown channel id 9"):
            w.appender(9)
        append_a, append_b = w.appender(a), w.appender(b)
        for i in range(20):  # 20 messages of 41 bytes a record: chunks end past 200 bytes
            append_a(10 * i, b'{"i":%d}' % i, 10 * i + 1)
            if i % 4 == 0:
                append_b(10 * i + 5, b"[]", 10 * i + 5)
        for bad_time in (-1, 1 << 64, 1.5):
            with pytest.raises(LogError, match="channel 1"):
                append_a(bad_time, b"{}", 0)  # type: ignore[arg-type]
        with pytest.raises(LogError, match="channel 2"):
            append_b(300, "[]", 300)  # type: ignore[arg-type]
        append_a(400, b"{}", 400)
        assert w.message_count == 26 and w.chunk_count >= 3
        w.finish()
    got = [
        (m.topic, m.log_time_ns, m.publish_time_ns, m.sequence)
        for m in open_log(path).iter_messages()
    ]
    assert [g for g in got if g[0] == "/a"] == [
        *(("/a", 10 * i, 10 * i + 1, i + 1) for i in range(20)),
        ("/a", 400, 400, 21),
    ]
    assert [g for g in got if g[0] == "/b"] == [
        ("/b", 40 * k + 5, 40 * k + 5, k + 1) for k in range(5)
    ]
    with path.open("rb") as f:  # the chunks, their indexes and the summary check out
        reader = make_reader(f, validate_crcs=True)
        assert len(list(reader.iter_messages())) == 26
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == 26
        assert summary.statistics.channel_message_counts == {a: 21, b: 5}


def test_an_empty_file_is_valid(tmp_path: Path) -> None:
    path = tmp_path / "empty.mcap"
    with path.open("wb") as f:
        McapWriter(f).finish()
    records = _records(path.read_bytes())
    assert [type(r) for _, r in records] == [Header, DataEnd, Statistics, SummaryOffset, Footer]
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        assert list(reader.iter_messages()) == []
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == 0


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_the_background_thread_writes_the_same_bytes(tmp_path: Path, compression: str) -> None:
    # chunks ended by size (2 KiB) and by flush, records between them (metadata, an
    # attachment, a channel registered late): compressed, checksummed and written on the
    # background thread or inline, the file is the same to the byte
    files = {}
    for background in (True, False):
        path = tmp_path / f"{background}.mcap"
        _write(path, compression=compression, background=background, late_records=True)
        files[background] = path.read_bytes()
    assert files[True] == files[False]
    assert sum(isinstance(r, Chunk) for _, r in _records(files[True])) > 50


def test_a_chunk_that_fails_on_the_background_thread_is_raised_naming_the_file(
    tmp_path: Path,
) -> None:
    # a real failing write: a FIFO whose reader has gone (EPIPE on the thread's write)
    from hilbridge.log.recorder import Recorder

    path = tmp_path / "gone.mcap"
    os.mkfifo(path)
    reader = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # so that opening it to write works
    rec = Recorder(path, chunk_size=4096)
    ch = rec.channel("/t", "hilbridge.TruthState")
    os.close(reader)
    with pytest.raises(LogError, match=f"{path}: cannot write a chunk: .*Broken pipe"):
        for i in range(100_000):  # a chunk every ~200 messages: the failure surfaces at one
            rec.write(ch, i, b'{"i":%d}' % i)
    with pytest.raises(LogError, match=str(path)):
        rec.flush()
    with pytest.raises(LogError, match=str(path)):
        rec.close()
    assert rec.closed
