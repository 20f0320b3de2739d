"""The structure of an MCAP trial file, checked whole before any chunk is decompressed.

:func:`_layout` walks the file: the footer, the summary CRC and the data section CRC where
written, every record and length-prefixed field within its section and record (:class:`_Fields`),
absurd sizes refused before allocating (:data:`MAX_CHUNK_BYTES`), the Header's profile the
contract's (:data:`PROFILE`), and the summary's chunk and metadata indexes naming exactly the
file's Chunk and Metadata records. What mcap's readers pass over silently (a short read, a field
running into the next record) is refused here naming the record and field (tests/io/test_mcap_trial.py,
tests/fuzz/). The chunks' contents are read afterwards, by pipeline/io/mcap_records.py.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from mcap.opcode import Opcode
from mcap.records import Channel, ChunkIndex, MetadataIndex, Schema, Statistics
from mcap.summary import Summary

from pipeline.core.errors import TrialFormatError


_MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEAD = struct.Struct("<BQ")  # opcode, length of the record's content
_MESSAGE_HEAD = 2 + 4 + 8 + 8  # channel_id, sequence, log_time, publish_time
_FOOTER_BYTES = 9 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, summary_crc
_DATA_END_BYTES = 9 + 4
PROFILE = "ros2"  # the trial contract's MCAP profile (README, "Data contracts")
COMPRESSIONS = ("", "zstd", "lz4")
# A chunk claiming more uncompressed bytes than this is refused before anything is allocated:
# recorders write chunks of about 1 MiB (mcap's writers, rosbag2), so 1 GiB is absurd, not large.
MAX_CHUNK_BYTES = 1 << 30
# Opcodes of records that belong to the data section only, or to the summary section only.
_DATA_ONLY = (
    Opcode.HEADER,
    Opcode.MESSAGE,
    Opcode.CHUNK,
    Opcode.MESSAGE_INDEX,
    Opcode.ATTACHMENT,
    Opcode.METADATA,
    Opcode.DATA_END,
    Opcode.FOOTER,
)
_SUMMARY_ONLY = (
    Opcode.STATISTICS,
    Opcode.CHUNK_INDEX,
    Opcode.ATTACHMENT_INDEX,
    Opcode.METADATA_INDEX,
    Opcode.SUMMARY_OFFSET,
    Opcode.FOOTER,
)


def _opcode_name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.title().replace("_", "")  # e.g. "ChunkIndex"
    except ValueError:
        return f"opcode 0x{opcode:02x}"


class _Fields:
    """The fields of one record's content, read in order and strictly: a field that does not fit in
    its record is refused by name before anything is allocated for it (mcap's readers keep a short
    read, or read on into the next record)."""

    __slots__ = ("path", "data", "pos", "end", "what")

    def __init__(self, path: Path, data: bytes, start: int, end: int, what: str):
        self.path, self.data, self.pos, self.end, self.what = path, data, start, end, what

    def fail(self, field: str, problem: str):
        raise TrialFormatError(self.path, f"{self.what} {field}", problem)

    def _room(self, n: int, field: str, what: str) -> None:
        if n > self.end - self.pos:
            self.fail(field, f"{what} {n} runs past the end of the record ({self.end - self.pos} bytes left)")

    def int(self, size: int, field: str) -> int:
        self._room(size, field, "a field of size")
        value = int.from_bytes(self.data[self.pos : self.pos + size], "little")
        self.pos += size
        return value

    def span(self, size_bytes: int, field: str) -> tuple[int, int]:
        """File positions of a length-prefixed byte string (prefix of ``size_bytes`` bytes)."""
        n = self.int(size_bytes, f"{field} length")
        self._room(n, field, "length")
        start = self.pos
        self.pos += n
        return start, self.pos

    def string(self, field: str) -> str:
        start, end = self.span(4, field)
        raw = self.data[start:end]
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError:
            self.fail(field, f"expected UTF-8 text, got {raw[:60]!r}")

    def string_map(self, field: str) -> dict[str, str]:
        start, end = self.span(4, field)
        entries = _Fields(self.path, self.data, start, end, self.what)
        out: dict[str, str] = {}
        while entries.pos < end:
            key = entries.string(f"{field} key")
            value = entries.string(f"{field}[{key!r}]")
            if key in out:
                self.fail(field, f"key {key!r} appears twice")
            out[key] = value
        return out

    def id_map(self, field: str) -> dict[int, int]:
        """A map of uint16 ids to uint64 values (Statistics' message counts, ChunkIndex's offsets)."""
        start, end = self.span(4, field)
        if (end - start) % 10:
            self.fail(field, f"{end - start} bytes is not a whole number of (uint16, uint64) entries")
        out: dict[int, int] = {}
        for at in range(start, end, 10):
            key, value = struct.unpack_from("<HQ", self.data, at)
            if key in out:
                self.fail(field, f"id {key} appears twice")
            out[key] = value
        return out


def _schema_of(f: _Fields) -> Schema:
    schema_id = f.int(2, "id")
    name, encoding = f.string("name"), f.string("encoding")
    start, end = f.span(4, "data")
    if schema_id == 0:
        f.fail("id", "schema id 0 is reserved (it means 'no schema')")
    return Schema(id=schema_id, name=name, encoding=encoding, data=f.data[start:end])


def _channel_of(f: _Fields) -> Channel:
    channel_id, schema_id = f.int(2, "id"), f.int(2, "schema_id")
    topic, encoding = f.string("topic"), f.string("message_encoding")
    return Channel(id=channel_id, schema_id=schema_id, topic=topic, message_encoding=encoding, metadata=f.string_map("metadata"))


@dataclass(frozen=True)
class _ChunkAt:
    """A Chunk record found in the data section, its fields checked; ``records`` = file positions."""

    offset: int
    length: int  # of the whole record
    message_start_time: int
    message_end_time: int
    uncompressed_size: int
    uncompressed_crc: int
    compression: str
    records: tuple[int, int]

    @property
    def what(self) -> str:
        return f"Chunk record at byte {self.offset}"


def _chunk_at(path: Path, data: bytes, pos: int, end: int) -> _ChunkAt:
    f = _Fields(path, data, pos + 9, end, f"Chunk record at byte {pos}")
    start_time, end_time = f.int(8, "message_start_time"), f.int(8, "message_end_time")
    size, crc = f.int(8, "uncompressed_size"), f.int(4, "uncompressed_crc")
    compression = f.string("compression")
    records = f.span(8, "records")
    n = records[1] - records[0]
    if compression not in COMPRESSIONS:
        f.fail("compression", f"expected one of {list(COMPRESSIONS)}, got {compression!r}")
    if start_time > end_time:
        f.fail("message_start_time", f"{start_time} ns is after message_end_time {end_time} ns")
    if size > MAX_CHUNK_BYTES:
        f.fail("uncompressed_size", f"{size} bytes is absurd (limit {MAX_CHUNK_BYTES} = 1 GiB); refused before allocating")
    if compression == "" and size != n:
        f.fail("uncompressed_size", f"{size} bytes, but the uncompressed chunk holds {n} bytes of records")
    stored = -1  # the frame's own content size, where its header has one: checked before decompressing
    try:
        if compression == "zstd":
            import zstandard

            stored = zstandard.frame_content_size(data[records[0] : records[1]])
        elif compression == "lz4":
            import lz4.frame

            stored = lz4.frame.get_frame_info(data[records[0] : records[1]])["content_size"] or -1
    except Exception as exc:
        f.fail("records", f"not a {compression} frame ({type(exc).__name__}: {exc})")
    if stored != -1 and stored != size:
        f.fail("uncompressed_size", f"{size} bytes, but the {compression} frame holds {stored}")
    return _ChunkAt(pos, end - pos, start_time, end_time, size, crc, compression, records)


@dataclass
class _Layout:
    """What the walk of a whole file found: every record fits its section and parses."""

    metadata: list[tuple[int, int, str, dict[str, str]]]  # (offset, record length, name, map) in file order
    chunks: list[_ChunkAt]  # in file order
    messages_outside_chunks: int
    summary: Summary
    # chunk number -> its MessageIndex records: (offset, record length, channel id, (start, end) of the entries)
    message_indexes: dict[int, list[tuple[int, int, int, tuple[int, int]]]] = field(default_factory=dict)


def _layout(path: Path, data: bytes) -> _Layout:
    """Check the structure of a whole MCAP file (magic bytes already checked) without decompressing.

    Footer: a Footer record before the closing magic, ``summary_start`` inside the file where the
    data section ends, the summary CRC when written (as @mcap/core checks it: "Incorrect summary
    CRC"). Data section: a Header with the contract's profile first, every record within the data
    section, Header, Metadata, Schema, Channel and Chunk fields within their records, chunk sizes
    sane, a DataEnd record right before the summary and its data section CRC when written (non-zero).
    Summary: every record within it and parsed strictly; its chunk and metadata indexes name exactly
    the Chunk and Metadata records of the data section. Damage → :class:`TrialFormatError` naming
    the record and field.
    """
    size = len(data)
    footer_at = size - len(_MAGIC) - _FOOTER_BYTES
    if footer_at < len(_MAGIC) + 9:
        raise TrialFormatError(path, "", f"truncated MCAP ({size} bytes cannot hold a header and a footer); rejected")
    opcode, length = _RECORD_HEAD.unpack_from(data, footer_at)
    if opcode != Opcode.FOOTER or length != _FOOTER_BYTES - 9:
        raise TrialFormatError(
            path,
            "footer",
            f"expected a Footer record of {_FOOTER_BYTES - 9} bytes at byte {footer_at} "
            f"(before the closing magic), got {_opcode_name(opcode)} of {length} bytes",
        )
    summary_start, summary_offset_start, summary_crc = struct.unpack_from("<QQI", data, footer_at + 9)
    if summary_start == 0:
        raise TrialFormatError(path, "", "MCAP without a summary section; rejected")
    if not len(_MAGIC) < summary_start <= footer_at:
        where = (
            "beyond the end of the file"
            if summary_start >= size
            else "past the footer"
            if summary_start > footer_at
            else "into the magic bytes"
        )
        raise TrialFormatError(
            path, "footer summary_start", f"{summary_start} points {where} ({size}-byte file, footer at byte {footer_at})"
        )
    if summary_offset_start and not summary_start <= summary_offset_start <= footer_at:
        raise TrialFormatError(
            path,
            "footer summary_offset_start",
            f"{summary_offset_start} lies outside the summary section (bytes {summary_start} to {footer_at})",
        )
    if summary_crc:
        actual = zlib.crc32(data[footer_at : footer_at + _FOOTER_BYTES - 4], zlib.crc32(data[summary_start:footer_at]))
        if actual != summary_crc:
            raise TrialFormatError(
                path,
                "footer summary_crc",
                f"incorrect summary CRC (the footer records 0x{summary_crc:08x}, the summary section gives 0x{actual:08x})",
            )
    # The data section CRC first, where the DataEnd record is where it belongs: damage anywhere in
    # the data section is then named as such before any of its fields is read.
    data_end = summary_start - _DATA_END_BYTES
    if data_end >= len(_MAGIC) and _RECORD_HEAD.unpack_from(data, data_end) == (Opcode.DATA_END, 4):
        _check_data_crc(path, data, data_end)

    metadata: list[tuple[int, int, str, dict[str, str]]] = []
    chunks: list[_ChunkAt] = []
    message_indexes: dict[int, list[tuple[int, int, int, tuple[int, int]]]] = {}
    messages = 0
    previous = None  # opcode of the record before
    pos, limit = len(_MAGIC), summary_start
    while True:
        if pos >= limit:
            raise TrialFormatError(
                path, "data section", f"no DataEnd record before byte {limit} (the footer's summary_start): the data section is not closed"
            )
        if limit - pos < 9:
            raise TrialFormatError(
                path,
                f"record at byte {pos}",
                f"header cut short ({limit - pos} bytes before byte {limit}, where the footer's summary_start ends the data section)",
            )
        opcode, length = _RECORD_HEAD.unpack_from(data, pos)
        what = f"{_opcode_name(opcode)} record at byte {pos}"
        if length > limit - pos - 9:
            raise TrialFormatError(
                path,
                f"{what} length",
                f"{length} bytes run past the end of the data section "
                f"({limit - pos - 9} bytes left before byte {limit}, the footer's summary_start)",
            )
        end = pos + 9 + length
        fields = _Fields(path, data, pos + 9, end, what)
        if pos == len(_MAGIC):
            if opcode != Opcode.HEADER:
                raise TrialFormatError(path, "header", f"expected a Header record after the magic bytes, got {what}")
            profile = fields.string("profile")
            fields.string("library")
            if profile != PROFILE:
                fields.fail("profile", f"expected {PROFILE!r} (the trial contract), got {profile!r}")
        elif opcode == Opcode.METADATA:
            name = fields.string("name")
            metadata.append((pos, end - pos, name, fields.string_map("metadata")))
        elif opcode == Opcode.CHUNK:
            chunks.append(_chunk_at(path, data, pos, end))
        elif opcode == Opcode.MESSAGE_INDEX:
            if previous not in (Opcode.CHUNK, Opcode.MESSAGE_INDEX):
                raise TrialFormatError(path, what, "a message index that does not follow a Chunk record")
            channel_id = fields.int(2, "channel_id")
            entries = fields.span(4, "records")
            if (entries[1] - entries[0]) % 16:
                fields.fail("records", f"{entries[1] - entries[0]} bytes is not a whole number of (log_time, offset) entries")
            message_indexes.setdefault(len(chunks) - 1, []).append((pos, end - pos, channel_id, entries))
        elif opcode == Opcode.MESSAGE:
            if length < _MESSAGE_HEAD:
                fields.fail("length", f"{length} bytes cannot hold a message's fixed fields ({_MESSAGE_HEAD} bytes)")
            messages += 1
        elif opcode == Opcode.SCHEMA:
            _schema_of(fields)
        elif opcode == Opcode.CHANNEL:
            _channel_of(fields)
        elif opcode == Opcode.DATA_END:
            fields.int(4, "data_section_crc")
            if end != limit:
                raise TrialFormatError(
                    path, "footer summary_start", f"{limit} is not where the data section ends (its DataEnd record ends at byte {end})"
                )
            _check_data_crc(path, data, pos)
            break
        elif opcode in _SUMMARY_ONLY or opcode == Opcode.HEADER:
            raise TrialFormatError(path, what, "this record does not belong in the data section")
        previous = opcode
        pos = end  # other records (attachments, unknown opcodes) are skipped, as mcap does

    summary = Summary()
    pos = summary_start
    while pos < footer_at:
        if footer_at - pos < 9:
            raise TrialFormatError(path, f"summary record at byte {pos}", "header cut short by the footer")
        opcode, length = _RECORD_HEAD.unpack_from(data, pos)
        what = f"summary {_opcode_name(opcode)} record at byte {pos}"
        if length > footer_at - pos - 9:
            raise TrialFormatError(
                path,
                f"{what} length",
                f"{length} bytes run past the end of the summary section ({footer_at - pos - 9} bytes left before the footer)",
            )
        end = pos + 9 + length
        f = _Fields(path, data, pos + 9, end, what)
        if opcode == Opcode.SCHEMA:
            schema = _schema_of(f)
            if summary.schemas.setdefault(schema.id, schema) != schema:
                f.fail("id", f"a second, different schema with id {schema.id}")
        elif opcode == Opcode.CHANNEL:
            channel = _channel_of(f)
            if summary.channels.setdefault(channel.id, channel) != channel:
                f.fail("id", f"a second, different channel with id {channel.id}")
        elif opcode == Opcode.STATISTICS:
            if summary.statistics is not None:
                f.fail("", "a second Statistics record")
            summary.statistics = Statistics(
                message_count=f.int(8, "message_count"),
                schema_count=f.int(2, "schema_count"),
                channel_count=f.int(4, "channel_count"),
                attachment_count=f.int(4, "attachment_count"),
                metadata_count=f.int(4, "metadata_count"),
                chunk_count=f.int(4, "chunk_count"),
                message_start_time=f.int(8, "message_start_time"),
                message_end_time=f.int(8, "message_end_time"),
                channel_message_counts=f.id_map("channel_message_counts"),
            )
        elif opcode == Opcode.CHUNK_INDEX:
            start_time, end_time = f.int(8, "message_start_time"), f.int(8, "message_end_time")
            offset, chunk_length = f.int(8, "chunk_start_offset"), f.int(8, "chunk_length")
            offsets, index_length = f.id_map("message_index_offsets"), f.int(8, "message_index_length")
            summary.chunk_indexes.append(
                ChunkIndex(
                    message_start_time=start_time,
                    message_end_time=end_time,
                    chunk_start_offset=offset,
                    chunk_length=chunk_length,
                    message_index_offsets=offsets,
                    message_index_length=index_length,
                    compression=f.string("compression"),
                    compressed_size=f.int(8, "compressed_size"),
                    uncompressed_size=f.int(8, "uncompressed_size"),
                )
            )
        elif opcode == Opcode.METADATA_INDEX:
            summary.metadata_indexes.append(MetadataIndex(offset=f.int(8, "offset"), length=f.int(8, "length"), name=f.string("name")))
        elif opcode == Opcode.SUMMARY_OFFSET:
            f.int(1, "group_opcode")
            start, group_length = f.int(8, "group_start"), f.int(8, "group_length")
            if start < summary_start or start + group_length > footer_at:
                f.fail(
                    "group_start",
                    f"the group (bytes {start} to {start + group_length}) lies outside the summary "
                    f"section (bytes {summary_start} to {footer_at})",
                )
        elif opcode in _DATA_ONLY:
            raise TrialFormatError(path, what, "this record does not belong in the summary section")
        pos = end  # attachment indexes and unknown opcodes are skipped, as mcap does

    by_offset = {chunk.offset: (number, chunk) for number, chunk in enumerate(chunks)}
    if summary.chunk_indexes:
        indexed = set()
        for index in summary.chunk_indexes:
            what = f"summary ChunkIndex record for byte {index.chunk_start_offset}"
            number, chunk = by_offset.get(index.chunk_start_offset, (None, None))
            if chunk is None:
                raise TrialFormatError(path, what, "no Chunk record starts there")
            if chunk.offset in indexed:
                raise TrialFormatError(path, what, "the chunk is indexed twice")
            indexed.add(chunk.offset)
            records = message_indexes.get(number, [])
            for name, ours, theirs in (
                ("message_index_offsets", index.message_index_offsets, {c: at for at, _, c, _ in records}),
                ("message_index_length", index.message_index_length, sum(length for _, length, _, _ in records)),
            ):
                if ours != theirs:
                    raise TrialFormatError(path, f"{what} {name}", f"{ours!r}, but the chunk's MessageIndex records give {theirs!r}")
            for field_name, ours, theirs in (
                ("chunk_length", index.chunk_length, chunk.length),
                ("compression", index.compression, chunk.compression),
                ("compressed_size", index.compressed_size, chunk.records[1] - chunk.records[0]),
                ("uncompressed_size", index.uncompressed_size, chunk.uncompressed_size),
                ("message_start_time", index.message_start_time, chunk.message_start_time),
                ("message_end_time", index.message_end_time, chunk.message_end_time),
            ):
                if ours != theirs:
                    raise TrialFormatError(path, f"{what} {field_name}", f"{ours!r} differs from the chunk's {theirs!r}")
        for chunk in chunks:
            if chunk.offset not in indexed:
                raise TrialFormatError(path, chunk.what, "not in the summary's chunk index (its messages would not be read)")
    if summary.metadata_indexes:
        indexed = sorted((m.offset, m.length, m.name) for m in summary.metadata_indexes)
        found = sorted((offset, length, name) for offset, length, name, _ in metadata)
        if indexed != found:
            wrong = next((a, b) for a, b in zip(indexed + [None] * len(found), found + [None] * len(indexed)) if a != b)
            raise TrialFormatError(
                path, "summary MetadataIndex", f"expected (offset, length, name) = {wrong[1]} as the data section holds, got {wrong[0]}"
            )
    return _Layout(metadata, chunks, messages, summary, message_indexes)


def _check_data_crc(path: Path, data: bytes, data_end: int) -> None:
    """The DataEnd record at ``data_end``: its data section CRC, where written (non-zero), is that of the bytes before it."""
    (recorded,) = struct.unpack_from("<I", data, data_end + 9)
    if recorded:
        actual = zlib.crc32(memoryview(data)[:data_end])
        if actual != recorded:
            raise TrialFormatError(
                path,
                f"DataEnd record at byte {data_end} data_section_crc",
                f"incorrect data section CRC (recorded 0x{recorded:08x}, the data section gives 0x{actual:08x})",
            )
