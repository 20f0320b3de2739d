"""The windows the simulation check compares, and what is measured on each window.

:mod:`pipeline.studies.validate` holds simulated windows against the real kuka2016 ones; this
module picks them and measures them: the windows of a source by intent (:class:`Windows`), the
simulated ones balanced per robot mode as the thesis extracted its real ones (section 3.3.2), the
cut of the simulated windows to those a real window could have been (:func:`weakest_push`,
:func:`as_cut`), per-window statistics (mean, sd, range, lag-1 autocorrelation) and the two-sample
classifier on them. The project's acceptance levels (:data:`TARGETS`) sit here too, beside the
intents, as what both the checks and their tables (:mod:`pipeline.studies.validate_tables`) read.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
import polars as pl

from pipeline.core.trial import LABELLED_INTENTS
from pipeline.io.segment import stable_rng
from pipeline.io.sequences import SequenceSet

SIM_CONDITIONS = ("rotation", "translation")  # the rotation- and translation-mode training campaigns
# The project's acceptance levels for the simulation (%), printed beside each check: at least, at least, at most.
TARGETS = {"sim_to_real": 90.0, "real_to_sim": 85.0, "two_sample": 70.0}


@dataclass(frozen=True)
class Windows:
    """Windows of one source by intent, shape (n, L, F) each."""

    by_intent: Mapping[str, np.ndarray]

    def all(self) -> np.ndarray:
        return np.concatenate([self.by_intent[i] for i in LABELLED_INTENTS])

    def counts(self) -> dict[str, int]:
        return {i: int(len(self.by_intent[i])) for i in LABELLED_INTENTS}


def windows_of(data: SequenceSet, conditions: Sequence[str], splits: Sequence[str]) -> Windows:
    return Windows(
        {
            intent: np.concatenate([data.select(conditions=conditions, split=s, intent=intent) for s in splits])
            for intent in LABELLED_INTENTS
        }
    )


def balanced_windows(data: SequenceSet, conditions: Sequence[str], splits: Sequence[str], seed: int) -> Windows:
    """Per intent, as many windows from each robot mode (a seeded subsample down to the scarcest).

    The real windows were extracted so: 90 sequences per intent in each mode (thesis section
    3.3.2); a simulated mode whose attempts last longer must not outweigh the other.
    """
    by_intent = {}
    for intent in LABELLED_INTENTS:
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

    Cut before the modes are balanced (:func:`balanced_windows`), so each intent keeps as many from each mode.
    """
    keep = _push(data.arrays, data.features) >= threshold
    return replace(data, arrays=data.arrays[keep], frame=data.frame.filter(pl.Series(keep)))


def conditions_of(data: SequenceSet) -> list[str]:
    return sorted(set(data.frame["condition"].to_list()))


def compared_windows(sim: SequenceSet, real: SequenceSet, seed: int) -> tuple[Windows, Windows]:
    """The two sides the window statistics and the figure compare: the simulated train split (modes balanced
    per intent) and the real train split, the real windows that may serve calibration."""
    return (balanced_windows(sim, SIM_CONDITIONS, ("train",), seed), windows_of(real, conditions_of(real), ("train",)))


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


def two_sample_accuracy(simulated: np.ndarray, real: np.ndarray, seed: int, *, with_steps: bool = False, folds: int = 5) -> float:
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
