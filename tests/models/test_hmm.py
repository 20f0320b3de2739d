"""Training: the thesis' initialisation, hmmlearn Baum–Welch, restarts, the floor, determinism."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from hmmlearn.hmm import GaussianHMM

from pipeline.core.errors import ConfigError, PipelineError
from pipeline.models.hmm import HmmTrainingConfig, count_transitions, from_hmmlearn, kmeans_initial_params, to_hmmlearn, train_hmm
from pipeline.models.model_file import HmmModel, model_to_bytes
from pipeline.models.scoring import score_sequences

FAST = HmmTrainingConfig(n_iter=20, tol=1e-3, n_restarts=2, seed=7)


def true_model() -> GaussianHMM:
    model = GaussianHMM(n_components=3, covariance_type="full")
    model.n_features = 3
    model.startprob_ = np.array([0.6, 0.3, 0.1])
    model.transmat_ = np.array([[0.8, 0.15, 0.05], [0.1, 0.8, 0.1], [0.05, 0.15, 0.8]])
    model.means_ = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, -3.0], [-2.0, 1.0, 4.0]])
    model.covars_ = np.array([np.eye(3) * 0.3, np.eye(3) * 0.2, np.eye(3) * 0.4])
    return model


def sample_sequences(seed: int, n_sequences: int = 30, length: int = 15) -> np.ndarray:
    model = true_model()
    return np.stack([model.sample(length, random_state=seed + i)[0] for i in range(n_sequences)])


def test_count_transitions_on_a_hand_made_labelling() -> None:
    labels = np.array(
        [
            [0, 0, 1, 1, 2],  # 0→0, 0→1, 1→1, 1→2
            [1, 2, 2, 0, 0],  # 1→2, 2→2, 2→0, 0→0
            [0, 1, 0, 1, 1],  # 0→1, 1→0, 0→1, 1→1
        ]
    )
    startprob, transmat = count_transitions(labels, 4)
    np.testing.assert_array_equal(startprob, [2 / 3, 1 / 3, 0.0, 0.0])
    expected = np.array(
        [
            [2 / 5, 3 / 5, 0.0, 0.0],  # from 0: 0→0 ×2, 0→1 ×3
            [1 / 5, 2 / 5, 2 / 5, 0.0],  # from 1: 1→0, 1→1 ×2, 1→2 ×2
            [1 / 2, 0.0, 1 / 2, 0.0],  # from 2: 2→0, 2→2; the last 2 ends a sequence
            [0.25, 0.25, 0.25, 0.25],  # state 3 never occurs: uniform row
        ]
    )
    np.testing.assert_allclose(transmat, expected, rtol=0, atol=1e-15)
    # Transitions are counted within sequences only: the 2 ending row 0 is not followed by row 1's 1.
    _, joined = count_transitions(labels.reshape(1, -1), 4)
    assert joined[2, 1] > 0 and transmat[2, 1] == 0


def test_kmeans_initialisation_finds_the_clusters(seed: int) -> None:
    sequences = sample_sequences(seed)
    params, labels, events = kmeans_initial_params(sequences, 3, np.random.default_rng(seed), 1e-4)
    assert labels.shape == sequences.shape[:2] and events == []
    found = sorted(map(tuple, np.round(params.means, 0)))
    assert found == sorted(map(tuple, np.round(true_model().means_, 0))), f"seed={seed}"
    # The counted matrices are the ones count_transitions gives for the labels.
    startprob, transmat = count_transitions(labels, 3)
    np.testing.assert_array_equal(params.startprob, startprob)
    np.testing.assert_array_equal(params.transmat, transmat)
    vectors = sequences.reshape(-1, 3)
    for state in range(3):
        np.testing.assert_allclose(params.covars[state], np.cov(vectors[labels.ravel() == state], rowvar=False))


def test_training_reaches_the_true_models_likelihood(seed: int) -> None:
    sequences = sample_sequences(seed)
    trained = train_hmm(sequences, 3, FAST)
    true_ll = true_model().score(sequences.reshape(-1, 3), [sequences.shape[1]] * len(sequences))
    assert trained.record.log_likelihood >= true_ll - 1.0, f"seed={seed}"
    assert trained.record.n_sequences == 30 and trained.record.config_sha256 == FAST.sha256()
    np.testing.assert_allclose(score_sequences(trained.params, sequences).sum(), trained.record.log_likelihood, rtol=1e-10)


def _as_model(trained) -> HmmModel:
    return HmmModel(trained.params, ("ty", "tz", "fx"), 15, "rotation", ("impedance",), "2HMMs_OnlyImp", trained.record, {})


def test_same_seed_gives_identical_bytes_and_best_restart_wins(seed: int) -> None:
    sequences = sample_sequences(seed)
    first = train_hmm(sequences, 4, FAST)
    again = train_hmm(sequences, 4, FAST)
    assert model_to_bytes(_as_model(first)) == model_to_bytes(_as_model(again))
    single = [train_hmm(sequences, 4, HmmTrainingConfig(n_iter=20, tol=1e-3, n_restarts=1, seed=7))]
    assert first.record.log_likelihood >= single[0].record.log_likelihood


def test_degenerate_feature_triggers_the_floor(seed: int, caplog: pytest.LogCaptureFixture) -> None:
    sequences = sample_sequences(seed)
    sequences[:, :, 2] = 1.5  # a feature that never varies: every covariance is singular
    config = HmmTrainingConfig(n_iter=10, tol=1e-3, n_restarts=1, seed=1, covariance_floor=1e-3)
    with caplog.at_level(logging.WARNING, logger="pipeline.models.hmm"):
        trained = train_hmm(sequences, 2, config, label="constant-fx")
    assert trained.record.floor_events, "the floor should have acted"
    assert any("raised to the floor" in r.getMessage() and "constant-fx" in r.getMessage() for r in caplog.records)
    assert np.linalg.eigvalsh(trained.params.covars).min() >= 1e-3 * (1 - 1e-9)


def test_small_cluster_uses_the_pooled_covariance(seed: int) -> None:
    # Three distinct vectors, one of them seen once: its cluster cannot carry a full covariance,
    # and the other two clusters have zero covariance, which the floor lifts.
    vectors = np.array([[0.0, 0.0]] * 11 + [[1.0, 1.0]] * 12 + [[5.0, -5.0]])
    sequences = vectors.reshape(4, 6, 2)
    params, _, events = kmeans_initial_params(sequences, 3, np.random.default_rng(seed), 1e-3)
    assert any("1 vectors" in event and "covariance of all training vectors" in event for event in events)
    assert any("raised to the floor" in event for event in events)
    assert np.linalg.eigvalsh(params.covars).min() >= 1e-3 * (1 - 1e-9)


def test_fewer_distinct_vectors_than_states_is_a_clear_error(seed: int) -> None:
    sequences = np.tile(np.array([[0.0, 0.0], [1.0, 1.0]]), (4, 3, 1)).reshape(4, 6, 2)
    with pytest.raises(PipelineError, match="every one of 4 restarts"):
        train_hmm(sequences, 3, FAST, label="two points")


def test_every_restart_degenerate_is_a_clear_error(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    import pipeline.models.hmm as hmm

    monkeypatch.setattr(hmm, "_fit_once", lambda *args, **kwargs: None)
    with pytest.raises(PipelineError, match="raise covariance_floor"):
        train_hmm(sample_sequences(seed, 4), 3, FAST, label="cell")


def test_restarts_that_all_degenerate_get_further_seeded_ones(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Seed 7 of the default study hit a fit whose every configured restart left a zero transmat row."""
    import pipeline.models.hmm as hmm

    real_fit_once, tried = hmm._fit_once, []

    def first_ones_degenerate(sequences, n_states, config, restart, label):
        tried.append(restart)
        return None if restart < FAST.n_restarts else real_fit_once(sequences, n_states, config, restart, label)

    monkeypatch.setattr(hmm, "_fit_once", first_ones_degenerate)
    trained = train_hmm(sample_sequences(seed, 4), 2, FAST, label="cell")
    assert tried == [0, 1, 2] and trained.record.restart == 2


def test_hmmlearn_conversion_round_trip(seed: int) -> None:
    params = from_hmmlearn(true_model())
    model = to_hmmlearn(params)
    sequences = sample_sequences(seed, 3)
    assert model.score(sequences[0]) == pytest.approx(true_model().score(sequences[0]), abs=1e-12)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"tol": 0.0}, "tol"),
        ({"n_iter": 0}, "n_iter"),
        ({"n_restarts": 1.5}, "n_restarts"),
        ({"covariance_floor": float("nan")}, "covariance_floor"),
        ({"seed": -1}, "seed"),
    ],
)
def test_config_is_checked(kwargs: dict, field: str) -> None:
    with pytest.raises(ConfigError, match=f"HmmTrainingConfig: {field}:"):
        HmmTrainingConfig(**kwargs)


def test_baum_welch_keeps_the_zeros_the_labels_give_and_cells_count_them(rng) -> None:
    # Two far-apart clusters and sequences that each stay in one: the k-means labels never show
    # 0 → 1 or 1 → 0, so those transitions start at exactly 0, and Baum–Welch never revives them.
    from pipeline.models.model_file import HmmParams
    from pipeline.models.grid import probability_zeros

    low = rng.normal(0.0, 0.3, size=(10, 12, 3))
    high = rng.normal(10.0, 0.3, size=(10, 12, 3))
    sequences = np.concatenate([low, high])
    trained = train_hmm(sequences, 2, HmmTrainingConfig(n_iter=30, n_restarts=1, seed=1))
    transmat = np.asarray(trained.params.transmat)
    assert transmat[0, 1] == 0.0 and transmat[1, 0] == 0.0
    assert probability_zeros(trained.params) == {
        "transmat_entries": 4,
        "transmat_zeros": 2,
        "transmat_negligible": 2,
        "startprob_entries": 2,
        "startprob_zeros": 0,
        "startprob_negligible": 0,
    }
    # Negligible counts the underflowing entries too (zeros included).
    params = HmmParams(
        np.array([1.0, 0.0, 0.0]),
        np.array([[1 - 1e-30, 1e-30, 0.0], [0.5, 0.5, 0.0], [0.2, 0.3, 0.5]]),
        np.zeros((3, 3)),
        np.stack([np.eye(3)] * 3),
    )
    assert probability_zeros(params) == {
        "transmat_entries": 9,
        "transmat_zeros": 2,
        "transmat_negligible": 3,
        "startprob_entries": 3,
        "startprob_zeros": 2,
        "startprob_negligible": 2,
    }


def test_module_doc_says_how_the_initialisation_differs_from_jahmm() -> None:
    import pipeline.models.hmm

    doc = pipeline.models.hmm.__doc__
    assert "Viterbi" in doc and "9 iterations" in doc and "without Viterbi re-labelling" in doc
