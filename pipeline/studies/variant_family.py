"""The 2HMMs family of recognizer variants: what a variant is, and how one is fitted.

Every variant is a member of the 2HMMs family: two class-conditional Gaussian HMMs (one per
intent) scored by the project's batched scorer (:func:`pipeline.models.scoring.score_sequences`), a
window decided from their two log-likelihoods. A variant is parametrised by

- **features** (:data:`FEATURE_SETS`): the thesis' observation vector in its units, the same
  standardised, with first differences, or a torque magnitude. Standardisation (per feature,
  mean and sd over every vector of both intents) is fitted on the training windows of each fit
  only (in cross-validation: the training folds);
- **covariance**: ``full`` trains with :func:`pipeline.models.hmm.train_hmm` (the project's batched
  Baum–Welch, which supports full covariances only); ``diag`` and ``tied`` train with hmmlearn's
  ``GaussianHMM(covariance_type=...)`` from the same thesis initialisation
  (:func:`pipeline.models.hmm.kmeans_initial_params`, the restart's generator from the config seed),
  the best of ``n_restarts`` by training log-likelihood. Every model ends as
  :class:`~pipeline.models.model_file.HmmParams` (full matrices), so the same scorers apply;
- **states** and **window**: the last L ticks of each window (a shorter window is a shorter
  lower bound on detection latency);
- **decision**: ``ll`` (rotation iff LL(O|λ_R) > LL(O|λ_T), the thesis' rule), ``threshold``
  (a threshold on the per-tick log-likelihood ratio (LL_R − LL_T)/L chosen for the best balanced
  accuracy on the training windows, ties: nearest 0) or ``logistic`` (a logistic regression on
  (LL_R/L, LL_T/L), standardised), both fitted on the training windows of the fit only.

The grid of variants (:data:`DEFAULT_GRID`) is cross-validated and one is selected in
:mod:`pipeline.studies.variants`; the selected one becomes the fifth method in
:mod:`pipeline.studies.train_variant`. Both fit through :func:`fit_pair` and :func:`fit_decision` here.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from pipeline.core.trial import LABELLED_INTENTS
from pipeline.core.errors import PipelineError
from pipeline.io.segment import stable_rng
from pipeline.models.model_file import HmmParams, TrainingRecord
from pipeline.models.scoring import score_sequences
from pipeline.recognize.recognizers import DIFF_PREFIX, TORQUE_NORM, LikelihoodRule
from pipeline.models.grid import mean_recall
from pipeline.models.hmm import HmmTrainingConfig, train_hmm_with_covariance

log = logging.getLogger(__name__)

COVARIANCES = ("full", "diag", "tied")
DECISIONS = ("ll", "threshold", "logistic")


# --- feature sets --------------------------------------------------------------------------------


@dataclass(frozen=True)
class FeatureSet:
    """A map from raw windows (n, L_raw, 3: ty, tz, fx) to the last L ticks of derived features.

    ``lag`` is how many ticks before the window a feature needs (1 for first differences), so a
    set with lag 1 has windows of at most L_raw − 1 ticks on a file of L_raw-tick windows.
    """

    name: str
    label: str
    derive: Callable[[np.ndarray], np.ndarray]
    standardise: bool
    lag: int = 0
    rank: int = 0
    names: tuple[str, ...] = ()  # the derived features as the recognizers compute them per tick

    def windows(self, raw: np.ndarray, length: int) -> np.ndarray:
        """(n, L_raw, 3) raw → (n, length, F) derived, from the last ``length`` (+ lag) ticks."""
        if length + self.lag > raw.shape[1]:
            raise ValueError(f"feature set {self.name}: window {length} needs {length + self.lag} ticks, got {raw.shape[1]}")
        return self.derive(raw[:, raw.shape[1] - length - self.lag :])


def _raw(w: np.ndarray) -> np.ndarray:
    return w


def _with_differences(w: np.ndarray) -> np.ndarray:
    return np.concatenate([w[:, 1:], np.diff(w, axis=1)], axis=2)


def _magnitude(w: np.ndarray) -> np.ndarray:
    return np.stack([np.hypot(w[..., 0], w[..., 1]), w[..., 2]], axis=2)


RAW_FEATURES = ("ty", "tz", "fx")
_DIFFS = tuple(DIFF_PREFIX + f for f in RAW_FEATURES)
FEATURE_SETS: dict[str, FeatureSet] = {
    "thesis": FeatureSet("thesis", "ty, tz, fx (N·m, N·m, N; not standardised)", _raw, False, 0, 0, RAW_FEATURES),
    "z": FeatureSet("z", "z(ty, tz, fx)", _raw, True, 0, 1, RAW_FEATURES),
    "z_diff": FeatureSet("z_diff", "z(ty, tz, fx, Δty, Δtz, Δfx)", _with_differences, True, 1, 3, RAW_FEATURES + _DIFFS),
    "z_mag": FeatureSet("z_mag", "z(|τ| = √(ty² + tz²), fx)", _magnitude, True, 0, 2, (TORQUE_NORM, "fx")),
}


@dataclass(frozen=True)
class Scaler:
    """Per-feature standardisation fitted on training vectors (identity when not standardising)."""

    mean: tuple[float, ...]
    sd: tuple[float, ...]

    @classmethod
    def fit(cls, windows: np.ndarray, standardise: bool) -> Scaler:
        n_features = windows.shape[2]
        if not standardise:
            return cls((0.0,) * n_features, (1.0,) * n_features)
        vectors = windows.reshape(-1, n_features)
        sd = vectors.std(axis=0)
        return cls(tuple(float(v) for v in vectors.mean(axis=0)), tuple(float(v) if v > 0 else 1.0 for v in sd))

    def apply(self, windows: np.ndarray) -> np.ndarray:
        return (windows - np.asarray(self.mean)) / np.asarray(self.sd)


# --- variants ---------------------------------------------------------------------------------------


@dataclass(frozen=True, order=True)
class HmmKey:
    """What one HMM pair is: the models are trained once per key and shared by the decisions."""

    features: str
    covariance: str
    states: int
    window: int

    def n_features(self) -> int:
        return FEATURE_SETS[self.features].windows(np.zeros((1, self.window + 1, 3)), self.window).shape[2]

    def n_parameters(self) -> int:
        """Free parameters of one model: π, A, means and the covariance(s)."""
        s, f = self.states, self.n_features()
        cov = {"full": s * f * (f + 1) // 2, "diag": s * f, "tied": f * (f + 1) // 2}[self.covariance]
        return (s - 1) + s * (s - 1) + s * f + cov


@dataclass(frozen=True)
class Variant:
    hmm: HmmKey
    decision: str

    @property
    def name(self) -> str:
        h = self.hmm
        return f"{h.features}/{h.covariance}/S{h.states}/L{h.window}/{self.decision}"

    def simplicity(self) -> tuple:
        """Tie-break order: fewer parameters, shorter window, plainer decision, plainer features."""
        return (
            self.hmm.n_parameters(),
            self.hmm.window,
            DECISIONS.index(self.decision),
            FEATURE_SETS[self.hmm.features].rank,
            COVARIANCES.index(self.hmm.covariance),
            self.hmm.states,
        )


@dataclass(frozen=True)
class GridBlock:
    """A product of choices; the grid is the union of its blocks (a window a feature set cannot have is skipped)."""

    features: tuple[str, ...]
    covariances: tuple[str, ...]
    states: tuple[int, ...]
    windows: tuple[int, ...]
    decisions: tuple[str, ...] = DECISIONS


# The default grid: 4 feature sets x full, 2 x diag, 1 x tied (hmmlearn's per-window loop makes diag and
# tied ~3-10x dearer than the batched full fits), states 2/3/5, windows 5-25; every decision on each.
DEFAULT_GRID: tuple[GridBlock, ...] = (
    GridBlock(("thesis", "z", "z_diff", "z_mag"), ("full",), (2, 3, 5), (5, 10, 15, 20, 25)),
    GridBlock(("z", "z_diff"), ("diag",), (2, 3, 5), (10, 15, 20, 25)),
    GridBlock(("z",), ("tied",), (2, 3, 5), (25,)),
)
# Training of the variants: fewer restarts and iterations than the grids' (hmm: section), so the
# whole grid runs in about a minute; the thesis' own program ran a fixed 9 Baum-Welch iterations.
VARIANT_TRAINING = {"n_restarts": 1, "n_iter": 30}


def expand_grid(blocks: Sequence[GridBlock], raw_window: int) -> list[Variant]:
    variants: dict[str, Variant] = {}
    for block in blocks:
        for f in block.features:
            if f not in FEATURE_SETS:
                raise PipelineError("variants", "features", f"expected one of {sorted(FEATURE_SETS)}, got {f!r}")
            for c in block.covariances:
                if c not in COVARIANCES:
                    raise PipelineError("variants", "covariance", f"expected one of {list(COVARIANCES)}, got {c!r}")
                for s in block.states:
                    for w in block.windows:
                        if w < 2 or w + FEATURE_SETS[f].lag > raw_window:
                            continue
                        for d in block.decisions:
                            if d not in DECISIONS:
                                raise PipelineError("variants", "decision", f"expected one of {list(DECISIONS)}, got {d!r}")
                            v = Variant(HmmKey(f, c, int(s), int(w)), d)
                            variants.setdefault(v.name, v)
    return list(variants.values())


# --- one HMM pair ------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class HmmPair:
    """Standardisation and one model per intent, fitted on one set of training windows."""

    key: HmmKey
    scaler: Scaler
    models: Mapping[str, HmmParams]
    records: Mapping[str, TrainingRecord]  # how each model was trained (on the standardised windows)

    def features(self, raw: np.ndarray) -> np.ndarray:
        return self.scaler.apply(FEATURE_SETS[self.key.features].windows(raw, self.key.window))

    def log_likelihoods(self, raw: np.ndarray) -> np.ndarray:
        """(n, 2): LL under the rotation and the translation model, per tick (divided by L)."""
        x = self.features(raw)
        return np.stack([score_sequences(self.models[i], x) for i in LABELLED_INTENTS], axis=1) / self.key.window


def fit_pair(key: HmmKey, raw: np.ndarray, intents: np.ndarray, config: HmmTrainingConfig, label: str = "variant") -> HmmPair:
    """Standardisation fitted on ``raw`` (both intents pooled), then one HMM per intent."""
    fs = FEATURE_SETS[key.features]
    derived = fs.windows(raw, key.window)
    scaler = Scaler.fit(derived, fs.standardise)
    x = scaler.apply(derived)
    models, records = {}, {}
    for intent in LABELLED_INTENTS:
        train = x[intents == intent]
        name = f"{label}: {key.features}/{key.covariance}/S{key.states}/L{key.window}: {intent}"
        models[intent], records[intent] = train_hmm_with_covariance(train, key.states, key.covariance, config, label=name)
    return HmmPair(key, scaler, models, records)


# --- the discriminative step ---------------------------------------------------------------------------


def balanced_accuracy_of_decisions(truth: np.ndarray, rotation: np.ndarray) -> Fraction:
    """The balanced accuracy (:func:`pipeline.models.grid.mean_recall`) of "rotation?" decisions against the
    windows' intents."""
    return mean_recall(
        (int((rotation[truth == intent] if intent == "rotation" else ~rotation[truth == intent]).sum()), int((truth == intent).sum()))
        for intent in LABELLED_INTENTS
    )


def fit_decision(kind: str, ll: np.ndarray, intents: np.ndarray, seed: int) -> LikelihoodRule:
    if kind == "ll":
        return LikelihoodRule("ll")
    if kind == "threshold":
        ratio = ll[:, 0] - ll[:, 1]
        values = np.unique(ratio)
        candidates = np.concatenate([[0.0], (values[:-1] + values[1:]) / 2, [values[0] - 1.0, values[-1] + 1.0]])
        is_rotation = intents == "rotation"
        above = ratio[:, None] > candidates[None, :]
        n_r, n_t = int(is_rotation.sum()), int((~is_rotation).sum())
        # hits_R / n_R + hits_T / n_T, as an exact integer multiple: the balanced accuracy's order.
        score = above[is_rotation].sum(axis=0) * n_t + (~above[~is_rotation]).sum(axis=0) * n_r
        best = np.flatnonzero(score == score.max())
        return LikelihoodRule("threshold", threshold=float(candidates[best[np.argmin(np.abs(candidates[best]))]]))
    if kind == "logistic":
        from sklearn.linear_model import LogisticRegression

        centre, scale = ll.mean(axis=0), ll.std(axis=0)
        scale = np.where(scale > 0, scale, 1.0)
        y = (intents == "rotation").astype(int)
        if len(np.unique(y)) < 2:
            raise ValueError("logistic decision: training windows of both intents needed")
        model = LogisticRegression(
            solver="newton-cholesky", max_iter=100, random_state=int(stable_rng(seed, "variants-logistic").integers(2**31 - 1))
        )
        model.fit((ll - centre) / scale, y)
        return LikelihoodRule(
            "logistic",
            coef=tuple(float(c) for c in model.coef_[0]),
            intercept=float(model.intercept_[0]),
            centre=tuple(float(c) for c in centre),
            scale=tuple(float(s) for s in scale),
        )
    raise PipelineError("variants", "decision", f"expected one of {list(DECISIONS)}, got {kind!r}")


__all__ = [
    "DEFAULT_GRID",
    "FEATURE_SETS",
    "GridBlock",
    "HmmKey",
    "Variant",
    "balanced_accuracy_of_decisions",
    "expand_grid",
    "fit_decision",
    "fit_pair",
]
