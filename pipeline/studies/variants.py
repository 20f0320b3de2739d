"""Recognizer variants on real windows, selected honestly.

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

**Honest selection.** :func:`cross_validate` sees the train split only: grouped, stratified
k-fold (sklearn's ``StratifiedGroupKFold``, shuffled from the config seed) over groups of
windows that share an observation vector (:func:`pipeline.io.kuka2016.overlap_groups`, and windows
of one trial), so no held-out window shares a tick with a training one. ``cv_accuracy`` is the
balanced accuracy of the pooled out-of-fold decisions; the selected variant has the best
cv_accuracy, ties to the simpler (fewer free HMM parameters, then shorter window, then the
plainer decision and feature set). Only then :func:`score_test_split` fits every variant on the
whole train split and decides the test split once: the test split (the seeded 2:1 split, or the
given test files) feeds no choice. The selected variant's cv_accuracy is optimistic (it won
the selection); its test_accuracy is not.
"""

from __future__ import annotations

import json
import logging
import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.core.catalog import CV_METHOD  # the fifth method: the 2-HMM recognizer chosen by cross-validation on real windows
from pipeline.core.atomic import write_bytes_atomic
from pipeline.core.errors import PipelineError
from pipeline.models.hmm import EXTRA_RESTARTS, HmmTrainingConfig, _floor_covariance, kmeans_initial_params, restarts_done, train_hmm
from pipeline.io.kuka2016 import GIVEN_TEST_FILES, overlap_groups
from pipeline.models.model_file import HmmModel, HmmParams, TrainingRecord, array_sha256, json_sha256, write_model
from pipeline.models.scoring import score_sequences
from pipeline.recognize.recognizers import DIFF_PREFIX, TORQUE_NORM, LikelihoodRule
from pipeline.io.segment import stable_rng
from pipeline.io.sequences import SequenceSet, read_sequences
from pipeline.core.tables import Table, write_table
from pipeline.models.variant_file import CV_FORMAT, THESIS_ACCURACY, pct

log = logging.getLogger(__name__)

INTENTS = ("rotation", "translation")
COVARIANCES = ("full", "diag", "tied")
DECISIONS = ("ll", "threshold", "logistic")
THESIS_STATES, THESIS_WINDOW = 5, 25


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
        return self.derive(raw[:, raw.shape[1] - length - self.lag:])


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
        return (self.hmm.n_parameters(), self.hmm.window, DECISIONS.index(self.decision),
                FEATURE_SETS[self.hmm.features].rank, COVARIANCES.index(self.hmm.covariance), self.hmm.states)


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


def _train_hmmlearn(windows: np.ndarray, n_states: int, covariance: str, config: HmmTrainingConfig,
                    label: str) -> tuple[HmmParams, TrainingRecord]:
    """hmmlearn's GaussianHMM (diag or tied) from the thesis' k-means initialisation; best restart by LL."""
    from hmmlearn.hmm import GaussianHMM
    from threadpoolctl import threadpool_limits

    n_seq, length, n_features = windows.shape
    best: tuple[float, HmmParams, int, int, bool] | None = None
    for restart in range(config.n_restarts + EXTRA_RESTARTS):
        if restarts_done(restart, config.n_restarts, best is not None, label, f"{covariance} fit with {n_states} states"):
            break
        rng = np.random.default_rng(np.random.SeedSequence([config.seed, restart]))
        try:
            initial, labels, _ = kmeans_initial_params(windows, n_states, rng, config.covariance_floor, config.kmeans_iter)
        except (ValueError, np.linalg.LinAlgError) as exc:
            log.warning("%s: restart %d: k-means initialisation failed (%s)", label, restart, exc)
            continue
        floor = config.covariance_floor
        if covariance == "diag":
            covars = np.array([np.diag(c) for c in initial.covars])
            prior: Any = floor
        else:
            weights = np.bincount(labels.ravel(), minlength=n_states).astype(float)
            covars = np.tensordot(weights / weights.sum(), np.asarray(initial.covars), axes=1)
            prior = floor * np.eye(n_features)
        for implementation in ("scaling", "log"):
            model = GaussianHMM(n_components=n_states, covariance_type=covariance, n_iter=config.n_iter, tol=config.tol,
                                init_params="", params="stmc", implementation=implementation, min_covar=floor,
                                covars_prior=prior, random_state=int(rng.integers(2**31 - 1)))
            model.n_features = n_features
            model.startprob_, model.transmat_ = np.array(initial.startprob), np.array(initial.transmat)
            model.means_, model.covars_ = np.array(initial.means), covars
            try:
                with threadpool_limits(limits=1, user_api="blas"), warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    model.fit(windows.reshape(-1, n_features), np.full(n_seq, length))
                full = np.array([_floor_covariance(c, floor)[0] for c in np.asarray(model.covars_)])
                params = HmmParams(model.startprob_, model.transmat_, model.means_, full)
                ll = float(np.sum(score_sequences(params, windows)))
            except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:
                log.warning("%s: restart %d (%s): degenerate fit (%s)", label, restart, implementation, exc)
                continue
            if math.isfinite(ll):
                break
        else:
            continue
        if best is None or ll > best[0] + 1e-9 * abs(best[0]):
            best = (ll, params, restart, int(model.monitor_.iter), bool(model.monitor_.converged))
    if best is None:
        raise PipelineError(label, "covariance_floor",
                            f"every one of {config.n_restarts + EXTRA_RESTARTS} restarts gave a degenerate {covariance} fit "
                            f"with {n_states} states")
    ll, params, restart, n_iter, converged = best
    settings = {**config.to_json_dict(), "covariance_type": covariance, "library": "hmmlearn"}
    return params, TrainingRecord(array_sha256(windows), int(n_seq), ll, restart, n_iter, converged, settings,
                                  json_sha256(settings))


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
        return np.stack([score_sequences(self.models[i], x) for i in INTENTS], axis=1) / self.key.window


def fit_pair(key: HmmKey, raw: np.ndarray, intents: np.ndarray, config: HmmTrainingConfig, label: str = "variant") -> HmmPair:
    """Standardisation fitted on ``raw`` (both intents pooled), then one HMM per intent."""
    fs = FEATURE_SETS[key.features]
    derived = fs.windows(raw, key.window)
    scaler = Scaler.fit(derived, fs.standardise)
    x = scaler.apply(derived)
    models, records = {}, {}
    for intent in INTENTS:
        train = x[intents == intent]
        name = f"{label}: {key.features}/{key.covariance}/S{key.states}/L{key.window}: {intent}"
        if key.covariance == "full":
            trained = train_hmm(train, key.states, config, label=name)
            models[intent], records[intent] = trained.params, trained.record
        else:
            models[intent], records[intent] = _train_hmmlearn(train, key.states, key.covariance, config, name)
    return HmmPair(key, scaler, models, records)


# --- the discriminative step ---------------------------------------------------------------------------


def balanced_accuracy(truth: np.ndarray, rotation: np.ndarray) -> Fraction:
    """Mean recall over the intents present (exact)."""
    recalls = []
    for intent in INTENTS:
        mask = truth == intent
        if mask.any():
            hits = rotation[mask] if intent == "rotation" else ~rotation[mask]
            recalls.append(Fraction(int(hits.sum()), int(mask.sum())))
    return sum(recalls, Fraction(0)) / len(recalls)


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
        model = LogisticRegression(solver="newton-cholesky", max_iter=100, random_state=int(stable_rng(seed, "variants-logistic").integers(2**31 - 1)))
        model.fit((ll - centre) / scale, y)
        return LikelihoodRule("logistic", coef=tuple(float(c) for c in model.coef_[0]), intercept=float(model.intercept_[0]),
                        centre=tuple(float(c) for c in centre), scale=tuple(float(s) for s in scale))
    raise PipelineError("variants", "decision", f"expected one of {list(DECISIONS)}, got {kind!r}")


# --- the data the selection may see -------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class TrainWindows:
    """The train split only: the selection never receives anything else."""

    raw: np.ndarray
    intents: np.ndarray
    groups: np.ndarray
    seq_ids: np.ndarray


def window_groups(raw: np.ndarray, trial_ids: np.ndarray) -> np.ndarray:
    """Group of each window: windows sharing an observation vector, or a trial, are one group."""
    labels = overlap_groups(list(raw))
    parent = {g: g for g in range(int(labels.max()) + 1)} if len(labels) else {}

    def root(g: int) -> int:
        while parent[g] != g:
            g = parent[g]
        return g

    first: dict[str, int] = {}
    for label, trial in zip(labels, trial_ids):
        other = first.setdefault(str(trial), int(label))
        a, b = root(int(label)), root(other)
        if a != b:
            parent[max(a, b)] = min(a, b)
    roots = [root(int(g)) for g in labels]
    numbering: dict[int, int] = {}
    return np.array([numbering.setdefault(r, len(numbering)) for r in roots], dtype=np.int64)


def train_windows(data: SequenceSet) -> TrainWindows:
    mask = (data.frame["split"] == "train").to_numpy()
    raw = data.arrays[mask]
    return TrainWindows(raw, data.frame["intent"].to_numpy()[mask], window_groups(raw, data.frame["trial_id"].to_numpy()[mask]),
                        data.frame["seq_id"].to_numpy()[mask])


def grouped_folds(train: TrainWindows, n_folds: int, seed: int) -> list[np.ndarray]:
    """Fold index arrays (held-out positions in ``train``); stratified by intent, grouped, seeded."""
    from sklearn.model_selection import StratifiedGroupKFold

    n_groups = {i: len(np.unique(train.groups[train.intents == i])) for i in INTENTS}
    if min(n_groups.values()) < n_folds:
        raise PipelineError("variants", "folds", f"expected at least {n_folds} groups of train windows per intent, got {n_groups}")
    splitter = StratifiedGroupKFold(n_splits=n_folds, shuffle=True,
                                    random_state=int(stable_rng(seed, "variants-folds").integers(2**31 - 1)))
    return [held for _, held in splitter.split(np.zeros(len(train.intents)), train.intents, train.groups)]


# --- cross-validation and selection (train split only) -----------------------------------------------------


def cross_validate(variants: Sequence[Variant], train: TrainWindows, folds: Sequence[np.ndarray],
                   config: HmmTrainingConfig, seed: int) -> dict[str, Fraction]:
    """Balanced accuracy of pooled out-of-fold decisions for every variant (sees ``train`` only)."""
    by_key: dict[HmmKey, list[Variant]] = {}
    for v in variants:
        by_key.setdefault(v.hmm, []).append(v)
    n = len(train.intents)
    out: dict[str, Fraction] = {}
    for key, members in sorted(by_key.items()):
        rotation = {v.name: np.zeros(n, dtype=bool) for v in members}
        for f, held in enumerate(folds):
            fit = np.setdiff1d(np.arange(n), held)
            pair = fit_pair(key, train.raw[fit], train.intents[fit], config, label=f"cv fold {f}")
            ll_fit, ll_held = pair.log_likelihoods(train.raw[fit]), pair.log_likelihoods(train.raw[held])
            for v in members:
                decision = fit_decision(v.decision, ll_fit, train.intents[fit], seed)
                rotation[v.name][held] = decision.rotation(ll_held)
        for v in members:
            out[v.name] = balanced_accuracy(train.intents, rotation[v.name])
    return out


def select_variant(variants: Sequence[Variant], cv: Mapping[str, Fraction]) -> Variant:
    """Best cv_accuracy; ties → the simpler (:meth:`Variant.simplicity`)."""
    return min(variants, key=lambda v: (-cv[v.name], v.simplicity()))


def score_test_split(variants: Sequence[Variant], train: TrainWindows, test_raw: np.ndarray, test_intents: np.ndarray,
                    config: HmmTrainingConfig, seed: int) -> tuple[dict[str, Fraction], dict[str, dict]]:
    """Each variant fitted on the whole train split, the test windows decided once."""
    by_key: dict[HmmKey, list[Variant]] = {}
    for v in variants:
        by_key.setdefault(v.hmm, []).append(v)
    accuracy: dict[str, Fraction] = {}
    fitted: dict[str, dict] = {}
    for key, members in sorted(by_key.items()):
        pair = fit_pair(key, train.raw, train.intents, config, label="final")
        ll_train, ll_test = pair.log_likelihoods(train.raw), pair.log_likelihoods(test_raw)
        for v in members:
            decision = fit_decision(v.decision, ll_train, train.intents, seed)
            accuracy[v.name] = balanced_accuracy(test_intents, decision.rotation(ll_test))
            fitted[v.name] = {"scaler": {"mean": list(pair.scaler.mean), "sd": list(pair.scaler.sd)},
                              "decision": decision.to_json_dict(), "pair": pair}
    return accuracy, fitted


def _params_json(params: HmmParams) -> dict:
    return {"startprob": np.asarray(params.startprob).tolist(), "transmat": np.asarray(params.transmat).tolist(),
            "means": np.asarray(params.means).tolist(), "covars": np.asarray(params.covars).tolist()}


def run_variants(data: SequenceSet, config: HmmTrainingConfig, *, grid: Sequence[GridBlock] = DEFAULT_GRID,
                 n_folds: int = 3, seed: int | None = None) -> dict:
    """Cross-validate the grid on the train split, select, then score every variant on the test split once."""
    seed = config.seed if seed is None else seed
    if data.features != RAW_FEATURES:
        raise PipelineError(data.source, "metadata.features", f"expected {list(RAW_FEATURES)}, got {list(data.features)}")
    split = data.frame["split"].to_numpy()
    intents = data.frame["intent"].to_numpy()
    for s in ("train", "test"):
        for i in INTENTS:
            if not np.any((split == s) & (intents == i)):
                raise PipelineError(data.source, "split", f"expected {s} windows of intent {i!r}, got none")
    variants = expand_grid(grid, data.window)
    train = train_windows(data)
    folds = grouped_folds(train, n_folds, seed)
    cv = cross_validate(variants, train, folds, config, seed)
    selected = select_variant(variants, cv)
    test_mask = split == "test"
    test, fitted = score_test_split(variants, train, data.arrays[test_mask], intents[test_mask], config, seed)
    chosen = fitted[selected.name]
    rows = [{"variant": v.name, "features": v.hmm.features, "covariance": v.hmm.covariance, "states": v.hmm.states,
             "window": v.hmm.window, "decision": v.decision, "n_parameters": v.hmm.n_parameters(),
             "cv_accuracy": float(cv[v.name]), "test_accuracy": float(test[v.name]), "selected": v is selected}
            for v in variants]
    return {
        "format": "pipeline.studies.variants/1",
        "source": data.source.name,
        "split": data.split_note or f"split column of {data.source.name}",
        "held_out": "given test files" if data.split_note == GIVEN_TEST_FILES else "seeded 2:1 split over groups of overlapping lines",
        "raw_window": data.window,
        "features": list(data.features),
        "feature_sets": {k: fs.label for k, fs in FEATURE_SETS.items()},
        "grid": [{"features": list(b.features), "covariances": list(b.covariances), "states": list(b.states),
                  "windows": list(b.windows), "decisions": list(b.decisions)} for b in grid],
        "n_folds": n_folds,
        "folds": [{"seq_ids": train.seq_ids[held].tolist(),
                   "n": {i: int(np.sum(train.intents[held] == i)) for i in INTENTS},
                   "groups": int(len(np.unique(train.groups[held])))} for held in folds],
        "windows": {s: {i: int(np.sum((split == s) & (intents == i))) for i in INTENTS} for s in ("train", "test")},
        "train_groups": {i: int(len(np.unique(train.groups[train.intents == i]))) for i in INTENTS},
        "seed": seed,
        "config": config.to_json_dict(),
        "variants": rows,
        "selected": {"variant": selected.name, "cv_accuracy": float(cv[selected.name]),
                     "test_accuracy": float(test[selected.name]), "window": selected.hmm.window,
                     "scaler": chosen["scaler"], "decision": chosen["decision"],
                     "models": {i: _params_json(chosen["pair"].models[i]) for i in INTENTS}},
        "thesis": {"accuracy_percent": THESIS_ACCURACY, "states": THESIS_STATES, "window": THESIS_WINDOW,
                   "table": 8},
    }


# --- the selected variant as a recognizer -----------------------------------------------

# The 2HMMs_RotTra family: trained on the rotation- and translation-mode windows (kuka2016: pooled files).
CV_CONDITIONS = ("rotation", "translation", "rottra")


def selected_variant(document: Any, source: str | Path) -> Variant:
    """The variant a ``select-variants`` document selected, checked against its own grid."""
    def bad(field: str, problem: str) -> PipelineError:
        return PipelineError(source, field, problem)

    if not isinstance(document, dict) or document.get("format") != "pipeline.studies.variants/1":
        raise bad("format", "expected a select-variants document ('pipeline.studies.variants/1')")
    rows = [r for r in document.get("variants", []) if isinstance(r, dict) and r.get("selected") is True]
    if len(rows) != 1:
        raise bad("variants", f"expected exactly one selected variant, got {len(rows)}")
    row = rows[0]
    try:
        variant = Variant(HmmKey(str(row["features"]), str(row["covariance"]), int(row["states"]), int(row["window"])),
                          str(row["decision"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise bad("variants", f"expected features, covariance, states, window, decision of the selected row ({exc})") from None
    checks = (("features", variant.hmm.features in FEATURE_SETS), ("covariance", variant.hmm.covariance in COVARIANCES),
              ("decision", variant.decision in DECISIONS), ("states", variant.hmm.states >= 1),
              ("window", variant.hmm.window >= 2), ("variant", row.get("variant") == variant.name))
    for field, ok in checks:
        if not ok:
            raise bad(f"selected.{field}", f"expected a valid value, got {row.get(field)!r}")
    return variant


def fold_standardisation(params: HmmParams, scaler: Scaler) -> HmmParams:
    """The same HMM on unstandardised features (x = mean + sd · z): each window's LL then differs
    from the standardised one by −L · Σ log sd, the same for both intents' models."""
    sd, mean = np.asarray(scaler.sd), np.asarray(scaler.mean)
    covars = np.asarray(params.covars) * sd[None, :, None] * sd[None, None, :]
    covars = (covars + covars.transpose(0, 2, 1)) / 2
    return HmmParams(params.startprob, params.transmat, mean + np.asarray(params.means) * sd, covars)


def unstandardised_rule(rule: LikelihoodRule, scaler: Scaler) -> LikelihoodRule:
    """The rule on the folded models' per-tick LLs (LL/L shifts by −Σ log sd; differences do not)."""
    if rule.kind != "logistic":
        return rule
    shift = float(np.sum(np.log(scaler.sd)))
    return replace(rule, centre=tuple(c - shift for c in rule.centre))


@dataclass(frozen=True, eq=False)
class TrainedVariant:
    variant: Variant
    models: Mapping[str, HmmModel]
    rule: LikelihoodRule
    conditions: tuple[str, ...]
    windows: Mapping[str, Mapping[str, int]]
    test_accuracy: float | None

    def decide(self, raw: np.ndarray) -> np.ndarray:
        """(n, L_raw, 3) raw windows → rotation?, as the recognizer decides them (folded models, raw features)."""
        x = FEATURE_SETS[self.variant.hmm.features].windows(raw, self.variant.hmm.window)
        ll = np.stack([score_sequences(self.models[i].params, x) for i in INTENTS], axis=1) / self.variant.hmm.window
        return self.rule.rotation(ll)


def train_selected(variant: Variant, data: SequenceSet, config: HmmTrainingConfig, seed: int) -> TrainedVariant:
    """Fit ``variant`` on the train split of ``data``'s rotation/translation-mode windows; decide its test split once."""
    if data.features != RAW_FEATURES:
        raise PipelineError(data.source, "metadata.features", f"expected {list(RAW_FEATURES)}, got {list(data.features)}")
    present = set(data.frame["condition"].unique().to_list())
    conditions = tuple(c for c in CV_CONDITIONS if c in present)
    split = data.frame["split"].to_numpy()
    intents = data.frame["intent"].to_numpy()
    in_family = data.frame["condition"].is_in(list(conditions)).to_numpy()
    counts = {s: {i: int(np.sum(in_family & (split == s) & (intents == i))) for i in INTENTS} for s in ("train", "test")}
    if min(counts["train"].values()) < 1:
        raise PipelineError(data.source, "condition", f"expected train windows of both intents in conditions "
                            f"{list(CV_CONDITIONS)}, got {counts['train']}")
    train = in_family & (split == "train")
    pair = fit_pair(variant.hmm, data.arrays[train], intents[train], config, label=CV_METHOD)
    rule_z = fit_decision(variant.decision, pair.log_likelihoods(data.arrays[train]), intents[train], seed)
    fs = FEATURE_SETS[variant.hmm.features]
    standardisation = {"feature_set": fs.name, "features": list(fs.names), "mean": list(pair.scaler.mean),
                       "sd": list(pair.scaler.sd), "note": "models trained on z = (x - mean) / sd, stored for x"}
    models = {}
    for intent in INTENTS:
        record = pair.records[intent]
        settings = {**record.config, "variant": variant.name, "standardisation": standardisation}
        models[intent] = HmmModel(fold_standardisation(pair.models[intent], pair.scaler), fs.names, variant.hmm.window,
                                  intent, conditions, CV_METHOD,
                                  replace(record, config=settings, config_sha256=json_sha256(settings)))
    trained = TrainedVariant(variant, models, unstandardised_rule(rule_z, pair.scaler), conditions, counts, None)
    test = in_family & (split == "test")
    if min(counts["test"].values()) < 1:
        return trained
    accuracy = balanced_accuracy(intents[test], trained.decide(data.arrays[test]))
    return replace(trained, test_accuracy=float(accuracy))


def run_train_variant(variants_path: str | Path, sequences: str | Path, out_dir: str | Path,
                      config: HmmTrainingConfig) -> dict:
    """The selected variant of ``variants_path`` trained on ``sequences``: model files, rule and summary in ``out_dir``."""
    from pipeline.recognize.recognizers import rule_to_bytes

    variants_path = Path(variants_path)
    try:
        document = json.loads(variants_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise PipelineError(variants_path, "", f"expected a select-variants JSON document ({exc})") from None
    variant = selected_variant(document, variants_path)
    data = read_sequences(sequences)
    config = replace(config, **VARIANT_TRAINING)  # as the variants were trained when selected
    trained = train_selected(variant, data, config, config.seed)
    out = Path(out_dir)
    for intent, model in trained.models.items():
        write_model(model, out / f"{intent}.json")
    write_bytes_atomic(out / "rule.json", rule_to_bytes(trained.rule, CV_METHOD, variant.hmm.window))
    summary = {
        "format": CV_FORMAT, "method": CV_METHOD, "variant": variant.name,
        "features": list(FEATURE_SETS[variant.hmm.features].names), "covariance": variant.hmm.covariance,
        "states": variant.hmm.states, "window": variant.hmm.window, "decision": variant.decision,
        "selected_on": {"file": variants_path.as_posix(), "source": document.get("source"),
                        "cv_accuracy": document["selected"]["cv_accuracy"],
                        "test_accuracy": document["selected"]["test_accuracy"]},
        "trained_on": {"file": Path(sequences).as_posix(), "conditions": list(trained.conditions), "split": "train",
                       "windows": trained.windows},
        "test_accuracy": trained.test_accuracy,
        "rule": trained.rule.to_json_dict(), "config": config.to_json_dict(),
        "files": {"rotation": "rotation.json", "translation": "translation.json", "rule": "rule.json"},
    }
    write_bytes_atomic(out / "selection.json", (json.dumps(summary, indent=1, sort_keys=True) + "\n").encode("utf-8"))
    log.info("%s: %s trained on %s (%s); test split accuracy %s", CV_METHOD, variant.name, sequences,
             ", ".join(trained.conditions), "–" if trained.test_accuracy is None else f"{100 * trained.test_accuracy:.1f} %")
    return summary


# --- table, figure, files ---------------------------------------------------------------------------------

TABLE_COLUMNS = ("variant", "features", "covariance", "states", "window", "cv_accuracy", "test_accuracy", "selected")


def variants_table(document: dict, dataset: str = "kuka2016") -> Table:
    rows = tuple((r["variant"], r["features"], r["covariance"], str(r["states"]), str(r["window"]), pct(r["cv_accuracy"]),
                  pct(r["test_accuracy"]), "yes" if r["selected"] else "") for r in document["variants"])
    sel = document["selected"]
    w = document["windows"]
    thesis_row = next((r for r in document["variants"] if r["features"] == "thesis" and r["covariance"] == "full"
                       and r["states"] == THESIS_STATES and r["window"] == THESIS_WINDOW and r["decision"] == "ll"), None)
    notes = [
        f"Selected by cross-validation on the train split only: {sel['variant']}, window L = {sel['window']} ticks "
        f"({sel['window'] * 40} ms), cv accuracy {pct(sel['cv_accuracy'])} %, accuracy on the held-out windows "
        f"{pct(sel['test_accuracy'])} % (thesis, Table 8: {THESIS_ACCURACY} % with 5 states, L = 25, ty, tz, fx).",
        f"Held out: {document['held_out']} ({document['split']}); test windows rotation / translation "
        f"{w['test']['rotation']} / {w['test']['translation']}, touched once, after the selection, for test_accuracy; "
        f"train windows {w['train']['rotation']} / {w['train']['translation']} in "
        f"{document['train_groups']['rotation']} / {document['train_groups']['translation']} groups of overlapping lines.",
        f"cv_accuracy: balanced accuracy of the pooled out-of-fold decisions of {document['n_folds']}-fold cross-validation "
        "stratified by intent and grouped by overlap group (no held-out window shares an observation with a training one), "
        f"seed {document['seed']}; test_accuracy: balanced accuracy on the test split of the variant fitted on the whole "
        "train split. The selected variant's cv_accuracy won the selection (optimistic); its test_accuracy did not.",
        "variant = features/covariance/states/window/decision. Features: "
        + "; ".join(f"{k} = {v}" for k, v in document["feature_sets"].items())
        + "; standardisation fitted on the training windows of each fit (both intents pooled). Decision: ll = "
        "rotation iff LL_R > LL_T (the thesis' rule); threshold = on (LL_R − LL_T)/L, chosen on the training windows; "
        "logistic = a logistic regression on (LL_R/L, LL_T/L) fitted on the training windows.",
        "Covariance: full trains with the project's batched Baum-Welch (train_hmm); diag and tied with hmmlearn's "
        "GaussianHMM from the same k-means initialisation. Training here: "
        f"{document['config']['n_restarts']} restart(s), at most {document['config']['n_iter']} Baum-Welch iterations "
        "(fewer than the grids', to keep the whole grid near a minute).",
        f"The kuka2016 Jahmm files hold only ty, tz, fx in windows of exactly {document['raw_window']} ticks: the feature "
        "sets are subsets and derivations of those three channels (no fy, fz, tx), and window length means the last L "
        f"ticks of each window, 5 to {document['raw_window']} (not 35); a set with first differences needs one tick "
        f"before its window, so its longest window is {document['raw_window'] - 1} (grid value 25 skipped)."
        + (f" The thesis' setting (thesis/full/S5/L25/ll) scores cv {pct(thesis_row['cv_accuracy'])} %, "
           f"test {pct(thesis_row['test_accuracy'])} % here." if thesis_row else ""),
    ]
    return Table(None, f"variants_{dataset}", f"Recognizer variants on the {dataset} windows, selected by grouped "
                 "cross-validation on the train split", TABLE_COLUMNS, rows, tuple(notes), align="lllrrrrl")


def variants_figure(document: dict):
    """Best cv and test accuracy per window length (over the other choices), and the selected variant's family."""
    from matplotlib.figure import Figure

    rows = document["variants"]
    windows = sorted({r["window"] for r in rows})
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.subplots()
    best_cv = [max(r["cv_accuracy"] for r in rows if r["window"] == w) for w in windows]
    # The test accuracy of each window's best-by-cv variant (chosen without the test split).
    chosen = [min((r for r in rows if r["window"] == w), key=lambda r: (-r["cv_accuracy"], r["n_parameters"], DECISIONS.index(r["decision"]))) for w in windows]
    ax.plot(windows, [100 * v for v in best_cv], "o-", color="#1F77B4", label="best cv accuracy (train split)")
    ax.plot(windows, [100 * r["test_accuracy"] for r in chosen], "s--", color="#D62728",
            label="test accuracy of that variant (held out)")
    thesis = [r for r in rows if r["features"] == "thesis" and r["covariance"] == "full" and r["states"] == THESIS_STATES
              and r["decision"] == "ll"]
    if thesis:
        thesis = sorted(thesis, key=lambda r: r["window"])
        ax.plot([r["window"] for r in thesis], [100 * r["test_accuracy"] for r in thesis], "^:", color="#7F7F7F",
                label="thesis setting (ty, tz, fx, full, 5 states, LL), test")
    ax.axhline(THESIS_ACCURACY, color="black", lw=1, ls="-.", label=f"thesis Table 8: {THESIS_ACCURACY} % (L = 25)")
    sel = document["selected"]
    ax.plot([sel["window"]], [100 * sel["test_accuracy"]], "*", ms=14, color="#2CA02C",
            label=f"selected {sel['variant']}, test")
    ax.set_xlabel("window length L (ticks of 40 ms; lower bound of detection latency)")
    ax.set_ylabel("balanced accuracy (%)")
    ax.set_xticks(windows)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    return fig


def run(sequences: str | Path, out_json: str | Path, table_stem: str | Path, figure_stem: str | Path,
        config: HmmTrainingConfig, *, n_folds: int = 3, dataset: str = "kuka2016") -> dict:
    """Read the sequences, run :func:`run_variants`, write the JSON, the table and the figure."""
    from pipeline.report.figure_style import save_figure

    import re

    if not re.fullmatch(r"[a-z0-9_]+", dataset):
        raise PipelineError("command line", "--dataset", f"expected a name of [a-z0-9_], got {dataset!r}")
    data = read_sequences(sequences)
    if n_folds < 2:
        raise PipelineError("command line", "--folds", f"expected at least 2, got {n_folds}")
    config = replace(config, **VARIANT_TRAINING)
    started = time.perf_counter()
    document = run_variants(data, config, n_folds=n_folds)
    log.info("variants: %d cross-validated and tested in %.1f s", len(document["variants"]), time.perf_counter() - started)
    document["source"] = Path(sequences).as_posix()
    write_table(variants_table(document, dataset), table_stem)
    fig = variants_figure(document)
    try:
        save_figure(fig, figure_stem)
    finally:
        fig.clear()
    write_bytes_atomic(Path(out_json), (json.dumps(document, indent=1, sort_keys=True) + "\n").encode("utf-8"))
    return document


__all__ = ["DEFAULT_GRID", "FEATURE_SETS", "GridBlock", "HmmKey", "Variant", "run", "run_variants"]
