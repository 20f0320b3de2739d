"""The whole study at several seeds (``pipeline seeds``): each seed to its report, and the spread table."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
import yaml

from conftest import KUKA2016, SMALL_SEEDS, copy_project
from pipeline.core.errors import PipelineError
from pipeline.io.mcap_trial import describe
from pipeline.studies.seeds import SeedRun, prepare_seed, spread_table


def test_a_seed_folder_links_the_project_and_makes_dataset_paths_absolute(tmp_path):
    work = copy_project(tmp_path / "project")
    folder, files = prepare_seed(work, tmp_path / "runs", 7)
    assert (folder / "Snakefile").resolve() == (work / "Snakefile").resolve()
    assert (folder / "workflow").resolve() == (work / "workflow").resolve()
    overlay = yaml.safe_load((folder / "seed.yaml").read_text())
    assert overlay["seed"] == 7 and files == [folder / "seed.yaml"]
    # workflow/config.yaml says ../shared/data/kuka2016, relative to the project, not to runs/seed_7/
    assert overlay["datasets"]["kuka2016"]["path"] == str((work / "../shared/data/kuka2016").resolve())
    assert prepare_seed(work, tmp_path / "runs", 7)[0] == folder  # again: the links are its own
    (folder / "Snakefile").unlink()
    (folder / "Snakefile").write_text("# someone else's\n")
    with pytest.raises(PipelineError, match="expected nothing there or a link"):
        prepare_seed(work, tmp_path / "runs", 7)


def _fake_seed(folder: Path, checks: list[tuple[str, float]], verdicts: list[str]) -> None:
    (folder / "processed/validation").mkdir(parents=True)
    (folder / "processed/validation/sim_validation.json").write_text(
        json.dumps({"verdict": {"checks": [{"check": c, "target": 90.0, "value": v} for c, v in checks]}})
    )
    (folder / "reports/tables").mkdir(parents=True)
    with (folder / "reports/tables/table_findings_claims.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["Claim", "Verdict"])
        writer.writerows([f"claim {i}", v] for i, v in enumerate(verdicts))


def test_the_spread_table_gives_each_seed_its_median_and_range_and_names_failed_runs(tmp_path):
    _fake_seed(tmp_path / "a", [("sim→real", 91.2), ("real→sim", 79.5)], ["reproduced", "reversed", "reproduced"])
    _fake_seed(tmp_path / "b", [("sim→real", 88.0)], ["reproduced", "reversed", "differs"])
    _fake_seed(tmp_path / "c", [("sim→real", 85.0), ("real→sim", 90.5)], ["reversed", "reversed", "differs"])
    table = spread_table([SeedRun(1, tmp_path / "a", 0), SeedRun(2, tmp_path / "b", 1), SeedRun(3, tmp_path / "c", 0)])
    rows = {row[0]: row[1:] for row in table.rows}
    assert rows["out of sample: sim→real (target 90.0)"] == ("91.2", "88.0", "85.0", "88.0", "85.0–91.2", "3")
    assert rows["out of sample: real→sim (target 90.0)"] == ("79.5", "–", "90.5", "85.0", "79.5–90.5", "2")
    assert rows["thesis claims reproduced (of 3)"] == ("2.0", "1.0", "0.0", "1.0", "0.0–2.0", "3")
    assert table.header[1:4] == ("seed 1", "seed 2", "seed 3")
    assert "Runs that failed: 2" in table.notes[-1]


@pytest.mark.slow
@pytest.mark.skipif(not KUKA2016.is_dir(), reason=f"the real recordings are not at {KUKA2016}")
def test_the_small_config_reaches_the_report_at_three_seeds(small_study_at_three_seeds):
    """``pipeline seeds`` on the small config with the real kuka2016 data (identify, fit-lift, validation and
    the findings all run), at the default seed and two others; every seed to report.html."""
    work, result = small_study_at_three_seeds
    seeds = SMALL_SEEDS
    logs = [work / f"runs/seed_{s}/snakemake.log" for s in seeds]
    assert result.returncode == 0, result.stderr + "".join(p.read_text()[-3000:] for p in logs if p.exists())
    assert "3 of 3 seeds completed" in result.stdout
    validations = {}
    for seed in seeds:
        folder = work / f"runs/seed_{seed}"
        assert (folder / "reports/report.html").is_file(), seed
        assert (folder / "reports/tables/table_sim_calibration.md").is_file(), seed  # the lift fit did not stop it
        trial = json.loads(describe(folder / "raw/sim/train_rotation/train_rotation_00.mcap"))["metadata"]["trial"]
        assert trial["seed"] == str(seed)
        validations[seed] = {
            c["check"]: c for c in json.loads((folder / "processed/validation/sim_validation.json").read_text())["verdict"]["checks"]
        }
    table = list(csv.reader((work / "runs/table_seed_spread.csv").open(encoding="utf-8")))
    header, body = table[0], {row[0]: row for row in table[1:]}
    assert header[1:4] == [f"seed {s}" for s in seeds]
    assert len(validations[seeds[0]]) == 4
    for name, check in validations[seeds[0]].items():
        row = body[f"out of sample: {name} (target {check['target']})"]
        assert row[1:4] == [f"{validations[s][name]['value']:.1f}" for s in seeds] and row[-1] == "3"
    # the seed reached the simulation: the seeds' validation values are not all one
    assert len({tuple(c["value"] for c in v.values()) for v in validations.values()}) == 3
    methods = [name for name in body if name.startswith("Table 20 overall accuracy")]
    assert len(methods) == 5 and all(body[m][-1] == "3" for m in methods)
