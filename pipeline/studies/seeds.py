"""The whole study at several seeds: one folder per seed, and one table of how the judged rows spread.

:func:`run_seeds` runs the project's workflow once per seed, each in ``<out>/seed_<N>/`` (the
project's ``Snakefile`` and ``workflow/`` linked in, so every seed runs the same code and rules;
raw, processed and reports of its own), with the config the caller gives plus ``seed: N``. Paths of
datasets in the config (``datasets.<name>.path``, relative to the project root) are made absolute, so
a seed's folder finds the real kuka2016 files where the project does.

:func:`spread_table` reads what each seed produced and writes ``<out>/table_seed_spread.*``: per
row, each seed's value, the median and the range (min–max) over the seeds that produced it. The rows
are the ones a change to the simulated person or sensor is judged on: Table 20's overall accuracy per
method (completed trials), the validation's out-of-sample checks, and how many of the thesis'
claims each seed reproduces. :func:`check_completed` refuses the study when a seed's run failed.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from pipeline.core.errors import PipelineError
from pipeline.evaluation.findings import REPRODUCED
from pipeline.core.tables import Table, write_table

SPREAD_STEM = "table_seed_spread"


@dataclass(frozen=True)
class SeedRun:
    seed: int
    folder: Path
    returncode: int


def seed_folder(out_dir: Path, seed: int) -> Path:
    return Path(out_dir) / f"seed_{seed}"


def _absolute_paths(config: dict, root: Path) -> dict:
    """The ``datasets`` entries of ``config`` whose ``path`` is relative, with it made absolute against ``root``."""
    out = {}
    for name, section in (config.get("datasets") or {}).items():
        if isinstance(section, dict) and isinstance(section.get("path"), str) and not os.path.isabs(section["path"]):
            out[name] = {"path": str((root / section["path"]).resolve())}
    return out


def _merged(files: Sequence[Path]) -> dict:
    """The configs in order, later keys over earlier ones (nested mappings merged by Snakemake's own
    ``update_config``, as ``--configfile`` merges them)."""
    from snakemake.utils import update_config

    config: dict = {}
    for path in files:
        try:
            loaded = yaml.safe_load(Path(path).read_text(encoding="utf-8")) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise PipelineError(path, "", f"expected a YAML config file, got {exc.__class__.__name__}: {exc}") from None
        if not isinstance(loaded, dict):
            raise PipelineError(path, "", f"expected a mapping of config keys, got {type(loaded).__name__}")
        update_config(config, loaded)
    return config


def prepare_seed(project: Path, out_dir: Path, seed: int, configfiles: Sequence[Path] = ()) -> tuple[Path, list[Path]]:
    """Make ``<out>/seed_<N>/`` ready to run: the project's Snakefile and workflow linked in, and its
    ``seed.yaml`` (the seed and absolute dataset paths). Returns the folder and the config files to
    pass, in order: the caller's, then ``seed.yaml``."""
    project = Path(project).resolve()
    folder = seed_folder(Path(out_dir).resolve(), seed)
    folder.mkdir(parents=True, exist_ok=True)
    for name in ("Snakefile", "workflow"):
        link = folder / name
        if link.is_symlink() or link.exists():
            if link.is_symlink() and link.resolve() == (project / name).resolve():
                continue
            raise PipelineError(link, "", f"expected nothing there or a link to {project / name}, found another file")
        link.symlink_to(project / name)
    files = [Path(f).resolve() for f in configfiles]
    config = _merged([project / "workflow" / "config.yaml", *files])
    overlay = {"seed": int(seed)}
    if paths := _absolute_paths(config, project):
        overlay["datasets"] = paths
    (folder / "seed.yaml").write_text(yaml.safe_dump(overlay, sort_keys=True), encoding="utf-8")
    return folder, [*files, folder / "seed.yaml"]


def run_seeds(
    project: Path,
    out_dir: Path,
    seeds: Sequence[int],
    cores: str = "all",
    configfiles: Sequence[Path] = (),
    snakemake_args: Sequence[str] = (),
) -> list[SeedRun]:
    """Run the workflow at each seed in its own folder (one after another; each with ``cores``), its
    output in ``seed_<N>/snakemake.log``; a seed that fails does not stop the others."""
    if len(set(seeds)) != len(seeds):
        raise PipelineError("--seeds", "", f"expected distinct seeds, got {list(seeds)}")
    runs = []
    for seed in seeds:
        folder, files = prepare_seed(project, out_dir, seed, configfiles)
        command = [sys.executable, "-m", "snakemake", "--cores", str(cores), "--configfile", *map(str, files), *snakemake_args]
        with (folder / "snakemake.log").open("w", encoding="utf-8") as log:
            result = subprocess.run(command, cwd=folder, stdout=log, stderr=subprocess.STDOUT)
        runs.append(SeedRun(int(seed), folder, result.returncode))
        print(
            f"seed {seed}: {'done' if result.returncode == 0 else f'failed (exit {result.returncode})'}, {folder / 'snakemake.log'}",
            flush=True,
        )
    return runs


# --- the rows a change is judged on, per seed ----------------------------------------------------


def _table20_overall(folder: Path) -> dict[str, float]:
    """Table 20's overall accuracy (%) per method over the completed closed-loop trials."""
    from pipeline.core.fileio import read_parquet
    from pipeline.evaluation.stats import OVERALL, completed_only, summarize

    path = folder / "processed" / "sim" / "eval" / "closed_loop_metrics.parquet"
    if not path.is_file():
        return {}
    summary = summarize(completed_only(read_parquet(path)[0]), "accuracy")
    return {r["method"]: 100 * r["mean"] for r in summary.iter_rows(named=True) if r["task"] == OVERALL and r["mean"] is not None}


def _validation_checks(folder: Path) -> dict[str, float]:
    """The validation's out-of-sample checks (``sim_validation.json``'s ``verdict``), value per check."""
    path = folder / "processed" / "validation" / "sim_validation.json"
    if not path.is_file():
        return {}
    try:
        checks = json.loads(path.read_text(encoding="utf-8")).get("verdict", {}).get("checks", [])
        return {f"{c['check']} (target {c['target']})": float(c["value"]) for c in checks}
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise PipelineError(path, "verdict.checks", f"expected checks with check, target and value ({exc})") from None


def _claims_reproduced(folder: Path) -> dict[str, float]:
    path = folder / "reports" / "tables" / "table_findings_claims.csv"
    if not path.is_file():
        return {}
    rows = list(csv.DictReader(path.open(encoding="utf-8")))
    return {f"thesis claims reproduced (of {len(rows)})": float(sum(r["Verdict"] == REPRODUCED for r in rows))}


def seed_rows(folder: Path) -> dict[str, float]:
    """Every judged row one seed's folder holds (rows it did not produce are absent)."""
    rows = {f"Table 20 overall accuracy, {m} (%)": v for m, v in _table20_overall(folder).items()}
    rows.update({f"out of sample: {k}": v for k, v in _validation_checks(folder).items()})
    rows.update(_claims_reproduced(folder))
    return rows


def spread_table(runs: Sequence[SeedRun]) -> Table:
    """Each judged row per seed, its median and range over the seeds that produced it."""
    per_seed = {run.seed: seed_rows(run.folder) for run in runs}
    names = list(dict.fromkeys(name for rows in per_seed.values() for name in rows))
    header = ("Row", *[f"seed {s}" for s in per_seed], "Median", "Range (min–max)", "Seeds")
    body = []
    for name in names:
        values = [per_seed[s].get(name) for s in per_seed]
        found = np.array([v for v in values if v is not None], dtype=float)
        cells = ["–" if v is None else f"{v:.1f}" for v in values]
        body.append((name, *cells, f"{np.median(found):.1f}", f"{found.min():.1f}–{found.max():.1f}", str(len(found))))
    failed = [run.seed for run in runs if run.returncode != 0]
    notes = (
        "The same workflow and config at each seed (the seed draws the simulated person, the trials, the splits and "
        "the HMM restarts); each seed's run in seed_<N>/. Rows: Table 20's overall accuracy per method over the "
        "completed closed-loop trials; the validation's out-of-sample checks (sim_validation.json); how many of the "
        "thesis' claims the run reproduces (table_findings_claims). Median and range over the seeds that produced "
        "the row ('Seeds').",
        f"Runs that failed: {', '.join(map(str, failed))} (their snakemake.log says why)." if failed else "Every seed's run completed.",
    )
    return Table(None, "seed_spread", "The study at several seeds: the rows a change is judged on", header, tuple(body), notes)


def run(
    project: Path,
    out_dir: Path,
    seeds: Sequence[int],
    cores: str = "all",
    configfiles: Sequence[Path] = (),
    snakemake_args: Sequence[str] = (),
) -> tuple[list[SeedRun], Path]:
    """Every seed's run, then ``<out>/table_seed_spread.{md,tex,csv}``."""
    runs = run_seeds(project, out_dir, seeds, cores, configfiles, snakemake_args)
    stem = Path(out_dir) / SPREAD_STEM
    write_table(spread_table(runs), stem)
    return runs, stem


def check_completed(runs: Sequence[SeedRun]) -> None:
    """Refuse a study in which a seed's run failed, naming the first one's log and every failed seed."""
    failed = [r for r in runs if r.returncode != 0]
    if failed:
        raise PipelineError(
            failed[0].folder / "snakemake.log",
            "",
            f"the run at seed {failed[0].seed} failed (exit {failed[0].returncode}); seeds failed: {[r.seed for r in failed]}",
        )
