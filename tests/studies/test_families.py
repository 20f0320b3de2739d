"""Classifier families beyond the HMM pair: chosen by grouped cross-validation on the train split
alone, every (family, window) scored once on the test split, the same document from the same input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.cli import main
from pipeline.core.fileio import write_parquet
from pipeline.io.sequences import SequenceSet
from pipeline.models.hmm import HmmTrainingConfig
from pipeline.studies import families
from pipeline.studies.families import FAMILIES, WINDOWS, families_table, run_families, summary_features

from test_variants import poisoned, synthetic

FAST = HmmTrainingConfig(n_iter=8, tol=1e-2, n_restarts=1, seed=3)
SOME = (5, 25)  # of WINDOWS: the shortest and the longest


@pytest.fixture(scope="module")
def data() -> SequenceSet:
    return synthetic()


@pytest.fixture(scope="module")
def document(data) -> dict:
    return run_families(data, FAST, windows=SOME)


def test_every_family_at_every_window_it_can_take(document):
    rows = {(r["family"], r["window"]) for r in document["rows"]}
    expected = {(f.name, w) for f in FAMILIES for w in SOME}
    assert set(SOME) <= set(WINDOWS)
    assert rows == expected
    for r in document["rows"]:
        assert len(r["cv_folds"]) == document["n_folds"] and 0 <= r["cv_accuracy"] <= 1 and 0 <= r["test_accuracy"] <= 1


def test_the_choice_is_by_cv_alone(document):
    chosen = [r for r in document["rows"] if r["chosen"]]
    assert len(chosen) == 1 and chosen[0]["cv_accuracy"] == max(r["cv_accuracy"] for r in document["rows"])
    for f in FAMILIES:
        mine = [r for r in document["rows"] if r["family"] == f.name]
        best = [r for r in mine if r["family_choice"]]
        assert len(best) == 1 and best[0]["cv_accuracy"] == max(r["cv_accuracy"] for r in mine)


def test_the_test_split_shapes_no_cv_number_nor_the_choice(data, document):
    other = run_families(poisoned(data), FAST, windows=SOME)
    assert [(r["family"], r["window"], r["cv_accuracy"], r["cv_folds"]) for r in other["rows"]] == [
        (r["family"], r["window"], r["cv_accuracy"], r["cv_folds"]) for r in document["rows"]
    ]
    assert (other["chosen"]["family"], other["chosen"]["window"]) == (document["chosen"]["family"], document["chosen"]["window"])
    assert [r["test_accuracy"] for r in other["rows"]] != [r["test_accuracy"] for r in document["rows"]]


def test_the_families_tell_these_intents_apart(document):
    """The synthetic intents differ in level (0.6 against -0.6 on every feature, scaled): each family's own
    best window decides most held-out windows right."""
    for r in document["rows"]:
        if r["family_choice"]:
            assert r["test_accuracy"] >= 0.75, r


def test_same_input_same_document(data, document):
    assert json.dumps(run_families(data, FAST, windows=SOME), sort_keys=True) == json.dumps(document, sort_keys=True)


def test_summary_features():
    w = np.arange(2 * 4 * 3, dtype=float).reshape(2, 4, 3)
    s = summary_features(w)
    assert s.shape == (2, 15)
    assert np.allclose(s[0, :3], w[0].mean(axis=0)) and np.allclose(s[0, 12:], w[0, -1] - w[0, 0])


def test_the_table_says_whether_the_chosen_family_beats_the_thesis(document):
    table = families_table(document)
    assert table.slug == "families_kuka2016" and len(table.rows) == len(document["rows"])
    assert sum(row[-1] == "chosen" for row in table.rows) == 1
    beats = document["chosen"]["test_accuracy"] * 100 > 95.8
    assert ("The chosen family beats it" in " ".join(table.notes)) == beats
    assert ("No chosen family beats it" in " ".join(table.notes)) != beats


def test_the_verb_writes_json_table_and_figure(data, tmp_path, capsys, monkeypatch):
    import polars as pl

    monkeypatch.setattr(families, "FAMILIES", FAMILIES[:1])  # one family keeps the verb's test quick
    n, length, _ = data.arrays.shape
    frame = data.frame.join(pl.DataFrame({"k": np.arange(length, dtype=np.int32)}), how="cross").sort("seq_id", "k")
    long = frame.with_columns(
        *(pl.Series(name, data.arrays[:, :, i].reshape(-1)) for i, name in enumerate(data.features)),
        pl.col("seq_id").cast(pl.Int64),
    ).select("seq_id", "trial_id", "condition", "intent", "split", "k", *data.features)
    write_parquet(long, tmp_path / "seq.parquet", {"features": list(data.features), "window": str(length)})
    code = main(
        [
            "select-families",
            "--sequences",
            str(tmp_path / "seq.parquet"),
            "--output",
            str(tmp_path / "f.json"),
            "--table-stem",
            str(tmp_path / "table_families_kuka2016"),
            "--figure-stem",
            str(tmp_path / "fig"),
            "--hmm-config",
            json.dumps({"n_iter": 8, "tol": 0.01, "n_restarts": 1}),
            "--seed",
            "3",
        ]
    )
    assert code == 0, capsys.readouterr().err
    assert "chosen stats_logistic" in capsys.readouterr().out
    for name in ("f.json", "table_families_kuka2016.md", "table_families_kuka2016.csv", "fig.png", "fig.svg"):
        assert (tmp_path / name).is_file(), name
    bad = main(
        [
            "select-families",
            "--sequences",
            str(tmp_path / "seq.parquet"),
            "--output",
            str(tmp_path / "g.json"),
            "--table-stem",
            str(tmp_path / "t"),
            "--figure-stem",
            str(tmp_path / "g"),
            "--folds",
            "1",
            "--hmm-config",
            "{}",
            "--seed",
            "3",
        ]
    )
    assert bad == 2 and "--folds: expected at least 2, got 1" in capsys.readouterr().err
    assert not (tmp_path / "g.json").exists()
