"""The simulation-vs-real checks: statistics by hand, and the whole check on windows of known origin."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow.parquet as pq
import pytest

from pipeline.hmm import HmmTrainingConfig
from pipeline.select import read_sequences
from pipeline.validate import (GIVEN_TEST_FILES, lag1_autocorrelation, statistics_table, two_sample_accuracy, validate,
                               validation_table, wilson_half_width)

FEATURES = ("ty", "tz", "fx")
FAST = HmmTrainingConfig(n_iter=15, tol=1e-2, n_restarts=1, seed=3)


def smooth_windows(rng: np.random.Generator, n: int, offset: float, length: int = 25, smooth: bool = True) -> np.ndarray:
    """Windows about a per-intent offset: an AR(1) with coefficient 0.85 (smooth) or white noise."""
    noise = rng.normal(size=(n, length, 3))
    if smooth:
        for t in range(1, length):
            noise[:, t] = 0.85 * noise[:, t - 1] + np.sqrt(1 - 0.85**2) * noise[:, t]
    return noise + np.array([offset, -offset, 2 * offset])


def write_sequences(path: Path, windows: dict[tuple[str, str, str], np.ndarray], split_rule: str = "") -> Path:
    """windows[(condition, intent, split)] → a sequences.parquet of the contract (one trial per window)."""
    rows, seq_id = [], 0
    for (condition, intent, split), arrays in windows.items():
        for array in arrays:
            for k, values in enumerate(array):
                rows.append({"seq_id": seq_id, "trial_id": f"{condition}-{intent}-{seq_id}", "condition": condition,
                             "intent": intent, "split": split, "k": k, **dict(zip(FEATURES, values))})
            seq_id += 1
    frame = pl.DataFrame(rows).with_columns(pl.col("seq_id").cast(pl.Int64), pl.col("k").cast(pl.Int32))
    meta = {b"features": json.dumps(list(FEATURES)).encode(), b"window": b"25"}
    if split_rule:
        meta[b"split_rule"] = split_rule.encode()
    pq.write_table(frame.to_arrow().replace_schema_metadata(meta), path)
    return path


def simulated(tmp_path: Path, rng, smooth: bool) -> Path:
    windows = {(condition, intent, split): smooth_windows(rng, n, 1.0 if intent == "rotation" else -1.0, smooth=smooth)
               for condition in ("rotation", "translation", "impedance")
               for intent in ("rotation", "translation") for split, n in (("train", 30), ("test", 15))}
    return write_sequences(tmp_path / "sim.parquet", windows)


def real(tmp_path: Path, rng, split_rule: str = "") -> Path:
    windows = {("rottra", intent, split): smooth_windows(rng, n, 1.0 if intent == "rotation" else -1.0)
               for intent in ("rotation", "translation") for split, n in (("train", 30), ("test", 15))}
    return write_sequences(tmp_path / "real.parquet", windows, split_rule)


def test_lag1_autocorrelation_by_hand():
    windows = np.array([[[1.0], [2.0], [3.0], [4.0]], [[2.0], [2.0], [2.0], [2.0]]])
    # centred 1..4: -1.5 -0.5 0.5 1.5 → (0.75 - 0.25 + 0.75) / (2.25 + 0.25 + 0.25 + 2.25) = 0.25
    out = lag1_autocorrelation(windows)
    assert out[0, 0] == pytest.approx(0.25, abs=1e-15)
    assert np.isnan(out[1, 0])


def test_two_sample_classifier_is_at_chance_on_one_source_and_sure_on_two():
    rng = np.random.default_rng(0)
    same = two_sample_accuracy(smooth_windows(rng, 300, 0.0), smooth_windows(rng, 200, 0.0), seed=1)
    assert 0.4 < same < 0.6
    # Same means and sds, white instead of smooth: only the tick-to-tick change tells them apart.
    white, smooth = smooth_windows(rng, 300, 0.0, smooth=False), smooth_windows(rng, 200, 0.0)
    assert two_sample_accuracy(white, smooth, seed=1, with_steps=True) > 0.95
    assert two_sample_accuracy(white, smooth, seed=1, with_steps=True) == two_sample_accuracy(white, smooth, seed=1, with_steps=True)


def test_simulation_like_the_real_windows_passes_and_white_noise_fails(tmp_path):
    rng = np.random.default_rng(1)
    real_set = read_sequences(real(tmp_path, rng))
    good = validate(read_sequences(simulated(tmp_path, rng, smooth=True)), real_set, FAST, [2, 3], seed=5)
    assert [r["n_states"] for r in good["sim_to_real"]] == [2, 3]
    assert all(r["accuracy"] > 0.9 for r in good["sim_to_real"] + good["real_to_sim"] + good["real_to_real"])
    assert good["two_sample"]["mean_sd_range_steps"] < 0.7
    assert good["windows"]["sim_train"] == {"rotation": 60, "translation": 60}  # rotation + translation modes only
    assert good["windows"]["real"] == {"rotation": 45, "translation": 45}
    bad = validate(read_sequences(simulated(tmp_path, rng, smooth=False)), real_set, FAST, [2], seed=5)
    assert bad["two_sample"]["mean_sd_range_steps"] > 0.9
    assert bad["statistics"]["lag1"]["ty"]["rotation"]["sim"]["median"] < 0.3 < bad["statistics"]["lag1"]["ty"]["rotation"]["real"]["median"]


def test_held_out_real_files_stay_out_of_everything_but_their_column(tmp_path):
    rng = np.random.default_rng(2)
    document = validate(read_sequences(simulated(tmp_path, rng, smooth=True)),
                        read_sequences(real(tmp_path, rng, split_rule=GIVEN_TEST_FILES)), FAST, [2], seed=5)
    assert document["windows"]["real"] == {"rotation": 30, "translation": 30}  # the train split only
    assert document["windows"]["real_held_out"] == {"rotation": 15, "translation": 15}
    assert [r["n_test"] for r in document["sim_to_real_held_out"]] == [{"rotation": 15, "translation": 15}]
    assert "sim_to_real_test_split" not in document  # the held-out files are the out-of-sample column then


def test_without_held_out_files_the_real_test_split_gets_the_out_of_sample_row(tmp_path):
    rng = np.random.default_rng(4)
    real_set = read_sequences(real(tmp_path, rng))
    document = validate(read_sequences(simulated(tmp_path, rng, smooth=True)), real_set, FAST, [2], seed=5)
    test_counts = {i: len(real_set.select(conditions=sorted(set(real_set.frame["condition"].to_list())), split="test",
                                          intent=i)) for i in ("rotation", "translation")}
    assert [r["n_test"] for r in document["sim_to_real_test_split"]] == [test_counts]
    rows = [row[0] for row in validation_table(document).rows]
    assert "sim→real, the real test split only (never used for calibration, %)" in rows


def test_verb_writes_tables_figure_and_json_deterministically(tmp_path):
    rng = np.random.default_rng(3)
    sim, rea = simulated(tmp_path, rng, smooth=False), real(tmp_path, rng)
    hmm = json.dumps({"n_iter": 15, "tol": 0.01, "n_restarts": 1})
    outputs = []
    for run in ("a", "b"):
        out = tmp_path / run
        result = subprocess.run([sys.executable, "-m", "pipeline", "validate-sim", "--sim-sequences", sim, "--real-sequences", rea,
                                 "--output", out / "v.json", "--table-dir", out, "--figure-stem", out / "figure_sim_validation",
                                 "--states", "2", "3", "--hmm-config", hmm, "--seed", "7"], capture_output=True, text=True)
        assert result.returncode == 0, result.stderr
        outputs.append({p.name: p.read_bytes() for p in sorted(out.iterdir())})
    assert sorted(outputs[0]) == ["figure_sim_validation.png", "figure_sim_validation.svg", "table_sim_validation.csv",
                                  "table_sim_validation.md", "table_sim_validation.tex", "table_sim_validation_statistics.csv",
                                  "table_sim_validation_statistics.md", "table_sim_validation_statistics.tex", "v.json"]
    assert outputs[0] == outputs[1]
    markdown = outputs[0]["table_sim_validation.md"].decode()
    assert "| sim→real: trained on simulated, tested on real windows (%) |" in markdown and "≥ 90" in markdown


def test_each_simulated_person_gets_the_checks_and_the_table_their_spread(tmp_path):
    """Two people: one like the real windows, one white noise; the spread rows show both ends, and the
    verb reads the people from their folders."""
    rng = np.random.default_rng(6)
    real_path = real(tmp_path, rng)
    people = {}
    for name, smooth in (("s01", True), ("s02", False)):
        folder = tmp_path / name
        folder.mkdir()
        people[name] = simulated(folder, rng, smooth=smooth)
    subjects = {name: read_sequences(path) for name, path in people.items()}
    document = validate(read_sequences(simulated(tmp_path, rng, smooth=True)), read_sequences(real_path), FAST, [2, 3],
                        seed=5, subjects=subjects)
    assert sorted(document["subjects"]) == ["s01", "s02"]
    like, white = document["subjects"]["s01"], document["subjects"]["s02"]
    assert like["windows"]["train"] == {"rotation": 60, "translation": 60}
    assert len(like["sim_to_real"]) == len(like["real_to_sim"]) == 2
    assert like["two_sample"]["mean_sd_range_steps"] < 0.7 < 0.9 < white["two_sample"]["mean_sd_range_steps"]
    rows = {row[0]: row for row in validation_table(document).rows}
    spread = rows["  the same plus mean |tick-to-tick change| (%)"]
    steps = sorted(100 * p["two_sample"]["mean_sd_range_steps"] for p in document["subjects"].values())
    assert spread[1] == f"{np.median(steps):.1f} ({steps[0]:.1f}–{steps[1]:.1f})"
    assert any(name.startswith("Across the cross-subject campaign's 2 simulated people") for name in rows)
    by_intent = rows["  two-sample, rotation windows only: mean, sd, range / plus steps (%)"][1]
    one = sorted(100 * p["two_sample_by_intent"]["rotation"]["mean_sd_range"] for p in document["subjects"].values())
    assert by_intent.startswith(f"{np.median(one):.1f} ({one[0]:.1f}–{one[1]:.1f}) / ")
    # through the verb: the folder names the person
    out = tmp_path / "out"
    result = subprocess.run([sys.executable, "-m", "pipeline", "validate-sim", "--sim-sequences", people["s01"],
                             "--real-sequences", real_path, "--output", out / "v.json", "--table-dir", out,
                             "--figure-stem", out / "figure", "--states", "2",
                             "--hmm-config", json.dumps({"n_iter": 15, "tol": 0.01, "n_restarts": 1}), "--seed", "7",
                             "--subject-sequences", people["s01"], people["s02"]], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert sorted(json.loads((out / "v.json").read_text())["subjects"]) == ["s01", "s02"]


def test_errors_of_opposite_sign_in_the_two_intents_cancel_pooled_but_not_one_intent_at_a_time(tmp_path):
    """Simulated rotation windows twice as variable as the real ones and translation windows half as
    variable: pooled over intents the linear classifier cannot tell (an XOR), one intent at a time it can."""
    rng = np.random.default_rng(4)

    def windows(n, intent, scale):
        offset = 1.0 if intent == "rotation" else -1.0
        return offset * np.array([1.0, -1.0, 2.0]) + scale * (smooth_windows(rng, n, 0.0))

    sim_scale, real_scale = {"rotation": 2.0, "translation": 1.0}, {"rotation": 1.0, "translation": 2.0}
    sim = write_sequences(tmp_path / "sim.parquet", {
        (condition, intent, split): windows(n, intent, sim_scale[intent])
        for condition in ("rotation", "translation") for intent in ("rotation", "translation")
        for split, n in (("train", 60), ("test", 15))})
    real_set = write_sequences(tmp_path / "real.parquet", {
        ("rottra", intent, split): windows(n, intent, real_scale[intent])
        for intent in ("rotation", "translation") for split, n in (("train", 80), ("test", 40))})
    document = validate(read_sequences(sim), read_sequences(real_set), FAST, [2], seed=5)
    assert document["two_sample"]["mean_sd_range"] < 0.65
    for intent in ("rotation", "translation"):
        assert document["two_sample_by_intent"][intent]["mean_sd_range"] > 0.9, intent
    rows = {row[0]: row for row in validation_table(document).rows}
    assert rows["  rotation windows only: mean, sd, range / plus |tick-to-tick change| (%)"][1].count(" / ") == 1


def test_the_train_split_rows_never_see_the_real_test_split(tmp_path):
    """A real test split that differs wildly (white noise) moves the pooled rows but not the train-split ones."""
    rng = np.random.default_rng(6)
    sim = read_sequences(simulated(tmp_path, rng, smooth=True))

    def real_with(test_smooth: bool) -> Path:
        local = np.random.default_rng(7)  # the same train windows both times
        windows = {("rottra", intent, "train"): smooth_windows(local, 30, 1.0 if intent == "rotation" else -1.0)
                   for intent in ("rotation", "translation")}
        for intent in ("rotation", "translation"):
            windows[("rottra", intent, "test")] = smooth_windows(local, 15, 1.0 if intent == "rotation" else -1.0,
                                                                smooth=test_smooth)
        return write_sequences(tmp_path / f"real_{test_smooth}.parquet", windows)

    (tmp_path / "s02").mkdir()
    people = {"s01": sim, "s02": read_sequences(simulated(tmp_path / "s02", rng, smooth=True))}
    like, unlike = (validate(sim, read_sequences(real_with(flag)), FAST, [2], seed=5, subjects=people)
                    for flag in (True, False))
    assert like["train_split_only"] == unlike["train_split_only"]
    # the cut's threshold comes from the real train split alone, and so do the cut train-split rows
    assert like["as_cut"]["threshold"] == unlike["as_cut"]["threshold"]
    assert like["as_cut"]["train_split_only"] == unlike["as_cut"]["train_split_only"]
    for name in people:  # each simulated person's train-split rows too
        assert like["subjects"][name]["train_split_only"] == unlike["subjects"][name]["train_split_only"]
        assert (like["subjects"][name]["two_sample"]["mean_sd_range_steps"]
                != unlike["subjects"][name]["two_sample"]["mean_sd_range_steps"])  # the pooled ones move
    assert like["two_sample"]["mean_sd_range_steps"] != unlike["two_sample"]["mean_sd_range_steps"]
    rows = {row[0]: row for row in validation_table(like).rows}
    assert "The real train split only (what a change to the simulator may be judged on): sim→real (%)" in rows
    values = sorted(100 * like["subjects"][n]["train_split_only"]["real_to_sim"][0] for n in people)
    assert rows["  the real train split only: real→sim (%)"][1] == f"{np.median(values):.1f} ({values[0]:.1f}–{values[1]:.1f})"
    assert rows["  real→sim, trained on the real train split (%)"][1] == f"{100 * like['train_split_only']['real_to_sim'][0]['accuracy']:.1f}"
    assert like["train_split_only"]["real_to_sim"][0]["n_test"] == like["real_to_sim"][0]["n_test"]  # the same simulated test windows
    held = validate(sim, read_sequences(real(tmp_path, rng, split_rule=GIVEN_TEST_FILES)), FAST, [2], seed=5,
                    subjects=people)
    assert "train_split_only" not in held  # there every real window already is the train split
    assert all("train_split_only" not in p for p in held["subjects"].values())
    assert "train_split_only" not in held["as_cut"]


def test_simulated_windows_weaker_than_every_real_train_window_are_left_out_of_the_cut_rows(tmp_path):
    """Real pushes all have |mean Tz| near 3 N·m; the simulated rotation-mode rotation windows include weak ones
    (Tz near 0, the rest like a translation), which the real HMMs take for translation. The cut rows leave out
    exactly the simulated windows below the weakest real train window, and real→sim recovers there."""
    rng = np.random.default_rng(12)

    def pushes(n: int, intent: str) -> np.ndarray:
        w = smooth_windows(rng, n, 1.0 if intent == "rotation" else -1.0)
        w[:, :, 1] += -2.0 if intent == "rotation" else 2.0  # Tz about ∓3
        return w

    real_windows = {("rottra", intent, split): pushes(n, intent)
                    for intent in ("rotation", "translation") for split, n in (("train", 30), ("test", 15))}
    sim_windows = {(condition, intent, split): pushes(n, intent) for condition in ("rotation", "translation")
                   for intent in ("rotation", "translation") for split, n in (("train", 40), ("test", 20))}
    for split, n in (("train", 12), ("test", 8)):
        weak = smooth_windows(rng, n, -1.0)  # translation-like Ty and Fx ...
        weak[:, :, 1] = 0.1 * rng.normal(size=weak[:, :, 1].shape)  # ... and no turning push
        sim_windows[("rotation", "rotation", split)] = np.concatenate([sim_windows[("rotation", "rotation", split)], weak])
    sim = read_sequences(write_sequences(tmp_path / "sim.parquet", sim_windows))
    real_set = read_sequences(write_sequences(tmp_path / "real.parquet", real_windows))
    document = validate(sim, real_set, FAST, [2], seed=5)

    def level(w: np.ndarray) -> np.ndarray:
        return np.abs(w[:, :, 1].mean(axis=1))

    threshold = min(level(real_windows[("rottra", i, "train")]).min() for i in ("rotation", "translation"))
    cut = document["as_cut"]
    assert cut["threshold"] == pytest.approx(threshold) and threshold > 1.0
    for intent in ("rotation", "translation"):  # per intent, as many from each mode: the scarcer mode's count
        kept = min(int(np.sum(level(sim_windows[(c, intent, "test")]) >= threshold)) for c in ("rotation", "translation"))
        assert cut["windows"]["sim_test"][intent] == 2 * kept
    assert document["windows"]["sim_test"]["rotation"] == 40  # 20 per mode before the cut (the weak ones drawn in or not)
    assert document["real_to_sim_by_mode"][0]["recall"]["rotation@rotation"] < 0.9  # the weak ones are misjudged
    assert cut["real_to_sim"][0]["accuracy"] > document["real_to_sim"][0]["accuracy"]
    table = validation_table(document)
    rows = {r[0]: r for r in table.rows}
    name = f"  simulated windows cut as the real ones (|mean Tz| ≥ {threshold:.2f} N·m): real→sim (%)"
    assert rows[name][1] == f"{100 * cut['real_to_sim'][0]['accuracy']:.1f}"
    assert any(f"{threshold:.2f} N·m" in note and "like with like" in note for note in table.notes)


def test_real_to_sim_recall_by_robot_mode_finds_the_mode_whose_windows_are_off(tmp_path):
    """Only the rotation-mode rotation windows are unlike the real ones (they look like translation): the
    by-mode rows say so, where the pooled real→sim row only drops."""
    rng = np.random.default_rng(8)
    windows = {}
    for condition in ("rotation", "translation"):
        for intent in ("rotation", "translation"):
            for split, n in (("train", 30), ("test", 20)):
                offset = 1.0 if intent == "rotation" else -1.0
                if (condition, intent) == ("rotation", "rotation"):
                    offset = -1.0
                windows[(condition, intent, split)] = smooth_windows(rng, n, offset)
    sim = read_sequences(write_sequences(tmp_path / "sim.parquet", windows))
    document = validate(sim, read_sequences(real(tmp_path, rng)), FAST, [2], seed=5)
    (row,) = document["real_to_sim_by_mode"]
    assert row["n_test"] == {"rotation@rotation": 20, "translation@rotation": 20, "rotation@translation": 20,
                             "translation@translation": 20}
    assert row["recall"]["rotation@rotation"] < 0.2
    assert min(row["recall"][k] for k in ("translation@rotation", "rotation@translation", "translation@translation")) > 0.9
    rows = {r[0]: r for r in validation_table(document).rows}
    assert rows["  recall, rotation intent in rotation mode (the board follows; every simulated test window, %)"][1] == \
        f"{100 * row['recall']['rotation@rotation']:.1f}"


def test_the_window_level_is_compared_without_its_sign(tmp_path):
    """Windows at ±3 by direction, in both sources: the medians of the mean sit anywhere between, the |mean| at 3."""
    rng = np.random.default_rng(9)

    def two_directions(n: int) -> np.ndarray:
        w = smooth_windows(rng, n, 0.0) * 0.1
        w[:, :, 1] += np.where(np.arange(n) % 2 == 0, 3.0, -3.0)[:, None]
        return w

    windows = {(c, i, s): two_directions(n) for c in ("rotation", "translation") for i in ("rotation", "translation")
               for s, n in (("train", 30), ("test", 10))}
    sim = read_sequences(write_sequences(tmp_path / "sim.parquet", windows))
    real_windows = {("rottra", i, s): two_directions(n) for i in ("rotation", "translation") for s, n in (("train", 31), ("test", 10))}
    document = validate(sim, read_sequences(write_sequences(tmp_path / "real.parquet", real_windows)), FAST, [2], seed=5)
    level = document["statistics"]["abs_mean"]["tz"]["rotation"]
    assert level["sim"]["median"] == pytest.approx(3.0, abs=0.1) and level["real"]["median"] == pytest.approx(3.0, abs=0.1)
    table = statistics_table(document)
    (abs_row,) = [r for r in table.rows if r[0] == "window |mean|" and r[1] == "tz" and r[2] == "rotation"]
    assert abs_row[5] == f"×{level['sim']['median'] / level['real']['median']:.2f}"
    assert abs_row[6] == f"{level['sim']['q25']:.3f} – {level['sim']['q75']:.3f}"


def test_the_sampling_note_gives_the_wilson_interval_of_each_cross_recognition_row(tmp_path):
    # 170 of 200: the Wilson score interval (p + z²/2n ± z·sqrt(p(1−p)/n + z²/4n²)) / (1 + z²/n), z = 1.96,
    # is 0.7939–0.8929 by hand: half-width 4.95 points
    assert wilson_half_width(0.85, 200) == pytest.approx(4.946, abs=0.001)
    assert wilson_half_width(0.85, 800) < wilson_half_width(0.85, 200) / 1.9  # about 1/sqrt(n)
    rng = np.random.default_rng(10)
    document = validate(read_sequences(simulated(tmp_path, rng, smooth=True)), read_sequences(real(tmp_path, rng)),
                        FAST, [2], seed=5)
    (note,) = [n for n in validation_table(document).notes if n.startswith("Sampling:")]
    n = sum(document["real_to_sim"][0]["n_test"].values())
    assert f"real→sim ±{wilson_half_width(document['real_to_sim'][0]['accuracy'], n):.1f} points ({n} windows" in note
