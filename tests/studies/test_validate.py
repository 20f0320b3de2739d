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

from pipeline.models.hmm import HmmTrainingConfig
from pipeline.io.sequences import read_sequences
from pipeline.io.kuka2016 import GIVEN_TEST_FILES
from pipeline.studies.validate import validate, verdict
from pipeline.studies.validate_tables import statistics_table, validation_table, verdict_table, wilson_half_width
from pipeline.studies.validate_windows import TARGETS, lag1_autocorrelation, two_sample_accuracy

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
                rows.append(
                    {
                        "seq_id": seq_id,
                        "trial_id": f"{condition}-{intent}-{seq_id}",
                        "condition": condition,
                        "intent": intent,
                        "split": split,
                        "k": k,
                        **dict(zip(FEATURES, values)),
                    }
                )
            seq_id += 1
    frame = pl.DataFrame(rows).with_columns(pl.col("seq_id").cast(pl.Int64), pl.col("k").cast(pl.Int32))
    meta = {b"features": json.dumps(list(FEATURES)).encode(), b"window": b"25"}
    if split_rule:
        meta[b"split_rule"] = split_rule.encode()
    pq.write_table(frame.to_arrow().replace_schema_metadata(meta), path)
    return path


def simulated(tmp_path: Path, rng, smooth: bool) -> Path:
    windows = {
        (condition, intent, split): smooth_windows(rng, n, 1.0 if intent == "rotation" else -1.0, smooth=smooth)
        for condition in ("rotation", "translation", "impedance")
        for intent in ("rotation", "translation")
        for split, n in (("train", 30), ("test", 15))
    }
    return write_sequences(tmp_path / "sim.parquet", windows)


def real(tmp_path: Path, rng, split_rule: str = "") -> Path:
    windows = {
        ("rottra", intent, split): smooth_windows(rng, n, 1.0 if intent == "rotation" else -1.0)
        for intent in ("rotation", "translation")
        for split, n in (("train", 30), ("test", 15))
    }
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
    oos = good["out_of_sample"]
    assert [r["n_states"] for r in oos["sim_to_real"]] == [2, 3]
    assert all(r["accuracy"] > 0.9 for r in oos["sim_to_real"] + oos["real_to_sim"] + good["reference"]["real_to_real"])
    assert oos["two_sample"]["pooled"]["mean_sd_range_steps"] < 0.7
    assert good["windows"]["sim_train"] == {"rotation": 60, "translation": 60}  # rotation + translation modes only
    assert good["windows"]["real_test"] == {"rotation": 15, "translation": 15}  # the target rows' real windows
    assert good["windows"]["real_all"] == {"rotation": 45, "translation": 45}  # the in-sample rows on every window
    assert good["verdict"]["checks"][0]["passes"] and good["verdict"] == verdict(good)
    bad = validate(read_sequences(simulated(tmp_path, rng, smooth=False)), real_set, FAST, [2], seed=5)
    assert bad["out_of_sample"]["two_sample"]["pooled"]["mean_sd_range_steps"] > 0.9
    assert (
        bad["statistics"]["lag1"]["ty"]["rotation"]["sim"]["median"] < 0.3 < bad["statistics"]["lag1"]["ty"]["rotation"]["real"]["median"]
    )


def test_held_out_real_files_are_the_out_of_sample_windows_and_stay_out_of_the_in_sample_rows(tmp_path):
    rng = np.random.default_rng(2)
    document = validate(
        read_sequences(simulated(tmp_path, rng, smooth=True)),
        read_sequences(real(tmp_path, rng, split_rule=GIVEN_TEST_FILES)),
        FAST,
        [2],
        seed=5,
    )
    assert document["windows"]["real_train"] == {"rotation": 30, "translation": 30}
    assert document["windows"]["real_test"] == {"rotation": 15, "translation": 15}
    assert [r["n_test"] for r in document["out_of_sample"]["sim_to_real"]] == [{"rotation": 15, "translation": 15}]
    assert document["real_test_split"] == "the held-out files"
    assert "every_window" not in document["in_sample"] and "real_all" not in document["windows"]
    assert [r["n_test"] for r in document["in_sample"]["train_split"]["sim_to_real"]] == [{"rotation": 30, "translation": 30}]


def test_without_held_out_files_the_real_test_split_gets_the_target_rows(tmp_path):
    rng = np.random.default_rng(4)
    real_set = read_sequences(real(tmp_path, rng))
    document = validate(read_sequences(simulated(tmp_path, rng, smooth=True)), real_set, FAST, [2], seed=5)
    test_counts = {
        i: len(real_set.select(conditions=sorted(set(real_set.frame["condition"].to_list())), split="test", intent=i))
        for i in ("rotation", "translation")
    }
    assert [r["n_test"] for r in document["out_of_sample"]["sim_to_real"]] == [test_counts]
    rows = {row[0]: row for row in validation_table(document).rows}
    target = "sim→real: trained on simulated, tested on the real test split (15 / 15), out of sample (%)"
    assert rows[target][-1] == "≥ 90"
    in_sample = [name for name in rows if "in-sample (calibration windows)" in name]
    assert "sim→real, tested on every real window (45 / 45), in-sample (calibration windows) (%)" in in_sample
    assert all(not rows[name][-1] for name in in_sample)  # no target on a calibration window


def test_verb_writes_tables_figure_and_json_deterministically(tmp_path):
    rng = np.random.default_rng(3)
    sim, rea = simulated(tmp_path, rng, smooth=False), real(tmp_path, rng)
    hmm = json.dumps({"n_iter": 15, "tol": 0.01, "n_restarts": 1})
    outputs = []
    for run in ("a", "b"):
        out = tmp_path / run
        result = subprocess.run(
            [
                sys.executable,
                "-m",
                "pipeline",
                "validate-sim",
                "--sim-sequences",
                sim,
                "--real-sequences",
                rea,
                "--output",
                out / "v.json",
                "--table-dir",
                out,
                "--figure-stem",
                out / "figure_sim_validation",
                "--states",
                "2",
                "3",
                "--hmm-config",
                hmm,
                "--seed",
                "7",
            ],
            capture_output=True,
            text=True,
        )
        assert result.returncode == 0, result.stderr
        outputs.append({p.name: p.read_bytes() for p in sorted(out.iterdir())})
    assert sorted(outputs[0]) == [
        "figure_sim_validation.png",
        "figure_sim_validation.svg",
        "table_sim_validation.csv",
        "table_sim_validation.md",
        "table_sim_validation.tex",
        "table_sim_validation_statistics.csv",
        "table_sim_validation_statistics.md",
        "table_sim_validation_statistics.tex",
        "table_sim_validation_verdict.csv",
        "table_sim_validation_verdict.md",
        "table_sim_validation_verdict.tex",
        "v.json",
    ]
    assert outputs[0] == outputs[1]
    markdown = outputs[0]["table_sim_validation.md"].decode()
    assert "| sim→real: trained on simulated, tested on the real test split (15 / 15), out of sample (%) |" in markdown
    assert "≥ 90" in markdown
    document = json.loads(outputs[0]["v.json"])
    assert set(document["verdict"]) == {"checks", "passed", "n", "sentence"} and document["verdict"]["n"] == 4
    assert all({"check", "windows", "value", "target", "passes"} <= set(c) for c in document["verdict"]["checks"])
    assert document["verdict"]["sentence"] in outputs[0]["table_sim_validation_verdict.md"].decode()
    for text in (
        outputs[0]["table_sim_validation.md"].decode(),
        outputs[0]["table_sim_validation_verdict.md"].decode(),
        outputs[0]["v.json"].decode(),
    ):
        assert "issue" not in text.lower() and "v0." not in text  # no development history where users read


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
    document = validate(
        read_sequences(simulated(tmp_path, rng, smooth=True)), read_sequences(real_path), FAST, [2, 3], seed=5, subjects=subjects
    )
    assert sorted(document["subjects"]) == ["s01", "s02"]
    like, white = (document["subjects"][name]["out_of_sample"] for name in ("s01", "s02"))
    assert document["subjects"]["s01"]["windows"]["train"] == {"rotation": 60, "translation": 60}
    assert len(like["sim_to_real"]) == len(like["real_to_sim"]) == 2
    pooled = like["two_sample"]["pooled"]["mean_sd_range_steps"]
    assert pooled < 0.7 < 0.9 < white["two_sample"]["pooled"]["mean_sd_range_steps"]
    rows = {row[0]: row for row in validation_table(document).rows}
    spread = rows["  two-sample, both intents pooled: mean, sd, range / plus steps (%)"]
    steps = sorted(100 * p["out_of_sample"]["two_sample"]["pooled"]["mean_sd_range_steps"] for p in document["subjects"].values())
    assert spread[1].endswith(f" / {np.median(steps):.1f} ({steps[0]:.1f}–{steps[1]:.1f})")
    assert any(name.startswith("Across the cross-subject campaign's 2 simulated people") and "the real test split" in name for name in rows)
    by_intent = rows["  two-sample, rotation windows: mean, sd, range / plus steps (%)"][1]
    one = sorted(100 * p["out_of_sample"]["two_sample"]["rotation"]["mean_sd_range"] for p in document["subjects"].values())
    assert by_intent.startswith(f"{np.median(one):.1f} ({one[0]:.1f}–{one[1]:.1f}) / ")
    # through the verb: the folder names the person
    out = tmp_path / "out"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "pipeline",
            "validate-sim",
            "--sim-sequences",
            people["s01"],
            "--real-sequences",
            real_path,
            "--output",
            out / "v.json",
            "--table-dir",
            out,
            "--figure-stem",
            out / "figure",
            "--states",
            "2",
            "--hmm-config",
            json.dumps({"n_iter": 15, "tol": 0.01, "n_restarts": 1}),
            "--seed",
            "7",
            "--subject-sequences",
            people["s01"],
            people["s02"],
        ],
        capture_output=True,
        text=True,
    )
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
    sim = write_sequences(
        tmp_path / "sim.parquet",
        {
            (condition, intent, split): windows(n, intent, sim_scale[intent])
            for condition in ("rotation", "translation")
            for intent in ("rotation", "translation")
            for split, n in (("train", 60), ("test", 15))
        },
    )
    real_set = write_sequences(
        tmp_path / "real.parquet",
        {
            ("rottra", intent, split): windows(n, intent, real_scale[intent])
            for intent in ("rotation", "translation")
            for split, n in (("train", 80), ("test", 40))
        },
    )
    document = validate(read_sequences(sim), read_sequences(real_set), FAST, [2], seed=5)
    two = document["out_of_sample"]["two_sample"]
    assert two["pooled"]["mean_sd_range"] < 0.65
    for intent in ("rotation", "translation"):
        assert two[intent]["mean_sd_range"] > 0.9, intent
    rows = {row[0]: row for row in validation_table(document).rows}
    name = "Two-sample classifier, rotation windows, the real test split (40 windows): mean, sd, range (%, 50 = indistinguishable)"
    assert rows[name][1] == f"{100 * two['rotation']['mean_sd_range']:.1f}" and rows[name][-1] == "≤ 70"
    # the verdict checks one intent at a time: both fail though the pooled classifier would pass
    checks = {c["key"]: c for c in document["verdict"]["checks"]}
    assert not checks["two_sample_rotation"]["passes"] and not checks["two_sample_translation"]["passes"]


def _real_with(tmp_path: Path, white: str | None) -> Path:
    """Real windows like the simulated ones; the split named by ``white`` replaced by white noise (its own draw)."""
    local = np.random.default_rng(7)  # the same windows every time
    windows = {
        ("rottra", intent, split): smooth_windows(local, n, 1.0 if intent == "rotation" else -1.0)
        for split, n in (("train", 30), ("test", 15))
        for intent in ("rotation", "translation")
    }
    noise = np.random.default_rng(8)
    for key in windows:
        if key[2] == white:
            windows[key] = 3.0 * noise.normal(size=windows[key].shape)
    return write_sequences(tmp_path / f"real_{white}.parquet", windows)


def _target_rows(document: dict) -> dict:
    oos = document["out_of_sample"]
    rows = {key: oos[key] for key in ("sim_to_real", "real_to_sim", "real_to_sim_by_mode", "two_sample")}
    people = {name: p["out_of_sample"] for name, p in (document.get("subjects") or {}).items()}
    return {
        **rows,
        "verdict": document["verdict"],
        "people": {n: {k: v for k, v in p.items() if "as_cut" not in k} for n, p in people.items()},
    }


def test_the_target_rows_use_the_real_test_split_only(tmp_path):
    """The real train split replaced by noise moves no target row (nor the verdict, nor each person's out-of-sample
    rows); the test split replaced by noise moves them; the in-sample rows the other way round."""
    rng = np.random.default_rng(6)
    sim = read_sequences(simulated(tmp_path, rng, smooth=True))
    people = {"s01": sim}
    base, train_noise, test_noise = (
        validate(sim, read_sequences(_real_with(tmp_path, white)), FAST, [2], seed=5, subjects=people) for white in (None, "train", "test")
    )
    assert _target_rows(train_noise) == _target_rows(base)
    assert train_noise["in_sample"]["train_split"] != base["in_sample"]["train_split"]
    moved = _target_rows(test_noise)
    for key in ("sim_to_real", "real_to_sim", "two_sample"):
        assert moved[key] != _target_rows(base)[key], key
    assert test_noise["in_sample"]["train_split"] == base["in_sample"]["train_split"]
    for name in people:  # each person's train-split rows never see the real test split
        assert test_noise["subjects"][name]["in_sample"] == base["subjects"][name]["in_sample"]
    assert test_noise["as_cut"]["threshold"] == base["as_cut"]["threshold"]  # the cut is calibration: the train split's
    assert base["verdict"]["passed"] == 4 and test_noise["verdict"]["passed"] < 4


def test_the_train_split_rows_are_labelled_in_sample_and_the_held_out_files_have_no_every_window_rows(tmp_path):
    rng = np.random.default_rng(6)
    sim = read_sequences(simulated(tmp_path, rng, smooth=True))
    (tmp_path / "s02").mkdir()
    people = {"s01": sim, "s02": read_sequences(simulated(tmp_path / "s02", rng, smooth=True))}
    like = validate(sim, read_sequences(_real_with(tmp_path, None)), FAST, [2], seed=5, subjects=people)
    rows = {row[0]: row for row in validation_table(like).rows}
    train = like["in_sample"]["train_split"]
    assert (
        rows["  real→sim, trained on the real train split, in-sample (calibration windows) (%)"][1]
        == f"{100 * train['real_to_sim'][0]['accuracy']:.1f}"
    )
    assert train["real_to_sim"][0]["n_test"] == like["out_of_sample"]["real_to_sim"][0]["n_test"]  # the same simulated windows
    values = sorted(100 * like["subjects"][n]["in_sample"]["train_split"]["real_to_sim"][0] for n in people)
    assert (
        rows["  the real train split, in-sample (calibration windows): real→sim (%)"][1]
        == f"{np.median(values):.1f} ({values[0]:.1f}–{values[1]:.1f})"
    )
    held = validate(sim, read_sequences(real(tmp_path, rng, split_rule=GIVEN_TEST_FILES)), FAST, [2], seed=5)
    assert "every_window" not in held["in_sample"]  # the held-out files are the test split: no pooled rows then
    assert not any("every real window" in row[0] for row in validation_table(held).rows)


# --- the verdict, on hand-built documents ---------------------------------------------------------------


def _document(sim_to_real: list[float], real_to_sim: list[float], rotation: float, translation: float, pooled: float = 0.6) -> dict:
    """A validation document with only what the verdict reads (accuracies as fractions)."""

    def rows(values):
        return [{"n_states": n, "accuracy": a} for n, a in zip(range(2, 2 + len(values)), values)]

    def two(value):
        return {"mean_sd_range": value, "mean_sd_range_steps": value}

    return {
        "targets": TARGETS,
        "real_test_split": "the seeded 2:1 split of the training files",
        "windows": {
            "real_test": {"rotation": 40, "translation": 40},
            "sim_test": {"rotation": 100, "translation": 102},
            "sim_train": {"rotation": 162, "translation": 168},
        },
        "out_of_sample": {
            "sim_to_real": rows(sim_to_real),
            "real_to_sim": rows(real_to_sim),
            "two_sample": {"rotation": two(rotation), "translation": two(translation), "pooled": two(pooled)},
        },
    }


def test_the_verdict_passes_when_every_check_meets_its_target():
    document = _document([0.92, 0.95, 0.90], [0.86, 0.88, 0.85], 0.55, 0.70)  # on the targets themselves: passes
    found = verdict(document)
    assert (found["passed"], found["n"]) == (4, 4) and all(c["passes"] for c in found["checks"])
    assert found["sentence"] == "The simulation passes all 4 out-of-sample checks."
    assert [c["state_counts_passing"] for c in found["checks"][:2]] == [3, 3]


def test_the_verdict_counts_the_checks_and_the_state_counts_that_pass():
    # the real test split as a review found it: sim→real 85.0–91.2 (2 of 6 ≥ 90), rotation told apart at 83.8 %
    document = _document([68 / 80, 71 / 80, 72 / 80, 73 / 80, 69 / 80, 70 / 80], [0.90, 0.88, 0.89, 0.93, 0.86, 0.89], 0.838, 0.65)
    found = verdict(document)
    checks = {c["key"]: c for c in found["checks"]}
    assert (found["passed"], found["n"]) == (2, 4)
    assert not checks["sim_to_real"]["passes"] and checks["sim_to_real"]["state_counts_passing"] == 2
    assert checks["sim_to_real"]["value"] == pytest.approx(np.median([85.0, 88.75, 90.0, 91.25, 86.25, 87.5]))
    assert checks["real_to_sim"]["passes"] and checks["two_sample_translation"]["passes"]
    assert not checks["two_sample_rotation"]["passes"]
    assert found["sentence"] == (
        "The simulation passes 2 of 4 out-of-sample checks; HMMs trained on simulated windows recognise 88 % of the "
        "real test windows (median over state counts; target ≥ 90); a classifier tells simulated from real windows "
        "apart one intent at a time, at 84 % for rotation windows (target ≤ 70)."
    )
    document["verdict"] = found
    table = verdict_table(document)
    assert table.notes[0] == found["sentence"]
    assert table.header == ("Check", "Windows", "This run", "Target", "Verdict")
    rows = {row[0].split(":")[0]: row for row in table.rows}
    assert rows["sim→real"][1] == "the real test split, 40 / 40"
    assert rows["sim→real"][2] == "median 88.1 % (85.0–91.2 over 6 state counts)"
    assert rows["sim→real"][4] == "fails: 2 of 6 state counts ≥ 90"
    assert rows["real→sim"][4] == "passes: 6 of 6 state counts ≥ 85"
    assert [row[4] for row in table.rows[2:]] == ["fails", "passes"]
    assert "pooled over both intents it is 60.0 %" in table.notes[2]


def test_the_median_over_state_counts_decides_and_a_pooled_pass_does_not_count():
    # one state count far below, the median above: passes, saying 2 of 3; both intents told apart, pooled not
    found = verdict(_document([0.70, 0.93, 0.95], [0.80, 0.84, 0.99], 0.95, 0.91, pooled=0.52))
    checks = {c["key"]: c for c in found["checks"]}
    assert checks["sim_to_real"]["passes"] and checks["sim_to_real"]["state_counts_passing"] == 2
    assert not checks["real_to_sim"]["passes"] and checks["real_to_sim"]["state_counts_passing"] == 1
    assert found["passed"] == 1
    assert found["sentence"].startswith(
        "The simulation passes 1 of 4 out-of-sample checks; HMMs trained on the real test windows recognise 84 % of the simulated ones"
    )
    assert found["sentence"].endswith("at 95 % for rotation windows and 91 % for translation windows (target ≤ 70).")
    none = verdict(_document([0.5, 0.5], [0.5, 0.5], 0.99, 0.99))
    assert none["passed"] == 0 and none["sentence"].startswith("The simulation passes none of the 4 out-of-sample checks;")


def test_simulated_windows_weaker_than_every_real_train_window_are_left_out_of_the_cut_rows(tmp_path):
    """Real pushes all have |mean Tz| near 3 N·m; the simulated rotation-mode rotation windows include weak ones
    (Tz near 0, the rest like a translation), which the real HMMs take for translation. The cut rows leave out
    exactly the simulated windows below the weakest real train window, and real→sim recovers there."""
    rng = np.random.default_rng(12)

    def pushes(n: int, intent: str) -> np.ndarray:
        w = smooth_windows(rng, n, 1.0 if intent == "rotation" else -1.0)
        w[:, :, 1] += -2.0 if intent == "rotation" else 2.0  # Tz about ∓3
        return w

    real_windows = {
        ("rottra", intent, split): pushes(n, intent) for intent in ("rotation", "translation") for split, n in (("train", 30), ("test", 15))
    }
    sim_windows = {
        (condition, intent, split): pushes(n, intent)
        for condition in ("rotation", "translation")
        for intent in ("rotation", "translation")
        for split, n in (("train", 40), ("test", 20))
    }
    for split, n in (("train", 12), ("test", 8)):
        weak = smooth_windows(rng, n, -1.0)  # translation-like Ty and Fx ...
        weak[:, :, 1] = 0.1 * rng.normal(size=weak[:, :, 1].shape)  # ... and no turning push
        sim_windows[("rotation", "rotation", split)] = np.concatenate([sim_windows[("rotation", "rotation", split)], weak])
    sim = read_sequences(write_sequences(tmp_path / "sim.parquet", sim_windows))
    real_set = read_sequences(write_sequences(tmp_path / "real.parquet", real_windows))
    document = validate(sim, real_set, FAST, [2], seed=5)
    oos = document["out_of_sample"]

    def level(w: np.ndarray) -> np.ndarray:
        return np.abs(w[:, :, 1].mean(axis=1))

    threshold = min(level(real_windows[("rottra", i, "train")]).min() for i in ("rotation", "translation"))
    cut = document["as_cut"]
    assert cut["threshold"] == pytest.approx(threshold) and threshold > 1.0
    for intent in ("rotation", "translation"):  # per intent, as many from each mode: the scarcer mode's count
        kept = min(int(np.sum(level(sim_windows[(c, intent, "test")]) >= threshold)) for c in ("rotation", "translation"))
        assert cut["windows"]["sim_test"][intent] == 2 * kept
    assert document["windows"]["sim_test"]["rotation"] == 40  # 20 per mode before the cut (the weak ones drawn in or not)
    assert oos["real_to_sim_by_mode"][0]["recall"]["rotation@rotation"] < 0.9  # the weak ones are misjudged
    assert oos["as_cut"]["real_to_sim"][0]["accuracy"] > oos["real_to_sim"][0]["accuracy"]
    table = validation_table(document)
    rows = {r[0]: r for r in table.rows}
    name = f"  simulated windows cut as the real ones (|mean Tz| ≥ {threshold:.2f} N·m): real→sim, the real test split's HMMs (%)"
    assert rows[name][1] == f"{100 * oos['as_cut']['real_to_sim'][0]['accuracy']:.1f}"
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
    (row,) = document["out_of_sample"]["real_to_sim_by_mode"]
    assert row["n_test"] == {"rotation@rotation": 20, "translation@rotation": 20, "rotation@translation": 20, "translation@translation": 20}
    assert row["recall"]["rotation@rotation"] < 0.2
    assert min(row["recall"][k] for k in ("translation@rotation", "rotation@translation", "translation@translation")) > 0.9
    rows = {r[0]: r for r in validation_table(document).rows}
    name = "  recall, rotation intent in rotation mode (the board follows; the real test split's HMMs, every simulated test window, %)"
    assert rows[name][1] == f"{100 * row['recall']['rotation@rotation']:.1f}"


def test_the_window_level_is_compared_without_its_sign(tmp_path):
    """Windows at ±3 by direction, in both sources: the medians of the mean sit anywhere between, the |mean| at 3."""
    rng = np.random.default_rng(9)

    def two_directions(n: int) -> np.ndarray:
        w = smooth_windows(rng, n, 0.0) * 0.1
        w[:, :, 1] += np.where(np.arange(n) % 2 == 0, 3.0, -3.0)[:, None]
        return w

    windows = {
        (c, i, s): two_directions(n)
        for c in ("rotation", "translation")
        for i in ("rotation", "translation")
        for s, n in (("train", 30), ("test", 10))
    }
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
    document = validate(read_sequences(simulated(tmp_path, rng, smooth=True)), read_sequences(real(tmp_path, rng)), FAST, [2], seed=5)
    (note,) = [n for n in validation_table(document).notes if n.startswith("Sampling:")]
    real_to_sim = document["out_of_sample"]["real_to_sim"][0]
    n = sum(real_to_sim["n_test"].values())
    assert f"real→sim ±{wilson_half_width(real_to_sim['accuracy'], n):.1f} points ({n} windows" in note
    accuracy = document["out_of_sample"]["two_sample"]["rotation"]["mean_sd_range"]
    assert f"two-sample, rotation ±{wilson_half_width(accuracy, 30):.1f} points (30 windows" in note  # 15 real + 15 simulated
