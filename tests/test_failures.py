"""After a failed run: the failed jobs read from Snakemake's log, and what was built from their outputs."""

from __future__ import annotations

import base64
import io
import json
from pathlib import Path

from pipeline.failures import after_failure, dependents, error_line, failed_jobs, recorded_inputs

LOG = """\
[Fri Dec 25 13:09:36 2026]
Error in rule ingest_recorded:
    message: None
    jobid: 1
    input: raw/demo/demo0.mcap, annotations.csv
    output: processed/demo/frames.parquet
    log: logs/ingest/demo.log (check log file(s) for error details)
    shell:
        pipeline ingest --dataset demo > logs/ingest/demo.log 2>&1
        (command exited with non-zero exit code)
Error in rule train_grid:
    jobid: 7
    output: processed/sim/grid/4HMMs/rotation/states_2/cell.json, processed/sim/grid/4HMMs/rotation/states_3/cell.json
    log: logs/train/sim/a.log, logs/train/sim/b.log (check log file(s) for error details)
Shutting down, this might take some time.
"""


def _record(root: Path, output: str, inputs: list[str], split: int | None = None) -> None:
    encoded = base64.urlsafe_b64encode(output.encode()).decode()
    parts = [encoded[i : i + split] for i in range(0, len(encoded), split)] if split else [encoded]
    path = root.joinpath(*parts)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"rule": "r", "input": inputs, "record_format_version": 6}))


def test_the_failed_jobs_their_outputs_and_logs_come_from_snakemakes_log(tmp_path):
    (tmp_path / "run.log").write_text(LOG)
    jobs = failed_jobs(tmp_path / "run.log")
    assert [j.rule for j in jobs] == ["ingest_recorded", "train_grid"]
    assert jobs[0].outputs == ("processed/demo/frames.parquet",) and jobs[0].logs == ("logs/ingest/demo.log",)
    assert len(jobs[1].outputs) == 2 and jobs[1].logs == ("logs/train/sim/a.log", "logs/train/sim/b.log")
    assert failed_jobs(tmp_path / "missing.log") == []


def test_the_error_line_is_the_pipelines_one_line_error(tmp_path):
    (tmp_path / "job.log").write_text("reading 4 files\nerror: annotations.csv: line 1: expected columns\n\n")
    assert error_line(tmp_path / "job.log") == "error: annotations.csv: line 1: expected columns"
    (tmp_path / "other.log").write_text("Traceback\nValueError: boom\n")
    assert error_line(tmp_path / "other.log") == "ValueError: boom"
    assert "no log" in error_line(tmp_path / "none.log")


def test_everything_built_from_a_failed_output_is_found_through_the_records(tmp_path):
    meta = tmp_path / "metadata"
    _record(meta, "processed/demo/sequences.parquet", ["processed/demo/frames.parquet"])
    _record(meta, "processed/demo/models/x/rotation.json", ["processed/demo/sequences.parquet"], split=10)
    _record(meta, "reports/rerun/demo", ["processed/demo/frames.parquet", "processed/demo/models/x/rotation.json"])
    _record(meta, "reports/report.html", ["reports/rerun/demo/trial_0.rrd"])  # inside a directory output
    _record(meta, "processed/sim/sequences.parquet", ["processed/sim/train_rotation/frames.parquet"])
    (meta / "broken").write_text("not base64 nor json")
    inputs = recorded_inputs(meta)
    assert inputs["processed/demo/models/x/rotation.json"] == ("processed/demo/sequences.parquet",)  # a split name
    assert dependents(["processed/demo/frames.parquet"], inputs) == [
        "processed/demo/models/x/rotation.json",
        "processed/demo/sequences.parquet",
        "reports/report.html",
        "reports/rerun/demo",
    ]
    assert dependents(["processed/other.parquet"], inputs) == []


def test_after_a_failure_the_dependents_go_and_the_error_is_printed(tmp_path):
    (tmp_path / "run.log").write_text(LOG)
    (tmp_path / "logs/ingest").mkdir(parents=True)
    (tmp_path / "logs/ingest/demo.log").write_text("error: annotations.csv: line 1: expected columns\n")
    _record(tmp_path / ".snakemake/metadata", "processed/demo/sequences.parquet", ["processed/demo/frames.parquet"])
    _record(tmp_path / ".snakemake/metadata", "processed/sim/sequences.parquet", ["processed/sim/x/frames.parquet"])
    for path in ("processed/demo/sequences.parquet", "processed/sim/sequences.parquet"):
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / path).write_bytes(b"PAR1")
    out = io.StringIO()
    assert after_failure([tmp_path / "run.log"], tmp_path, out) == ["processed/demo/sequences.parquet"]
    assert not (tmp_path / "processed/demo/sequences.parquet").exists()
    assert (tmp_path / "processed/sim/sequences.parquet").exists()  # not built from a failed output
    printed = out.getvalue()
    assert ("failed: rule ingest_recorded: error: annotations.csv: line 1: expected columns (log: logs/ingest/demo.log)") in printed
    assert "removed 1 file(s)" in printed


def test_the_verb_does_the_same_from_the_command_line(tmp_path, capsys):
    from pipeline.cli import main

    (tmp_path / "run.log").write_text(LOG)
    _record(tmp_path / ".snakemake/metadata", "processed/demo/sequences.parquet", ["processed/demo/frames.parquet"])
    (tmp_path / "processed/demo").mkdir(parents=True)
    (tmp_path / "processed/demo/sequences.parquet").write_bytes(b"PAR1")
    main(["after-failure", str(tmp_path / "run.log"), "--root", str(tmp_path)])
    assert not (tmp_path / "processed/demo/sequences.parquet").exists()
    assert "failed: rule ingest_recorded:" in capsys.readouterr().err
