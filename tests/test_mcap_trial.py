"""The MCAP trial contract: round trip, schemas, refusal of incomplete messages, damaged files."""

from __future__ import annotations

import io

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap_ros2.decoder import DecoderFactory

from conftest import make_trial
from pipeline.errors import TrialFormatError
from pipeline.mcap_trial import TrialWriter, read_trial, write_trial
from pipeline.trial import DEFAULT_TOPICS, JointSeries, LabelSeries, PoseSeries, WrenchSeries


def _random_trial(rng, n=500):
    t = np.cumsum(rng.integers(5_000_000, 15_000_000, size=n)).astype(np.int64)
    trial = make_trial(t, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
                       intents=(("rest", 0), ("rotation", int(t[n // 5])), ("rest", int(t[4 * n // 5]))),
                       predicted={"": LabelSeries(np.array([t[3]]), ("rotation",)),
                                  "hmm2": LabelSeries(np.array([t[5], t[9]]), ("translation", "rotation"))})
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
    with pytest.raises(TrialFormatError, match="/robot/wrench: required topic missing"):
        read_trial(tmp_path / "a.mcap")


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

    from pipeline.mcap_trial import MSGDEFS, encode_joint_states

    encode = serialize_dynamic("sensor_msgs/msg/JointState", MSGDEFS["sensor_msgs/msg/JointState"])["sensor_msgs/msg/JointState"]
    t = np.array([0, 1_500_000_000, 7_000_000_123])
    position = rng.normal(size=(3, len(names)))
    ours = encode_joint_states(t, names, position)
    for i in range(3):
        stamp = {"sec": int(t[i] // 10**9), "nanosec": int(t[i] % 10**9)}
        reference = encode({"header": {"stamp": stamp, "frame_id": ""}, "name": list(names),
                            "position": position[i].tolist(), "velocity": [], "effort": []})
        assert ours[i].tobytes() == bytes(reference)
