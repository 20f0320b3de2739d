"""What a recorded dataset brings besides its MCAP files: rosbag2 folders, an annotation
CSV of intent intervals and a CSV of per-trial metadata, all by configuration.

- **Trials** (:func:`discover_trials`): every ``*.mcap`` in ``raw/<dataset>/`` and every rosbag2
  folder in it (a folder with ``metadata.yaml``: its MCAP storage files, as the metadata lists
  them). A bag's trial id is its folder's name (ROS 2 names the storage file ``<bag>_0.mcap``).
  :func:`trial_file`, :func:`folder_trials` and :func:`mcap_files` find the trials the verbs are given.
- **Annotations** (``annotations: <csv>``): rows ``trial, start_s, end_s, intent`` (seconds from
  the trial's first tick, the frames' ``t_s``; intent rest, rotation or translation). A tick with
  ``start_s <= t_s < end_s`` takes the row's intent; ticks no row covers keep the intent the bag
  recorded (``unknown`` when it recorded none), and how many did is said once per trial.
- **Trial table** (``trial_table: <csv>``): a ``trial`` column and contract metadata columns
  (task, condition, subject, ...): values for each trial, over ``trial_metadata``'s.

Every CSV is read with the standard library's ``csv`` module and validated; a bad cell is refused
naming the file, its line and column, and what was expected.
"""

from __future__ import annotations

import csv
import logging
import math
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.core.errors import ConfigError, PipelineError, TrialFormatError
from pipeline.core.trial import INTENTS, metadata_problem

log = logging.getLogger(__name__)

ANNOTATION_COLUMNS = ("trial", "start_s", "end_s", "intent")
BAG_METADATA = "metadata.yaml"


# --- trials ------------------------------------------------------------------------------------


def bag_storage_files(folder: Path) -> list[Path]:
    """The MCAP storage files of a rosbag2 folder, in the order its ``metadata.yaml`` lists them."""
    import yaml

    meta_path = folder / BAG_METADATA
    try:
        meta = yaml.safe_load(meta_path.read_text(encoding="utf-8"))
        info = meta["rosbag2_bagfile_information"]
        storage, files = info["storage_identifier"], info["relative_file_paths"]
    except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise TrialFormatError(meta_path, "rosbag2_bagfile_information", f"expected a rosbag2 metadata file ({exc})") from None
    if storage != "mcap":
        raise TrialFormatError(meta_path, "storage_identifier", f"expected 'mcap' storage, got {storage!r}")
    if not isinstance(files, list) or not files or not all(isinstance(f, str) for f in files):
        raise TrialFormatError(meta_path, "relative_file_paths", f"expected a list of storage files, got {files!r}")
    if len(files) > 1:
        raise TrialFormatError(
            meta_path, "relative_file_paths", f"expected one storage file per bag (one trial), got {len(files)}: split bags are not joined"
        )
    paths = [folder / f for f in files]
    for p in paths:
        if not p.is_file():
            raise TrialFormatError(meta_path, "relative_file_paths", f"lists {p.name}, which is not in {folder}")
    return paths


def discover_trials(folder: str | Path, exclude: Sequence[str] = ()) -> list[Path]:
    """Trial files of a recorded dataset's folder: its ``*.mcap`` files, then its rosbag2 folders' (name order),
    without the trial ids in ``exclude`` (never opened: a damaged recording can be left out this way)."""
    folder = Path(folder)
    left_out = set(exclude)
    files = sorted(folder.glob("*.mcap"))
    bags = sorted(p.parent for p in folder.glob(f"*/{BAG_METADATA}"))
    unknown = sorted(left_out - {p.stem for p in files} - {b.name for b in bags})
    if unknown:
        raise TrialFormatError(
            folder,
            "exclude",
            f"names trials that are not in this folder: {unknown[:5]} (a trial id "
            "is an MCAP file's name without .mcap, or a rosbag2 folder's name)",
        )
    found = [p for p in files if p.stem not in left_out]
    for bag in bags:
        if bag.name not in left_out:
            found += bag_storage_files(bag)
    return found


def trial_id_of(path: Path) -> str:
    """A file's default trial id: its rosbag2 folder's name, or its own name."""
    return path.parent.name if (path.parent / BAG_METADATA).is_file() else path.stem


def trial_file(path: str | Path) -> Path:
    """The MCAP file of a trial: ``path`` itself, or a rosbag2 folder's (first) storage file."""
    path = Path(path)
    return bag_storage_files(path)[0] if path.is_dir() else path


def folder_trials(folder: str | Path, exclude: Sequence[str] = ()) -> list[Path]:
    """:func:`discover_trials` of a folder that must exist and hold at least one trial (``--input-dir``)."""
    if not Path(folder).is_dir():
        raise TrialFormatError(folder, "--input-dir", "expected a folder of *.mcap trials, it does not exist")
    found = discover_trials(folder, exclude)
    if not found:
        raise TrialFormatError(folder, "", "expected *.mcap trials or rosbag2 folders in this folder, found none")
    return found


def mcap_files(files: Sequence[str | Path] | None, folder: str | Path | None, trials: Collection[str] | None = None) -> list[str | Path]:
    """The MCAP trials named by ``files``, or else every ``*.mcap`` in ``folder`` (name order, ``--mcap-dir``);
    of ``trials`` only when given (a split's trials: those its predictions cover)."""
    if folder is not None and not Path(folder).is_dir():
        raise PipelineError(folder, "--mcap-dir", "expected a folder of *.mcap trials, it does not exist")
    found = files or sorted(Path(folder).glob("*.mcap"))
    if trials is not None:
        found = [m for m in found if trial_id_of(Path(m)) in trials]
    return found


# --- CSV files ---------------------------------------------------------------------------------------


def _rows(path: Path, required: Sequence[str], exact: bool) -> list[tuple[int, dict[str, str]]]:
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            header = reader.fieldnames or []
            rows = [(reader.line_num, row) for row in reader]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise TrialFormatError(path, "", f"expected a UTF-8 CSV file ({exc.__class__.__name__}: {exc})") from None
    missing = [c for c in required if c not in header]
    if missing:
        raise TrialFormatError(path, "line 1", f"expected columns {list(required)}, missing {missing} (got {header})")
    extra = [c for c in header if c not in required] if exact else []
    if extra or len(set(header)) != len(header):
        raise TrialFormatError(path, "line 1", f"expected the columns {list(required)} once each, got {header}")
    for line, row in rows:
        if None in row or any(v is None for v in row.values()):
            got = sum(v is not None for k, v in row.items() if k is not None) + len(row.get(None) or [])
            raise TrialFormatError(path, f"line {line}", f"expected {len(header)} cells, got {got}")
    return rows


@dataclass(frozen=True)
class Interval:
    start_s: float
    end_s: float
    intent: str
    line: int


def read_annotations(path: str | Path) -> dict[str, list[Interval]]:
    """trial → its intervals, sorted by start; refused: bad numbers, start >= end, unknown intents, overlaps."""
    path = Path(path)
    out: dict[str, list[Interval]] = {}
    for line, row in _rows(path, ANNOTATION_COLUMNS, exact=True):
        where = f"line {line}"
        trial = row["trial"].strip()
        if not trial:
            raise TrialFormatError(path, f"{where}, column trial", "expected a trial id, got an empty cell")
        values = {}
        for column in ("start_s", "end_s"):
            try:
                values[column] = float(row[column])
            except ValueError:
                raise TrialFormatError(path, f"{where}, column {column}", f"expected seconds, got {row[column]!r}") from None
            if not math.isfinite(values[column]) or values[column] < 0:
                raise TrialFormatError(path, f"{where}, column {column}", f"expected finite seconds >= 0, got {row[column]!r}")
        if values["start_s"] >= values["end_s"]:
            raise TrialFormatError(path, where, f"expected start_s < end_s, got {row['start_s']} and {row['end_s']}")
        intent = row["intent"].strip()
        if intent not in INTENTS:
            raise TrialFormatError(path, f"{where}, column intent", f"expected one of {list(INTENTS)}, got {intent!r}")
        out.setdefault(trial, []).append(Interval(values["start_s"], values["end_s"], intent, line))
    for trial, intervals in out.items():
        intervals.sort(key=lambda i: i.start_s)
        for a, b in zip(intervals, intervals[1:]):
            if b.start_s < a.end_s:
                raise TrialFormatError(
                    path,
                    f"line {b.line}",
                    f"trial {trial!r}: interval {b.start_s}-{b.end_s} s overlaps {a.start_s}-{a.end_s} s (line {a.line})",
                )
    return out


def read_trial_table(path: str | Path) -> dict[str, dict[str, str]]:
    """trial → its metadata values (contract keys, validated); one row per trial."""
    path = Path(path)
    out: dict[str, dict[str, str]] = {}
    for line, row in _rows(path, ("trial",), exact=False):
        trial = row.pop("trial").strip()
        if not trial:
            raise TrialFormatError(path, f"line {line}, column trial", "expected a trial id, got an empty cell")
        if trial in out:
            raise TrialFormatError(path, f"line {line}, column trial", f"expected one row per trial, {trial!r} again")
        if "trial_id" in row:
            raise TrialFormatError(path, "line 1", "expected no trial_id column (the trial column names the trial)")
        values = {k: v.strip() for k, v in row.items()}
        problem = metadata_problem({"trial_id": trial, **values})
        if problem is not None:
            raise TrialFormatError(path, f"line {line}, column {problem[0]}", problem[1])
        out[trial] = values
    return out


def default_metadata(trial_metadata: Mapping[str, str] | None, table: Mapping[str, Mapping[str, str]], path: Path) -> dict[str, str] | None:
    """The metadata a trial file without a ``trial`` record takes: the dataset's ``trial_metadata`` under
    its trial-table row (None when the dataset has neither: such a file is refused). The ingest and the
    recording stage both read a trial through this, so they say the same of where its metadata came from."""
    row = table.get(trial_id_of(path))
    if trial_metadata is None and row is None:
        return None
    return {**(trial_metadata or {}), **(row or {})}


def check_at_start(name: str, section: Mapping) -> None:
    """What a recorded dataset's config can be checked for before any job runs: its keys and
    ``trial_metadata`` values (:class:`DatasetConfig`), and its annotation and trial-table files (there,
    readable, their header and cells). Raises ConfigError or TrialFormatError naming the key or file."""
    from pipeline.core.config import DatasetConfig

    cfg = DatasetConfig.from_dict(name, dict(section))
    if cfg.exclude and Path("raw", name).is_dir():
        discover_trials(Path("raw", name), cfg.exclude)  # every excluded id names a trial there
    for key, path, reader in (("annotations", cfg.annotations, read_annotations), ("trial_table", cfg.trial_table, read_trial_table)):
        if path is None:
            continue
        if not Path(path).is_file():
            raise ConfigError("config", f"datasets.{name}.{key}", f"expected a CSV file (from the project root), {path} not found")
        reader(path)


def check_known_trials(path: str | Path, named: Mapping[str, object], trial_ids: Sequence[str]) -> None:
    """Every trial a CSV names must be one of the dataset's (a misspelt id would label nothing)."""
    unknown = sorted(set(named) - set(trial_ids))
    if unknown:
        lines = sorted(v[0].line for t in unknown if isinstance(v := named[t], list) and v and isinstance(v[0], Interval))
        where = f"line {lines[0]}, column trial" if lines else "trial"
        raise TrialFormatError(
            path,
            where,
            f"names trials that are not in the dataset: {unknown[:5]} "
            f"(its trials: {sorted(trial_ids)[:5]}{' …' if len(trial_ids) > 5 else ''})",
        )


def annotated_intents(t_s, recorded: Sequence[str], intervals: Sequence[Interval]) -> tuple[list[str], int]:
    """The intent of every tick from the intervals (``start_s <= t_s < end_s``); uncovered ticks keep
    ``recorded``. Returns the intents and the number of ticks the intervals covered."""
    t = np.asarray(t_s, dtype=np.float64)
    out = list(recorded)
    covered = 0
    for interval in intervals:
        inside = np.flatnonzero((t >= interval.start_s) & (t < interval.end_s))
        for i in inside.tolist():
            out[i] = interval.intent
        covered += len(inside)
    return out, covered
