"""Selection grids end to end on synthetic sequences files, the sequences contract, tables."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow.parquet as pq
import pytest
from hmmlearn.hmm import GaussianHMM

from pipeline.core.errors import PipelineError
from pipeline.core.fileio import sha256_file
from pipeline.models.hmm import HmmTrainingConfig
from pipeline.models.model_file import array_sha256, json_sha256, read_model
from pipeline.models.grid import balance_windows, balanced_accuracy, id_ranges, parse_id_ranges, run_cell, run_cells
from pipeline.models.selection import run_select, select_cells
from pipeline.report.grid_tables import THESIS_GRID_TABLES, format_percent, grid_table, run_table
from pipeline.io.sequences import load_sequences, read_sequences
from pipeline.core.tables import Table, table_stem, to_csv, to_latex, to_markdown, write_table

FEATURES = ("ty", "tz", "fx")
FAST = HmmTrainingConfig(n_iter=15, tol=1e-2, n_restarts=1, seed=3)


def intent_model(intent: str, condition: str) -> GaussianHMM:
    # Rotation: torque-led (ty, tz); translation: force-led (fx). Mode shifts the means a bit.
    shift = {"impedance": 0.0, "rotation": 0.3, "translation": -0.3, "rottra": 0.0}[condition]
    lead = np.array([[1.5, 1.0, 0.5], [2.0, 1.5, -0.5]]) if intent == "rotation" else np.array([[0.2, 0.1, 3.0], [0.4, -0.2, 5.0]])
    model = GaussianHMM(n_components=2, covariance_type="full")
    model.n_features = 3
    model.startprob_ = np.array([0.7, 0.3])
    model.transmat_ = np.array([[0.85, 0.15], [0.2, 0.8]])
    model.means_ = lead + shift
    model.covars_ = np.array([np.diag([0.3, 0.3, 1.0]), np.diag([0.4, 0.2, 1.5])])
    return model


def write_sequences(
    path: Path,
    seed: int,
    *,
    window: int = 10,
    conditions: tuple[str, ...] = ("impedance", "rotation", "translation"),
    trials_per_intent: int = 6,
    sequences_per_trial: int = 3,
    metadata: dict[bytes, bytes] | None = None,
) -> Path:
    rng = np.random.default_rng(seed)
    rows: list[dict] = []
    seq_id = 0
    for condition in conditions:
        for intent in ("rotation", "translation"):
            model = intent_model(intent, condition)
            for trial in range(trials_per_intent):
                split = "test" if trial % 3 == 2 else "train"
                trial_id = f"{condition}-{intent}-{trial:02d}"
                for _ in range(sequences_per_trial):
                    values, _ = model.sample(window, random_state=int(rng.integers(2**31 - 1)))
                    for k in range(window):
                        rows.append(
                            {
                                "seq_id": seq_id,
                                "trial_id": trial_id,
                                "condition": condition,
                                "intent": intent,
                                "split": split,
                                "k": k,
                                **dict(zip(FEATURES, values[k])),
                            }
                        )
                    seq_id += 1
    frame = pl.DataFrame(rows).with_columns(pl.col("seq_id").cast(pl.Int64), pl.col("k").cast(pl.Int32))
    table = frame.to_arrow()
    meta = {b"features": json.dumps(list(FEATURES)).encode(), b"window": str(window).encode()}
    table = table.replace_schema_metadata({**meta, **(metadata or {})})
    pq.write_table(table, path, compression="zstd")
    return path


def test_load_sequences_follows_the_contract(tmp_path: Path, seed: int) -> None:
    path = write_sequences(tmp_path / "sequences.parquet", seed, window=10)
    arrays, frame = load_sequences(path)
    assert arrays.shape == (3 * 2 * 6 * 3, 10, 3) and arrays.dtype == np.float64
    assert frame.columns == ["seq_id", "trial_id", "condition", "intent", "split"]
    assert frame["seq_id"].to_list() == list(range(len(frame)))
    long = pl.read_parquet(path).sort(["seq_id", "k"])
    np.testing.assert_array_equal(arrays[5, :, 2], long.filter(pl.col("seq_id") == 5)["fx"].to_numpy())


def _rewrite(path: Path, change) -> Path:
    table = pq.read_table(path)
    frame = pl.from_arrow(table)
    result = change(frame, dict(table.schema.metadata))
    frame, metadata = result if isinstance(result, tuple) else (result, dict(table.schema.metadata))
    out = path.with_name("bad.parquet")
    pq.write_table(frame.to_arrow().replace_schema_metadata(metadata), out)
    return out


BAD_FILES = {
    "no features metadata": (lambda f, m: (f, {k: v for k, v in m.items() if k != b"features"}), "metadata.features"),
    "bad window metadata": (lambda f, m: (f, {**m, b"window": b"ten"}), "metadata.window"),
    "missing column": (lambda f, m: f.drop("split"), "split"),
    "feature not float": (lambda f, m: f.with_columns(pl.col("tz").cast(pl.Float32)), "tz"),
    "wrong column order": (lambda f, m: f.select(["seq_id", "trial_id", "condition", "intent", "split", "k", "tz", "ty", "fx"]), "columns"),
    "bad intent": (
        lambda f, m: f.with_columns(pl.when(pl.col("seq_id") == 3).then(pl.lit("rest")).otherwise(pl.col("intent")).alias("intent")),
        "intent",
    ),
    "missing row": (lambda f, m: f.filter(~((pl.col("seq_id") == 4) & (pl.col("k") == 7))), "k"),
    "k gap": (
        lambda f, m: f.with_columns(
            pl.when((pl.col("seq_id") == 4) & (pl.col("k") == 7)).then(pl.lit(8, pl.Int32)).otherwise(pl.col("k")).alias("k")
        ),
        "k",
    ),
    "nan value": (lambda f, m: f.with_columns(pl.when(pl.col("seq_id") == 2).then(float("nan")).otherwise(pl.col("fx")).alias("fx")), "fx"),
    "label varies in sequence": (
        lambda f, m: f.with_columns(
            pl.when((pl.col("seq_id") == 1) & (pl.col("k") == 0)).then(pl.lit("test")).otherwise(pl.col("split")).alias("split")
        ),
        "split",
    ),
    "trial on both sides": (
        lambda f, m: f.with_columns(pl.when(pl.col("seq_id") == 0).then(pl.lit("test")).otherwise(pl.col("split")).alias("split")),
        "split",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_load_sequences_refuses_bad_files(tmp_path: Path, seed: int, case: str) -> None:
    change, column = BAD_FILES[case]
    good = write_sequences(tmp_path / "sequences.parquet", seed, window=10, conditions=("impedance",), trials_per_intent=3)
    bad = _rewrite(good, change)
    with pytest.raises(PipelineError) as info:
        load_sequences(bad)
    assert str(info.value).startswith(f"{bad}: {column}:"), str(info.value)


def test_load_sequences_refuses_non_parquet(tmp_path: Path) -> None:
    path = tmp_path / "sequences.parquet"
    path.write_text("not parquet")
    with pytest.raises(PipelineError, match="Parquet"):
        load_sequences(path)


def test_grid_cells_select_and_table_end_to_end(tmp_path: Path, seed: int) -> None:
    sequences = write_sequences(tmp_path / "sequences_L10.parquet", seed, window=10)
    cells = []
    for mode in ("rotation", "translation"):
        cells += run_cells(sequences, tmp_path / "grid" / "4HMMs" / mode, method="4HMMs", column=mode, states=[1, 2], config=FAST)
    assert cells[1] == tmp_path / "grid" / "4HMMs" / "rotation" / "states_2" / "cell.json"
    result = json.loads(cells[1].read_text())
    assert result["conditions"] == ["rotation"] and result["n_test"] == 2 * 2 * 3
    assert result["accuracy"] >= 0.9, f"seed={seed}: well-separated intents should be recognised"
    model = read_model(cells[1].parent / "model_rotation.json")
    assert model.n_states == 2 and model.window == 10 and model.features == FEATURES and model.method == "4HMMs"

    # Same seed, same inputs → byte-identical cell and model files.
    again = run_cell(sequences, tmp_path / "again", method="4HMMs", column="rotation", n_states=2, config=FAST)
    assert again.read_bytes() == cells[1].read_bytes()
    assert (again.parent / "model_translation.json").read_bytes() == (cells[1].parent / "model_translation.json").read_bytes()

    selection = run_select(cells, tmp_path / "models" / "4HMMs", per_column=True)
    chosen = json.loads(selection.read_text())["selected"]
    assert set(chosen) == {"rotation", "translation"}
    for mode in chosen:
        installed = read_model(tmp_path / "models" / "4HMMs" / mode / "translation.json")
        assert installed.conditions == (mode,) and installed.n_states == chosen[mode]["n_states"]

    spec = THESIS_GRID_TABLES[12]
    stem = table_stem(tmp_path / "tables", spec.number, spec.slug)
    paths = run_table(cells, stem, spec=spec, selection=selection, notes=["Simulated data."])
    markdown = paths[0].read_text()
    assert markdown.startswith("**Table 12: Accuracy when using HMMs")
    assert "| No. of States\\Cases | HMMs in Rotation mode | HMMs in Translation mode |" in markdown
    assert "Test split: split column of sequences_L10.parquet" in markdown and "Selected" in markdown
    assert "ranked by balanced accuracy" in markdown and "windows before balancing" in markdown
    csv_lines = paths[2].read_text().splitlines()
    assert csv_lines[0] == "No. of States\\Cases,HMMs in Rotation mode,HMMs in Translation mode"
    assert [line.split(",")[0] for line in csv_lines[1:]] == [
        "1",
        "2",
        "1 states: recall R / T",
        "2 states: recall R / T",
        "Majority class",
        "Train windows per intent",
        "Test windows per intent",
    ]
    # Balanced already (write_sequences): 6 test and 12 train windows of each intent per mode.
    assert csv_lines[-3:] == ["Majority class,50.0,50.0", "Train windows per intent,12,12", "Test windows per intent,6,6"]
    first = [p.read_bytes() for p in paths]
    assert [p.read_bytes() for p in run_table(cells, stem, spec=spec, selection=selection, notes=["Simulated data."])] == first


def test_cell_without_its_condition_is_a_clear_error(tmp_path: Path, seed: int) -> None:
    sequences = write_sequences(tmp_path / "s.parquet", seed, conditions=("rottra",), trials_per_intent=3)
    with pytest.raises(PipelineError, match=r"condition\(s\) \['impedance'\]"):
        run_cell(sequences, tmp_path / "cell", method="2HMMs_OnlyImp", column="10", n_states=2, config=FAST)
    # The pooled kuka2016 condition is found by default, or named explicitly.
    path = run_cell(sequences, tmp_path / "cell", method="2HMMs_RotTra", column="25", n_states=1, config=FAST)
    assert json.loads(path.read_text())["conditions"] == ["rottra"]
    path = run_cell(sequences, tmp_path / "cell2", method="2HMMs_RotTra", column="25", n_states=1, config=FAST, conditions=["rottra"])
    assert json.loads(path.read_text())["conditions"] == ["rottra"]


def _cell(method: str, column: str, n_states: int, percent_of_60: int, window: int = 25) -> dict:
    return {
        "method": method,
        "column": column,
        "n_states": n_states,
        "window": window,
        "n_test": 60,
        "n_correct": percent_of_60,
        "accuracy": percent_of_60 / 60,
    }


def test_selection_rules_reproduce_the_thesis_choices() -> None:
    # Table 4 as correct counts out of 60 test sequences (rows: states 2..5; columns: L).
    table4 = {2: [53, 54, 57, 58, 58, 58], 3: [54, 56, 56, 57, 57, 57], 4: [53, 53, 57, 57, 57, 57], 5: [52, 55, 58, 57, 57, 57]}
    lengths = [10, 15, 20, 25, 30, 35]
    cells = [_cell("2HMMs_OnlyImp", str(L), s, row[i], window=L) for s, row in table4.items() for i, L in enumerate(lengths)]
    best = select_cells(cells, rule="best_accuracy_fewest_states", per_column=False)[None]
    assert (best["n_states"], best["window"]) == (2, 25)  # the thesis' choice (section 4.1)

    # Table 8 → 5 states.
    table8 = {2: 56, 3: 56, 4: 56, 5: 57.5, 6: 57, 7: 57}
    cells8 = [{**_cell("2HMMs_RotTra", "25", s, 0), "n_test": 120, "n_correct": int(2 * v)} for s, v in table8.items()]
    assert select_cells(cells8, rule="best_accuracy_fewest_states", per_column=False)[None]["n_states"] == 5

    # Table 12: per mode 2 and 3 states; one size for all (what the thesis used) → 3.
    table12 = {2: (59, 56), 3: (59, 58), 4: (57, 57), 5: (57, 57)}
    cells12 = [_cell("4HMMs", mode, s, v[i]) for s, v in table12.items() for i, mode in enumerate(("rotation", "translation"))]
    per_mode = select_cells(cells12, rule="best_accuracy_fewest_states", per_column=True)
    assert {mode: c["n_states"] for mode, c in per_mode.items()} == {"rotation": 2, "translation": 3}
    joint = select_cells(cells12, rule="same_states_best_mean_accuracy", per_column=True)
    assert {mode: c["n_states"] for mode, c in joint.items()} == {"rotation": 3, "translation": 3}

    table = grid_table(cells, THESIS_GRID_TABLES[4])
    assert table.rows[0] == ("2", "88.3", "90.0", "95.0", "96.7", "96.7", "96.7")
    assert format_percent(Fraction(77, 80)) == "96.3" and format_percent(Fraction(52, 60)) == "86.7"
    with pytest.raises(ValueError, match="missing cells"):
        grid_table(cells[:-1], THESIS_GRID_TABLES[4])


def test_split_note_comes_from_the_metadata(tmp_path: Path, seed: int) -> None:
    path = write_sequences(
        tmp_path / "s.parquet", seed, conditions=("rottra",), trials_per_intent=3, metadata={b"split_rule": b"given test files"}
    )
    assert read_sequences(path).split_note == "given test files"
    path = write_sequences(
        tmp_path / "t.parquet",
        seed,
        conditions=("rottra",),
        trials_per_intent=3,
        metadata={b"test_fraction": b"0.3333333333333333", b"seed": b"0"},
    )
    assert read_sequences(path).split_note == "seeded split by trial, test fraction 0.333, seed 0"


def test_table_writer_formats_and_escapes(tmp_path: Path) -> None:
    table = Table(
        number=8,
        slug="rottra_states",
        caption="Accuracy & 100% of it_",
        header=("Number of states", "Accuracy (%)"),
        rows=(("2", "93.3"), ("3", "a|b")),
        notes=("Split: 2:1, seed 0.",),
    )
    markdown = to_markdown(table)
    assert markdown.splitlines()[:4] == [
        "**Table 8: Accuracy & 100% of it_**",
        "",
        "| Number of states | Accuracy (%) |",
        "| :--- | ---: |",
    ]
    assert "a\\|b" in markdown
    latex = to_latex(table)
    assert r"\caption{Accuracy \& 100\% of it\_}" in latex and r"\toprule" in latex and r"\label{tab:08_rottra_states}" in latex
    assert to_csv(table) == "Number of states,Accuracy (%)\n2,93.3\n3,a|b\n"
    stem = table_stem(tmp_path, 8, "rottra_states", "kuka2016")
    assert stem.name == "table_08_rottra_states_kuka2016"
    assert [p.name for p in write_table(table, stem)] == [f"{stem.name}.md", f"{stem.name}.tex", f"{stem.name}.csv"]
    with pytest.raises(ValueError, match="rows\\[0\\] must have 2 cells"):
        Table(number=1, slug="x", caption="c", header=("a", "b"), rows=(("1",),))


# --- class balance ----------------------------------------------------------------


def _counted_cell(column: str, n_states: int, rotation: tuple[int, int], translation: tuple[int, int]) -> dict:
    """A cell from per-intent (n_correct, n_test) counts."""
    n_correct, n_test = rotation[0] + translation[0], rotation[1] + translation[1]
    return {
        "method": "2HMMs_OnlyImp",
        "column": column,
        "n_states": n_states,
        "window": 25,
        "n_test": n_test,
        "n_correct": n_correct,
        "accuracy": n_correct / n_test,
        "intents": {
            "rotation": {"n_correct": rotation[0], "n_test": rotation[1]},
            "translation": {"n_correct": translation[0], "n_test": translation[1]},
        },
    }


def test_selection_ranks_by_balanced_accuracy_not_by_the_majority_intent() -> None:
    # The impedance test split's shape: 220 rotation, 42 translation windows. "Always rotation"
    # scores 220/262 = 84.0 % accuracy; a model that recognises both intents scores less.
    always_rotation = _counted_cell("25", 2, (220, 220), (0, 42))
    recognises_both = _counted_cell("25", 3, (180, 220), (38, 42))
    assert always_rotation["accuracy"] > recognises_both["accuracy"]  # what the old rule ranked by
    assert balanced_accuracy(always_rotation) == Fraction(1, 2)
    assert balanced_accuracy(recognises_both) == (Fraction(180, 220) + Fraction(38, 42)) / 2
    chosen = select_cells([always_rotation, recognises_both], rule="best_accuracy_fewest_states", per_column=False)
    assert chosen[None]["n_states"] == 3  # the old rule chose 2 states

    table = grid_table([always_rotation, recognises_both], THESIS_GRID_TABLES[4])
    assert table.rows[0] == ("2", "50.0") and table.rows[1] == ("3", "86.1")
    assert table.rows[2] == ("2 states: recall R / T", "100.0 / 0.0")
    assert table.rows[3] == ("3 states: recall R / T", "81.8 / 90.5")
    assert table.rows[4] == ("Majority class", "84.0")
    assert table.rows[5] == ("Test windows per intent", "220 / 42")


def _window_frame() -> pl.DataFrame:
    # seq_id, trial, condition, intent, split: impedance train R 10 (trials a, b), T 3 (c);
    # test R 6 (d), T 2 (e); and windows of another condition that an impedance cell must not use.
    rows = [(i, "a" if i < 5 else "b", "impedance", "rotation", "train") for i in range(10)]
    rows += [(10 + i, "c", "impedance", "translation", "train") for i in range(3)]
    rows += [(20 + i, "d", "impedance", "rotation", "test") for i in range(6)]
    rows += [(30 + i, "e", "impedance", "translation", "test") for i in range(2)]
    rows += [(40 + i, "f", "rotation", "translation", "train") for i in range(4)]
    rows += [(50 + i, "g", "rotation", "rotation", "test") for i in range(3)]
    return pl.DataFrame(rows, schema=["seq_id", "trial_id", "condition", "intent", "split"], orient="row")


def test_balance_windows_draws_equal_counts_within_each_split(seed: int) -> None:
    frame = _window_frame()
    drawn = balance_windows(frame, ["impedance"], seed)
    assert drawn.available == {
        "train": {"impedance": {"rotation": 10, "translation": 3}},
        "test": {"impedance": {"rotation": 6, "translation": 2}},
    }
    assert drawn.used == {
        "train": {"impedance": {"rotation": 3, "translation": 3}},
        "test": {"impedance": {"rotation": 2, "translation": 2}},
    }
    train, test = set(drawn.seq_ids["train"].tolist()), set(drawn.seq_ids["test"].tolist())
    assert {10, 11, 12} <= train and len(train) == 6 and train <= set(range(13))  # the rarest intent keeps all
    assert {30, 31} <= test and len(test) == 4 and test <= set(range(20, 32))  # only test windows in test
    again = balance_windows(frame, ["impedance"], seed)
    assert all(np.array_equal(again.seq_ids[s], drawn.seq_ids[s]) for s in ("train", "test"))
    draws = {tuple(balance_windows(frame, ["impedance"], s).seq_ids["train"].tolist()) for s in range(seed, seed + 12)}
    assert len(draws) > 1, "the draw depends on the seed"
    record = drawn.to_json_dict()
    assert parse_id_ranges(record["seq_ids"]["train"]) == sorted(train)
    assert record["seq_ids_sha256"] == json_sha256({s: sorted(drawn.seq_ids[s].tolist()) for s in ("train", "test")})
    # Pooled conditions balance each condition on its own: condition "rotation" has no rotation
    # training windows and no translation test windows, so it adds nothing.
    pooled = balance_windows(frame, ["impedance", "rotation"], seed)
    assert pooled.used["train"]["rotation"] == {"rotation": 0, "translation": 0}
    assert np.array_equal(pooled.seq_ids["train"], drawn.seq_ids["train"])


def test_id_ranges_round_trip() -> None:
    assert id_ranges([0, 1, 2, 5, 7, 8]) == "0-2,5,7-8" and id_ranges([]) == ""
    assert parse_id_ranges("0-2,5,7-8") == [0, 1, 2, 5, 7, 8]
    with pytest.raises(ValueError):
        id_ranges([3, 1])


def test_cell_trains_and_tests_on_balanced_windows(tmp_path: Path, seed: int) -> None:
    full = write_sequences(tmp_path / "full.parquet", seed, conditions=("impedance",), trials_per_intent=6)
    # Drop translation windows: test keeps 1 of 2 translation trials (3 of 6 windows), train 2 of 4.
    dropped = {"impedance-translation-05", "impedance-translation-00", "impedance-translation-01"}
    sequences = _rewrite(full, lambda f, m: f.filter(~pl.col("trial_id").is_in(list(dropped))))
    result = json.loads(run_cell(sequences, tmp_path / "cell", method="2HMMs_OnlyImp", column="10", n_states=2, config=FAST).read_text())
    # The old cell scored all 9 test windows, 6 of them rotation: "always rotation" would score 66.7 %.
    assert result["all_test_windows"]["n_test"] == 9 and result["all_test_windows"]["majority_baseline"] == 6 / 9
    assert result["n_test"] == 6 and result["majority_baseline"] == 0.5
    assert {i: (v["n_test"], v["n_train"]) for i, v in result["intents"].items()} == {"rotation": (3, 6), "translation": (3, 6)}
    assert result["balanced_accuracy"] == pytest.approx(result["accuracy"])
    assert result["windows"]["available"]["test"] == {"impedance": {"rotation": 6, "translation": 3}}
    # The cell alone says which windows it used: the seq_ids give each model's training data.
    assert result["sequences_sha256"] == sha256_file(sequences)
    data = read_sequences(sequences)
    train_ids = parse_id_ranges(result["windows"]["seq_ids"]["train"])
    for intent in ("rotation", "translation"):
        mask = data.frame["seq_id"].is_in(train_ids).to_numpy() & (data.frame["intent"] == intent).to_numpy()
        model = read_model(tmp_path / "cell" / f"model_{intent}.json")
        assert model.training.data_sha256 == array_sha256(data.arrays[mask])
    test_ids = set(parse_id_ranges(result["windows"]["seq_ids"]["test"]))
    assert test_ids <= set(data.frame.filter(pl.col("split") == "test")["seq_id"].to_list())
