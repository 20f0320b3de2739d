"""Windows only inside constant, labelled stretches; the split is per trial, stratified and seeded."""

from __future__ import annotations

import numpy as np
import polars as pl

from pipeline.config import SegmentConfig
from pipeline.segment import segment


def _frames(trial_id, intents, modes=None, start=0.0):
    n = len(intents)
    return pl.DataFrame({
        "trial_id": [trial_id] * n, "tick": np.arange(n, dtype=np.int32),
        "intent": intents, "mode": modes or ["impedance"] * n,
        "ty": start + np.arange(n, dtype=float), "tz": np.zeros(n), "fx": -np.arange(n, dtype=float)})


def test_windows_lie_inside_constant_labelled_runs():
    intents = ["rest"] * 5 + ["rotation"] * 12 + ["translation"] * 7 + ["rest"] * 3 + ["rotation"] * 4
    seq = segment(_frames("a", intents), SegmentConfig(window=4, stride=2, seed=1))
    starts = seq.filter(pl.col("k") == 0)
    # rotation run: ticks 5..16 → starts 5, 7, 9, 11, 13; translation 17..23 → 17, 19; last run 27..30 → 27.
    assert starts["ty"].to_list() == [5, 7, 9, 11, 13, 17, 19, 27]
    assert starts["intent"].to_list() == ["rotation"] * 5 + ["translation"] * 2 + ["rotation"]
    assert seq.filter(pl.col("seq_id") == 1)["ty"].to_list() == [7, 8, 9, 10]
    assert seq.columns == ["seq_id", "trial_id", "condition", "intent", "split", "k", "ty", "tz", "fx"]


def test_mode_change_cuts_a_run():
    intents = ["rotation"] * 10
    modes = ["rotation"] * 5 + ["translation"] * 5
    seq = segment(_frames("a", intents, modes), SegmentConfig(window=4, stride=1, seed=1))
    assert seq.filter(pl.col("k") == 0)["ty"].to_list() == [0, 1, 5, 6]
    assert seq.filter(pl.col("k") == 0)["condition"].to_list() == ["rotation"] * 2 + ["translation"] * 2


def test_split_is_per_trial_stratified_and_deterministic():
    frames = pl.concat([_frames(f"{intent[:3]}{i:02d}", [intent] * 30, start=100 * i)
                        for intent in ("rotation", "translation") for i in range(9)])
    cfg = SegmentConfig(window=10, stride=10, test_fraction=1 / 3, seed=7)
    seq = segment(frames, cfg)
    per_trial = seq.group_by("trial_id").agg(pl.col("split").n_unique().alias("n"), pl.col("split").first(), pl.col("intent").first())
    assert (per_trial["n"] == 1).all(), "windows of one trial must not land on both sides"
    counts = per_trial.group_by("intent", "split").len().sort("intent", "split")
    assert counts["len"].to_list() == [3, 6, 3, 6]
    assert segment(frames, cfg).equals(seq)
    other = segment(frames, SegmentConfig(window=10, stride=10, test_fraction=1 / 3, seed=8))
    assert not other["split"].equals(seq["split"])
