"""The frames files (DESIGN.md stage 3) as the later stages read them."""

from __future__ import annotations

from collections.abc import Collection

import polars as pl

from pipeline.core.config import AXES
from pipeline.core.errors import PipelineError
from pipeline.core.fileio import read_parquet


def read_frames(paths, trials: Collection[str] | None = None) -> pl.DataFrame:
    """The frames files, concatenated; ``trials``: keep only these trial ids (None: all)."""
    frames = [read_parquet(p, ("trial_id", "tick", "t_s", *AXES, "intent"))[0] for p in paths]
    frame = pl.concat(
        [f.with_columns(pl.col("intent").cast(pl.String), pl.col("mode").cast(pl.String)) for f in frames], how="diagonal_relaxed"
    )
    if trials is not None:
        frame = frame.filter(pl.col("trial_id").is_in(sorted(trials)))
        if frame.height == 0:
            raise PipelineError(", ".join(str(p) for p in paths), "trial_id", f"expected frames of the trials {sorted(trials)}, found none")
    return frame
