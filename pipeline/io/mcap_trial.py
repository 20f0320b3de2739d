"""The MCAP trial contract: one trial per file, ROS 2 profile, CDR messages, ``ros2msg`` schemas.

Layers (like the mcap library): message definitions here → ``write_trial`` / ``read_trial``.
WrenchStamped and PoseStamped are the bulk of a trial; their CDR payloads have a fixed layout
after the header's ``frame_id`` string, so they are encoded and decoded in bulk with numpy.
The few String messages are encoded by mcap-ros2's serialiser, String and JointState messages
decoded by its decoder. Files are written by :class:`ChunkedWriter`: mcap's record classes, with
the Message records of a topic built in bulk; its output is byte-for-byte that of
``mcap.writer.Writer`` with ``enable_data_crcs=True`` (tests/test_mcap_trial.py). Files are read
in bulk too: first the whole structure is checked without decompressing anything (:func:`_layout`:
footer, summary CRC, data section CRC, every record and length-prefixed field within its bounds,
absurd sizes refused before allocating, summary indexes naming exactly the file's chunks and
Metadata records), then each chunk is decompressed and CRC-checked and its Message records are
viewed as numpy records, run by run (:func:`_read_chunks`), and the summary's Statistics must
count what was read. A valid file gives what mcap's ``iter_messages`` gives; what mcap refuses is
refused too, and more: damage mcap passes over silently is refused naming the record and field
(tests/test_mcap_trial.py, tests/fuzz/).

Times: ``log_time`` = ``publish_time`` = header stamp, integer nanoseconds. The reader uses
``log_time`` for every topic (String messages have no header).

A recording truncated by a crash (no footer, or a chunk cut short) is **rejected** with an error
naming the file; it is not partially recovered (README, "Damaged recordings").
"""

from __future__ import annotations

import functools
import io
import json
import logging
import struct
import zlib
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.summary import Summary
from mcap.writer import MCAP0_MAGIC, CompressionType
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory

from pipeline import __version__
from pipeline.core.atomic import atomic_path
from pipeline.core.errors import TrialFormatError
from pipeline.core.trial import DEFAULT_TOPICS, JointSeries, LabelSeries, PoseSeries, TrialData, WrenchSeries

log = logging.getLogger(__name__)

_SEP = "=" * 80

_HEADER = """builtin_interfaces/Time stamp
string frame_id"""

MSGDEFS: dict[str, str] = {
    "geometry_msgs/msg/WrenchStamped": f"""std_msgs/Header header
geometry_msgs/Wrench wrench
{_SEP}
MSG: std_msgs/Header
{_HEADER}
{_SEP}
MSG: geometry_msgs/Wrench
geometry_msgs/Vector3 force
geometry_msgs/Vector3 torque
{_SEP}
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
""",
    "geometry_msgs/msg/PoseStamped": f"""std_msgs/Header header
geometry_msgs/Pose pose
{_SEP}
MSG: std_msgs/Header
{_HEADER}
{_SEP}
MSG: geometry_msgs/Pose
geometry_msgs/Point position
geometry_msgs/Quaternion orientation
{_SEP}
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
{_SEP}
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
""",
    "std_msgs/msg/String": "string data\n",
    "sensor_msgs/msg/JointState": f"""std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
{_SEP}
MSG: std_msgs/Header
{_HEADER}
""",
}

# Role -> message type of the contract (DESIGN.md, "The MCAP trial contract").
ROLE_TYPES: dict[str, str] = {
    "wrench": "geometry_msgs/msg/WrenchStamped",
    "pose": "geometry_msgs/msg/PoseStamped",
    "mode": "std_msgs/msg/String",
    "intent": "std_msgs/msg/String",
    "predicted": "std_msgs/msg/String",
    "human_wrench": "geometry_msgs/msg/WrenchStamped",
    "object_pose": "geometry_msgs/msg/PoseStamped",
    "joints": "sensor_msgs/msg/JointState",
}

# Required keys of the dict-encoded messages; mcap-ros2 would silently write zeros for missing ones.
_REQUIRED_FIELDS: dict[str, dict] = {
    "std_msgs/msg/String": {"data": None},
    "sensor_msgs/msg/JointState": {
        "header": {"stamp": {"sec": None, "nanosec": None}, "frame_id": None},
        "name": None,
        "position": None,
        "velocity": None,
        "effort": None,
    },
}

_CDR_LE = b"\x00\x01\x00\x00"
_N_FLOATS = {"geometry_msgs/msg/WrenchStamped": 6, "geometry_msgs/msg/PoseStamped": 7}
# Message types whose payload starts with a std_msgs/Header (their stamp follows the 4-byte CDR encapsulation).
_STAMPED = frozenset({*_N_FLOATS, "sensor_msgs/msg/JointState"})


def check_fields(msg_type: str, message: dict, required: dict | None = None, path: str = "") -> None:
    """Raise ValueError naming the first field of ``message`` that the definition needs but is missing."""
    spec = _REQUIRED_FIELDS[msg_type] if required is None else required
    if not isinstance(message, dict):
        raise ValueError(f"{msg_type}: {path or 'message'}: expected a mapping, got {type(message).__name__}")
    for key, sub in spec.items():
        if key not in message:
            raise ValueError(f"{msg_type}: missing field {path}{key}")
        if sub is not None:
            check_fields(msg_type, message[key], sub, f"{path}{key}.")


def _frame_layout(frame_id: str) -> tuple[bytes, int]:
    """Header bytes after the stamp (frame_id string) and the offset of the first float64."""
    raw = frame_id.encode() + b"\x00"
    string_bytes = struct.pack("<I", len(raw)) + raw
    end = 8 + len(string_bytes)  # body offset after stamp + string
    return string_bytes, -(-end // 8) * 8


def encode_stamped(t_ns: np.ndarray, frame_id: str, values: np.ndarray) -> np.ndarray:
    """CDR payloads of WrenchStamped (6 values) or PoseStamped (7 values), one row of bytes per message."""
    n, width = values.shape
    string_bytes, float_at = _frame_layout(frame_id)
    size = 4 + float_at + 8 * width
    out = np.zeros((n, size), dtype=np.uint8)
    out[:, :4] = np.frombuffer(_CDR_LE, dtype=np.uint8)
    sec, nanosec = np.divmod(t_ns, 1_000_000_000)
    out[:, 4:8] = sec.astype("<i4").view(np.uint8).reshape(n, 4)
    out[:, 8:12] = nanosec.astype("<u4").view(np.uint8).reshape(n, 4)
    out[:, 12 : 12 + len(string_bytes)] = np.frombuffer(string_bytes, dtype=np.uint8)
    out[:, 4 + float_at :] = np.ascontiguousarray(values, dtype="<f8").view(np.uint8).reshape(n, 8 * width)
    return out


def decode_stamped(payloads: list[bytes], width: int, source: str, topic: str) -> np.ndarray:
    """Float fields of WrenchStamped/PoseStamped payloads, shape (n, width); header stamps are ignored."""
    return _decode_stamped_blocks(_blocks_of(payloads), len(payloads), width, source, topic)


def _decode_stamped_blocks(blocks: dict[int, tuple[np.ndarray, np.ndarray]], n: int, width: int,
                           source: str, topic: str) -> np.ndarray:
    """``decode_stamped`` of payloads held by size (``RawTopic.blocks``), sizes in ascending order.

    Every payload is checked: little-endian CDR encapsulation, and a frame_id string whose length
    puts the float64 fields exactly at the payload's end.
    """
    out = np.empty((n, width), dtype=np.float64)
    for size in sorted(blocks):
        rows, block = blocks[size]
        if size < 16 or not (block[:, 1] == 1).all() or (block[:, 0] != 0).any():
            raise TrialFormatError(source, topic, "expected little-endian CDR payloads (encapsulation 00 01)")
        str_len = block[:, 12:16].copy().view("<u4")[:, 0]
        float_at = 4 + (-(-(8 + 4 + str_len.astype(np.int64)) // 8) * 8)
        if not (float_at + 8 * width == size).all():
            raise TrialFormatError(source, topic, f"payload of {size} bytes does not hold {width} float64 fields")
        start = int(float_at[0])
        out[rows] = block[:, start:].copy().view("<f8").reshape(len(rows), width)
    return out


def _record(record) -> bytes:
    """The bytes of one mcap record (``mcap.records``), as mcap's own writer produces them."""
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


class ChunkedWriter:
    """mcap's :class:`mcap.writer.Writer` for the records a trial uses, with messages added in bulk.

    ``mcap.writer.Writer.add_message`` costs 3–4 µs of Python per message, over a quarter of a
    simulated trial's cost (about 275 messages per simulated second). This writer
    builds the Message and MessageIndex records of a whole topic at once with numpy and every
    other record with mcap's own record classes, and follows ``Writer`` step by step otherwise
    (``chunk_size``, when a chunk is closed, indexes, statistics, summary, CRCs), so that its
    files are byte-for-byte those of ``Writer(stream, compression=..., enable_crcs=True,
    enable_data_crcs=...)`` called message by message (tests/test_mcap_trial.py checks this
    against mcap's writer). ``enable_data_crcs`` (default on) writes the CRC of the whole data
    section into the DataEnd record, as mcap's ``Writer(enable_data_crcs=True)`` does; the reader
    checks it, so a flipped bit outside the chunks (Header, Metadata, message indexes) is refused.
    """

    def __init__(self, stream, compression: CompressionType = CompressionType.ZSTD,
                 chunk_size: int = 1024 * 1024, enable_data_crcs: bool = True):
        if compression == CompressionType.ZSTD:
            import zstandard

            self._compress, self._compression = zstandard.compress, "zstd"
        elif compression == CompressionType.LZ4:
            import lz4.frame

            self._compress, self._compression = lz4.frame.compress, "lz4"
        elif compression == CompressionType.NONE:
            self._compress, self._compression = None, ""
        else:
            raise ValueError(f"unsupported compression {compression!r}")
        self._wrapped = isinstance(stream, io.RawIOBase)  # as Writer does; flushed by finish()
        self._stream = io.BufferedWriter(stream) if self._wrapped else stream
        self._chunk_size = chunk_size
        self._data_crcs = enable_data_crcs
        self._data_crc = 0  # CRC-32 of every byte written before the DataEnd record
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._counts: dict[int, int] = {}  # channel id -> messages, in order of first message
        self._message_count = self._chunk_count = 0
        self._start_time = self._end_time = 0
        self._reset_chunk()

    def _reset_chunk(self) -> None:
        self._parts: list[bytes] = []
        self._size = 0  # bytes in the chunk so far
        self._chunk_messages = 0
        self._chunk_start = self._chunk_end = 0
        self._index: dict[int, tuple[list[np.ndarray], list[np.ndarray]]] = {}  # channel -> (times, offsets)

    def _write(self, raw: bytes) -> None:
        """Write bytes of the data section (``Writer.__flush``: they count in the data section CRC)."""
        if self._data_crcs:
            self._data_crc = zlib.crc32(raw, self._data_crc)
        self._stream.write(raw)

    def start(self, profile: str, library: str) -> None:
        self._write(MCAP0_MAGIC + _record(Header(profile, library)))

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        offset = self._stream.tell()
        raw = _record(Metadata(name=name, metadata=data))
        self._write(raw)
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=len(raw), name=name))

    def _add_to_chunk(self, raw: bytes) -> None:
        self._parts.append(raw)
        self._size += len(raw)
        if self._size > self._chunk_size:
            self._finalize_chunk()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding, name=name)
        self._schemas.append(schema)
        self._add_to_chunk(_record(schema))
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata={})
        self._channels.append(channel)
        self._add_to_chunk(_record(channel))
        return channel.id

    def add_messages(self, channel_id: int, log_time: np.ndarray, payloads: np.ndarray,
                     sequence: np.ndarray, publish_time: np.ndarray | None = None) -> None:
        """Add ``len(log_time)`` messages of one channel, in order; ``payloads`` (n, size) uint8 rows."""
        log_time = np.asarray(log_time, dtype=np.int64)
        publish_time = log_time if publish_time is None else np.asarray(publish_time, dtype=np.int64)
        sequence = np.asarray(sequence, dtype=np.int64)
        n = len(log_time)
        if payloads.ndim != 2 or payloads.dtype != np.uint8 or len(payloads) != n or len(sequence) != n \
                or len(publish_time) != n:
            raise ValueError("add_messages: expected n times, n sequence numbers and (n, size) uint8 payloads")
        if n == 0:
            return
        if log_time.min() < 0 or publish_time.min() < 0 or sequence.min() < 0 or sequence.max() >= 2**32:
            raise ValueError("add_messages: times must be >= 0 ns and sequence numbers 32-bit unsigned")
        size = payloads.shape[1]
        records = np.empty(n, dtype=[("opcode", "u1"), ("length", "<u8"), ("channel_id", "<u2"),
                                     ("sequence", "<u4"), ("log_time", "<u8"), ("publish_time", "<u8"),
                                     ("data", "u1", (size,))])
        records["opcode"] = Opcode.MESSAGE
        records["length"] = 22 + size
        records["channel_id"] = channel_id
        records["sequence"] = sequence
        records["log_time"] = log_time
        records["publish_time"] = publish_time
        records["data"] = payloads
        raw = records.tobytes()
        step = records.itemsize
        first = 0
        while first < n:
            # Writer closes the chunk after the first message that takes it past chunk_size
            room = self._chunk_size - self._size  # bytes that may still be added without closing
            last = min(n - 1, first + max(0, room // step))  # the message after which it closes, if any
            closes = self._size + (last - first + 1) * step > self._chunk_size
            self._add_block(channel_id, log_time[first:last + 1], raw[first * step:(last + 1) * step], step)
            if closes:
                self._finalize_chunk()
            first = last + 1

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        """One message (``mcap.writer.Writer.add_message``)."""
        raw = _record(Message(channel_id=channel_id, log_time=log_time, data=data, publish_time=publish_time,
                              sequence=sequence))
        self._add_block(channel_id, np.array([log_time], dtype=np.int64), raw, len(raw))
        if self._size > self._chunk_size:
            self._finalize_chunk()

    def _add_block(self, channel_id: int, log_time: np.ndarray, raw: bytes, step: int) -> None:
        n = len(log_time)
        lo, hi = int(log_time.min()), int(log_time.max())
        self._message_count, self._start_time = (
            self._message_count + n, lo if self._message_count == 0 else min(self._start_time, lo))
        self._end_time = max(self._end_time, hi)
        self._counts[channel_id] = self._counts.get(channel_id, 0) + n
        self._chunk_start = lo if self._chunk_messages == 0 else min(self._chunk_start, lo)
        self._chunk_end = max(self._chunk_end, hi)
        self._chunk_messages += n
        times, offsets = self._index.setdefault(channel_id, ([], []))
        times.append(log_time)
        offsets.append(self._size + step * np.arange(n, dtype=np.int64))
        self._parts.append(raw)
        self._size += len(raw)

    def _finalize_chunk(self) -> None:
        if self._chunk_messages == 0:
            return
        self._chunk_count += 1
        data = b"".join(self._parts)
        compressed = self._compress(data) if self._compress is not None else data
        start = self._stream.tell()
        chunk = _record(Chunk(compression=self._compression, data=compressed, message_start_time=self._chunk_start,
                              message_end_time=self._chunk_end, uncompressed_crc=zlib.crc32(data),
                              uncompressed_size=len(data)))
        self._write(chunk)
        index_start = start + len(chunk)
        index_offsets, indexes = {}, []
        for channel_id, (times, offsets) in self._index.items():
            index_offsets[channel_id] = index_start + sum(len(b) for b in indexes)
            entries = np.column_stack([np.concatenate(times), np.concatenate(offsets)]).astype("<u8")
            indexes.append(struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + entries.nbytes, channel_id, entries.nbytes)
                           + entries.tobytes())
        raw = b"".join(indexes)
        self._write(raw)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end, chunk_start_offset=start,
            chunk_length=len(chunk), message_index_offsets=index_offsets, message_index_length=len(raw),
            compression=self._compression, compressed_size=len(compressed), uncompressed_size=len(data)))
        self._reset_chunk()

    def finish(self) -> None:
        """Close the last chunk, write the summary and the footer (``mcap.writer.Writer.finish``)."""
        self._finalize_chunk()
        self._stream.write(_record(DataEnd(self._data_crc)))
        summary_start = self._stream.tell()
        statistics = Statistics(
            attachment_count=0, channel_count=len(self._channels), channel_message_counts=dict(self._counts),
            chunk_count=self._chunk_count, message_count=self._message_count, message_end_time=self._end_time,
            message_start_time=self._start_time, metadata_count=len(self._metadata_indexes),
            schema_count=len(self._schemas))
        groups = [(Opcode.SCHEMA, self._schemas), (Opcode.CHANNEL, self._channels),
                  (Opcode.STATISTICS, [statistics]), (Opcode.CHUNK_INDEX, self._chunk_indexes),
                  (Opcode.ATTACHMENT_INDEX, []), (Opcode.METADATA_INDEX, self._metadata_indexes)]
        summary, offsets = [], []
        at = summary_start
        for opcode, records in groups:
            raw = b"".join(_record(r) for r in records)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=at, group_length=len(raw)))
            summary.append(raw)
            at += len(raw)
        summary_offset_start = at
        summary.extend(_record(o) for o in offsets)
        data = b"".join(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start),
                         zlib.crc32(data))
        footer = Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc)
        self._stream.write(data + _record(footer) + MCAP0_MAGIC)
        if self._wrapped:
            self._stream.flush()


class TrialWriter:
    """Low-level writer of one trial file; ``write_trial`` is the usual entry point."""

    def __init__(self, stream, topics: dict[str, str], compression: CompressionType = CompressionType.ZSTD,
                 chunk_size: int = 1024 * 1024, enable_data_crcs: bool = True):
        self._writer = ChunkedWriter(stream, compression=compression, chunk_size=chunk_size,
                                     enable_data_crcs=enable_data_crcs)
        self._writer.start(profile="ros2", library=f"pipeline {__version__}")
        self._topics = topics
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._encoders = {}

    def _channel(self, topic: str, msg_type: str) -> int:
        if topic not in self._channels:
            if msg_type not in self._schemas:
                self._schemas[msg_type] = self._writer.register_schema(
                    name=msg_type, encoding="ros2msg", data=MSGDEFS[msg_type].encode()
                )
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding="cdr", schema_id=self._schemas[msg_type]
            )
        return self._channels[topic]

    def write_payloads(self, topic: str, msg_type: str, t_ns: np.ndarray, payloads: np.ndarray) -> None:
        """Messages ``payloads[i]`` at ``t_ns[i]`` (log and publish time), sequence numbers 0, 1, ..."""
        channel = self._channel(topic, msg_type)
        self._writer.add_messages(channel, t_ns, payloads, np.arange(len(t_ns)))

    def write_dict(self, topic: str, msg_type: str, t_ns: int, message: dict, sequence: int = 0) -> None:
        """Write one dict-form message, refusing it if a field of its definition is missing."""
        check_fields(msg_type, message)
        if msg_type not in self._encoders:
            self._encoders[msg_type] = serialize_dynamic(msg_type, MSGDEFS[msg_type])[msg_type]
        channel = self._channel(topic, msg_type)
        self._writer.add_message(
            channel_id=channel, log_time=int(t_ns), data=self._encoders[msg_type](message),
            publish_time=int(t_ns), sequence=sequence,
        )

    def write_metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, data)

    def finish(self) -> None:
        self._writer.finish()


def _labels_topic(topics: dict[str, str], name: str) -> str:
    return topics["predicted"] + (f"/{name}" if name else "")


def write_trial(path: str | Path, trial: TrialData, topics: dict[str, str] | None = None,
                compression: CompressionType = CompressionType.ZSTD) -> None:
    """Write ``trial`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    topics = {**DEFAULT_TOPICS, **(topics or {})}
    with atomic_path(path) as tmp, open(tmp, "wb") as stream:
        writer = TrialWriter(stream, topics, compression)
        writer.write_metadata("trial", dict(trial.metadata))
        _write_stamped(writer, topics["wrench"], ROLE_TYPES["wrench"], trial.wrench)
        _write_stamped(writer, topics["pose"], ROLE_TYPES["pose"], trial.pose)
        for role, series in (("human_wrench", trial.human_wrench), ("object_pose", trial.object_pose)):
            if series is not None:
                _write_stamped(writer, topics[role], ROLE_TYPES[role], series)
        labels = [(topics["mode"], trial.mode), (topics["intent"], trial.intent)]
        labels += [(_labels_topic(topics, name), s) for name, s in sorted(trial.predicted.items())]
        for topic, series in labels:
            if series is not None:
                for seq, (t, value) in enumerate(zip(series.t_ns.tolist(), series.values)):
                    writer.write_dict(topic, "std_msgs/msg/String", t, {"data": value}, seq)
        if trial.joints is not None:
            _write_joints(writer, topics["joints"], trial.joints)
        writer.finish()


def _write_stamped(writer: TrialWriter, topic: str, msg_type: str, series) -> None:
    if isinstance(series, WrenchSeries):
        values = np.hstack([series.force, series.torque])
    else:
        values = np.hstack([series.position, series.orientation])
    writer.write_payloads(topic, msg_type, series.t_ns, encode_stamped(series.t_ns, series.frame_id, values))


def encode_joint_states(t_ns: np.ndarray, names: tuple[str, ...], position: np.ndarray) -> np.ndarray:
    """CDR payloads of JointState messages with fixed names, positions only (empty velocity, effort).

    With the names fixed every message has the same layout, so all are encoded at once.
    """
    def align(offset: int, to: int) -> int:
        return -(-offset // to) * to

    head = bytearray(b"\x01\x00\x00\x00\x00")  # frame_id "" (length 1, NUL), body offsets 8..12
    offset = 13
    pad = align(offset, 4) - offset
    head += b"\x00" * pad + struct.pack("<I", len(names))
    offset += pad + 4
    for name in names:
        raw = name.encode() + b"\x00"
        pad = align(offset, 4) - offset
        head += b"\x00" * pad + struct.pack("<I", len(raw)) + raw
        offset += pad + 4 + len(raw)
    pad = align(offset, 4) - offset
    head += b"\x00" * pad + struct.pack("<I", len(names))
    offset += pad + 4
    pad = align(offset, 8) - offset if names else 0
    head += b"\x00" * pad
    offset += pad
    float_at = offset
    offset += 8 * len(names)
    tail = b""
    for _ in ("velocity", "effort"):
        pad = align(offset, 4) - offset
        tail += b"\x00" * pad + struct.pack("<I", 0)
        offset += pad + 4
    n = len(t_ns)
    out = np.zeros((n, 4 + offset), dtype=np.uint8)
    out[:, :4] = np.frombuffer(_CDR_LE, dtype=np.uint8)
    sec, nanosec = np.divmod(t_ns, 1_000_000_000)
    out[:, 4:8] = sec.astype("<i4").view(np.uint8).reshape(n, 4)
    out[:, 8:12] = nanosec.astype("<u4").view(np.uint8).reshape(n, 4)
    out[:, 12:4 + float_at] = np.frombuffer(bytes(head), dtype=np.uint8)
    out[:, 4 + float_at:4 + float_at + 8 * len(names)] = (
        np.ascontiguousarray(position, dtype="<f8").view(np.uint8).reshape(n, 8 * len(names)))
    out[:, 4 + float_at + 8 * len(names):] = np.frombuffer(tail, dtype=np.uint8)
    return out


def _write_joints(writer: TrialWriter, topic: str, joints: JointSeries) -> None:
    payloads = encode_joint_states(joints.t_ns, joints.names, joints.position)
    writer.write_payloads(topic, "sensor_msgs/msg/JointState", joints.t_ns, payloads)


# ----------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class RawTopic:
    """Messages of one topic in file order: ``log_time`` ns and CDR payloads, held by size.

    ``blocks`` maps a payload size to ``(rows, data)``: ``data[i]`` (a row of a ``(len(rows), size)``
    uint8 array) is the payload of message ``rows[i]``, rows ascending. ``payloads`` gives them as bytes.
    """

    msg_type: str
    t_ns: np.ndarray
    blocks: dict[int, tuple[np.ndarray, np.ndarray]]

    @property
    def payloads(self) -> list[bytes]:
        out = [b""] * len(self.t_ns)
        for rows, data in self.blocks.values():
            for row, payload in zip(rows.tolist(), data):
                out[row] = payload.tobytes()
        return out

    @staticmethod
    def from_payloads(msg_type: str, t_ns, payloads: list[bytes]) -> "RawTopic":
        return RawTopic(msg_type, np.asarray(t_ns, dtype=np.int64), _blocks_of(payloads))


def _blocks_of(payloads: list[bytes]) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Payloads grouped by size (``RawTopic.blocks``)."""
    lengths = np.fromiter((len(p) for p in payloads), dtype=np.int64, count=len(payloads))
    blocks = {}
    for size in np.unique(lengths).tolist():
        rows = np.flatnonzero(lengths == size)
        data = np.frombuffer(b"".join(payloads[i] for i in rows), dtype=np.uint8).reshape(len(rows), size)
        blocks[size] = (rows, data)
    return blocks


class ChunkRecordError(McapError):
    """A record inside a chunk does not fit it (only possible in a chunk without a CRC)."""


class _ExactStream(ReadDataStream):
    """mcap's ``ReadDataStream`` that refuses a short read (mcap's returns what there is)."""

    def read(self, length: int) -> bytes:
        data = super().read(length)
        if len(data) != length:
            raise ChunkRecordError(f"a field of {length} bytes runs past the end of its record")
        return data


_RECORD_HEAD = struct.Struct("<BQ")  # opcode, length of the record's content
_MESSAGE_HEAD = 2 + 4 + 8 + 8  # channel_id, sequence, log_time, publish_time


@functools.lru_cache(maxsize=64)
def _message_dtype(length: int) -> np.dtype:
    """One Message record (opcode, length, fields, data) whose content is ``length`` bytes."""
    return np.dtype([("opcode", "u1"), ("length", "<u8"), ("channel_id", "<u2"), ("sequence", "<u4"),
                     ("log_time", "<u8"), ("publish_time", "<u8"), ("data", "u1", (length - _MESSAGE_HEAD,))])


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
                record = (Schema if opcode == Opcode.SCHEMA else Channel).read(_ExactStream(io.BytesIO(buf[pos + 9:end])))
                if defined is not None:
                    defined.append(record)
            pos = end
    return runs


# ----------------------------------------------------------------------------- file structure, checked

_MAGIC = b"\x89MCAP0\r\n"
_FOOTER_BYTES = 9 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, summary_crc
_DATA_END_BYTES = 9 + 4
PROFILE = "ros2"  # the trial contract's MCAP profile (README, "Data contracts")
COMPRESSIONS = ("", "zstd", "lz4")
# A chunk claiming more uncompressed bytes than this is refused before anything is allocated:
# recorders write chunks of about 1 MiB (mcap's writers, rosbag2), so 1 GiB is absurd, not large.
MAX_CHUNK_BYTES = 1 << 30
# Opcodes of records that belong to the data section only, or to the summary section only.
_DATA_ONLY = (Opcode.HEADER, Opcode.MESSAGE, Opcode.CHUNK, Opcode.MESSAGE_INDEX, Opcode.ATTACHMENT, Opcode.METADATA,
              Opcode.DATA_END, Opcode.FOOTER)
_SUMMARY_ONLY = (Opcode.STATISTICS, Opcode.CHUNK_INDEX, Opcode.ATTACHMENT_INDEX, Opcode.METADATA_INDEX,
                 Opcode.SUMMARY_OFFSET, Opcode.FOOTER)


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
        value = int.from_bytes(self.data[self.pos:self.pos + size], "little")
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
    return Channel(id=channel_id, schema_id=schema_id, topic=topic, message_encoding=encoding,
                   metadata=f.string_map("metadata"))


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

            stored = zstandard.frame_content_size(data[records[0]:records[1]])
        elif compression == "lz4":
            import lz4.frame

            stored = lz4.frame.get_frame_info(data[records[0]:records[1]])["content_size"] or -1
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
        raise TrialFormatError(path, "footer", f"expected a Footer record of {_FOOTER_BYTES - 9} bytes at byte {footer_at} "
                               f"(before the closing magic), got {_opcode_name(opcode)} of {length} bytes")
    summary_start, summary_offset_start, summary_crc = struct.unpack_from("<QQI", data, footer_at + 9)
    if summary_start == 0:
        raise TrialFormatError(path, "", "MCAP without a summary section; rejected")
    if not len(_MAGIC) < summary_start <= footer_at:
        where = ("beyond the end of the file" if summary_start >= size
                 else "past the footer" if summary_start > footer_at else "into the magic bytes")
        raise TrialFormatError(path, "footer summary_start",
                               f"{summary_start} points {where} ({size}-byte file, footer at byte {footer_at})")
    if summary_offset_start and not summary_start <= summary_offset_start <= footer_at:
        raise TrialFormatError(path, "footer summary_offset_start", f"{summary_offset_start} lies outside the summary "
                               f"section (bytes {summary_start} to {footer_at})")
    if summary_crc:
        actual = zlib.crc32(data[footer_at:footer_at + _FOOTER_BYTES - 4], zlib.crc32(data[summary_start:footer_at]))
        if actual != summary_crc:
            raise TrialFormatError(path, "footer summary_crc", f"incorrect summary CRC (the footer records "
                                   f"0x{summary_crc:08x}, the summary section gives 0x{actual:08x})")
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
            raise TrialFormatError(path, "data section", f"no DataEnd record before byte {limit} (the footer's "
                                   "summary_start): the data section is not closed")
        if limit - pos < 9:
            raise TrialFormatError(path, f"record at byte {pos}", f"header cut short ({limit - pos} bytes before byte "
                                   f"{limit}, where the footer's summary_start ends the data section)")
        opcode, length = _RECORD_HEAD.unpack_from(data, pos)
        what = f"{_opcode_name(opcode)} record at byte {pos}"
        if length > limit - pos - 9:
            raise TrialFormatError(path, f"{what} length", f"{length} bytes run past the end of the data section "
                                   f"({limit - pos - 9} bytes left before byte {limit}, the footer's summary_start)")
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
                raise TrialFormatError(path, "footer summary_start", f"{limit} is not where the data section ends "
                                       f"(its DataEnd record ends at byte {end})")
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
            raise TrialFormatError(path, f"{what} length", f"{length} bytes run past the end of the summary section "
                                   f"({footer_at - pos - 9} bytes left before the footer)")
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
                message_count=f.int(8, "message_count"), schema_count=f.int(2, "schema_count"),
                channel_count=f.int(4, "channel_count"), attachment_count=f.int(4, "attachment_count"),
                metadata_count=f.int(4, "metadata_count"), chunk_count=f.int(4, "chunk_count"),
                message_start_time=f.int(8, "message_start_time"), message_end_time=f.int(8, "message_end_time"),
                channel_message_counts=f.id_map("channel_message_counts"))
        elif opcode == Opcode.CHUNK_INDEX:
            start_time, end_time = f.int(8, "message_start_time"), f.int(8, "message_end_time")
            offset, chunk_length = f.int(8, "chunk_start_offset"), f.int(8, "chunk_length")
            offsets, index_length = f.id_map("message_index_offsets"), f.int(8, "message_index_length")
            summary.chunk_indexes.append(ChunkIndex(
                message_start_time=start_time, message_end_time=end_time, chunk_start_offset=offset,
                chunk_length=chunk_length, message_index_offsets=offsets, message_index_length=index_length,
                compression=f.string("compression"), compressed_size=f.int(8, "compressed_size"),
                uncompressed_size=f.int(8, "uncompressed_size")))
        elif opcode == Opcode.METADATA_INDEX:
            summary.metadata_indexes.append(MetadataIndex(offset=f.int(8, "offset"), length=f.int(8, "length"),
                                                          name=f.string("name")))
        elif opcode == Opcode.SUMMARY_OFFSET:
            f.int(1, "group_opcode")
            start, group_length = f.int(8, "group_start"), f.int(8, "group_length")
            if start < summary_start or start + group_length > footer_at:
                f.fail("group_start", f"the group (bytes {start} to {start + group_length}) lies outside the summary "
                       f"section (bytes {summary_start} to {footer_at})")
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
                    ("message_index_length", index.message_index_length, sum(length for _, length, _, _ in records))):
                if ours != theirs:
                    raise TrialFormatError(path, f"{what} {name}", f"{ours!r}, but the chunk's MessageIndex records "
                                           f"give {theirs!r}")
            for field_name, ours, theirs in (
                    ("chunk_length", index.chunk_length, chunk.length),
                    ("compression", index.compression, chunk.compression),
                    ("compressed_size", index.compressed_size, chunk.records[1] - chunk.records[0]),
                    ("uncompressed_size", index.uncompressed_size, chunk.uncompressed_size),
                    ("message_start_time", index.message_start_time, chunk.message_start_time),
                    ("message_end_time", index.message_end_time, chunk.message_end_time)):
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
            raise TrialFormatError(path, "summary MetadataIndex", f"expected (offset, length, name) = {wrong[1]} as the "
                                   f"data section holds, got {wrong[0]}")
    return _Layout(metadata, chunks, messages, summary, message_indexes)


def _check_data_crc(path: Path, data: bytes, data_end: int) -> None:
    """The DataEnd record at ``data_end``: its data section CRC, where written (non-zero), is that of the bytes before it."""
    (recorded,) = struct.unpack_from("<I", data, data_end + 9)
    if recorded:
        actual = zlib.crc32(memoryview(data)[:data_end])
        if actual != recorded:
            raise TrialFormatError(path, f"DataEnd record at byte {data_end} data_section_crc",
                                   f"incorrect data section CRC (recorded 0x{recorded:08x}, the data section gives 0x{actual:08x})")


def _chunk_records(path: Path, data: bytes, chunk: _ChunkAt) -> bytes:
    """The records of one chunk, decompressed (at most ``uncompressed_size`` bytes) and CRC-checked."""
    raw = data[chunk.records[0]:chunk.records[1]]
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
        raise TrialFormatError(path, f"{chunk.what} records", f"cannot {chunk.compression}-decompress "
                               f"({type(exc).__name__}: {exc})") from None
    if len(buf) != chunk.uncompressed_size:
        raise TrialFormatError(path, f"{chunk.what} uncompressed_size", f"{chunk.uncompressed_size} bytes, but the "
                               f"records decompress to {len(buf)}")
    if chunk.uncompressed_crc:
        actual = zlib.crc32(buf)
        if actual != chunk.uncompressed_crc:
            raise TrialFormatError(path, f"{chunk.what} uncompressed_crc", f"crc validation failed (recorded "
                                   f"0x{chunk.uncompressed_crc:08x}, the records give 0x{actual:08x})")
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
            raise TrialFormatError(path, f"summary Channel {channel.topic!r} schema_id",
                                   f"{channel.schema_id}, which the summary does not define")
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
                raise TrialFormatError(path, f"{chunk.what}", f"its {kind} record {record.id} differs from the "
                                       f"summary's ({_describe(record)} vs {_describe(known)})")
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
                raise TrialFormatError(path, f"{chunk.what} message_start_time", f"messages at {lo} to {hi} ns lie outside "
                                       f"the chunk's {chunk.message_start_time} to {chunk.message_end_time} ns")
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
        key = np.concatenate([(records["channel_id"].astype(np.uint64) << np.uint64(40))
                              | (positions - base).astype(np.uint64) for records, positions in groups])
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
            raise TrialFormatError(path, f"MessageIndex record at byte {at}", f"offset {int(entries[:, 1].max())} lies beyond "
                                   f"the chunk's {chunk.uncompressed_size} bytes")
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
    raise TrialFormatError(path, where, f"the index of channel {channel_id} does not list the chunk's messages "
                           f"(it says {entry(listed, k)}, the chunk holds {entry(held, k)})")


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
        rows.append(row_of[start:start + len(payload)])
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
        raise TrialFormatError(path, "", "truncated MCAP (no closing magic: the writer did not finish); rejected "
                               f"(the mcap CLI's 'mcap recover {path.name} -o recovered.mcap' keeps what it can read; or leave the trial "
                               f"out: datasets.<name>.exclude: [{path.stem}])")
    layout = _layout(path, data)
    try:
        if not layout.messages_outside_chunks:
            topics, counts, (t_min, t_max) = _read_chunks(path, data, layout)
        else:  # messages outside chunks: mcap reads the file front to back, message by message
            groups: dict[str, tuple[str, list[int], list[bytes]]] = {}
            counts, times = {}, []
            for schema, channel, message in NonSeekingReader(io.BytesIO(data), validate_crcs=True).iter_messages(
                    log_time_order=False):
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
    for name, theirs, ours in (("message_count", stats.message_count, n),
                               ("chunk_count", stats.chunk_count, len(layout.chunks)),
                               ("metadata_count", stats.metadata_count, len(layout.metadata))):
        if theirs != ours:
            raise TrialFormatError(path, f"summary Statistics {name}", f"{theirs}, but the file holds {ours}")
    if recorded != counts:
        channel = min(c for c in set(recorded) | set(counts) if recorded.get(c) != counts.get(c))
        raise TrialFormatError(path, "summary Statistics channel_message_counts", f"channel {channel}: "
                               f"{recorded.get(channel, 0)} messages, but the file holds {counts.get(channel, 0)}")
    if n and not stats.message_start_time <= t_min <= t_max <= stats.message_end_time:
        raise TrialFormatError(path, "summary Statistics message_start_time", f"messages at {t_min} to {t_max} ns lie "
                               f"outside the recorded {stats.message_start_time} to {stats.message_end_time} ns")


def _typed(source: Path, raw: dict[str, RawTopic], topic: str, role: str, required: bool) -> RawTopic | None:
    found = raw.get(topic)
    if found is None:
        if required:
            has = ", ".join(f"{t} ({r.msg_type})" for t, r in sorted(raw.items())) or "none"
            raise TrialFormatError(source, topic, f"required topic missing (expected {ROLE_TYPES[role]}; the file has: "
                                   f"{has}; set datasets.<name>.topics.{role} to the one that carries it)")
        return None
    if found.msg_type != ROLE_TYPES[role]:
        raise TrialFormatError(source, topic, f"expected message type {ROLE_TYPES[role]}, got {found.msg_type}")
    return found


def _check_encapsulation(source: Path, topic: str, raw: RawTopic) -> None:
    """Every payload starts with a plain CDR encapsulation header: 00 00 (big-endian) or 00 01 (little-endian)."""
    for rows, block in raw.blocks.values():
        bad = (block[:, 0] != 0) | (block[:, 1] > 1) if block.shape[1] >= 4 else np.ones(len(rows), dtype=bool)
        if bad.any():
            i = int(np.argmax(bad))
            row = int(rows[i])
            raise TrialFormatError(source, topic, f"message {row} (log time {int(raw.t_ns[row])} ns): expected a CDR "
                                   f"encapsulation header 00 00 or 00 01, got {block[i, :4].tobytes().hex(' ')}")


def _decode_strings(source: Path, topic: str, raw: RawTopic) -> LabelSeries:
    """std_msgs/String payloads decoded by mcap-ros2; each must be a CDR header and one NUL-terminated string
    (followed by at most 3 zero bytes of padding, as DDS pads payloads to 4 bytes)."""
    _check_encapsulation(source, topic, raw)
    for size, (rows, block) in raw.blocks.items():
        if size < 9:
            bad = np.ones(len(rows), dtype=bool)
        else:
            little = block[:, 1] == 1
            length = np.where(little, block[:, 4:8].copy().view("<u4")[:, 0], block[:, 4:8].copy().view(">u4")[:, 0])
            end = 8 + length.astype(np.int64)  # where the string ends
            bad = (length < 1) | (end > size) | (end < size - 3)
            ok = np.flatnonzero(~bad)
            bad[ok] |= block[ok, end[ok] - 1] != 0  # the terminating NUL
            bad[ok] |= ((np.arange(size) >= end[ok, None]) & (block[ok] != 0)).any(axis=1)  # padding of zeros
        if bad.any():
            i = int(np.argmax(bad))
            row = int(rows[i])
            raise TrialFormatError(source, topic, f"message {row} (log time {int(raw.t_ns[row])} ns): expected one "
                                   f"NUL-terminated string filling the payload, got {block[i].tobytes()[4:]!r}")
    decoder = DecoderFactory().decoder_for("cdr", _schema_stub(raw.msg_type))
    try:
        values = tuple(decoder(p).data for p in raw.payloads)
    except Exception as exc:
        raise TrialFormatError(source, topic, f"undecodable std_msgs/String ({exc})") from None
    return LabelSeries(raw.t_ns, values)


def _joint_state_arrays(payload: np.ndarray) -> list[tuple[int, int]] | None:
    """Byte offsets and lengths of the position, velocity and effort float64s of one little-endian
    ``sensor_msgs/JointState`` payload, walking it as mcap-ros2's CDR reader does; None if the walk
    does not end exactly at the payload's end."""
    raw = payload.tobytes()
    size = len(raw)

    def aligned(offset: int, to: int) -> int:
        return 4 + -(-(offset - 4) // to) * to  # CDR alignment counts from the body, after 4 bytes

    def count_at(offset: int) -> tuple[int, int]:
        offset = aligned(offset, 4)
        if offset + 4 > size:
            raise IndexError
        return int.from_bytes(raw[offset:offset + 4], "little"), offset + 4

    try:
        length, at = count_at(4 + 8)  # frame_id, after the stamp
        n_names, at = count_at(at + length)
        for _ in range(n_names):
            length, at = count_at(at)
            at += length
        arrays = []
        for _ in ("position", "velocity", "effort"):
            count, at = count_at(at)
            if count:
                at = aligned(at, 8)
            arrays.append((at, count))
            at += 8 * count
    except IndexError:
        return None
    return arrays if at == size else None


def _decode_joint_states(source: Path, topic: str, raw: RawTopic) -> JointSeries:
    """JointState messages → :class:`JointSeries`: the joints the first message names, looked up by
    name in every message.

    Every message must name the same joints as the first one (in any order), each once, with one
    position per name (velocity and effort empty or one per name); anything else is refused naming
    the message (index in the topic, log time). For each payload size the first payload is decoded
    by mcap-ros2's decoder. Every payload of that size whose bytes equal the first one's everywhere
    except the stamp and the float64 arrays has the same frame_id, names and array lengths, so its
    positions are read in bulk where the first one's lie (checked against the decoder's values);
    any other payload is decoded by mcap-ros2's decoder. Positions are put in the order of the first
    message's names: one row per message.
    """
    _check_encapsulation(source, topic, raw)
    decoder = DecoderFactory().decoder_for("cdr", _schema_stub(raw.msg_type))

    def where(row: int) -> str:
        return f"message {row} (log time {int(raw.t_ns[row])} ns)"

    def decode(row: int, payload: bytes):
        try:
            return decoder(payload)
        except Exception as exc:
            raise TrialFormatError(source, topic, f"{where(row)}: undecodable sensor_msgs/JointState "
                                   f"({type(exc).__name__}: {exc})") from None

    def order(row: int, message, names: tuple[str, ...] | None) -> list[int]:
        """Where each of ``names`` (the first message's) is in this message's arrays."""
        own = list(message.name)
        if len(set(own)) != len(own):
            twice = next(name for name in own if own.count(name) > 1)
            raise TrialFormatError(source, topic, f"{where(row)}: joint {twice!r} named twice in {own}")
        if len(message.position) != len(own):
            raise TrialFormatError(source, topic, f"{where(row)}: {len(message.position)} positions for the "
                                   f"{len(own)} names {own}")
        for array in ("velocity", "effort"):
            k = len(getattr(message, array))
            if k not in (0, len(own)):
                raise TrialFormatError(source, topic, f"{where(row)}: {k} {array} values for the {len(own)} names "
                                       f"{own} (expected none or one per name)")
        names = tuple(own) if names is None else names
        if set(own) != set(names):
            missing, extra = [x for x in names if x not in own], [x for x in own if x not in names]
            raise TrialFormatError(source, topic, f"{where(row)}: names {own} are not the first message's "
                                   f"{list(names)} (missing {missing}, extra {extra})")
        return [own.index(name) for name in names]

    n = len(raw.t_ns)
    first_rows, first_block = next((rows, block) for rows, block in raw.blocks.values() if rows[0] == 0)
    first_message = decode(0, first_block[0].tobytes())
    names = tuple(first_message.name)
    order(0, first_message, None)
    position = np.empty((n, len(names)), dtype=np.float64)
    for size in sorted(raw.blocks):
        rows, block = raw.blocks[size]
        row0 = int(rows[0])
        first = first_message if row0 == 0 else decode(row0, block[0].tobytes())
        columns = order(row0, first, names)
        arrays = _joint_state_arrays(block[0]) if block[0, 1] & 1 else None  # little-endian CDR only
        same = np.zeros(len(rows), dtype=bool)
        if arrays is not None and all(
                block[0, at:at + 8 * count].tobytes() == np.asarray(values, dtype="<f8").tobytes()
                for (at, count), values in zip(arrays, (first.position, first.velocity, first.effort))):
            fixed = np.ones(size, dtype=bool)
            fixed[4:12] = False  # stamp
            for at, count in arrays:
                fixed[at:at + 8 * count] = False
            same = (block[:, fixed] == block[0, fixed]).all(axis=1)
            at, count = arrays[0]
            values = block[same, at:at + 8 * count].copy().view("<f8").reshape(int(same.sum()), count)
            position[rows[same]] = values[:, columns]
        for i in np.flatnonzero(~same).tolist():
            row = int(rows[i])
            message = decode(row, block[i].tobytes())
            position[row] = np.asarray(message.position, dtype=np.float64)[order(row, message, names)]
    return JointSeries(raw.t_ns, names, position)


def _schema_stub(msg_type: str):
    from mcap.records import Schema

    return Schema(id=1, name=msg_type, encoding="ros2msg", data=MSGDEFS[msg_type].encode())


TIME_BASES = ("log_time", "header_stamp")


def _header_stamps(found: RawTopic, source: str, topic: str) -> np.ndarray:
    """``header.stamp`` (sec, nanosec) of every message of a stamped topic, as int64 nanoseconds."""
    out = np.empty(len(found.t_ns), dtype=np.int64)
    for size in sorted(found.blocks):
        rows, block = found.blocks[size]
        if size < 12:
            raise TrialFormatError(source, topic, f"expected a header stamp in every message, got a {size}-byte payload")
        sec = block[:, 4:8].copy().view("<i4")[:, 0].astype(np.int64)
        nanosec = block[:, 8:12].copy().view("<u4")[:, 0].astype(np.int64)
        bad = (sec < 0) | (nanosec >= 1_000_000_000)
        if bad.any():
            i = int(rows[np.flatnonzero(bad)[0]])
            raise TrialFormatError(source, f"{topic} header.stamp", f"expected sec >= 0 and nanosec < 1e9, got "
                                   f"{int(sec[bad][0])} s {int(nanosec[bad][0])} ns at message {i}")
        out[rows] = sec * 1_000_000_000 + nanosec
    return out


def read_trial(path: str | Path, topics: dict[str, str] | None = None,
               required: Iterable[str] = ("wrench", "pose"), default_metadata: dict[str, str] | None = None,
               time_base: str = "log_time", default_trial_id: str | None = None) -> TrialData:
    """Read one trial file back into a :class:`TrialData`.

    ``topics`` renames roles (a dataset's config); ``required`` lists roles that must be present.
    ``time_base``: the time of a message with a header (wrench, pose, joint states) is its
    ``log_time`` or its ``header.stamp`` (the sensor's own time; String topics, which have no
    header, keep their ``log_time``).
    The ``trial`` metadata record is required unless ``default_metadata`` is given (a dataset's
    ``trial_metadata``): a file without one then takes those values, ``default_trial_id`` (default:
    the file's name) as the trial id and ``metadata_from: config``, and a warning says so. Values are returned as stored (no validation
    of finiteness or timing: that is the ingest's job, where the limits are configured).
    """
    path = Path(path)
    if time_base not in TIME_BASES:
        raise ValueError(f"time_base must be one of {TIME_BASES} (got {time_base!r})")
    topics = {**DEFAULT_TOPICS, **(topics or {})}
    raw, metadata = _read_records(path)
    if time_base == "header_stamp":
        raw = {topic: replace(found, t_ns=_header_stamps(found, str(path), topic)) if found.msg_type in _STAMPED else found
               for topic, found in raw.items()}
    if "trial" not in metadata:
        if default_metadata is None:
            raise TrialFormatError(path, "metadata", "expected a Metadata record named 'trial' (or give the dataset "
                                   "a trial_metadata section to take it from the config)")
        trial_id = default_trial_id or path.stem
        metadata["trial"] = {"trial_id": trial_id, **default_metadata, "metadata_from": "config"}
        log.warning("%s: no 'trial' Metadata record; trial_id %r and %s taken from the dataset's config", path,
                    trial_id, ", ".join(f"{k}={v!r}" for k, v in sorted(default_metadata.items())) or "no other keys")
    required = set(required)

    def stamped(role: str):
        found = _typed(path, raw, topics[role], role, role in required)
        if found is None:
            return None
        values = _decode_stamped_blocks(found.blocks, len(found.t_ns), _N_FLOATS[found.msg_type], str(path),
                                        topics[role])
        if role in ("wrench", "human_wrench"):
            return WrenchSeries(found.t_ns, values[:, :3], values[:, 3:])
        return PoseSeries(found.t_ns, values[:, :3], values[:, 3:])

    def labels(role: str, topic: str | None = None):
        topic = topic or topics[role]
        found = _typed(path, raw, topic, role, role in required)
        return None if found is None else _decode_strings(path, topic, found)

    prefix = topics["predicted"]
    predicted = {}
    for topic in sorted(raw):
        if topic == prefix or topic.startswith(prefix + "/"):
            predicted[topic[len(prefix) + 1:]] = labels("predicted", topic)

    joints = None
    found = _typed(path, raw, topics["joints"], "joints", "joints" in required)
    if found is not None:
        joints = _decode_joint_states(path, topics["joints"], found)

    # every series in log-time order: MCAP lets a writer put messages late in the file (a bag's
    # late wrench messages); equal times are left for the ingest to refuse
    return TrialData(
        metadata=metadata["trial"],
        wrench=_log_time_order(stamped("wrench")),
        pose=_log_time_order(stamped("pose")),
        mode=_log_time_order(labels("mode")),
        intent=_log_time_order(labels("intent")),
        predicted={name: _log_time_order(series) for name, series in predicted.items()},
        human_wrench=_log_time_order(stamped("human_wrench")),
        object_pose=_log_time_order(stamped("object_pose")),
        joints=_log_time_order(joints),
    )


def _log_time_order(series):
    """``series`` (a Wrench/Pose/Label/JointSeries or None) with its messages sorted by time (stable)."""
    if series is None or len(series.t_ns) < 2 or bool((np.diff(series.t_ns) >= 0).all()):
        return series
    order = np.argsort(series.t_ns, kind="stable")
    if isinstance(series, LabelSeries):
        return LabelSeries(series.t_ns[order], tuple(series.values[i] for i in order))
    if isinstance(series, JointSeries):
        return JointSeries(series.t_ns[order], series.names, series.position[order])
    if isinstance(series, WrenchSeries):
        return WrenchSeries(series.t_ns[order], series.force[order], series.torque[order], series.frame_id)
    return PoseSeries(series.t_ns[order], series.position[order], series.orientation[order], series.frame_id)


def describe(path: str | Path) -> str:
    """A JSON summary of a trial file (topics, types, counts, metadata), for ``pipeline inspect``."""
    raw, metadata = _read_records(Path(path))
    topics = {t: {"type": r.msg_type, "messages": len(r.t_ns)} for t, r in sorted(raw.items())}
    return json.dumps({"file": str(path), "topics": topics, "metadata": metadata}, indent=2, sort_keys=True)
