"""Replay: every recognizer over every trial of a frames table, offline (DESIGN.md stage 6).

Output follows the predictions contract: ``method, trial_id, tick, t_s, predicted, truth,
ll_rotation, ll_translation`` (NaN where a method has no likelihood), plus ``recorded`` — the
decision the recording itself holds for that tick (``/intent/predicted`` of a closed-loop trial,
or the kuka2016 online columns), null where there is none. ``run_replay`` is the verb's entry point
(frames files → the predictions file).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from pathlib import Path

import polars as pl

from pipeline.core.catalog import RECORDED_COLUMN
from pipeline.recognize.recognizers import Recognizer

PREDICTION_COLUMNS = ("method", "trial_id", "tick", "t_s", "predicted", "truth", "ll_rotation", "ll_translation", "recorded")


def _recorded(trial: pl.DataFrame, method: str) -> pl.Series:
    # A closed-loop trial holds the method's own decisions under its name; a recording from
    # elsewhere (kuka2016) holds those of its online recognizers.
    for column in (f"predicted_{method}", RECORDED_COLUMN.get(method), "predicted"):
        if column and column in trial.columns:
            return trial[column].cast(pl.String).alias("recorded")
    return pl.Series("recorded", [None] * trial.height, dtype=pl.String)


def replay(frames: pl.DataFrame, recognizers: Sequence[Recognizer]) -> pl.DataFrame:
    """Per-tick decisions of each recognizer on each trial (each trial starts from a reset)."""
    out = []
    ordered = frames.sort("trial_id", "tick", maintain_order=True)
    for _, trial in ordered.group_by("trial_id", maintain_order=True):
        for recognizer in recognizers:
            decided = recognizer.batch(trial)
            out.append(
                pl.DataFrame(
                    {
                        "method": [recognizer.name] * trial.height,
                        "trial_id": trial["trial_id"],
                        "tick": trial["tick"],
                        "t_s": trial["t_s"],
                        "predicted": decided["predicted"],
                        "truth": trial["intent"].cast(pl.String),
                        "ll_rotation": decided["ll_rotation"],
                        "ll_translation": decided["ll_translation"],
                        "recorded": _recorded(trial, recognizer.name),
                    }
                )
            )
    return pl.concat(out).select(PREDICTION_COLUMNS)


def agreement(predictions: pl.DataFrame) -> pl.DataFrame:
    """Per method and trial: decision switches and agreement with the recorded online decisions."""
    return (
        predictions.sort("method", "trial_id", "tick")
        .group_by("method", "trial_id", maintain_order=True)
        .agg(
            (pl.col("predicted") != pl.col("predicted").shift(1)).sum().alias("n_switches"),
            pl.len().alias("n_ticks"),
            pl.col("recorded").is_not_null().sum().alias("n_recorded"),
            ((pl.col("predicted") == pl.col("recorded")).sum() / pl.col("recorded").is_not_null().sum()).alias("agreement"),
            (pl.col("predicted") == "rotation").mean().alias("share_rotation"),
        )
    )


def run_replay(frames_paths, output: str | Path, recognizers: list[Recognizer], trials: Collection[str] | None = None) -> pl.DataFrame:
    """Every recognizer over the frames (of ``trials`` only, if given) → the predictions file."""
    from pipeline.io.frames import read_frames
    from pipeline.core.fileio import write_parquet

    frames = read_frames(frames_paths, trials)
    predictions = replay(frames, recognizers)
    write_parquet(
        predictions,
        output,
        {"contract": "predictions", "methods": [r.name for r in recognizers], "frames": [Path(p).as_posix() for p in frames_paths]},
    )
    return predictions
