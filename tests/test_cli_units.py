"""Verbs that do several units of work in one process (one job per method or per grid column).

Each unit must give exactly the bytes it gives when run alone, a failing unit must take the
units already written with it, and mismatched lists are refused in one line.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import polars as pl

from conftest import make_trial
from pipeline.io.mcap_writer import write_trial
from pipeline.report.recording_readback import content_digest

DATASET = json.dumps({"max_gap_ms": 1000})


def _pipeline(*args):
    return subprocess.run([sys.executable, "-m", "pipeline", *map(str, args)], capture_output=True, text=True)


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _trial_dir(folder: Path, seed: int, n_trials: int = 2) -> Path:
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True)
    for i in range(n_trials):
        t = np.cumsum(rng.integers(8_000_000, 12_000_000, size=300)).astype(np.int64)
        trial = make_trial(
            t,
            rng.normal(size=(300, 3)),
            rng.normal(size=(300, 3)),
            trial_id=f"{folder.name}_{i}",
            intents=(("rest", 0), ("rotation", int(t[50])), ("rest", int(t[250]))),
        )
        write_trial(folder / f"{folder.name}_{i}.mcap", trial)
    return folder


def test_ingest_of_several_folders_equals_one_call_each(tmp_path):
    a, b = _trial_dir(tmp_path / "a", 1), _trial_dir(tmp_path / "b", 2)
    together = [tmp_path / "together" / "a.parquet", tmp_path / "together" / "b.parquet"]
    result = _pipeline("ingest", "--dataset", "t", "--dataset-config", DATASET, "--input-dir", a, b, "--output", *together)
    assert result.returncode == 0, result.stderr
    for folder, joint in zip((a, b), together):
        alone = tmp_path / "alone" / f"{folder.name}.parquet"
        result = _pipeline("ingest", "--dataset", "t", "--dataset-config", DATASET, "--input-dir", folder, "--output", alone)
        assert result.returncode == 0, result.stderr
        assert _digest(alone) == _digest(joint)
    assert pl.read_parquet(together[1])["trial_id"].unique().sort().to_list() == ["b_0", "b_1"]


def test_a_failing_unit_takes_the_units_written_before_it(tmp_path):
    good = _trial_dir(tmp_path / "good", 3)
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "broken.mcap").write_bytes(b"not an mcap file")
    outputs = [tmp_path / "out" / "good.parquet", tmp_path / "out" / "bad.parquet"]
    result = _pipeline("ingest", "--dataset", "t", "--dataset-config", DATASET, "--input-dir", good, bad, "--output", *outputs)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "broken.mcap" in lines[0], result.stderr
    assert not outputs[0].exists() and not outputs[1].exists()


def test_mismatched_lists_are_refused_in_one_line(tmp_path):
    a, b = _trial_dir(tmp_path / "a", 4), _trial_dir(tmp_path / "b", 5)
    out = tmp_path / "one.parquet"
    result = _pipeline("ingest", "--dataset", "t", "--dataset-config", DATASET, "--input-dir", a, b, "--output", out)
    assert result.returncode == 2
    assert result.stderr.strip() == "error: command line: --output: expected one per --input-dir (2), got 1"
    assert not out.exists()
    result = _pipeline("record", "--mcap-dir", a, b, "--frames", out, out, out, "--out-dir", tmp_path / "r1", tmp_path / "r2")
    assert result.returncode == 2
    assert result.stderr.strip() == "error: command line: --frames: expected 1 or 2 values (one per --out-dir), got 3"


def test_record_of_several_sets_equals_one_call_each(tmp_path):
    a, b = _trial_dir(tmp_path / "a", 6), _trial_dir(tmp_path / "b", 7)
    frames = [tmp_path / "a.parquet", tmp_path / "b.parquet"]
    assert _pipeline("ingest", "--dataset", "t", "--dataset-config", DATASET, "--input-dir", a, b, "--output", *frames).returncode == 0
    result = _pipeline("record", "--mcap-dir", a, b, "--frames", *frames, "--out-dir", tmp_path / "ra", tmp_path / "rb")
    assert result.returncode == 0, result.stderr
    alone = _pipeline("record", "--mcap-dir", b, "--frames", frames[1], "--out-dir", tmp_path / "rb_alone")
    assert alone.returncode == 0, alone.stderr
    assert sorted(p.name for p in (tmp_path / "ra").iterdir()) == ["a_0.rrd", "a_1.rrd"]
    # .rrd files carry Rerun's own chunk ids, so compare what they hold, not their bytes.
    for name in ("b_0.rrd", "b_1.rrd"):
        assert content_digest(tmp_path / "rb" / name) == content_digest(tmp_path / "rb_alone" / name)


def test_path_errors_are_one_line(tmp_path):
    a = _trial_dir(tmp_path / "a", 8)
    blocker = tmp_path / "blocker"
    blocker.write_text("a file where a folder is expected")
    result = _pipeline("ingest", "--dataset", "t", "--dataset-config", DATASET, "--input-dir", a, "--output", blocker / "frames.parquet")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert lines == [f"error: {blocker}: expected a folder (for an output file), found a file"], result.stderr
    missing = tmp_path / "no_such_folder"
    result = _pipeline("ingest", "--dataset", "t", "--dataset-config", DATASET, "--input-dir", missing, "--output", tmp_path / "f.parquet")
    assert result.returncode == 2
    assert result.stderr.strip() == f"error: {missing}: --input-dir: expected a folder of *.mcap trials, it does not exist"
    result = _pipeline("record", "--mcap-dir", missing, "--frames", tmp_path / "f.parquet", "--out-dir", tmp_path / "r")
    assert result.returncode == 2
    assert result.stderr.strip() == f"error: {missing}: --mcap-dir: expected a folder of *.mcap trials, it does not exist"
    assert not (tmp_path / "f.parquet").exists() and not (tmp_path / "r").exists()
