"""Recognizer variants: the selection sees the train split only, and the rest of the contract."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from pipeline.studies import train_variant, variant_family, variants
from pipeline.cli import main
from pipeline.core.config import DatasetConfig, SegmentConfig
from pipeline.core.errors import PipelineError
from pipeline.models.hmm import HmmTrainingConfig, train_hmm_with_covariance
from pipeline.models.model_file import model_to_bytes
from pipeline.models.scoring import score_sequences
from pipeline.io.sequences import SequenceSet, read_sequences
from pipeline.recognize.recognizers import LikelihoodRule
from pipeline.studies.variant_family import GridBlock, HmmKey, Scaler, fit_decision, fit_pair
from pipeline.studies.variants import TABLE_COLUMNS, grouped_folds, run_variants, train_windows, variants_table

FAST = HmmTrainingConfig(n_iter=8, tol=1e-2, n_restarts=1, seed=3)
GRID = (
    GridBlock(("thesis", "z"), ("full",), (2,), (10, 25), ("ll", "threshold")),
    GridBlock(("z_diff",), ("diag",), (2,), (10,), ("ll", "logistic")),
)


def synthetic(seed: int = 5, recordings: int = 9) -> SequenceSet:
    """Per intent, recordings of 45 ticks cut into windows of 25 at shifts 0, 10, 20 (overlapping, as the Jahmm files).

    A recording's windows share observation vectors, so they form one overlap group; the split
    puts every third recording's windows in the test split.
    """
    rng = np.random.default_rng(seed)
    arrays, rows = [], []
    for intent, offset in (("rotation", 0.6), ("translation", -0.6)):
        for r in range(recordings):
            noise = rng.normal(size=(45, 3))
            for t in range(1, 45):
                noise[t] = 0.8 * noise[t - 1] + 0.6 * noise[t]
            recording = noise * np.array([0.5, 0.4, 3.0]) + offset * np.array([1.0, -1.0, 4.0])
            for shift in (0, 10, 20):
                arrays.append(recording[shift : shift + 25])
                rows.append(
                    {
                        "seq_id": len(rows),
                        "trial_id": f"{intent}_{r}_{shift}",
                        "condition": "rottra",
                        "intent": intent,
                        "split": "test" if r % 3 == 2 else "train",
                    }
                )
    return SequenceSet(
        np.array(arrays), pl.DataFrame(rows), ("ty", "tz", "fx"), 25, "synthetic split by recording", Path("synthetic.parquet")
    )


def poisoned(data: SequenceSet, seed: int = 11) -> SequenceSet:
    arrays = data.arrays.copy()
    test = (data.frame["split"] == "test").to_numpy()
    arrays[test] = np.random.default_rng(seed).normal(scale=50.0, size=arrays[test].shape)
    return SequenceSet(arrays, data.frame, data.features, data.window, data.split_note, data.source)


@pytest.fixture(scope="module")
def data() -> SequenceSet:
    return synthetic()


@pytest.fixture(scope="module")
def document(data) -> dict:
    return run_variants(data, FAST, grid=GRID, n_folds=3)


def test_cross_validation_sees_train_rows_only(data, monkeypatch):
    seen = []
    original = variants.cross_validate

    def recording(vs, train, folds, config, seed):
        seen.append((train, folds))
        return original(vs, train, folds, config, seed)

    monkeypatch.setattr(variants, "cross_validate", recording)
    run_variants(data, FAST, grid=GRID[:1], n_folds=3)
    ((train, folds),) = seen
    split = data.frame["split"].to_numpy()
    test_ids = set(data.frame["seq_id"].to_numpy()[split == "test"].tolist())
    assert test_ids and not test_ids & set(train.seq_ids.tolist())
    assert sorted(train.seq_ids.tolist()) == sorted(data.frame["seq_id"].to_numpy()[split == "train"].tolist())
    # Not one test window's values reach the selection, not even as a copy.
    test_rows = {row.tobytes() for window in data.arrays[split == "test"] for row in window}
    assert not test_rows & {row.tobytes() for window in train.raw for row in window}
    # Folds: every train position exactly once; a group (a recording's overlapping windows) in one fold only.
    assert sorted(np.concatenate(folds).tolist()) == list(range(len(train.seq_ids)))
    fold_of = {g: {i for i, held in enumerate(folds) if g in set(train.groups[held].tolist())} for g in set(train.groups.tolist())}
    assert all(len(f) == 1 for f in fold_of.values())
    assert len(fold_of) == 2 * 6  # 6 train recordings per intent


def test_poisoning_the_test_split_changes_no_cv_number_nor_the_selection(data, document):
    again = run_variants(poisoned(data), FAST, grid=GRID, n_folds=3)
    assert [r["cv_accuracy"] for r in again["variants"]] == [r["cv_accuracy"] for r in document["variants"]]
    assert again["selected"]["variant"] == document["selected"]["variant"]
    assert again["folds"] == document["folds"]
    assert [r["test_accuracy"] for r in again["variants"]] != [r["test_accuracy"] for r in document["variants"]]


def test_standardisation_is_fitted_on_training_windows_only(data, document):
    train = train_windows(data)
    key = HmmKey("z", "full", 2, 10)
    pair = fit_pair(key, train.raw, train.intents, FAST)
    vectors = train.raw[:, -10:].reshape(-1, 3)
    np.testing.assert_allclose(pair.scaler.mean, vectors.mean(axis=0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(pair.scaler.sd, vectors.std(axis=0), rtol=0, atol=1e-12)
    everything = data.arrays[:, -10:].reshape(-1, 3)
    assert not np.allclose(pair.scaler.mean, everything.mean(axis=0))
    # The final models' scaler is the train split's (the poisoned test split leaves it alone).
    selected = next(r for r in document["variants"] if r["selected"])
    derived = variant_family.FEATURE_SETS[selected["features"]].windows(train.raw, selected["window"])
    expected = Scaler.fit(derived, variant_family.FEATURE_SETS[selected["features"]].standardise)
    assert document["selected"]["scaler"]["mean"] == pytest.approx(list(expected.mean), abs=1e-12)
    assert run_variants(poisoned(data), FAST, grid=GRID, n_folds=3)["selected"]["scaler"] == document["selected"]["scaler"]
    # Not standardised: the identity.
    assert Scaler.fit(derived, False).apply(derived) is not derived
    np.testing.assert_array_equal(Scaler.fit(derived, False).apply(derived), derived)


def test_same_input_same_document(data, document):
    assert run_variants(data, FAST, grid=GRID, n_folds=3) == document


def test_decisions_are_fitted_on_what_they_are_given():
    ll = np.array([[-1.0, -1.4], [-1.0, -1.2], [-1.1, -1.0], [-1.5, -1.0]])
    truth = np.array(["rotation", "rotation", "translation", "translation"])
    threshold = fit_decision("threshold", ll, truth, 0)
    assert threshold.rotation(ll).tolist() == [True, True, False, False]
    assert threshold.threshold == 0.0  # every separating threshold ties: the one nearest the thesis' 0
    shifted = ll + np.array([0.0, -1.0])  # the rotation model scores 1 nat per tick higher on everything
    assert fit_decision("threshold", shifted, truth, 0).rotation(shifted).tolist() == [True, True, False, False]
    assert LikelihoodRule("ll").rotation(shifted).tolist() == [True, True, True, True]
    logistic = fit_decision("logistic", shifted, truth, 0)
    assert logistic.rotation(shifted).tolist() == [True, True, False, False]


def test_table_columns_and_one_selected_row(document, tmp_path):
    table = variants_table(document)
    assert (
        table.header
        == TABLE_COLUMNS
        == ("variant", "features", "covariance", "states", "window", "cv_accuracy", "test_accuracy", "selected")
    )
    assert len(table.rows) == len(document["variants"]) == 2 * 2 * 2 + 2
    assert [row[-1] for row in table.rows].count("yes") == 1
    assert any("95.8 %" in note for note in table.notes) and any("Held out" in note for note in table.notes)
    from pipeline.core.tables import write_table

    _, _, csv_path = write_table(table, tmp_path / "table_variants_kuka2016")
    with csv_path.open() as f:
        assert next(csv.reader(f)) == list(TABLE_COLUMNS)
    # A window the features cannot have (first differences need the tick before the window) is skipped.
    keys = {v.hmm for v in variant_family.expand_grid(variant_family.DEFAULT_GRID, 25)}
    assert HmmKey("z", "full", 5, 25) in keys and not any(k.features == "z_diff" and k.window == 25 for k in keys)


def test_selection_ties_go_to_the_simpler_variant():
    vs = variant_family.expand_grid([GridBlock(("z",), ("full", "diag"), (2, 3), (10, 20), ("ll",))], 25)
    cv = {v.name: 0.9 for v in vs}
    assert variants.select_variant(vs, cv).name == "z/diag/S2/L10/ll"
    cv["z/full/S3/L20/ll"] = 0.95
    assert variants.select_variant(vs, cv).name == "z/full/S3/L20/ll"


def test_bad_input_is_one_line(tmp_path, capsys):
    args = [
        "select-variants",
        "--sequences",
        str(tmp_path / "missing.parquet"),
        "--output",
        str(tmp_path / "v.json"),
        "--table-stem",
        str(tmp_path / "t"),
        "--figure-stem",
        str(tmp_path / "f"),
        "--hmm-config",
        "{}",
        "--seed",
        "1",
    ]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err
    assert main([*args, "--dataset", "Bad-Name"]) == 2
    assert "--dataset" in capsys.readouterr().err
    assert not (tmp_path / "v.json").exists()


def test_folds_need_enough_groups(data):
    with pytest.raises(PipelineError, match="groups"):
        grouped_folds(train_windows(data), 7, 0)


KUKA2016 = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "kuka2016"


def real_sequences(tmp_path: Path) -> Path:
    """The kuka2016 Jahmm windows as sequences.parquet (skips the test in a clone without ../shared)."""
    if not KUKA2016.is_dir():
        pytest.skip(f"real 2016 recordings not found at {KUKA2016} (a clone without ../shared)")
    from pipeline.io.kuka2016 import run_jahmm

    cfg = DatasetConfig.from_dict(
        "kuka2016",
        {
            "path": str(KUKA2016),
            "max_gap_ms": 600,
            "frame": "x_base_z_down",
            "sequences": {"rotation": "dataTrainRot.txt", "translation": "dataTrainTra.txt"},
        },
    )
    path = tmp_path / "sequences.parquet"
    run_jahmm(cfg, SegmentConfig(seed=2016), path)
    return path


def test_real_windows_grouped_cv_and_untouched_test_split(tmp_path):
    path = real_sequences(tmp_path)
    data = read_sequences(path)
    grid = (GridBlock(("thesis",), ("full",), (3,), (25,), ("ll",)), GridBlock(("z",), ("diag",), (2,), (15,), ("ll",)))
    config = HmmTrainingConfig(n_iter=30, n_restarts=1, seed=2016)
    document = run_variants(data, config, grid=grid, n_folds=3)
    assert document["windows"] == {"train": {"rotation": 80, "translation": 80}, "test": {"rotation": 40, "translation": 40}}
    # The overlap groups the importer recorded: none is split across folds, none reaches from train into a fold's test.
    import pyarrow.parquet as pq

    groups = json.loads(pq.read_schema(path).metadata[b"overlap_groups"])
    trial_of = dict(zip(data.frame["seq_id"].to_list(), data.frame["trial_id"].to_list()))
    test_trials = set(data.frame.filter(pl.col("split") == "test")["trial_id"].to_list())
    fold_groups = [{groups[trial_of[s]] for s in fold["seq_ids"]} for fold in document["folds"]]
    assert all(not a & b for i, a in enumerate(fold_groups) for b in fold_groups[i + 1 :])
    assert not {trial_of[s] for fold in document["folds"] for s in fold["seq_ids"]} & test_trials
    for row in document["variants"]:
        assert 0.75 <= row["cv_accuracy"] <= 1 and 0.75 <= row["test_accuracy"] <= 1, row
    assert poisoned_real_cv(data, config, grid) == [r["cv_accuracy"] for r in document["variants"]]


def poisoned_real_cv(data: SequenceSet, config: HmmTrainingConfig, grid) -> list[float]:
    return [r["cv_accuracy"] for r in run_variants(poisoned(data), config, grid=grid, n_folds=3)["variants"]]


# --- the selected variant as the fifth method --------------------------------------------


@pytest.mark.parametrize("decision", ["ll", "threshold", "logistic"])
def test_folded_models_decide_as_the_standardised_pair(data, decision):
    """The models stored for raw features (standardisation folded in) give the z-space pair's decisions."""
    variant = variant_family.Variant(HmmKey("z_diff", "full", 2, 12), decision)
    trained = train_variant.train_selected(variant, data, FAST, seed=3)
    train = train_windows(data)
    pair = fit_pair(variant.hmm, train.raw, train.intents, FAST)
    rule = fit_decision(decision, pair.log_likelihoods(train.raw), train.intents, 3)
    test = (data.frame["split"] == "test").to_numpy()
    expected = rule.rotation(pair.log_likelihoods(data.arrays[test]))
    np.testing.assert_array_equal(trained.decide(data.arrays[test]), expected)
    # Each window's LL differs by −L · Σ log sd, the same for both models.
    x_raw = variant_family.FEATURE_SETS["z_diff"].windows(data.arrays[test], 12)
    shift = 12 * np.sum(np.log(pair.scaler.sd))
    for intent in variant_family.LABELLED_INTENTS:
        np.testing.assert_allclose(
            score_sequences(trained.models[intent].params, x_raw),
            score_sequences(pair.models[intent], pair.features(data.arrays[test])) - shift,
            rtol=1e-9,
            atol=1e-6,
        )
    assert trained.models["rotation"].features == ("ty", "tz", "fx", "d_ty", "d_tz", "d_fx")
    assert trained.test_accuracy == float(variant_family.balanced_accuracy_of_decisions(data.frame["intent"].to_numpy()[test], expected))


def test_the_test_split_does_not_train_the_fifth_method(data):
    variant = variant_family.Variant(HmmKey("z_diff", "full", 2, 12), "threshold")
    clean, dirty = train_variant.train_selected(variant, data, FAST, 3), train_variant.train_selected(variant, poisoned(data), FAST, 3)
    for intent in variant_family.LABELLED_INTENTS:
        assert model_to_bytes(clean.models[intent]) == model_to_bytes(dirty.models[intent])
    assert clean.rule == dirty.rule and clean.test_accuracy != dirty.test_accuracy


def test_train_variant_on_the_real_windows_gives_the_selection_s_test_accuracy_and_a_recognizer(tmp_path, capsys):
    """CLI on the real kuka2016 windows: the stored recognizer decides each held-out window as the selection scored it."""
    from pipeline.recognize.factory import RecognizerConfig, load_recognizer

    sequences = real_sequences(tmp_path)
    data = read_sequences(sequences)
    config = HmmTrainingConfig(seed=2016, **variant_family.VARIANT_TRAINING)
    document = run_variants(data, config, grid=(GridBlock(("z_diff",), ("full",), (3,), (20,), ("ll",)),), n_folds=3)
    (tmp_path / "variants.json").write_text(json.dumps(document))
    out = tmp_path / "models"
    assert (
        main(
            [
                "train-variant",
                "--variants",
                str(tmp_path / "variants.json"),
                "--sequences",
                str(sequences),
                "--out-dir",
                str(out),
                "--hmm-config",
                "{}",
                "--seed",
                "2016",
            ]
        )
        == 0
    )
    summary = json.loads((out / "selection.json").read_text())
    assert summary["variant"] == "z_diff/full/S3/L20/ll" and summary["method"] == "2HMMs_CV"
    assert summary["test_accuracy"] == document["selected"]["test_accuracy"]
    assert summary["trained_on"]["windows"]["train"] == {"rotation": 80, "translation": 80}
    recognizer = load_recognizer("2HMMs_CV", out, RecognizerConfig(initial="rotation", warmup="wait"))
    test = data.frame["split"].to_numpy() == "test"
    decided = []
    for window in data.arrays[test]:
        zeros = np.zeros(len(window))
        frames = pl.DataFrame({"fx": window[:, 2], "fy": zeros, "fz": zeros, "tx": zeros, "ty": window[:, 0], "tz": window[:, 1]})
        decided.append(recognizer.batch(frames)["predicted"][-1] == "rotation")
    truth = data.frame["intent"].to_numpy()[test]
    assert float(variant_family.balanced_accuracy_of_decisions(truth, np.array(decided))) == document["selected"]["test_accuracy"]
    # A document without a selected row is refused in one line, and nothing is left behind.
    document["variants"] = [dict(r, selected=False) for r in document["variants"]]
    (tmp_path / "none.json").write_text(json.dumps(document))
    capsys.readouterr()
    assert (
        main(
            [
                "train-variant",
                "--variants",
                str(tmp_path / "none.json"),
                "--sequences",
                str(sequences),
                "--out-dir",
                str(tmp_path / "other"),
                "--hmm-config",
                "{}",
                "--seed",
                "2016",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err.strip()
    assert "none.json: variants: expected exactly one selected variant, got 0" in err and "\n" not in err
    assert not (tmp_path / "other").exists() or not any((tmp_path / "other").iterdir())


def test_a_variant_fit_whose_restarts_all_degenerate_gets_further_seeded_restarts(monkeypatch: pytest.MonkeyPatch):
    """hmmlearn can leave a state that is never left with a zero transmat row (seed 7 of the default
    study hit it in one cross-validation fold): the next seeded restarts are tried before giving up."""
    from hmmlearn.hmm import GaussianHMM

    from pipeline.core.errors import PipelineError
    from pipeline.models.hmm import HmmTrainingConfig

    rng = np.random.default_rng(7)
    windows = np.concatenate([rng.normal(0.0, 1.0, (20, 10, 2)), rng.normal(3.0, 1.0, (20, 10, 2))])
    config = HmmTrainingConfig(n_restarts=1, n_iter=10)
    real_fit, calls = GaussianHMM.fit, []

    def failing_first(failures):
        def fit(self, *args, **kwargs):
            calls.append(1)
            if len(calls) <= failures:
                raise ValueError("transmat_ rows must sum to 1 (got [0.0])")
            return real_fit(self, *args, **kwargs)

        return fit

    monkeypatch.setattr(GaussianHMM, "fit", failing_first(2))  # restart 0: both implementations
    params, record = train_hmm_with_covariance(windows, 2, "diag", config, label="cell")
    assert record.restart == 1 and len(calls) == 3
    assert np.allclose(np.asarray(params.transmat).sum(axis=1), 1.0)
    calls.clear()
    monkeypatch.setattr(GaussianHMM, "fit", failing_first(10**6))
    with pytest.raises(PipelineError, match="every one of 3 restarts"):
        train_hmm_with_covariance(windows, 2, "diag", config, label="cell")
    assert len(calls) == 6
