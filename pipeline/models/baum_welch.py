"""Baum–Welch for a batch of equal-length windows, vectorised over the windows.

hmmlearn's ``GaussianHMM.fit`` loops over the training windows one by one in Python (for
~600 windows of 25 ticks, the per-window overhead is almost all of a grid cell's time). Every
window here has the same length, so one E-step handles all of them at once:

- emission log-densities of every tick in one call per state, with hmmlearn's own algebra
  (scipy's lower Cholesky, its ``min_covar`` retry and the same ``ValueError`` when a
  covariance is not positive definite);
- a scaled forward–backward over arrays of shape (L, n_windows, n_states): each tick's
  densities are shifted by their maximum before ``exp``, each step normalised; a window whose
  scaling underflows (a zero scale) is redone in log space, as hmmlearn computes every window;
- the sufficient statistics (start, transitions, occupancy, first and second moments) summed
  over all windows with a few matrix products.

The M-step is hmmlearn's closed form for full covariances with its priors (Dirichlet priors of
1 on start and transitions, no mean prior, ``covars_prior`` added to the scatter,
``covars_weight`` = 1), and the loop, the log-likelihood history and the convergence test are
those of hmmlearn's ``fit`` and ``ConvergenceMonitor``. hmmlearn stays the reference:
``tests/models/test_baum_welch.py`` runs both from the same initial model and compares every
iteration's parameters and log-likelihood.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy import linalg

from pipeline.models.model_file import HmmParams
from pipeline.models.scoring import gaussian_log_density_t

log = logging.getLogger(__name__)

_LOG_2PI = float(np.log(2.0 * np.pi))
# hmmlearn's retry when a covariance's Cholesky fails (stats._log_multivariate_normal_density_full).
_MIN_COVAR = 1e-7
# hmmlearn's ConvergenceMonitor warns when the log-likelihood drops by more than this.
_DECREASE_TOLERANCE = float(np.finfo(float).eps ** 0.5)


@dataclass(frozen=True, eq=False)
class BaumWelchResult:
    """Parameters after EM and how the run went (hmmlearn's ``monitor_`` in plain fields).

    Attributes
    ----------
    startprob, transmat, means, covars : ndarray
        The last M-step's parameters, unsymmetrised and unvalidated (as hmmlearn leaves them).
    history : tuple of float
        Total training log-likelihood at the start of each iteration (before its M-step).
    n_iter : int
        Iterations run.
    converged : bool
        hmmlearn's test: the cap was reached or the last gain was below ``tol``.
    """

    startprob: np.ndarray
    transmat: np.ndarray
    means: np.ndarray
    covars: np.ndarray
    history: tuple[float, ...]
    n_iter: int
    converged: bool

    def params(self) -> HmmParams:
        """The parameters as validated :class:`HmmParams`, covariances symmetrised exactly."""
        covars = 0.5 * (self.covars + self.covars.transpose(0, 2, 1))
        return HmmParams(self.startprob, self.transmat, self.means, covars)


def log_densities(columns: np.ndarray, means: np.ndarray, covars: np.ndarray) -> np.ndarray:
    """Gaussian log-densities of ``columns`` (n_features, n_ticks), shape (n_states, n_ticks).

    The Cholesky step is hmmlearn's (scipy's lower factor, its ``1e-7 · I`` retry, its
    message); the densities are the scorer's (:func:`pipeline.models.scoring.gaussian_log_density_t`).

    Raises
    ------
    ValueError
        If a covariance is not positive definite even after adding ``1e-7 · I`` (hmmlearn's
        message), or holds NaN or inf.
    """
    n_states, n_features = means.shape
    chol = np.empty((n_states, n_features, n_features))
    for state, cv in enumerate(covars):
        try:
            chol[state] = linalg.cholesky(cv, lower=True)
        except linalg.LinAlgError:
            try:
                chol[state] = linalg.cholesky(cv + _MIN_COVAR * np.eye(n_features), lower=True)
            except linalg.LinAlgError:
                raise ValueError("'covars' must be symmetric, positive-definite") from None
    log_norm = -0.5 * (n_features * _LOG_2PI + 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1))
    return gaussian_log_density_t(columns, means, chol, log_norm)


def _logsumexp(values: np.ndarray, axis: int) -> np.ndarray:
    """log Σ exp along ``axis`` (all -inf gives -inf), without scipy's per-call overhead."""
    top = values.max(axis=axis, keepdims=True)
    top = np.where(np.isfinite(top), top, 0.0)
    with np.errstate(divide="ignore", under="ignore"):
        return np.log(np.exp(values - top).sum(axis=axis)) + np.squeeze(top, axis=axis)


class _Stats:
    """Sufficient statistics of one E-step (hmmlearn's ``stats`` dict, as fields)."""

    def __init__(self, n_states: int, n_features: int):
        self.log_prob = 0.0
        self.start = np.zeros(n_states)
        self.trans = np.zeros((n_states, n_states))
        self.post = np.zeros(n_states)
        self.obs = np.zeros((n_states, n_features))
        self.obs_outer = np.zeros((n_states, n_features, n_features))


def _estep_scaled(
    log_b: np.ndarray, startprob: np.ndarray, transmat: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Scaled forward–backward of every window at once, states-major.

    ``log_b`` has shape (L, S, W). Returns per-window log-likelihoods (W,), posteriors
    (L, S, W), the scaled forward variables (L, S, W), ``b(t) β(t) / c(t)`` (L, S, W) for the
    transition sums, and a mask (W,) of windows whose scaling underflowed (their values are
    not usable; the caller redoes them in log space).
    """
    length = log_b.shape[0]
    shift = log_b.max(axis=1)  # (L, W)
    finite = np.isfinite(shift)
    shift = np.where(finite, shift, 0.0)
    with np.errstate(under="ignore"):
        emission = np.exp(log_b - shift[:, None, :])
    alpha = np.empty_like(emission)
    scale = np.empty(shift.shape)
    transmat_t = np.ascontiguousarray(transmat.T)
    with np.errstate(divide="ignore", invalid="ignore", under="ignore"):
        np.multiply(startprob[:, None], emission[0], out=alpha[0])
        scale[0] = alpha[0].sum(axis=0)
        alpha[0] /= scale[0]
        for t in range(1, length):
            np.matmul(transmat_t, alpha[t - 1], out=alpha[t])
            alpha[t] *= emission[t]
            scale[t] = alpha[t].sum(axis=0)
            alpha[t] /= scale[t]
        beta = np.empty_like(emission)
        beta[-1] = 1.0
        # weighted[t] = b(t) β(t) / c(t): the factor both β(t-1) and the transition sums need.
        weighted = np.empty_like(emission)
        for t in range(length - 1, 0, -1):
            np.multiply(emission[t], beta[t], out=weighted[t])
            weighted[t] /= scale[t]
            np.matmul(transmat, weighted[t], out=beta[t - 1])
        gamma = alpha * beta
        gamma /= gamma.sum(axis=1, keepdims=True)
        log_lik = np.log(scale).sum(axis=0) + shift.sum(axis=0)
    failed = ~(np.all(scale > 0, axis=0) & np.all(np.isfinite(scale), axis=0) & np.all(finite, axis=0))
    failed |= ~np.isfinite(log_lik)
    return log_lik, gamma, alpha, weighted, failed


def _estep_log(log_b: np.ndarray, startprob: np.ndarray, transmat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Log-space forward–backward (hmmlearn's ``forward_log``/``backward_log``), windows batched.

    ``log_b`` has shape (L, W, S). Returns log-likelihoods (W,), posteriors (L, W, S) and the
    summed expected transitions (S, S).
    """
    length, n_windows, n_states = log_b.shape
    with np.errstate(divide="ignore"):
        log_start = np.log(startprob)
        log_trans = np.log(transmat)
    fwd = np.empty_like(log_b)
    bwd = np.empty_like(log_b)
    fwd[0] = log_start + log_b[0]
    for t in range(1, length):
        fwd[t] = _logsumexp(fwd[t - 1][:, :, None] + log_trans[None], axis=1) + log_b[t]
    bwd[-1] = 0.0
    for t in range(length - 2, -1, -1):
        bwd[t] = _logsumexp(log_trans[None] + (log_b[t + 1] + bwd[t + 1])[:, None, :], axis=2)
    log_lik = _logsumexp(fwd[-1], axis=1)
    log_gamma = fwd + bwd
    log_gamma -= _logsumexp(log_gamma, axis=2)[:, :, None]
    with np.errstate(under="ignore"):
        gamma = np.exp(log_gamma)
    if length > 1:
        log_xi = fwd[:-1, :, :, None] + log_trans[None, None] + (log_b[1:] + bwd[1:])[:, :, None, :] - log_lik[None, :, None, None]
        with np.errstate(under="ignore"):
            trans = np.exp(_logsumexp(log_xi.reshape(-1, n_states, n_states), axis=0))
    else:
        trans = np.zeros((n_states, n_states))
    return log_lik, gamma, trans


def _estep(columns: np.ndarray, length: int, startprob: np.ndarray, transmat: np.ndarray, means: np.ndarray, covars: np.ndarray) -> _Stats:
    """One E-step. ``columns`` (F, L·W) holds the windows tick-major: column ``t·W + w``."""
    n_features, n_ticks = columns.shape
    n_windows = n_ticks // length
    n_states = means.shape[0]
    log_b = log_densities(columns, means, covars).reshape(n_states, length, n_windows).transpose(1, 0, 2)
    log_b = np.ascontiguousarray(log_b)  # (L, S, W)
    log_lik, gamma, alpha, weighted, failed = _estep_scaled(log_b, startprob, transmat)
    stats = _Stats(n_states, n_features)
    if np.any(failed):
        # Underflow in the scaled pass: those windows in log space, as hmmlearn does every window.
        f_log_lik, f_gamma, f_trans = _estep_log(log_b[:, :, failed].transpose(0, 2, 1), startprob, transmat)
        log_lik[failed] = f_log_lik
        gamma[:, :, failed] = f_gamma.transpose(0, 2, 1)
        stats.trans += f_trans
        # Their scaled terms must not enter the transition sums below.
        alpha[:, :, failed] = 0.0
        weighted[:, :, failed] = 0.0
    stats.log_prob = float(log_lik.sum())
    if length > 1:
        before = alpha[:-1].transpose(1, 0, 2).reshape(n_states, -1)
        after = weighted[1:].transpose(1, 0, 2).reshape(n_states, -1)
        stats.trans += transmat * (before @ after.T)
    stats.start += gamma[0].sum(axis=1)
    posteriors = gamma.transpose(1, 0, 2).reshape(n_states, -1)  # (S, L·W), column order of ``columns``
    stats.post += posteriors.sum(axis=1)
    stats.obs += posteriors @ columns.T
    for state in range(n_states):
        stats.obs_outer[state] += (columns * posteriors[state]) @ columns.T
    return stats


def _normalize(values: np.ndarray, axis: int | None = None) -> np.ndarray:
    """hmmlearn's ``normalize``: rows summing to 0 stay 0."""
    total = values.sum(axis=axis, keepdims=axis is not None)
    if axis is not None:
        total = np.where(total == 0, 1.0, total)
    return values / total


def fit(
    sequences: np.ndarray,
    initial: HmmParams,
    *,
    n_iter: int,
    tol: float,
    covars_prior: np.ndarray,
) -> BaumWelchResult:
    """Baum–Welch from ``initial`` on equal-length windows: hmmlearn's ``fit`` (params "stmc").

    Parameters
    ----------
    sequences : ndarray, shape (n_windows, L, n_features)
        Training windows, feature units.
    initial : HmmParams
        Starting model (nothing is initialised here, like hmmlearn with ``init_params=""``).
    n_iter : int
        Iteration cap.
    tol : float
        Convergence threshold on the gain in total log-likelihood (nats).
    covars_prior : ndarray, shape (n_states, n_features, n_features)
        Added to each state's scatter before dividing by its occupancy (hmmlearn's
        ``covars_prior``; ``covars_weight`` is 1, so the divisor is the occupancy alone).

    Returns
    -------
    BaumWelchResult

    Raises
    ------
    ValueError
        When hmmlearn would: a covariance that is not positive definite, or NaN/inf in one
        (e.g. a state that lost all its occupancy).
    """
    sequences = np.asarray(sequences, dtype=np.float64)
    if sequences.ndim != 3 or sequences.shape[2] != initial.n_features:
        raise ValueError(f"sequences must have shape (n_windows, L, {initial.n_features}) (got {sequences.shape})")
    n_states, n_features = initial.n_states, initial.n_features
    covars_prior = np.broadcast_to(np.asarray(covars_prior, dtype=np.float64), (n_states, n_features, n_features))
    n_windows, length, _ = sequences.shape
    columns = np.ascontiguousarray(sequences.transpose(2, 1, 0).reshape(n_features, length * n_windows))
    startprob = np.array(initial.startprob)
    transmat = np.array(initial.transmat)
    means = np.array(initial.means)
    covars = np.array(initial.covars)
    history: list[float] = []
    converged = False
    for _ in range(n_iter):
        stats = _estep(columns, length, startprob, transmat, means, covars)
        # M-step (hmmlearn BaseHMM._do_mstep, then GaussianHMM._do_mstep for "full").
        startprob = _normalize(np.where(startprob == 0, 0.0, np.maximum(stats.start, 0.0)))
        transmat = _normalize(np.where(transmat == 0, 0.0, np.maximum(stats.trans, 0.0)), axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            means = stats.obs / stats.post[:, None]
            scatter = np.empty((n_states, n_features, n_features))
            for state in range(n_states):
                obs_mean = np.outer(stats.obs[state], means[state])
                scatter[state] = stats.obs_outer[state] - obs_mean - obs_mean.T + np.outer(means[state], means[state]) * stats.post[state]
            covars = (covars_prior + scatter) / stats.post[:, None, None]
        if history and stats.log_prob - history[-1] < -_DECREASE_TOLERANCE:
            log.warning(
                "Model is not converging. Current: %r is not greater than %r. Delta is %r",
                stats.log_prob,
                history[-1],
                stats.log_prob - history[-1],
            )
        history.append(stats.log_prob)
        converged = len(history) == n_iter or (len(history) >= 2 and history[-1] - history[-2] < tol)
        if converged:
            break
    return BaumWelchResult(startprob, transmat, means, covars, tuple(history), len(history), converged)
