"""Importers of the 2016 KUKA recordings: synthetic files for the rules, the real files for the shapes."""

from __future__ import annotations

import json
import logging

import numpy as np
import polars as pl
import pyarrow.parquet as pq
import pytest

from pipeline.core.config import DatasetConfig, SegmentConfig
from pipeline.core.errors import TrialFormatError
from pipeline.io.ingest import run as ingest
from pipeline.io.kuka2016 import overlap_groups, parse_datarecord, parse_jahmm, run_datarecord, run_jahmm
from pipeline.io.mcap_trial import read_trial
from pipeline.io.segment import assign_split

KUKA = {
    "max_gap_ms": 600,
    "calibration": {"offsets": {"fx": -3.6, "fy": 3.0, "fz": -14.5}, "ty_correction": "running2hmms"},
    "sequences": {"rotation": "dataTrainRot.txt", "translation": "dataTrainTra.txt"},
}


def _row(t_ms, fx=1.0, j7=0.2, hmm=0, sf=1):
    values = [t_ms, 480.0, 324.0, 624.0, -2.69, 0.0, 3.13, fx, -3.9, 25.0, -1.1, -0.55, -0.19, j7, 0.59, hmm, sf]
    return " ".join(repr(float(v)) if i not in (0, 15, 16) else str(int(v)) for i, v in enumerate(values))


def test_datarecord_keeps_complete_rows_and_reports_bad_lines(tmp_path, caplog):
    lines = [_row(1000 + 40 * i, fx=float(i), hmm=i // 5 % 2) for i in range(20)]
    lines.insert(7, "1467 480.2 oops")
    lines.append(_row(1800)[:25])  # truncated last line, no newline
    path = tmp_path / "DataRecord.txt"
    path.write_text("\n".join(lines))
    with caplog.at_level(logging.WARNING):
        record = parse_datarecord(path)
    assert record.values.shape == (20, 17)
    assert [n for n, _ in record.skipped] == [8, 22]
    assert "line 22: expected 17 columns, got" in caplog.text
    out = tmp_path / "datarecord.mcap"
    trial = run_datarecord(path, out, DatasetConfig.from_dict("kuka2016", KUKA))
    back = read_trial(out)
    assert back.metadata["recorded"] == "real" and back.metadata["intent_labels"] == "none"
    assert back.metadata["skipped_lines"] == "8,22"
    np.testing.assert_array_equal(back.wrench.force[:, 0], np.arange(20.0))
    assert back.predicted["hmm2"].values == ("translation", "rotation", "translation", "rotation")
    assert back.predicted["switchfunc"].values == ("rotation",)
    assert back.intent is None and back.mode is None and trial.joints.names == ("J1", "J7")


def test_datarecord_time_going_back_is_refused_naming_the_line(tmp_path):
    lines = [_row(1000 + 40 * i) for i in range(10)]
    lines.insert(3, "  ")  # a blank line: line numbers are the file's, not row indices
    lines[6] = _row(1000)  # line 7 goes back to the first time
    path = tmp_path / "DataRecord.txt"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(TrialFormatError) as err:
        parse_datarecord(path)
    assert "line 7, column 1 (time_ms)" in str(err.value) and "got 1000 after 1160 (line 6)" in str(err.value)


def test_datarecord_without_rows_is_an_error(tmp_path):
    path = tmp_path / "DataRecord.txt"
    path.write_text("not a log\n")
    with pytest.raises(TrialFormatError, match="found none"):
        parse_datarecord(path)


def test_jahmm_parser_accepts_real_quirks(tmp_path):
    path = tmp_path / "seq.txt"
    path.write_text("[1 2 3]; [4 5 6]; \n\n[7 8 9]; [1e-3 -2 3.5]; \n")
    seqs = parse_jahmm(path, 3)
    assert len(seqs) == 2 and seqs[1][1].tolist() == [0.001, -2.0, 3.5]


def test_real_datarecord_becomes_about_7990_ticks(kuka2016_dir, tmp_path, caplog):
    cfg = DatasetConfig.from_dict("kuka2016", {**KUKA, "path": str(kuka2016_dir)})
    with caplog.at_level(logging.WARNING):
        trial = run_datarecord(kuka2016_dir / "DataRecord.txt", tmp_path / "dr.mcap", cfg)
    assert "line 8011" in caplog.text and trial.metadata["skipped_lines"] == "8011"
    assert len(trial.wrench) == 8010
    frames = ingest([tmp_path / "dr.mcap"], tmp_path / "frames.parquet", cfg)
    assert 7980 <= frames.height <= 8000
    assert 318 <= frames["t_s"].max() <= 321
    # Calibrated forces at rest scatter around zero; the online columns are carried along.
    assert abs(frames["fx"].median()) < 3 and set(frames["predicted_hmm2"].unique()) == {"rotation", "translation"}
    assert (frames["mode"].cast(pl.String) == "unknown").all() and (frames["intent"].cast(pl.String) == "unknown").all()


def test_real_jahmm_files_give_240_sequences(kuka2016_dir, tmp_path):
    cfg = DatasetConfig.from_dict("kuka2016", {**KUKA, "path": str(kuka2016_dir)})
    seq = run_jahmm(cfg, SegmentConfig(seed=2016), tmp_path / "seq.parquet")
    assert seq["seq_id"].n_unique() == 240 and seq.height == 240 * 25
    assert seq.columns[-3:] == ["ty", "tz", "fx"]
    counts = seq.group_by("intent", "split").agg(pl.col("seq_id").n_unique().alias("n")).sort("intent", "split")
    assert counts["n"].to_list() == [40, 80, 40, 80]
    run_jahmm(cfg, SegmentConfig(seed=2016), tmp_path / "seq2.parquet")
    assert (tmp_path / "seq.parquet").read_bytes() == (tmp_path / "seq2.parquet").read_bytes()
    # The lines overlap (windows shifted by 5 ticks): grouped, no test line shares an observation
    # with a training line. The per-line split had 28 rotation and 30 translation test lines that did.
    metadata = pq.read_schema(tmp_path / "seq.parquet").metadata
    assert json.loads(metadata[b"split_groups"]) == {"rotation": 57, "translation": 49}
    assert b"57 rotation, 49 translation groups" in metadata[b"split_rule"]
    assert _test_lines_sharing_with_training(seq) == {"rotation": 0, "translation": 0}


def test_given_test_split_is_used(kuka2016_dir, tmp_path):
    test_rot = tmp_path / "testRot.txt"
    test_rot.write_text((kuka2016_dir / "dataTrainRot.txt").read_text().splitlines()[0] + "\n")
    test_tra = tmp_path / "testTra.txt"
    test_tra.write_text((kuka2016_dir / "dataTrainTra.txt").read_text().splitlines()[0] + "\n")
    cfg = DatasetConfig.from_dict(
        "kuka2016", {**KUKA, "path": str(kuka2016_dir), "test_sequences": {"rotation": str(test_rot), "translation": str(test_tra)}}
    )
    seq = run_jahmm(cfg, SegmentConfig(seed=2016), tmp_path / "seq.parquet")
    per_split = seq.group_by("split").agg(pl.col("seq_id").n_unique().alias("n")).sort("split")
    assert per_split["n"].to_list() == [2, 240]


def _test_lines_sharing_with_training(seq: pl.DataFrame) -> dict[str, int]:
    """Per intent, test sequences with an observation vector identical to one of a training sequence."""
    out = {}
    for intent in ("rotation", "translation"):
        rows = seq.filter(pl.col("intent") == intent)
        vectors = {
            split: set(map(tuple, rows.filter(pl.col("split") == split).select("ty", "tz", "fx").rows())) for split in ("train", "test")
        }
        test = rows.filter(pl.col("split") == "test")
        out[intent] = sum(
            bool(set(map(tuple, group.select("ty", "tz", "fx").rows())) & vectors["train"]) for _, group in test.group_by("seq_id")
        )
    return out


def _write_overlapping_lines(path, rng, n_recordings=6, shifts=(0, 5, 10), duplicate=True):
    """Jahmm lines cut from longer recordings at shifts of 5 ticks, as the 2016 files are."""
    lines, recording_of = [], []
    for r in range(n_recordings):
        recording = np.round(rng.normal(size=(25 + max(shifts), 3)), 6)
        for shift in shifts:
            window = recording[shift : shift + 25]
            lines.append("".join(f"[{a:.6f} {b:.6f} {c:.6f}]; " for a, b, c in window))
            recording_of.append(r)
    if duplicate:
        lines.append(lines[0])
        recording_of.append(0)
    path.write_text("\n".join(lines) + "\n")
    return recording_of


def test_overlap_groups_follow_the_recordings(tmp_path, rng):
    recording_of = _write_overlapping_lines(tmp_path / "rot.txt", rng)
    groups = overlap_groups(parse_jahmm(tmp_path / "rot.txt", 3))
    assert groups.tolist() == recording_of
    # A chain joins: line 0 and line 2 (shift 10 apart) share 15 ticks; 0 and a shift-25 line none.
    chain = np.arange(80 * 3, dtype=float).reshape(80, 3)
    assert overlap_groups([chain[0:25], chain[20:45], chain[40:65], chain[55:80] + 0.5]).tolist() == [0, 0, 0, 1]


def test_split_over_overlap_groups_cannot_leak(tmp_path, rng, seed):
    recording_rot = _write_overlapping_lines(tmp_path / "rot.txt", rng)
    recording_tra = _write_overlapping_lines(tmp_path / "tra.txt", rng, duplicate=False)
    cfg = DatasetConfig.from_dict(
        "kuka2016", {**KUKA, "path": str(tmp_path), "sequences": {"rotation": "rot.txt", "translation": "tra.txt"}}
    )
    seq = run_jahmm(cfg, SegmentConfig(seed=seed), tmp_path / "seq.parquet")
    assert _test_lines_sharing_with_training(seq) == {"rotation": 0, "translation": 0}
    firsts = seq.filter(pl.col("k") == 0)
    counts = firsts.group_by("intent", "split").len().sort("intent", "split")["len"].to_list()
    assert counts == [6, 13, 6, 12]  # round(19/3) = 6 and round(18/3) = 6 lines in test, whole groups
    for intent, recording in (("rotation", recording_rot), ("translation", recording_tra)):
        sides = firsts.filter(pl.col("intent") == intent).sort("seq_id")["split"].to_list()
        assert all(len({s for s, r in zip(sides, recording) if r == g}) == 1 for g in set(recording))
    metadata = pq.read_schema(tmp_path / "seq.parquet").metadata
    assert json.loads(metadata[b"split_groups"]) == {"rotation": 6, "translation": 6}
    # The old rule, a seeded split per line, puts windows of one recording on both sides.
    old = assign_split(firsts.select("trial_id", pl.col("intent").alias("stratum")), 1 / 3, seed)
    leaky = seq.with_columns(pl.col("trial_id").replace_strict(old, return_dtype=pl.String).alias("split"))
    assert sum(_test_lines_sharing_with_training(leaky).values()) > 0


def test_a_jahmm_line_of_another_length_is_refused_by_line(tmp_path):
    from pipeline.core.errors import TrialFormatError
    from pipeline.io.kuka2016 import parse_jahmm

    path = tmp_path / "ragged.txt"
    path.write_text("\n[1 2 3]; [1 2 3]; [1 2 3]; \n[1 2 3]; [1 2 3]; \n")
    with pytest.raises(
        TrialFormatError,
        match=r"ragged.txt: line 3: expected 3 observations as on the file's first "
        r"sequence line \(line 2\), got 2",
    ):
        parse_jahmm(path, 3)
