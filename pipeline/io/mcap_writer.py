"""Writing trial files: :func:`write_trial`, on :class:`TrialWriter` and :class:`ChunkedWriter`.

:class:`ChunkedWriter` builds mcap's records with mcap's own record classes, the Message records
of a topic in bulk with numpy; its output is byte-for-byte that of ``mcap.writer.Writer`` with
``enable_data_crcs=True`` (tests/io/test_mcap_trial.py). :class:`TrialWriter` adds the contract on
top: the ``ros2`` profile, one ``ros2msg`` schema per message type, CDR channels. WrenchStamped,
PoseStamped and JointState payloads come from the bulk encoders of pipeline/io/mcap_messages.py;
the few String messages are encoded one by one by mcap-ros2's ``serialize_dynamic``, imported
from its private module ``mcap_ros2._dynamic`` (mcap-ros2 has no public encoder for a message
definition; its own ``Writer`` uses this one).

Times: ``log_time`` = ``publish_time`` = header stamp, integer nanoseconds.
"""

from __future__ import annotations

import io
import struct
import zlib
from pathlib import Path

import numpy as np
from mcap.data_stream import RecordBuilder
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
from mcap.writer import MCAP0_MAGIC, CompressionType
from mcap_ros2._dynamic import serialize_dynamic

from pipeline import __version__
from pipeline.core.atomic import atomic_path
from pipeline.core.trial import DEFAULT_TOPICS, JointSeries, TrialData, WrenchSeries
from pipeline.io.mcap_messages import MSGDEFS, ROLE_TYPES, check_fields, encode_joint_states, encode_stamped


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
    enable_data_crcs=...)`` called message by message (tests/io/test_mcap_trial.py checks this
    against mcap's writer). ``enable_data_crcs`` (default on) writes the CRC of the whole data
    section into the DataEnd record, as mcap's ``Writer(enable_data_crcs=True)`` does; the reader
    checks it, so a flipped bit outside the chunks (Header, Metadata, message indexes) is refused.
    """

    def __init__(
        self, stream, compression: CompressionType = CompressionType.ZSTD, chunk_size: int = 1024 * 1024, enable_data_crcs: bool = True
    ):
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
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding, schema_id=schema_id, metadata={})
        self._channels.append(channel)
        self._add_to_chunk(_record(channel))
        return channel.id

    def add_messages(
        self, channel_id: int, log_time: np.ndarray, payloads: np.ndarray, sequence: np.ndarray, publish_time: np.ndarray | None = None
    ) -> None:
        """Add ``len(log_time)`` messages of one channel, in order; ``payloads`` (n, size) uint8 rows."""
        log_time = np.asarray(log_time, dtype=np.int64)
        publish_time = log_time if publish_time is None else np.asarray(publish_time, dtype=np.int64)
        sequence = np.asarray(sequence, dtype=np.int64)
        n = len(log_time)
        if payloads.ndim != 2 or payloads.dtype != np.uint8 or len(payloads) != n or len(sequence) != n or len(publish_time) != n:
            raise ValueError("add_messages: expected n times, n sequence numbers and (n, size) uint8 payloads")
        if n == 0:
            return
        if log_time.min() < 0 or publish_time.min() < 0 or sequence.min() < 0 or sequence.max() >= 2**32:
            raise ValueError("add_messages: times must be >= 0 ns and sequence numbers 32-bit unsigned")
        size = payloads.shape[1]
        records = np.empty(
            n,
            dtype=[
                ("opcode", "u1"),
                ("length", "<u8"),
                ("channel_id", "<u2"),
                ("sequence", "<u4"),
                ("log_time", "<u8"),
                ("publish_time", "<u8"),
                ("data", "u1", (size,)),
            ],
        )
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
            self._add_block(channel_id, log_time[first : last + 1], raw[first * step : (last + 1) * step], step)
            if closes:
                self._finalize_chunk()
            first = last + 1

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        """One message (``mcap.writer.Writer.add_message``)."""
        raw = _record(Message(channel_id=channel_id, log_time=log_time, data=data, publish_time=publish_time, sequence=sequence))
        self._add_block(channel_id, np.array([log_time], dtype=np.int64), raw, len(raw))
        if self._size > self._chunk_size:
            self._finalize_chunk()

    def _add_block(self, channel_id: int, log_time: np.ndarray, raw: bytes, step: int) -> None:
        n = len(log_time)
        lo, hi = int(log_time.min()), int(log_time.max())
        self._message_count, self._start_time = (self._message_count + n, lo if self._message_count == 0 else min(self._start_time, lo))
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
        chunk = _record(
            Chunk(
                compression=self._compression,
                data=compressed,
                message_start_time=self._chunk_start,
                message_end_time=self._chunk_end,
                uncompressed_crc=zlib.crc32(data),
                uncompressed_size=len(data),
            )
        )
        self._write(chunk)
        index_start = start + len(chunk)
        index_offsets, indexes = {}, []
        for channel_id, (times, offsets) in self._index.items():
            index_offsets[channel_id] = index_start + sum(len(b) for b in indexes)
            entries = np.column_stack([np.concatenate(times), np.concatenate(offsets)]).astype("<u8")
            indexes.append(struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + entries.nbytes, channel_id, entries.nbytes) + entries.tobytes())
        raw = b"".join(indexes)
        self._write(raw)
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=self._chunk_start,
                message_end_time=self._chunk_end,
                chunk_start_offset=start,
                chunk_length=len(chunk),
                message_index_offsets=index_offsets,
                message_index_length=len(raw),
                compression=self._compression,
                compressed_size=len(compressed),
                uncompressed_size=len(data),
            )
        )
        self._reset_chunk()

    def finish(self) -> None:
        """Close the last chunk, write the summary and the footer (``mcap.writer.Writer.finish``)."""
        self._finalize_chunk()
        self._stream.write(_record(DataEnd(self._data_crc)))
        summary_start = self._stream.tell()
        statistics = Statistics(
            attachment_count=0,
            channel_count=len(self._channels),
            channel_message_counts=dict(self._counts),
            chunk_count=self._chunk_count,
            message_count=self._message_count,
            message_end_time=self._end_time,
            message_start_time=self._start_time,
            metadata_count=len(self._metadata_indexes),
            schema_count=len(self._schemas),
        )
        groups = [
            (Opcode.SCHEMA, self._schemas),
            (Opcode.CHANNEL, self._channels),
            (Opcode.STATISTICS, [statistics]),
            (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.ATTACHMENT_INDEX, []),
            (Opcode.METADATA_INDEX, self._metadata_indexes),
        ]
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
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start), zlib.crc32(data))
        footer = Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc)
        self._stream.write(data + _record(footer) + MCAP0_MAGIC)
        if self._wrapped:
            self._stream.flush()


class TrialWriter:
    """Low-level writer of one trial file; ``write_trial`` is the usual entry point."""

    def __init__(
        self,
        stream,
        topics: dict[str, str],
        compression: CompressionType = CompressionType.ZSTD,
        chunk_size: int = 1024 * 1024,
        enable_data_crcs: bool = True,
    ):
        self._writer = ChunkedWriter(stream, compression=compression, chunk_size=chunk_size, enable_data_crcs=enable_data_crcs)
        self._writer.start(profile="ros2", library=f"pipeline {__version__}")
        self._topics = topics
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._encoders = {}

    def _channel(self, topic: str, msg_type: str) -> int:
        if topic not in self._channels:
            if msg_type not in self._schemas:
                self._schemas[msg_type] = self._writer.register_schema(name=msg_type, encoding="ros2msg", data=MSGDEFS[msg_type].encode())
            self._channels[topic] = self._writer.register_channel(topic=topic, message_encoding="cdr", schema_id=self._schemas[msg_type])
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
            channel_id=channel,
            log_time=int(t_ns),
            data=self._encoders[msg_type](message),
            publish_time=int(t_ns),
            sequence=sequence,
        )

    def write_metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, data)

    def finish(self) -> None:
        self._writer.finish()


def _labels_topic(topics: dict[str, str], name: str) -> str:
    return topics["predicted"] + (f"/{name}" if name else "")


def write_trial(
    path: str | Path, trial: TrialData, topics: dict[str, str] | None = None, compression: CompressionType = CompressionType.ZSTD
) -> None:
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


def _write_joints(writer: TrialWriter, topic: str, joints: JointSeries) -> None:
    payloads = encode_joint_states(joints.t_ns, joints.names, joints.position)
    writer.write_payloads(topic, "sensor_msgs/msg/JointState", joints.t_ns, payloads)
