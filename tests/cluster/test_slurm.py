"""The small config through SLURM (workflow/profiles/slurm) and locally: every output byte-identical.

Needs a running SLURM (``tests/cluster/start_slurm.sh`` starts one on this machine, as root) and the
slurm executor plugin (``pip install -c constraints.txt -e ".[cluster]"``); skipped, saying which is
missing, otherwise, or failed instead where ``REQUIRE_SLURM=1`` (as ``.ci/run`` sets once it started
SLURM). Not in the default ``python -m pytest -q`` (marker ``cluster``):
``python -m pytest -q -m cluster tests/cluster``.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PROFILE = "workflow/profiles/slurm"
# Every file a run makes, beside its logs: simulated MCAP trials, Parquet, models, JSON, tables,
# figures, Rerun recordings, the report.
OUTPUT_DIRS = ("raw", "processed", "reports")
TIMEOUT_S = 1800  # per run; a run on an idle 2-core machine takes a few minutes

pytestmark = pytest.mark.cluster  # not also slow: `pytest -m slow` must not pick it up


def _slurm_missing() -> str | None:
    """Why the cluster test cannot run here, or None."""
    for tool in ("sbatch", "squeue", "sinfo", "srun"):
        if shutil.which(tool) is None:
            return f"SLURM is not installed ({tool} not on PATH; as root: tests/cluster/start_slurm.sh)"
    try:
        info = subprocess.run(["sinfo", "--noheader", "--format=%T"], capture_output=True, text=True, timeout=20)
    except subprocess.TimeoutExpired:
        return "SLURM is not running (sinfo timed out; as root: tests/cluster/start_slurm.sh)"
    states = info.stdout.split()
    if info.returncode != 0 or not states:
        return f"SLURM is not running (sinfo: {(info.stderr or info.stdout).strip()[:200]}; as root: tests/cluster/start_slurm.sh)"
    if not any(state.rstrip("*~#") in ("idle", "mixed", "allocated", "completing") for state in states):
        return f"SLURM has no usable node (sinfo says {', '.join(states)})"
    if importlib.util.find_spec("snakemake_executor_plugin_slurm") is None:
        return 'snakemake-executor-plugin-slurm is not installed (pip install -c constraints.txt -e ".[cluster]")'
    return None


def _project(tmp_path: Path, name: str) -> Path:
    work = tmp_path / name
    work.mkdir()
    shutil.copy(ROOT / "Snakefile", work)
    shutil.copytree(ROOT / "workflow", work / "workflow")
    shutil.copy(ROOT / "tests" / "config_small.yaml", work / "small.yaml")
    return work


def _snakemake(work: Path, *args: str) -> subprocess.Popen:
    """Start Snakemake on the small config in ``work``; its output goes to ``work``/snakemake.log."""
    with open(work / "snakemake.log", "w") as log:
        return subprocess.Popen(
            [sys.executable, "-m", "snakemake", "--configfile", "small.yaml", *args],
            cwd=work,
            stdout=log,
            stderr=subprocess.STDOUT,
            text=True,
        )


def _finish(process: subprocess.Popen, work: Path, start: float) -> tuple[int, str, float]:
    try:
        process.wait(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        process.terminate()  # Snakemake cancels its SLURM jobs on SIGTERM
        process.wait(timeout=60)
        pytest.fail(f"{work.name} run did not finish within {TIMEOUT_S} s: {(work / 'snakemake.log').read_text()[-3000:]}")
    return process.returncode, (work / "snakemake.log").read_text(), time.monotonic() - start


def _outputs(work: Path) -> dict[str, bytes | str]:
    """Every output by relative path: its bytes; for a Rerun recording its content digest, since
    rerun-sdk writes random chunk, row and blueprint ids into every file (pipeline/report/recording_readback.py,
    "Why a digest and not the bytes"; the digest covers every entity, timeline, value, property and the layout)."""
    from pipeline.report.recording_readback import content_digest

    files = {}
    for folder in OUTPUT_DIRS:
        for path in sorted((work / folder).rglob("*")):
            if path.is_file():
                files[str(path.relative_to(work))] = content_digest(path) if path.suffix == ".rrd" else path.read_bytes()
    return files


def _slurm_jobs(run_id: str) -> dict[str, str]:
    """SLURM job id -> state of every job of one Snakemake run (the plugin names its jobs by run id)."""
    result = subprocess.run(
        ["squeue", "--states=all", "--noheader", "--name", run_id, "--format=%i|%T"], capture_output=True, text=True, check=True
    )
    return dict(line.split("|", 1) for line in result.stdout.split())


def test_small_config_through_slurm_is_byte_identical_to_local(tmp_path):
    missing = _slurm_missing()
    if missing and os.environ.get("REQUIRE_SLURM") == "1":
        pytest.fail(f"REQUIRE_SLURM=1 but {missing}")
    if missing:
        pytest.skip(missing)
    local_dir, slurm_dir = _project(tmp_path, "local"), _project(tmp_path, "slurm")
    # Both at once: the SLURM run mostly waits (job start, status checks), the local one fills the gaps.
    start = time.monotonic()
    local = _snakemake(local_dir, "--cores", "2")
    # The profile as it is, with two settings for this test's one-node SLURM: it has no slurmdbd, so
    # job states come from squeue (slurmctld keeps finished jobs for MinJobAge = 1 h), and its jobs
    # last seconds, so the first status check comes after 2 s rather than the profile's 10 s.
    slurm = _snakemake(
        slurm_dir, "--workflow-profile", PROFILE, "--slurm-status-command", "squeue", "--slurm-init-seconds-before-status-checks", "2"
    )
    local_rc, local_log, local_s = _finish(local, local_dir, start)
    slurm_rc, slurm_log, slurm_s = _finish(slurm, slurm_dir, start)
    print(f"local run {local_s:.1f} s, SLURM run {slurm_s:.1f} s (side by side)")
    assert local_rc == 0, local_log[-4000:]
    assert slurm_rc == 0, slurm_log[-6000:]

    # The jobs really went through slurmctld and slurmd: every job Snakemake ran (all but the local
    # target rule `all`) is a SLURM job of this run that completed.
    run_id = re.search(r"SLURM run ID: (\S+)", slurm_log)
    assert run_id, "the slurm executor did not run (no 'SLURM run ID' in Snakemake's log)"
    steps = re.findall(r"(\d+) of (\d+) steps \(100%\) done", slurm_log)
    assert steps, slurm_log[-3000:]
    jobs = _slurm_jobs(run_id.group(1))
    assert len(jobs) == int(steps[-1][1]) - 1, jobs
    assert set(jobs.values()) == {"COMPLETED"}, jobs

    local_files, slurm_files = _outputs(local_dir), _outputs(slurm_dir)
    assert any(name.endswith(".parquet") for name in local_files) and "reports/report.html" in local_files
    assert sorted(local_files) == sorted(slurm_files), (
        f"only local: {sorted(set(local_files) - set(slurm_files))}; only SLURM: {sorted(set(slurm_files) - set(local_files))}"
    )
    differ = [name for name in local_files if local_files[name] != slurm_files[name]]
    assert not differ, f"{len(differ)} of {len(local_files)} outputs differ between the local and the SLURM run: {differ}"
