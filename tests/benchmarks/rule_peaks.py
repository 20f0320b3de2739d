"""Wall time and peak memory of every rule of a real workflow run, and the cost per simulated trial.

Run by hand from a clone of the repository (the run writes raw/, processed/, reports/ there):

    python tests/benchmarks/rule_peaks.py --configfile workflow/configs/large.yaml --json peaks.json

It puts a ``pipeline`` shim first on PATH for the run: each rule's ``pipeline <verb>`` process runs
as the shim's child, and the shim appends the child's wall time and peak resident set size
(``getrusage(RUSAGE_CHILDREN).ru_maxrss``) to a log. Jobs are matched to rules through
Snakemake's own metadata (``.snakemake/metadata``: rule and shell command of every output).
The trial count is the number of simulated trial files under ``raw/``. Nothing here changes
what the workflow computes: the shim runs ``python -m pipeline`` with the same arguments.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SHIM = """#!{python}
import json, os, resource, subprocess, sys, time
start = time.perf_counter()
code = subprocess.call([{python!r}, "-m", "pipeline", *sys.argv[1:]])
wall = time.perf_counter() - start
peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
with open(os.environ["RULE_PEAKS_LOG"], "a") as log:
    log.write(json.dumps({{"args": sys.argv[1:], "wall_s": wall, "max_rss_kb": peak, "exit": code}}) + "\\n")
sys.exit(code)
"""


def _jobs(root: Path) -> dict[str, str]:
    """Shell command → rule, from Snakemake's metadata of this run's outputs."""
    out = {}
    for path in (root / ".snakemake" / "metadata").iterdir():
        record = json.loads(path.read_text())
        if record.get("shellcmd") and record.get("rule"):
            out[" ".join(record["shellcmd"].split())] = record["rule"]
    return out


def _rule_of(args: list[str], commands: dict[str, str]) -> str:
    needle = " ".join(a for a in args if " " not in a and "{" not in a)  # JSON arguments are quoted in the shell
    for command, rule in commands.items():
        if all(token in command for token in needle.split()):
            return rule
    return "(unmatched) " + (args[0] if args else "")


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configfile", nargs="*", default=[], help="extra config files (merged over the default)")
    parser.add_argument("--cores", default="all")
    parser.add_argument("--json", help="write the measurements here")
    args = parser.parse_args(argv)
    root = Path.cwd()
    with tempfile.TemporaryDirectory() as shim_dir:
        shim = Path(shim_dir) / "pipeline"
        shim.write_text(SHIM.format(python=sys.executable))
        shim.chmod(shim.stat().st_mode | stat.S_IEXEC)
        log = Path(shim_dir) / "peaks.jsonl"
        env = {**os.environ, "PATH": f"{shim_dir}{os.pathsep}{os.environ['PATH']}", "RULE_PEAKS_LOG": str(log)}
        command = [sys.executable, "-m", "snakemake", "--cores", args.cores]
        if args.configfile:
            command += ["--configfile", *args.configfile]
        started = time.perf_counter()
        subprocess.run(command, cwd=root, env=env, check=True)
        wall = time.perf_counter() - started
        entries = [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []
    commands = _jobs(root)
    by_rule: dict[str, list[dict]] = collections.defaultdict(list)
    for entry in entries:
        by_rule[_rule_of(entry["args"], commands)].append(entry)
    trials = len(list((root / "raw").rglob("*.mcap")))
    rules = {
        rule: {
            "jobs": len(es),
            "total_s": round(sum(e["wall_s"] for e in es), 2),
            "max_s": round(max(e["wall_s"] for e in es), 2),
            "max_rss_mb": round(max(e["max_rss_kb"] for e in es) / 1024, 1),
        }
        for rule, es in sorted(by_rule.items())
    }
    result = {
        "wall_s": round(wall, 1),
        "trials": trials,
        "wall_s_per_trial": round(wall / max(trials, 1), 3),
        "largest_rss_mb": max((r["max_rss_mb"] for r in rules.values()), default=0.0),
        "config": args.configfile,
        "rules": rules,
    }
    print(
        f"wall {result['wall_s']} s for {trials} simulated trials ({result['wall_s_per_trial']} s per trial); "
        f"largest RSS {result['largest_rss_mb']} MB"
    )
    print("| rule | jobs | total s | max s | max RSS (MB) |\n| --- | ---: | ---: | ---: | ---: |")
    for rule, r in sorted(rules.items(), key=lambda kv: -kv[1]["total_s"]):
        print(f"| {rule} | {r['jobs']} | {r['total_s']} | {r['max_s']} | {r['max_rss_mb']} |")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")
    return result


if __name__ == "__main__":
    main()
