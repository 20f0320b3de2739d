"""Windows only inside constant, labelled stretches; the split is per trial, stratified and seeded."""

from __future__ import annotations

import numpy as np
import polars as pl

from pipeline.core.config import SegmentConfig
from pipeline.io.segment import assign_group_split, assign_split, segment


def _frames(trial_id, intents, modes=None, start=0.0):
    n = len(intents)
    return pl.DataFrame(
        {
            "trial_id": [trial_id] * n,
            "tick": np.arange(n, dtype=np.int32),
            "intent": intents,
            "mode": modes or ["impedance"] * n,
            "ty": start + np.arange(n, dtype=float),
            "tz": np.zeros(n),
            "fx": -np.arange(n, dtype=float),
        }
    )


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
    frames = pl.concat(
        [_frames(f"{intent[:3]}{i:02d}", [intent] * 30, start=100 * i) for intent in ("rotation", "translation") for i in range(9)]
    )
    cfg = SegmentConfig(window=10, stride=10, test_fraction=1 / 3, seed=7)
    seq = segment(frames, cfg)
    per_trial = seq.group_by("trial_id").agg(pl.col("split").n_unique().alias("n"), pl.col("split").first(), pl.col("intent").first())
    assert (per_trial["n"] == 1).all(), "windows of one trial must not land on both sides"
    counts = per_trial.group_by("intent", "split").len().sort("intent", "split")
    assert counts["len"].to_list() == [3, 6, 3, 6]
    assert segment(frames, cfg).equals(seq)
    other = segment(frames, SegmentConfig(window=10, stride=10, test_fraction=1 / 3, seed=8))
    assert not other["split"].equals(seq["split"])


def test_group_split_keeps_groups_whole_and_hits_the_target():
    # Stratum "a": 12 trials in groups of 5, 3, 2, 1, 1 → target round(12/3) = 4 test trials.
    sizes = {"g1": 5, "g2": 3, "g3": 2, "g4": 1, "g5": 1}
    trial_ids = [f"{g}_{i}" for g, n in sizes.items() for i in range(n)]
    units = pl.DataFrame({"trial_id": trial_ids, "group": [t.split("_")[0] for t in trial_ids], "stratum": ["a"] * len(trial_ids)})
    for seed in range(20):
        split = assign_group_split(units, 1 / 3, seed)
        sides = {g: {split[t] for t in trial_ids if t.startswith(g + "_")} for g in sizes}
        assert all(len(s) == 1 for s in sides.values()), "a group must not land on both sides"
        assert sum(v == "test" for v in split.values()) <= 4 and "train" in split.values() and "test" in split.values()
        assert assign_group_split(units, 1 / 3, seed) == split
    # A split per trial (the old rule) would break groups for most seeds.
    broken = sum(
        any(len({assign_split(units, 1 / 3, seed)[t] for t in trial_ids if t.startswith(g + "_")}) > 1 for g in sizes) for seed in range(20)
    )
    assert broken > 10
    # Singletons only: exactly the target, as assign_split does.
    singles = pl.DataFrame({"trial_id": [f"t{i}" for i in range(9)], "group": [f"t{i}" for i in range(9)], "stratum": ["a"] * 9})
    assert sum(v == "test" for v in assign_group_split(singles, 1 / 3, 3).values()) == 3
