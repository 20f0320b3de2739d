"""Log-likelihood of observation windows under a Gaussian HMM: batched and streaming.

The hot path of every replay. ``ln p(O | λ)`` of each window ``O`` of ``window`` consecutive
25 Hz ticks is what the recognizers compare (thesis section 3.3, Fig. 24). hmmlearn's
``score()`` costs ~0.4 ms per window; here

- the emission log-densities are computed once per tick and shared by all windows that contain
  the tick, with the same Cholesky algebra as hmmlearn (so near-singular covariances give the
  same numbers);
- the forward pass is a scaled forward pass vectorised across windows, in a states-major layout
  (``alpha`` has shape (n_states, n_windows)) so each step is a few elementwise operations on
  contiguous rows (explicit multiply-adds rather than BLAS, so that each window's numbers do not
  depend on how many windows share the call);
- windows where scaling underflows (a scale of 0: all forward mass on states whose emission
  density is below ``exp(-745)`` of the best state's) are recomputed in log space, so the result
  is exact in every case hmmlearn's log-space forward is.

:class:`StreamingScorer` (one model) and :class:`StreamingScorers` (several models fed the same
ticks, e.g. the four of 4HMMs) are the one-tick-in faces of the same arithmetic, for the
simulation loop and a robot. They keep the forward variables of the L windows still in progress
and advance all of them by one tick per push (one vectorised step instead of an L-step pass),
with the same elementwise operations in the same order as the batched kernel, so they return
the numbers :func:`score_stream` gives (bit for bit on the machines measured). They need numpy
only on the hot path (no scipy, no BLAS, no polars).
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from typing import Literal

import numpy as np
from scipy import linalg
from scipy.special import logsumexp

from pipeline.models.model_file import HmmParams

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
        return np.ascontiguousarray(self.log_density_t(observations).T)

    def log_density_t(self, observations: np.ndarray) -> np.ndarray:
        """shape (n_ticks, n_features) -> shape (n_states, n_ticks): :meth:`log_density` transposed."""
        columns = np.ascontiguousarray(observations.T)  # (n_features, n_ticks): rows are contiguous
        return gaussian_log_density_t(columns, self.means, self.chol, self.log_norm)


def gaussian_log_density_t(columns: np.ndarray, means: np.ndarray, chol: np.ndarray, log_norm: np.ndarray) -> np.ndarray:
    """Gaussian log densities ``log_norm_j - ½ |L_j⁻¹ (x - μ_j)|²`` of every tick, shape (n_states, n_ticks).

    ``columns`` holds the ticks as columns, shape (n_features, n_ticks); ``chol`` the lower
    Cholesky factors (n_states, F, F); ``log_norm`` each state's ``-½ (F ln 2π + ln det Σ)``.
    The triangular solve is forward substitution row by row with elementwise operations only:
    the same algorithm as LAPACK's trsm, and each tick's result is independent of how many ticks
    are in the batch (so streaming and batched scoring agree). Training uses it too
    (:mod:`pipeline.models.baum_welch`).
    """
    n_features, n_ticks = columns.shape
    out = np.empty((len(chol), n_ticks))
    solved = np.empty_like(columns)
    term = np.empty(n_ticks)
    for state, factor in enumerate(chol):
        quad = out[state]
        for row in range(n_features):
            acc = solved[row]
            np.subtract(columns[row], means[state, row], out=acc)
            for col in range(row):
                np.multiply(factor[row, col], solved[col], out=term)
                acc -= term
            acc /= factor[row, row]
            if row == 0:
                np.multiply(acc, acc, out=quad)  # = 0 + acc², exactly
            else:
                np.multiply(acc, acc, out=term)
                quad += term
        quad *= 0.5
        np.subtract(log_norm[state], quad, out=quad)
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


def _scaled_emissions_t(log_b_t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Emissions shifted by each tick's best state: ``exp(log_b - shift)`` and the shifts.

    The largest scaled emission of a tick is 1, so exp() never overflows and underflows only
    where it cannot matter (see module doc). ``log_b_t`` has shape (n_states, n_ticks); a tick
    whose states are all -inf gets a shift of 0. ``_StreamBank._advance`` does the same per tick.
    """
    shift = log_b_t[0].copy()
    for row in log_b_t[1:]:
        np.maximum(shift, row, out=shift)  # = max over states (exact, NaN propagates)
    finite_shift = np.where(np.isfinite(shift), shift, 0.0)
    with np.errstate(under="ignore", invalid="ignore"):
        scaled_t = np.subtract(log_b_t, finite_shift)
        np.exp(scaled_t, out=scaled_t)
    return scaled_t, finite_shift


class _Kernel:
    """Scaled forward pass over many windows of shared per-tick emissions.

    Every operation is elementwise and each window's arithmetic is the same sequence of IEEE
    operations whatever the number of windows in the call (no BLAS, no pairwise reductions):

    - step 0: ``alpha_i = pi_i * b_i``; steps t > 0: ``alpha_i = (sum_s A[s, i] * alpha_s) * b_i``,
      the sum taken in state order;
    - ``scale = sum_i alpha_i`` in state order, ``alpha *= 1 / scale``, ``LL += log(scale)``;
    - the window's per-tick shifts are added in tick order, then added to LL.

    :class:`_StreamBank` repeats exactly this sequence, one tick at a time.
    """

    def __init__(self, params: HmmParams):
        self.n_states = params.n_states
        self.startprob_col = params.startprob[:, None]
        self.transmat_t = np.ascontiguousarray(params.transmat.T)
        self._columns = [np.ascontiguousarray(self.transmat_t[:, s : s + 1]) for s in range(self.n_states)]
        with np.errstate(divide="ignore"):
            self.log_startprob = np.log(params.startprob)
            self.log_transmat = np.log(params.transmat)

    def windows(self, log_b: np.ndarray, window: int, stride: int) -> np.ndarray:
        """LL of windows ``log_b[s : s + window]`` for ``s = 0, stride, 2·stride, ...``.

        ``log_b`` has shape (n_ticks, n_states); returns shape (n_windows,).
        """
        return self.windows_t(np.ascontiguousarray(log_b.T), window, stride)

    def windows_t(self, log_b_t: np.ndarray, window: int, stride: int) -> np.ndarray:
        """:meth:`windows` of ``log_b_t`` = log_b transposed, shape (n_states, n_ticks)."""
        _, n_ticks = log_b_t.shape
        n_windows = (n_ticks - window) // stride + 1 if n_ticks >= window else 0
        out = np.empty(n_windows)
        if n_windows == 0:
            return out
        scaled_t, finite_shift = _scaled_emissions_t(log_b_t)
        for first in range(0, n_windows, _CHUNK):
            last = min(n_windows, first + _CHUNK)
            out[first:last] = self._chunk(scaled_t, first, last, window, stride)
        # Add back each window's shifts: the L per-tick maxima summed in tick order.
        span = (n_windows - 1) * stride + 1
        shifts = finite_shift[0:span:stride].copy()
        for t in range(1, window):
            shifts += finite_shift[t : t + span : stride]
        out += shifts
        failed = ~np.isfinite(out)
        if np.any(failed):
            starts = np.flatnonzero(failed) * stride
            out[failed] = self._log_space(log_b_t.T, starts, window)
        return out

    def _chunk(self, scaled_t: np.ndarray, first: int, last: int, window: int, stride: int) -> np.ndarray:
        begin = first * stride
        count = last - first
        span = slice(begin, begin + (count - 1) * stride + 1, stride)
        n_states = scaled_t.shape[0]
        alpha = self.startprob_col * scaled_t[:, span]
        buffer = np.empty_like(alpha)
        product = np.empty_like(alpha)
        scale = np.empty(count)
        inverse = np.empty(count)
        log_scale = np.empty(count)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            _state_sum(alpha, scale)
            np.divide(1.0, scale, out=inverse)
            alpha *= inverse
            log_lik = np.log(scale)
            columns = self._columns
            for t in range(1, window):
                span = slice(begin + t, begin + t + (count - 1) * stride + 1, stride)
                # transmat.T @ alpha as explicit multiply-adds in state order (not BLAS): each
                # window's result then does not depend on how many windows share the call.
                np.multiply(columns[0], alpha[:1], out=buffer)
                for state in range(1, n_states):
                    np.multiply(columns[state], alpha[state : state + 1], out=product)
                    buffer += product
                buffer *= scaled_t[:, span]
                _state_sum(buffer, scale)
                np.divide(1.0, scale, out=inverse)
                buffer *= inverse
                np.log(scale, out=log_scale)
                log_lik += log_scale
                alpha, buffer = buffer, alpha
        # A zero scale (underflow) gives -inf or nan here: the caller redoes those in log space.
        return log_lik

    def _log_space(self, log_b: np.ndarray, starts: np.ndarray, window: int) -> np.ndarray:
        log_alpha = self.log_startprob + log_b[starts]
        for t in range(1, window):
            log_alpha = logsumexp(log_alpha[:, :, None] + self.log_transmat[None], axis=1) + log_b[starts + t]
        return logsumexp(log_alpha, axis=1)


def _state_sum(values: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``out = values[0] + values[1] + ...`` left to right (a fixed order, unlike ``sum``)."""
    if len(values) == 1:
        np.copyto(out, values[0])
        return out
    np.add(values[0], values[1], out=out)
    for row in values[2:]:
        out += row
    return out


# Emission factors and kernel constants of the models scored lately (HmmParams are immutable).
_PREPARED: weakref.WeakKeyDictionary[HmmParams, tuple[_Emission, _Kernel]] = weakref.WeakKeyDictionary()


def _prepared(params: HmmParams) -> tuple[_Emission, _Kernel]:
    prepared = _PREPARED.get(params)
    if prepared is None:
        prepared = _PREPARED[params] = (_Emission(params), _Kernel(params))
    return prepared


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
    emission, kernel = _prepared(params)
    return kernel.windows_t(emission.log_density_t(stream), window, stride=1)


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
    emission, kernel = _prepared(params)
    return kernel.windows_t(emission.log_density_t(sequences.reshape(n_sequences * length, -1)), length, stride=length)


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


class _StreamBank:
    """Streaming forward passes of several models fed the same ticks (one window length).

    State, in an age-major layout: ``alpha[k, m]`` holds the scaled forward variables of model
    ``m``'s window that has seen ``k`` ticks, for k = 1 … L (row 0 is a constant start vector),
    with its running ``log_lik`` and ``shift_sum``. A push turns row k-1 into row k for every k at
    once (row 0 into row 1 is the start step ``pi * b``), so the window that has seen L ticks is
    the latest window and is read off row L. Models with fewer states than the largest are
    padded with states of zero probability, which add exact zeros (the numbers do not change).
    The operations per window are those of :class:`_Kernel`, in the same order.
    """

    def __init__(self, params_seq: Sequence[HmmParams], window: int, warmup: WarmUp):
        params_seq = list(params_seq)
        if not params_seq:
            raise ValueError("at least one model is needed")
        n_features = params_seq[0].n_features
        if any(p.n_features != n_features for p in params_seq):
            raise ValueError(f"all models need the same number of features (got {[p.n_features for p in params_seq]})")
        self.window, self.warmup, self.n_features = _check_window(window), _check_warmup(warmup), n_features
        self.n_models = n_models = len(params_seq)
        self._n_states = [p.n_states for p in params_seq]
        self._kernels = [_Kernel(p) for p in params_seq]  # for the (rare) log-space fallback
        n_states = max(self._n_states)
        length = self.window

        # Emissions, flat over (model, state); padded states keep log density -inf.
        self._emission = [_Emission(p) for p in params_seq]  # also for the fallback
        self._log_b = np.full(n_models * n_states, -np.inf)
        self._emissions = _tick_emissions(self._emission, n_states, n_features, self._log_b)
        self._log_b_2d = self._log_b.reshape(n_models, n_states)
        self._shift = np.empty(n_models)
        self._shift_col = self._shift[:, None]
        self._shifted, self._scaled = np.empty((n_models, n_states)), np.empty((n_models, n_states))

        # Forward: factors[s, k, m, i] multiplies alpha[k, m, s] on its way to state i of age k+1.
        factors = np.zeros((n_states, length, n_models, n_states))
        for m, params in enumerate(params_seq):
            n = params.n_states
            factors[0, 0, m, :n] = params.startprob  # age 0 -> 1: pi_i * 1 (row 0 is e_0)
            factors[:n, 1:, m, :n] = params.transmat[:, None, :]  # A[s, i]
        self._factors = factors
        self._product = np.empty_like(factors)
        self._scale, self._inverse, self._log_scale = (np.empty((length, n_models)) for _ in range(3))
        self._inverse_b = self._inverse[..., None]
        self._alpha = [np.zeros((length + 1, n_models, n_states)) for _ in range(2)]
        self._log_lik = [np.zeros((length + 1, n_models)) for _ in range(2)]
        self._shift_sum = [np.zeros((length + 1, n_models)) for _ in range(2)]
        for alpha in self._alpha:
            alpha[:, :, 0] = 1.0  # row 0: the start vector; rows 1..L: harmless until overwritten
        self._views = []
        for src, dst in ((0, 1), (1, 0)):
            target = self._alpha[dst][1:]
            self._views.append(
                (
                    self._alpha[src][:length].transpose(2, 0, 1)[..., None],  # (s, k, m, 1)
                    target,
                    [target[..., i] for i in range(n_states)],
                    self._log_lik[src][:length],
                    self._log_lik[dst][1:],
                    self._log_lik[dst][length],
                    self._shift_sum[src][:length],
                    self._shift_sum[dst][1:],
                    self._shift_sum[dst][length],
                )
            )
        self._ring = [[0.0] * n_features for _ in range(length)]  # the last L ticks, for the fallback
        self._which, self._count = 0, 0
        self._nan_tick = [-length] * n_models
        with np.errstate(all="ignore"):
            if self.warmup == "zeros":
                zeros = [0.0] * n_features
                for _ in range(length - 1):
                    self._advance(zeros)
        self._start = (
            [a.copy() for a in self._alpha],
            [a.copy() for a in self._log_lik],
            [a.copy() for a in self._shift_sum],
            list(self._ring),
            self._which,
            self._count,
            list(self._nan_tick),
        )
        self.ticks_seen = 0

    def reset(self) -> None:
        alpha, log_lik, shift_sum, ring, self._which, self._count, nan_tick = self._start
        self._nan_tick = list(nan_tick)
        for live, start in zip(self._alpha + self._log_lik + self._shift_sum, alpha + log_lik + shift_sum):
            np.copyto(live, start)
        self._ring[:] = ring
        self.ticks_seen = 0

    def _advance(self, x: list[float]) -> None:
        """One tick in (floating-point errors already silenced): every window's forward step."""
        self._emissions(x)
        log_b, shift = self._log_b_2d, self._shift
        np.maximum.reduce(log_b, axis=1, out=shift)
        if not all(map(math.isfinite, shift.tolist())):
            for m in np.flatnonzero(np.isnan(shift)).tolist():
                self._nan_tick[m] = self._count  # its windows' LL is NaN, as in the batch
            shift[~np.isfinite(shift)] = 0.0  # a tick with every state at -inf (or NaN)
        np.subtract(log_b, self._shift_col, out=self._shifted)
        scaled = np.exp(self._shifted, out=self._scaled)
        self._ring[self._count % self.window] = tuple(x)  # the raw ticks (a copy), for the fallback
        self._count += 1

        source, target, target_states, ll_src, ll_dst, _, sh_src, sh_dst, _ = self._views[self._which]
        product = np.multiply(self._factors, source, out=self._product)
        _state_sum(product, target)
        np.multiply(target, scaled, out=target)
        scale = _state_sum(target_states, self._scale)
        np.divide(1.0, scale, out=self._inverse)
        np.multiply(target, self._inverse_b, out=target)
        np.log(scale, out=self._log_scale)
        np.add(ll_src, self._log_scale, out=ll_dst)
        np.add(sh_src, shift, out=sh_dst)
        self._which = 1 - self._which

    def push(self, x: list[float]) -> list[float]:
        """One tick (``n_features`` floats) in; the LL of each model's latest window out."""
        with np.errstate(all="ignore"):
            self._advance(x)
            self.ticks_seen += 1
            if self.warmup == "wait" and self.ticks_seen < self.window:
                return [math.nan] * self.n_models
            *_, log_lik, _, _, shift_sum = self._views[1 - self._which]  # what _advance just wrote
            out = (log_lik + shift_sum).tolist()
        for m, value in enumerate(out):
            if not math.isfinite(value):
                out[m] = self._fallback(m)
        return out

    def _fallback(self, m: int) -> float:
        # Scaling underflowed (or a tick was not finite): this window in log space, as
        # score_windows does (the emissions recomputed by _Emission are the numbers _emissions
        # gave). ~2 ms per model; rare in practice. A window holding a NaN tick is NaN at once.
        if self._nan_tick[m] > self._count - 1 - self.window:
            return math.nan
        first = self._count % self.window
        with np.errstate(all="ignore"):
            log_b = self._emission[m].log_density(np.array(self._ring[first:] + self._ring[:first], dtype=np.float64))
            return float(self._kernels[m]._log_space(log_b, np.zeros(1, dtype=np.intp), self.window)[0])


def _tick_emissions(emissions: Sequence[_Emission], n_states: int, n_features: int, out: np.ndarray):
    """``f(x)``: every model's log densities of one tick ``x`` (a list of floats) into ``out``.

    ``out[m * n_states + i]`` = ``_Emission.log_density`` of model m, state i: the same forward
    substitution with the same IEEE operations in the same order (row r: ``z_r = (((x_r - mu_r)
    - L_r0 z_0) - L_r1 z_1 ...) / L_rr``; ``quad = ((z_0² + z_1²) + ...)``; ``log_norm - 0.5 quad``),
    done for every state of every model at once: each operation is elementwise over the states,
    so each state's number is the one its own model gives (no code is generated or evaluated).
    """
    slots = np.array([m * n_states + state for m, e in enumerate(emissions) for state in range(len(e.chol))], dtype=np.intp)
    means = np.concatenate([e.means for e in emissions]).T.copy()  # (F, states)
    chol = np.concatenate([e.chol for e in emissions])  # (states, F, F)
    below = [[chol[:, r, c].copy() for c in range(r)] for r in range(n_features)]
    diagonal = [chol[:, r, r].copy() for r in range(n_features)]
    log_norm = np.concatenate([e.log_norm for e in emissions])
    total = len(slots)
    z = np.empty((n_features, total))
    term, quad = np.empty(total), np.empty(total)

    def emissions_of(x) -> np.ndarray:
        for r in range(n_features):
            acc = z[r]
            np.subtract(x[r], means[r], out=acc)
            for c, factor in enumerate(below[r]):
                np.multiply(factor, z[c], out=term)
                acc -= term
            acc /= diagonal[r]
            if r == 0:
                np.multiply(acc, acc, out=quad)
            else:
                np.multiply(acc, acc, out=term)
                np.add(quad, term, out=quad)
        np.multiply(quad, 0.5, out=quad)
        out[slots] = log_norm - quad
        return out

    return emissions_of


class StreamingScorer:
    """One tick in, the log-likelihood of the latest window out.

    Keeps the forward variables of the L windows in progress and advances them all by one tick
    per :meth:`push` (~25 µs for 5 states, L = 25, on the shared 2-core machine measured; mostly
    the fixed cost of ~30 small numpy calls, so :class:`StreamingScorers` scores four models in
    about the same time), and returns the same number :func:`score_stream` gives for that tick.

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
        self._bank = _StreamBank([params], window, warmup)
        self.window, self.warmup = self._bank.window, self._bank.warmup

    @property
    def ticks_seen(self) -> int:
        return self._bank.ticks_seen

    def reset(self) -> None:
        """Forget every tick pushed so far (a new trial)."""
        self._bank.reset()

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
        return self._bank.push(_check_tick(observation, self.params.n_features))[0]


class StreamingScorers:
    """Several models fed the same ticks (e.g. the four of 4HMMs): one push, one LL per model.

    Cheaper than one :class:`StreamingScorer` per model: the emissions and forward steps of all
    the models are computed together. Returns the numbers :func:`score_stream` gives for each.

    Parameters
    ----------
    params : sequence of HmmParams
        Same ``n_features`` for all.
    window : int
    warmup : {"wait", "zeros"}
    """

    def __init__(self, params: Sequence[HmmParams], window: int, warmup: WarmUp = "wait"):
        self.params = tuple(params)
        self._bank = _StreamBank(self.params, window, warmup)
        self.window, self.warmup, self.n_features = self._bank.window, self._bank.warmup, self._bank.n_features

    @property
    def ticks_seen(self) -> int:
        return self._bank.ticks_seen

    def reset(self) -> None:
        """Forget every tick pushed so far (a new trial)."""
        self._bank.reset()

    def push(self, observation: np.ndarray) -> list[float]:
        """One feature vector, shape (n_features,), in; ``[LL of model 0, LL of model 1, ...]`` out."""
        return self._bank.push(_check_tick(observation, self.n_features))

    def push_floats(self, values: list[float]) -> list[float]:
        """:meth:`push` without the checks: ``values`` must be a list of ``n_features`` floats."""
        return self._bank.push(values)


def _check_tick(observation, n_features: int) -> list[float]:
    observation = np.asarray(observation, dtype=np.float64)
    if observation.shape != (n_features,):
        raise ValueError(f"observation must have shape ({n_features},) (got {observation.shape})")
    return observation.tolist()
