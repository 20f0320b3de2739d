"""Atomic outputs, file hashes and Parquet files with key-value metadata."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from pathlib import Path

import polars as pl
import pyarrow.parquet as pq

from pipeline import __version__
from pipeline.core.atomic import atomic_path
from pipeline.core.errors import TrialFormatError

__all__ = ["atomic_path", "read_parquet", "sha256_file", "write_parquet"]


def sha256_file(path: str | Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_parquet(frame: pl.DataFrame, path: str | Path, metadata: dict[str, object]) -> None:
    """Write ``frame`` (zstd) with ``metadata`` JSON-encoded in the file's key-value metadata.

    Written through pyarrow; no timestamps go into the file, so reruns are byte-identical.
    """
    table = frame.to_arrow()
    kv = {key: json.dumps(value, sort_keys=True) if not isinstance(value, str) else value for key, value in metadata.items()}
    kv["pipeline_version"] = __version__
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), **{k.encode(): v.encode() for k, v in kv.items()}})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")


def read_parquet(path: str | Path, required: Iterable[str] = ()) -> tuple[pl.DataFrame, dict[str, str]]:
    """Read a Parquet file and its key-value metadata; refuse it if a ``required`` column is missing."""
    path = Path(path)
    try:
        table = pq.read_table(path)
    except Exception as exc:
        raise TrialFormatError(path, "", f"expected a Parquet file ({type(exc).__name__}: {exc})") from None
    metadata = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items() if k != b"ARROW:schema"}
    frame = pl.from_arrow(table)
    for column in required:
        if column not in frame.columns:
            raise TrialFormatError(path, column, "required column missing")
    return frame, metadata
