"""Segment: frames → ``sequences.parquet``, fixed-length labelled windows (DESIGN.md stage 4).

Layout: long format, one row per (sequence, position k), columns
``seq_id, trial_id, condition, intent, split, k`` and one float64 column per feature, in the
configured order. Key-value metadata: ``features`` (JSON list) and ``window`` (L).

A window is cut only where intent and robot mode are constant over all L ticks and the
intent is not ``rest``; windows start every ``stride`` ticks within such a run. The
train/test split is drawn per trial (never per window), stratified by (condition, intents
of the trial), deterministic from the seed; or a recorded dataset's ``test_trials`` name the test
trials by hand.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import polars as pl

from pipeline.core.config import SegmentConfig
from pipeline.core.errors import TrialFormatError
from pipeline.core.fileio import read_parquet, sha256_file, write_parquet
from pipeline.core.trial import LABELLED_INTENTS

log = logging.getLogger(__name__)

SEQUENCE_COLUMNS = ("seq_id", "trial_id", "condition", "intent", "split", "k")


def stable_rng(seed: int, *keys: str) -> np.random.Generator:
    """A generator drawn from the seed and string keys (never Python's salted ``hash``)."""
    words = [int.from_bytes(hashlib.sha256(k.encode()).digest()[:4], "little") for k in keys]
    return np.random.default_rng(np.random.SeedSequence([seed, *words]))


def _runs(frames: pl.DataFrame, L: int):
    """Per trial, its runs of constant (intent, mode) of a labelled intent and at least L ticks:
    ``(trial_id, trial frame, start, end)``. A window must lie inside one run."""
    for (trial_id,), trial in frames.sort("trial_id", "tick", maintain_order=True).group_by("trial_id", maintain_order=True):
        intent = trial["intent"].cast(pl.String).to_numpy()
        mode = trial["mode"].cast(pl.String).to_numpy()
        change = np.r_[True, (intent[1:] != intent[:-1]) | (mode[1:] != mode[:-1])]
        run_start = np.flatnonzero(change)
        run_end = np.r_[run_start[1:], len(intent)]
        for a, b in zip(run_start, run_end):
            if intent[a] in LABELLED_INTENTS and b - a >= L:
                yield trial_id, trial, mode[a], intent[a], int(a), int(b)


def windows(frames: pl.DataFrame, cfg: SegmentConfig) -> pl.DataFrame:
    """Cut every window of length L (no split yet): columns of the contract except ``split``."""
    L, stride = cfg.window, cfg.stride
    pieces = []
    values_of: dict[str, np.ndarray] = {}
    for trial_id, trial, mode, intent, a, b in _runs(frames, L):
        if trial_id not in values_of:
            values_of = {trial_id: trial.select(cfg.features).to_numpy()}
        values = values_of[trial_id]
        for s in range(a, b - L + 1, stride):
            pieces.append((trial_id, mode, intent, values[s : s + L]))
    if not pieces:
        return pl.DataFrame(
            schema={
                "trial_id": pl.String,
                "condition": pl.String,
                "intent": pl.String,
                "seq_id": pl.Int64,
                "k": pl.Int32,
                **{f: pl.Float64 for f in cfg.features},
            }
        )
    block = np.concatenate([p[3] for p in pieces])
    n = len(pieces)
    return pl.DataFrame(
        {
            "seq_id": np.repeat(np.arange(n, dtype=np.int64), L),
            "trial_id": np.repeat([p[0] for p in pieces], L),
            "condition": np.repeat([p[1] for p in pieces], L),
            "intent": np.repeat([p[2] for p in pieces], L),
            "k": np.tile(np.arange(L, dtype=np.int32), n),
            **{f: block[:, i] for i, f in enumerate(cfg.features)},
        }
    )


def window_counts(frames: pl.DataFrame, cfg: SegmentConfig) -> pl.DataFrame:
    """How many windows :func:`windows` cuts per trial, condition (robot mode) and intent, without
    cutting them: ``trial_id, condition, intent, n_windows`` (pairs with none are absent)."""
    counts: dict[tuple[str, str, str], int] = {}
    for trial_id, _, mode, intent, a, b in _runs(frames, cfg.window):
        key = (trial_id, mode, intent)
        counts[key] = counts.get(key, 0) + len(range(a, b - cfg.window + 1, cfg.stride))
    return pl.DataFrame(
        [(*k, n) for k, n in counts.items()],
        orient="row",
        schema={"trial_id": pl.String, "condition": pl.String, "intent": pl.String, "n_windows": pl.Int64},
    )


def trial_strata(pairs: pl.DataFrame) -> pl.DataFrame:
    """``trial_id, stratum`` from rows ``trial_id, condition, intent`` (a window each, or a count each):
    a trial's stratum is its conditions and its intents, so the split keeps their mix in both parts."""
    return pairs.group_by("trial_id").agg(
        (pl.col("condition").unique().sort().str.join("+") + "|" + pl.col("intent").unique().sort().str.join("+")).alias("stratum")
    )


def assign_trial_split(
    pairs: pl.DataFrame, cfg: SegmentConfig, test_trials: Sequence[str] | None = None, source: str = "segment"
) -> dict[str, str]:
    """``trial_id → "train"/"test"`` for the trials of ``pairs`` (rows ``trial_id, condition, intent``):
    the seeded stratified split (:func:`assign_split`), or ``test_trials`` chosen by hand (every
    other trial trains; an id that is not a trial with windows is refused)."""
    if test_trials is None:
        return assign_split(trial_strata(pairs), cfg.test_fraction, cfg.seed)
    ids = set(pairs["trial_id"].to_list())
    unknown = sorted(set(test_trials) - ids)
    if unknown:
        raise TrialFormatError(
            source,
            "test_trials",
            f"names trials that have no windows: {unknown[:5]} (trials with windows: {sorted(ids)[:5]}{' …' if len(ids) > 5 else ''})",
        )
    chosen = set(test_trials)
    return {t: "test" if t in chosen else "train" for t in sorted(ids)}


def hand_split_rule(test_trials: Sequence[str]) -> str:
    """The ``split_rule`` a sequences file records when its test trials were chosen by hand."""
    return f"test trials chosen by hand (test_trials): {', '.join(sorted(test_trials))}"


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


def segment(frames: pl.DataFrame, cfg: SegmentConfig, test_trials: Sequence[str] | None = None) -> pl.DataFrame:
    """Frames of one or more trials → labelled sequences with a per-trial split."""
    cut = windows(frames, cfg)
    split = assign_trial_split(cut.filter(pl.col("k") == 0), cfg, test_trials)
    for part in ("train", "test"):
        if split and part not in split.values():
            log.warning(
                "no trial is in the %s split (%d trials with windows; a stratum needs two trials for one to "
                "test): nothing downstream can %s on these sequences",
                part,
                len(split),
                "train" if part == "train" else "score",
            )
    return cut.with_columns(pl.col("trial_id").replace_strict(split, return_dtype=pl.String).alias("split")).select(
        *SEQUENCE_COLUMNS, *cfg.features
    )


def sequence_metadata(cfg: SegmentConfig, sources: dict[str, str], extra: dict | None = None) -> dict:
    return {
        "contract": "sequences",
        "features": list(cfg.features),
        "window": str(cfg.window),
        "stride": cfg.stride,
        "test_fraction": cfg.test_fraction,
        "seed": cfg.seed,
        "sources": sources,
        **(extra or {}),
    }


def run(inputs: Sequence[str | Path], output: str | Path, cfg: SegmentConfig, test_trials: Sequence[str] | None = None) -> pl.DataFrame:
    """Read frames files, cut and split sequences (``test_trials``: the test split chosen by hand),
    write ``sequences.parquet``."""
    frames, seen = [], {}
    for path in inputs:
        frame, _ = read_parquet(path, ("trial_id", "tick", "intent", "mode", *cfg.features))
        for trial_id in frame["trial_id"].unique().to_list():
            if trial_id in seen:
                raise TrialFormatError(
                    path, "trial_id", f"expected trial ids unique across inputs, {trial_id!r} is also in {seen[trial_id]}"
                )
            seen[trial_id] = path
        frames.append(frame.select("trial_id", "tick", pl.col("intent").cast(pl.String), pl.col("mode").cast(pl.String), *cfg.features))
    if not frames:
        raise TrialFormatError("segment", "inputs", "expected at least one frames file")
    sequences = segment(pl.concat(frames), cfg, test_trials)
    extra = {"split_rule": hand_split_rule(test_trials)} if test_trials is not None else None
    write_parquet(sequences, output, sequence_metadata(cfg, {Path(p).name: sha256_file(p) for p in inputs}, extra))
    return sequences
