"""Bad input through the CLI: one line naming the file and the problem, exit code 2, no output left."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from mcap.writer import CompressionType

from conftest import make_trial
from pipeline.mcap_trial import TrialWriter, write_trial
from pipeline.trial import DEFAULT_TOPICS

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
    result = _pipeline("import-jahmm", "--dataset", "x", "--dataset-config", cfg, "--segment-config", "{}",
                       "--seed", 1, "--output", out)
    assert result.returncode == 2
    assert result.stderr.strip() == f"error: {tra}: line 2: expected 3 values per observation"
    assert not out.exists()


def test_bad_json_config_names_the_argument(tmp_path):
    result = _pipeline("ingest", "--dataset", "x", "--dataset-config", "{max_gap", "--inputs", "a", "--output", tmp_path / "o")
    assert result.returncode == 2 and "--dataset-config: expected JSON" in result.stderr
