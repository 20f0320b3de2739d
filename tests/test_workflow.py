"""The Snakemake workflow end to end on a small config, in a temporary copy of the project."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import polars as pl
import pytest
import yaml

from conftest import ROOT, make_trial
from pipeline.mcap_trial import write_trial

MS = 1_000_000


def _project(tmp_path: Path) -> Path:
    work = tmp_path / "project"
    work.mkdir()
    shutil.copy(ROOT / "Snakefile", work)
    shutil.copytree(ROOT / "workflow", work / "workflow")
    return work


def _snakemake(work: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "snakemake", *args], cwd=work, capture_output=True, text=True)


def _demo_trials(work: Path, n_trials: int = 4):
    t = np.arange(0, 8000, 10) * MS
    for i in range(n_trials):
        intent = ("rotation", "translation")[i % 2]
        trial = make_trial(t, np.full((len(t), 3), float(i)), trial_id=f"demo{i}",
                           intents=(("rest", 0), (intent, 1000 * MS), ("rest", 7000 * MS)))
        write_trial(work / "raw" / "demo" / f"demo{i}.mcap", trial)


@pytest.mark.slow
def test_small_workflow_runs_then_has_nothing_to_do(tmp_path):
    work = _project(tmp_path)
    _demo_trials(work)
    (work / "small.yaml").write_text(yaml.safe_dump({"datasets": {"demo": {"max_gap_ms": 200}}}))
    first = _snakemake(work, "--cores", "2", "--configfile", "small.yaml")
    assert first.returncode == 0, first.stderr[-3000:]
    assert "kuka2016: skipped (folder ../shared/data/kuka2016 not found)" in first.stderr
    frames = pl.read_parquet(work / "processed/demo/frames.parquet")
    assert frames.height == 4 * 200 and frames["trial_id"].n_unique() == 4
    seq = pl.read_parquet(work / "processed/demo/sequences.parquet")
    # 6 s of labelled motion per trial → 6 windows of 25 ticks each.
    assert seq["seq_id"].n_unique() == 4 * 6
    assert set(seq["split"]) == {"train", "test"}
    second = _snakemake(work, "--cores", "2", "--configfile", "small.yaml")
    assert second.returncode == 0 and "Nothing to be done" in second.stderr


def test_bad_config_value_names_the_key(tmp_path):
    work = _project(tmp_path)
    (work / "bad.yaml").write_text(yaml.safe_dump({"segment": {"window": 1, "features": ["ty"], "stride": 1, "test_fraction": 0.3}}))
    result = _snakemake(work, "--dry-run", "--configfile", "bad.yaml")
    assert result.returncode != 0
    assert "error: config: segment.window: 1 is less than the minimum of 2" in result.stderr


def test_lint_is_clean():
    result = _snakemake(ROOT, "--lint")
    assert result.returncode == 0, result.stdout + result.stderr
