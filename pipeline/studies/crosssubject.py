"""Cross-subject evaluation: leave one simulated subject out, against within-subject.

The thesis had one person; the default study simulates one (``sim.protocol.subjects``). This
module adds a separate campaign of ``crosssubject.subjects`` simulated people (``s01`` … ``sNN``,
each drawn from :class:`~pipeline.sim.config.PersonConfig`'s ranges by the config seed and the
subject id, so ``s01`` is the default study's person), each with training trials in the thesis'
three training conditions (robot held in impedance, rotation and translation mode), and asks how
much accuracy the recognizers lose on a person they were not trained on.

Stages, each with a CLI verb:

1. :func:`pipeline.sim.subjects.run_subject` (``pipeline simulate-subjects``): each subject's
   training trials through the existing campaign code, one MCAP file per trial. Those are then
   ingested (``pipeline ingest``) and cut into windows with the segment stage's own per-trial
   split (``pipeline segment``), one sequences file per subject, so every subject has its own
   train/test split of trials.
2. :func:`run` (``pipeline cross-subject``): for every subject and every method,

   - **within**: trained on the subject's train-split windows, tested on its test-split windows;
   - **cross** (leave-one-subject-out): trained on every window of the other subjects, tested
     on the *same* test-split windows of the held-out subject (its train-split windows are
     dropped from that fold), so within and cross differ only in whose data trained them.

   HMM methods train and score exactly as a selection-grid cell does
   (:func:`pipeline.models.grid.train_cell`: windows balanced per intent within each split and
   condition, seeded; the training conditions of thesis Table 3; a window is right when its
   higher-likelihood model has its intent), with the numbers of states the default run selected
   (``processed/<simulated dataset>/models/<method>/selection.json``; 4HMMs one pair per robot mode) at the
   configured window length. 4HMMs' accuracy pools its two pairs' test windows, each pair tested
   in its own mode as Table 12 does (the switch block is not exercised by windows).
   SwitchFunc's f0 and δ are fitted (:func:`pipeline.recognize.factory.fit_switchfunc`) on the labelled
   ticks of the training side's trials of the conditions of ``recognizers.switchfunc.campaigns``,
   never on the test subject's (cross) or test trials (within); it is scored on the balanced
   test windows of those conditions, each window decided by SwitchFunc's state at the window's
   last tick after running causally over its trial from the start (hysteresis and all), which is
   the moment an HMM decides on that window.
   Per method: per-subject accuracy, mean ± sd over subjects, within − cross, Welch's t-test
   (:func:`pipeline.evaluation.stats.welch`) and, since the subjects are the same on both sides, the
   paired t-test (:func:`pipeline.evaluation.stats.paired`).

Outputs: ``processed/crosssubject/cross_subject.parquet`` (one row per protocol, subject and
method), ``reports/tables/table_cross_subject.{md,tex,csv}``,
``reports/figures/figure_cross_subject.{png,svg}``.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow.parquet as pq

from pipeline.core.catalog import HMM_METHODS
from pipeline.core.config import SegmentConfig
from pipeline.core.errors import ConfigError, PipelineError
from pipeline.recognize.factory import fit_switchfunc
from pipeline.core.fileio import read_parquet, sha256_file, write_parquet
from pipeline.models.hmm import HmmTrainingConfig
from pipeline.models.model_file import HmmModel
from pipeline.recognize.recognizers import SwitchFunc, SwitchFuncParams
from pipeline.io.segment import windows as cut_windows
from pipeline.models.grid import GridCell, balance_windows, default_conditions, parse_id_ranges, train_cell
from pipeline.io.sequences import SequenceSet, read_sequences
from pipeline.sim.config import SimConfig
from pipeline.sim.subjects import TRAINING_CAMPAIGNS, CrossSubjectConfig, run_subject, subject_ids  # noqa: F401 (re-exported)
from pipeline.core.tables import write_table
from pipeline.core.trial import LABELLED_INTENTS
from pipeline.studies.crosssubject_results import (
    FOUR_HMM_MODES,
    METHODS,
    PROTOCOLS,
    cross_subject_table,
    figure_cross_subject,
    gap_tests,
    subject_spread,
)

log = logging.getLogger(__name__)


def switchfunc_conditions(campaigns: Sequence[str]) -> tuple[str, ...]:
    """Robot modes of the training campaigns SwitchFunc is fitted on (``train_rotation`` → ``rotation``)."""
    from pipeline.sim.campaign import CAMPAIGNS

    bad = [c for c in campaigns if c not in TRAINING_CAMPAIGNS]
    if bad or not campaigns:
        raise ConfigError(
            "config",
            "recognizers.switchfunc.campaigns",
            f"expected training campaigns among {list(TRAINING_CAMPAIGNS)}, got {list(campaigns)}",
        )
    return tuple(CAMPAIGNS[c][2] for c in campaigns)


# --- 2. one subject's windows -----------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SubjectData:
    """One subject's windows (its sequences file, its own split) and the stream SwitchFunc needs.

    Attributes
    ----------
    subject : str
    windows : SequenceSet
        As read by :func:`pipeline.io.sequences.read_sequences`.
    end_tick : ndarray of int64, shape (n_windows,)
        Tick of each window's last sample (same order as ``windows.frame``).
    frames : polars.DataFrame
        ``trial_id, tick, condition, intent, fx, fy`` (N) of the subject's trials, tick order.
    """

    subject: str
    windows: SequenceSet
    end_tick: np.ndarray
    frames: pl.DataFrame


def _stride(path: Path) -> int:
    metadata = pq.read_schema(path).metadata or {}
    try:
        return int(json.loads(metadata[b"stride"]))
    except (KeyError, ValueError, TypeError):
        raise PipelineError(path, "metadata.stride", "expected the segment stage's stride (an integer)") from None


def load_subject(sequences_path: str | Path, frames_path: str | Path) -> SubjectData:
    """Read a subject's sequences and frames, and find each window's last tick.

    The windows are cut again from the frames (:func:`pipeline.io.segment.windows`, same window
    and stride) with the tick carried along; the cut must give the sequences file's windows
    exactly (trial, condition, intent and every feature value), or the files do not belong
    together and a :class:`PipelineError` says so.
    """
    sequences_path, frames_path = Path(sequences_path), Path(frames_path)
    data = read_sequences(sequences_path)
    frames, _ = read_parquet(frames_path, ("trial_id", "tick", "intent", "mode", "condition", "subject", "fx", "fy", *data.features))
    subjects = frames["subject"].cast(pl.String).unique().sort().to_list()
    if len(subjects) != 1 or not subjects[0]:
        raise PipelineError(frames_path, "subject", f"expected the trials of one subject, got {subjects}")
    frames = frames.with_columns(pl.col(c).cast(pl.String) for c in ("intent", "mode", "condition")).sort("trial_id", "tick")
    carried = frames.with_columns(pl.col("tick").cast(pl.Float64).alias("_tick"))
    cut = cut_windows(carried, SegmentConfig(window=data.window, features=(*data.features, "_tick"), stride=_stride(sequences_path)))
    n = data.frame.height
    if cut["seq_id"].n_unique() != n:
        raise PipelineError(
            sequences_path, "seq_id", f"expected the {cut['seq_id'].n_unique()} windows cut from {frames_path.name}, got {n}"
        )
    firsts = cut.filter(pl.col("k") == 0)
    for column in ("trial_id", "condition", "intent"):
        if firsts[column].to_list() != data.frame[column].to_list():
            raise PipelineError(sequences_path, column, f"expected the windows cut from {frames_path.name} in order")
    values = cut.select(data.features).to_numpy().reshape(n, data.window, len(data.features))
    if not np.array_equal(values, data.arrays):
        raise PipelineError(sequences_path, "features", f"expected the values of {frames_path.name}'s windows")
    end_tick = cut.filter(pl.col("k") == data.window - 1)["_tick"].to_numpy().astype(np.int64)
    stream = frames.select("trial_id", "tick", "condition", "intent", "fx", "fy")
    return SubjectData(subject=subjects[0], windows=data, end_tick=end_tick, frames=stream)


# --- 3. the folds -----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Fold:
    """The windows one (protocol, test subject) trains and tests on.

    ``windows.frame`` has ``seq_id`` (renumbered 0…), ``trial_id, condition, intent, split`` and
    ``subject``; ``split`` is ``train`` for the training side and ``test`` for the held-out
    windows. ``end_tick`` is aligned with it; ``frames`` holds the streams of every trial in it.
    """

    protocol: str
    subject: str
    windows: SequenceSet
    end_tick: np.ndarray
    frames: pl.DataFrame

    @property
    def training_subjects(self) -> tuple[str, ...]:
        frame = self.windows.frame
        return tuple(sorted(set(frame.filter(pl.col("split") == "train")["subject"].to_list())))


def make_fold(subjects: Sequence[SubjectData], test_subject: str, protocol: str) -> Fold:
    """Pool the windows of one fold (pure).

    ``within``: the test subject's windows with its own split. ``cross``: every window of the
    other subjects as ``train``, the test subject's ``test``-split windows as ``test`` (its
    ``train``-split windows are left out), so both protocols test on the same windows.
    """
    if protocol not in PROTOCOLS:
        raise ConfigError("crosssubject", "protocol", f"expected one of {PROTOCOLS}, got {protocol!r}")
    names = [s.subject for s in subjects]
    if len(set(names)) != len(names):
        raise PipelineError("crosssubject", "subject", f"expected distinct subjects, got {names}")
    if test_subject not in names:
        raise PipelineError("crosssubject", "subject", f"expected one of {names}, got {test_subject!r}")
    frames, arrays, ticks, streams = [], [], [], []
    for s in subjects:
        frame = s.windows.frame.select("trial_id", "condition", "intent", "split").with_columns(pl.lit(s.subject).alias("subject"))
        if s.subject == test_subject:
            keep = np.ones(frame.height, bool) if protocol == "within" else (frame["split"] == "test").to_numpy()
        else:
            keep = np.zeros(frame.height, bool) if protocol == "within" else np.ones(frame.height, bool)
            frame = frame.with_columns(pl.lit("train").alias("split"))
        if not keep.any():
            continue
        frames.append(frame.filter(pl.Series(keep)))
        arrays.append(s.windows.arrays[keep])
        ticks.append(s.end_tick[keep])
        streams.append(s.frames)
    frame = pl.concat(frames)
    frame = frame.with_columns(pl.Series("seq_id", np.arange(frame.height, dtype=np.int64))).select(
        "seq_id", "trial_id", "condition", "intent", "split", "subject"
    )
    first = subjects[names.index(test_subject)].windows
    data = SequenceSet(
        arrays=np.ascontiguousarray(np.concatenate(arrays)),
        frame=frame,
        features=first.features,
        window=first.window,
        split_note=f"{protocol}: test subject {test_subject}",
        source=first.source,
    )
    return Fold(protocol, test_subject, data, np.concatenate(ticks), pl.concat(streams))


@dataclass(frozen=True, eq=False)
class MethodScore:
    """One method on one fold: counts, the trials each side used, and what was trained."""

    method: str
    n_states: str
    n_train: int
    n_test: int
    n_correct: int
    train_trials: frozenset[str]
    test_trials: frozenset[str]
    models: Mapping[str, Mapping[str, HmmModel]] | None = None  # column → intent → model (HMM methods)
    switchfunc: SwitchFuncParams | None = None
    fit_ticks: int = 0

    @property
    def accuracy(self) -> float:
        return float(Fraction(self.n_correct, self.n_test))


def _columns(method: str, states: Mapping[str, int], window: int) -> list[tuple[str, int, tuple[str, ...]]]:
    """(grid column, states, training conditions) of each pair a method trains."""
    if method == "4HMMs":
        return [(mode, int(states[mode]), default_conditions(method, mode)) for mode in FOUR_HMM_MODES]
    return [(str(window), int(states["all"]), default_conditions(method))]


def score_hmm(fold: Fold, method: str, states: Mapping[str, int], config: HmmTrainingConfig) -> MethodScore:
    """Train and test one HMM method on a fold as a selection-grid cell does (:func:`pipeline.models.grid.train_cell`).

    ``states``: ``{"all": n}`` for the 2HMMs methods, ``{"rotation": n, "translation": n}`` for
    4HMMs (its pairs' test windows pooled).
    """
    data = fold.windows
    trial_of = data.frame["trial_id"].to_numpy()
    n_train = n_test = n_correct = 0
    train_trials: set[str] = set()
    test_trials: set[str] = set()
    models: dict[str, dict[str, HmmModel]] = {}
    for column, n_states, conditions in _columns(method, states, data.window):
        cell = GridCell(method=method, column=column, n_states=n_states, conditions=conditions)
        outcome = train_cell(data, cell, config)
        result = outcome.result
        n_test += result["n_test"]
        n_correct += result["n_correct"]
        n_train += sum(result["intents"][intent]["n_train"] for intent in LABELLED_INTENTS)
        for split, into in (("train", train_trials), ("test", test_trials)):
            used = np.isin(data.frame["seq_id"].to_numpy(), parse_id_ranges(result["windows"]["seq_ids"][split]))
            into.update(trial_of[used].tolist())
        models[column] = dict(outcome.models)
    label = (
        ", ".join(f"{column} {n}" for column, n, _ in _columns(method, states, data.window))
        if method == "4HMMs"
        else str(int(states["all"]))
    )
    return MethodScore(method, label, n_train, n_test, n_correct, frozenset(train_trials), frozenset(test_trials), models)


def score_switchfunc(fold: Fold, conditions: Sequence[str], initial: str, seed: int) -> MethodScore:
    """SwitchFunc on a fold: f0, δ from the training side's labelled ticks, decisions at the test windows' last ticks.

    Fitted on every tick of the ``train``-side trials whose trial condition is in ``conditions``
    and whose intent is not rest (:func:`pipeline.recognize.factory.fit_switchfunc`); tested on the
    balanced ``test`` windows of ``conditions`` (:func:`pipeline.models.grid.balance_windows`, as
    the HMMs), each decided by the state SwitchFunc is in at the window's last tick, having run
    causally over its whole trial from ``initial``.
    """
    frame = fold.windows.frame
    conditions = tuple(conditions)
    train_trials = set(frame.filter(pl.col("split") == "train")["trial_id"].to_list())
    fit_frames = fold.frames.filter(pl.col("trial_id").is_in(sorted(train_trials)) & pl.col("condition").is_in(list(conditions)))
    params = fit_switchfunc(fit_frames)
    fit_ticks = int(fit_frames.filter(pl.col("intent").is_in(list(LABELLED_INTENTS))).height)
    chosen = balance_windows(frame, conditions, seed).seq_ids["test"]
    if not len(chosen):
        raise PipelineError(
            f"{fold.protocol} fold of {fold.subject}",
            "condition",
            f"expected test windows of both intents in {list(conditions)} for SwitchFunc, got none",
        )
    test = frame.with_columns(pl.Series("end_tick", fold.end_tick)).filter(pl.col("seq_id").is_in(chosen.tolist()))
    recognizer = SwitchFunc(params, initial)
    n_correct = 0
    for (trial_id,), windows in test.group_by("trial_id", maintain_order=True):
        stream = fold.frames.filter(pl.col("trial_id") == trial_id).sort("tick")
        decided = dict(zip(stream["tick"].to_list(), recognizer.batch(stream)["predicted"].to_list()))
        n_correct += sum(decided[int(t)] == intent for t, intent in zip(windows["end_tick"], windows["intent"]))
    fitted_on = set(fit_frames["trial_id"].unique().to_list())
    return MethodScore(
        "SwitchFunc",
        "—",
        fit_ticks,
        test.height,
        int(n_correct),
        frozenset(fitted_on),
        frozenset(test["trial_id"].unique().to_list()),
        switchfunc=params,
        fit_ticks=fit_ticks,
    )


def evaluate(
    subjects: Sequence[SubjectData],
    states: Mapping[str, Mapping[str, int]],
    config: HmmTrainingConfig,
    *,
    switchfunc_conditions: Sequence[str],
    initial: str = "rotation",
) -> pl.DataFrame:
    """Every (protocol, test subject, method): one row of :data:`RESULT_COLUMNS` (pure).

    ``n_train`` counts training windows for the HMM methods (balanced, all pairs) and fitted
    ticks for SwitchFunc; ``f0``, ``delta`` (N) are SwitchFunc's (NaN for the HMMs).
    """
    missing = [m for m in HMM_METHODS if m not in states]
    if missing:
        raise ConfigError("crosssubject", "states", f"expected numbers of states for {missing}")
    rows = []
    for protocol in PROTOCOLS:
        for s in subjects:
            fold = make_fold(subjects, s.subject, protocol)
            training = ",".join(fold.training_subjects)
            scores = [score_hmm(fold, m, states[m], config) for m in HMM_METHODS]
            scores.append(score_switchfunc(fold, switchfunc_conditions, initial, config.seed))
            for score in scores:
                sf = score.switchfunc
                rows.append(
                    {
                        "protocol": protocol,
                        "subject": s.subject,
                        "method": score.method,
                        "n_states": score.n_states,
                        "n_train": score.n_train,
                        "n_test": score.n_test,
                        "n_correct": score.n_correct,
                        "accuracy": score.accuracy,
                        "f0": sf.f0 if sf else float("nan"),
                        "delta": sf.delta if sf else float("nan"),
                        "training_subjects": training,
                    }
                )
                log.info("%s %s %s: %d/%d", protocol, s.subject, score.method, score.n_correct, score.n_test)
    schema = {
        "protocol": pl.String,
        "subject": pl.String,
        "method": pl.String,
        "n_states": pl.String,
        "n_train": pl.Int64,
        "n_test": pl.Int64,
        "n_correct": pl.Int64,
        "accuracy": pl.Float64,
        "f0": pl.Float64,
        "delta": pl.Float64,
        "training_subjects": pl.String,
    }
    return pl.DataFrame(rows, schema=schema, orient="row")


# --- 5. the edge ------------------------------------------------------------------------------


def read_selected_states(paths: Sequence[str | Path]) -> tuple[dict[str, dict[str, int]], dict[str, dict[str, int]]]:
    """``{method: {"all" | mode: n_states}}`` and the same of the selected window lengths, from the
    default run's ``selection.json`` files."""
    states: dict[str, dict[str, int]] = {}
    windows: dict[str, dict[str, int]] = {}
    for path in map(Path, paths):
        try:
            body = json.loads(path.read_text(encoding="utf-8"))
            method = body["method"]
            states[method] = {group: int(entry["n_states"]) for group, entry in body["selected"].items()}
            windows[method] = {group: int(entry.get("window", 0)) for group, entry in body["selected"].items()}
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            raise PipelineError(path, "selected", f"expected a selection.json with selected n_states ({exc})") from None
        expected = {"rotation", "translation"} if method == "4HMMs" else {"all"}
        if method not in HMM_METHODS or set(states[method]) != expected:
            raise PipelineError(
                path, "selected", f"expected {sorted(expected)} of one of {HMM_METHODS}, got {method}: {sorted(states[method])}"
            )
    return states, windows


def run(
    sequences: Sequence[str | Path],
    frames: Sequence[str | Path],
    selections: Sequence[str | Path],
    *,
    output: str | Path,
    table_stem: str | Path,
    figure_stem: str | Path,
    config: HmmTrainingConfig,
    switchfunc_campaigns: Sequence[str],
    initial: str = "rotation",
    sim: SimConfig | None = None,
) -> pl.DataFrame:
    """Read every subject's sequences and frames (paired lists), evaluate, write the Parquet, table and figure."""
    from pipeline.report.figure_style import save_figure

    if len(sequences) != len(frames) or not sequences:
        raise PipelineError(
            "command line", "--frames", f"expected one frames file per sequences file ({len(sequences)}), got {len(frames)}"
        )
    subjects = [load_subject(s, f) for s, f in zip(sequences, frames)]
    subjects.sort(key=lambda s: s.subject)
    states, selected_windows = read_selected_states(selections)
    conditions = switchfunc_conditions(switchfunc_campaigns)
    results = evaluate(subjects, states, config, switchfunc_conditions=conditions, initial=initial)
    tests = gap_tests(results)
    names = [s.subject for s in subjects]
    window = subjects[0].windows.window
    notes = [
        f"{len(names)} simulated subjects ({names[0]}–{names[-1]}; {names[0]} is the default study's person), each with "
        "training trials in impedance, rotation and translation mode, split into train and test trials per subject by "
        "the segment stage. Within: trained on the subject's train trials. Cross (leave-one-subject-out): trained on "
        "every window of the other subjects. Both are tested on the same windows: the subject's test trials.",
        f"HMMs: trained and scored as a selection-grid cell (windows of L = {window} ticks balanced per intent in each "
        "split and condition, seeded; training conditions of thesis Table 3; rotation when LL(O|λ_R) > LL(O|λ_T)); "
        "numbers of states as selected by the default run (processed/<simulated dataset>/models/<method>/selection.json), 4HMMs one pair per "
        "robot mode, each tested in its own mode, test windows pooled.",
        f"SwitchFunc: f0 = μ − σ/2, δ = σ fitted per fold on the labelled ticks of the training side's trials in "
        f"{', '.join(conditions)} mode (recognizers.switchfunc.campaigns), never the test subject's; tested on the "
        "balanced test windows of those modes, a window decided by SwitchFunc's state at its last tick, run causally "
        f"over its trial; f0 ranged {results.filter(pl.col('method') == 'SwitchFunc')['f0'].min():.2f}–"
        f"{results.filter(pl.col('method') == 'SwitchFunc')['f0'].max():.2f} N over the folds.",
        "Within − cross: difference of the means over subjects (percentage points); Welch's t-test "
        "(scipy.stats.ttest_ind, equal_var=False) between the subjects' within and cross accuracies, and the paired "
        "t-test (the same subjects on both sides), two-sided, uncorrected.",
    ]
    other_lengths = sorted({f"{m} {w}" for m, by in selected_windows.items() for w in by.values() if w and w != window})
    if other_lengths:
        notes.append(
            f"The default run selected other window lengths ({', '.join(other_lengths)} ticks); here every "
            f"method uses its number of states at L = {window} (segment.window)."
        )
    if sim is not None:
        notes.append(subject_spread(sim, names, config.seed))
    write_parquet(
        results,
        output,
        {
            "contract": "cross_subject_results",
            "protocols": list(PROTOCOLS),
            "methods": list(METHODS),
            "hmm": config.to_json_dict(),
            "states": states,
            "switchfunc_conditions": list(conditions),
            "sources": {str(Path(p).parent.name) + "/" + Path(p).name: sha256_file(p) for p in [*sequences, *frames]},
        },
    )
    write_table(cross_subject_table(results, tests, notes), table_stem)
    save_figure(figure_cross_subject(results, tests), figure_stem)
    return results
