"""Beyond the HMM pair on the real windows: other classifier families, chosen as the variants are.

The thesis recognised intent with a pair of generative HMMs compared by likelihood (Table 8: 95.8 %
with 5 states, L = 25). Here other families decide the same windows, each at window lengths of the last
L = 5…25 ticks of a window:

- ``stats_logistic``: per feature the window's mean, sd, minimum, maximum and last − first,
  standardised, into a logistic regression (scikit-learn);
- ``stats_boosting``: the same statistics into gradient-boosted trees (scikit-learn's
  ``HistGradientBoostingClassifier``);
- ``hmm_posteriors``: an HMM pair (3 states, full covariance, the features standardised) trained
  on the fit windows; each window becomes its two per-tick log-likelihoods and the two models'
  mean state posteriors, into a logistic regression (a discriminative step on generative models);

(A random-convolution-kernel family, MiniRocket, is not among them: aeon's numba needs numpy < 2.4,
which the SLURM executor plugin's numpy ≥ 2.4.5 excludes from one environment.)

**Honest selection**, the variants' own (:mod:`pipeline.studies.variants`): the same train windows,
groups and grouped stratified folds; ``cv_accuracy`` is the balanced accuracy of the pooled
out-of-fold decisions, with the folds' own balanced accuracies for its spread; each family's window is
the one with the best cv_accuracy (ties → shorter), the chosen family the best of those (ties → the
first listed). Only then is every (family, L) fitted on the whole train split and the test split
decided once: no choice reads it.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from fractions import Fraction
from pathlib import Path

import numpy as np

from pipeline.core.catalog import TICK_MS
from pipeline.core.errors import PipelineError
from pipeline.core.tables import Table
from pipeline.core.trial import LABELLED_INTENTS
from pipeline.io.segment import stable_rng
from pipeline.io.sequences import SequenceSet, read_sequences
from pipeline.models.hmm import HmmTrainingConfig, to_hmmlearn, train_hmm
from pipeline.models.scoring import score_sequences
from pipeline.models.variant_file import THESIS_ACCURACY, pct
from pipeline.studies.variant_family import RAW_FEATURES, VARIANT_TRAINING, Scaler, balanced_accuracy_of_decisions
from pipeline.studies.variants import TrainWindows, check_study_arguments, grouped_folds, train_windows, write_study_outputs

log = logging.getLogger(__name__)

FAMILIES_FORMAT = "pipeline.families/1"
WINDOWS = (5, 10, 15, 20, 25)
HMM_STATES = 3


# --- the families: fit on windows (n, L, F) and intents, then decide "rotation?" -------------------------------


def summary_features(windows: np.ndarray) -> np.ndarray:
    """Per feature the mean, sd, minimum, maximum and last − first of each window: shape (n, 5·F)."""
    parts = (windows.mean(axis=1), windows.std(axis=1), windows.min(axis=1), windows.max(axis=1), windows[:, -1] - windows[:, 0])
    return np.concatenate(parts, axis=1)


def _standardise(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Column means and sds of a feature matrix (n, k); a constant column keeps sd 1."""
    mean = x.mean(axis=0)
    sd = x.std(axis=0)
    return mean, np.where(sd > 0, sd, 1.0)


def _stats_logistic(seed: int, config: HmmTrainingConfig):
    from sklearn.linear_model import LogisticRegression

    def fit(windows: np.ndarray, rotation: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        x = summary_features(windows)
        mean, sd = _standardise(x)
        model = LogisticRegression(max_iter=2000).fit((x - mean) / sd, rotation)
        return lambda w: model.predict((summary_features(w) - mean) / sd).astype(bool)

    return fit


def _stats_boosting(seed: int, config: HmmTrainingConfig):
    from sklearn.ensemble import HistGradientBoostingClassifier

    def fit(windows: np.ndarray, rotation: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        # leaves of at least 5 windows (scikit-learn's default 20 leaves a fold of ~100 windows few splits)
        model = HistGradientBoostingClassifier(
            min_samples_leaf=5, random_state=int(stable_rng(seed, "families-boosting").integers(2**31 - 1))
        )
        model.fit(summary_features(windows), rotation)
        return lambda w: model.predict(summary_features(w)).astype(bool)

    return fit


def _posterior_features(params, x: np.ndarray) -> np.ndarray:
    """Per window: the per-tick log-likelihood under the model and its mean state posteriors."""
    model = to_hmmlearn(params, params="")
    n, length, n_features = x.shape
    posteriors = model.predict_proba(x.reshape(-1, n_features), np.full(n, length)).reshape(n, length, -1).mean(axis=1)
    ll = score_sequences(params, x) / length
    return np.column_stack([ll, posteriors])


def _hmm_posteriors(seed: int, config: HmmTrainingConfig):
    from sklearn.linear_model import LogisticRegression

    def fit(windows: np.ndarray, rotation: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        scaler = Scaler.fit(windows, standardise=True)
        x = scaler.apply(windows)
        pair = {
            intent: train_hmm(x[rotation == (intent == "rotation")], HMM_STATES, config, label=f"families: {intent}").params
            for intent in LABELLED_INTENTS
        }

        def features(w: np.ndarray) -> np.ndarray:
            z = scaler.apply(w)
            return np.column_stack([_posterior_features(pair[i], z) for i in LABELLED_INTENTS])

        train_features = features(windows)
        f_mean, f_sd = _standardise(train_features)
        model = LogisticRegression(max_iter=2000).fit((train_features - f_mean) / f_sd, rotation)
        return lambda w: model.predict((features(w) - f_mean) / f_sd).astype(bool)

    return fit


@dataclass(frozen=True)
class Family:
    name: str
    about: str
    build: Callable[[int, HmmTrainingConfig], Callable]  # (seed, config) → fit(windows, rotation?) → decide


FAMILIES: tuple[Family, ...] = (
    Family("stats_logistic", "window statistics, logistic regression", _stats_logistic),
    Family("stats_boosting", "window statistics, gradient-boosted trees", _stats_boosting),
    Family("hmm_posteriors", f"HMM pair ({HMM_STATES} states) log-likelihoods and posteriors, logistic regression", _hmm_posteriors),
)


# --- selection on the train split, then the test split once ----------------------------------------------------


def cross_validate_family(
    family: Family, window: int, train: TrainWindows, folds: Sequence[np.ndarray], config: HmmTrainingConfig, seed: int
) -> tuple[Fraction, list[float]]:
    """Pooled out-of-fold balanced accuracy and each fold's own, on the last ``window`` ticks of the train windows."""
    x = train.raw[:, -window:]
    rotation = train.intents == "rotation"
    decided = np.zeros(len(rotation), dtype=bool)
    per_fold = []
    for held in folds:
        fit = np.setdiff1d(np.arange(len(rotation)), held)
        decide = family.build(seed, config)(x[fit], rotation[fit])
        decided[held] = decide(x[held])
        per_fold.append(float(balanced_accuracy_of_decisions(train.intents[held], decided[held])))
    return balanced_accuracy_of_decisions(train.intents, decided), per_fold


def run_families(
    data: SequenceSet, config: HmmTrainingConfig, *, n_folds: int = 3, seed: int | None = None, windows: Sequence[int] = WINDOWS
) -> dict:
    """Cross-validate every (family, window) on the train split, choose, then score each on the test split once."""
    seed = config.seed if seed is None else seed
    if data.features != RAW_FEATURES:
        raise PipelineError(data.source, "metadata.features", f"expected {list(RAW_FEATURES)}, got {list(data.features)}")
    split, intents = data.frame["split"].to_numpy(), data.frame["intent"].to_numpy()
    for s in ("train", "test"):
        for i in LABELLED_INTENTS:
            if not np.any((split == s) & (intents == i)):
                raise PipelineError(data.source, "split", f"expected {s} windows of intent {i!r}, got none")
    train = train_windows(data)
    folds = grouped_folds(train, n_folds, seed)
    test_raw, test_intents = data.arrays[split == "test"], intents[split == "test"]
    rows = []
    for family in FAMILIES:
        for window in (w for w in windows if w <= data.window):
            cv, per_fold = cross_validate_family(family, window, train, folds, config, seed)
            decide = family.build(seed, config)(train.raw[:, -window:], train.intents == "rotation")
            test = balanced_accuracy_of_decisions(test_intents, decide(test_raw[:, -window:]))
            rows.append(
                {
                    "family": family.name,
                    "window": window,
                    "cv_accuracy": float(cv),
                    "cv_folds": per_fold,
                    "cv_sd": float(np.std(per_fold, ddof=1)),
                    "test_accuracy": float(test),
                }
            )
            log.info("%s L=%d: cv %.3f, test %.3f", family.name, window, float(cv), float(test))
    best_of = {}
    for family in FAMILIES:
        mine = [r for r in rows if r["family"] == family.name]
        best_of[family.name] = min(mine, key=lambda r: (-r["cv_accuracy"], r["window"]))
    chosen = min(best_of.values(), key=lambda r: -r["cv_accuracy"])  # min keeps the first of equals
    for r in rows:
        r["family_choice"] = r is best_of[r["family"]]
        r["chosen"] = r is chosen
    return {
        "format": FAMILIES_FORMAT,
        "source": data.source.name,
        "split": data.split_note or f"split column of {data.source.name}",
        "n_folds": n_folds,
        "seed": seed,
        "windows": {s: {i: int(np.sum((split == s) & (intents == i))) for i in LABELLED_INTENTS} for s in ("train", "test")},
        "families": {f.name: f.about for f in FAMILIES},
        "rows": rows,
        "chosen": {k: chosen[k] for k in ("family", "window", "cv_accuracy", "cv_sd", "test_accuracy")},
        "thesis": {"accuracy_percent": THESIS_ACCURACY, "window": 25, "table": 8},
    }


# --- table, figure, files ----------------------------------------------------------------------------------


def families_table(document: dict, dataset: str = "kuka2016") -> Table:
    rows = tuple(
        (
            r["family"],
            str(r["window"]),
            f"{r['window'] * TICK_MS}",
            pct(r["cv_accuracy"]),
            pct(r["cv_sd"]),
            pct(r["test_accuracy"]),
            "chosen" if r["chosen"] else ("its best L" if r["family_choice"] else ""),
        )
        for r in document["rows"]
    )
    c = document["chosen"]
    beats = c["test_accuracy"] * 100 > document["thesis"]["accuracy_percent"]
    notes = (
        "Beyond the thesis: classifier families other than the HMM pair's likelihood comparison, on the real windows. "
        + " ".join(f"{name}: {about}." for name, about in document["families"].items()),
        f"Each at the last L ticks of the {dataset} windows, cross-validated on the train split only ({document['n_folds']}-fold, "
        "grouped by overlapping windows and trials, stratified by intent, seeded: the variants' folds); cv = balanced "
        "accuracy of the pooled out-of-fold decisions, cv sd = the spread of the folds' own; each family's best L and the "
        "chosen family by cv alone; every row then fitted on the whole train split and the test split decided once "
        f"({document['split']}).",
        f"Chosen: {c['family']} at L = {c['window']} (cv {pct(c['cv_accuracy'])} ± {pct(c['cv_sd'])} %, test {pct(c['test_accuracy'])} %); "
        f"the thesis' Table 8: {THESIS_ACCURACY} % (2HMMs_RotTra, 5 states, L = 25, on its own test files). "
        + ("The chosen family beats it on this test split." if beats else "No chosen family beats it on this test split."),
    )
    header = ("Family", "L (ticks)", "L (ms)", "cv accuracy (%)", "cv sd (points)", "test accuracy (%)", "chosen")
    return Table(None, f"families_{dataset}", f"Classifier families on the {dataset} windows", header, rows, notes, align="lrrrrrl")


def families_figure(document: dict):
    from matplotlib import rc_context
    from matplotlib.figure import Figure

    from pipeline.report.figure_style import STYLE

    with rc_context(STYLE):
        fig = Figure(figsize=(7.0, 3.8), layout="constrained")
        ax = fig.add_subplot()
        for k, name in enumerate(document["families"]):
            mine = [r for r in document["rows"] if r["family"] == name]
            x = [r["window"] for r in mine]
            colour = f"C{k}"
            ax.plot(x, [100 * r["test_accuracy"] for r in mine], "-o", color=colour, label=f"{name} (test)")
            ax.plot(x, [100 * r["cv_accuracy"] for r in mine], "--", color=colour, alpha=0.6, label=f"{name} (cv)")
        ax.axhline(THESIS_ACCURACY, color="black", lw=1, ls="-.", label=f"thesis Table 8: {THESIS_ACCURACY} % (L = 25)")
        ax.set_xticks(WINDOWS)
        ax.set_xlabel(f"window L (ticks of {TICK_MS} ms)")
        ax.set_ylabel("balanced accuracy (%)")
        ax.set_title("Classifier families against window length (real windows)")
        ax.legend(fontsize=7, ncol=2, loc="lower right")
    return fig


def run(
    sequences: str | Path,
    out_json: str | Path,
    table_stem: str | Path,
    figure_stem: str | Path,
    config: HmmTrainingConfig,
    *,
    n_folds: int = 3,
    dataset: str = "kuka2016",
) -> dict:
    """Read the sequences, run :func:`run_families`, write the JSON, the table and the figure."""
    check_study_arguments(dataset, n_folds)
    data = read_sequences(sequences)
    document = run_families(data, replace(config, **VARIANT_TRAINING), n_folds=n_folds)
    document["source"] = Path(sequences).as_posix()
    write_study_outputs(document, families_table(document, dataset), families_figure(document), table_stem, figure_stem, out_json)
    return document
