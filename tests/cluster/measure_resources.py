"""Measure every rule's peak memory and wall time in a real run, for workflow/profiles/slurm.

    python tests/cluster/measure_resources.py WORKDIR [snakemake arguments...]

runs ``snakemake --cores 2 <arguments>`` in WORKDIR (a copy of the project: never the working tree
others use) with a ``pipeline`` wrapper first on PATH. The wrapper starts the real ``pipeline`` verb
as its child and, when it ends, reads the child's peak resident set size from ``wait4`` (the kernel's
own high-water mark, ``ru_maxrss``: exact, not sampled; every verb is one process, BLAS limited to one
thread) and its wall time, and appends one JSON line per job to WORKDIR/measure_resources.jsonl. The
job's rule is found from its log file (each rule logs to its own ``logs/...`` path, as listed by a
``--dry-run --printshellcmds`` first). Prints one table: per rule, jobs, peak RSS (largest job) and
wall time (longest job). Extra arguments go to snakemake (e.g. ``--workflow-profile
workflow/profiles/slurm`` to measure inside SLURM jobs; the environment, and so PATH, is exported).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

WRAPPER = r"""#!{python}
import json, os, re, sys, time
real = {real!r}
start = time.monotonic()
pid = os.fork()
if pid == 0:
    os.execv(real, [real, *sys.argv[1:]])
_, status, usage = os.wait4(pid, 0)
elapsed = time.monotonic() - start
own = re.search(r"^VmHWM:\s+(\d+) kB", open("/proc/self/status").read(), re.M)
log, parent, in_job_kb = None, os.getppid(), int(own.group(1)) if own else 0  # this wrapper, then its ancestors
for _ in range(8):  # up to the SLURM step daemon, or the first snakemake process
    try:
        cmdline = open(f"/proc/{{parent}}/cmdline", "rb").read().decode(errors="replace").replace("\0", " ")
        status_text = open(f"/proc/{{parent}}/status").read()
        grandparent = int(open(f"/proc/{{parent}}/stat").read().rsplit(")", 1)[1].split()[1])
    except (OSError, ValueError, IndexError):
        break
    if cmdline.startswith("slurmstepd"):
        break
    found = re.search(r"(logs/\S+?\.log)", cmdline)
    if found and log is None:
        log = found.group(1).strip("'\"")
    hwm = re.search(r"^VmHWM:\s+(\d+) kB", status_text, re.M)
    # Inside a SLURM job, the job's own Snakemake (and its shell) count against the job's memory too.
    in_job_kb += int(hwm.group(1)) if hwm else 0
    if "snakemake" in cmdline:
        break
    parent = grandparent
record = {{"verb": sys.argv[1] if len(sys.argv) > 1 else "", "log": log, "max_rss_kb": usage.ru_maxrss, "ancestors_hwm_kb": in_job_kb,
          "elapsed_s": round(elapsed, 3), "user_s": round(usage.ru_utime, 3), "sys_s": round(usage.ru_stime, 3),
          "slurm_job_id": os.environ.get("SLURM_JOB_ID"), "status": os.waitstatus_to_exitcode(status)}}
with open({out!r}, "a") as handle:
    handle.write(json.dumps(record) + "\n")
sys.exit(record["status"] if record["status"] >= 0 else 1)
"""


def _rule_of_log(workdir: Path, args: list[str]) -> dict[str, str]:
    """Log path -> rule name, from a dry run of the same invocation."""
    dry = subprocess.run(
        [sys.executable, "-m", "snakemake", "--dry-run", "--printshellcmds", "--forceall", "--cores", "2", *args],
        cwd=workdir,
        capture_output=True,
        text=True,
        check=True,
    )
    mapping, rule = {}, None
    for line in (dry.stdout + dry.stderr).splitlines():
        match = re.match(r"^(?:local)?rule (\w+):", line.strip())
        if match:
            rule = match.group(1)
        match = re.match(r"^\s*log: (.+)$", line)
        if match and rule:
            for path in match.group(1).split(", "):
                mapping[path.strip()] = rule
    return mapping


def main() -> int:
    workdir = Path(sys.argv[1]).resolve()
    args = sys.argv[2:]
    out = workdir / "measure_resources.jsonl"
    out.unlink(missing_ok=True)
    real = shutil.which("pipeline")
    if real is None:
        sys.exit("error: no 'pipeline' on PATH (install the project first)")
    rules = _rule_of_log(workdir, args)
    with tempfile.TemporaryDirectory() as bindir:
        wrapper = Path(bindir) / "pipeline"
        wrapper.write_text(WRAPPER.format(python=sys.executable, real=real, out=str(out)))
        wrapper.chmod(0o755)
        env = {**os.environ, "PATH": f"{bindir}{os.pathsep}{os.environ['PATH']}"}
        start = time.monotonic()
        result = subprocess.run([sys.executable, "-m", "snakemake", "--cores", "2", *args], cwd=workdir, env=env)
        wall = time.monotonic() - start
    records = [json.loads(line) for line in out.read_text().splitlines()] if out.exists() else []
    per_rule: dict[str, list[dict]] = {}
    for record in records:
        per_rule.setdefault(rules.get(record["log"], f"? ({record['verb']}, {record['log']})"), []).append(record)
    print(f"snakemake exit {result.returncode}, wall {wall:.1f} s, {len(records)} jobs measured")
    in_slurm = any(record["slurm_job_id"] for record in records)
    extra = f" {'+ job snakemake MB':>18s}" if in_slurm else ""
    print(f"{'rule':28s} {'jobs':>4s} {'peak RSS MB':>11s}{extra} {'max elapsed s':>13s} {'max CPU s':>9s}")
    for rule in sorted(per_rule):
        jobs = per_rule[rule]
        line = f"{rule:28s} {len(jobs):4d} {max(j['max_rss_kb'] for j in jobs) / 1024:11.0f}"
        if in_slurm:  # the verb's peak plus the peaks of the job's Snakemake and shell (an upper bound)
            line += f" {max(j['max_rss_kb'] + j['ancestors_hwm_kb'] for j in jobs) / 1024:18.0f}"
        print(f"{line} {max(j['elapsed_s'] for j in jobs):13.1f} {max(j['user_s'] + j['sys_s'] for j in jobs):9.1f}")
    return result.returncode


if __name__ == "__main__":
    sys.exit(main())
