"""Log-likelihood of observation windows under a Gaussian HMM: batched and streaming.

The hot path of every replay. ``ln p(O | λ)`` of each window ``O`` of ``window`` consecutive
25 Hz ticks is what the recognizers compare (thesis section 3.3, Fig. 24). hmmlearn's
``score()`` costs ~0.4 ms per window; here

- the emission log-densities are computed once per tick and shared by all windows that contain
  the tick, with the same Cholesky algebra as hmmlearn (so near-singular covariances give the
  same numbers);
- the forward pass is a scaled forward pass vectorised across windows, in a states-major layout
  (``alpha`` has shape (n_states, n_windows)) so each step is one small GEMM plus contiguous row
  operations;
- windows where scaling underflows (a scale of 0: all forward mass on states whose emission
  density is below ``exp(-745)`` of the best state's) are recomputed in log space, so the result
  is exact in every case hmmlearn's log-space forward is.

:class:`StreamingScorer` is the one-tick-in, one-number-out face of the same kernel, for the
simulation loop and a robot; it returns the same numbers as :func:`score_stream`.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from scipy import linalg
from scipy.special import logsumexp

from pipeline.model_file import HmmParams

WarmUp = Literal["wait", "zeros"]
WARMUP_POLICIES: tuple[str, ...] = ("wait", "zeros")

_LOG_2PI = float(np.log(2.0 * np.pi))
# Windows per kernel call: alpha (n_states, chunk) stays in L2 cache; measured best near 8k.
_CHUNK = 8192


def _check_observations(name: str, observations: np.ndarray, n_features: int) -> np.ndarray:
    observations = np.asarray(observations, dtype=np.float64)
    if observations.ndim != 2 or observations.shape[1] != n_features:
        raise ValueError(f"{name} must have shape (n_ticks, {n_features}) (got {observations.shape})")
    return observations


def _check_window(window: int) -> int:
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 1:
        raise ValueError(f"window must be a positive integer (got {window!r})")
    return int(window)


class _Emission:
    """Cholesky factors of each state's covariance, computed once per model."""

    def __init__(self, params: HmmParams):
        self.means = params.means
        self.chol = np.empty_like(params.covars)
        self.log_norm = np.empty(params.n_states)
        n_features = params.n_features
        for state, cov in enumerate(params.covars):
            # scipy's lower Cholesky, as in hmmlearn's _log_multivariate_normal_density_full,
            # so that near-singular covariances give the same numbers to rounding.
            factor = linalg.cholesky(cov, lower=True)
            self.chol[state] = factor
            self.log_norm[state] = -0.5 * (n_features * _LOG_2PI + 2.0 * np.sum(np.log(np.diagonal(factor))))

    def log_density(self, observations: np.ndarray) -> np.ndarray:
        """shape (n_ticks, n_features) -> shape (n_ticks, n_states)."""
        columns = np.ascontiguousarray(observations.T)  # (n_features, n_ticks): rows are contiguous
        n_features, n_ticks = columns.shape
        out = np.empty((n_ticks, len(self.chol)))
        solved = np.empty_like(columns)
        for state, factor in enumerate(self.chol):
            # Forward substitution L z = x - mu, row by row with elementwise operations only:
            # the same algorithm as LAPACK's trsm, and each tick's result is independent of how
            # many ticks are in the batch (so streaming and batched scoring agree).
            quad = np.zeros(n_ticks)
            for row in range(n_features):
                acc = columns[row] - self.means[state, row]
                for col in range(row):
                    acc -= factor[row, col] * solved[col]
                acc /= factor[row, row]
                solved[row] = acc
                quad += acc * acc
            out[:, state] = self.log_norm[state] - 0.5 * quad
        return out


def log_emission_densities(params: HmmParams, observations: np.ndarray) -> np.ndarray:
    """Per-tick, per-state Gaussian log densities ``ln b_j(x_t)``.

    Parameters
    ----------
    params : HmmParams
    observations : ndarray, shape (n_ticks, n_features)
        Feature vectors in feature units (N·m, N).

    Returns
    -------
    ndarray, shape (n_ticks, n_states)
        Natural-log densities (units: log of 1 / product of feature units).
    """
    observations = _check_observations("observations", observations, params.n_features)
    return _Emission(params).log_density(observations)


class _Kernel:
    """Scaled forward pass over many windows of shared per-tick emissions."""

    def __init__(self, params: HmmParams):
        self.startprob_col = params.startprob[:, None]
        self.transmat_t = np.ascontiguousarray(params.transmat.T)
        with np.errstate(divide="ignore"):
            self.log_startprob = np.log(params.startprob)
            self.log_transmat = np.log(params.transmat)

    def windows(self, log_b: np.ndarray, window: int, stride: int) -> np.ndarray:
        """LL of windows ``log_b[s : s + window]`` for ``s = 0, stride, 2·stride, ...``.

        ``log_b`` has shape (n_ticks, n_states); returns shape (n_windows,).
        """
        n_ticks, _ = log_b.shape
        n_windows = (n_ticks - window) // stride + 1 if n_ticks >= window else 0
        out = np.empty(n_windows)
        if n_windows == 0:
            return out
        # Shift every tick by its best state's log density: the largest scaled emission is 1,
        # so exp() never overflows and underflows only where it cannot matter (see module doc).
        shift = log_b.max(axis=1)
        finite_shift = np.where(np.isfinite(shift), shift, 0.0)
        with np.errstate(under="ignore"):
            scaled_t = np.ascontiguousarray(np.exp(log_b - finite_shift[:, None]).T)  # (n_states, n_ticks)
        for first in range(0, n_windows, _CHUNK):
            last = min(n_windows, first + _CHUNK)
            out[first:last] = self._chunk(scaled_t, first, last, window, stride)
        # Add back each window's shifts (sum of L per-tick maxima, summed in tick order).
        out += np.lib.stride_tricks.sliding_window_view(finite_shift, window)[::stride].sum(axis=1)
        failed = ~np.isfinite(out)
        if np.any(failed):
            starts = np.flatnonzero(failed) * stride
            out[failed] = self._log_space(log_b, starts, window)
        return out

    def _chunk(self, scaled_t: np.ndarray, first: int, last: int, window: int, stride: int) -> np.ndarray:
        begin = first * stride
        span = slice(begin, begin + (last - first - 1) * stride + 1, stride)
        alpha = self.startprob_col * scaled_t[:, span]
        scale = alpha.sum(axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            alpha /= scale
            log_lik = np.log(scale)
            buffer = np.empty_like(alpha)
            product = np.empty_like(alpha)
            n_states = alpha.shape[0]
            for t in range(1, window):
                span = slice(begin + t, begin + t + (last - first - 1) * stride + 1, stride)
                # transmat.T @ alpha as explicit multiply-adds (not BLAS): each window's result
                # then does not depend on how many windows share the call.
                np.multiply(self.transmat_t[:, :1], alpha[:1], out=buffer)
                for state in range(1, n_states):
                    np.multiply(self.transmat_t[:, state : state + 1], alpha[state : state + 1], out=product)
                    buffer += product
                buffer *= scaled_t[:, span]
                scale = buffer.sum(axis=0)
                buffer /= scale
                log_lik += np.log(scale)
                alpha, buffer = buffer, alpha
        # A zero scale (underflow) gives -inf or nan here: the caller redoes those in log space.
        return log_lik

    def _log_space(self, log_b: np.ndarray, starts: np.ndarray, window: int) -> np.ndarray:
        log_alpha = self.log_startprob + log_b[starts]
        for t in range(1, window):
            log_alpha = logsumexp(log_alpha[:, :, None] + self.log_transmat[None], axis=1) + log_b[starts + t]
        return logsumexp(log_alpha, axis=1)


def score_windows(params: HmmParams, stream: np.ndarray, window: int) -> np.ndarray:
    """Log-likelihood of every sliding window of a stream.

    Parameters
    ----------
    params : HmmParams
    stream : ndarray, shape (n_ticks, n_features)
        Feature vectors at 25 Hz, in feature units.
    window : int
        Window length L in ticks.

    Returns
    -------
    ndarray, shape (max(n_ticks - L + 1, 0),)
        ``out[i] = ln p(stream[i : i + L] | λ)``, i.e. the window ending at tick ``i + L - 1``;
        equal to hmmlearn's ``score()`` of that window to rounding (~1e-12 relative).
    """
    window = _check_window(window)
    stream = _check_observations("stream", stream, params.n_features)
    log_b = _Emission(params).log_density(stream)
    return _Kernel(params).windows(log_b, window, stride=1)


def score_sequences(params: HmmParams, sequences: np.ndarray) -> np.ndarray:
    """Log-likelihood of each of a batch of equal-length sequences.

    Parameters
    ----------
    params : HmmParams
    sequences : ndarray, shape (n_sequences, L, n_features)

    Returns
    -------
    ndarray, shape (n_sequences,)
        ``ln p(sequences[i] | λ)``.
    """
    sequences = np.asarray(sequences, dtype=np.float64)
    if sequences.ndim != 3 or sequences.shape[2] != params.n_features or sequences.shape[1] < 1:
        raise ValueError(f"sequences must have shape (n_sequences, L, {params.n_features}) (got {sequences.shape})")
    n_sequences, length, _ = sequences.shape
    log_b = _Emission(params).log_density(sequences.reshape(n_sequences * length, -1))
    return _Kernel(params).windows(log_b, length, stride=length)


def _check_warmup(warmup: str) -> str:
    if warmup not in WARMUP_POLICIES:
        raise ValueError(f"warmup must be one of {WARMUP_POLICIES} (got {warmup!r})")
    return warmup


def score_stream(params: HmmParams, stream: np.ndarray, window: int, warmup: WarmUp = "wait") -> np.ndarray:
    """Log-likelihood of the latest window at every tick of a stream, with a warm-up policy.

    Parameters
    ----------
    params : HmmParams
    stream : ndarray, shape (n_ticks, n_features)
    window : int
        Window length L in ticks.
    warmup : {"wait", "zeros"}
        What to return before L ticks have been seen. ``"wait"``: NaN for ticks 0 … L-2.
        ``"zeros"``: the window starts filled with zero vectors and each tick shifts one in, as
        the 2016 robot program did, so every tick has a value.

    Returns
    -------
    ndarray, shape (n_ticks,)
        ``out[t]`` = LL of the window ending at tick ``t`` (inclusive).
    """
    window = _check_window(window)
    warmup = _check_warmup(warmup)
    stream = _check_observations("stream", stream, params.n_features)
    n_ticks = stream.shape[0]
    if warmup == "zeros":
        padded = np.concatenate([np.zeros((window - 1, params.n_features)), stream])
        return score_windows(params, padded, window)
    out = np.full(n_ticks, np.nan)
    if n_ticks >= window:
        out[window - 1 :] = score_windows(params, stream, window)
    return out


class StreamingScorer:
    """One tick in, the log-likelihood of the latest window out.

    Keeps the last L per-tick emission log-densities in a ring buffer, so each :meth:`push`
    costs one emission evaluation and one forward pass over L ticks (~0.1 ms for 5 states,
    L = 25), and returns the same number :func:`score_stream` gives for that tick.

    Parameters
    ----------
    params : HmmParams
    window : int
        Window length L in ticks.
    warmup : {"wait", "zeros"}
        See :func:`score_stream`.
    """

    def __init__(self, params: HmmParams, window: int, warmup: WarmUp = "wait"):
        self.params = params
        self.window = _check_window(window)
        self.warmup = _check_warmup(warmup)
        self._emission = _Emission(params)
        self._kernel = _Kernel(params)
        self._zero_row = self._emission.log_density(np.zeros((1, params.n_features)))[0]
        self.reset()

    def reset(self) -> None:
        """Forget every tick pushed so far (a new trial)."""
        self._ring = np.tile(self._zero_row, (self.window, 1))
        self._next = 0
        self.ticks_seen = 0

    def push(self, observation: np.ndarray) -> float:
        """Add one tick and score the window ending at it.

        Parameters
        ----------
        observation : ndarray, shape (n_features,)
            One feature vector (N·m, N).

        Returns
        -------
        float
            LL of the latest window; NaN while fewer than L ticks have been seen under
            ``warmup="wait"``.
        """
        observation = np.asarray(observation, dtype=np.float64)
        if observation.shape != (self.params.n_features,):
            raise ValueError(f"observation must have shape ({self.params.n_features},) (got {observation.shape})")
        self._ring[self._next] = self._emission.log_density(observation[None, :])[0]
        self._next = (self._next + 1) % self.window
        self.ticks_seen += 1
        if self.warmup == "wait" and self.ticks_seen < self.window:
            return float("nan")
        ordered = np.concatenate([self._ring[self._next :], self._ring[: self._next]])
        return float(self._kernel.windows(ordered, self.window, stride=1)[0])
