"""After a failed Snakemake run: each failed job's one-line error on the console, and nothing left behind
that a later run would take as current.

Snakemake removes a failed job's outputs, but not what earlier runs built from them: a later run finds
those products present and says "Nothing to be done" (its documented handling of a deleted intermediate
file), so results of an old config pass as current. :func:`after_failure`, called by the Snakefile's
``onerror`` handler, reads the failed jobs from Snakemake's log, finds every product whose recorded
inputs (Snakemake's own metadata, ``.snakemake/metadata/``) lead back to a failed job's outputs, and
removes them: the next run redoes the failed stage and everything after it, or fails again.
"""

from __future__ import annotations

import base64
import binascii
import json
import shutil
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

METADATA_DIR = Path(".snakemake") / "metadata"


@dataclass(frozen=True)
class FailedJob:
    rule: str
    outputs: tuple[str, ...]
    logs: tuple[str, ...]


def _field(line: str, name: str) -> tuple[str, ...] | None:
    """The comma-separated paths of a ``    <name>: a, b`` line of an error block, or None for another line."""
    prefix = f"{name}: "
    text = line.strip()
    if not text.startswith(prefix):
        return None
    text = text[len(prefix) :].split(" (check log file(s)", 1)[0]
    return tuple(p for p in (part.strip() for part in text.split(", ")) if p)


def failed_jobs(snakemake_log: Path) -> list[FailedJob]:
    """The ``Error in rule <name>:`` blocks of a Snakemake log, with their outputs and logs."""
    try:
        lines = Path(snakemake_log).read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return []
    jobs = []
    for i, line in enumerate(lines):
        if not line.startswith("Error in rule ") or not line.rstrip().endswith(":"):
            continue
        rule = line[len("Error in rule ") :].rstrip().rstrip(":")
        outputs: tuple[str, ...] = ()
        logs: tuple[str, ...] = ()
        for block_line in lines[i + 1 :]:
            if not block_line.startswith("    "):
                break
            outputs = _field(block_line, "output") or outputs
            logs = _field(block_line, "log") or logs
        jobs.append(FailedJob(rule, outputs, logs))
    return jobs


def error_line(log: Path) -> str:
    """The job log's last ``error:`` line (the pipeline's one-line errors), else its last non-empty line."""
    try:
        lines = [ln.strip() for ln in Path(log).read_text(encoding="utf-8", errors="replace").splitlines() if ln.strip()]
    except OSError:
        return f"(no log at {log})"
    errors = [ln for ln in lines if ln.startswith("error:")]
    return (errors or lines or ["(the log is empty)"])[-1]


def recorded_inputs(metadata_dir: Path = METADATA_DIR) -> dict[str, tuple[str, ...]]:
    """Each output Snakemake has a record of, with the input files it was built from.

    The record's name is the output path, urlsafe base64, split into folders where it is longer than a
    file name may be. A record that cannot be read is left out (it only means fewer files removed)."""
    root = Path(metadata_dir)
    out: dict[str, tuple[str, ...]] = {}
    if not root.is_dir():
        return out
    for record in root.rglob("*"):
        if not record.is_file():
            continue
        encoded = "".join(record.relative_to(root).parts)
        try:
            output = base64.urlsafe_b64decode(encoded).decode("utf-8")
            data = json.loads(record.read_text(encoding="utf-8"))
        except (binascii.Error, UnicodeDecodeError, ValueError, OSError):
            continue
        inputs = data.get("input") if isinstance(data, dict) else None
        if isinstance(inputs, list) and all(isinstance(p, str) for p in inputs):
            out[output] = tuple(inputs)
    return out


def _within(path: str, outputs: set[str]) -> bool:
    """Whether ``path`` is one of ``outputs`` or lies in one of them (a directory output)."""
    return path in outputs or any(path.startswith(o.rstrip("/") + "/") for o in outputs)


def dependents(failed_outputs: Iterable[str], inputs_of: Mapping[str, Sequence[str]]) -> list[str]:
    """Every recorded output built, directly or through others, from one of ``failed_outputs`` (sorted)."""
    stale = set(failed_outputs)
    found: set[str] = set()
    changed = True
    while changed:
        changed = False
        for output, inputs in inputs_of.items():
            if output not in found and output not in failed_outputs and any(_within(p, stale) for p in inputs):
                found.add(output)
                stale.add(output)
                changed = True
    return sorted(found)


def after_failure(snakemake_logs: Sequence[str | Path], root: Path = Path("."), out: TextIO | None = None) -> list[str]:
    """Print each failed job's one-line error with its log (to ``out``, standard error by default), and
    remove the products built from its outputs. Returns the paths removed (relative to ``root``)."""
    root = Path(root)
    out = out or sys.stderr
    jobs = [job for log in snakemake_logs for job in failed_jobs(Path(log))]
    for job in jobs:
        for log in job.logs or ("",):
            where = f" (log: {log})" if log else ""
            print(f"failed: rule {job.rule}: {error_line(root / log) if log else 'no log'}{where}", file=out)
    failed = {o for job in jobs for o in job.outputs}
    removed = []
    for path in dependents(failed, recorded_inputs(root / METADATA_DIR)) if failed else []:
        target = root / path
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        elif target.exists() or target.is_symlink():
            target.unlink()
        else:
            continue
        removed.append(path)
    if removed:
        print(
            f"removed {len(removed)} file(s) built from the failed jobs' outputs, so that the next run redoes "
            f"them instead of taking them as current: {', '.join(removed[:5])}"
            f"{', …' if len(removed) > 5 else ''}",
            file=out,
        )
    return removed
