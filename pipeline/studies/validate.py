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
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import polars as pl

from pipeline.core.atomic import write_bytes_atomic
from pipeline.core.errors import PipelineError
from pipeline.models.hmm import HmmTrainingConfig, train_hmm
from pipeline.io.kuka2016 import GIVEN_TEST_FILES
from pipeline.models.scoring import score_sequences
from pipeline.io.sequences import SequenceSet, read_sequences
from pipeline.io.segment import stable_rng
from pipeline.core.tables import Table, write_table

log = logging.getLogger(__name__)

INTENTS = ("rotation", "translation")
SIM_CONDITIONS = ("rotation", "translation")  # the rotation- and translation-mode training campaigns
UNITS = {"fx": "N", "fy": "N", "fz": "N", "tx": "N·m", "ty": "N·m", "tz": "N·m"}
# The project's acceptance levels for the simulation (%), printed beside each check: at least, at least, at most.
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
    """The two sides the window statistics and the figure compare: the simulated train split (modes balanced
    per intent) and the real train split, the real windows that may serve calibration."""
    return (_balanced_windows(sim, SIM_CONDITIONS, ("train",), seed),
            _windows(real, _conditions(real), ("train",)))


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
    """Every check of the module docstring and the :func:`verdict`; a JSON-ready document.

    ``out_of_sample``: the checks on the real test split (the targets); ``reference``: real→real;
    ``in_sample``: the same checks on the real train split (``train_split``) and, unless the test split
    is held-out files, on every real window (``every_window``): calibration windows, labelled so.
    ``subjects`` (the cross-subject campaign's people, by id): the out-of-sample and train-split checks
    for each, so the table can say how much the default study's one person is one draw among others.
    """
    if sim.features != real.features or sim.window != real.window:
        raise ValueError(f"simulated and real windows differ: features {sim.features} vs {real.features}, "
                         f"L {sim.window} vs {real.window}")
    real_conditions = _conditions(real)
    held_out = real.split_note == GIVEN_TEST_FILES
    sim_train = _balanced_windows(sim, SIM_CONDITIONS, ("train",), seed)
    sim_test = _balanced_windows(sim, SIM_CONDITIONS, ("test",), seed)
    real_train = _windows(real, real_conditions, ("train",))
    real_test = _windows(real, real_conditions, ("test",))
    if min(real_test.counts().values()) == 0 or min(real_train.counts().values()) == 0:
        raise PipelineError(real.source, "split", f"expected real windows of both intents in the train and the test "
                            f"split, got train {real_train.counts()}, test {real_test.counts()}")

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
            out.append({"n_states": n, "accuracy": result.accuracy, "balanced_accuracy": result.balanced_accuracy,
                        "recall": dict(result.recall), "n_test": dict(result.n_test)})
        return out

    test_models = models(real_test, "real test split")
    document = {
        "features": list(sim.features),
        "window": sim.window,
        "real_test_split": "the held-out files" if held_out else "the seeded 2:1 split of the training files",
        "windows": {"sim_train": sim_train.counts(), "sim_test": sim_test.counts(), "real_train": real_train.counts(),
                    "real_test": real_test.counts()},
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
        real_all = _windows(real, real_conditions, ("train", "test"))
        document["windows"]["real_all"] = real_all.counts()
        document["in_sample"]["every_window"] = {
            "sim_to_real": rows(sim_train, real_all, "sim->real every window"),
            "real_to_sim": rows(real_all, sim_test, "real every window->sim"),
            "two_sample": _two_sample_all(sim_train, real_all, seed),
        }
    cut = weakest_push(real_train, sim.features)
    if cut is not None:
        sim_cut = as_cut(sim, cut)
        train_cut = _balanced_windows(sim_cut, SIM_CONDITIONS, ("train",), seed)
        test_cut = _balanced_windows(sim_cut, SIM_CONDITIONS, ("test",), seed)
        if min(train_cut.counts().values()) >= MIN_CUT_WINDOWS and min(test_cut.counts().values()) > 0:
            document["as_cut"] = {"feature": "tz", "threshold": cut,
                                  "windows": {"sim_train": train_cut.counts(), "sim_test": test_cut.counts()}}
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
        document["subjects"] = {name: _subject_checks(data, (real_test, test_models), (real_train, train_models),
                                                      config, states, seed, name, cut)
                                for name, data in sorted(subjects.items())}
    document["verdict"] = verdict(document)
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


def _subject_checks(data: SequenceSet, test_split: tuple[Windows, Mapping[int, dict]],
                    train_split: tuple[Windows, Mapping[int, dict]], config: HmmTrainingConfig,
                    states: Sequence[int], seed: int, name: str, cut: float | None = None) -> dict:
    """One simulated person: sim→real, real→sim (the real windows' models, trained once) and the two-sample
    classifier against the real test split (``test_split``: its windows and models) and, in-sample, against
    the real train split; with ``cut`` (:func:`weakest_push`) real→sim on the person's test windows cut as
    the real ones were too."""
    train = _balanced_windows(data, SIM_CONDITIONS, ("train",), seed)
    test = _balanced_windows(data, SIM_CONDITIONS, ("test",), seed)
    own = {n: train_pair(train, n, config, f"validation {name}/{n} states") for n in states}  # the person's HMMs
    cut_test = None
    if cut is not None:
        cut_test = _balanced_windows(as_cut(data, cut), SIM_CONDITIONS, ("test",), seed)
        if min(cut_test.counts().values()) == 0:
            cut_test = None

    def checks(real: Windows, real_models: Mapping[int, dict]) -> dict:
        out = {
            "sim_to_real": [cross_recognition(train, real, n, config, "", own[n]).accuracy for n in states],
            "real_to_sim": [cross_recognition(real, test, n, config, "", real_models[n]).accuracy for n in states],
            "two_sample": _two_sample_all(train, real, seed),
        }
        if cut_test is not None:
            out["real_to_sim_as_cut"] = [cross_recognition(real, cut_test, n, config, "", real_models[n]).accuracy
                                         for n in states]
        return out

    return {"windows": {"train": train.counts(), "test": test.counts()},
            "out_of_sample": checks(*test_split), "in_sample": {"train_split": checks(*train_split)}}


# --- the verdict -------------------------------------------------------------------------------------


def _counts(counts: Mapping[str, int]) -> str:
    return " / ".join(str(counts[i]) for i in INTENTS)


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
            ("sim_to_real", "sim→real: HMMs trained on the simulated windows recognise the real ones",
             f"{real}, {_counts(windows['real_test'])}"),
            ("real_to_sim", "real→sim: HMMs trained on the real windows recognise the simulated ones",
             f"trained on {real}, {_counts(windows['real_test'])}; tested on the simulated test windows, "
             f"{_counts(windows['sim_test'])}")):
        values = [_percent(r["accuracy"]) for r in oos[key]]
        target = targets[key]
        passing = sum(v >= target for v in values)
        median = float(np.median(values))
        checks.append({"key": key, "check": name, "windows": where, "value": median, "target": target, "at_least": True,
                       "passes": bool(median >= target), "per_state_count": values,
                       "state_counts": [r["n_states"] for r in oos[key]], "state_counts_passing": int(passing)})
    for intent in INTENTS:
        value = _percent(oos["two_sample"][intent]["mean_sd_range"])
        target = targets["two_sample"]
        checks.append({"key": f"two_sample_{intent}", "intent": intent,
                       "check": f"two-sample classifier, {intent} windows: tells simulated from real (window mean, sd, "
                                "range; 50 = indistinguishable)",
                       "windows": f"{real}, {windows['real_test'][intent]} {intent} windows (against as many simulated)",
                       "value": value, "target": target, "at_least": False, "passes": bool(value <= target)})
    passed = sum(c["passes"] for c in checks)
    return {"checks": checks, "passed": int(passed), "n": len(checks), "sentence": _sentence(checks, passed)}


def _sentence(checks: Sequence[Mapping], passed: int) -> str:
    n = len(checks)
    head = (f"The simulation passes all {n} out-of-sample checks" if passed == n
            else f"The simulation passes none of the {n} out-of-sample checks" if passed == 0
            else f"The simulation passes {passed} of {n} out-of-sample checks")
    failed = [c for c in checks if not c["passes"]]
    clauses = []
    by_key = {c["key"]: c for c in failed}
    if "sim_to_real" in by_key:
        c = by_key["sim_to_real"]
        clauses.append(f"HMMs trained on simulated windows recognise {c['value']:.0f} % of the real test windows "
                       f"(median over state counts; target ≥ {c['target']:.0f})")
    if "real_to_sim" in by_key:
        c = by_key["real_to_sim"]
        clauses.append(f"HMMs trained on the real test windows recognise {c['value']:.0f} % of the simulated ones "
                       f"(median over state counts; target ≥ {c['target']:.0f})")
    two = [c for c in failed if c["key"].startswith("two_sample")]
    if two:
        at = " and ".join(f"{c['value']:.0f} % for {c['intent']} windows" for c in two)
        clauses.append(f"a classifier tells simulated from real windows apart one intent at a time, at {at} "
                       f"(target ≤ {two[0]['target']:.0f})")
    return head + ("; " + "; ".join(clauses) if clauses else "") + "."


def verdict_table(document: Mapping) -> Table:
    """The verdict (:func:`verdict`) as a small table: one row per out-of-sample check."""
    found = document["verdict"]
    body = []
    for c in found["checks"]:
        sign = "≥" if c["at_least"] else "≤"
        if "per_state_count" in c:
            values = c["per_state_count"]
            value = (f"median {c['value']:.1f} % ({min(values):.1f}–{max(values):.1f} over {len(values)} state "
                     "counts)")
            result = (f"{'passes' if c['passes'] else 'fails'}: {c['state_counts_passing']} of {len(values)} state "
                      f"counts {sign} {c['target']:.0f}")
        else:
            value = f"{c['value']:.1f} %"
            result = "passes" if c["passes"] else "fails"
        body.append((c["check"], c["windows"], value, f"{sign} {c['target']:.0f} %", result))
    pooled = document["out_of_sample"]["two_sample"]["pooled"]["mean_sd_range"]
    notes = (
        found["sentence"],
        f"Out of sample: every check uses the real windows of the test split ({document['real_test_split']}), which "
        "no calibration, selection or tuning of the simulated person and sensor reads (those read the real train "
        "split; the robot's identification leaves the log's ticks in test-split windows out); the simulated windows "
        "are the rotation- and translation-mode training campaigns (HMMs trained on their train split, tested on "
        "their test split). Targets: the project's acceptance levels for the simulation (sim→real ≥ "
        f"{TARGETS['sim_to_real']:.0f} %, real→sim ≥ {TARGETS['real_to_sim']:.0f} %, two-sample classifier ≤ "
        f"{TARGETS['two_sample']:.0f} %).",
        "Rule: a check over the numbers of HMM states passes when the median over the state counts meets its target; "
        "the verdict says how many state counts do. The two-sample classifier is checked one intent at a time; "
        f"pooled over both intents it is {100 * pooled:.1f} %, not a check, since errors of opposite sign in the "
        "two intents cancel there. Every row in full, and the in-sample rows: table_sim_validation.",
    )
    return Table(None, "sim_validation_verdict", "Does the simulation pass for real? The out-of-sample checks",
                 ("Check", "Windows", "This run", "Target", "Verdict"), tuple(body), notes, align="lllll")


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
    oos, reference = document["out_of_sample"], document["reference"]
    for rows, name in ((oos["sim_to_real"], "sim→real"), (oos["real_to_sim"], "real→sim"),
                       (reference["real_to_real"], "real→real")):
        n = sum(rows[0]["n_test"].values())
        accuracy = float(np.median([r["accuracy"] for r in rows]))
        parts.append(f"{name} ±{wilson_half_width(accuracy, n):.1f} points ({n} windows at {100 * accuracy:.1f} %)")
    for intent in INTENTS:
        n = 2 * min(document["windows"]["real_test"][intent], document["windows"]["sim_train"][intent])
        accuracy = oos["two_sample"][intent]["mean_sd_range"]
        parts.append(f"two-sample, {intent} ±{wilson_half_width(accuracy, n):.1f} points ({n} windows at "
                     f"{100 * accuracy:.1f} %)")
    return ("Sampling: a 95 % Wilson interval about each target row's median, windows taken as independent, spans "
            + "; ".join(parts) + ". Windows of one trial (or one overlap group of the real files) are correlated, "
            "so the true intervals are wider; a difference smaller than these is not a finding. How much the "
            "simulated person's draw moves the rows: the cross-subject rows below, and other seeds.")


IN_SAMPLE = "in-sample (calibration windows)"


def _reference_note(document: dict) -> str:
    """Whether real→sim's HMMs, trained on the real test split's fewer windows, are weaker models of real windows:
    their median on the real train split against the train split's HMMs' median on the test split, within the
    latter's sampling interval (:func:`wilson_half_width`) or below it."""
    def median(rows: Sequence[Mapping]) -> float:
        return float(np.median([100 * r["accuracy"] for r in rows]))

    reference, oos = document["reference"], document["out_of_sample"]
    train = document["in_sample"]["train_split"]
    reverse, forward = median(reference["real_test_to_real_train"]), median(reference["real_to_real"])
    n = sum(reference["real_to_real"][0]["n_test"].values())
    weaker = reverse < forward - wilson_half_width(forward / 100, n)
    verdict = ("weaker models of real windows, so part of the real→sim row's shortfall may be theirs" if weaker else
               "no weaker models of real windows (within the sampling interval)")
    return (f"real→sim's HMMs are trained on the real test split ({_counts(document['windows']['real_test'])} windows; "
            f"the train split has {_counts(document['windows']['real_train'])}): on the real train split they score "
            f"{reverse:.1f} % (median over state counts), the train split's HMMs {forward:.1f} % on the test split, so "
            f"they are {verdict}. On the simulated test windows they score {median(oos['real_to_sim']):.1f} %, the "
            f"train split's HMMs {median(train['real_to_sim']):.1f} % (in-sample).")


def _two_sample_cells(two: Mapping, parts: Sequence[str] = ("pooled", *INTENTS)) -> str:
    """"a / b; c / d; …": mean, sd, range / plus steps, for each part."""
    return "; ".join(f"{_pct(two[k]['mean_sd_range'])} / {_pct(two[k]['mean_sd_range_steps'])}" for k in parts)


def validation_table(document: dict) -> Table:
    oos, reference, in_sample = document["out_of_sample"], document["reference"], document["in_sample"]
    states = [row["n_states"] for row in oos["sim_to_real"]]
    header = ("Check", *[f"{n} states" for n in states], "Target")
    blank = [""] * (len(states) - 1)
    counts = {k: " / ".join(str(v[i]) for i in INTENTS) for k, v in document["windows"].items()}
    real_test = f"the real test split ({counts['real_test']})"

    def accuracy(rows: Sequence[Mapping], key: str = "accuracy") -> list[str]:
        return [_pct(r[key]) for r in rows]

    body = [
        (f"sim→real: trained on simulated, tested on {real_test}, out of sample (%)", *accuracy(oos["sim_to_real"]),
         f"≥ {TARGETS['sim_to_real']:.0f}"),
        ("  balanced accuracy (%)", *accuracy(oos["sim_to_real"], "balanced_accuracy"), ""),
        ("  recall of translation (%)", *[_pct(r["recall"]["translation"]) for r in oos["sim_to_real"]], ""),
        (f"real→sim: trained on {real_test}, tested on the simulated test windows, out of sample (%)",
         *accuracy(oos["real_to_sim"]), f"≥ {TARGETS['real_to_sim']:.0f}"),
        ("  balanced accuracy (%)", *accuracy(oos["real_to_sim"], "balanced_accuracy"), ""),
    ]
    for mode in SIM_CONDITIONS:
        for intent in INTENTS:
            key = f"{intent}@{mode}"
            by_mode = oos.get("real_to_sim_by_mode") or []
            if by_mode and all(key in r["recall"] for r in by_mode):
                moving = "the board follows" if intent == mode else "the board held"
                body.append((f"  recall, {intent} intent in {mode} mode ({moving}; the real test split's HMMs, every "
                             "simulated test window, %)", *[_pct(r["recall"][key]) for r in by_mode], ""))
    cut = document.get("as_cut")
    if cut:
        body += [
            (f"  simulated windows cut as the real ones (|mean Tz| ≥ {cut['threshold']:.2f} N·m): real→sim, the real "
             "test split's HMMs (%)", *accuracy(oos["as_cut"]["real_to_sim"]), ""),
            ("  the same cut: sim→real, trained on the cut simulated windows, tested on the real test split (%)",
             *accuracy(oos["as_cut"]["sim_to_real"]), ""),
        ]
    body += [
        ("real→real: trained on the real train split, tested on the real test split (reference, %)",
         *accuracy(reference["real_to_real"]), ""),
        ("  the reverse: trained on the real test split (real→sim's HMMs), tested on the real train split (%)",
         *accuracy(reference["real_test_to_real_train"]), ""),
    ]
    two = oos["two_sample"]
    for intent in INTENTS:
        body.append((f"Two-sample classifier, {intent} windows, the real test split ({document['windows']['real_test'][intent]} "
                     "windows): mean, sd, range (%, 50 = indistinguishable)", _pct(two[intent]["mean_sd_range"]), *blank,
                     f"≤ {TARGETS['two_sample']:.0f}"))
    body += [
        ("  both intents pooled (errors of opposite sign in the two intents cancel: not a check, %)",
         _pct(two["pooled"]["mean_sd_range"]), *blank, ""),
        ("  plus mean |tick-to-tick change|: rotation; translation; pooled (%)",
         "; ".join(_pct(two[k]["mean_sd_range_steps"]) for k in (*INTENTS, "pooled")), *blank, ""),
    ]
    train = in_sample["train_split"]
    every = in_sample.get("every_window")
    if every:
        body += [
            (f"sim→real, tested on every real window ({counts['real_all']}), {IN_SAMPLE} (%)",
             *accuracy(every["sim_to_real"]), ""),
            (f"  real→sim, trained on every real window, {IN_SAMPLE} (%)", *accuracy(every["real_to_sim"]), ""),
            (f"  two-sample, every real window, pooled; rotation; translation: mean, sd, range / plus steps, {IN_SAMPLE} (%)",
             _two_sample_cells(every["two_sample"]), *blank, ""),
        ]
    body += [
        (f"sim→real, tested on the real train split ({counts['real_train']}), {IN_SAMPLE} (%)",
         *accuracy(train["sim_to_real"]), ""),
        (f"  real→sim, trained on the real train split, {IN_SAMPLE} (%)", *accuracy(train["real_to_sim"]), ""),
    ]
    if "as_cut" in train:
        body += [
            (f"  real→sim, simulated windows cut as the real ones, {IN_SAMPLE} (%)",
             *accuracy(train["as_cut"]["real_to_sim"]), ""),
            (f"  sim→real, trained on the cut simulated windows, {IN_SAMPLE} (%)",
             *accuracy(train["as_cut"]["sim_to_real"]), ""),
        ]
    body.append((f"  two-sample, the real train split, pooled; rotation; translation: mean, sd, range / plus steps, "
                 f"{IN_SAMPLE} (%)", _two_sample_cells(train["two_sample"]), *blank, ""))
    subjects = document.get("subjects") or {}
    if subjects:
        people = list(subjects.values())
        out = [p["out_of_sample"] for p in people]
        ins = [p["in_sample"]["train_split"] for p in people]
        k_states = range(len(states))
        body += [
            (f"Across the cross-subject campaign's {len(people)} simulated people, median (min–max), the real test "
             "split: sim→real (%)", *[_spread([q["sim_to_real"][k] for q in out]) for k in k_states], ""),
            ("  real→sim, trained on the real test split (%)",
             *[_spread([q["real_to_sim"][k] for q in out]) for k in k_states], ""),
        ]
        if all("real_to_sim_as_cut" in q for q in out):
            body.append(("  real→sim, the person's test windows cut as the real ones (%)",
                         *[_spread([q["real_to_sim_as_cut"][k] for q in out]) for k in k_states], ""))
        body += [(f"  two-sample, {part} windows: mean, sd, range / plus steps (%)" if part != "pooled" else
                  "  two-sample, both intents pooled: mean, sd, range / plus steps (%)",
                  f"{_spread([q['two_sample'][part]['mean_sd_range'] for q in out])} / "
                  f"{_spread([q['two_sample'][part]['mean_sd_range_steps'] for q in out])}", *blank, "")
                 for part in (*INTENTS, "pooled")]
        body += [
            (f"  the real train split, {IN_SAMPLE}: sim→real (%)",
             *[_spread([q["sim_to_real"][k] for q in ins]) for k in k_states], ""),
            (f"  the real train split, {IN_SAMPLE}: real→sim (%)",
             *[_spread([q["real_to_sim"][k] for q in ins]) for k in k_states], ""),
        ]
        if all("real_to_sim_as_cut" in q for q in ins):
            body.append((f"  the real train split, {IN_SAMPLE}: real→sim, test windows cut as the real ones (%)",
                         *[_spread([q["real_to_sim_as_cut"][k] for q in ins]) for k in k_states], ""))
        body += [(f"  the real train split, {IN_SAMPLE}: two-sample, {part}: mean, sd, range / plus steps (%)",
                  f"{_spread([q['two_sample'][part]['mean_sd_range'] for q in ins])} / "
                  f"{_spread([q['two_sample'][part]['mean_sd_range_steps'] for q in ins])}", *blank, "")
                 for part in ("pooled", *INTENTS)]
    every_note = (f"; every real window: {counts['real_all']}" if "real_all" in counts else "")
    notes = (
        f"Windows of L = {document['window']} ticks, features {', '.join(document['features'])} (contract frame); "
        f"counts are rotation / translation windows. Simulated: rotation- and translation-mode training campaigns, "
        f"train split {counts['sim_train']}, test split {counts['sim_test']}. Real: the kuka2016 Jahmm files, "
        f"train split {counts['real_train']}, test split {counts['real_test']} ({document['real_test_split']})"
        f"{every_note}.",
        "Out of sample: the rows on the real test split, which no calibration, selection or tuning of the simulated "
        "person and sensor reads; the target rows are these. In-sample (calibration windows): the rows on the real "
        "train split, from which the person's forearm slope, grasp, lifts and the cut's threshold were calibrated "
        "(table_sim_calibration), and on every real window (two thirds of them the train split's); they say how well "
        "the calibration fits, not whether the simulation passes for real. The verdict: table_sim_validation_verdict.",
        "HMM pairs trained as the grid cells are (same training configuration); a window is rotation when "
        "LL(rotation) > LL(translation). The two-sample classifier is a standardised logistic regression, "
        "5-fold stratified cross-validation, simulated windows subsampled (seeded) to the number of real ones; "
        "one intent at a time (the target's rows) and pooled over both intents, where errors of opposite sign in "
        "the two intents cancel. Targets: the project's acceptance levels for the simulation. Nothing here is fed "
        "back into the simulator by the pipeline.",
        _reference_note(document),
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
                  "training windows (train split, modes balanced) against the real test split (and, in-sample, the "
                  "real train split), and the real windows' HMMs on their test split. One person's row is one draw: "
                  "these say how far the person model's realism depends on it.",)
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
             "the train split (calibration windows: a diagnostic for changing the simulator, so it reads no test "
             "window). Figure: figure_sim_validation.",)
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
