"""Does a recorded dataset hold enough trials for its study? Said before any job runs.

The split is drawn per trial: the seeded split puts ``round(n/3)`` of a stratum's ``n`` trials (a
stratum: the trial's robot modes and intents) in the test split, at least one when it has two or
more, so a stratum of one trial only trains. The HMM pairs of Tables 8 and 12 train and are scored
on windows of *both* intents in one robot mode (:func:`pipeline.models.grid.balance_windows`), in each
split; a replay scores the test-split trials; SwitchFunc is fitted on the train split's labelled
ticks. :func:`study_problems` checks a dataset's window counts per trial, condition and intent
(:func:`pipeline.io.segment.window_counts`) against those needs under the split the segment stage
will draw (the same function), and :func:`census_lines` says what there is and what to do.
:func:`census_at_start` runs the dataset's ingest in-process to count (cached by the files' size
and time, so an unchanged dataset is not read again).
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import polars as pl

from pipeline.core.catalog import GRID_METHODS, METHODS
from pipeline.core.config import DatasetConfig, SegmentConfig
from pipeline.core.trial import LABELLED_INTENTS
from pipeline.io.segment import assign_trial_split, window_counts

CACHE_FORMAT = "pipeline.census/1"
MODES = ("impedance", "rotation", "translation")


@dataclass(frozen=True)
class Need:
    """What one part of the study needs: windows of both intents in one of ``conditions`` in every
    split (``any_of``), or in each of them (not ``any_of``); or only test (``replay``) or train
    (``fit``) trials."""

    what: str  # the config that asks for it, e.g. "study.grids 8 (2HMMs_RotTra)"
    kind: str  # "pair" | "replay" | "fit"
    conditions: tuple[str, ...] = ()
    any_of: bool = True


def study_needs(study: Mapping) -> list[Need]:
    """The needs of a dataset's ``study:`` section (empty without one)."""
    own = list(study.get("own_methods", []))
    grids = set(study.get("grids", [])) | {METHODS[m].grid for m in own if METHODS[m].grid in (8, 12)}
    needs = []
    if 8 in grids:
        needs.append(Need(f"study.grids 8 ({GRID_METHODS[8]})", "pair", ("rotation", "translation"), any_of=True))
    if 12 in grids:
        needs.append(Need(f"study.grids 12 ({GRID_METHODS[12]})", "pair", ("rotation", "translation"), any_of=False))
    if "SwitchFunc" in own:
        needs.append(Need("study.own_methods SwitchFunc (fitted on the train split)", "fit"))
    replayed = [f"study.{key}" for key in ("own_methods", "sim_methods") if study.get(key)]
    if replayed:
        needs.append(Need("replaying " + " and ".join(replayed), "replay"))
    return needs


def _trials(
    counts: pl.DataFrame, split: Mapping[str, str], which: str, condition: str | None = None, intent: str | None = None
) -> set[str]:
    rows = counts.filter(pl.col("trial_id").replace_strict(split, default="") == which)
    if condition is not None:
        rows = rows.filter(pl.col("condition") == condition)
    if intent is not None:
        rows = rows.filter(pl.col("intent") == intent)
    return set(rows["trial_id"].to_list())


def _has_pair(counts, split, which: str, condition: str) -> bool:
    return all(_trials(counts, split, which, condition, intent) for intent in LABELLED_INTENTS)


def study_problems(counts: pl.DataFrame, split: Mapping[str, str], needs: Sequence[Need]) -> list[str]:
    """One sentence per need the dataset does not meet (empty: the study can run)."""
    problems = []
    for need in needs:
        if need.kind == "replay" and not _trials(counts, split, "test"):
            problems.append(f"{need.what} needs trials in the test split, there are none")
        elif need.kind == "fit" and not _trials(counts, split, "train"):
            problems.append(f"{need.what} needs trials in the train split, there are none")
        elif need.kind == "pair":
            for which in ("train", "test"):
                met = [c for c in need.conditions if _has_pair(counts, split, which, c)]
                if (not met) if need.any_of else len(met) < len(need.conditions):
                    where = " or ".join(need.conditions) if need.any_of else " and in ".join(c for c in need.conditions if c not in met)
                    problems.append(f"{need.what} needs {which}-split windows of both intents in robot mode {where}")
    return problems


def trainable_pairs(counts: pl.DataFrame) -> list[str]:
    """Robot modes in which some trial (any split) has windows of both intents."""
    conditions = counts.group_by("condition").agg(pl.col("intent").n_unique().alias("n"))
    return sorted(conditions.filter(pl.col("n") >= len(LABELLED_INTENTS))["condition"].to_list())


def census_lines(name: str, counts: pl.DataFrame, split: Mapping[str, str], hand_split: bool) -> list[str]:
    """What the dataset has: trials per robot mode and intent, in each split."""
    lines = [
        f"{name}: {len(split)} trials with windows, {sum(v == 'test' for v in split.values())} in the test split "
        f"({'chosen by hand, test_trials' if hand_split else 'seeded: round(n/3) of the n trials of each stratum, the trials of one mix of robot modes and intents'}); "
        "trials with windows per robot mode and intent, train/test:"
    ]
    cells = []
    for condition in sorted(set(counts["condition"].to_list()), key=lambda c: (MODES + (c,)).index(c)):
        for intent in LABELLED_INTENTS:
            train = len(_trials(counts, split, "train", condition, intent))
            test = len(_trials(counts, split, "test", condition, intent))
            cells.append(f"mode {condition} × intent {intent} {train}/{test}")
    lines.append("  " + "; ".join(cells) if cells else "  none: no run of one intent and mode lasts a window")
    return lines


def advice(name: str, counts: pl.DataFrame, needs: Sequence[Need]) -> list[str]:
    """What to do about unmet needs."""
    modes = trainable_pairs(counts)
    lines = []
    if any(n.kind == "pair" for n in needs) and not modes:
        lines.append(
            "  no robot mode holds windows of both intents: the mode always equals the intent (as in a "
            "closed-loop recording), so neither HMM grid can train on this dataset (2HMMs_RotTra and 4HMMs "
            "learn both intents within one mode). It can replay the simulation's models "
            "(study.sim_methods: [2HMMs_RotTra, 4HMMs, SwitchFunc]) and fit SwitchFunc (study.own_methods: "
            "[SwitchFunc]); drop study.grids and the HMM methods of study.own_methods"
        )
    lines.append(
        f"  what to do: record more trials (each mode × intent a grid needs in two trials at least, one "
        f"for each split; three give the thesis' 2:1), choose the test trials by hand "
        f"(datasets.{name}.test_trials: [trial ids]; the others train), or drop what cannot run from "
        f"datasets.{name}.study"
    )
    return lines


# --- before any job: the dataset's windows counted through its own ingest ------------------------


def _cache_key(cfg: DatasetConfig, section: Mapping, seg: SegmentConfig, paths: Sequence[Path]) -> str:
    from pipeline import __version__

    def stat(p: Path) -> list:
        try:
            s = p.stat()
        except OSError:
            return [p.as_posix(), None, None]  # the ingest then says what is missing
        return [p.as_posix(), s.st_size, s.st_mtime_ns]

    files = [stat(p) for p in paths] + [stat(Path(p)) for p in (cfg.annotations, cfg.trial_table) if p]
    text = json.dumps(
        {"version": __version__, "dataset": section, "segment": [seg.window, seg.stride], "files": files}, sort_keys=True, default=str
    )
    return hashlib.sha256(text.encode()).hexdigest()


def _read_cache(path: Path, key: str) -> pl.DataFrame | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if data.get("format") != CACHE_FORMAT or data.get("key") != key:
            return None
        rows = [(str(t), str(c), str(i), int(n)) for t, c, i, n in data["counts"]]
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return None  # a damaged cache is counted again, never trusted
    return pl.DataFrame(
        rows, orient="row", schema={"trial_id": pl.String, "condition": pl.String, "intent": pl.String, "n_windows": pl.Int64}
    )


def dataset_counts(
    cfg: DatasetConfig,
    section: Mapping,
    seg: SegmentConfig,
    raw_root: Path = Path("raw"),
    cache_dir: Path | None = Path(".snakemake", "pipeline_census"),
) -> pl.DataFrame | None:
    """Window counts of a recorded dataset's trials (``trial_id, condition, intent, n_windows``), read
    through the ingest; None when ``raw/<name>/`` holds no trial yet. Raises the ingest's own errors.
    ``section`` is ``cfg``'s config section as written (part of the cache key)."""
    from pipeline.core.atomic import write_bytes_atomic
    from pipeline.io.ingest import ingest
    from pipeline.io.recorded import discover_trials

    name = cfg.name
    folder = raw_root / name
    paths = discover_trials(folder, cfg.exclude) if folder.is_dir() else []
    if not paths:
        return None
    key = _cache_key(cfg, section, seg, paths)
    cache = cache_dir / f"{name}.json" if cache_dir is not None else None
    if cache is not None and (counts := _read_cache(cache, key)) is not None:
        return counts
    quiet = logging.getLogger("pipeline")
    level = quiet.level
    quiet.setLevel(logging.ERROR)  # the ingest job logs its per-trial notes; not every Snakemake start
    try:
        counts = window_counts(ingest(paths, cfg), seg).sort("trial_id", "condition", "intent")
    finally:
        quiet.setLevel(level)
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(cache, json.dumps({"format": CACHE_FORMAT, "key": key, "counts": counts.rows()}).encode())
    return counts


def census_at_start(name: str, section: Mapping, seg: SegmentConfig, **where) -> tuple[list[str], list[str]]:
    """``(lines to print, problems)`` for a recorded dataset before any job: its census, and what its study
    cannot do with it (each problem one sentence; the lines then end with what to do). A trial the ingest
    refuses leaves the census out: the ingest job then fails with that error, its log and the cleanup of
    what was built from it (pipeline.failures)."""
    from pipeline.core.errors import PipelineError

    cfg = DatasetConfig.from_dict(name, dict(section))
    try:
        counts = dataset_counts(cfg, section, seg, **where)
    except PipelineError:
        return [], []
    if counts is None:
        return [], []
    split = assign_trial_split(counts, seg, cfg.test_trials, source=f"config datasets.{name}")
    lines = census_lines(name, counts, split, cfg.test_trials is not None)
    needs = study_needs(section.get("study") or {})
    problems = study_problems(counts, split, needs)
    if problems:
        lines += advice(name, counts, needs)
    elif not needs and not any(v == "test" for v in split.values()):
        lines.append(
            f"  note: no trial is in the test split (a stratum needs two trials for one to test); "
            f"datasets.{name}.test_trials chooses them by hand"
        )
    return lines, problems
