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

from pipeline.errors import PipelineError
from pipeline.hmm import HmmTrainingConfig
from pipeline.model_file import read_model
from pipeline.select import (
    THESIS_GRID_TABLES,
    format_percent,
    grid_table,
    load_sequences,
    read_sequences,
    run_cell,
    run_cells,
    run_select,
    run_table,
    select_cells,
)
from pipeline.tables import Table, table_stem, to_csv, to_latex, to_markdown, write_table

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
                            {"seq_id": seq_id, "trial_id": trial_id, "condition": condition, "intent": intent,
                             "split": split, "k": k, **dict(zip(FEATURES, values[k]))}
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
    "bad intent": (lambda f, m: f.with_columns(pl.when(pl.col("seq_id") == 3).then(pl.lit("rest")).otherwise(pl.col("intent")).alias("intent")), "intent"),
    "missing row": (lambda f, m: f.filter(~((pl.col("seq_id") == 4) & (pl.col("k") == 7))), "k"),
    "k gap": (lambda f, m: f.with_columns(pl.when((pl.col("seq_id") == 4) & (pl.col("k") == 7)).then(pl.lit(8, pl.Int32)).otherwise(pl.col("k")).alias("k")), "k"),
    "nan value": (lambda f, m: f.with_columns(pl.when(pl.col("seq_id") == 2).then(float("nan")).otherwise(pl.col("fx")).alias("fx")), "fx"),
    "label varies in sequence": (lambda f, m: f.with_columns(pl.when((pl.col("seq_id") == 1) & (pl.col("k") == 0)).then(pl.lit("test")).otherwise(pl.col("split")).alias("split")), "split"),
    "trial on both sides": (lambda f, m: f.with_columns(pl.when(pl.col("seq_id") == 0).then(pl.lit("test")).otherwise(pl.col("split")).alias("split")), "split"),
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
        cells += run_cells(sequences, tmp_path / "grid" / "4HMMs" / mode, method="4HMMs", column=mode,
                           states=[1, 2], config=FAST)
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
    csv_lines = paths[2].read_text().splitlines()
    assert csv_lines[0] == "No. of States\\Cases,HMMs in Rotation mode,HMMs in Translation mode"
    assert [line.split(",")[0] for line in csv_lines[1:]] == ["1", "2"]
    first = [p.read_bytes() for p in paths]
    assert [p.read_bytes() for p in run_table(cells, stem, spec=spec, selection=selection, notes=["Simulated data."])] == first


def test_cell_without_its_condition_is_a_clear_error(tmp_path: Path, seed: int) -> None:
    sequences = write_sequences(tmp_path / "s.parquet", seed, conditions=("rottra",), trials_per_intent=3)
    with pytest.raises(PipelineError, match=r"condition\(s\) \['impedance'\]"):
        run_cell(sequences, tmp_path / "cell", method="2HMMs_OnlyImp", column="10", n_states=2, config=FAST)
    # The pooled kuka2016 condition is found by default, or named explicitly.
    path = run_cell(sequences, tmp_path / "cell", method="2HMMs_RotTra", column="25", n_states=1, config=FAST)
    assert json.loads(path.read_text())["conditions"] == ["rottra"]
    path = run_cell(sequences, tmp_path / "cell2", method="2HMMs_RotTra", column="25", n_states=1, config=FAST,
                    conditions=["rottra"])
    assert json.loads(path.read_text())["conditions"] == ["rottra"]


def _cell(method: str, column: str, n_states: int, percent_of_60: int, window: int = 25) -> dict:
    return {"method": method, "column": column, "n_states": n_states, "window": window,
            "n_test": 60, "n_correct": percent_of_60, "accuracy": percent_of_60 / 60}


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
    path = write_sequences(tmp_path / "s.parquet", seed, conditions=("rottra",), trials_per_intent=3,
                           metadata={b"split_rule": b"given test files"})
    assert read_sequences(path).split_note == "given test files"
    path = write_sequences(tmp_path / "t.parquet", seed, conditions=("rottra",), trials_per_intent=3,
                           metadata={b"test_fraction": b"0.3333333333333333", b"seed": b"0"})
    assert read_sequences(path).split_note == "seeded split by trial, test fraction 0.333, seed 0"


def test_table_writer_formats_and_escapes(tmp_path: Path) -> None:
    table = Table(number=8, slug="rottra_states", caption="Accuracy & 100% of it_", header=("Number of states", "Accuracy (%)"),
                  rows=(("2", "93.3"), ("3", "a|b")), notes=("Split: 2:1, seed 0.",))
    markdown = to_markdown(table)
    assert markdown.splitlines()[:4] == ["**Table 8: Accuracy & 100% of it_**", "", "| Number of states | Accuracy (%) |", "| :--- | ---: |"]
    assert "a\\|b" in markdown
    latex = to_latex(table)
    assert r"\caption{Accuracy \& 100\% of it\_}" in latex and r"\toprule" in latex and r"\label{tab:08_rottra_states}" in latex
    assert to_csv(table) == "Number of states,Accuracy (%)\n2,93.3\n3,a|b\n"
    stem = table_stem(tmp_path, 8, "rottra_states", "kuka2016")
    assert stem.name == "table_08_rottra_states_kuka2016"
    assert [p.name for p in write_table(table, stem)] == [f"{stem.name}.md", f"{stem.name}.tex", f"{stem.name}.csv"]
    with pytest.raises(ValueError, match="rows\\[0\\] must have 2 cells"):
        Table(number=1, slug="x", caption="c", header=("a", "b"), rows=(("1",),))
