"""Cross-subject evaluation on real simulated trials (MuJoCo), ingested and segmented by the pipeline's own stages.

Three small subjects (2 trials per intent and robot mode, 2 attempts each) are simulated once per
module; the folds then train real HMMs (few iterations) and fit SwitchFunc.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import polars as pl
import pytest
import yaml
from scipy import stats as scipy_stats

from conftest import ROOT
from pipeline.studies import crosssubject as xs
from pipeline.core.config import DatasetConfig, SegmentConfig
from pipeline.core.errors import PipelineError
from pipeline.models.hmm import HmmTrainingConfig
from pipeline.io.ingest import run as ingest
from pipeline.recognize.recognizers import SwitchFunc, SwitchFuncParams
from pipeline.io.segment import run as segment
from pipeline.io.sequences import SequenceSet
from pipeline.sim.config import SimConfig
from pipeline.sim.person import draw_subject
from pipeline.sim.subjects import CrossSubjectConfig, run_subject, subject_trial_ids, subject_trial_specs

SIM_SEED = 2016  # the data: simulated once per module
CFG = CrossSubjectConfig(subjects=3, trials_per_intent=2, attempts_per_trial=2)
STATES = {"2HMMs_OnlyImp": {"all": 2}, "2HMMs_RotTra": {"all": 2}, "4HMMs": {"rotation": 2, "translation": 2}}
SF_CONDITIONS = ("rotation", "translation")


def _hmm(seed: int = SIM_SEED) -> HmmTrainingConfig:
    return HmmTrainingConfig(n_iter=8, n_restarts=1, seed=seed)


@pytest.fixture(scope="module")
def simulated(tmp_path_factory) -> Path:
    """raw/<subject>/*.mcap → <subject>/frames.parquet → <subject>/sequences.parquet, as the workflow does."""
    root = tmp_path_factory.mktemp("crosssubject")
    config = yaml.safe_load((ROOT / "workflow" / "config.yaml").read_text())
    dataset = DatasetConfig.from_dict("sim", config["datasets"]["sim"])
    seg = SegmentConfig.from_dict(config["segment"], SIM_SEED)
    for subject in CFG.subject_ids:
        paths = run_subject(subject, root / "raw" / subject, SimConfig(), SIM_SEED, CFG)
        ingest(sorted(paths), root / subject / "frames.parquet", dataset)
        segment([root / subject / "frames.parquet"], root / subject / "sequences.parquet", seg)
    return root


@pytest.fixture(scope="module")
def subjects(simulated) -> list[xs.SubjectData]:
    return [xs.load_subject(simulated / s / "sequences.parquet", simulated / s / "frames.parquet") for s in CFG.subject_ids]


def _selections(folder: Path) -> list[Path]:
    paths = []
    for method, groups in STATES.items():
        path = folder / method / "selection.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"method": method, "selected": {g: {"n_states": n} for g, n in groups.items()}}))
        paths.append(path)
    return paths


# --- the subjects ------------------------------------------------------------------------------


def test_subjects_differ_and_s01_is_the_default_studys_person():
    sim = SimConfig()
    drawn = [draw_subject(s, SIM_SEED, sim.person) for s in CFG.subject_ids]
    assert len({d.stiffness for d in drawn}) == 3 and len({d.max_force for d in drawn}) == 3
    assert drawn[0] == draw_subject(sim.protocol.subjects[0], SIM_SEED, sim.person)  # s01 of the default study
    for d in drawn:
        assert sim.person.stiffness_n_m[0] <= d.stiffness <= sim.person.stiffness_n_m[1]
    # Plans differ between subjects too (not only the person): intended speeds of the same trial slot.
    specs = {s: subject_trial_specs(s, sim, SIM_SEED, CFG) for s in CFG.subject_ids}
    speeds = {s: tuple(a.speed for a in spec[0].attempts) for s, spec in specs.items()}
    assert len(set(speeds.values())) == 3
    assert [t.trial_id for t in specs["s02"]] == subject_trial_ids("s02", CFG)
    assert subject_trial_specs("s02", sim, SIM_SEED, CFG) == specs["s02"]  # from the seed and ids alone


def test_each_subject_has_every_training_condition_on_both_sides_of_its_split(simulated, subjects):
    for s in subjects:
        frames = pl.read_parquet(simulated / s.subject / "frames.parquet")
        assert set(frames["subject"].cast(pl.String)) == {s.subject}
        assert set(frames["condition"].cast(pl.String)) == {"impedance", "rotation", "translation"}
        assert frames["trial_id"].n_unique() == 3 * 2 * CFG.trials_per_intent
        counts = s.windows.frame.group_by("condition", "intent", "split").len()
        assert counts.height == 3 * 2 * 2, counts  # every condition × intent × split has windows
        assert all(t.startswith(f"{s.subject}_train_") for t in s.windows.frame["trial_id"].to_list())


def test_end_ticks_point_at_the_windows_last_sample(simulated, subjects):
    s = subjects[1]
    frames = pl.read_parquet(simulated / s.subject / "frames.parquet")
    L = s.windows.window
    for i in range(0, s.windows.frame.height, 7):
        trial = s.windows.frame["trial_id"][i]
        ticks = frames.filter((pl.col("trial_id") == trial) & pl.col("tick").is_between(s.end_tick[i] - L + 1, s.end_tick[i]))
        assert np.array_equal(ticks.sort("tick").select(s.windows.features).to_numpy(), s.windows.arrays[i])
    with pytest.raises(PipelineError, match="expected"):  # another subject's frames do not belong to these windows
        xs.load_subject(simulated / "s01" / "sequences.parquet", simulated / "s02" / "frames.parquet")


# --- the folds ---------------------------------------------------------------------------------


def test_cross_fold_trains_on_other_subjects_and_tests_the_within_windows(subjects):
    cross = xs.make_fold(subjects, "s01", "cross")
    within = xs.make_fold(subjects, "s01", "within")
    frame = cross.windows.frame
    assert set(frame.filter(pl.col("split") == "train")["subject"]) == {"s02", "s03"}
    assert set(frame.filter(pl.col("split") == "test")["subject"]) == {"s01"}
    assert cross.training_subjects == ("s02", "s03") and within.training_subjects == ("s01",)
    own = subjects[0].windows
    test_mask = (own.frame["split"] == "test").to_numpy()
    # Both protocols test on the same windows of s01: its test split.
    assert np.array_equal(cross.windows.arrays[(frame["split"] == "test").to_numpy()], own.arrays[test_mask])
    wf = within.windows.frame
    assert np.array_equal(within.windows.arrays[(wf["split"] == "test").to_numpy()], own.arrays[test_mask])
    assert set(wf["subject"]) == {"s01"}
    assert wf["split"].to_list() == own.frame["split"].to_list()


def _poisoned(s: xs.SubjectData, rng) -> xs.SubjectData:
    arrays = rng.normal(50.0, 30.0, s.windows.arrays.shape)
    frames = s.frames.with_columns(pl.col("fx") * 10 + 40.0, pl.col("fy") * 10)
    return replace(s, windows=replace(s.windows, arrays=arrays), frames=frames)


@pytest.mark.parametrize("method", xs.HMM_METHODS)
def test_the_test_subject_never_enters_its_folds_training(subjects, method, rng):
    cross = xs.make_fold(subjects, "s01", "cross")
    score = xs.score_hmm(cross, method, STATES[method], _hmm())
    s01_trials = set(subjects[0].windows.frame["trial_id"])
    s01_test = set(subjects[0].windows.frame.filter(pl.col("split") == "test")["trial_id"])
    assert not score.train_trials & s01_trials
    assert score.test_trials <= s01_test and score.test_trials
    # Poison every window of s01: the fold's models are the same to the last bit (the data never reached them).
    poisoned = [_poisoned(subjects[0], rng), *subjects[1:]]
    again = xs.score_hmm(xs.make_fold(poisoned, "s01", "cross"), method, STATES[method], _hmm())
    for column, models in score.models.items():
        for intent, model in models.items():
            other = again.models[column][intent].params
            assert np.array_equal(model.params.means, other.means) and np.array_equal(model.params.covars, other.covars)
            assert np.array_equal(model.params.transmat, other.transmat)
    assert score.n_test == again.n_test  # the same (balanced) test windows, poisoned values
    # Within subject the test split never trains either.
    within = xs.score_hmm(xs.make_fold(subjects, "s01", "within"), method, STATES[method], _hmm())
    assert within.train_trials <= s01_trials - s01_test and not within.test_trials - s01_test


def test_switchfunc_is_fitted_without_the_test_subject(subjects, rng):
    fold = xs.make_fold(subjects, "s01", "cross")
    score = xs.score_switchfunc(fold, SF_CONDITIONS, "rotation", SIM_SEED)
    others = pl.concat([s.frames for s in subjects[1:]])
    ticks = others.filter(pl.col("condition").is_in(SF_CONDITIONS) & pl.col("intent").is_in(["rotation", "translation"]))
    expected = SwitchFuncParams.from_forces(ticks["fx"].to_numpy(), ticks["fy"].to_numpy())
    assert score.switchfunc == expected and score.fit_ticks == ticks.height
    assert all(not t.startswith("s01_") for t in score.train_trials)
    poisoned = [_poisoned(subjects[0], rng), *subjects[1:]]
    assert xs.score_switchfunc(xs.make_fold(poisoned, "s01", "cross"), SF_CONDITIONS, "rotation", SIM_SEED).switchfunc == expected
    # Within: the subject's train-split trials only.
    within = xs.score_switchfunc(xs.make_fold(subjects, "s01", "within"), SF_CONDITIONS, "rotation", SIM_SEED)
    own_train = set(subjects[0].windows.frame.filter(pl.col("split") == "train")["trial_id"])
    assert within.train_trials and within.train_trials <= own_train


def test_switchfunc_decides_each_window_at_its_last_tick_on_the_stream(subjects):
    fold = xs.make_fold(subjects, "s02", "cross")
    score = xs.score_switchfunc(fold, SF_CONDITIONS, "rotation", SIM_SEED)
    # Recount with the streaming face, one tick at a time from the start of each trial.
    frame = fold.windows.frame.with_columns(pl.Series("end_tick", fold.end_tick))
    from pipeline.models.grid import balance_windows

    chosen = set(balance_windows(fold.windows.frame, SF_CONDITIONS, SIM_SEED).seq_ids["test"].tolist())
    correct = 0
    for row in frame.filter(pl.col("seq_id").is_in(sorted(chosen))).iter_rows(named=True):
        stream = fold.frames.filter((pl.col("trial_id") == row["trial_id"]) & (pl.col("tick") <= row["end_tick"])).sort("tick")
        recognizer = SwitchFunc(score.switchfunc, "rotation")
        decided = None
        for fx, fy in zip(stream["fx"], stream["fy"]):
            decided = recognizer.step(np.array([fx, fy, 0, 0, 0, 0.0])).decided
        correct += decided == row["intent"]
    assert score.n_test == len(chosen) and score.n_correct == correct


# --- statistics, table, figure, edge -----------------------------------------------------------


def test_gap_tests_are_scipys_welch_and_paired_t(rng):
    rows = []
    values = {}
    for method in xs.METHODS:
        within, cross = rng.uniform(0.6, 1.0, 8), rng.uniform(0.4, 0.9, 8)
        values[method] = (within, cross)
        for protocol, accuracies in (("within", within), ("cross", cross)):
            for k, a in enumerate(accuracies):
                rows.append({"protocol": protocol, "subject": f"s{k + 1:02d}", "method": method, "accuracy": float(a)})
    tests = xs.gap_tests(pl.DataFrame(rows))
    for method, (within, cross) in values.items():
        row = tests.filter(pl.col("method") == method).row(0, named=True)
        welch = scipy_stats.ttest_ind(within, cross, equal_var=False)
        rel = scipy_stats.ttest_rel(within, cross)
        assert row["t"] == pytest.approx(welch.statistic, rel=1e-12) and row["p"] == pytest.approx(welch.pvalue, rel=1e-12)
        assert row["t_paired"] == pytest.approx(rel.statistic, rel=1e-12) and row["p_paired"] == pytest.approx(rel.pvalue, rel=1e-12)
        assert row["gap"] == pytest.approx(within.mean() - cross.mean())
        assert row["sd_within"] == pytest.approx(np.std(within, ddof=1)) and row["n_subjects"] == 8


def test_run_writes_one_row_per_method_and_the_same_bytes_twice(simulated, tmp_path):
    selections = _selections(tmp_path / "models")
    sequences = [simulated / s / "sequences.parquet" for s in CFG.subject_ids]
    frames = [simulated / s / "frames.parquet" for s in CFG.subject_ids]
    outputs = []
    for name in ("a", "b"):
        out = tmp_path / name
        results = xs.run(
            sequences,
            frames,
            selections,
            output=out / "cross_subject.parquet",
            table_stem=out / "table_cross_subject",
            figure_stem=out / "figure_cross_subject",
            config=_hmm(),
            switchfunc_campaigns=["train_rotation", "train_translation"],
            sim=SimConfig(),
        )
        outputs.append({p.name: p.read_bytes() for p in sorted(out.iterdir())})
    assert outputs[0] == outputs[1]
    assert set(outputs[0]) == {
        "cross_subject.parquet",
        "table_cross_subject.md",
        "table_cross_subject.tex",
        "table_cross_subject.csv",
        "figure_cross_subject.png",
        "figure_cross_subject.svg",
    }
    assert results.height == 2 * 3 * len(xs.METHODS)
    assert results.filter(pl.col("protocol") == "cross")["training_subjects"].to_list()[:4] == ["s02,s03"] * 4
    table = pl.read_csv(tmp_path / "a" / "table_cross_subject.csv", infer_schema=False)
    assert table["Method"].to_list() == list(xs.METHODS)
    assert table["Subjects"].to_list() == ["3"] * 4
    for method, cell in zip(table["Method"], table["Test windows per subject"]):
        n_test = results.filter((pl.col("method") == method) & (pl.col("protocol") == "within"))["n_test"]
        assert cell == (str(n_test.min()) if n_test.min() == n_test.max() else f"{n_test.min()}–{n_test.max()}")
        mean = results.filter((pl.col("method") == method) & (pl.col("protocol") == "cross"))["accuracy"].mean()
        assert table.filter(pl.col("Method") == method)["Cross-subject accuracy (%)"][0].startswith(f"{100 * mean:.1f}")
    assert table.filter(pl.col("Method") == "4HMMs")["States"][0] == "rotation 2, translation 2"


def test_cli_refuses_unpaired_inputs_in_one_line(simulated, tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "pipeline",
            "cross-subject",
            "--sequences",
            str(simulated / "s01" / "sequences.parquet"),
            str(simulated / "s02" / "sequences.parquet"),
            "--frames",
            str(simulated / "s01" / "frames.parquet"),
            "--selection",
            *map(str, _selections(tmp_path)),
            "--output",
            str(tmp_path / "x.parquet"),
            "--table-stem",
            str(tmp_path / "t"),
            "--figure-stem",
            str(tmp_path / "f"),
            "--hmm-config",
            "{}",
            "--seed",
            "1",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "--frames: expected one frames file per sequences file" in result.stderr
    assert not (tmp_path / "x.parquet").exists()


def test_config_is_checked():
    with pytest.raises(Exception, match="crosssubject.trials_per_intent"):
        CrossSubjectConfig(trials_per_intent=1)
    with pytest.raises(Exception, match="crosssubject.colour"):
        CrossSubjectConfig.from_dict({"colour": 1})
    assert CrossSubjectConfig.from_dict({"subjects": 8}).subject_ids[-1] == "s08"


def test_sequence_set_of_a_fold_is_a_real_sequence_set(subjects):
    fold = xs.make_fold(subjects, "s03", "cross")
    assert isinstance(fold.windows, SequenceSet)
    assert fold.windows.frame["seq_id"].to_list() == list(range(fold.windows.frame.height))
    assert len(fold.end_tick) == fold.windows.frame.height == len(fold.windows.arrays)
