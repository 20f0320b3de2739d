"""Bad input through the CLI: one line naming the file and the problem, exit code 2, no output left."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
from mcap.writer import CompressionType

from conftest import make_trial
from pipeline.io.mcap_writer import TrialWriter, _write_stamped, write_trial
from pipeline.core.trial import DEFAULT_TOPICS, LabelSeries, PoseSeries, WrenchSeries

MS = 1_000_000
DATASET = json.dumps({"max_gap_ms": 200})


def _good(path, compression=CompressionType.ZSTD, **kw):
    t = kw.pop("t", np.arange(0, 1000, 10) * MS)
    write_trial(path, make_trial(t, **kw), compression=compression)


def _flip_in_chunk(src, dst):
    data = bytearray(src.read_bytes())
    at = data.find(np.float64(7.25).tobytes())
    assert at > 0
    data[at + 6] ^= 0x10
    dst.write_bytes(bytes(data))


def _footer(data):
    return len(data) - 8 - 29


def _summary_start(data):
    return int.from_bytes(data[_footer(data) + 9 : _footer(data) + 17], "little")


def _zero_data_crc(data):
    """Like a file written without a data section CRC (DataEnd holds 0): the checks behind it are reached."""
    start = _summary_start(data)
    data[start - 4 : start] = bytes(4)


def _rewrite(src, dst, change, data_crc=True):
    data = bytearray(src.read_bytes())
    change(data)
    if not data_crc:
        _zero_data_crc(data)
    dst.write_bytes(bytes(data))


def _wrong_type(path):
    with open(path, "wb") as f:
        writer = TrialWriter(f, dict(DEFAULT_TOPICS))
        writer.write_metadata("trial", {"trial_id": "x"})
        writer.write_dict(DEFAULT_TOPICS["wrench"], "std_msgs/msg/String", 0, {"data": "12 N"})
        writer.finish()


def _make(case, tmp_path):
    bad = tmp_path / "bad.mcap"
    good = tmp_path / "good.mcap"
    if case == "truncated":
        _good(good)
        bad.write_bytes(good.read_bytes()[: good.stat().st_size * 2 // 3])
    elif case == "crc":
        _good(good, compression=CompressionType.NONE, force=np.full((100, 3), 7.25))
        _flip_in_chunk(good, bad)
    elif case == "chunk_crc":  # a file without a data section CRC: the chunk's own CRC
        _good(good, compression=CompressionType.NONE, force=np.full((100, 3), 7.25))
        _flip_in_chunk(good, bad)
        _rewrite(bad, bad, lambda d: None, data_crc=False)
    elif case == "metadata_key":  # "task" -> "tesk" in the trial record of a file without a data section CRC
        _good(good)
        _rewrite(good, bad, lambda d: d.__setitem__(slice(d.find(b"task"), d.find(b"task") + 4), b"tesk"), data_crc=False)
    elif case == "summary_topic":  # "/intent/truth" -> "/intent/ttuth" in the summary's Channel record
        _good(good)
        _rewrite(good, bad, lambda d: d.__setitem__(d.rfind(b"/intent/truth") + 9, ord("t")))
    elif case == "summary_start":
        _good(good)
        _rewrite(good, bad, lambda d: d.__setitem__(slice(_footer(d) + 9, _footer(d) + 17), (len(d) + 4096).to_bytes(8, "little")))
    elif case == "header_length":
        _good(good)
        _rewrite(good, bad, lambda d: d.__setitem__(slice(9, 17), (2**64 - 16).to_bytes(8, "little")), data_crc=False)
    elif case == "wrench_limit":
        force = np.zeros((100, 3))
        force[50, 1] = 1.15e251
        _good(bad, force=force)
    elif case == "torque_limit":
        torque = np.zeros((100, 3))
        torque[7, 2] = -250.0
        _good(bad, torque=torque)
    elif case == "predicted":
        t = np.arange(0, 1000, 10) * MS
        _good(bad, predicted={"hmm2": LabelSeries(t[[0, 40]], ("rotation", "roCation"))})
    elif case == "metadata_task":
        _good(bad, metadata={"task": "ROTATIOM"})
    elif case == "joint_positions":  # message 30 of /robot/joint_states names two joints and holds no position
        t = np.arange(0, 1000, 10) * MS
        trial = make_trial(t)
        with open(bad, "wb") as f:
            writer = TrialWriter(f, dict(DEFAULT_TOPICS))
            writer.write_metadata("trial", dict(trial.metadata))
            _write_stamped(writer, DEFAULT_TOPICS["wrench"], "geometry_msgs/msg/WrenchStamped", trial.wrench)
            _write_stamped(writer, DEFAULT_TOPICS["pose"], "geometry_msgs/msg/PoseStamped", trial.pose)
            for i, ti in enumerate(t.tolist()):
                stamp = {"sec": ti // 10**9, "nanosec": ti % 10**9}
                writer.write_dict(
                    DEFAULT_TOPICS["joints"],
                    "sensor_msgs/msg/JointState",
                    ti,
                    {
                        "header": {"stamp": stamp, "frame_id": ""},
                        "name": ["J1", "J7"],
                        "position": [] if i == 30 else [0.1, 0.2],
                        "velocity": [],
                        "effort": [],
                    },
                    i,
                )
            writer.finish()
    elif case in ("human_wrench", "object_pose"):  # the auxiliary topics the Rerun recordings draw
        t = np.arange(0, 1000, 10) * MS
        trial = make_trial(t)
        if case == "human_wrench":
            force = np.zeros((100, 3))
            force[12, 0] = np.inf
            trial = dataclasses.replace(trial, human_wrench=WrenchSeries(t, force, np.zeros((100, 3))))
        else:
            position = np.zeros((100, 3))
            position[33, 2] = 3e8
            trial = dataclasses.replace(trial, object_pose=PoseSeries(t, position, np.tile([0.0, 0.0, 0.0, 1.0], (100, 1))))
        write_trial(bad, trial)
    elif case == "empty":
        bad.write_bytes(b"")
    elif case == "not_mcap":
        bad.write_text("time fx fy fz\n0 1 2 3\n")
    elif case == "missing_topic":
        with open(bad, "wb") as f:
            writer = TrialWriter(f, dict(DEFAULT_TOPICS))
            writer.write_metadata("trial", {"trial_id": "x"})
            writer.finish()
    elif case == "wrong_type":
        _wrong_type(bad)
    elif case == "nan":
        force = np.zeros((100, 3))
        force[50, 1] = np.nan
        _good(bad, force=force)
    elif case == "backwards":
        t = np.arange(0, 1000, 10) * MS
        t[60] = t[58]
        _good(bad, t=t)
    elif case == "gap":
        t = np.arange(0, 1000, 10) * MS
        t[40:] += 500 * MS
        _good(bad, t=t)
    return bad


CASES = {
    "truncated": "truncated MCAP",
    "crc": "incorrect data section CRC",
    "chunk_crc": "uncompressed_crc: crc validation failed",
    "metadata_key": "metadata tesk: not a contract key, and 'task' is missing: a damaged key?",
    "summary_topic": "footer summary_crc: incorrect summary CRC",
    "summary_start": "points beyond the end of the file",
    "header_length": "Header record at byte 8 length: 18446744073709551600 bytes run past the end of the data section",
    "wrench_limit": "/robot/wrench force: |F| = 1.15e+251 N at message 50 (t=500000000 ns) exceeds max_force_n=500 (x=0, y=1.15e+251, z=0)",
    "torque_limit": "/robot/wrench torque: |T| = 250 N·m at message 7 (t=70000000 ns) exceeds max_torque_nm=100",
    "predicted": "/intent/predicted/hmm2: expected one of ['impedance', 'rotation', 'translation'], got 'roCation' at message 1",
    "metadata_task": "metadata task: expected one of ['ROTATION', 'TRANSLATION', 'COMBINED', 'free'] (or empty), got 'ROTATIOM'",
    "joint_positions": "/robot/joint_states: message 30 (log time 300000000 ns): 0 positions for the 2 names ['J1', 'J7']",
    "human_wrench": "/human/wrench force.x: expected finite values, got inf at message 12",
    "object_pose": "/object/pose position: |p| = 3e+08 m at message 33",
    "empty": "got an empty file",
    "not_mcap": "expected an MCAP file",
    "missing_topic": "/robot/wrench: required topic missing",
    "wrong_type": "/robot/wrench: expected message type geometry_msgs/msg/WrenchStamped, got std_msgs/msg/String",
    "nan": "force.y: expected finite values, got nan",
    "backwards": "time goes backwards",
    "gap": "exceeds max_gap_ms=200",
}


def _pipeline(*args):
    return subprocess.run([sys.executable, "-m", "pipeline", *map(str, args)], capture_output=True, text=True)


@pytest.mark.parametrize("case", sorted(CASES))
def test_ingest_refuses(case, tmp_path):
    bad = _make(case, tmp_path)
    out = tmp_path / "out" / "frames.parquet"
    result = _pipeline("ingest", "--dataset", "test", "--dataset-config", DATASET, "--inputs", bad, "--output", out)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert str(bad) in lines[0] and CASES[case] in lines[0], lines[0]
    assert not out.exists()
    assert not out.parent.exists() or not any(out.parent.iterdir()), "no partial output may be left"


def test_malformed_jahmm_line_is_refused(tmp_path):
    rot, tra = tmp_path / "rot.txt", tmp_path / "tra.txt"
    good = "; ".join("[1.0 2.0 3.0]" for _ in range(25)) + "; \n"
    rot.write_text(good * 3)
    tra.write_text(good + good.replace("[1.0 2.0 3.0]; [1.0", "[1.0 2.0]; [1.0", 1) + good)
    cfg = json.dumps({"path": str(tmp_path), "sequences": {"rotation": "rot.txt", "translation": "tra.txt"}})
    out = tmp_path / "seq.parquet"
    result = _pipeline("import-jahmm", "--dataset", "x", "--dataset-config", cfg, "--segment-config", "{}", "--seed", 1, "--output", out)
    assert result.returncode == 2
    assert result.stderr.strip() == f"error: {tra}: line 2: expected 3 values per observation"
    assert not out.exists()


def test_bad_json_config_names_the_argument(tmp_path):
    result = _pipeline("ingest", "--dataset", "x", "--dataset-config", "{max_gap", "--inputs", "a", "--output", tmp_path / "o")
    assert result.returncode == 2 and "--dataset-config: expected JSON" in result.stderr
