"""Importers for the 2016 KUKA recordings (formats in ``shared/data/kuka2016/README.md``).

- ``DataRecord.txt`` (17 whitespace-separated columns per ~40 ms cycle) → one MCAP trial with
  the raw wrench, the flange pose, joints J1/J7 (the Ty calibration needs J7) and the two
  online predictions on ``/intent/predicted/hmm2`` and ``/intent/predicted/switchfunc``.
  A truncated or malformed line is reported with its line number and skipped; every
  complete row is kept. Anything else malformed (no rows at all, times not increasing) is an error.
- Jahmm ``ObservationVector`` sequence files → ``sequences.parquet`` (intent from the file's
  role in config). A malformed line is an error naming the file and line. Without given test
  files the 2:1 split is drawn over groups of overlapping lines (:func:`overlap_groups`), so
  no test sequence shares an observation with a training sequence.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

from pipeline.core.config import FRAME_SIGNS, DatasetConfig, SegmentConfig
from pipeline.core.errors import TrialFormatError
from pipeline.core.fileio import sha256_file, write_parquet
from pipeline.io.mcap_writer import write_trial
from pipeline.io.segment import SEQUENCE_COLUMNS, assign_group_split, sequence_metadata
from pipeline.core.trial import JointSeries, LabelSeries, PoseSeries, TrialData, WrenchSeries

log = logging.getLogger(__name__)

DATARECORD_COLUMNS = 17
# Online prediction coding of the 2016 programs.
_PREDICTION = {0: "translation", 1: "rotation"}

# The split_rule of a sequences file whose test split is the held-out files (test_sequences).
GIVEN_TEST_FILES = "given test files"


@dataclass(frozen=True)
class DataRecord:
    """Rows of a DataRecord log: ``values`` shape (n, 17) and the lines that were skipped."""

    values: np.ndarray
    skipped: tuple[tuple[int, str], ...]


def parse_datarecord(path: str | Path) -> DataRecord:
    """Parse every complete row; report (line number, reason) of each incomplete or malformed one."""
    path = Path(path)
    rows, numbers, skipped = [], [], []
    with open(path, encoding="ascii", errors="replace") as f:
        for number, line in enumerate(f, start=1):
            fields = line.split()
            if not fields:
                continue
            if len(fields) != DATARECORD_COLUMNS:
                skipped.append((number, f"expected {DATARECORD_COLUMNS} columns, got {len(fields)}"))
                continue
            try:
                row = [float(x) for x in fields]
            except ValueError:
                skipped.append((number, "expected numbers"))
                continue
            if not np.isfinite(row).all() or row[15] not in (0, 1) or row[16] not in (0, 1):
                skipped.append((number, "expected finite values and 0/1 predictions"))
                continue
            rows.append(row)
            numbers.append(number)
    for number, reason in skipped:
        log.warning("%s: line %d: %s; line skipped", path, number, reason)
    if not rows:
        raise TrialFormatError(path, "rows", "expected DataRecord rows of 17 numbers, found none")
    values = np.array(rows)
    times = values[:, 0]
    if (np.diff(times) <= 0).any():
        i = int(np.argmax(np.diff(times) <= 0))
        raise TrialFormatError(
            path,
            f"line {numbers[i + 1]}, column 1 (time_ms)",
            f"expected increasing times, got {times[i + 1]:.0f} after {times[i]:.0f} (line {numbers[i]})",
        )
    return DataRecord(values, tuple(skipped))


def _kuka_zyx_quaternion(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w) of KUKA A-B-C angles: rotation Z(A)·Y(B)·X(C)."""
    ca, sa = np.cos(a / 2), np.sin(a / 2)
    cb, sb = np.cos(b / 2), np.sin(b / 2)
    cc, sc = np.cos(c / 2), np.sin(c / 2)
    return np.column_stack(
        [
            ca * cb * sc - sa * sb * cc,
            ca * sb * cc + sa * cb * sc,
            sa * cb * cc - ca * sb * sc,
            ca * cb * cc + sa * sb * sc,
        ]
    )


def datarecord_trial(record: DataRecord, source: Path, software_version: str = "") -> TrialData:
    """The log as one trial: times rebased to the first row (wall clock kept in metadata)."""
    v = record.values
    t_ms = v[:, 0].astype(np.int64)
    t_ns = (t_ms - t_ms[0]) * 1_000_000
    wrench = WrenchSeries(t_ns, v[:, 7:10], v[:, 10:13])
    pose = PoseSeries(t_ns, v[:, 1:4] / 1000.0, _kuka_zyx_quaternion(v[:, 4], v[:, 5], v[:, 6]))
    joints = JointSeries(t_ns, ("J1", "J7"), v[:, [14, 13]])

    def changes(column: np.ndarray) -> LabelSeries:
        keep = np.r_[True, column[1:] != column[:-1]]
        return LabelSeries(t_ns[keep], tuple(_PREDICTION[int(c)] for c in column[keep]))

    metadata = {
        "dataset": "kuka2016",
        "trial_id": source.stem,
        "task": "free",
        "condition": "unknown",
        "subject": "kuka2016",
        "hand": "unknown",
        "direction": "unknown",
        "speed": "self_selected",
        "seed": "",
        "config_hash": "",
        "software_version": software_version,
        "recorded": "real",
        "intent_labels": "none",
        "robot_mode": "not recorded",
        "start_unix_ms": str(int(t_ms[0])),
        "source_sha256": sha256_file(source),
        "skipped_lines": ",".join(str(n) for n, _ in record.skipped),
    }
    return TrialData(
        metadata,
        wrench,
        pose,
        mode=None,
        intent=None,
        predicted={"hmm2": changes(v[:, 15]), "switchfunc": changes(v[:, 16])},
        joints=joints,
    )


def run_datarecord(source: str | Path, output: str | Path, cfg: DatasetConfig, software_version: str = "") -> TrialData:
    """DataRecord.txt → one MCAP trial (topics from the dataset's config)."""
    source = Path(source)
    record = parse_datarecord(source)
    trial = datarecord_trial(record, source, software_version)
    write_trial(output, trial, cfg.topics)
    return trial


_OBSERVATION = re.compile(r"\[\s*([^\[\]]*?)\s*\]\s*;")


def parse_jahmm(path: str | Path, n_features: int) -> list[np.ndarray]:
    """Sequences of a Jahmm ObservationVector file, each shape (length, n_features).

    Lines end with ``; `` (blank lines allowed); any other content, or a line with another number
    of observations than the first, is an error naming the line.
    """
    path = Path(path)
    sequences = []
    first_line = 0
    with open(path, encoding="ascii", errors="replace") as f:
        for number, line in enumerate(f, start=1):
            text = line.strip()
            if not text:
                continue
            observations = _OBSERVATION.findall(text)
            rest = _OBSERVATION.sub("", text).strip()
            if not observations or rest:
                raise TrialFormatError(path, f"line {number}", "expected observations '[a b c]; ' only")
            try:
                rows = [[float(x) for x in obs.split()] for obs in observations]
            except ValueError:
                raise TrialFormatError(path, f"line {number}", "expected numbers inside [ ]") from None
            if any(len(r) != n_features for r in rows):
                raise TrialFormatError(path, f"line {number}", f"expected {n_features} values per observation")
            array = np.array(rows)
            if not np.isfinite(array).all():
                raise TrialFormatError(path, f"line {number}", "expected finite values")
            if sequences and len(array) != len(sequences[0]):
                # A line cut short (or run together) would make a window of another length.
                raise TrialFormatError(
                    path,
                    f"line {number}",
                    f"expected {len(sequences[0])} observations as on the file's first sequence line (line {first_line}), got {len(array)}",
                )
            if not sequences:
                first_line = number
            sequences.append(array)
    if not sequences:
        raise TrialFormatError(path, "", "expected at least one sequence, got none")
    return sequences


def overlap_groups(sequences: list[np.ndarray]) -> np.ndarray:
    """Group label of every sequence: connected components of "shares an observation vector".

    Two sequences share an observation when some row of one is bitwise identical to some row of
    the other; the groups are the connected components of that relation (a chain A–B–C is one
    group even if A and C share nothing). Labels are 0, 1, … in order of each group's first
    sequence.

    Why this rule: the Jahmm files are windows cut from longer recordings at shifts of 5 ticks,
    and lines overlap. Measured on ``dataTrainRot.txt`` and ``dataTrainTra.txt`` (120 lines of
    25 observations each): every pair of lines that shares any observation vector shares a
    contiguous run of 5, 10, 15, 20 or 25 of them at one fixed offset, i.e. one line is the other
    shifted by 20, 15, 10, 5 or 0 ticks (67 such pairs in Rot, 76 in Tra, one of them an exact
    duplicate); no line repeats a vector and no vector is in both files. So one identical
    vector (three values printed with six decimals) already means "the same stretch of
    recording", and nothing weaker than identity is needed: Rot falls into 57 groups (largest 7
    lines), Tra into 49 (largest 13). A split per line put 20 of 40 rotation and 22 of 40
    translation test lines beside a training line sharing at least 10 of their 25 observations
    (28 and 30 shared at least one).

    Parameters
    ----------
    sequences : list of ndarray, each shape (L, n_features)

    Returns
    -------
    ndarray of int64, shape (n_sequences,)
    """
    parent = list(range(len(sequences)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    first_holder: dict[bytes, int] = {}
    for i, sequence in enumerate(sequences):
        rows = np.ascontiguousarray(sequence, dtype="<f8")
        for row in rows:
            key = row.tobytes()
            j = first_holder.setdefault(key, i)
            if j != i:
                a, b = root(i), root(j)
                if a != b:
                    parent[max(a, b)] = min(a, b)
    roots = [root(i) for i in range(len(sequences))]
    numbering: dict[int, int] = {}
    return np.array([numbering.setdefault(r, len(numbering)) for r in roots], dtype=np.int64)


def _long(sequences: list[tuple[str, str, str, np.ndarray]], features: tuple[str, ...]) -> pl.DataFrame:
    lengths = {s[3].shape[0] for s in sequences}
    if len(lengths) != 1:
        raise TrialFormatError("jahmm", "length", f"expected sequences of one length, got {sorted(lengths)}")
    (L,) = lengths
    n = len(sequences)
    block = np.concatenate([s[3] for s in sequences])
    return pl.DataFrame(
        {
            "seq_id": np.repeat(np.arange(n, dtype=np.int64), L),
            "trial_id": np.repeat([s[0] for s in sequences], L),
            "condition": np.repeat(["rottra"] * n, L),
            "intent": np.repeat([s[1] for s in sequences], L),
            "split": np.repeat([s[2] for s in sequences], L),
            "k": np.tile(np.arange(L, dtype=np.int32), n),
            **{f: block[:, i] for i, f in enumerate(features)},
        }
    ).select(*SEQUENCE_COLUMNS, *features)


def run_jahmm(cfg: DatasetConfig, seg: SegmentConfig, output: str | Path, base: Path = Path(".")) -> pl.DataFrame:
    """The dataset's Jahmm files → ``sequences.parquet``.

    Each line is its own trial (the files keep no trial boundaries). With
    ``test_sequences`` in config those files are the test split; otherwise the training files
    are split 2:1 per intent, seeded (``segment.test_fraction``), over groups of overlapping
    lines (:func:`overlap_groups`, :func:`pipeline.io.segment.assign_group_split`): a group is
    wholly train or wholly test. The metadata ``split_rule`` says which, with the group counts;
    ``overlap_groups`` maps each trial id to its group.
    """
    if set(cfg.sequences) != {"rotation", "translation"}:
        raise TrialFormatError("config", f"datasets.{cfg.name}.sequences", "expected {rotation: <file>, translation: <file>}")
    root = base / (cfg.path or ".")
    features = seg.features
    rows, sources, groups = [], {}, {}
    for intent in ("rotation", "translation"):
        path = root / cfg.sequences[intent]
        sources[path.name] = sha256_file(path)
        parsed = parse_jahmm(path, len(features))
        labels = overlap_groups(parsed)
        for i, seq in enumerate(parsed):
            trial_id = f"{path.stem}_{i + 1:03d}"
            rows.append((trial_id, intent, "", seq))
            groups[trial_id] = f"{path.stem}_g{int(labels[i]) + 1:03d}"
    if cfg.test_sequences:
        split_rule = GIVEN_TEST_FILES
        for intent in ("rotation", "translation"):
            path = base / cfg.test_sequences[intent]
            sources[path.name] = sha256_file(path)
            for i, seq in enumerate(parse_jahmm(path, len(features))):
                rows.append((f"{path.stem}_test_{i + 1:03d}", intent, "test", seq))
        rows = [(t, i, s or "train", q) for t, i, s, q in rows]
        extra = {}
    else:
        units = pl.DataFrame({"trial_id": [r[0] for r in rows], "group": [groups[r[0]] for r in rows], "stratum": [r[1] for r in rows]})
        split = assign_group_split(units, seg.test_fraction, seg.seed)
        n_groups = {intent: units.filter(pl.col("stratum") == intent)["group"].n_unique() for intent in ("rotation", "translation")}
        split_rule = (
            "seeded stratified split of the training files over groups of overlapping lines (lines sharing an "
            f"observation vector: {n_groups['rotation']} rotation, {n_groups['translation']} translation groups), "
            f"test fraction {seg.test_fraction:.3f}"
        )
        extra = {"split_groups": n_groups, "overlap_groups": groups}
        rows = [(t, i, split[t], q) for t, i, _, q in rows]
    # The files hold the program's calibrated values in the recording's frame: turn them into the contract's.
    signs = np.array([FRAME_SIGNS[cfg.frame].get(f, 1.0) for f in features])
    rows = [(t, i, s, q * signs) for t, i, s, q in rows]
    sequences = _long(rows, features)
    metadata = sequence_metadata(
        seg,
        sources,
        {"dataset": cfg.name, "split_rule": split_rule, **extra, "frame": f"flange x towards the person, z up (recorded {cfg.frame})"},
    )
    metadata["window"] = str(rows[0][3].shape[0])
    write_parquet(sequences, output, metadata)
    return sequences
