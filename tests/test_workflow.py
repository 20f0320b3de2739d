"""The Snakemake workflow end to end on a small config, in a temporary copy of the project."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import polars as pl
import pytest
import yaml

from conftest import KUKA2016, ROOT, SMALL_SEEDS, copy_project, make_trial
from pipeline.io.mcap_writer import write_trial

MS = 1_000_000


def _project(tmp_path: Path, name: str = "project") -> Path:
    return copy_project(tmp_path / name)


def _snakemake(work: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "snakemake", *args], cwd=work, capture_output=True, text=True)


def _demo_trials(work: Path, n_trials: int = 4):
    t = np.arange(0, 8000, 10) * MS
    for i in range(n_trials):
        intent = ("rotation", "translation")[i % 2]
        trial = make_trial(
            t, np.full((len(t), 3), float(i)), trial_id=f"demo{i}", intents=(("rest", 0), (intent, 1000 * MS), ("rest", 7000 * MS))
        )
        write_trial(work / "raw" / "demo" / f"demo{i}.mcap", trial)


def test_dropped_in_trials_run_then_have_nothing_to_do(tmp_path):
    work = _project(tmp_path)
    _demo_trials(work)
    small = yaml.safe_load((ROOT / "tests" / "config_small.yaml").read_text())
    (work / "small.yaml").write_text(yaml.safe_dump({**small, "datasets": {"demo": {"max_gap_ms": 200}}}))
    targets = ("processed/demo/frames.parquet", "processed/demo/sequences.parquet")
    first = _snakemake(work, *targets, "--cores", "2", "--configfile", "small.yaml")  # --configfile takes every word after it
    assert first.returncode == 0, first.stderr[-3000:]
    assert "kuka2016: skipped (folder ../shared/data/kuka2016 not found)" in first.stderr
    frames = pl.read_parquet(work / "processed/demo/frames.parquet")
    assert frames.height == 4 * 200 and frames["trial_id"].n_unique() == 4
    seq = pl.read_parquet(work / "processed/demo/sequences.parquet")
    # 6 s of labelled motion per trial → 6 windows of 25 ticks each.
    assert seq["seq_id"].n_unique() == 4 * 6
    assert set(seq["split"]) == {"train", "test"}
    second = _snakemake(work, *targets, "--cores", "2", "--configfile", "small.yaml")
    assert second.returncode == 0 and "Nothing to be done" in second.stderr
    # the whole job would also build the simulated default and the report (a dry run lists them)
    plan = _snakemake(work, "--dry-run", "--configfile", "small.yaml")
    assert plan.returncode == 0 and "write_report" in plan.stdout + plan.stderr


def test_a_failed_stage_leaves_nothing_a_later_run_takes_as_current(tmp_path):
    """A good config builds the dataset; an annotation CSV naming a trial the dataset does not have makes
    its ingest fail: the console shows the pipeline's one-line error with its log, and the sequences built
    from the old frames are gone, so the same command fails again (never "Nothing to be done" over stale
    outputs); fixed, it rebuilds."""
    work = _project(tmp_path)
    _demo_trials(work)
    small = yaml.safe_load((ROOT / "tests" / "config_small.yaml").read_text())
    (work / "small.yaml").write_text(yaml.safe_dump({**small, "datasets": {"demo": {"max_gap_ms": 200, "annotations": "annotations.csv"}}}))
    good = "trial,start_s,end_s,intent\n" + "".join(f"demo{i},1.0,7.0,{('rotation', 'translation')[i % 2]}\n" for i in range(4))
    (work / "annotations.csv").write_text(good)
    command = ("processed/demo/sequences.parquet", "--cores", "2", "--configfile", "small.yaml")
    assert _snakemake(work, *command).returncode == 0
    (work / "annotations.csv").write_text(good + "demo9,1.0,7.0,rotation\n")  # only the ingest knows the trials
    for attempt in range(2):
        failed = _snakemake(work, *command)
        assert failed.returncode != 0 and "Nothing to be done" not in failed.stderr, attempt
        assert (
            "failed: rule ingest_recorded: error: annotations.csv: line 6, column trial: names trials that are not in the "
            "dataset: ['demo9']"
        ) in failed.stderr and "(log: logs/ingest/demo.log)" in failed.stderr
        assert not (work / "processed/demo/frames.parquet").exists()
        assert not (work / "processed/demo/sequences.parquet").exists()  # built from the failed stage's old output
    (work / "annotations.csv").write_text(good)
    fixed = _snakemake(work, *command)
    assert fixed.returncode == 0, fixed.stderr[-3000:]
    assert pl.read_parquet(work / "processed/demo/sequences.parquet")["seq_id"].n_unique() == 4 * 6


def test_a_recorded_datasets_metadata_and_csv_files_are_checked_before_any_job(tmp_path):
    work = _project(tmp_path)
    _demo_trials(work)
    (work / "annotations.csv").write_text("trial,begin,end,intent\ndemo0,1.0,7.0,rotation\n")
    for section, expected in (
        (
            {"trial_metadata": {"task": "Combined"}},
            "error: config: datasets.demo.trial_metadata.task: expected one of ['ROTATION', 'TRANSLATION', 'COMBINED', "
            "'free'] (or empty), got 'Combined'",
        ),
        (
            {"annotations": "labels.csv"},
            "error: config: datasets.demo.annotations: expected a CSV file (from the project root), labels.csv not found",
        ),
        (
            {"annotations": "annotations.csv"},
            "error: annotations.csv: line 1: expected columns ['trial', 'start_s', 'end_s', 'intent'], missing",
        ),
    ):
        (work / "c.yaml").write_text(yaml.safe_dump({"datasets": {"demo": section}}))
        result = _snakemake(work, "processed/demo/sequences.parquet", "--dry-run", "--configfile", "c.yaml")
        assert result.returncode != 0 and expected in result.stderr, (section, result.stderr[-2000:])


def test_a_damaged_trial_is_named_with_its_way_out_and_can_be_left_out(tmp_path):
    work = _project(tmp_path)
    _demo_trials(work)
    whole = (work / "raw/demo/demo0.mcap").read_bytes()
    (work / "raw/demo/demo9.mcap").write_bytes(whole[: len(whole) // 2])  # a recording cut short by a crash
    small = yaml.safe_load((ROOT / "tests" / "config_small.yaml").read_text())
    command = ("processed/demo/frames.parquet", "--cores", "1", "--configfile", "small.yaml")
    for exclude, returncode in (([], 1), (["demo9"], 0)):
        (work / "small.yaml").write_text(yaml.safe_dump({**small, "datasets": {"demo": {"exclude": exclude}}}))
        result = _snakemake(work, *command)
        assert result.returncode == returncode, result.stderr[-3000:]
    frames = pl.read_parquet(work / "processed/demo/frames.parquet")
    assert sorted(set(frames["trial_id"])) == ["demo0", "demo1", "demo2", "demo3"]
    # the failed run's line on the console named both ways out
    (work / "small.yaml").write_text(yaml.safe_dump({**small, "datasets": {"demo": {}}}))
    failed = _snakemake(work, *command)
    assert failed.returncode != 0
    assert "raw/demo/demo9.mcap: truncated MCAP" in failed.stderr and "mcap recover demo9.mcap" in failed.stderr
    assert "datasets.<name>.exclude: [demo9]" in failed.stderr
    # an id that is not a trial of the dataset is refused before any job
    (work / "small.yaml").write_text(yaml.safe_dump({**small, "datasets": {"demo": {"exclude": ["demo7"]}}}))
    refused = _snakemake(work, *command, "--dry-run")
    assert refused.returncode != 0 and "exclude: names trials that are not in this folder: ['demo7']" in refused.stderr


@pytest.mark.slow
def test_a_finished_study_has_nothing_to_do(small_study_at_three_seeds):
    """Seed 2016's whole small study, run again with the same config files: nothing to redo."""
    seeds_project, seeds_result = small_study_at_three_seeds
    assert seeds_result.returncode == 0, seeds_result.stderr[-4000:]
    folder = seeds_project / f"runs/seed_{SMALL_SEEDS[0]}"
    again = _snakemake(folder, "--cores", "2", "--configfile", str(seeds_project / "small.yaml"), "seed.yaml")
    assert again.returncode == 0 and "Nothing to be done" in again.stderr, again.stderr[-3000:]
    assert (folder / "reports/report.html").is_file() and (folder / "reports/tables/table_20_accuracy.md").is_file()


def test_bad_config_value_names_the_key(tmp_path):
    work = _project(tmp_path)
    (work / "bad.yaml").write_text(yaml.safe_dump({"segment": {"window": 1, "features": ["ty"], "stride": 1, "test_fraction": 0.3}}))
    result = _snakemake(work, "--dry-run", "--configfile", "bad.yaml")
    assert result.returncode != 0
    assert "error: config: segment.window: 1 is less than the minimum of 2" in result.stderr


def test_lint_is_clean():
    result = _snakemake(ROOT, "--lint")
    assert result.returncode == 0, result.stdout + result.stderr


def _products(work: Path) -> dict[str, bytes]:
    """Every table, figure, report and Parquet file the run made, by relative path."""
    files = {}
    for pattern in ("reports/tables/*", "reports/figures/*", "reports/*.html", "processed/**/*.parquet"):
        for path in sorted(work.glob(pattern)):
            if path.is_file():
                files[str(path.relative_to(work))] = path.read_bytes()
    return files


def _killed_mid_run(work: Path, *args: str, after: str, timeout_s: float = 300.0) -> None:
    """Start Snakemake, SIGKILL it and every job it started once ``after`` (a glob) exists."""
    process = subprocess.Popen(
        [sys.executable, "-m", "snakemake", *args], cwd=work, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    deadline = time.monotonic() + timeout_s
    try:
        while not list(work.glob(after)):
            assert process.poll() is None, "the run ended before it could be killed"
            assert time.monotonic() < deadline, f"{after} did not appear within {timeout_s} s"
            time.sleep(0.05)
    finally:
        os.killpg(process.pid, signal.SIGKILL)  # Snakemake and the jobs it is running, no clean-up
        process.wait()


@pytest.mark.slow
def test_small_config_end_to_end_is_byte_identical(tmp_path, small_study_at_three_seeds):
    """The whole default job on a small config (simulation → report), twice in clean folders: seed 2016's
    run of the three-seed study, and here a second run with the same config files.

    The second run is killed (Snakemake and its running jobs, SIGKILL) while it trains the
    selection grids, then resumed the documented way (``--unlock``, then ``--rerun-incomplete``):
    no half-written file may be taken as done, so its products must equal the first run's.
    """
    seeds_project, seeds_result = small_study_at_three_seeds
    assert seeds_result.returncode == 0, seeds_result.stderr[-4000:]
    first_work = seeds_project / f"runs/seed_{SMALL_SEEDS[0]}"
    work = _project(tmp_path, "second")
    shutil.copy(seeds_project / "small.yaml", work / "small.yaml")
    shutil.copy(first_work / "seed.yaml", work / "seed.yaml")  # seed 2016, the dataset paths made absolute
    configs = ("--configfile", "small.yaml", "seed.yaml")
    _killed_mid_run(work, "--cores", "2", *configs, after="logs/train/sim/*/*.log")
    assert not (work / "reports/report.html").exists()  # it did stop half-way
    assert _snakemake(work, "--unlock", *configs).returncode == 0
    result = _snakemake(work, "--cores", "2", *configs, "--rerun-incomplete")
    assert result.returncode == 0, result.stderr[-4000:]
    first, second = _products(first_work), _products(work)
    for table in (
        "table_04_onlyimp_states_lengths",
        "table_08_rottra_states",
        "table_12_4hmms_states",
        "table_19_switches",
        "table_20_accuracy",
        "table_22_fast_slow_accuracy",
        "table_24_slow_translation",
        "table_findings",
        "table_findings_claims",
    ):
        assert f"reports/tables/{table}.md" in first, table
    metrics = pl.read_parquet(work / "processed/sim/eval/closed_loop_metrics.parquet")
    methods = ["2HMMs_OnlyImp", "2HMMs_RotTra", "4HMMs", "SwitchFunc"]
    if KUKA2016.is_dir():  # the fifth method is chosen on the real windows
        methods = sorted([*methods, "2HMMs_CV"])
        assert "reports/tables/table_sim_validation_verdict.md" in first
    assert sorted(set(metrics["method"])) == methods
    assert metrics.height == len(methods) * 3 * 2  # methods × tasks × trials
    # In the loop the recognizer decided on raw samples; replayed offline it must decide the same.
    for path in work.glob("processed/sim/eval/closed_loop/*/*.parquet"):
        predictions = pl.read_parquet(path)
        assert predictions["recorded"].null_count() == 0, path
        assert (predictions["predicted"] == predictions["recorded"]).all(), path
    assert first.keys() == second.keys()
    differ = [name for name in first if first[name] != second[name]]
    assert not differ, f"not byte-identical on rerun: {differ}"


def test_datasets_are_known_by_kind_not_by_name(tmp_path):
    """Rename the simulated and the kuka2016 dataset: every stage's files follow the config's names."""
    real = ROOT.parent / "shared" / "data" / "kuka2016"
    if not real.is_dir():
        pytest.skip("the kuka2016 recordings are not beside the project")
    work = _project(tmp_path)
    path = work / "workflow" / "config.yaml"
    config = yaml.safe_load(path.read_text())
    datasets = config["datasets"]
    config["datasets"] = {"testbed": datasets["sim"], "thesis_robot": {**datasets["kuka2016"], "path": str(real)}}
    path.write_text(yaml.safe_dump(config))
    result = _snakemake(work, "--dry-run", "--printshellcmds", "--cores", "1")
    assert result.returncode == 0, result.stderr[-3000:]
    plan = result.stdout
    for expected in (
        "raw/testbed/train_rotation --dataset testbed",
        "--dataset testbed --dataset-config",
        "processed/testbed/sequences.parquet",
        "processed/testbed/models/4HMMs/selection.json",
        "processed/testbed/models/SwitchFunc/params.json",
        "processed/testbed/models/2HMMs_CV/rule.json",
        "--models-root processed/testbed/models",
        "raw/thesis_robot/datarecord.mcap",
        "processed/thesis_robot/models/2HMMs_RotTra/selection.json",
        "reports/tables/table_08_rottra_states_thesis_robot.md",
        "reports/tables/table_replay_agreement_thesis_robot.md",
        "reports/tables/table_variants_thesis_robot.md",
        "--reference thesis_robot",
        "figure_selection_rottra_states_thesis_robot",
    ):
        assert expected in plan, expected
    # No file is named after the built-in datasets (rules are named after the kinds, which stay).
    assert not re.search(r"(processed|raw|rerun|eval)/(kuka2016|sim)/|_kuka2016\b|processed/models/", plan)


def test_a_config_without_its_simulated_dataset_is_refused(tmp_path):
    work = _project(tmp_path)
    path = work / "workflow" / "config.yaml"
    config = yaml.safe_load(path.read_text())
    config["datasets"]["sim"]["kind"] = "mcap"
    path.write_text(yaml.safe_dump(config))
    result = _snakemake(work, "--dry-run", "--cores", "1")
    assert result.returncode != 0
    assert "datasets.sim" in result.stderr.strip().splitlines()[-1] or "kind simulated" in result.stderr


NEW_METHOD = """
METHODS["2HMMs_RotTra_b"] = Method("2HMMs_RotTra_b", "#999999", "a test method: 2HMMs_RotTra's models, its own name",
                                   "predicted_hmm2", "grid:8", ("selection.json",), "two_hmms",
                                   models_from="2HMMs_RotTra", thesis=False)
"""


def test_a_method_added_to_the_catalog_runs_through_every_stage(tmp_path):
    """Adding a method is one entry in pipeline/core/catalog.py: the workflow then simulates its closed loop,
    replays, evaluates and records it, with no other file changed."""
    work = _project(tmp_path)
    shutil.copytree(ROOT / "pipeline", work / "pipeline", ignore=shutil.ignore_patterns("__pycache__"))
    catalog = work / "pipeline" / "core" / "catalog.py"
    text = catalog.read_text()
    anchor = "THESIS_METHODS = tuple("
    catalog.write_text(text.replace(anchor, NEW_METHOD + anchor, 1))
    result = subprocess.run(
        [sys.executable, "-m", "snakemake", "--dry-run", "--printshellcmds", "--cores", "1"],
        cwd=work,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(work)},
    )
    assert result.returncode == 0, result.stderr[-3000:]
    plan = result.stdout
    assert "--method 2HMMs_RotTra_b --out-dir raw/sim/eval_rotation/2HMMs_RotTra_b" in plan
    assert "processed/sim/eval/closed_loop/eval_combined/2HMMs_RotTra_b.parquet" in plan
    assert "reports/rerun/eval_translation/2HMMs_RotTra_b" in plan and "reports/rerun/fast_rotation/2HMMs_RotTra_b" in plan
    assert re.search(r"--methods [^\n]*SwitchFunc[^\n]* 2HMMs_RotTra_b --output processed/sim/eval/fixed/fast_rotation", plan)
    # It reads 2HMMs_RotTra's folder: no selection of its own.
    assert "processed/sim/models/2HMMs_RotTra_b" not in plan
