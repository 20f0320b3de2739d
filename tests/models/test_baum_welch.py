"""The batched Baum–Welch against hmmlearn's ``fit``, iteration for iteration, from the same model."""

from __future__ import annotations

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from pipeline.models import baum_welch
from pipeline.models.hmm import HmmTrainingConfig, kmeans_initial_params, to_hmmlearn, train_hmm
from pipeline.models.model_file import HmmParams

RTOL = 1e-9
FLOOR = 1e-4


def windows(seed: int, n_windows: int = 120, length: int = 25, n_features: int = 3) -> np.ndarray:
    """Smooth, modulated windows like force/torque (random walks about a per-window offset)."""
    rng = np.random.default_rng(seed)
    walk = np.cumsum(rng.normal(size=(n_windows, length, n_features)), axis=1) * 0.3
    return walk + rng.normal(scale=2.0, size=(n_windows, 1, n_features))


def both(sequences: np.ndarray, initial: HmmParams, n_iter: int, tol: float = -np.inf):
    """Run hmmlearn and the batched fit from ``initial``; return (hmmlearn model, result)."""
    n_windows, length, n_features = sequences.shape
    prior = FLOOR * np.broadcast_to(np.eye(n_features), (initial.n_states, n_features, n_features))
    model = to_hmmlearn(initial, n_iter=n_iter, tol=tol, covars_prior=np.array(prior), params="stmc")
    with threadpool_limits(limits=1, user_api="blas"):
        model.fit(sequences.reshape(-1, n_features), np.full(n_windows, length))
        result = baum_welch.fit(sequences, initial, n_iter=n_iter, tol=tol, covars_prior=prior)
    return model, result


def assert_same_fit(model, result: baum_welch.BaumWelchResult) -> None:
    np.testing.assert_allclose(result.history, list(model.monitor_.history), rtol=RTOL, atol=0)
    assert result.n_iter == model.monitor_.iter
    np.testing.assert_allclose(result.startprob, model.startprob_, rtol=RTOL, atol=1e-13)
    np.testing.assert_allclose(result.transmat, model.transmat_, rtol=RTOL, atol=1e-13)
    scale = np.abs(model.means_).max()
    np.testing.assert_allclose(result.means, model.means_, rtol=RTOL, atol=1e-12 * scale)
    cov_scale = np.abs(model.covars_).max()
    np.testing.assert_allclose(result.covars, model.covars_, rtol=RTOL, atol=1e-12 * cov_scale)


@pytest.mark.parametrize("n_states", [1, 2, 3, 4, 5, 6, 7])
def test_same_parameters_and_history_as_hmmlearn(n_states: int) -> None:
    sequences = windows(n_states)
    initial, _, _ = kmeans_initial_params(sequences, n_states, np.random.default_rng(n_states), FLOOR)
    model, result = both(sequences, initial, n_iter=15)
    assert len(result.history) == 15
    assert_same_fit(model, result)


def test_same_stop_at_convergence() -> None:
    sequences = windows(11)
    initial, _, _ = kmeans_initial_params(sequences, 3, np.random.default_rng(3), FLOOR)
    model, result = both(sequences, initial, n_iter=200, tol=1e-2)
    assert result.n_iter < 200 and result.converged
    assert_same_fit(model, result)


def near_singular(scale: float) -> np.ndarray:
    """Windows whose first cluster has fx = 1.5 with standard deviation ``scale``."""
    rng = np.random.default_rng(5)
    sequences = windows(5, n_windows=80)
    sequences[:40, :, 2] = 1.5 + scale * rng.normal(size=(40, 25))
    sequences[:40, :, :2] = rng.normal(loc=-6.0, size=(40, 25, 2))
    return sequences


def test_near_singular_covariance() -> None:
    # One state's fx varies by 3e-3: a covariance eigenvalue ~1e-5 against ~1 for the others.
    sequences = near_singular(3e-3)
    initial, _, _ = kmeans_initial_params(sequences, 3, np.random.default_rng(1), FLOOR)
    model, result = both(sequences, initial, n_iter=10)
    assert np.linalg.eigvalsh(result.covars).min() < 2e-5
    assert_same_fit(model, result)


def test_covariance_made_of_the_prior_alone() -> None:
    # fx exactly constant in one cluster: that eigenvalue is covars_prior / occupancy (1e-7).
    # hmmlearn's scatter formula (sum γx² − 2 sum γx·μ + μ² sum γ) cancels ~2250 down to ~1e-13
    # there, so its own rounding is ~2e-9 of the variance, and the log-determinant carries that
    # into the log-likelihood of every tick: the two fits can only agree to ~5e-9 here.
    sequences = near_singular(0.0)
    initial, _, _ = kmeans_initial_params(sequences, 3, np.random.default_rng(1), FLOOR)
    model, result = both(sequences, initial, n_iter=10)
    assert np.linalg.eigvalsh(result.covars).min() < 2e-7
    np.testing.assert_allclose(result.history, list(model.monitor_.history), rtol=1e-8, atol=0)
    np.testing.assert_allclose(result.means, model.means_, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(result.covars, model.covars_, rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(result.transmat, model.transmat_, rtol=1e-8, atol=1e-13)


def test_window_whose_scaling_underflows_is_done_in_log_space() -> None:
    # State 0 cannot reach states 1, 2; a window that starts near state 0 and jumps 100 sd away
    # leaves all its forward mass on a state whose density is below exp(-745) of the best one's.
    rng = np.random.default_rng(2)
    sequences = np.concatenate(
        [
            rng.normal(size=(30, 20, 3)),
            rng.normal(loc=(100.0, 0.0, 0.0), size=(30, 20, 3)),
            rng.normal(loc=(100.0, 5.0, 0.0), size=(30, 20, 3)),
        ]
    )
    sequences[0, 10:] = rng.normal(loc=(100.0, 0.0, 0.0), size=(10, 3))
    initial = HmmParams(
        np.array([0.4, 0.3, 0.3]),
        np.array([[1.0, 0.0, 0.0], [0.0, 0.6, 0.4], [0.0, 0.4, 0.6]]),
        np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [100.0, 5.0, 0.0]]),
        np.broadcast_to(np.eye(3), (3, 3, 3)),
    )
    layout = np.ascontiguousarray(sequences.transpose(2, 1, 0).reshape(3, -1))
    log_b = baum_welch.log_densities(layout, initial.means, initial.covars).reshape(3, 20, 90).transpose(1, 0, 2)
    *_, failed = baum_welch._estep_scaled(np.ascontiguousarray(log_b), initial.startprob, initial.transmat)
    assert failed.tolist() == [True] + [False] * 89
    model, result = both(sequences, initial, n_iter=5)
    assert_same_fit(model, result)
    assert result.transmat[0, 1] == 0.0 and result.transmat[1, 0] == 0.0  # forbidden stays forbidden


def test_empty_state_fails_as_hmmlearn_fails() -> None:
    # A state 1000 sd from every vector gets no occupancy; hmmlearn's next E-step then refuses
    # the NaN covariance with ValueError, and so does the batched fit.
    sequences = windows(3, n_windows=60)
    initial, _, _ = kmeans_initial_params(sequences, 3, np.random.default_rng(0), FLOOR)
    means = np.array(initial.means)
    means[2] = 1000.0
    initial = HmmParams(initial.startprob, initial.transmat, means, initial.covars)
    prior = FLOOR * np.broadcast_to(np.eye(3), (3, 3, 3))
    with pytest.raises(ValueError):
        to_hmmlearn(initial, n_iter=5, tol=-np.inf, covars_prior=np.array(prior), params="stmc").fit(
            sequences.reshape(-1, 3), np.full(60, 25)
        )
    with pytest.raises(ValueError):
        baum_welch.fit(sequences, initial, n_iter=5, tol=-np.inf, covars_prior=prior)


def test_train_hmm_backends_agree_and_record_which() -> None:
    sequences = windows(21, n_windows=90)
    config = HmmTrainingConfig(n_iter=40, tol=1e-3, n_restarts=2, seed=4)
    batched = train_hmm(sequences, 4, config)
    reference = train_hmm(sequences, 4, HmmTrainingConfig(n_iter=40, tol=1e-3, n_restarts=2, seed=4, backend="hmmlearn"))
    assert batched.record.config["backend"] == "batched" and reference.record.config["backend"] == "hmmlearn"
    assert batched.record.restart == reference.record.restart
    assert batched.record.n_iter == reference.record.n_iter
    assert batched.record.log_likelihood == pytest.approx(reference.record.log_likelihood, rel=RTOL)
    for name in ("startprob", "transmat", "means", "covars"):
        np.testing.assert_allclose(getattr(batched.params, name), getattr(reference.params, name), rtol=RTOL, atol=1e-12)


def test_unknown_backend_is_refused() -> None:
    from pipeline.core.errors import ConfigError

    with pytest.raises(ConfigError, match="backend"):
        HmmTrainingConfig(backend="gpu")
