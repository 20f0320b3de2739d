"""The MCAP trial contract: round trip, schemas, refusal of incomplete messages, damaged files."""

from __future__ import annotations

import io

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Channel, Schema
from mcap.writer import CompressionType, Writer
from mcap_ros2.decoder import DecoderFactory

from conftest import make_trial
from pipeline import __version__
from pipeline.io import mcap_messages, mcap_records, mcap_structure, mcap_writer
from pipeline.core.errors import TrialFormatError
from pipeline.io.mcap_messages import encode_stamped
from pipeline.io.mcap_trial import read_trial
from pipeline.io.mcap_writer import ChunkedWriter, TrialWriter, write_trial
from pipeline.core.trial import DEFAULT_TOPICS, JointSeries, LabelSeries, PoseSeries, WrenchSeries


def _random_trial(rng, n=500):
    t = np.cumsum(rng.integers(5_000_000, 15_000_000, size=n)).astype(np.int64)
    trial = make_trial(
        t,
        rng.normal(size=(n, 3)),
        rng.normal(size=(n, 3)),
        intents=(("rest", 0), ("rotation", int(t[n // 5])), ("rest", int(t[4 * n // 5]))),
        predicted={
            "": LabelSeries(np.array([t[3]]), ("rotation",)),
            "hmm2": LabelSeries(np.array([t[5], t[9]]), ("translation", "rotation")),
        },
    )
    return trial


@pytest.mark.parametrize("compression", [CompressionType.ZSTD, CompressionType.NONE])
def test_round_trip_is_exact(tmp_path, rng, compression):
    trial = _random_trial(rng)
    joints = JointSeries(trial.wrench.t_ns[:10], ("J1", "J7"), rng.normal(size=(10, 2)))
    human = WrenchSeries(trial.wrench.t_ns, rng.normal(size=(len(trial.wrench), 3)), rng.normal(size=(len(trial.wrench), 3)), "world")
    board = PoseSeries(trial.wrench.t_ns, rng.normal(size=(len(trial.wrench), 3)), rng.normal(size=(len(trial.wrench), 4)))
    trial = type(trial)(**{**trial.__dict__, "joints": joints, "human_wrench": human, "object_pose": board})
    path = tmp_path / "trial.mcap"
    write_trial(path, trial, compression=compression)
    back = read_trial(path)
    assert back.metadata == trial.metadata
    for name in ("wrench", "human_wrench"):
        assert np.array_equal(getattr(back, name).t_ns, getattr(trial, name).t_ns)
        assert np.array_equal(getattr(back, name).force, getattr(trial, name).force)
        assert np.array_equal(getattr(back, name).torque, getattr(trial, name).torque)
    for name in ("pose", "object_pose"):
        assert np.array_equal(getattr(back, name).position, getattr(trial, name).position)
        assert np.array_equal(getattr(back, name).orientation, getattr(trial, name).orientation)
    assert back.intent == trial.intent and back.mode == trial.mode
    assert back.predicted == trial.predicted
    assert back.joints.names == ("J1", "J7") and np.array_equal(back.joints.position, joints.position)


def test_file_follows_ros2_profile_and_decodes_with_mcap_ros2(tmp_path, rng):
    """The bulk numpy CDR encoding must be what mcap-ros2's own decoder reads."""
    trial = _random_trial(rng, n=50)
    path = tmp_path / "trial.mcap"
    write_trial(path, trial)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        summary = reader.get_summary()
        types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert types[DEFAULT_TOPICS["wrench"]] == "geometry_msgs/msg/WrenchStamped"
        assert types[DEFAULT_TOPICS["pose"]] == "geometry_msgs/msg/PoseStamped"
        assert types[DEFAULT_TOPICS["intent"]] == "std_msgs/msg/String"
        assert all(s.encoding == "ros2msg" for s in summary.schemas.values())
        assert all(c.message_encoding == "cdr" for c in summary.channels.values())
        decoded = [(m.log_time, d) for _, _, m, d in reader.iter_decoded_messages(topics=[DEFAULT_TOPICS["wrench"]])]
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert metadata["trial"]["trial_id"] == "t001"
    assert len(decoded) == 50
    t, msg = decoded[7]
    assert t == trial.wrench.t_ns[7]
    assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t
    assert msg.header.frame_id == "flange"
    assert msg.wrench.force.y == trial.wrench.force[7, 1]
    assert msg.wrench.torque.z == trial.wrench.torque[7, 2]


def test_topic_names_come_from_config(tmp_path, rng):
    topics = {"wrench": "/iiwa/ft", "pose": "/iiwa/flange_pose", "intent": "/protocol/intent"}
    trial = _random_trial(rng, n=20)
    write_trial(tmp_path / "a.mcap", trial, topics)
    back = read_trial(tmp_path / "a.mcap", topics)
    assert np.array_equal(back.wrench.force, trial.wrench.force) and back.intent == trial.intent
    with pytest.raises(TrialFormatError, match="/robot/wrench: required topic missing") as refused:
        read_trial(tmp_path / "a.mcap")
    # it lists the topics the file has, and the key that names the right one
    assert "/iiwa/ft (geometry_msgs/msg/WrenchStamped)" in str(refused.value)
    assert "datasets.<name>.topics.wrench" in str(refused.value)


def test_writer_refuses_missing_fields():
    writer = TrialWriter(io.BytesIO(), dict(DEFAULT_TOPICS))
    with pytest.raises(ValueError, match="missing field data"):
        writer.write_dict("/robot/mode", "std_msgs/msg/String", 0, {"value": "rotation"})
    message = {"header": {"stamp": {"sec": 0}, "frame_id": ""}, "name": [], "position": [], "velocity": [], "effort": []}
    with pytest.raises(ValueError, match="missing field header.stamp.nanosec"):
        writer.write_dict("/robot/joint_states", "sensor_msgs/msg/JointState", 0, message)


def test_series_refuse_bad_shapes():
    with pytest.raises(ValueError, match="shape"):
        WrenchSeries(np.arange(3), np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="integer"):
        WrenchSeries(np.arange(3.0), np.zeros((3, 3)), np.zeros((3, 3)))


@pytest.mark.parametrize("names", [("J7",), ("J1", "J7"), ("iiwa_joint_1", "j2", "a")])
def test_bulk_joint_state_encoding_equals_mcap_ros2(names, rng):
    from mcap_ros2._dynamic import serialize_dynamic

    from pipeline.io.mcap_messages import MSGDEFS, encode_joint_states

    encode = serialize_dynamic("sensor_msgs/msg/JointState", MSGDEFS["sensor_msgs/msg/JointState"])["sensor_msgs/msg/JointState"]
    t = np.array([0, 1_500_000_000, 7_000_000_123])
    position = rng.normal(size=(3, len(names)))
    ours = encode_joint_states(t, names, position)
    for i in range(3):
        stamp = {"sec": int(t[i] // 10**9), "nanosec": int(t[i] % 10**9)}
        reference = encode(
            {
                "header": {"stamp": stamp, "frame_id": ""},
                "name": list(names),
                "position": position[i].tolist(),
                "velocity": [],
                "effort": [],
            }
        )
        assert ours[i].tobytes() == bytes(reference)


# ----------------------------------------------------------------------------- bulk writer = mcap's Writer


class _LibraryTrialWriter(TrialWriter):
    """The reference: mcap's own ``Writer``, one ``add_message`` per message (the writer before the bulk path),
    with the data section CRC on as ours writes it."""

    def __init__(self, stream, topics, compression=CompressionType.ZSTD, chunk_size=1024 * 1024):
        self._writer = Writer(stream, compression=compression, enable_crcs=True, enable_data_crcs=True, chunk_size=chunk_size)
        self._writer.start(profile="ros2", library=f"pipeline {__version__}")
        self._topics = topics
        self._schemas, self._channels, self._encoders = {}, {}, {}

    def write_payloads(self, topic, msg_type, t_ns, payloads):
        channel = self._channel(topic, msg_type)
        for seq, (t, row) in enumerate(zip(t_ns.tolist(), payloads)):
            self._writer.add_message(channel_id=channel, log_time=t, data=row.tobytes(), publish_time=t, sequence=seq)


def _full_trial(rng, n):
    trial = _random_trial(rng, n=n)
    t = trial.wrench.t_ns
    aux = slice(None, None, 4)
    extra = {
        "joints": JointSeries(t[aux], ("J7",), rng.normal(size=(len(t[aux]), 1))),
        "human_wrench": WrenchSeries(t[aux], rng.normal(size=(len(t[aux]), 3)), rng.normal(size=(len(t[aux]), 3))),
        "object_pose": PoseSeries.planar(t[aux], rng.normal(size=len(t[aux])), rng.normal(size=len(t[aux])), rng.normal(size=len(t[aux]))),
    }
    return type(trial)(**{**trial.__dict__, **extra})


@pytest.mark.parametrize("compression", [CompressionType.ZSTD, CompressionType.LZ4, CompressionType.NONE])
@pytest.mark.parametrize("n", [0, 12, 50, 12_000])  # 12 000 samples need two 1 MiB chunks
def test_write_trial_is_byte_for_byte_mcaps_writer(tmp_path, rng, monkeypatch, compression, n):
    trial = _random_trial(rng, n=max(n, 10)) if n == 0 else _full_trial(rng, n)
    if n == 0:  # no samples at all: empty series, labels only
        empty = np.zeros(0, dtype=np.int64)
        trial = type(trial)(
            **{
                **trial.__dict__,
                "wrench": WrenchSeries(empty, np.zeros((0, 3)), np.zeros((0, 3))),
                "pose": PoseSeries.planar(empty, [], [], []),
            }
        )
    write_trial(tmp_path / "bulk.mcap", trial, compression=compression)
    monkeypatch.setattr(mcap_writer, "TrialWriter", _LibraryTrialWriter)
    write_trial(tmp_path / "library.mcap", trial, compression=compression)
    assert (tmp_path / "bulk.mcap").read_bytes() == (tmp_path / "library.mcap").read_bytes()
    if n:  # (a file without wrench messages is refused by the reader, as before)
        back = read_trial(tmp_path / "bulk.mcap")
        assert np.array_equal(back.wrench.force, trial.wrench.force) and back.intent == trial.intent


@pytest.mark.parametrize("chunk_size", [1, 200, 1000, 4096, 10_000])
@pytest.mark.parametrize("compression", [CompressionType.ZSTD, CompressionType.NONE])
def test_chunking_indexes_and_summary_match_mcaps_writer(rng, chunk_size, compression):
    """Chunks closed at the same messages (also right after a schema or channel record), interleaved
    topics, single dict messages between bulk ones, metadata mid-file, a topic written twice."""

    def script(writer):
        t = np.cumsum(rng.integers(1, 10_000_000, size=300)).astype(np.int64)
        writer.write_metadata("trial", {"trial_id": "x", "note": "first"})
        writer.write_dict("/robot/mode", "std_msgs/msg/String", 5, {"data": "impedance"})
        writer.write_payloads("/robot/wrench", "geometry_msgs/msg/WrenchStamped", t, encode_stamped(t, "flange", rng.normal(size=(300, 6))))
        writer.write_dict("/robot/mode", "std_msgs/msg/String", int(t[10]), {"data": "rotation"}, 1)
        writer.write_metadata("extra", {"k": "v"})
        writer.write_payloads(
            "/robot/pose", "geometry_msgs/msg/PoseStamped", t[::3], encode_stamped(t[::3], "base", rng.normal(size=(100, 7)))
        )
        writer.write_payloads(
            "/robot/wrench", "geometry_msgs/msg/WrenchStamped", t[:7][::-1].copy(), encode_stamped(t[:7], "flange", rng.normal(size=(7, 6)))
        )  # out of time order
        writer.write_payloads(
            "/robot/joint_states",
            "sensor_msgs/msg/JointState",
            t[:5],
            mcap_messages.encode_joint_states(t[:5], ("J7",), rng.normal(size=(5, 1))),
        )
        writer.write_dict("/intent/truth", "std_msgs/msg/String", 0, {"data": "rest"})
        writer.finish()

    state = rng.bit_generator.state
    outputs = []
    for cls in (TrialWriter, _LibraryTrialWriter):
        rng.bit_generator.state = state
        stream = io.BytesIO()
        script(cls(stream, dict(DEFAULT_TOPICS), compression, chunk_size=chunk_size))
        outputs.append(stream.getvalue())
    assert outputs[0] == outputs[1]
    reader = make_reader(io.BytesIO(outputs[0]), validate_crcs=True)
    assert reader.get_summary().statistics.message_count == 300 + 100 + 7 + 5 + 3
    assert len(list(reader.iter_messages(log_time_order=False))) == 415


def test_chunked_writer_refuses_what_mcaps_writer_cannot_encode():
    writer = ChunkedWriter(io.BytesIO())
    rows = np.zeros((2, 8), dtype=np.uint8)
    with pytest.raises(ValueError, match=">= 0 ns"):
        writer.add_messages(1, np.array([0, -1]), rows, np.arange(2))
    with pytest.raises(ValueError, match="32-bit"):
        writer.add_messages(1, np.array([0, 1]), rows, np.array([0, 2**32]))
    with pytest.raises(ValueError, match="uint8 payloads"):
        writer.add_messages(1, np.array([0, 1]), rows.astype(np.float64), np.arange(2))


@pytest.mark.parametrize("data_crcs", [True, False])
@pytest.mark.parametrize("delta", [-1, 0, 1])
@pytest.mark.parametrize("k", [0, 1, 3, 10, 11])  # 10, 11: a bulk block, a single message ends at it
def test_chunk_closes_exactly_where_mcaps_writer_closes_it(delta, k, data_crcs):
    """A chunk of exactly ``chunk_size`` bytes stays open; one byte more closes it (``Writer``'s rule); the data
    section CRC on or off as ``Writer(enable_data_crcs=...)`` writes it."""
    payloads = np.arange(20 * 40, dtype=np.uint64).astype(np.uint8).reshape(20, 40)
    t = np.arange(20, dtype=np.int64) * 1000
    header = len(mcap_writer._record(Schema(1, b"x", "ros2msg", "a"))) + len(mcap_writer._record(Channel(1, "/a", "cdr", {}, 1)))
    chunk_size = header + k * (31 + 40) + delta
    outputs = []
    for cls in (ChunkedWriter, Writer):
        stream = io.BytesIO()
        writer = cls(stream, compression=CompressionType.NONE, chunk_size=chunk_size, enable_data_crcs=data_crcs)
        writer.start("ros2", "test")
        channel = writer.register_channel(
            topic="/a", message_encoding="cdr", schema_id=writer.register_schema(name="a", encoding="ros2msg", data=b"x")
        )
        if cls is ChunkedWriter:
            writer.add_messages(channel, t[:10], payloads[:10], np.arange(10))
            writer.add_message(channel, 10_000, payloads[10].tobytes(), 10_000, 10)
            writer.add_messages(channel, t[11:], payloads[11:], np.arange(11, 20))
        else:
            for i in range(20):
                writer.add_message(channel, int(t[i]), payloads[i].tobytes(), int(t[i]), i)
        writer.finish()
        outputs.append(stream.getvalue())
    assert outputs[0] == outputs[1]


def test_chunked_writer_on_an_unbuffered_file_writes_the_same_bytes(tmp_path, rng):
    trial = _full_trial(rng, 40)
    write_trial(tmp_path / "a.mcap", trial)
    stream = io.BytesIO()
    with open(tmp_path / "raw.mcap", "wb", buffering=0) as raw:
        for out in (raw, stream):
            writer = TrialWriter(out, dict(DEFAULT_TOPICS))
            writer.write_metadata("trial", dict(trial.metadata))
            mcap_writer._write_stamped(writer, DEFAULT_TOPICS["wrench"], "geometry_msgs/msg/WrenchStamped", trial.wrench)
            writer.finish()
    assert (tmp_path / "raw.mcap").read_bytes() == stream.getvalue()
    assert len(read_trial(tmp_path / "raw.mcap", required=("wrench",)).wrench) == 40


# ----------------------------------------------------------------------------- bulk reader = mcap's reader


def _per_message_records(path):
    """The reference: mcap's ``iter_messages`` message by message (the reader before the bulk path).

    Returns ``("ok", topics, metadata)`` or ``("error", message)``; a topic is (type, times, payloads).
    """
    import struct

    from mcap.exceptions import McapError

    data = path.read_bytes()
    if not data.startswith(b"\x89MCAP0\r\n"):
        return ("error", f"{path}: expected an MCAP file (magic bytes), got something else")
    if not data.endswith(b"\x89MCAP0\r\n") or len(data) < 16:
        return (
            "error",
            f"{path}: truncated MCAP (no closing magic: the writer did not finish); rejected "
            f"(the mcap CLI's 'mcap recover {path.name} -o recovered.mcap' keeps what it can read; or leave the trial "
            f"out: datasets.<name>.exclude: [{path.stem}])",
        )
    groups = {}
    try:
        reader = make_reader(io.BytesIO(data), validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            return ("error", f"{path}: MCAP without a summary section; rejected")
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            entry = groups.get(channel.topic)
            if entry is None:
                if schema is None or schema.encoding != "ros2msg" or channel.message_encoding != "cdr":
                    return ("error", f"{path}: {channel.topic}: expected a ros2msg schema with CDR messages")
                entry = groups[channel.topic] = (schema.name, [], [])
            entry[1].append(message.log_time)
            entry[2].append(message.data)
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    except (McapError, struct.error, ValueError, EOFError, KeyError, IndexError) as exc:
        return ("error", f"{path}: damaged MCAP ({type(exc).__name__}: {exc})")
    except Exception as exc:
        return ("error", f"{path}: damaged MCAP ({type(exc).__name__}: {exc})")
    return ("ok", groups, metadata)


def _bulk_records(path):
    try:
        raw, metadata = mcap_records._read_records(path)
    except TrialFormatError as exc:
        return ("error", str(exc))
    for topic in raw.values():
        assert topic.t_ns.dtype == np.int64 and len(topic.payloads) == len(topic.t_ns)
    return ("ok", {t: (r.msg_type, r.t_ns.tolist(), r.payloads) for t, r in raw.items()}, metadata)


def _interleaved_file(path, rng, compression=CompressionType.NONE, enable_crcs=True, chunk_size=1500, n=120, use_chunking=True):
    """mcap's own Writer, message by message: two WrenchStamped channels of one size interleaved, a third
    channel on one of their topics, frame ids of two lengths, String messages in between; then a run of
    one channel (long enough to be read in place, in one chunk) and the two channels interleaved again."""
    t = np.cumsum(rng.integers(5_000_000, 15_000_000, size=n)).astype(np.int64)
    with open(path, "wb") as f:
        writer = Writer(f, compression=compression, enable_crcs=enable_crcs, chunk_size=chunk_size, use_chunking=use_chunking)
        writer.start("ros2", "test")
        wrench = writer.register_schema(
            "geometry_msgs/msg/WrenchStamped", "ros2msg", mcap_messages.MSGDEFS["geometry_msgs/msg/WrenchStamped"].encode()
        )
        string = writer.register_schema("std_msgs/msg/String", "ros2msg", mcap_messages.MSGDEFS["std_msgs/msg/String"].encode())
        robot = writer.register_channel("/robot/wrench", "cdr", wrench)
        human = writer.register_channel("/human/wrench", "cdr", wrench)
        robot2 = writer.register_channel("/robot/wrench", "cdr", wrench, metadata={"second": "channel"})
        truth = writer.register_channel("/intent/truth", "cdr", string)
        long = encode_stamped(t, "flange", rng.normal(size=(n, 6)))
        short = encode_stamped(t, "f", rng.normal(size=(n, 6)))
        for i in range(n):
            channel = (robot, human, robot2)[i % 3] if i < n // 2 else (robot if i % 5 or i < 3 * n // 4 else human)
            payload = (short if i % 7 == 0 and i < n // 2 else long)[i].tobytes()
            writer.add_message(channel, int(t[i]), payload, int(t[i]), i)
            if i % 20 == 0:
                writer.add_message(truth, int(t[i]), b"\x00\x01\x00\x00\x05\x00\x00\x00rest\x00", int(t[i]), i)
        writer.add_metadata("trial", {"trial_id": "x"})
        writer.finish()
    return path


def test_bulk_reader_reads_what_mcaps_reader_reads(tmp_path, rng):
    files = [
        _interleaved_file(tmp_path / f"interleaved_{c.name}.mcap", rng, compression=c, chunk_size=size)
        for c in (CompressionType.NONE, CompressionType.ZSTD, CompressionType.LZ4)
        for size in (1, 700, 1 << 20)
    ]
    files.append(_interleaved_file(tmp_path / "no_chunks.mcap", rng, use_chunking=False))
    files.append(_interleaved_file(tmp_path / "no_crcs.mcap", rng, enable_crcs=False))
    for compression in (CompressionType.ZSTD, CompressionType.NONE):
        path = tmp_path / f"trial_{compression.name}.mcap"
        write_trial(path, _full_trial(rng, 3000), compression=compression)
        files.append(path)
    for path in files:
        reference = _per_message_records(path)
        assert reference[0] == "ok" and reference[1], path
        assert _bulk_records(path) == reference, path


def test_bulk_reader_refuses_what_mcaps_reader_refuses(tmp_path, rng):
    """One bit flipped anywhere in files with chunk CRCs (with and without a data section CRC): what mcap's reader
    refuses is refused too (by name, in our words); what ours accepts, mcap's reader reads identically. Ours is
    stricter: the summary and data section CRCs, bounds and indexes are checked, so it refuses flips that mcap's
    reader passes over (a summary topic, a metadata string, a chunk index pointing elsewhere)."""
    sources = [_interleaved_file(tmp_path / "interleaved.mcap", rng, chunk_size=700)]
    for compression in (CompressionType.NONE, CompressionType.ZSTD):
        for data_crcs in (True, False):
            sources.append(tmp_path / f"trial_{compression.name}_{data_crcs}.mcap")
            with open(sources[-1], "wb") as f:
                writer = TrialWriter(f, dict(DEFAULT_TOPICS), compression, chunk_size=1500, enable_data_crcs=data_crcs)
                trial = _random_trial(rng, n=40)
                writer.write_metadata("trial", dict(trial.metadata))
                mcap_writer._write_stamped(writer, DEFAULT_TOPICS["wrench"], "geometry_msgs/msg/WrenchStamped", trial.wrench)
                writer.write_dict(DEFAULT_TOPICS["intent"], "std_msgs/msg/String", 5, {"data": "rest"})
                mcap_writer._write_stamped(writer, DEFAULT_TOPICS["pose"], "geometry_msgs/msg/PoseStamped", trial.pose)
                writer.finish()
    flipped = tmp_path / "flipped.mcap"
    refused = stricter = 0
    for source in sources:
        data = source.read_bytes()
        undamaged = _per_message_records(source)
        assert _bulk_records(source) == undamaged
        for at in rng.choice(len(data), size=min(len(data), 120), replace=False).tolist():
            damaged = bytearray(data)
            damaged[at] ^= 1 << int(rng.integers(8))
            flipped.write_bytes(bytes(damaged))
            reference, bulk = _per_message_records(flipped), _bulk_records(flipped)
            if bulk[0] == "ok":
                assert bulk == reference, (source.name, at)
            else:
                assert bulk[1].startswith(f"{flipped}: "), bulk
                stricter += reference[0] == "ok"
            if reference[0] == "error":
                assert bulk[0] == "error", (source.name, at, reference)
            refused += bulk[0] == "error"
    assert refused > 400  # almost every flip: chunk, summary and (where written) data section CRCs
    assert stricter > 50  # flips mcap's reader does not notice


def test_bulk_reader_refuses_a_record_that_overruns_its_chunk(tmp_path, rng):
    """Without a chunk CRC mcap's walk keeps a message cut short (and drops the rest); the bulk reader refuses."""
    path = _interleaved_file(tmp_path / "no_crcs.mcap", rng, enable_crcs=False, chunk_size=1 << 20)
    data = bytearray(path.read_bytes())
    size = 22 + encode_stamped(np.zeros(1, dtype=np.int64), "flange", np.zeros((1, 6))).shape[1]
    at = data.find(bytes([0x05]) + size.to_bytes(8, "little"))  # the first such WrenchStamped message record
    assert at > 0
    data[at + 1 : at + 9] = (size + 1_000_000).to_bytes(8, "little")
    path.write_bytes(bytes(data))
    assert _per_message_records(path)[0] == "ok"  # what mcap does with it
    with pytest.raises(TrialFormatError, match=rf"no_crcs.mcap: damaged MCAP \(ChunkRecordError: record of {size + 1_000_000} bytes"):
        mcap_records._read_records(path)


def test_message_on_a_channel_missing_from_the_summary_is_refused_by_name(tmp_path):
    path = tmp_path / "orphan.mcap"
    with open(path, "wb") as f:
        writer = Writer(f, compression=CompressionType.NONE)
        writer.start("ros2", "test")
        writer.add_message(9, 0, b"\x00\x01\x00\x00", 0, 0)  # channel 9 was never registered
        writer.finish()
    assert _per_message_records(path) == ("error", f"{path}: damaged MCAP (KeyError: 9)")  # what mcap says
    assert _bulk_records(path) == ("error", f"{path}: Chunk record at byte 33: a message on channel 9, which the summary does not define")


def _set(row, columns, value):
    def change(payloads):
        payloads[row, columns] = value
        return payloads

    return change


def test_stamped_payloads_are_checked_one_by_one_in_the_bulk_decode(tmp_path, rng):
    """Frame ids of any length decode as mcap-ros2 decodes them; a payload of another layout is refused by name."""
    from mcap_ros2.decoder import DecoderFactory as Factory

    path = _interleaved_file(tmp_path / "frames.mcap", rng)
    back = read_trial(path, required=("wrench",))
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[Factory()])
        expected = [
            [m.wrench.force.x, m.wrench.force.y, m.wrench.force.z, m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z]
            for _, _, _, m in reader.iter_decoded_messages(["/robot/wrench"], log_time_order=False)
        ]
    np.testing.assert_array_equal(np.hstack([back.wrench.force, back.wrench.torque]), expected)

    t = np.arange(5, dtype=np.int64) * 10_000_000
    good = encode_stamped(t, "flange", rng.normal(size=(5, 6)))
    for payloads, problem in [
        # one payload whose frame_id length puts the floats 8 bytes later than its size allows
        (
            _set(2, slice(12, 16), np.frombuffer((15).to_bytes(4, "little"), np.uint8)),
            f"payload of {good.shape[1]} bytes does not hold 6 float64 fields",
        ),
        (_set(3, 1, 0), r"expected little-endian CDR payloads \(encapsulation 00 01\)"),  # big-endian CDR
    ]:
        bad = tmp_path / "bad.mcap"
        with open(bad, "wb") as f:
            writer = TrialWriter(f, dict(DEFAULT_TOPICS))
            writer.write_metadata("trial", {"trial_id": "x"})
            writer.write_payloads(DEFAULT_TOPICS["wrench"], "geometry_msgs/msg/WrenchStamped", t, payloads(good.copy()))
            writer.finish()
        with pytest.raises(TrialFormatError, match=f"bad.mcap: /robot/wrench: {problem}"):
            read_trial(bad, required=("wrench",))
        raw = mcap_records._read_records(bad)[0][DEFAULT_TOPICS["wrench"]]
        with pytest.raises(TrialFormatError, match=problem):  # the per-message form refuses the same
            mcap_messages.decode_stamped(raw.payloads, 6, "bad.mcap", DEFAULT_TOPICS["wrench"])


def _joint_states_file(path, messages):
    """JointState messages (dicts) written one by one by mcap-ros2's own writer, then a wrench so the file is a trial."""
    from mcap_ros2.writer import Writer as Ros2Writer

    with open(path, "wb") as f, Ros2Writer(f) as writer:
        schema = writer.register_msgdef("sensor_msgs/msg/JointState", mcap_messages.MSGDEFS["sensor_msgs/msg/JointState"])
        for i, message in enumerate(messages):
            stamp = {"sec": i, "nanosec": 7 * i}
            message = dict(message)
            header = {"stamp": stamp, "frame_id": message.pop("frame_id", "")}
            writer.write_message(
                DEFAULT_TOPICS["joints"], schema, {"header": header, **message}, log_time=i * 1000, publish_time=i * 1000, sequence=i
            )
        writer.add_metadata("trial", {"trial_id": "j"})
    return path


def _per_message_joints(path):
    """The reference: every JointState decoded by mcap-ros2's decoder (the reader before the bulk path)."""
    from mcap_ros2.decoder import DecoderFactory as Factory

    raw = mcap_records._read_records(path)[0][DEFAULT_TOPICS["joints"]]
    decoder = Factory().decoder_for("cdr", mcap_messages._schema_stub(raw.msg_type))
    decoded = [decoder(p) for p in raw.payloads]
    names = tuple(decoded[0].name)
    return names, np.array([list(d.position) for d in decoded]).reshape(len(decoded), len(names))


@pytest.mark.parametrize("case", ["fixed", "velocity_effort", "frame_ids", "order_changes"])
def test_bulk_joint_state_decode_equals_mcap_ros2(tmp_path, rng, case):
    """Positions looked up by name in every message: as mcap-ros2 decodes them, in the first message's order of names."""
    n = 300
    position = rng.normal(size=(n, 2))
    position[7, 0] = np.nan
    messages = [{"name": ["J1", "J7"], "position": position[i].tolist(), "velocity": [], "effort": []} for i in range(n)]
    if case == "velocity_effort":
        for m in messages:
            m["velocity"], m["effort"] = rng.normal(size=2).tolist(), rng.normal(size=2).tolist()
        messages[5]["velocity"] = []
    elif case == "frame_ids":
        for i in range(0, n, 4):
            messages[i]["frame_id"] = "iiwa_link_0"
    elif case == "order_changes":  # same sizes, other order: those are decoded one by one and put in J1, J7 order
        for i in range(1, n, 9):
            messages[i]["name"], messages[i]["position"] = ["J7", "J1"], position[i, ::-1].tolist()
    path = _joint_states_file(tmp_path / "joints.mcap", messages)
    back = read_trial(path, required=())
    assert back.joints.names == ("J1", "J7")
    assert back.joints.position.tobytes() == position.tobytes()
    assert np.array_equal(back.joints.t_ns, np.arange(n) * 1000)
    if case != "order_changes":
        names, expected = _per_message_joints(path)
        assert back.joints.names == names and back.joints.position.tobytes() == expected.tobytes()


@pytest.mark.parametrize(
    "case, problem",
    [
        ("lengths_change", r"message 50 \(log time 50000 ns\): 1 positions for the 2 names \['J1', 'J7'\]"),
        ("no_positions", r"message 51 \(log time 51000 ns\): 0 positions for the 2 names"),
        ("three_positions", r"message 0 \(log time 0 ns\): 3 positions for the 2 names"),
        (
            "names_change",
            r"message 9 \(log time 9000 ns\): names \['K1', 'K7'\] are not the first message's \['J1', 'J7'\] "
            r"\(missing \['J1', 'J7'\], extra \['K1', 'K7'\]\)",
        ),
        (
            "missing",
            r"message 4 \(log time 4000 ns\): names \['J1'\] are not the first message's \['J1', 'J7'\] "
            r"\(missing \['J7'\], extra \[\]\)",
        ),
        ("duplicate", r"message 3 \(log time 3000 ns\): joint 'J7' named twice in \['J7', 'J7'\]"),
        ("effort", r"message 8 \(log time 8000 ns\): 1 effort values for the 2 names"),
    ],
)
def test_malformed_joint_states_are_refused_by_message(tmp_path, rng, case, problem):
    n = 60
    messages = [{"name": ["J1", "J7"], "position": rng.normal(size=2).tolist(), "velocity": [], "effort": []} for _ in range(n)]
    if case == "lengths_change":
        messages[50]["position"] = messages[50]["position"][:1]
    elif case == "no_positions":
        messages[51]["position"] = []
    elif case == "three_positions":
        messages[0]["position"] = [0.1, 0.2, 0.3]
    elif case == "names_change":
        for i in range(9, n, 9):
            messages[i]["name"] = ["K1", "K7"]
    elif case == "missing":
        messages[4]["name"], messages[4]["position"] = ["J1"], [0.5]
    elif case == "duplicate":
        messages[3]["name"] = ["J7", "J7"]
    elif case == "effort":
        messages[8]["effort"] = [1.0]
    path = _joint_states_file(tmp_path / "joints.mcap", messages)
    with pytest.raises(TrialFormatError, match=rf"joints.mcap: /robot/joint_states: {problem}"):
        read_trial(path, required=())


def test_undecodable_joint_state_is_refused_by_name(tmp_path):
    t = np.array([0, 1000], dtype=np.int64)
    payloads = mcap_messages.encode_joint_states(t, ("J7",), np.array([[0.5], [0.25]]))
    payloads[:, 20:24] = np.frombuffer((1000).to_bytes(4, "little"), np.uint8)  # 1000 names in a 52-byte message
    path = tmp_path / "joints.mcap"
    with open(path, "wb") as f:
        writer = TrialWriter(f, dict(DEFAULT_TOPICS))
        writer.write_metadata("trial", {"trial_id": "j"})
        writer.write_payloads(DEFAULT_TOPICS["joints"], "sensor_msgs/msg/JointState", t, payloads)
        writer.finish()
    with pytest.raises(
        TrialFormatError,
        match=r"joints.mcap: /robot/joint_states: message 0 \(log time 0 ns\): "
        r"undecodable sensor_msgs/JointState",
    ):
        read_trial(path, required=())


# ----------------------------------------------------------------------------- structure: CRCs, bounds, indexes


def _small_trial_file(path, rng, compression=CompressionType.NONE, **writer):
    trial = _full_trial(rng, 40)
    with open(path, "wb") as f:
        w = TrialWriter(f, dict(DEFAULT_TOPICS), compression, chunk_size=1500, **writer)
        w.write_metadata("trial", dict(trial.metadata))
        mcap_writer._write_stamped(w, DEFAULT_TOPICS["wrench"], "geometry_msgs/msg/WrenchStamped", trial.wrench)
        mcap_writer._write_stamped(w, DEFAULT_TOPICS["pose"], "geometry_msgs/msg/PoseStamped", trial.pose)
        w.write_dict(DEFAULT_TOPICS["intent"], "std_msgs/msg/String", 5, {"data": "rest"})
        w.finish()
    return path


def _summary_records(data):
    """(opcode, position) of every record of the summary section."""
    import struct

    footer = len(data) - 8 - 29
    pos = struct.unpack_from("<Q", data, footer + 9)[0]
    out = []
    while pos < footer:
        opcode, length = struct.unpack_from("<BQ", data, pos)
        out.append((opcode, pos))
        pos += 9 + length
    return out


def _put(data, at, value, size):
    data[at : at + size] = int(value).to_bytes(size, "little")


def _without_crcs(data):
    """The same file with its summary and data section CRCs zeroed (not written), so that deeper checks are reached."""
    footer = len(data) - 8 - 29
    summary_start = int.from_bytes(data[footer + 9 : footer + 17], "little")
    _put(data, summary_start - 4, 0, 4)  # DataEnd.data_section_crc
    _put(data, footer + 25, 0, 4)  # Footer.summary_crc


def _summary_channel(data, topic):
    from mcap.opcode import Opcode

    for opcode, pos in _summary_records(data):
        if opcode == Opcode.CHANNEL and data[pos + 17 : pos + 17 + len(topic)] == topic.encode():
            return pos
    raise AssertionError(topic)


def _damage(case, data, layout):
    from mcap.opcode import Opcode

    stats = next(pos for opcode, pos in _summary_records(data) if opcode == Opcode.STATISTICS)
    index = next(pos for opcode, pos in _summary_records(data) if opcode == Opcode.CHUNK_INDEX)
    meta = layout.metadata[0][0]
    if case == "summary_topic":  # "/intent/truth" -> "/intent/ttuth" in the summary: intent would be unknown
        data[_summary_channel(data, "/intent/truth") + 17 + 9] ^= 0x06
    elif case == "summary_topic_no_crcs":
        data[_summary_channel(data, "/intent/truth") + 17 + 9] ^= 0x06
        _without_crcs(data)
    elif case == "metadata_value":  # one bit of the trial record: caught by the data section CRC
        data[meta + 30] ^= 0x04
    elif case == "metadata_map_length":
        data[meta + 9 + 4 + 5] ^= 0x01  # the map's byte length (after the name "trial")
        _without_crcs(data)
    elif case == "header_length":
        _put(data, 9, 0xFFFF_FFFF_FFFF_FFF0, 8)
        _without_crcs(data)
    elif case == "profile_length":
        _put(data, 17, 0xFFFF_FFF0, 4)
        _without_crcs(data)
    elif case == "profile":
        data[21 + 3] ^= 0x01  # "ros2" -> "ros3"
        _without_crcs(data)
    elif case == "chunk_size":
        _put(data, layout.chunks[0].offset + 9 + 16, 1 << 40, 8)
        _without_crcs(data)
    elif case == "summary_start":
        _put(data, len(data) - 8 - 29 + 9, len(data) + 100, 8)
    elif case == "statistics":
        _put(data, stats + 9, int.from_bytes(data[stats + 9 : stats + 17], "little") + 1, 8)
        _without_crcs(data)
    elif case == "message_index":  # the offset of a message index's first entry
        chunk = layout.chunks[0]
        at = chunk.offset + chunk.length + 9 + 2 + 4 + 8
        _put(data, at, int.from_bytes(data[at : at + 8], "little") + 8, 8)
        _without_crcs(data)
    elif case == "message_index_offset":  # a high bit of an entry's offset (it must not pass for another channel's)
        chunk = layout.chunks[0]
        data[chunk.offset + chunk.length + 9 + 2 + 4 + 8 + 5] ^= 0x02
        _without_crcs(data)
    elif case == "chunk_index":
        at = index + 9 + 16
        _put(data, at, int.from_bytes(data[at : at + 8], "little") + 1, 8)
        _without_crcs(data)


@pytest.mark.parametrize(
    "case, problem",
    [
        ("summary_topic", r"footer summary_crc: incorrect summary CRC \(the footer records 0x[0-9a-f]{8}, the summary section"),
        (
            "summary_topic_no_crcs",
            r"Chunk record at byte \d+: its Channel record \d+ differs from the summary's "
            r"\(topic '/intent/truth', .* vs topic '/intent/ttuth'",
        ),
        ("metadata_value", r"DataEnd record at byte \d+ data_section_crc: incorrect data section CRC"),
        ("metadata_map_length", r"Metadata record at byte \d+ metadata"),
        ("header_length", r"Header record at byte 8 length: 18446744073709551600 bytes run past the end of the data section"),
        ("profile_length", r"Header record at byte 8 profile: length 4294967280 runs past the end of the record \(\d+ bytes left\)"),
        ("profile", r"Header record at byte 8 profile: expected 'ros2' \(the trial contract\), got 'ros3'"),
        (
            "chunk_size",
            r"Chunk record at byte \d+ uncompressed_size: 1099511627776 bytes is absurd \(limit 1073741824 = 1 GiB\); "
            r"refused before allocating",
        ),
        ("summary_start", r"footer summary_start: \d+ points beyond the end of the file \(\d+-byte file, footer at byte \d+\)"),
        ("statistics", r"summary Statistics message_count: \d+, but the file holds \d+"),
        ("chunk_index", r"summary ChunkIndex record for byte \d+: no Chunk record starts there"),
        ("message_index_offset", r"MessageIndex record at byte \d+: offset 2199023\d+ lies beyond the chunk's \d+ bytes"),
        (
            "message_index",
            r"MessageIndex record at byte \d+: the index of channel \d+ does not list the chunk's messages "
            r"\(it says \(log_time \d+, offset \d+\) on channel \d+, the chunk holds \(log_time \d+, offset \d+\) "
            r"on channel \d+\)",
        ),
    ],
)
def test_damaged_structure_is_refused_by_name(tmp_path, rng, case, problem):
    good = _small_trial_file(tmp_path / "good.mcap", rng, CompressionType.ZSTD if case == "chunk_size" else CompressionType.NONE)
    data = bytearray(good.read_bytes())
    _damage(case, data, mcap_structure._layout(good, bytes(data)))
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(TrialFormatError, match=rf"^{bad}: {problem}"):
        mcap_records._read_records(bad)


def test_files_without_crcs_still_read_and_zeroed_crcs_are_not_checked(tmp_path, rng):
    path = _small_trial_file(tmp_path / "a.mcap", rng)
    expected = _bulk_records(path)
    data = bytearray(path.read_bytes())
    _without_crcs(data)
    path.write_bytes(bytes(data))
    assert _bulk_records(path) == expected == _per_message_records(path)


def test_our_files_pass_mcaps_own_crc_checks(tmp_path, rng):
    """mcap's StreamReader checks the data section CRC that our writer now writes; a flipped bit fails it there too."""
    from mcap.stream_reader import CRCValidationError, StreamReader

    path = _small_trial_file(tmp_path / "a.mcap", rng, CompressionType.ZSTD)
    data = path.read_bytes()
    records = list(StreamReader(io.BytesIO(data), validate_crcs=True).records)
    data_end = next(r for r in records if type(r).__name__ == "DataEnd")
    assert data_end.data_section_crc != 0
    damaged = bytearray(data)
    damaged[40] ^= 0x01  # in the Header's library string
    with pytest.raises(CRCValidationError):
        list(StreamReader(io.BytesIO(bytes(damaged)), validate_crcs=True).records)
    with pytest.raises(TrialFormatError, match="incorrect data section CRC"):
        path.write_bytes(bytes(damaged))
        read_trial(path, required=("wrench",))


def test_two_trial_metadata_records_are_refused(tmp_path):
    path = tmp_path / "two.mcap"
    t = np.arange(3, dtype=np.int64)
    with open(path, "wb") as f:
        writer = TrialWriter(f, dict(DEFAULT_TOPICS))
        writer.write_metadata("trial", {"trial_id": "a"})
        writer.write_metadata("trial", {"trial_id": "b"})
        mcap_writer._write_stamped(
            writer, DEFAULT_TOPICS["wrench"], "geometry_msgs/msg/WrenchStamped", WrenchSeries(t, np.zeros((3, 3)), np.zeros((3, 3)))
        )
        writer.finish()
    with pytest.raises(TrialFormatError, match=r"two.mcap: Metadata record at byte \d+: a second Metadata record named 'trial'"):
        read_trial(path, required=("wrench",))


def test_a_payload_without_a_cdr_encapsulation_header_is_refused(tmp_path):
    path = tmp_path / "labels.mcap"
    t = np.arange(3, dtype=np.int64)
    with open(path, "wb") as f:
        writer = TrialWriter(f, dict(DEFAULT_TOPICS))
        writer.write_metadata("trial", {"trial_id": "x"})
        mcap_writer._write_stamped(
            writer, DEFAULT_TOPICS["wrench"], "geometry_msgs/msg/WrenchStamped", WrenchSeries(t, np.zeros((3, 3)), np.zeros((3, 3)))
        )
        writer.write_dict(DEFAULT_TOPICS["intent"], "std_msgs/msg/String", 0, {"data": "rest"})
        writer._writer.add_message(
            writer._channel(DEFAULT_TOPICS["intent"], "std_msgs/msg/String"), 2, b"\x00\x11\x00\x00\x05\x00\x00\x00rest\x00", 2, 1
        )
        writer.finish()
    with pytest.raises(
        TrialFormatError,
        match=r"labels.mcap: /intent/truth: message 1 \(log time 2 ns\): expected a CDR "
        r"encapsulation header 00 00 or 00 01, got 00 11 00 00",
    ):
        read_trial(path, required=("wrench",))


@pytest.mark.parametrize(
    "payload, accepted",
    [
        (b"\x00\x01\x00\x00\x05\x00\x00\x00rest\x00", True),
        (b"\x00\x01\x00\x00\x05\x00\x00\x00rest\x00\x00\x00\x00", True),  # padded to 4 bytes, as DDS does
        (b"\x00\x00\x00\x00\x00\x00\x00\x05rest\x00", True),  # big-endian CDR
        (b"\x00\x01\x00\x00\x05\x00\x00\x00rest\x01", False),  # no terminating NUL
        (b"\x00\x01\x00\x00\x05\x00\x00\x00rest\x00\x00\x07\x00", False),  # padding that is not zero
        (b"\x00\x01\x00\x00\x04\x00\x00\x00rest\x00", False),  # length one short: "res" and two bytes more
        (b"\x00\x01\x00\x00\x01\x00\x00\x00rest\x00", False),
    ],
)
def test_string_payloads_must_be_one_nul_terminated_string(tmp_path, payload, accepted):
    path = tmp_path / "labels.mcap"
    t = np.arange(3, dtype=np.int64)
    with open(path, "wb") as f:
        writer = TrialWriter(f, dict(DEFAULT_TOPICS))
        writer.write_metadata("trial", {"trial_id": "x"})
        mcap_writer._write_stamped(
            writer, DEFAULT_TOPICS["wrench"], "geometry_msgs/msg/WrenchStamped", WrenchSeries(t, np.zeros((3, 3)), np.zeros((3, 3)))
        )
        writer.write_dict(DEFAULT_TOPICS["intent"], "std_msgs/msg/String", 0, {"data": "rest"})
        writer._writer.add_message(writer._channel(DEFAULT_TOPICS["intent"], "std_msgs/msg/String"), 2, payload, 2, 1)
        writer.finish()
    if accepted:
        assert read_trial(path, required=("wrench",)).intent.values == ("rest", "rest")
    else:
        with pytest.raises(
            TrialFormatError,
            match=r"/intent/truth: message 1 \(log time 2 ns\): expected one NUL-terminated "
            r"string filling the payload",
        ):
            read_trial(path, required=("wrench",))
