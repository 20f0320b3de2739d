"""Importers of the 2016 KUKA recordings: synthetic files for the rules, the real files for the shapes."""

from __future__ import annotations

import logging

import numpy as np
import polars as pl
import pytest

from pipeline.config import DatasetConfig, SegmentConfig
from pipeline.errors import TrialFormatError
from pipeline.ingest import run as ingest
from pipeline.kuka2016 import parse_datarecord, parse_jahmm, run_datarecord, run_jahmm
from pipeline.mcap_trial import read_trial

KUKA = {"max_gap_ms": 600, "calibration": {"offsets": {"fx": -3.6, "fy": 3.0, "fz": -14.5}, "ty_correction": "running2hmms"},
        "sequences": {"rotation": "dataTrainRot.txt", "translation": "dataTrainTra.txt"}}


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


def test_given_test_split_is_used(kuka2016_dir, tmp_path):
    test_rot = tmp_path / "testRot.txt"
    test_rot.write_text((kuka2016_dir / "dataTrainRot.txt").read_text().splitlines()[0] + "\n")
    test_tra = tmp_path / "testTra.txt"
    test_tra.write_text((kuka2016_dir / "dataTrainTra.txt").read_text().splitlines()[0] + "\n")
    cfg = DatasetConfig.from_dict("kuka2016", {**KUKA, "path": str(kuka2016_dir),
                                               "test_sequences": {"rotation": str(test_rot), "translation": str(test_tra)}})
    seq = run_jahmm(cfg, SegmentConfig(seed=2016), tmp_path / "seq.parquet")
    per_split = seq.group_by("split").agg(pl.col("seq_id").n_unique().alias("n")).sort("split")
    assert per_split["n"].to_list() == [2, 240]
