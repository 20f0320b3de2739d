"""Batched and streaming window scorers against hmmlearn's score()."""

from __future__ import annotations


import numpy as np
import pytest
from hmmlearn.hmm import GaussianHMM

from pipeline.models.model_file import HmmParams
from pipeline.models.scoring import StreamingScorer, StreamingScorers, log_emission_densities, score_sequences, score_stream, score_windows


def random_params(rng: np.random.Generator, n_states: int, n_features: int, smallest_eigenvalue: float) -> HmmParams:
    covars = np.empty((n_states, n_features, n_features))
    for state in range(n_states):
        basis, _ = np.linalg.qr(rng.normal(size=(n_features, n_features)))
        eigenvalues = np.exp(rng.uniform(np.log(smallest_eigenvalue), np.log(4.0), size=n_features))
        eigenvalues[0] = smallest_eigenvalue  # near-singular when the caller asks for it
        cov = (basis * eigenvalues) @ basis.T
        covars[state] = 0.5 * (cov + cov.T)
    transmat = rng.dirichlet(np.ones(n_states), size=n_states)
    return HmmParams(rng.dirichlet(np.ones(n_states)), transmat, rng.normal(scale=2.0, size=(n_states, n_features)), covars)


def reference_model(params: HmmParams) -> GaussianHMM:
    model = GaussianHMM(n_components=params.n_states, covariance_type="full")
    model.startprob_ = np.array(params.startprob)
    model.transmat_ = np.array(params.transmat)
    model.means_ = np.array(params.means)
    model.covars_ = np.array(params.covars)
    return model


def stream_for(params: HmmParams, rng: np.random.Generator, n_ticks: int) -> np.ndarray:
    # Half the stream from the model itself, half off-model noise: both kinds of window occur.
    model = reference_model(params)
    own, _ = model.sample(n_ticks // 2, random_state=int(rng.integers(2**31 - 1)))
    noise = rng.normal(scale=3.0, size=(n_ticks - n_ticks // 2, params.n_features))
    return np.concatenate([own, noise])


CASES = [
    # (n_states, n_features, window, smallest covariance eigenvalue)
    (1, 1, 1, 0.5),
    (2, 3, 10, 0.3),
    (3, 3, 25, 1e-6),
    (5, 3, 25, 1e-3),
    (7, 3, 35, 1e-8),
    (4, 2, 7, 1e-10),
]


@pytest.mark.parametrize("n_states, n_features, window, smallest", CASES)
def test_score_windows_equals_hmmlearn(seed: int, n_states: int, n_features: int, window: int, smallest: float) -> None:
    rng = np.random.default_rng([seed, n_states, window])
    params = random_params(rng, n_states, n_features, smallest)
    stream = stream_for(params, rng, 160)
    reference = reference_model(params)
    expected = np.array([reference.score(stream[s : s + window]) for s in range(len(stream) - window + 1)])
    got = score_windows(params, stream, window)
    assert got.shape == expected.shape
    # 1e-8 absolute, plus 1e-12 relative for the off-model windows of near-singular models,
    # whose LL reaches -1e10 (one float64 ulp there is ~2e-6: 1e-8 is not representable).
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-8, err_msg=f"seed={seed}")
    moderate = np.abs(expected) < 1e4
    assert np.all(np.abs(got - expected)[moderate] <= 1e-8), f"seed={seed}"


def test_long_streams_cross_chunk_boundaries(seed: int) -> None:
    rng = np.random.default_rng(seed)
    params = random_params(rng, 3, 3, 0.05)
    stream = stream_for(params, rng, 20_000)
    got = score_windows(params, stream, 25)
    reference = reference_model(params)
    for start in (0, 8191, 8192, 8193, 16384, len(got) - 1):
        assert got[start] == pytest.approx(reference.score(stream[start : start + 25]), rel=1e-12, abs=1e-8)
    sequences = stream[: 700 * 25].reshape(700, 25, 3)
    np.testing.assert_array_equal(score_sequences(params, sequences), got[: 700 * 25 : 25])


def test_underflowing_scaled_pass_falls_back_to_log_space(seed: int) -> None:
    # State 1 can only be reached through state 0, and the data sit on state 1's mean, far from
    # state 0's: every scaled step's mass is ~exp(-1e4) below the best state, so scaling
    # underflows to zero and the log-space path must give hmmlearn's (finite) answer.
    params = HmmParams(
        startprob=np.array([1.0, 0.0]),
        transmat=np.array([[0.5, 0.5], [0.0, 1.0]]),
        means=np.array([[0.0], [100.0]]),
        covars=np.array([[[0.5]], [[0.5]]]),
    )
    stream = np.full((12, 1), 100.0) + np.random.default_rng(seed).normal(scale=0.1, size=(12, 1))
    expected = [reference_model(params).score(stream[s : s + 4]) for s in range(9)]
    got = score_windows(params, stream, 4)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-8)


def test_score_sequences_equals_hmmlearn(seed: int) -> None:
    rng = np.random.default_rng(seed)
    params = random_params(rng, 4, 3, 1e-4)
    sequences = stream_for(params, rng, 20 * 25).reshape(20, 25, 3)
    reference = reference_model(params)
    expected = [reference.score(sequence) for sequence in sequences]
    np.testing.assert_allclose(score_sequences(params, sequences), expected, rtol=0, atol=1e-8)


def test_emissions_equal_hmmlearn(seed: int) -> None:
    rng = np.random.default_rng(seed)
    params = random_params(rng, 5, 3, 1e-6)
    stream = stream_for(params, rng, 100)
    expected = reference_model(params)._compute_log_likelihood(stream)
    np.testing.assert_allclose(log_emission_densities(params, stream), expected, rtol=1e-12, atol=1e-8)


@pytest.mark.parametrize("warmup", ["wait", "zeros"])
def test_streaming_equals_batched(seed: int, warmup: str) -> None:
    rng = np.random.default_rng(seed)
    params = random_params(rng, 5, 3, 1e-4)
    stream = stream_for(params, rng, 120)
    scorer = StreamingScorer(params, window=25, warmup=warmup)
    streamed = np.array([scorer.push(tick) for tick in stream])
    batched = score_stream(params, stream, 25, warmup=warmup)
    # Both run the same elementwise arithmetic; on the machines measured they are bit-identical.
    np.testing.assert_allclose(streamed, batched, rtol=1e-13, atol=0, equal_nan=True)
    if warmup == "wait":
        assert np.all(np.isnan(streamed[:24])) and np.all(np.isfinite(streamed[24:]))
    scorer.reset()
    assert np.isnan(scorer.push(stream[0])) if warmup == "wait" else np.isfinite(scorer.push(stream[0]))


def test_zeros_warmup_is_a_zero_filled_window(seed: int) -> None:
    rng = np.random.default_rng(seed)
    params = random_params(rng, 3, 3, 0.1)
    stream = stream_for(params, rng, 40)
    padded = np.concatenate([np.zeros((9, 3)), stream])
    reference = reference_model(params)
    expected = [reference.score(padded[t : t + 10]) for t in range(40)]
    np.testing.assert_allclose(score_stream(params, stream, 10, warmup="zeros"), expected, rtol=0, atol=1e-8)


def test_short_streams_and_bad_input(seed: int) -> None:
    params = random_params(np.random.default_rng(seed), 2, 3, 0.1)
    assert score_windows(params, np.zeros((4, 3)), 5).shape == (0,)
    assert np.all(np.isnan(score_stream(params, np.zeros((4, 3)), 5)))
    with pytest.raises(ValueError, match="stream must have shape"):
        score_windows(params, np.zeros((10, 2)), 5)
    with pytest.raises(ValueError, match="window must be a positive integer"):
        score_windows(params, np.zeros((10, 3)), 0)
    with pytest.raises(ValueError, match="warmup must be one of"):
        StreamingScorer(params, 5, warmup="ones")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="observation must have shape"):
        StreamingScorer(params, 5).push(np.zeros(2))


@pytest.mark.parametrize("warmup", ["wait", "zeros"])
@pytest.mark.parametrize("window", [1, 2, 25])
def test_streaming_scorers_equal_score_stream(seed: int, warmup: str, window: int) -> None:
    # Several models of different sizes share one scorer (the smaller ones padded with
    # zero-probability states): each must still get exactly its own score_stream numbers.
    rng = np.random.default_rng([seed, window])
    params = [random_params(rng, n, 3, s) for n, s in ((1, 0.5), (3, 1e-6), (5, 1e-3), (7, 1e-8))]
    stream = stream_for(params[2], rng, 200)
    scorers = StreamingScorers(params, window=window, warmup=warmup)
    for _ in range(2):  # the second pass checks reset()
        streamed = np.array([scorers.push(tick) for tick in stream])
        assert scorers.ticks_seen == len(stream)
        for m, p in enumerate(params):
            batched = score_stream(p, stream, window, warmup=warmup)
            # Same IEEE operations in the same order: bit-identical on the machines measured.
            np.testing.assert_allclose(streamed[:, m], batched, rtol=1e-13, atol=0, equal_nan=True, err_msg=f"model {m}")
        scorers.reset()
    single = StreamingScorer(params[1], window=window, warmup=warmup)
    np.testing.assert_array_equal([single.push(tick) for tick in stream], streamed[:, 1])


def test_streaming_falls_back_to_log_space_like_the_batch(seed: int) -> None:
    # The underflowing model of test_underflowing_scaled_pass_falls_back_to_log_space, and a
    # tick so far out that every state's density is exp(-inf): the streaming face must give
    # the batch's numbers there too (finite for the first, -inf for windows holding the second).
    params = HmmParams(
        startprob=np.array([1.0, 0.0]),
        transmat=np.array([[0.5, 0.5], [0.0, 1.0]]),
        means=np.array([[0.0], [100.0]]),
        covars=np.array([[[0.5]], [[0.5]]]),
    )
    stream = np.full((20, 1), 100.0) + np.random.default_rng(seed).normal(scale=0.1, size=(20, 1))
    stream[12] = 1e200
    for warmup in ("wait", "zeros"):
        scorer = StreamingScorer(params, 4, warmup=warmup)
        streamed = np.array([scorer.push(tick) for tick in stream])
        with np.errstate(over="ignore"):  # (x - mu)² of the far tick overflows, as intended
            batched = score_stream(params, stream, 4, warmup=warmup)
        np.testing.assert_allclose(streamed, batched, rtol=1e-13, atol=0, equal_nan=True)
        assert np.all(np.isfinite(streamed[4:12])) and np.all(streamed[12:16] == -np.inf)


def test_streaming_handles_non_finite_ticks_like_the_batch(seed: int) -> None:
    # A NaN tick makes every window holding it NaN; an infinite component gives -inf or NaN
    # depending on the model; the windows after them are back to normal.
    rng = np.random.default_rng(seed)
    params = [random_params(rng, n, 3, 1e-3) for n in (2, 5)]
    stream = stream_for(params[1], rng, 90)
    stream[0, 0] = stream[40] = np.nan
    stream[60, 1] = np.inf
    for warmup in ("wait", "zeros"):
        scorers = StreamingScorers(params, window=10, warmup=warmup)
        streamed = np.array([scorers.push(tick) for tick in stream])
        with np.errstate(all="ignore"):
            batched = np.stack([score_stream(p, stream, 10, warmup=warmup) for p in params], axis=1)
        np.testing.assert_allclose(streamed, batched, rtol=1e-13, atol=0, equal_nan=True)
        assert np.all(np.isnan(streamed[40:50])) and np.all(np.isfinite(streamed[50:60])) and np.all(np.isfinite(streamed[70:]))


def test_streaming_scorers_refuse_mixed_features(seed: int) -> None:
    rng = np.random.default_rng(seed)
    with pytest.raises(ValueError, match="same number of features"):
        StreamingScorers([random_params(rng, 2, 3, 0.1), random_params(rng, 2, 2, 0.1)], 5)
    with pytest.raises(ValueError, match="observation must have shape"):
        StreamingScorers([random_params(rng, 2, 3, 0.1)], 5).push(np.zeros(4))
