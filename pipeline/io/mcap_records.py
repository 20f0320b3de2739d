"""Reading the messages of an MCAP trial file in bulk: :func:`_read_records`.

The structure is checked first (pipeline/io/mcap_structure.py, without decompressing anything);
then each chunk is decompressed and CRC-checked and its Message records are viewed as numpy
records, run by run (:func:`_message_runs`, :func:`_read_chunks`), its message indexes must list
exactly its messages, and the summary's Statistics must count what was read. A valid file gives
what mcap's ``iter_messages`` gives; what mcap refuses is refused too, and more: damage mcap
passes over silently is refused naming the record and field (tests/io/test_mcap_trial.py,
tests/fuzz/). The result is one :class:`RawTopic` per topic, in file order, and the file's
Metadata records; turning them into a trial is pipeline/io/mcap_trial.py's job.
"""

from __future__ import annotations

import functools
import io
import struct
import zlib
from pathlib import Path

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Schema

from pipeline.core.errors import TrialFormatError
from pipeline.io.mcap_messages import RawTopic
from pipeline.io.mcap_structure import _MAGIC, _MESSAGE_HEAD, _RECORD_HEAD, _ChunkAt, _Layout, _layout


class ChunkRecordError(McapError):
    """A record inside a chunk does not fit it (only possible in a chunk without a CRC)."""


class _ExactStream(ReadDataStream):
    """mcap's ``ReadDataStream`` that refuses a short read (mcap's returns what there is)."""

    def read(self, length: int) -> bytes:
        data = super().read(length)
        if len(data) != length:
            raise ChunkRecordError(f"a field of {length} bytes runs past the end of its record")
        return data


@functools.lru_cache(maxsize=64)
def _message_dtype(length: int) -> np.dtype:
    """One Message record (opcode, length, fields, data) whose content is ``length`` bytes."""
    return np.dtype(
        [
            ("opcode", "u1"),
            ("length", "<u8"),
            ("channel_id", "<u2"),
            ("sequence", "<u4"),
            ("log_time", "<u8"),
            ("publish_time", "<u8"),
            ("data", "u1", (length - _MESSAGE_HEAD,)),
        ]
    )


def _message_runs(buf: bytes, defined: list | None = None) -> list[list[int]]:
    """Walk the records of one decompressed chunk; runs ``[offset, length, count]`` of Message records.

    A run is consecutive Message records whose content is ``length`` bytes each, the first at byte
    ``offset``. The walk is mcap's ``breakup_chunk``: record by record, Schema and Channel records
    parsed by mcap's record classes, other opcodes skipped. Where a run has gone on for a few
    records, the next records are checked in one numpy step for the same header (opcode 5, same
    length) at the same stride; the run is extended by exactly the records that have it, so the
    result is that of the record-by-record walk. A record cut short by the chunk's end, a Schema or
    Channel record whose fields do not fit its length, or a Message shorter than its fixed fields
    raises :class:`ChunkRecordError` (mcap's walk would read on into the next records or
    silently keep a short read; only possible in a chunk without a CRC). The Schema and Channel
    records are appended to ``defined`` if given.
    """
    n = len(buf)
    runs: list[list[int]] = []
    run = None
    next_try = 0
    pos = 0
    unpack = _RECORD_HEAD.unpack_from
    while pos < n:
        if pos + 9 > n:
            raise ChunkRecordError(f"record header cut short at byte {pos} of a {n}-byte chunk")
        opcode, length = unpack(buf, pos)
        end = pos + 9 + length
        if end > n:
            raise ChunkRecordError(f"record of {length} bytes at byte {pos} runs past the end of a {n}-byte chunk")
        if opcode == Opcode.MESSAGE:
            if length < _MESSAGE_HEAD:
                raise ChunkRecordError(f"message record of {length} bytes at byte {pos} (fewer than {_MESSAGE_HEAD})")
            if run is not None and run[1] == length:
                run[2] += 1
            else:
                run = [pos, length, 1]
                runs.append(run)
                next_try = 4
            pos = end
            if run[2] >= next_try:
                step = 9 + length
                m = (n - pos) // step
                if m:  # opcode and length of the next m records if the run went on (unaligned strided views)
                    opcodes = np.ndarray((m,), dtype=np.uint8, buffer=buf, offset=pos, strides=(step,))
                    lengths = np.ndarray((m,), dtype="<u8", buffer=buf, offset=pos + 1, strides=(step,))
                    same = (opcodes == Opcode.MESSAGE) & (lengths == length)
                    k = m if same.all() else int(np.argmin(same))
                    run[2] += k
                    pos += k * step
                next_try = run[2] + 32  # a short extension: go record by record for a while
        else:
            run = None
            if opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
                record = (Schema if opcode == Opcode.SCHEMA else Channel).read(_ExactStream(io.BytesIO(buf[pos + 9 : end])))
                if defined is not None:
                    defined.append(record)
            pos = end
    return runs


def _chunk_records(path: Path, data: bytes, chunk: _ChunkAt) -> bytes:
    """The records of one chunk, decompressed (at most ``uncompressed_size`` bytes) and CRC-checked."""
    raw = data[chunk.records[0] : chunk.records[1]]
    try:
        if chunk.compression == "zstd":
            import zstandard

            buf = zstandard.decompress(raw, chunk.uncompressed_size)  # what mcap's get_chunk_data_stream calls
        elif chunk.compression == "lz4":
            import lz4.frame

            buf = lz4.frame.decompress(raw)
        else:
            buf = raw
    except Exception as exc:
        raise TrialFormatError(
            path, f"{chunk.what} records", f"cannot {chunk.compression}-decompress ({type(exc).__name__}: {exc})"
        ) from None
    if len(buf) != chunk.uncompressed_size:
        raise TrialFormatError(
            path, f"{chunk.what} uncompressed_size", f"{chunk.uncompressed_size} bytes, but the records decompress to {len(buf)}"
        )
    if chunk.uncompressed_crc:
        actual = zlib.crc32(buf)
        if actual != chunk.uncompressed_crc:
            raise TrialFormatError(
                path,
                f"{chunk.what} uncompressed_crc",
                f"crc validation failed (recorded 0x{chunk.uncompressed_crc:08x}, the records give 0x{actual:08x})",
            )
    return buf


_LONG_RUN = 16  # runs of at least this many messages are viewed in place; shorter ones gathered per chunk


def _read_chunks(path: Path, data: bytes, layout: _Layout) -> tuple[dict[str, RawTopic], dict[int, int], tuple[int, int]]:
    """The messages of every chunk, in file order, grouped by topic; messages per channel id; (min, max) log time.

    What mcap's ``SeekingReader.iter_messages(log_time_order=False)`` with ``validate_crcs=True``
    yields, read in bulk: each chunk (found and checked by :func:`_layout`, which also checked
    that the summary's chunk index names exactly these chunks) decompressed and CRC-checked by
    :func:`_chunk_records`, its records walked by :func:`_message_runs`; every message's channel
    (and the channel's schema) must be in the summary, as mcap requires, and a Channel or Schema
    record inside a chunk must equal the summary's of its id. Each message's log time must lie in
    its chunk's ``[message_start_time, message_end_time]``. Long runs of Message records are viewed
    in place as numpy records; the records of short runs (interleaved topics) are gathered by size,
    one numpy step per size and chunk. Each message keeps its position in the file, so every topic
    comes out in file order.
    """
    summary = layout.summary
    channels, schemas = summary.channels, summary.schemas
    topic_of: dict[int, int] = {}  # channel id -> index of its topic
    topics: list[str] = []  # in order of first message
    firsts: list[tuple] = []  # (schema, channel) of each topic's first message
    pieces: list[list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = []  # per topic: (position, log_time, data)
    counts: dict[int, int] = {}
    t_min, t_max = None, None

    def topic_index(channel_id: int, chunk: _ChunkAt) -> int:
        found = topic_of.get(channel_id)
        if found is not None:
            return found
        channel = channels.get(channel_id)
        if channel is None:
            raise TrialFormatError(path, chunk.what, f"a message on channel {channel_id}, which the summary does not define")
        schema = None if channel.schema_id == 0 else schemas.get(channel.schema_id)
        if channel.schema_id and schema is None:
            raise TrialFormatError(
                path, f"summary Channel {channel.topic!r} schema_id", f"{channel.schema_id}, which the summary does not define"
            )
        if channel.topic not in topics:
            topics.append(channel.topic)
            firsts.append((schema, channel))
            pieces.append([])
        found = topic_of[channel_id] = topics.index(channel.topic)
        return found

    base = 0  # bytes of the chunks before this one, uncompressed: + a record's offset = its position in file order
    for number, chunk in enumerate(layout.chunks):
        buf = _chunk_records(path, data, chunk)
        defined: list = []
        groups = []  # (records, positions)
        short: dict[int, list[int]] = {}  # content length -> record offsets
        for offset, length, count in _message_runs(buf, defined):
            step = 9 + length
            if count >= _LONG_RUN:
                records = np.frombuffer(buf, dtype=_message_dtype(length), count=count, offset=offset)
                groups.append((records, base + offset + step * np.arange(count, dtype=np.int64)))
            else:
                short.setdefault(length, []).extend(range(offset, offset + count * step, step))
        for record in defined:
            known = (schemas if isinstance(record, Schema) else channels).get(record.id)
            if known is not None and known != record:
                kind = type(record).__name__
                raise TrialFormatError(
                    path,
                    f"{chunk.what}",
                    f"its {kind} record {record.id} differs from the summary's ({_describe(record)} vs {_describe(known)})",
                )
        if short:
            u8 = np.frombuffer(buf, dtype=np.uint8)
            for length, offsets in short.items():
                at = np.array(offsets, dtype=np.int64)
                records = u8[at[:, None] + np.arange(9 + length)].view(_message_dtype(length)).reshape(len(at))
                groups.append((records, base + at))
        seen = []  # (position of first message, channel id) per group and channel
        for records, positions in groups:
            unique, at, n = np.unique(records["channel_id"], return_index=True, return_counts=True)
            seen.extend(zip(positions[at].tolist(), unique.tolist()))
            for channel_id, k in zip(unique.tolist(), n.tolist()):
                counts[channel_id] = counts.get(channel_id, 0) + k
        for _, channel_id in sorted(seen):  # mcap looks channels up in file order
            topic_index(channel_id, chunk)
        if groups:
            lo = min(int(records["log_time"].min()) for records, _ in groups)
            hi = max(int(records["log_time"].max()) for records, _ in groups)
            if lo < chunk.message_start_time or hi > chunk.message_end_time:
                raise TrialFormatError(
                    path,
                    f"{chunk.what} message_start_time",
                    f"messages at {lo} to {hi} ns lie outside the chunk's {chunk.message_start_time} to {chunk.message_end_time} ns",
                )
            t_min = lo if t_min is None else min(t_min, lo)
            t_max = hi if t_max is None else max(t_max, hi)
        if number in layout.message_indexes:
            _check_message_indexes(path, data, chunk, layout.message_indexes[number], groups, base)
        for records, positions in groups:
            ids = records["channel_id"]
            first = int(ids[0])
            if (ids == first).all():
                pieces[topic_of[first]].append((positions, records["log_time"], records["data"]))
                continue
            unique = np.unique(ids)
            of_row = np.array([topic_of[c] for c in unique.tolist()])[np.searchsorted(unique, ids)]
            for topic in dict.fromkeys(of_row.tolist()):
                rows = of_row == topic
                pieces[topic].append((positions[rows], records["log_time"][rows], records["data"][rows]))
        base += len(buf)
    for (schema, channel), topic in zip(firsts, topics):
        if schema is None or schema.encoding != "ros2msg" or channel.message_encoding != "cdr":
            raise TrialFormatError(path, topic, "expected a ros2msg schema with CDR messages")
    raw = {topic: _topic_in_file_order(schema.name, parts) for topic, (schema, _), parts in zip(topics, firsts, pieces)}
    return raw, counts, (t_min, t_max)


def _check_message_indexes(path: Path, data: bytes, chunk: _ChunkAt, indexes, groups, base: int) -> None:
    """A chunk's MessageIndex records must list exactly its messages: (channel, offset, log_time) of each."""

    def ordered(key: np.ndarray, log_time: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if len(key) > 1 and not (key[1:] > key[:-1]).all():
            order = np.argsort(key, kind="stable")
            key, log_time = key[order], log_time[order]
        return key, log_time

    # key = channel id << 40 | offset in the chunk (a chunk is at most MAX_CHUNK_BYTES < 2**40)
    if groups:
        key = np.concatenate(
            [
                (records["channel_id"].astype(np.uint64) << np.uint64(40)) | (positions - base).astype(np.uint64)
                for records, positions in groups
            ]
        )
        held = ordered(key, np.concatenate([records["log_time"] for records, _ in groups]))
    else:
        held = (np.zeros(0, dtype=np.uint64), np.zeros(0, dtype=np.uint64))
    keys, times, seen = [], [], {}
    for at, _, channel_id, (start, end) in indexes:
        if channel_id in seen:
            raise TrialFormatError(path, f"MessageIndex record at byte {at}", f"a second index of channel {channel_id}")
        seen[channel_id] = at
        entries = np.frombuffer(data, dtype="<u8", count=(end - start) // 8, offset=start).reshape(-1, 2)
        if len(entries) and int(entries[:, 1].max()) >= chunk.uncompressed_size:
            raise TrialFormatError(
                path,
                f"MessageIndex record at byte {at}",
                f"offset {int(entries[:, 1].max())} lies beyond the chunk's {chunk.uncompressed_size} bytes",
            )
        keys.append((np.uint64(channel_id) << np.uint64(40)) | entries[:, 1])
        times.append(entries[:, 0])
    listed = ordered(np.concatenate(keys), np.concatenate(times)) if keys else held[:0]
    if len(held[0]) == len(listed[0]) and (held[0] == listed[0]).all() and (held[1] == listed[1]).all():
        return
    n = min(len(held[0]), len(listed[0]))
    differs = (held[0][:n] != listed[0][:n]) | (held[1][:n] != listed[1][:n])
    k = int(np.argmax(differs)) if differs.any() else n

    def entry(pair, k):
        if k >= len(pair[0]):
            return "nothing more"
        return f"(log_time {int(pair[1][k])}, offset {int(pair[0][k]) & ((1 << 40) - 1)}) on channel {int(pair[0][k]) >> 40}"

    channel_id = int((listed if k < len(listed[0]) else held)[0][k]) >> 40
    where = f"MessageIndex record at byte {seen[channel_id]}" if channel_id in seen else chunk.what
    raise TrialFormatError(
        path,
        where,
        f"the index of channel {channel_id} does not list the chunk's messages "
        f"(it says {entry(listed, k)}, the chunk holds {entry(held, k)})",
    )


def _describe(record) -> str:
    if isinstance(record, Channel):
        return f"topic {record.topic!r}, schema {record.schema_id}, {record.message_encoding!r}"
    return f"{record.name!r}, {record.encoding!r}, {len(record.data)} bytes"


def _topic_in_file_order(msg_type: str, parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> RawTopic:
    """One topic's messages from pieces (file positions, log times, (k, size) payloads) in any order."""
    positions = np.concatenate([p for p, _, _ in parts])
    t_ns = np.concatenate([t for _, t, _ in parts])
    if len(t_ns) and int(t_ns.max()) > np.iinfo(np.int64).max:
        raise OverflowError(f"log_time {int(t_ns.max())} does not fit in int64")
    if (np.diff(positions) > 0).all():
        row_of = np.arange(len(positions))
    else:
        order = np.argsort(positions, kind="stable")
        row_of = np.empty(len(positions), dtype=np.int64)
        row_of[order] = np.arange(len(positions))
        t_ns = t_ns[order]
    by_size: dict[int, tuple[list, list]] = {}
    start = 0
    for _, _, payload in parts:
        rows, datas = by_size.setdefault(payload.shape[1], ([], []))
        rows.append(row_of[start : start + len(payload)])
        datas.append(payload)
        start += len(payload)
    blocks = {}
    for size, (rows, datas) in sorted(by_size.items()):
        rows, block = np.concatenate(rows), np.concatenate(datas)
        if not (np.diff(rows) > 0).all():
            order = np.argsort(rows)
            rows, block = rows[order], block[order]
        blocks[size] = (rows, block)
    return RawTopic(msg_type, t_ns.astype(np.int64), blocks)


def _read_records(path: Path) -> tuple[dict[str, RawTopic], dict[str, dict[str, str]]]:
    """Every message of a file, grouped by topic, and its Metadata records by name; damage → TrialFormatError.

    The structure is checked first (:func:`_layout`: footer, summary and data section CRCs where
    written, every record and field within bounds), then the chunks are read (:func:`_read_chunks`;
    a file with messages outside chunks is read by mcap's ``NonSeekingReader``, CRCs checked), and
    the summary's Statistics, where present, must count exactly the messages, chunks and Metadata
    records read. Two Metadata records named ``trial`` are refused.
    """
    from mcap.reader import NonSeekingReader

    try:
        data = path.read_bytes()
    except OSError as exc:
        raise TrialFormatError(path, "", f"cannot read: {exc.strerror}") from None
    if not data:
        raise TrialFormatError(path, "", "expected an MCAP file, got an empty file")
    if not data.startswith(_MAGIC):
        raise TrialFormatError(path, "", "expected an MCAP file (magic bytes), got something else")
    if not data.endswith(_MAGIC) or len(data) < 16:
        raise TrialFormatError(
            path,
            "",
            "truncated MCAP (no closing magic: the writer did not finish); rejected "
            f"(the mcap CLI's 'mcap recover {path.name} -o recovered.mcap' keeps what it can read; or leave the trial "
            f"out: datasets.<name>.exclude: [{path.stem}])",
        )
    layout = _layout(path, data)
    try:
        if not layout.messages_outside_chunks:
            topics, counts, (t_min, t_max) = _read_chunks(path, data, layout)
        else:  # messages outside chunks: mcap reads the file front to back, message by message
            groups: dict[str, tuple[str, list[int], list[bytes]]] = {}
            counts, times = {}, []
            for schema, channel, message in NonSeekingReader(io.BytesIO(data), validate_crcs=True).iter_messages(log_time_order=False):
                entry = groups.get(channel.topic)
                if entry is None:
                    if schema is None or schema.encoding != "ros2msg" or channel.message_encoding != "cdr":
                        raise TrialFormatError(path, channel.topic, "expected a ros2msg schema with CDR messages")
                    entry = groups[channel.topic] = (schema.name, [], [])
                entry[1].append(message.log_time)
                entry[2].append(message.data)
                counts[channel.id] = counts.get(channel.id, 0) + 1
                times.append(message.log_time)
            topics = {t: RawTopic.from_payloads(m, ts, p) for t, (m, ts, p) in groups.items()}
            t_min, t_max = (min(times), max(times)) if times else (None, None)
    except TrialFormatError:
        raise
    except (McapError, struct.error, ValueError, EOFError, KeyError, IndexError) as exc:
        raise TrialFormatError(path, "", f"damaged MCAP ({type(exc).__name__}: {exc})") from None
    except Exception as exc:  # zstd/lz4 errors come from other packages' exception trees
        raise TrialFormatError(path, "", f"damaged MCAP ({type(exc).__name__}: {exc})") from None
    _check_statistics(path, layout, counts, t_min, t_max)
    metadata: dict[str, dict[str, str]] = {}
    for offset, _, name, values in layout.metadata:
        if name == "trial" and name in metadata:
            raise TrialFormatError(path, f"Metadata record at byte {offset}", "a second Metadata record named 'trial'")
        metadata[name] = values
    return topics, metadata


def _check_statistics(path: Path, layout: _Layout, counts: dict[int, int], t_min: int | None, t_max: int | None) -> None:
    """The summary's Statistics record, where there is one, must describe what was read."""
    stats = layout.summary.statistics
    if stats is None:
        return
    n = sum(counts.values())
    recorded = {c: k for c, k in stats.channel_message_counts.items() if k}
    for name, theirs, ours in (
        ("message_count", stats.message_count, n),
        ("chunk_count", stats.chunk_count, len(layout.chunks)),
        ("metadata_count", stats.metadata_count, len(layout.metadata)),
    ):
        if theirs != ours:
            raise TrialFormatError(path, f"summary Statistics {name}", f"{theirs}, but the file holds {ours}")
    if recorded != counts:
        channel = min(c for c in set(recorded) | set(counts) if recorded.get(c) != counts.get(c))
        raise TrialFormatError(
            path,
            "summary Statistics channel_message_counts",
            f"channel {channel}: {recorded.get(channel, 0)} messages, but the file holds {counts.get(channel, 0)}",
        )
    if n and not stats.message_start_time <= t_min <= t_max <= stats.message_end_time:
        raise TrialFormatError(
            path,
            "summary Statistics message_start_time",
            f"messages at {t_min} to {t_max} ns lie outside the recorded {stats.message_start_time} to {stats.message_end_time} ns",
        )
