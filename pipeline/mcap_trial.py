"""The MCAP trial contract: one trial per file, ROS 2 profile, CDR messages, ``ros2msg`` schemas.

Layers (like the mcap library): message definitions here → ``write_trial`` / ``read_trial``.
WrenchStamped and PoseStamped are the bulk of a trial; their CDR payloads have a fixed layout
after the header's ``frame_id`` string, so they are encoded and decoded in bulk with numpy.
The few String messages are encoded by mcap-ros2's serialiser, String and JointState messages
decoded by its decoder. Files are written by :class:`ChunkedWriter`: mcap's record classes, with
the Message records of a topic built in bulk; its output is byte-for-byte that of
``mcap.writer.Writer`` (tests/test_mcap_trial.py). Files are read in bulk too
(:func:`_read_chunks`): mcap reads the summary, each chunk and its CRC; the Message records of a
chunk are then viewed as numpy records, run by run, instead of one Python object each. It reads
what mcap's ``iter_messages`` reads and refuses what it refuses (tests/test_mcap_trial.py).

Times: ``log_time`` = ``publish_time`` = header stamp, integer nanoseconds. The reader uses
``log_time`` for every topic (String messages have no header).

A recording truncated by a crash (no footer, or a chunk cut short) is **rejected** with an error
naming the file; it is not partially recovered (README, "Damaged recordings").
"""

from __future__ import annotations

import functools
import io
import json
import struct
import zlib
from collections.abc import Iterable
from dataclasses import dataclass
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
from mcap.stream_reader import get_chunk_data_stream
from mcap.writer import MCAP0_MAGIC, CompressionType
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory

from . import __version__
from .atomic import atomic_path
from .errors import TrialFormatError
from .trial import (
    DEFAULT_TOPICS,
    JointSeries,
    LabelSeries,
    PoseSeries,
    TrialData,
    WrenchSeries,
)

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
    files are byte-for-byte those of ``Writer(stream, compression=..., enable_crcs=True)``
    called message by message (tests/test_mcap_trial.py checks this against mcap's writer).
    """

    def __init__(self, stream, compression: CompressionType = CompressionType.ZSTD,
                 chunk_size: int = 1024 * 1024):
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

    def start(self, profile: str, library: str) -> None:
        self._stream.write(MCAP0_MAGIC + _record(Header(profile, library)))

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        offset = self._stream.tell()
        raw = _record(Metadata(name=name, metadata=data))
        self._stream.write(raw)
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
        self._stream.write(chunk)
        index_start = start + len(chunk)
        index_offsets, indexes = {}, []
        for channel_id, (times, offsets) in self._index.items():
            index_offsets[channel_id] = index_start + sum(len(b) for b in indexes)
            entries = np.column_stack([np.concatenate(times), np.concatenate(offsets)]).astype("<u8")
            indexes.append(struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + entries.nbytes, channel_id, entries.nbytes)
                           + entries.tobytes())
        raw = b"".join(indexes)
        self._stream.write(raw)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end, chunk_start_offset=start,
            chunk_length=len(chunk), message_index_offsets=index_offsets, message_index_length=len(raw),
            compression=self._compression, compressed_size=len(compressed), uncompressed_size=len(data)))
        self._reset_chunk()

    def finish(self) -> None:
        """Close the last chunk, write the summary and the footer (``mcap.writer.Writer.finish``)."""
        self._finalize_chunk()
        self._stream.write(_record(DataEnd(0)))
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
                 chunk_size: int = 1024 * 1024):
        self._writer = ChunkedWriter(stream, compression=compression, chunk_size=chunk_size)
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


def _message_runs(buf: bytes) -> list[list[int]]:
    """Walk the records of one decompressed chunk; runs ``[offset, length, count]`` of Message records.

    A run is consecutive Message records whose content is ``length`` bytes each, the first at byte
    ``offset``. The walk is mcap's ``breakup_chunk``: record by record, Schema and Channel records
    parsed by mcap's record classes, other opcodes skipped. Where a run has gone on for a few
    records, the next records are checked in one numpy step for the same header (opcode 5, same
    length) at the same stride; the run is extended by exactly the records that have it, so the
    result is that of the record-by-record walk. A record cut short by the chunk's end, a Schema or
    Channel record whose fields do not fit its length, or a Message shorter than its fixed fields
    raises :class:`ChunkRecordError` (mcap's walk would read on into the next records or
    silently keep a short read; only possible in a chunk without a CRC).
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
                (Schema if opcode == Opcode.SCHEMA else Channel).read(_ExactStream(io.BytesIO(buf[pos + 9:end])))
            pos = end
    return runs


_LONG_RUN = 16  # runs of at least this many messages are viewed in place; shorter ones gathered per chunk


def _read_chunks(path: Path, data: bytes, summary) -> dict[str, RawTopic]:
    """The messages of every chunk of the summary's chunk index, in file order, grouped by topic.

    What mcap's ``SeekingReader.iter_messages(log_time_order=False)`` with ``validate_crcs=True``
    yields, read in bulk: each chunk read by mcap's ``Chunk.read``, decompressed and CRC-checked by
    mcap's ``get_chunk_data_stream``, its records walked by :func:`_message_runs`; every message's
    channel (and the channel's schema) must be in the summary, as mcap requires (``KeyError``,
    raised for the first such message in file order). Long runs of Message records are viewed in
    place as numpy records; the records of short runs (interleaved topics) are gathered by size,
    one numpy step per size and chunk. Each message keeps its position in the file, so every topic
    comes out in file order.
    """
    channels, schemas = summary.channels, summary.schemas
    topic_of: dict[int, int] = {}  # channel id -> index of its topic
    topics: list[str] = []  # in order of first message
    firsts: list[tuple] = []  # (schema, channel) of each topic's first message
    pieces: list[list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = []  # per topic: (position, log_time, data)

    def topic_index(channel_id: int) -> int:
        found = topic_of.get(channel_id)
        if found is not None:
            return found
        channel = channels[channel_id]
        schema = None if channel.schema_id == 0 else schemas[channel.schema_id]
        if channel.topic not in topics:
            topics.append(channel.topic)
            firsts.append((schema, channel))
            pieces.append([])
        found = topic_of[channel_id] = topics.index(channel.topic)
        return found

    stream = io.BytesIO(data)
    base = 0  # bytes of the chunks before this one, uncompressed: + a record's offset = its position in file order
    for chunk_index in summary.chunk_indexes:
        stream.seek(chunk_index.chunk_start_offset + 1 + 8, io.SEEK_SET)
        chunk = Chunk.read(ReadDataStream(stream))
        chunk_stream, size = get_chunk_data_stream(chunk, validate_crc=True)
        buf = chunk_stream.read(size)
        groups = []  # (records, positions)
        short: dict[int, list[int]] = {}  # content length -> record offsets
        for offset, length, count in _message_runs(buf):
            step = 9 + length
            if count >= _LONG_RUN:
                records = np.frombuffer(buf, dtype=_message_dtype(length), count=count, offset=offset)
                groups.append((records, base + offset + step * np.arange(count, dtype=np.int64)))
            else:
                short.setdefault(length, []).extend(range(offset, offset + count * step, step))
        if short:
            u8 = np.frombuffer(buf, dtype=np.uint8)
            for length, offsets in short.items():
                at = np.array(offsets, dtype=np.int64)
                records = u8[at[:, None] + np.arange(9 + length)].view(_message_dtype(length)).reshape(len(at))
                groups.append((records, base + at))
        seen = []  # (position of first message, channel id) per group and channel
        for records, positions in groups:
            unique, at = np.unique(records["channel_id"], return_index=True)
            seen.extend(zip(positions[at].tolist(), unique.tolist()))
        for _, channel_id in sorted(seen):  # mcap looks channels up in file order
            topic_index(channel_id)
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
    return {topic: _topic_in_file_order(schema.name, parts) for topic, (schema, _), parts in zip(topics, firsts, pieces)}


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
    """Every message of a file, grouped by topic, with CRCs checked; damage → TrialFormatError."""
    from mcap.reader import make_reader

    try:
        data = path.read_bytes()
    except OSError as exc:
        raise TrialFormatError(path, "", f"cannot read: {exc.strerror}") from None
    if not data:
        raise TrialFormatError(path, "", "expected an MCAP file, got an empty file")
    if not data.startswith(b"\x89MCAP0\r\n"):
        raise TrialFormatError(path, "", "expected an MCAP file (magic bytes), got something else")
    if not data.endswith(b"\x89MCAP0\r\n") or len(data) < 16:
        raise TrialFormatError(path, "", "truncated MCAP (no closing magic: the writer did not finish); rejected")
    try:
        reader = make_reader(io.BytesIO(data), validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            raise TrialFormatError(path, "", "MCAP without a summary section; rejected")
        if summary.chunk_indexes:
            topics = _read_chunks(path, data, summary)
        else:  # no chunk index: mcap reads the file front to back (NonSeekingReader), message by message
            groups: dict[str, tuple[str, list[int], list[bytes]]] = {}
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                entry = groups.get(channel.topic)
                if entry is None:
                    if schema is None or schema.encoding != "ros2msg" or channel.message_encoding != "cdr":
                        raise TrialFormatError(path, channel.topic, "expected a ros2msg schema with CDR messages")
                    entry = groups[channel.topic] = (schema.name, [], [])
                entry[1].append(message.log_time)
                entry[2].append(message.data)
            topics = {t: RawTopic.from_payloads(m, ts, p) for t, (m, ts, p) in groups.items()}
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    except TrialFormatError:
        raise
    except (McapError, struct.error, ValueError, EOFError, KeyError, IndexError) as exc:
        raise TrialFormatError(path, "", f"damaged MCAP ({type(exc).__name__}: {exc})") from None
    except Exception as exc:  # zstd/lz4 errors come from other packages' exception trees
        raise TrialFormatError(path, "", f"damaged MCAP ({type(exc).__name__}: {exc})") from None
    return topics, metadata


def _typed(source: Path, raw: dict[str, RawTopic], topic: str, role: str, required: bool) -> RawTopic | None:
    found = raw.get(topic)
    if found is None:
        if required:
            raise TrialFormatError(source, topic, f"required topic missing (expected {ROLE_TYPES[role]})")
        return None
    if found.msg_type != ROLE_TYPES[role]:
        raise TrialFormatError(source, topic, f"expected message type {ROLE_TYPES[role]}, got {found.msg_type}")
    return found


def _decode_strings(source: Path, topic: str, raw: RawTopic) -> LabelSeries:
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
    """JointState messages → :class:`JointSeries`: names of the first message, positions of every one.

    For each payload size the first payload is decoded by mcap-ros2's decoder. Every payload of that
    size whose bytes equal the first one's everywhere except the stamp and the float64 arrays has
    the same frame_id, names and array lengths, so its positions are read in bulk where the first
    one's lie (checked against the decoder's values); any other payload is decoded by mcap-ros2's
    decoder. The positions are then put together as they always were: one row per message.
    """
    decoder = DecoderFactory().decoder_for("cdr", _schema_stub(raw.msg_type))

    def decode(payload: bytes):
        try:
            return decoder(payload)
        except Exception as exc:
            raise TrialFormatError(source, topic, f"undecodable sensor_msgs/JointState ({type(exc).__name__}: {exc})") from None

    n = len(raw.t_ns)
    names = ()
    bulk: list[tuple[np.ndarray, np.ndarray]] = []  # (rows, positions)
    single: dict[int, list[float]] = {}  # row -> positions decoded one by one
    for size in sorted(raw.blocks):
        rows, block = raw.blocks[size]
        first = decode(block[0].tobytes())
        if rows[0] == 0:
            names = tuple(first.name)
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
            bulk.append((rows[same], block[same, at:at + 8 * count].copy().view("<f8").reshape(int(same.sum()), count)))
        for i in np.flatnonzero(~same).tolist():
            single[int(rows[i])] = list(decode(block[i].tobytes()).position)
    if not single and len(bulk) == 1:
        position = bulk[0][1]
    else:
        lists: list = [None] * n
        for rows, values in bulk:
            for row, value in zip(rows.tolist(), values.tolist()):
                lists[row] = value
        for row, value in single.items():
            lists[row] = value
        position = np.array(lists)
    return JointSeries(raw.t_ns, names, position.reshape(n, len(names)))


def _schema_stub(msg_type: str):
    from mcap.records import Schema

    return Schema(id=1, name=msg_type, encoding="ros2msg", data=MSGDEFS[msg_type].encode())


def read_trial(path: str | Path, topics: dict[str, str] | None = None,
               required: Iterable[str] = ("wrench", "pose")) -> TrialData:
    """Read one trial file back into a :class:`TrialData`.

    ``topics`` renames roles (a dataset's config); ``required`` lists roles that must be present.
    The ``trial`` metadata record is required. Values are returned as stored (no validation of
    finiteness or timing: that is the ingest's job, where the limits are configured).
    """
    path = Path(path)
    topics = {**DEFAULT_TOPICS, **(topics or {})}
    raw, metadata = _read_records(path)
    if "trial" not in metadata:
        raise TrialFormatError(path, "metadata", "expected a Metadata record named 'trial'")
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

    return TrialData(
        metadata=metadata["trial"],
        wrench=stamped("wrench"),
        pose=stamped("pose"),
        mode=labels("mode"),
        intent=labels("intent"),
        predicted=predicted,
        human_wrench=stamped("human_wrench"),
        object_pose=stamped("object_pose"),
        joints=joints,
    )


def describe(path: str | Path) -> str:
    """A JSON summary of a trial file (topics, types, counts, metadata), for ``pipeline inspect``."""
    raw, metadata = _read_records(Path(path))
    topics = {t: {"type": r.msg_type, "messages": len(r.t_ns)} for t, r in sorted(raw.items())}
    return json.dumps({"file": str(path), "topics": topics, "metadata": metadata}, indent=2, sort_keys=True)
