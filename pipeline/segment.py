"""Segment: frames → ``sequences.parquet``, fixed-length labelled windows (DESIGN.md stage 4).

Layout: long format, one row per (sequence, position k), columns
``seq_id, trial_id, condition, intent, split, k`` and one float64 column per feature, in the
configured order. Key-value metadata: ``features`` (JSON list) and ``window`` (L).

A window is cut only where intent and robot mode are constant over all L ticks and the
intent is not ``rest``; windows start every ``stride`` ticks within such a run. The
train/test split is drawn per trial (never per window), stratified by (condition, intents
of the trial), deterministic from the seed.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import polars as pl

from .config import SegmentConfig
from .errors import TrialFormatError
from .fileio import read_parquet, sha256_file, write_parquet

SEQUENCE_COLUMNS = ("seq_id", "trial_id", "condition", "intent", "split", "k")
LABELLED_INTENTS = ("rotation", "translation")


def stable_rng(seed: int, *keys: str) -> np.random.Generator:
    """A generator drawn from the seed and string keys (never Python's salted ``hash``)."""
    words = [int.from_bytes(hashlib.sha256(k.encode()).digest()[:4], "little") for k in keys]
    return np.random.default_rng(np.random.SeedSequence([seed, *words]))


def windows(frames: pl.DataFrame, cfg: SegmentConfig) -> pl.DataFrame:
    """Cut every window of length L (no split yet): columns of the contract except ``split``."""
    L, stride = cfg.window, cfg.stride
    pieces = []
    for (trial_id,), trial in frames.sort("trial_id", "tick", maintain_order=True).group_by("trial_id", maintain_order=True):
        intent = trial["intent"].cast(pl.String).to_numpy()
        mode = trial["mode"].cast(pl.String).to_numpy()
        values = trial.select(cfg.features).to_numpy()
        # Runs of constant (intent, mode): a window must lie inside one run.
        change = np.r_[True, (intent[1:] != intent[:-1]) | (mode[1:] != mode[:-1])]
        run_start = np.flatnonzero(change)
        run_end = np.r_[run_start[1:], len(intent)]
        for a, b in zip(run_start, run_end):
            if intent[a] not in LABELLED_INTENTS or b - a < L:
                continue
            for s in range(a, b - L + 1, stride):
                pieces.append((trial_id, mode[a], intent[a], values[s:s + L]))
    if not pieces:
        return pl.DataFrame(schema={"trial_id": pl.String, "condition": pl.String, "intent": pl.String,
                                    "seq_id": pl.Int64, "k": pl.Int32, **{f: pl.Float64 for f in cfg.features}})
    block = np.concatenate([p[3] for p in pieces])
    n = len(pieces)
    return pl.DataFrame({
        "seq_id": np.repeat(np.arange(n, dtype=np.int64), L),
        "trial_id": np.repeat([p[0] for p in pieces], L),
        "condition": np.repeat([p[1] for p in pieces], L),
        "intent": np.repeat([p[2] for p in pieces], L),
        "k": np.tile(np.arange(L, dtype=np.int32), n),
        **{f: block[:, i] for i, f in enumerate(cfg.features)},
    })


def assign_split(trials: pl.DataFrame, test_fraction: float, seed: int) -> dict[str, str]:
    """``trial_id → "train"/"test"``: per stratum a seeded shuffle, ``round(n·fraction)`` trials to test.

    ``trials`` has one row per trial with a ``stratum`` string column.
    """
    split: dict[str, str] = {}
    for (stratum,), group in trials.sort("stratum", "trial_id").group_by("stratum", maintain_order=True):
        ids = group["trial_id"].to_list()
        order = stable_rng(seed, "split", stratum).permutation(len(ids))
        n_test = int(round(len(ids) * test_fraction))
        if len(ids) >= 2:
            n_test = min(max(n_test, 1), len(ids) - 1)
        for rank, i in enumerate(order):
            split[ids[i]] = "test" if rank < n_test else "train"
    return split


def assign_group_split(units: pl.DataFrame, test_fraction: float, seed: int) -> dict[str, str]:
    """``trial_id → "train"/"test"`` with every group on one side: a seeded split over groups.

    ``units`` has one row per trial with string columns ``trial_id``, ``group`` and ``stratum``
    (a group lies in one stratum). Per stratum the groups are shuffled by
    ``stable_rng(seed, "group-split", stratum)`` and taken into the test split in that order
    while the test split stays within ``round(n_trials · fraction)`` trials (a group that would
    overshoot is passed over); with two or more groups, each side gets at least one. So the test
    split holds the target number of trials whenever the small groups allow it, and never a
    trial that shares its group with a training trial.
    """
    split: dict[str, str] = {}
    for (stratum,), members in units.sort("stratum", "trial_id").group_by("stratum", maintain_order=True):
        groups = members.group_by("group", maintain_order=True).agg(pl.col("trial_id")).sort("group")
        names, trials = groups["group"].to_list(), groups["trial_id"].to_list()
        target = int(round(members.height * test_fraction))
        order = stable_rng(seed, "group-split", stratum).permutation(len(names))
        in_test: set[int] = set()
        n_test = 0
        for i in order:
            if n_test + len(trials[i]) <= target:
                in_test.add(int(i))
                n_test += len(trials[i])
        if len(names) >= 2 and not in_test:
            in_test.add(int(order[0]))
        if len(names) >= 2 and len(in_test) == len(names):
            in_test.discard(int(order[-1]))
        for i, ids in enumerate(trials):
            for trial_id in ids:
                split[trial_id] = "test" if i in in_test else "train"
    return split


def segment(frames: pl.DataFrame, cfg: SegmentConfig) -> pl.DataFrame:
    """Frames of one or more trials → labelled sequences with a per-trial split."""
    cut = windows(frames, cfg)
    strata = (cut.group_by("trial_id").agg(
        (pl.col("condition").unique().sort().str.join("+") + "|" + pl.col("intent").unique().sort().str.join("+")).alias("stratum")))
    split = assign_split(strata, cfg.test_fraction, cfg.seed)
    return cut.with_columns(pl.col("trial_id").replace_strict(split, return_dtype=pl.String).alias("split")).select(
        *SEQUENCE_COLUMNS, *cfg.features)


def sequence_metadata(cfg: SegmentConfig, sources: dict[str, str], extra: dict | None = None) -> dict:
    return {"contract": "sequences", "features": list(cfg.features), "window": str(cfg.window),
            "stride": cfg.stride, "test_fraction": cfg.test_fraction, "seed": cfg.seed,
            "sources": sources, **(extra or {})}


def run(inputs: Sequence[str | Path], output: str | Path, cfg: SegmentConfig) -> pl.DataFrame:
    """Read frames files, cut and split sequences, write ``sequences.parquet``."""
    frames, seen = [], {}
    for path in inputs:
        frame, _ = read_parquet(path, ("trial_id", "tick", "intent", "mode", *cfg.features))
        for trial_id in frame["trial_id"].unique().to_list():
            if trial_id in seen:
                raise TrialFormatError(path, "trial_id", f"expected trial ids unique across inputs, {trial_id!r} is also in {seen[trial_id]}")
            seen[trial_id] = path
        frames.append(frame.select("trial_id", "tick", pl.col("intent").cast(pl.String), pl.col("mode").cast(pl.String), *cfg.features))
    if not frames:
        raise TrialFormatError("segment", "inputs", "expected at least one frames file")
    sequences = segment(pl.concat(frames), cfg)
    write_parquet(sequences, output, sequence_metadata(cfg, {Path(p).name: sha256_file(p) for p in inputs}))
    return sequences
