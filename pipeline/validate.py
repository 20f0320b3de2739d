"""Is the simulation real enough? Simulated windows held against the real kuka2016 windows.

Every simulated number of the study stands on the simulated person and sensor, so the default
run measures how far their windows are from the real ones (issue 13, item 5), with the same
features and window length the recognizers use:

- **sim→real**: the two intent HMMs of 2HMMs_RotTra trained on the simulated rotation- and
  translation-mode windows (train split; per intent as many from each mode, as the thesis extracted
  its 90 per intent and mode), tested on every real kuka2016 window; per state count.
  When held-out real files are given (``datasets.kuka2016.test_sequences``), those are left out
  of "every real window" and get their own column, the out-of-sample one (the training files may
  serve calibration, the held-out files never do);
- **real→sim**: trained on every real window, tested on the simulated test windows;
- **real→real**: trained on the real train split, tested on the real test split (Table 8's
  setting), as the reference the first two are read against;
- **two-sample classifier**: a logistic regression on per-window statistics telling simulated
  from real windows, 5-fold stratified cross-validation, classes balanced by a seeded subsample
  of the larger one; 50 % means indistinguishable;
- per feature and intent, the median over windows of the window mean, the window sd and the
  lag-1 autocorrelation inside a window, simulated beside real (the figure shows their spread);
- sim→real and real→sim once more with the simulated windows **cut as the real ones were**: the real
  files hold no window whose |mean Tz| is below that of their weakest train window (the thesis
  extracted them from the movements and does not say how), while the simulated windows cover whole
  labelled runs, starts and ends included; so the simulated windows weaker than every real train window are left out
  (:func:`weakest_push`, :func:`as_cut`). These rows compare like with like; the target rows stay
  the ones on every simulated window.

Nothing here feeds back into the simulator: these are results, reported whatever they say.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import polars as pl

from .atomic import write_bytes_atomic
from .hmm import HmmTrainingConfig, train_hmm
from .kuka2016 import GIVEN_TEST_FILES
from .scoring import score_sequences
from .select import SequenceSet, read_sequences
from .segment import stable_rng
from .tables import Table, write_table

log = logging.getLogger(__name__)

INTENTS = ("rotation", "translation")
SIM_CONDITIONS = ("rotation", "translation")  # the rotation- and translation-mode training campaigns
UNITS = {"fx": "N", "fy": "N", "fz": "N", "tx": "N·m", "ty": "N·m", "tz": "N·m"}
# The acceptance levels (issue 13, "Done when"), printed beside each check.
TARGETS = {"sim_to_real": 90.0, "real_to_sim": 85.0, "two_sample": 70.0}
# Fewer simulated training windows per intent than this left after the cut: no "as cut" rows (the HMMs
# would measure the count, not the windows)
MIN_CUT_WINDOWS = 20


@dataclass(frozen=True)
class Windows:
    """Windows of one source by intent, shape (n, L, F) each."""

    by_intent: Mapping[str, np.ndarray]

    def all(self) -> np.ndarray:
        return np.concatenate([self.by_intent[i] for i in INTENTS])

    def counts(self) -> dict[str, int]:
        return {i: int(len(self.by_intent[i])) for i in INTENTS}


def _windows(data: SequenceSet, conditions: Sequence[str], splits: Sequence[str]) -> Windows:
    return Windows({intent: np.concatenate([data.select(conditions=conditions, split=s, intent=intent) for s in splits])
                    for intent in INTENTS})


def _balanced_windows(data: SequenceSet, conditions: Sequence[str], splits: Sequence[str], seed: int) -> Windows:
    """Per intent, as many windows from each robot mode (a seeded subsample down to the scarcest).

    The real windows were extracted so: 90 sequences per intent in each mode (thesis section
    3.3.2); a simulated mode whose attempts last longer must not outweigh the other.
    """
    by_intent = {}
    for intent in INTENTS:
        parts = [np.concatenate([data.select(conditions=[c], split=s, intent=intent) for s in splits]) for c in conditions]
        n = min(len(p) for p in parts)
        drawn = []
        for condition, part in zip(conditions, parts):
            rng = stable_rng(seed, f"validation-balance:{intent}:{condition}:{','.join(splits)}")
            drawn.append(part[np.sort(rng.choice(len(part), n, replace=False))])
        by_intent[intent] = np.concatenate(drawn)
    return Windows(by_intent)


def _push(windows: np.ndarray, features: Sequence[str]) -> np.ndarray:
    """|window mean Tz| of each window: how hard the board is pushed sideways."""
    return np.abs(windows[:, :, list(features).index("tz")].mean(axis=1))


def weakest_push(real_train: Windows, features: Sequence[str]) -> float | None:
    """The smallest |window mean Tz| among the real train windows (None without a Tz feature).

    The train split only: the threshold is calibration, and the real test split is held out.
    """
    if "tz" not in features:
        return None
    return float(min(_push(w, features).min() for w in real_train.by_intent.values()))


def as_cut(data: SequenceSet, threshold: float) -> SequenceSet:
    """The windows whose |mean Tz| is at least ``threshold``: those a real window could have been.

    Cut before the modes are balanced (:func:`_balanced_windows`), so each intent keeps as many from each mode.
    """
    keep = _push(data.arrays, data.features) >= threshold
    return replace(data, arrays=data.arrays[keep], frame=data.frame.filter(pl.Series(keep)))


def _conditions(data: SequenceSet) -> list[str]:
    return sorted(set(data.frame["condition"].to_list()))


def compared_windows(sim: SequenceSet, real: SequenceSet, seed: int) -> tuple[Windows, Windows]:
    """The two sides every check compares: simulated train split (modes balanced per intent), real windows that may serve calibration.

    When the real file's test split is the held-out files (split rule "given test files"), those
    are left out: "every real window" is then the train split.
    """
    real_splits = ("train",) if real.split_note == GIVEN_TEST_FILES else ("train", "test")
    return _balanced_windows(sim, SIM_CONDITIONS, ("train",), seed), _windows(real, _conditions(real), real_splits)


# --- per-window statistics ----------------------------------------------------------------------


def lag1_autocorrelation(windows: np.ndarray) -> np.ndarray:
    """Lag-1 autocorrelation inside each window, per feature: shape (n, L, F) → (n, F).

    ``Σ (x_t − x̄)(x_{t+1} − x̄) / Σ (x_t − x̄)²`` (the usual estimator); NaN for a constant window.
    """
    centred = windows - windows.mean(axis=1, keepdims=True)
    numerator = np.sum(centred[:, 1:] * centred[:, :-1], axis=1)
    denominator = np.sum(centred * centred, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(denominator > 0, numerator / np.where(denominator > 0, denominator, 1.0), np.nan)


def window_statistics(windows: np.ndarray, with_steps: bool = False) -> np.ndarray:
    """Per-window mean, sd and range of each feature (and the mean |tick-to-tick change|): (n, 3F or 4F)."""
    columns = [windows.mean(axis=1), windows.std(axis=1), np.ptp(windows, axis=1)]
    if with_steps:
        columns.append(np.abs(np.diff(windows, axis=1)).mean(axis=1))
    return np.concatenate(columns, axis=1)


def two_sample_accuracy(simulated: np.ndarray, real: np.ndarray, seed: int, *, with_steps: bool = False,
                        folds: int = 5) -> float:
    """Cross-validated accuracy of a logistic regression telling simulated from real windows.

    The larger class is subsampled (seeded) to the size of the smaller, so chance is 50 %.
    """
    from sklearn.linear_model import LogisticRegression
    from sklearn.model_selection import StratifiedKFold, cross_val_score
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    n = min(len(simulated), len(real))
    if n < folds:
        raise ValueError(f"two-sample classifier: need at least {folds} windows per class (got {n})")
    rng = stable_rng(seed, "two-sample")
    sim = simulated[np.sort(rng.choice(len(simulated), n, replace=False))]
    rea = real[np.sort(rng.choice(len(real), n, replace=False))]
    x = np.concatenate([window_statistics(sim, with_steps), window_statistics(rea, with_steps)])
    y = np.concatenate([np.zeros(n, dtype=int), np.ones(n, dtype=int)])
    model = make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000))
    split = StratifiedKFold(n_splits=folds, shuffle=True, random_state=int(rng.integers(2**31 - 1)))
    return float(np.mean(cross_val_score(model, x, y, cv=split, scoring="accuracy")))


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
    return {intent: train_hmm(train.by_intent[intent], n_states, config, label=f"{label}: {intent}").params
            for intent in INTENTS}


def cross_recognition(train: Windows, test: Windows, n_states: int, config: HmmTrainingConfig, label: str,
                      models: dict | None = None) -> CrossResult:
    """Train one HMM per intent on ``train`` (or take ``models``, trained so), decide each test window
    by the larger log-likelihood."""
    models = models or train_pair(train, n_states, config, label)
    recall, n_test, correct = {}, {}, 0
    for intent in INTENTS:
        windows = test.by_intent[intent]
        rotation = score_sequences(models["rotation"], windows) > score_sequences(models["translation"], windows)
        hits = int(np.sum(rotation if intent == "rotation" else ~rotation))
        recall[intent], n_test[intent] = hits / len(windows), len(windows)
        correct += hits
    return CrossResult(n_states, correct / sum(n_test.values()), float(np.mean(list(recall.values()))), recall, n_test)


# --- the whole check --------------------------------------------------------------------------------


def validate(sim: SequenceSet, real: SequenceSet, config: HmmTrainingConfig, states: Sequence[int], seed: int,
             subjects: Mapping[str, SequenceSet] | None = None) -> dict:
    """Every check of the module docstring; a JSON-ready document.

    ``subjects`` (the cross-subject campaign's people, by id): the same sim→real, real→sim and
    two-sample checks for each, so the table can say how much the default study's one person is one
    draw among others.

    When the real file's test split is the held-out files (split rule "given test files"), those
    are kept out of everything but their own column: "every real window" is then the train split.
    """
    if sim.features != real.features or sim.window != real.window:
        raise ValueError(f"simulated and real windows differ: features {sim.features} vs {real.features}, "
                         f"L {sim.window} vs {real.window}")
    real_conditions = _conditions(real)
    sim_train, real_all = compared_windows(sim, real, seed)
    sim_test = _balanced_windows(sim, SIM_CONDITIONS, ("test",), seed)
    held_out = real.split_note == GIVEN_TEST_FILES
    real_train = _windows(real, real_conditions, ("train",))
    real_test = _windows(real, real_conditions, ("test",))

    trained: dict[tuple[int, int], dict] = {}  # (id of the training windows, states) → models, trained once
    two_sample = _two_sample_all(sim_train, real_all, seed)

    def rows(train: Windows, test: Windows, name: str) -> list[dict]:
        out = []
        for n in states:
            key = (id(train), n)
            if key not in trained:
                trained[key] = train_pair(train, n, config, f"validation {name}/{n} states")
            result = cross_recognition(train, test, n, config, f"validation {name}/{n} states", trained[key])
            out.append({"n_states": n, "accuracy": result.accuracy, "balanced_accuracy": result.balanced_accuracy,
                        "recall": dict(result.recall), "n_test": dict(result.n_test)})
        return out

    document = {
        "features": list(sim.features),
        "window": sim.window,
        "windows": {"sim_train": sim_train.counts(), "sim_test": sim_test.counts(), "real": real_all.counts(),
                    "real_train": real_train.counts(), "real_test": real_test.counts()},
        "sim_to_real": rows(sim_train, real_all, "sim->real"),
        "real_to_sim": rows(real_all, sim_test, "real->sim"),
        "real_to_real": rows(real_train, real_test, "real->real"),
        # where the real windows' HMMs misjudge the simulated ones: by the robot mode each was recorded in
        "real_to_sim_by_mode": [_recall_by_mode(trained[(id(real_all), n)], sim, n, config) for n in states],
        "two_sample": two_sample["pooled"],
        # One intent at a time: pooled, an error of opposite sign in the two intents (say Fx varying too
        # much in rotation windows and too little in translation ones) cancels in the pooled statistics
        "two_sample_by_intent": {intent: two_sample[intent] for intent in INTENTS},
        "statistics": _statistics(sim_train, real_all, sim.features),
        "targets": TARGETS,
        "config": config.to_json_dict(),
    }
    cut = weakest_push(real_train, sim.features)
    if cut is not None:
        sim_cut = as_cut(sim, cut)
        train_cut = _balanced_windows(sim_cut, SIM_CONDITIONS, ("train",), seed)
        test_cut = _balanced_windows(sim_cut, SIM_CONDITIONS, ("test",), seed)
        if min(train_cut.counts().values()) >= MIN_CUT_WINDOWS and min(test_cut.counts().values()) > 0:
            document["as_cut"] = {
                "feature": "tz", "threshold": cut,
                "windows": {"sim_train": train_cut.counts(), "sim_test": test_cut.counts()},
                "sim_to_real": rows(train_cut, real_all, "sim as cut->real"),
                "real_to_sim": rows(real_all, test_cut, "real->sim as cut"),
            }
            if not held_out:
                document["as_cut"]["train_split_only"] = {
                    "sim_to_real": rows(train_cut, real_train, "sim as cut->real train split"),
                    "real_to_sim": rows(real_train, test_cut, "real train split->sim as cut"),
                }
    if subjects:
        real_models = {n: trained[(id(real_all), n)] for n in states}
        # the train-split checks for each person too (with given test files, real_all already is the train split)
        train_split = None if held_out else (real_train, {n: trained[(id(real_train), n)] for n in states})
        document["subjects"] = {name: _subject_checks(data, real_all, real_models, config, states, seed, name, train_split,
                                                      cut)
                                for name, data in sorted(subjects.items())}
    if held_out:
        document["windows"]["real_held_out"] = real_test.counts()
        document["sim_to_real_held_out"] = rows(sim_train, real_test, "sim->real held out")
    else:  # the out-of-sample column: calibration reads the real train split only (pipeline.calibration)
        document["sim_to_real_test_split"] = rows(sim_train, real_test, "sim->real test split")
        # What a change to the simulator may be judged on: the same checks against the real train
        # split alone (with given test files, "every real window" above already is the train split)
        document["train_split_only"] = {
            "sim_to_real": rows(sim_train, real_train, "sim->real train split"),
            # the real train split's models are real→real's, trained once
            "real_to_sim": rows(real_train, sim_test, "real train split->sim"),
            "two_sample": _two_sample_all(sim_train, real_train, seed),
        }
    return document


def _recall_by_mode(models: dict, sim: SequenceSet, n_states: int, config: HmmTrainingConfig) -> dict:
    """Recall of every simulated test window of each (intent, robot mode), not balanced: the board follows the
    intent when the two agree (rotation intent in rotation mode) and is held where they differ."""
    recall, n_test = {}, {}
    for mode in SIM_CONDITIONS:
        test = Windows({intent: sim.select(conditions=[mode], split="test", intent=intent) for intent in INTENTS})
        if min(test.counts().values()) == 0:  # a small configuration may have none
            continue
        result = cross_recognition(test, test, n_states, config, "", models)
        for intent in INTENTS:
            recall[f"{intent}@{mode}"], n_test[f"{intent}@{mode}"] = result.recall[intent], result.n_test[intent]
    return {"n_states": n_states, "recall": recall, "n_test": n_test}


def _two_sample_all(sim: Windows, real: Windows, seed: int) -> dict:
    """The two-sample classifier pooled and one intent at a time, without and with the steps."""
    out = {"pooled": {"mean_sd_range": two_sample_accuracy(sim.all(), real.all(), seed),
                      "mean_sd_range_steps": two_sample_accuracy(sim.all(), real.all(), seed, with_steps=True)}}
    for intent in INTENTS:
        out[intent] = {"mean_sd_range": two_sample_accuracy(sim.by_intent[intent], real.by_intent[intent], seed),
                       "mean_sd_range_steps": two_sample_accuracy(sim.by_intent[intent], real.by_intent[intent], seed,
                                                                  with_steps=True)}
    return out


def _subject_checks(data: SequenceSet, real_all: Windows, real_models: Mapping[int, dict], config: HmmTrainingConfig,
                    states: Sequence[int], seed: int, name: str,
                    train_split: tuple[Windows, Mapping[int, dict]] | None = None, cut: float | None = None) -> dict:
    """sim→real, real→sim (the real windows' models, trained once) and the two-sample classifier for one simulated
    person; with ``train_split`` (the real train split's windows and models), the same against those alone, and
    with ``cut`` (:func:`weakest_push`) real→sim on the person's test windows cut as the real ones were."""
    train = _balanced_windows(data, SIM_CONDITIONS, ("train",), seed)
    test = _balanced_windows(data, SIM_CONDITIONS, ("test",), seed)
    two_sample = _two_sample_all(train, real_all, seed)
    own = {n: train_pair(train, n, config, f"validation {name}/{n} states") for n in states}  # the person's HMMs
    out = {
        "windows": {"train": train.counts(), "test": test.counts()},
        "sim_to_real": [cross_recognition(train, real_all, n, config, "", own[n]).accuracy for n in states],
        "real_to_sim": [cross_recognition(real_all, test, n, config, "", real_models[n]).accuracy for n in states],
        "two_sample": two_sample["pooled"],
        "two_sample_by_intent": {intent: two_sample[intent] for intent in INTENTS},
    }
    if train_split is not None:
        real_train, train_models = train_split
        out["train_split_only"] = {
            "sim_to_real": [cross_recognition(train, real_train, n, config, "", own[n]).accuracy for n in states],
            "real_to_sim": [cross_recognition(real_train, test, n, config, "", train_models[n]).accuracy for n in states],
            "two_sample": _two_sample_all(train, real_train, seed),
        }
        if cut is not None:
            cut_test = _balanced_windows(as_cut(data, cut), SIM_CONDITIONS, ("test",), seed)
            if min(cut_test.counts().values()) > 0:
                out["train_split_only"]["real_to_sim_as_cut"] = [
                    cross_recognition(real_train, cut_test, n, config, "", train_models[n]).accuracy for n in states]
    return out


def _spread(values: Sequence[float]) -> str:
    """median (min–max) in %."""
    v = 100 * np.asarray(values, dtype=float)
    return f"{np.median(v):.1f} ({v.min():.1f}–{v.max():.1f})"


def _statistics(sim: Windows, real: Windows, features: Sequence[str]) -> dict:
    out = {}
    for intent in INTENTS:
        for source, windows in (("sim", sim.by_intent[intent]), ("real", real.by_intent[intent])):
            # |mean| beside the mean: a feature that flips sign with the direction (tz) has a two-humped mean
            means = windows.mean(axis=1)
            values = {"mean": means, "abs_mean": np.abs(means), "sd": windows.std(axis=1), "lag1": lag1_autocorrelation(windows)}
            for stat, array in values.items():
                for f, feature in enumerate(features):
                    column = array[:, f]
                    column = column[np.isfinite(column)]
                    out.setdefault(stat, {}).setdefault(feature, {}).setdefault(intent, {})[source] = {
                        "median": float(np.median(column)), "q25": float(np.percentile(column, 25)),
                        "q75": float(np.percentile(column, 75))}
    return out


# --- table, figure, files ----------------------------------------------------------------------------


def _pct(value: float) -> str:
    return f"{100 * value:.1f}"


def wilson_half_width(accuracy: float, n: int, confidence: float = 0.95) -> float:
    """Half the width of the Wilson interval of an accuracy over ``n`` independent windows (in points of %)."""
    from scipy.stats import binomtest

    interval = binomtest(round(accuracy * n), n).proportion_ci(confidence_level=confidence, method="wilson")
    return 50.0 * (interval.high - interval.low)


def _sampling_note(document: dict) -> str:
    """How far a row's accuracy may move by the draw of its test windows alone."""
    parts = []
    for key, name in (("sim_to_real", "sim→real"), ("real_to_sim", "real→sim"), ("real_to_real", "real→real")):
        rows = document[key]
        n = sum(rows[0]["n_test"].values())
        accuracy = float(np.median([r["accuracy"] for r in rows]))
        parts.append(f"{name} ±{wilson_half_width(accuracy, n):.1f} points ({n} windows at {100 * accuracy:.1f} %)")
    return ("Sampling: a 95 % Wilson interval about each row's median accuracy, windows taken as independent, spans "
            + "; ".join(parts) + ". Windows of one trial (or one overlap group of the real files) are correlated, "
            "so the true intervals are wider; a difference smaller than these is not a finding. How much the "
            "simulated person's draw moves the rows: the cross-subject rows below, and other seeds.")


def validation_table(document: dict) -> Table:
    states = [row["n_states"] for row in document["sim_to_real"]]
    header = ("Check", *[f"{n} states" for n in states], "Target")
    body = [
        ("sim→real: trained on simulated, tested on real windows (%)", *[_pct(r["accuracy"]) for r in document["sim_to_real"]],
         f"≥ {TARGETS['sim_to_real']:.0f}"),
    ]
    if "sim_to_real_held_out" in document:
        body.append(("sim→real, held-out real files (%)", *[_pct(r["accuracy"]) for r in document["sim_to_real_held_out"]],
                     f"≥ {TARGETS['sim_to_real']:.0f}"))
    if "sim_to_real_test_split" in document:
        body.append(("sim→real, the real test split only (never used for calibration, %)",
                     *[_pct(r["accuracy"]) for r in document["sim_to_real_test_split"]], f"≥ {TARGETS['sim_to_real']:.0f}"))
    body += [
        ("  balanced accuracy (%)", *[_pct(r["balanced_accuracy"]) for r in document["sim_to_real"]], ""),
        ("  recall of translation (%)", *[_pct(r["recall"]["translation"]) for r in document["sim_to_real"]], ""),
        ("real→sim: trained on real, tested on simulated test windows (%)", *[_pct(r["accuracy"]) for r in document["real_to_sim"]],
         f"≥ {TARGETS['real_to_sim']:.0f}"),
        ("  balanced accuracy (%)", *[_pct(r["balanced_accuracy"]) for r in document["real_to_sim"]], ""),
    ]
    cut = document.get("as_cut")
    if cut:
        body += [
            (f"  simulated windows cut as the real ones (|mean Tz| ≥ {cut['threshold']:.2f} N·m): real→sim (%)",
             *[_pct(r["accuracy"]) for r in cut["real_to_sim"]], ""),
            ("  the same cut: sim→real, trained on the cut simulated windows (%)",
             *[_pct(r["accuracy"]) for r in cut["sim_to_real"]], ""),
        ]
    by_mode = document.get("real_to_sim_by_mode") or []
    for mode in SIM_CONDITIONS:
        for intent in INTENTS:
            key = f"{intent}@{mode}"
            if by_mode and all(key in r["recall"] for r in by_mode):
                moving = "the board follows" if intent == mode else "the board held"
                body.append((f"  recall, {intent} intent in {mode} mode ({moving}; every simulated test window, %)",
                             *[_pct(r["recall"][key]) for r in by_mode], ""))
    body += [
        ("real→real: real train split, real test split (reference, %)", *[_pct(r["accuracy"]) for r in document["real_to_real"]], ""),
    ]
    blank = [""] * (len(states) - 1)
    two = document["two_sample"]
    body += [
        ("Two-sample classifier on window mean, sd, range (%, 50 = indistinguishable)", _pct(two["mean_sd_range"]), *blank,
         f"≤ {TARGETS['two_sample']:.0f}"),
        ("  the same plus mean |tick-to-tick change| (%)", _pct(two["mean_sd_range_steps"]), *blank, f"≤ {TARGETS['two_sample']:.0f}"),
    ]
    for intent, one in (document.get("two_sample_by_intent") or {}).items():
        body.append((f"  {intent} windows only: mean, sd, range / plus |tick-to-tick change| (%)",
                     f"{_pct(one['mean_sd_range'])} / {_pct(one['mean_sd_range_steps'])}", *blank, ""))
    train_only = document.get("train_split_only")
    if train_only:
        two_train = train_only["two_sample"]
        body += [
            ("The real train split only (what a change to the simulator may be judged on): sim→real (%)",
             *[_pct(r["accuracy"]) for r in train_only["sim_to_real"]], ""),
            ("  real→sim, trained on the real train split (%)", *[_pct(r["accuracy"]) for r in train_only["real_to_sim"]], ""),
        ]
        if cut and "train_split_only" in cut:
            body += [
                ("  real→sim, simulated windows cut as the real ones (%)",
                 *[_pct(r["accuracy"]) for r in cut["train_split_only"]["real_to_sim"]], ""),
                ("  sim→real, trained on the cut simulated windows (%)",
                 *[_pct(r["accuracy"]) for r in cut["train_split_only"]["sim_to_real"]], ""),
            ]
        body += [
            ("  two-sample, pooled; rotation windows; translation windows: mean, sd, range / plus steps (%)",
             "; ".join(f"{_pct(two_train[k]['mean_sd_range'])} / {_pct(two_train[k]['mean_sd_range_steps'])}"
                       for k in ("pooled", *INTENTS)), *blank, ""),
        ]
    subjects = document.get("subjects") or {}
    if subjects:
        people = list(subjects.values())
        n = len(people)
        body += [
            (f"Across the cross-subject campaign's {n} simulated people, median (min–max): sim→real (%)",
             *[_spread([p["sim_to_real"][k] for p in people]) for k in range(len(states))], ""),
            ("  real→sim (%)", *[_spread([p["real_to_sim"][k] for p in people]) for k in range(len(states))], ""),
            ("  two-sample classifier, mean, sd, range (%)", _spread([p["two_sample"]["mean_sd_range"] for p in people]),
             *blank, ""),
            ("  the same plus mean |tick-to-tick change| (%)",
             _spread([p["two_sample"]["mean_sd_range_steps"] for p in people]), *blank, ""),
        ]
        body += [(f"  two-sample, {intent} windows only: mean, sd, range / plus steps (%)",
                  f"{_spread([p['two_sample_by_intent'][intent]['mean_sd_range'] for p in people])} / "
                  f"{_spread([p['two_sample_by_intent'][intent]['mean_sd_range_steps'] for p in people])}", *blank, "")
                 for intent in INTENTS if all("two_sample_by_intent" in p for p in people)]
        if all("train_split_only" in p for p in people):
            split = [p["train_split_only"] for p in people]
            body += [
                ("  the real train split only: sim→real (%)",
                 *[_spread([q["sim_to_real"][k] for q in split]) for k in range(len(states))], ""),
                ("  the real train split only: real→sim (%)",
                 *[_spread([q["real_to_sim"][k] for q in split]) for k in range(len(states))], ""),
            ]
            if all("real_to_sim_as_cut" in q for q in split):
                body.append(("  the real train split only: real→sim, test windows cut as the real ones (%)",
                             *[_spread([q["real_to_sim_as_cut"][k] for q in split]) for k in range(len(states))], ""))
            body += [(f"  the real train split only: two-sample, {part}: mean, sd, range / plus steps (%)",
                      f"{_spread([q['two_sample'][part]['mean_sd_range'] for q in split])} / "
                      f"{_spread([q['two_sample'][part]['mean_sd_range_steps'] for q in split])}", *blank, "")
                     for part in ("pooled", *INTENTS)]
    counts = {k: " / ".join(str(v[i]) for i in INTENTS) for k, v in document["windows"].items()}
    held = (f" Held-out real files (never used elsewhere): {counts['real_held_out']}." if "real_held_out" in counts else "")
    notes = (
        f"Windows of L = {document['window']} ticks, features {', '.join(document['features'])} (contract frame); "
        f"counts are rotation / translation windows. Simulated: rotation- and translation-mode training campaigns, "
        f"train split {counts['sim_train']}, test split {counts['sim_test']}. Real: the kuka2016 Jahmm files, "
        f"{counts['real']} (real→real: train {counts['real_train']}, test {counts['real_test']}).{held}",
        "HMM pairs trained as the grid cells are (same training configuration); a window is rotation when "
        "LL(rotation) > LL(translation). The two-sample classifier is a standardised logistic regression, "
        "5-fold stratified cross-validation, simulated windows subsampled (seeded) to the number of real ones; "
        "pooled over both intents (the target's row), and one intent at a time, where errors of opposite sign in "
        "the two intents cannot cancel.",
        "Targets are issue 13's acceptance levels. Nothing here is fed back into the simulator by the pipeline; "
        "calibration (table_sim_calibration) reads the real train split only. The test-split row was meant as the "
        "out-of-sample one, but this table was looked at while v0.8's person model was chosen, so for v0.8 and later "
        "it is not untouched. The rows on the real train split only are the ones a change to the simulator is to be "
        "judged on from v0.9.5 on (the windows of every other row include the real test split).",
        _sampling_note(document),
    )
    if cut:
        kept = " and ".join(f"{part} {' / '.join(str(cut['windows'][key][i]) for i in INTENTS)}"
                            for part, key in (("train", "sim_train"), ("test", "sim_test")))
        notes += (f"Cut as the real ones: the real files hold no window whose |mean Tz| is below their weakest train "
                  f"window's, {cut['threshold']:.2f} N·m (the thesis extracted them from the movements and does not say how), while the simulated "
                  "windows cover whole labelled runs, their starts and ends included. These rows leave out the simulated "
                  f"windows weaker than that (cut before the modes are balanced; kept: {kept}), so they compare like "
                  "with like; the target rows stay the ones on every simulated window.",)
    if subjects:
        ids = ", ".join(subjects)
        per_person = int(np.median([np.mean(list(p["windows"]["train"].values())) for p in subjects.values()]))
        default = int(np.mean(list(document["windows"]["sim_train"].values())))
        notes += (f"Cross-subject rows: about {per_person} training windows per intent and person (the default study's "
                  f"person: {default}), so their HMMs are noisier for that reason too. "
                  f"Each person ({ids}; s01 is the default study's, with fewer trials there) is "
                  "drawn from sim.person's ranges by the seed and the id; their rotation- and translation-mode "
                  "training windows (train split, modes balanced) against the same real windows, and the real "
                  "windows' HMMs on their test split. One person's row is one draw: these say how far the person "
                  "model's realism depends on it.",)
    return Table(None, "sim_validation", "Is the simulation real enough? Simulated windows against the real kuka2016 windows",
                 header, tuple(body), notes)


def statistics_table(document: dict) -> Table:
    header = ("Statistic (median over windows)", "Feature", "Intent", "Simulated", "Real", "Simulated vs real",
              "Simulated, q25–q75", "Real, q25–q75")
    names = {"mean": "window mean", "abs_mean": "window |mean|", "sd": "window sd", "lag1": "lag-1 autocorrelation"}
    body = []
    for stat, per_feature in document["statistics"].items():
        for feature, per_intent in per_feature.items():
            for intent, pair in per_intent.items():
                sim, real = pair["sim"]["median"], pair["real"]["median"]
                # Means can sit near zero, so they are compared by difference; spreads by ratio.
                if stat == "mean":
                    versus = f"{sim - real:+.3f}"
                else:
                    versus = f"×{sim / real:.2f}" if real != 0 else "–"
                spread = [f"{pair[source]['q25']:.3f} – {pair[source]['q75']:.3f}" for source in ("sim", "real")]
                body.append((names.get(stat, stat), feature, intent, f"{sim:.3f}", f"{real:.3f}", versus, *spread))
    notes = ("Units: N·m for ty, tz; N for fx; the autocorrelation is dimensionless. Last columns: simulated − real for "
             "means, simulated / real for the others; the quartiles over windows. The window mean of a feature that "
             "flips sign with the movement's direction (tz) has one hump per direction, so its median says little: "
             "the |mean| rows compare its level, and their quartiles how much it varies from window to window. "
             "Simulated: train split of the rotation- and translation-mode campaigns; real: the kuka2016 windows of "
             "the sim→real column. Figure: figure_sim_validation.",)
    return Table(None, "sim_validation_statistics", "Window statistics, simulated beside real", header, tuple(body), notes)


def validation_figure(sim: Windows, real: Windows, features: Sequence[str]):
    """4 × F panels (window mean, |mean|, sd, lag-1 autocorrelation per feature): boxes sim vs real per intent."""
    from matplotlib.figure import Figure

    stats = (("window mean", lambda w: w.mean(axis=1)), ("window |mean|", lambda w: np.abs(w.mean(axis=1))),
             ("window sd", lambda w: w.std(axis=1)), ("lag-1 autocorrelation", lag1_autocorrelation))
    fig = Figure(figsize=(3.4 * len(features) + 0.6, 10.6), layout="constrained")
    axes = fig.subplots(len(stats), len(features), squeeze=False)
    colours = {"sim": "#1F77B4", "real": "#D62728"}
    for r, (name, fn) in enumerate(stats):
        for c, feature in enumerate(features):
            ax = axes[r][c]
            data, positions, face = [], [], []
            for i, intent in enumerate(INTENTS):
                for j, source in enumerate(("sim", "real")):
                    values = fn((sim if source == "sim" else real).by_intent[intent])[:, c]
                    data.append(values[np.isfinite(values)])
                    positions.append(3 * i + j)
                    face.append(colours[source])
            boxes = ax.boxplot(data, positions=positions, widths=0.8, patch_artist=True, showfliers=False)
            for patch, colour in zip(boxes["boxes"], face):
                patch.set_facecolor(colour)
                patch.set_alpha(0.55)
            ax.set_xticks([0.5, 3.5], list(INTENTS))
            unit = "" if name.startswith("lag") else f" ({UNITS.get(feature, '')})"
            ax.set_title(f"{feature}: {name}{unit}", fontsize=9)
            ax.grid(axis="y", alpha=0.3)
    from matplotlib.patches import Patch

    fig.legend([Patch(facecolor=colours[s], alpha=0.55) for s in ("sim", "real")], ["simulated", "real (kuka2016)"],
               loc="outside upper center", ncols=2, fontsize=9)
    return fig


def run(sim_sequences: str | Path, real_sequences: str | Path, out_json: str | Path, table_dir: str | Path,
        figure_stem: str | Path, config: HmmTrainingConfig, states: Sequence[int], seed: int,
        subject_sequences: Sequence[str | Path] = ()) -> dict:
    """Read the sequence files, run :func:`validate`, write the JSON, two tables and the figure.

    ``subject_sequences``: the cross-subject campaign's ``processed/crosssubject/<id>/sequences.parquet``
    (the folder names the person).
    """
    from .figures import save_figure

    sim, real = read_sequences(sim_sequences), read_sequences(real_sequences)
    subjects = {Path(p).parent.name: read_sequences(p) for p in subject_sequences}
    document = validate(sim, real, config, states, seed, subjects)
    document["sources"] = {"simulated": Path(sim_sequences).as_posix(), "real": Path(real_sequences).as_posix()}
    table_dir = Path(table_dir)
    write_table(validation_table(document), table_dir / "table_sim_validation")
    write_table(statistics_table(document), table_dir / "table_sim_validation_statistics")
    fig = validation_figure(*compared_windows(sim, real, seed), sim.features)
    try:
        save_figure(fig, figure_stem)
    finally:
        fig.clear()
    write_bytes_atomic(Path(out_json), (json.dumps(document, indent=2, sort_keys=True) + "\n").encode("utf-8"))
    return document
