"""Training Gaussian HMMs with hmmlearn, initialised as the thesis does (section 3.3).

One model per intent and training condition. What this code does, per restart:

1. k-means (scipy's ``kmeans2``, k-means++ seeding from the restart's generator, at most
   ``kmeans_iter`` Lloyd iterations, Euclidean distance) over every training vector, all
   sequences pooled;
2. each state's mean and full covariance (``np.cov``, divisor n − 1) from its cluster; every
   vector takes its cluster as its state label;
3. the transition matrix counted from consecutive labels within each sequence and normalised
   per row (a state never followed by another gets a uniform row), the initial distribution
   counted from each sequence's first label (thesis 3.3, the paragraph before 3.3.1);
4. Baum–Welch from that model until the gain in training log-likelihood falls below ``tol``
   (at most ``n_iter`` iterations); the best of ``n_restarts`` restarts by training
   log-likelihood is kept.

How it differs from the 2016 program, which used Jahmm (``KMeansLearner`` then
``BaumWelchLearner``):

- Jahmm's k-means starts from the first k distinct observation vectors in data order (no
  random seeding, no restarts); here k-means++ seeds each of several restarts.
- Jahmm's ``KMeansLearner`` does not stop at the k-means labels: it fits π, A and the state
  densities from the clusters, re-labels every vector by its sequence's Viterbi path under that
  model, and repeats until no label changes (segmental k-means). Here the k-means labels are
  used once, without Viterbi re-labelling.
- Jahmm's ``BaumWelchLearner.learn`` runs a fixed 9 iterations (its default
  ``nbIterations``); here Baum–Welch runs to convergence (hmmlearn's criterion).

In both, a transition (or first state) that the labels never show is counted as exactly 0, and
Baum–Welch never revives a zero probability (its expected count is proportional to it). A
many-state model therefore keeps much of A at exactly zero (or underflowing towards it): the
7-state 2HMMs_RotTra models of the default run have 22–28 of their 49 transitions exactly 0
and 25–29 below 1e-10.
:func:`pipeline.models.grid.train_cell` records both counts per model, and those of π, in each
``cell.json`` (``intents.<intent>.transmat_zeros``, ``transmat_negligible``, ``startprob_…``).

Two backends run the same EM (``HmmTrainingConfig.backend``): ``"hmmlearn"`` wraps hmmlearn's
``GaussianHMM.fit``; ``"batched"`` (the default) is :mod:`pipeline.models.baum_welch`, the same
E- and M-steps vectorised over the equal-length windows, which agrees with hmmlearn to rounding
(``tests/models/test_baum_welch.py``) at a fraction of its cost.

Degenerate fits are guarded by one number, ``covariance_floor`` (feature units squared):

- a k-means cluster with fewer than ``n_features + 1`` vectors (empty, or too few for a full
  covariance) gets the covariance of all training vectors, and every initial covariance has its
  eigenvalues raised to at least the floor;
- during EM, hmmlearn's ``covars_prior`` is ``floor · I`` (its default, a scalar, is added to
  every entry of a full covariance, which does not keep it positive definite);
- after EM, a covariance with an eigenvalue below the floor is raised to it, and the restart
  is re-scored; a restart that fails outright (non-finite likelihood, a state never visited,
  a non-positive-definite covariance) is dropped.
Each of these logs a warning naming the model, the state and the values, and is written into
the model file's ``training.floor_events``. If every restart fails, training stops with a
:class:`~pipeline.core.errors.PipelineError` that says to raise the floor.
"""

from __future__ import annotations

import logging
import math
import warnings
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import scipy
from threadpoolctl import threadpool_limits

from pipeline.models import baum_welch
from pipeline.core.errors import ConfigError, PipelineError
from pipeline.models.model_file import HmmParams, TrainingRecord, array_sha256, json_sha256
from pipeline.models.scoring import score_sequences

log = logging.getLogger(__name__)

BACKENDS: tuple[str, ...] = ("batched", "hmmlearn")
# Relative difference of training log-likelihoods below which two restarts tie.
TIE_RTOL = 1e-9


@dataclass(frozen=True)
class HmmTrainingConfig:
    """Everything that decides how an intent model is trained.

    Attributes
    ----------
    n_iter : int
        Baum–Welch iteration cap.
    tol : float
        Convergence threshold on the gain in total training log-likelihood per iteration
        (nats; hmmlearn's default 1e-2).
    n_restarts : int
        Independent k-means initialisations; the restart with the best training
        log-likelihood is kept (ties: the earliest).
    seed : int
        Root of every random draw (k-means seeding of each restart).
    covariance_floor : float
        Smallest eigenvalue allowed in a covariance, in feature units squared (see module doc).
    kmeans_iter : int
        Lloyd iterations of the k-means initialisation.
    backend : {"batched", "hmmlearn"}
        Who runs Baum–Welch: :func:`pipeline.models.baum_welch.fit` or hmmlearn's ``fit``.
    """

    n_iter: int = 100
    tol: float = 1e-2
    n_restarts: int = 3
    seed: int = 0
    covariance_floor: float = 1e-4
    kmeans_iter: int = 50
    backend: str = "batched"

    def __post_init__(self) -> None:
        for name in ("n_iter", "n_restarts", "seed", "kmeans_iter"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError("HmmTrainingConfig", name, f"expected an integer, got {value!r}")
        for name in ("tol", "covariance_floor"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError("HmmTrainingConfig", name, f"expected a finite number, got {value!r}")
        if self.n_iter < 1:
            raise ConfigError("HmmTrainingConfig", "n_iter", f"expected >= 1, got {self.n_iter}")
        if self.n_restarts < 1:
            raise ConfigError("HmmTrainingConfig", "n_restarts", f"expected >= 1, got {self.n_restarts}")
        if self.kmeans_iter < 1:
            raise ConfigError("HmmTrainingConfig", "kmeans_iter", f"expected >= 1, got {self.kmeans_iter}")
        if self.seed < 0:
            raise ConfigError("HmmTrainingConfig", "seed", f"expected >= 0, got {self.seed}")
        if self.tol <= 0:
            raise ConfigError("HmmTrainingConfig", "tol", f"expected > 0, got {self.tol}")
        if self.covariance_floor <= 0:
            raise ConfigError("HmmTrainingConfig", "covariance_floor", f"expected > 0, got {self.covariance_floor}")
        if self.backend not in BACKENDS:
            raise ConfigError("HmmTrainingConfig", "backend", f"expected one of {list(BACKENDS)}, got {self.backend!r}")

    @staticmethod
    def from_dict(d: dict, seed: int) -> "HmmTrainingConfig":
        """The ``hmm:`` config section (the keys it sets; the others keep their defaults) at the config seed."""
        keys = ("n_iter", "tol", "n_restarts", "covariance_floor", "kmeans_iter", "backend")
        return HmmTrainingConfig(seed=seed, **{k: d[k] for k in keys if k in d})

    def to_json_dict(self) -> dict[str, float | int]:
        return {key: (float(value) if key in ("tol", "covariance_floor") else value) for key, value in asdict(self).items()}

    def sha256(self) -> str:
        """Hash of the canonical JSON of this config (goes into model files)."""
        return json_sha256(self.to_json_dict())


@dataclass(frozen=True, eq=False)
class TrainedHmm:
    """Result of :func:`train_hmm`: the parameters and how they were obtained."""

    params: HmmParams
    record: TrainingRecord


def library_versions() -> dict[str, str]:
    """Versions of the libraries whose numerics a model depends on (hmmlearn's without importing it)."""
    from importlib.metadata import version

    import pipeline

    return {
        "hmmlearn": version("hmmlearn"),
        "numpy": np.__version__,
        "pipeline": pipeline.__version__,
        "scipy": scipy.__version__,
    }


def _check_sequences(sequences: np.ndarray) -> np.ndarray:
    sequences = np.asarray(sequences, dtype=np.float64)
    if sequences.ndim != 3 or 0 in sequences.shape:
        raise ValueError(f"sequences must have shape (n_sequences, L, n_features), all > 0 (got {sequences.shape})")
    if not np.all(np.isfinite(sequences)):
        raise ValueError("sequences must be finite (got NaN or inf)")
    return sequences


def count_transitions(labels: np.ndarray, n_states: int) -> tuple[np.ndarray, np.ndarray]:
    """Initial distribution and transition matrix counted from state labels (thesis 3.3).

    Parameters
    ----------
    labels : ndarray of int, shape (n_sequences, L)
        State label of every vector; transitions are counted within each sequence only.
    n_states : int

    Returns
    -------
    startprob : ndarray, shape (n_states,)
        Share of sequences whose first label is each state.
    transmat : ndarray, shape (n_states, n_states)
        ``transmat[i, j]`` = count of ``i → j`` over consecutive labels / count of ``i → any``.
        A state never followed by another (it only ends sequences, or never occurs) gets a
        uniform row, so the matrix stays row-stochastic.
    """
    labels = np.asarray(labels)
    if labels.ndim != 2 or labels.shape[0] == 0 or not np.issubdtype(labels.dtype, np.integer):
        raise ValueError(f"labels must be a 2-D integer array (n_sequences, L) (got {labels.dtype}, {labels.shape})")
    if labels.min() < 0 or labels.max() >= n_states:
        raise ValueError(f"labels must lie in [0, {n_states}) (got {labels.min()}..{labels.max()})")
    start_counts = np.bincount(labels[:, 0], minlength=n_states).astype(np.float64)
    pair_index = labels[:, :-1].ravel() * n_states + labels[:, 1:].ravel()
    counts = np.bincount(pair_index, minlength=n_states * n_states).reshape(n_states, n_states).astype(np.float64)
    row_sums = counts.sum(axis=1, keepdims=True)
    transmat = np.where(row_sums > 0, counts / np.where(row_sums > 0, row_sums, 1.0), 1.0 / n_states)
    return start_counts / start_counts.sum(), transmat


def floor_covariance(cov: np.ndarray, floor: float) -> tuple[np.ndarray, float]:
    """Symmetrise and raise eigenvalues below ``floor``; return (matrix, smallest eigenvalue before)."""
    cov = 0.5 * (cov + cov.T)
    eigenvalues, vectors = np.linalg.eigh(cov)
    smallest = float(eigenvalues.min())
    if smallest >= floor:
        return cov, smallest
    floored = (vectors * np.maximum(eigenvalues, floor)) @ vectors.T
    return 0.5 * (floored + floored.T), smallest


def kmeans_initial_params(
    sequences: np.ndarray, n_states: int, rng: np.random.Generator, covariance_floor: float, kmeans_iter: int = 50
) -> tuple[HmmParams, np.ndarray, list[str]]:
    """The thesis' initial model: k-means clusters → means/covariances; counted π and A.

    Parameters
    ----------
    sequences : ndarray, shape (n_sequences, L, n_features)
    n_states : int
    rng : numpy.random.Generator
        Seeds k-means++.
    covariance_floor : float
        Smallest eigenvalue of an initial covariance (feature units squared).
    kmeans_iter : int

    Returns
    -------
    params : HmmParams
    labels : ndarray of int, shape (n_sequences, L)
        Cluster of every training vector.
    floor_events : list of str
        One message per intervention of the floor.
    """
    # Imported here: scipy.cluster costs ~0.2 s, and most importers of this module never train.
    from scipy.cluster.vq import kmeans2

    sequences = _check_sequences(sequences)
    n_sequences, length, n_features = sequences.shape
    vectors = sequences.reshape(-1, n_features)
    n_distinct = len(np.unique(vectors, axis=0))
    if n_distinct < n_states:
        raise ValueError(f"need at least n_states={n_states} distinct training vectors (got {n_distinct})")
    with warnings.catch_warnings():
        # An empty cluster is handled below (and reported as a floor event), not as a warning.
        warnings.simplefilter("ignore", UserWarning)
        centroids, flat_labels = kmeans2(vectors, n_states, iter=kmeans_iter, minit="++", rng=rng)
    labels = flat_labels.reshape(n_sequences, length)
    events: list[str] = []
    pooled = np.cov(vectors, rowvar=False).reshape(n_features, n_features)
    means = np.empty((n_states, n_features))
    covars = np.empty((n_states, n_features, n_features))
    for state in range(n_states):
        members = vectors[flat_labels == state]
        if len(members) == 0:
            means[state] = centroids[state]
        else:
            means[state] = members.mean(axis=0)
        if len(members) <= n_features:
            events.append(
                f"k-means state {state}: {len(members)} vectors (need > {n_features} for a full "
                "covariance); using the covariance of all training vectors"
            )
            cov = pooled
        else:
            cov = np.cov(members, rowvar=False).reshape(n_features, n_features)
        cov, smallest = floor_covariance(cov, covariance_floor)
        if smallest < covariance_floor:
            events.append(f"k-means state {state}: smallest covariance eigenvalue {smallest!r} raised to the floor {covariance_floor!r}")
        covars[state] = cov
    startprob, transmat = count_transitions(labels, n_states)
    return HmmParams(startprob, transmat, means, covars), labels, events


def to_hmmlearn(params: HmmParams, /, **kwargs):
    """A ``GaussianHMM(covariance_type="full")`` carrying ``params`` (hmmlearn is wrapped, not subclassed).

    ``kwargs`` go to the constructor (e.g. ``n_iter``, ``tol``, ``params``). Nothing is
    re-initialised by ``fit`` (``init_params=""``).
    """
    from hmmlearn.hmm import GaussianHMM

    model = GaussianHMM(n_components=params.n_states, covariance_type="full", init_params="", **kwargs)
    model.n_features = params.n_features
    model.startprob_ = np.array(params.startprob)
    model.transmat_ = np.array(params.transmat)
    model.means_ = np.array(params.means)
    # covars_ is set in the covariance type's own shape; for "full" that is (S, F, F).
    model.covars_ = np.array(params.covars)
    return model


def from_hmmlearn(model) -> HmmParams:
    """Parameters of a fitted full-covariance ``GaussianHMM``; covariances symmetrised exactly."""
    if model.covariance_type != "full":
        raise ValueError(f"covariance_type must be 'full' (got {model.covariance_type!r})")
    covars = np.array(model.covars_, dtype=np.float64)
    covars = 0.5 * (covars + covars.transpose(0, 2, 1))
    return HmmParams(model.startprob_, model.transmat_, model.means_, covars)


def _restart_seed(seed: int, restart: int) -> np.random.SeedSequence:
    return np.random.SeedSequence([seed, restart])


def _fit_once(
    sequences: np.ndarray, n_states: int, config: HmmTrainingConfig, restart: int, label: str
) -> tuple[HmmParams, float, int, bool, list[str]] | None:
    n_sequences, length, n_features = sequences.shape
    rng = np.random.default_rng(_restart_seed(config.seed, restart))
    events: list[str] = []
    try:
        initial, _, init_events = kmeans_initial_params(sequences, n_states, rng, config.covariance_floor, config.kmeans_iter)
    except (ValueError, np.linalg.LinAlgError) as exc:
        log.warning("%s: restart %d: k-means initialisation failed (%s); restart dropped", label, restart, exc)
        return None
    events += [f"restart {restart}: {event}" for event in init_events]
    floor_prior = config.covariance_floor * np.broadcast_to(np.eye(n_features), (n_states, n_features, n_features))
    try:
        if config.backend == "batched":
            result = baum_welch.fit(sequences, initial, n_iter=config.n_iter, tol=config.tol, covars_prior=floor_prior)
            params, history, iterations = result.params(), list(result.history), result.n_iter
        else:
            model = to_hmmlearn(
                initial,
                n_iter=config.n_iter,
                tol=config.tol,
                covars_prior=np.array(floor_prior),
                random_state=int(rng.integers(2**31 - 1)),
                params="stmc",
            )
            model.fit(sequences.reshape(-1, n_features), np.full(n_sequences, length))
            params, history, iterations = from_hmmlearn(model), list(model.monitor_.history), int(model.monitor_.iter)
    except (ValueError, np.linalg.LinAlgError) as exc:
        log.warning("%s: restart %d: degenerate fit (%s); restart dropped", label, restart, exc)
        return None
    converged = len(history) >= 2 and history[-1] - history[-2] < config.tol
    covars = np.array(params.covars)
    floored = False
    for state in range(n_states):
        covars[state], smallest = floor_covariance(covars[state], config.covariance_floor)
        if smallest < config.covariance_floor:
            floored = True
            events.append(
                f"restart {restart}: EM state {state}: smallest covariance eigenvalue {smallest!r} "
                f"raised to the floor {config.covariance_floor!r}"
            )
    if floored:
        params = HmmParams(params.startprob, params.transmat, params.means, covars)
    if config.backend == "batched":
        log_likelihood = float(np.sum(score_sequences(params, sequences)))
    else:
        log_likelihood = float(to_hmmlearn(params).score(sequences.reshape(-1, n_features), np.full(n_sequences, length)))
    if not math.isfinite(log_likelihood):
        log.warning("%s: restart %d: training log-likelihood %r; restart dropped", label, restart, log_likelihood)
        return None
    for event in events:
        log.warning("%s: %s", label, event)
    return params, log_likelihood, iterations, converged, events


EXTRA_RESTARTS = 2  # further seeded restarts of a fit whose configured restarts all degenerated


def restarts_done(restart: int, n_restarts: int, found: bool, label: str, what: str) -> bool:
    """Whether to stop before ``restart`` of a loop over ``range(n_restarts + EXTRA_RESTARTS)``.

    The configured ``n_restarts`` always run; after them, further seeded ones only while none has
    given a usable fit (``found`` false; hmmlearn can leave a state that is never left with a zero
    transmat row), each with a warning naming the fit (``what``): one unlucky initialisation must
    not stop a whole search.
    """
    if restart < n_restarts:
        return False
    if not found:
        log.warning("%s: no usable %s in %d restart(s); trying restart %d", label, what, restart, restart)
    return found


def train_hmm(sequences: np.ndarray, n_states: int, config: HmmTrainingConfig, *, label: str = "hmm") -> TrainedHmm:
    """Train one Gaussian HMM (full covariance) on labelled sequences of one intent.

    Parameters
    ----------
    sequences : ndarray, shape (n_sequences, L, n_features)
        Training windows, feature units (N·m, N).
    n_states : int
    config : HmmTrainingConfig
    label : str
        Names the model in log messages and errors (e.g. ``"2HMMs_RotTra/rotation/S3"``).

    Returns
    -------
    TrainedHmm
        The best restart by training log-likelihood (ties, within ``TIE_RTOL`` relative: the
        earliest restart).

    Raises
    ------
    PipelineError
        If every restart is degenerate.
    """
    sequences = _check_sequences(sequences)
    if isinstance(n_states, bool) or not isinstance(n_states, (int, np.integer)) or n_states < 1:
        raise ValueError(f"n_states must be a positive integer (got {n_states!r})")
    n_states = int(n_states)
    best: tuple[int, tuple[HmmParams, float, int, bool, list[str]]] | None = None
    all_events: list[str] = []
    for restart in range(config.n_restarts + EXTRA_RESTARTS):
        if restarts_done(restart, config.n_restarts, best is not None, label, f"fit with {n_states} states"):
            break
        # hmmlearn makes thousands of tiny LAPACK calls (3x3 triangular solves); with a
        # multi-threaded OpenBLAS each one costs ~30x more than single-threaded (measured:
        # 360 us vs 11 us on 2 cores). One thread also keeps the arithmetic order fixed.
        with threadpool_limits(limits=1, user_api="blas"):
            result = _fit_once(sequences, n_states, config, restart, label)
        if result is None:
            all_events.append(f"restart {restart}: dropped (degenerate)")
            continue
        all_events += result[4]
        # Restarts that reach the same optimum differ only by rounding (and by backend):
        # within TIE_RTOL of each other they tie, and the earliest is kept.
        if best is None or result[1] > best[1][1] + TIE_RTOL * abs(best[1][1]):
            best = (restart, result)
    if best is None:
        raise PipelineError(
            label,
            "covariance_floor",
            f"every one of {config.n_restarts + EXTRA_RESTARTS} restarts gave a degenerate fit with {n_states} states "
            f"on {sequences.shape[0]} sequences; raise covariance_floor (now {config.covariance_floor!r}) "
            "or use fewer states",
        )
    restart, (params, log_likelihood, n_iter, converged, _) = best
    if not converged:
        log.warning("%s: best restart %d did not converge within n_iter=%d", label, restart, config.n_iter)
    record = TrainingRecord(
        data_sha256=array_sha256(sequences),
        n_sequences=int(sequences.shape[0]),
        log_likelihood=log_likelihood,
        restart=restart,
        n_iter=n_iter,
        converged=converged,
        config=config.to_json_dict(),
        config_sha256=config.sha256(),
        floor_events=tuple(all_events),
    )
    return TrainedHmm(params=params, record=record)


# --- diagonal and tied covariances (the recognizer variants, pipeline.studies.variants) ---------------


def train_hmm_with_covariance(
    sequences: np.ndarray, n_states: int, covariance: str, config: HmmTrainingConfig, *, label: str = "hmm"
) -> tuple[HmmParams, TrainingRecord]:
    """One Gaussian HMM with ``covariance`` "full" (:func:`train_hmm`), "diag" or "tied" (hmmlearn's
    GaussianHMM from the same k-means start, restarts and seeds; its covariances floored and stored full)."""
    if covariance == "full":
        trained = train_hmm(sequences, n_states, config, label=label)
        return trained.params, trained.record
    if covariance not in ("diag", "tied"):
        raise ConfigError(label, "covariance", f"expected full, diag or tied, got {covariance!r}")
    return _train_diag_or_tied(sequences, n_states, covariance, config, label)


def _train_diag_or_tied(
    windows: np.ndarray, n_states: int, covariance: str, config: HmmTrainingConfig, label: str
) -> tuple[HmmParams, TrainingRecord]:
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
            model = GaussianHMM(
                n_components=n_states,
                covariance_type=covariance,
                n_iter=config.n_iter,
                tol=config.tol,
                init_params="",
                params="stmc",
                implementation=implementation,
                min_covar=floor,
                covars_prior=prior,
                random_state=int(rng.integers(2**31 - 1)),
            )
            model.n_features = n_features
            model.startprob_, model.transmat_ = np.array(initial.startprob), np.array(initial.transmat)
            model.means_, model.covars_ = np.array(initial.means), covars
            try:
                with threadpool_limits(limits=1, user_api="blas"), warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    model.fit(windows.reshape(-1, n_features), np.full(n_seq, length))
                full = np.array([floor_covariance(c, floor)[0] for c in np.asarray(model.covars_)])
                params = HmmParams(model.startprob_, model.transmat_, model.means_, full)
                ll = float(np.sum(score_sequences(params, windows)))
            except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:
                log.warning("%s: restart %d (%s): degenerate fit (%s)", label, restart, implementation, exc)
                continue
            if math.isfinite(ll):
                break
        else:
            continue
        if best is None or ll > best[0] + TIE_RTOL * abs(best[0]):
            best = (ll, params, restart, int(model.monitor_.iter), bool(model.monitor_.converged))
    if best is None:
        raise PipelineError(
            label,
            "covariance_floor",
            f"every one of {config.n_restarts + EXTRA_RESTARTS} restarts gave a degenerate {covariance} fit with {n_states} states",
        )
    ll, params, restart, n_iter, converged = best
    settings = {**config.to_json_dict(), "covariance_type": covariance, "library": "hmmlearn"}
    return params, TrainingRecord(array_sha256(windows), int(n_seq), ll, restart, n_iter, converged, settings, json_sha256(settings))
