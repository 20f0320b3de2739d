"""The sequences files (DESIGN.md stage 4, written by :mod:`pipeline.io.segment` and the importers) as
the later stages read them: validated, as arrays and a per-sequence frame."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import polars as pl
import pyarrow.parquet as pq

from pipeline.core.errors import PipelineError
from pipeline.core.trial import LABELLED_INTENTS

SPLITS: tuple[str, ...] = ("train", "test")
_SEQUENCE_COLUMNS = ("seq_id", "trial_id", "condition", "intent", "split")


# --- the sequences contract ---------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SequenceSet:
    """Labelled fixed-length windows, as read from ``sequences.parquet``.

    Attributes
    ----------
    arrays : ndarray, shape (n_sequences, L, n_features)
        Feature values (float64; N·m for torques, N for forces), sequences ordered by ``seq_id``.
    frame : polars.DataFrame
        One row per sequence, same order: ``seq_id, trial_id, condition, intent, split``.
    features : tuple of str
    window : int
        L, ticks per sequence.
    split_note : str
        How the train/test split was made, from the file's metadata (``split_rule``, or
        ``test_fraction`` and ``seed``); empty if the file does not say.
    source : Path
    """

    arrays: np.ndarray
    frame: pl.DataFrame
    features: tuple[str, ...]
    window: int
    split_note: str
    source: Path

    def select(self, *, conditions: Sequence[str], split: str, intent: str | None = None) -> np.ndarray:
        """Sequences of the given conditions, split and (optionally) intent; shape (n, L, F)."""
        mask = self.frame["condition"].is_in(list(conditions)) & (self.frame["split"] == split)
        if intent is not None:
            mask = mask & (self.frame["intent"] == intent)
        return self.arrays[mask.to_numpy()]

    def intents(self, *, conditions: Sequence[str], split: str) -> np.ndarray:
        mask = self.frame["condition"].is_in(list(conditions)) & (self.frame["split"] == split)
        return self.frame.filter(mask)["intent"].to_numpy()


def _split_note(metadata: Mapping[bytes, bytes]) -> str:
    # The importers write "split_rule"; pipeline.io.segment writes test_fraction and seed.
    def text(key: bytes) -> str:
        return metadata[key].decode("utf-8", errors="replace").strip('"') if key in metadata else ""

    if text(b"split_rule"):
        return text(b"split_rule")
    if text(b"test_fraction") and text(b"seed"):
        return f"seeded split by trial, test fraction {float(text(b'test_fraction')):.3f}, seed {text(b'seed')}"
    return ""


def read_sequences(path: Path | str) -> SequenceSet:
    """Read and validate a ``sequences.parquet`` (long format; DESIGN.md Parquet contracts).

    Expected: columns ``seq_id`` (int64), ``trial_id``, ``condition``, ``intent`` (rotation /
    translation), ``split`` (train / test) as strings (categorical accepted), ``k`` (int32,
    0..L-1), then one float64 column per feature in the order of the key-value metadata
    ``features`` (JSON list); metadata ``window`` = str(L). Each ``seq_id`` has exactly L rows
    with k = 0..L-1 and one value of every per-sequence column; values are finite.

    Raises
    ------
    PipelineError
        Naming the file and the column or metadata key, on any deviation.
    """
    path = Path(path)
    try:
        schema = pq.read_schema(path)
    except (OSError, ValueError) as exc:
        raise PipelineError(path, "", f"expected a Parquet sequences file, got an unreadable file ({exc})") from None
    metadata = schema.metadata or {}
    try:
        features = json.loads(metadata[b"features"])
    except KeyError:
        raise PipelineError(path, "metadata.features", "missing (expected a JSON list of feature names)") from None
    except ValueError as exc:
        raise PipelineError(path, "metadata.features", f"expected a JSON list, got unparsable text ({exc})") from None
    if not isinstance(features, list) or not features or not all(isinstance(f, str) and f for f in features):
        raise PipelineError(path, "metadata.features", f"expected a non-empty JSON list of names, got {features!r}")
    if len(set(features)) != len(features):
        raise PipelineError(path, "metadata.features", f"expected distinct names, got {features!r}")
    try:
        window = int(metadata[b"window"].decode("ascii"))
    except KeyError:
        raise PipelineError(path, "metadata.window", "missing (expected str(L))") from None
    except (ValueError, UnicodeDecodeError):
        raise PipelineError(path, "metadata.window", f"expected an integer, got {metadata[b'window']!r}") from None
    if window < 1:
        raise PipelineError(path, "metadata.window", f"expected a positive integer, got {window}")
    split_note = _split_note(metadata)

    expected = (*_SEQUENCE_COLUMNS, "k", *features)
    names = tuple(schema.names)
    for column in expected:
        if column not in names:
            raise PipelineError(path, column, f"missing column (expected columns {list(expected)})")
    if names[: len(expected)] != expected:
        raise PipelineError(path, "columns", f"expected {list(expected)} in this order, got {list(names)}")
    try:
        frame = pl.read_parquet(path, columns=list(expected))
    except Exception as exc:  # polars raises several types for damaged files
        raise PipelineError(path, "", f"cannot read Parquet data ({exc.__class__.__name__}: {exc})") from None

    dtypes = dict(zip(frame.columns, frame.dtypes))
    if dtypes["seq_id"] != pl.Int64:
        raise PipelineError(path, "seq_id", f"expected int64, got {dtypes['seq_id']}")
    if dtypes["k"] not in (pl.Int32, pl.Int64):
        raise PipelineError(path, "k", f"expected int32, got {dtypes['k']}")
    for column in ("trial_id", "condition", "intent", "split"):
        if dtypes[column] not in (pl.String, pl.Categorical) and not isinstance(dtypes[column], pl.Enum):
            raise PipelineError(path, column, f"expected strings, got {dtypes[column]}")
    for feature in features:
        if dtypes[feature] != pl.Float64:
            raise PipelineError(path, feature, f"expected float64, got {dtypes[feature]}")
    frame = frame.with_columns(pl.col(c).cast(pl.String) for c in ("trial_id", "condition", "intent", "split"))
    for column in (*_SEQUENCE_COLUMNS, "k", *features):
        nulls = frame[column].null_count()
        if nulls:
            raise PipelineError(path, column, f"expected no nulls, got {nulls}")
    if frame.height == 0:
        raise PipelineError(path, "", "expected sequences, got an empty file")
    for column, allowed in (("intent", LABELLED_INTENTS), ("split", SPLITS)):
        bad = sorted(set(frame[column].unique().to_list()) - set(allowed))
        if bad:
            raise PipelineError(path, column, f"expected one of {list(allowed)}, got {bad[:5]}")

    frame = frame.sort(["seq_id", "k"])
    n_rows = frame.height
    if n_rows % window:
        raise PipelineError(path, "k", f"expected {window} rows per seq_id, got {n_rows} rows in all")
    n_sequences = n_rows // window
    seq_ids = frame["seq_id"].to_numpy().reshape(n_sequences, window)
    ks = frame["k"].to_numpy().reshape(n_sequences, window)
    if np.any(seq_ids != seq_ids[:, :1]) or np.any(np.diff(seq_ids[:, 0]) <= 0):
        counts = frame.group_by("seq_id").len().filter(pl.col("len") != window)
        raise PipelineError(path, "seq_id", f"expected {window} rows per sequence, got e.g. {counts.head(3).rows()} (seq_id, rows)")
    if np.any(ks != np.arange(window)):
        bad_seq = int(seq_ids[np.flatnonzero(np.any(ks != np.arange(window), axis=1))[0], 0])
        raise PipelineError(path, "k", f"expected 0..{window - 1} in every sequence, got otherwise in seq_id {bad_seq}")
    per_sequence = frame.select(_SEQUENCE_COLUMNS)
    firsts = per_sequence.gather_every(window)
    for column in ("trial_id", "condition", "intent", "split"):
        values = per_sequence[column].to_numpy().reshape(n_sequences, window)
        varying = np.any(values != values[:, :1], axis=1)
        if np.any(varying):
            bad_seq = int(seq_ids[np.flatnonzero(varying)[0], 0])
            raise PipelineError(path, column, f"expected one value per sequence, got several in seq_id {bad_seq}")
    arrays = frame.select(features).to_numpy().astype(np.float64, copy=False).reshape(n_sequences, window, len(features))
    if not np.all(np.isfinite(arrays)):
        index = np.argwhere(~np.isfinite(arrays))[0]
        raise PipelineError(
            path, features[index[2]], f"expected finite values, got {arrays[tuple(index)]!r} in seq_id {int(seq_ids[index[0], 0])}"
        )
    leaking = firsts.group_by("trial_id").agg(pl.col("split").n_unique().alias("n")).filter(pl.col("n") > 1)
    if leaking.height:
        raise PipelineError(path, "split", f"expected each trial on one side of the split, got trial {leaking['trial_id'][0]!r} on both")
    return SequenceSet(
        arrays=np.ascontiguousarray(arrays),
        frame=firsts,
        features=tuple(features),
        window=window,
        split_note=split_note,
        source=path,
    )


def load_sequences(path: Path | str) -> tuple[np.ndarray, pl.DataFrame]:
    """``(arrays (n_sequences, L, n_features) float64, per-sequence frame)``; see :func:`read_sequences`."""
    sequences = read_sequences(path)
    return sequences.arrays, sequences.frame


def split_trials(sequences_path: str | Path, split: str) -> set[str]:
    """The trial ids of one split (``train`` / ``test``) of a sequences file: the segment stage splits per trial."""
    frame = read_sequences(sequences_path).frame
    trials = set(frame.filter(pl.col("split") == split)["trial_id"].to_list())
    if not trials:
        raise PipelineError(sequences_path, "split", f"expected trials in the {split!r} split, found none")
    return trials
