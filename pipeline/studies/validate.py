"""Is the simulation real enough? Simulated windows held against the real kuka2016 windows.

Every simulated number of the study stands on the simulated person and sensor, so the default
run measures how far their windows are from the real ones, with the same features and window
length the recognizers use. The checks that decide are **out of sample**: they use the real
windows of the test split (the seeded 2:1 split of the kuka2016 files, or the held-out files of
``datasets.kuka2016.test_sequences``), which feed no calibration, selection or tuning; the person
and sensor were calibrated on the train split (``pipeline.studies.calibration``), so checks on it are
in-sample and are labelled so.

- **sim→real** (target): the two intent HMMs of 2HMMs_RotTra trained on the simulated rotation- and
  translation-mode windows (train split; per intent as many from each mode, as the thesis extracted
  its 90 per intent and mode), tested on the real test split; per state count;
- **real→sim** (target): the same HMMs trained on the real test split, tested on the simulated test
  windows; and per simulated robot mode;
- **real→real**: trained on the real train split, tested on the real test split (Table 8's setting),
  and the reverse (trained on the test split, as real→sim's HMMs are), as the references the first
  two are read against;
- **two-sample classifier** (target, one intent at a time): a logistic regression on per-window
  statistics telling simulated from real test-split windows, 5-fold stratified cross-validation,
  classes balanced by a seeded subsample of the larger one; 50 % means indistinguishable; pooled over
  both intents beside it (there errors of opposite sign in the two intents cancel);
- sim→real and real→sim once more with the simulated windows **cut as the real ones were**: the real
  files hold no window whose |mean Tz| is below that of their weakest train window (the thesis
  extracted them from the movements and does not say how), while the simulated windows cover whole
  labelled runs, starts and ends included; so the simulated windows weaker than every real train window are left out
  (:func:`weakest_push`, :func:`as_cut`). These rows compare like with like; the target rows stay
  the ones on every simulated window;
- the same checks in-sample (the real train split, and every real window when the test split is
  not held-out files), and for each of the cross-subject campaign's people;
- per feature and intent, the median over windows of the window mean, the window sd and the
  lag-1 autocorrelation inside a window, simulated beside the real train split (the figure shows
  their spread): a diagnostic for changing the simulator, so it reads no test window.

:func:`verdict` turns the out-of-sample checks into a verdict (``table_sim_validation_verdict``).
Nothing here feeds back into the simulator: these are results, reported whatever they say.

The windows and what is measured on each: :mod:`pipeline.studies.validate_windows`; the tables
and the figure: :mod:`pipeline.studies.validate_tables`.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.core.trial import LABELLED_INTENTS
from pipeline.core.atomic import write_bytes_atomic
from pipeline.core.errors import PipelineError
from pipeline.core.tables import write_table
from pipeline.io.kuka2016 import GIVEN_TEST_FILES
from pipeline.io.sequences import SequenceSet, read_sequences
from pipeline.models.hmm import HmmTrainingConfig, train_hmm
from pipeline.models.scoring import score_sequences
from pipeline.studies.validate_tables import format_counts, statistics_table, validation_figure, validation_table, verdict_table
from pipeline.studies.validate_windows import (
    SIM_CONDITIONS,
    TARGETS,
    Windows,
    as_cut,
    balanced_windows,
    compared_windows,
    conditions_of,
    lag1_autocorrelation,
    two_sample_accuracy,
    weakest_push,
    windows_of,
)

log = logging.getLogger(__name__)

# Fewer simulated training windows per intent than this left after the cut: no "as cut" rows (the HMMs
# would measure the count, not the windows)
MIN_CUT_WINDOWS = 20


# --- cross-recognition ----------------------------------------------------------------------------


@dataclass(frozen=True)
class CrossResult:
    """Recognition of ``test`` windows by HMMs trained on ``train`` windows."""

    n_states: int
    accuracy: float
    balanced_accuracy: float
    recall: Mapping[str, float]
    n_test: Mapping[str, int]


def train_pair(train: Windows, n_states: int, config: HmmTrainingConfig, label: str) -> dict:
    """One HMM per intent on ``train``."""
    return {intent: train_hmm(train.by_intent[intent], n_states, config, label=f"{label}: {intent}").params for intent in LABELLED_INTENTS}


def cross_recognition(
    train: Windows, test: Windows, n_states: int, config: HmmTrainingConfig, label: str, models: dict | None = None
) -> CrossResult:
    """Train one HMM per intent on ``train`` (or take ``models``, trained so), decide each test window
    by the larger log-likelihood."""
    models = models or train_pair(train, n_states, config, label)
    recall, n_test, correct = {}, {}, 0
    for intent in LABELLED_INTENTS:
        windows = test.by_intent[intent]
        rotation = score_sequences(models["rotation"], windows) > score_sequences(models["translation"], windows)
        hits = int(np.sum(rotation if intent == "rotation" else ~rotation))
        recall[intent], n_test[intent] = hits / len(windows), len(windows)
        correct += hits
    return CrossResult(n_states, correct / sum(n_test.values()), float(np.mean(list(recall.values()))), recall, n_test)


# --- the whole check --------------------------------------------------------------------------------


def validate(
    sim: SequenceSet,
    real: SequenceSet,
    config: HmmTrainingConfig,
    states: Sequence[int],
    seed: int,
    subjects: Mapping[str, SequenceSet] | None = None,
) -> dict:
    """Every check of the module docstring and the :func:`verdict`; a JSON-ready document.

    ``out_of_sample``: the checks on the real test split (the targets); ``reference``: real→real;
    ``in_sample``: the same checks on the real train split (``train_split``) and, unless the test split
    is held-out files, on every real window (``every_window``): calibration windows, labelled so.
    ``subjects`` (the cross-subject campaign's people, by id): the out-of-sample and train-split checks
    for each, so the table can say how much the default study's one person is one draw among others.
    """
    if sim.features != real.features or sim.window != real.window:
        raise ValueError(f"simulated and real windows differ: features {sim.features} vs {real.features}, L {sim.window} vs {real.window}")
    real_conditions = conditions_of(real)
    held_out = real.split_note == GIVEN_TEST_FILES
    sim_train = balanced_windows(sim, SIM_CONDITIONS, ("train",), seed)
    sim_test = balanced_windows(sim, SIM_CONDITIONS, ("test",), seed)
    real_train = windows_of(real, real_conditions, ("train",))
    real_test = windows_of(real, real_conditions, ("test",))
    if min(real_test.counts().values()) == 0 or min(real_train.counts().values()) == 0:
        raise PipelineError(
            real.source,
            "split",
            f"expected real windows of both intents in the train and the test "
            f"split, got train {real_train.counts()}, test {real_test.counts()}",
        )

    trained: dict[tuple[int, int], dict] = {}  # (id of the training windows, states) → models, trained once

    def models(train: Windows, name: str) -> dict[int, dict]:
        for n in states:
            if (id(train), n) not in trained:
                trained[(id(train), n)] = train_pair(train, n, config, f"validation {name}/{n} states")
        return {n: trained[(id(train), n)] for n in states}

    def rows(train: Windows, test: Windows, name: str) -> list[dict]:
        out = []
        for n, pair in models(train, name).items():
            result = cross_recognition(train, test, n, config, f"validation {name}/{n} states", pair)
            out.append(
                {
                    "n_states": n,
                    "accuracy": result.accuracy,
                    "balanced_accuracy": result.balanced_accuracy,
                    "recall": dict(result.recall),
                    "n_test": dict(result.n_test),
                }
            )
        return out

    test_models = models(real_test, "real test split")
    document = {
        "features": list(sim.features),
        "window": sim.window,
        "real_test_split": "the held-out files" if held_out else "the seeded 2:1 split of the training files",
        "windows": {
            "sim_train": sim_train.counts(),
            "sim_test": sim_test.counts(),
            "real_train": real_train.counts(),
            "real_test": real_test.counts(),
        },
        # the targets: real windows never used for calibration
        "out_of_sample": {
            "sim_to_real": rows(sim_train, real_test, "sim->real test split"),
            "real_to_sim": rows(real_test, sim_test, "real test split->sim"),
            # where the real windows' HMMs misjudge the simulated ones: by the robot mode each was recorded in
            "real_to_sim_by_mode": [_recall_by_mode(test_models[n], sim, n, config) for n in states],
            # One intent at a time (the target), and pooled: there an error of opposite sign in the two intents
            # (say Fx varying too much in rotation windows and too little in translation ones) cancels
            "two_sample": _two_sample_all(sim_train, real_test, seed),
        },
        "reference": {
            "real_to_real": rows(real_train, real_test, "real train split->real test split"),
            # the out-of-sample real→sim row's HMMs, on real windows
            "real_test_to_real_train": rows(real_test, real_train, "real test split->real train split"),
        },
        "in_sample": {
            "train_split": {
                "sim_to_real": rows(sim_train, real_train, "sim->real train split"),
                "real_to_sim": rows(real_train, sim_test, "real train split->sim"),
                "two_sample": _two_sample_all(sim_train, real_train, seed),
            },
        },
        "statistics": _statistics(sim_train, real_train, sim.features),
        "targets": TARGETS,
        "config": config.to_json_dict(),
    }
    if not held_out:  # every real window: the train split's and the test split's together
        real_all = windows_of(real, real_conditions, ("train", "test"))
        document["windows"]["real_all"] = real_all.counts()
        document["in_sample"]["every_window"] = {
            "sim_to_real": rows(sim_train, real_all, "sim->real every window"),
            "real_to_sim": rows(real_all, sim_test, "real every window->sim"),
            "two_sample": _two_sample_all(sim_train, real_all, seed),
        }
    cut = weakest_push(real_train, sim.features)
    if cut is not None:
        sim_cut = as_cut(sim, cut)
        train_cut = balanced_windows(sim_cut, SIM_CONDITIONS, ("train",), seed)
        test_cut = balanced_windows(sim_cut, SIM_CONDITIONS, ("test",), seed)
        if min(train_cut.counts().values()) >= MIN_CUT_WINDOWS and min(test_cut.counts().values()) > 0:
            document["as_cut"] = {
                "feature": "tz",
                "threshold": cut,
                "windows": {"sim_train": train_cut.counts(), "sim_test": test_cut.counts()},
            }
            document["out_of_sample"]["as_cut"] = {
                "sim_to_real": rows(train_cut, real_test, "sim as cut->real test split"),
                "real_to_sim": rows(real_test, test_cut, "real test split->sim as cut"),
            }
            document["in_sample"]["train_split"]["as_cut"] = {
                "sim_to_real": rows(train_cut, real_train, "sim as cut->real train split"),
                "real_to_sim": rows(real_train, test_cut, "real train split->sim as cut"),
            }
    if subjects:
        train_models = models(real_train, "real train split")
        document["subjects"] = {
            name: _subject_checks(data, (real_test, test_models), (real_train, train_models), config, states, seed, name, cut)
            for name, data in sorted(subjects.items())
        }
    document["verdict"] = verdict(document)
    return document


def _recall_by_mode(models: dict, sim: SequenceSet, n_states: int, config: HmmTrainingConfig) -> dict:
    """Recall of every simulated test window of each (intent, robot mode), not balanced: the board follows the
    intent when the two agree (rotation intent in rotation mode) and is held where they differ."""
    recall, n_test = {}, {}
    for mode in SIM_CONDITIONS:
        test = Windows({intent: sim.select(conditions=[mode], split="test", intent=intent) for intent in LABELLED_INTENTS})
        if min(test.counts().values()) == 0:  # a small configuration may have none
            continue
        result = cross_recognition(test, test, n_states, config, "", models)
        for intent in LABELLED_INTENTS:
            recall[f"{intent}@{mode}"], n_test[f"{intent}@{mode}"] = result.recall[intent], result.n_test[intent]
    return {"n_states": n_states, "recall": recall, "n_test": n_test}


def _two_sample_all(sim: Windows, real: Windows, seed: int) -> dict:
    """The two-sample classifier pooled and one intent at a time, without and with the steps."""
    out = {
        "pooled": {
            "mean_sd_range": two_sample_accuracy(sim.all(), real.all(), seed),
            "mean_sd_range_steps": two_sample_accuracy(sim.all(), real.all(), seed, with_steps=True),
        }
    }
    for intent in LABELLED_INTENTS:
        out[intent] = {
            "mean_sd_range": two_sample_accuracy(sim.by_intent[intent], real.by_intent[intent], seed),
            "mean_sd_range_steps": two_sample_accuracy(sim.by_intent[intent], real.by_intent[intent], seed, with_steps=True),
        }
    return out


def _subject_checks(
    data: SequenceSet,
    test_split: tuple[Windows, Mapping[int, dict]],
    train_split: tuple[Windows, Mapping[int, dict]],
    config: HmmTrainingConfig,
    states: Sequence[int],
    seed: int,
    name: str,
    cut: float | None = None,
) -> dict:
    """One simulated person: sim→real, real→sim (the real windows' models, trained once) and the two-sample
    classifier against the real test split (``test_split``: its windows and models) and, in-sample, against
    the real train split; with ``cut`` (:func:`weakest_push`) real→sim on the person's test windows cut as
    the real ones were too."""
    train = balanced_windows(data, SIM_CONDITIONS, ("train",), seed)
    test = balanced_windows(data, SIM_CONDITIONS, ("test",), seed)
    own = {n: train_pair(train, n, config, f"validation {name}/{n} states") for n in states}  # the person's HMMs
    cut_test = None
    if cut is not None:
        cut_test = balanced_windows(as_cut(data, cut), SIM_CONDITIONS, ("test",), seed)
        if min(cut_test.counts().values()) == 0:
            cut_test = None

    def checks(real: Windows, real_models: Mapping[int, dict]) -> dict:
        out = {
            "sim_to_real": [cross_recognition(train, real, n, config, "", own[n]).accuracy for n in states],
            "real_to_sim": [cross_recognition(real, test, n, config, "", real_models[n]).accuracy for n in states],
            "two_sample": _two_sample_all(train, real, seed),
        }
        if cut_test is not None:
            out["real_to_sim_as_cut"] = [cross_recognition(real, cut_test, n, config, "", real_models[n]).accuracy for n in states]
        return out

    return {
        "windows": {"train": train.counts(), "test": test.counts()},
        "out_of_sample": checks(*test_split),
        "in_sample": {"train_split": checks(*train_split)},
    }


# --- the verdict -------------------------------------------------------------------------------------


def _percent(fraction: float) -> float:
    """A fraction in %, rounded far below the shown digit so that 72 / 80 is 90 % exactly against a target."""
    return round(100 * fraction, 9)


def verdict(document: Mapping) -> dict:
    """The out-of-sample checks, each against its target, and one plain sentence; computed from ``document``
    (:func:`validate`'s ``out_of_sample``, ``windows``, ``targets``, ``real_test_split``).

    sim→real and real→sim are per state count: such a check passes when the median over the state counts
    meets the target (``per_state_count`` and ``state_counts_passing`` say how many do). The two-sample
    classifier is a check per intent (window mean, sd, range); pooled over the intents it is shown, not
    checked, since errors of opposite sign in the two intents cancel there.
    """
    targets, oos, windows = document["targets"], document["out_of_sample"], document["windows"]
    real = "the real test split"
    checks = []
    for key, name, where in (
        (
            "sim_to_real",
            "sim→real: HMMs trained on the simulated windows recognise the real ones",
            f"{real}, {format_counts(windows['real_test'])}",
        ),
        (
            "real_to_sim",
            "real→sim: HMMs trained on the real windows recognise the simulated ones",
            f"trained on {real}, {format_counts(windows['real_test'])}; tested on the simulated test windows, "
            f"{format_counts(windows['sim_test'])}",
        ),
    ):
        values = [_percent(r["accuracy"]) for r in oos[key]]
        target = targets[key]
        passing = sum(v >= target for v in values)
        median = float(np.median(values))
        checks.append(
            {
                "key": key,
                "check": name,
                "windows": where,
                "value": median,
                "target": target,
                "at_least": True,
                "passes": bool(median >= target),
                "per_state_count": values,
                "state_counts": [r["n_states"] for r in oos[key]],
                "state_counts_passing": int(passing),
            }
        )
    for intent in LABELLED_INTENTS:
        value = _percent(oos["two_sample"][intent]["mean_sd_range"])
        target = targets["two_sample"]
        checks.append(
            {
                "key": f"two_sample_{intent}",
                "intent": intent,
                "check": f"two-sample classifier, {intent} windows: tells simulated from real (window mean, sd, "
                "range; 50 = indistinguishable)",
                "windows": f"{real}, {windows['real_test'][intent]} {intent} windows (against as many simulated)",
                "value": value,
                "target": target,
                "at_least": False,
                "passes": bool(value <= target),
            }
        )
    passed = sum(c["passes"] for c in checks)
    return {"checks": checks, "passed": int(passed), "n": len(checks), "sentence": _sentence(checks, passed)}


def _sentence(checks: Sequence[Mapping], passed: int) -> str:
    n = len(checks)
    head = (
        f"The simulation passes all {n} out-of-sample checks"
        if passed == n
        else f"The simulation passes none of the {n} out-of-sample checks"
        if passed == 0
        else f"The simulation passes {passed} of {n} out-of-sample checks"
    )
    failed = [c for c in checks if not c["passes"]]
    clauses = []
    by_key = {c["key"]: c for c in failed}
    if "sim_to_real" in by_key:
        c = by_key["sim_to_real"]
        clauses.append(
            f"HMMs trained on simulated windows recognise {c['value']:.0f} % of the real test windows "
            f"(median over state counts; target ≥ {c['target']:.0f})"
        )
    if "real_to_sim" in by_key:
        c = by_key["real_to_sim"]
        clauses.append(
            f"HMMs trained on the real test windows recognise {c['value']:.0f} % of the simulated ones "
            f"(median over state counts; target ≥ {c['target']:.0f})"
        )
    two = [c for c in failed if c["key"].startswith("two_sample")]
    if two:
        at = " and ".join(f"{c['value']:.0f} % for {c['intent']} windows" for c in two)
        clauses.append(
            f"a classifier tells simulated from real windows apart one intent at a time, at {at} (target ≤ {two[0]['target']:.0f})"
        )
    return head + ("; " + "; ".join(clauses) if clauses else "") + "."


# --- window statistics, simulated beside real -----------------------------------------------------


def _statistics(sim: Windows, real: Windows, features: Sequence[str]) -> dict:
    out = {}
    for intent in LABELLED_INTENTS:
        for source, windows in (("sim", sim.by_intent[intent]), ("real", real.by_intent[intent])):
            # |mean| beside the mean: a feature that flips sign with the direction (tz) has a two-humped mean
            means = windows.mean(axis=1)
            values = {"mean": means, "abs_mean": np.abs(means), "sd": windows.std(axis=1), "lag1": lag1_autocorrelation(windows)}
            for stat, array in values.items():
                for f, feature in enumerate(features):
                    column = array[:, f]
                    column = column[np.isfinite(column)]
                    out.setdefault(stat, {}).setdefault(feature, {}).setdefault(intent, {})[source] = {
                        "median": float(np.median(column)),
                        "q25": float(np.percentile(column, 25)),
                        "q75": float(np.percentile(column, 75)),
                    }
    return out


# --- files ----------------------------------------------------------------------------------------


def run(
    sim_sequences: str | Path,
    real_sequences: str | Path,
    out_json: str | Path,
    table_dir: str | Path,
    figure_stem: str | Path,
    config: HmmTrainingConfig,
    states: Sequence[int],
    seed: int,
    subject_sequences: Sequence[str | Path] = (),
) -> dict:
    """Read the sequence files, run :func:`validate`, write the JSON, three tables (the checks, the verdict,
    the window statistics) and the figure.

    ``subject_sequences``: the cross-subject campaign's ``processed/crosssubject/<id>/sequences.parquet``
    (the folder names the person).
    """
    from pipeline.report.figure_style import save_figure

    sim, real = read_sequences(sim_sequences), read_sequences(real_sequences)
    subjects = {Path(p).parent.name: read_sequences(p) for p in subject_sequences}
    document = validate(sim, real, config, states, seed, subjects)
    document["sources"] = {"simulated": Path(sim_sequences).as_posix(), "real": Path(real_sequences).as_posix()}
    table_dir = Path(table_dir)
    write_table(validation_table(document), table_dir / "table_sim_validation")
    write_table(verdict_table(document), table_dir / "table_sim_validation_verdict")
    write_table(statistics_table(document), table_dir / "table_sim_validation_statistics")
    fig = validation_figure(*compared_windows(sim, real, seed), sim.features)
    try:
        save_figure(fig, figure_stem)
    finally:
        fig.clear()
    write_bytes_atomic(Path(out_json), (json.dumps(document, indent=2, sort_keys=True) + "\n").encode("utf-8"))
    return document
