"""Run every benchmark in one go and print one table of ratios (each against its own baseline).

Run by hand from the repository root: ``python tests/benchmarks/run_all.py [--json out.json]``.
Each benchmark measures its subject and its baseline in the same run (see each script's
docstring); this script only calls their ``main()`` one after another, in this process, and
collects the headline numbers. Run it on an otherwise idle machine: the 1-minute load average
before and after each benchmark is printed beside it.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import bench_ingest  # noqa: E402
import bench_scoring  # noqa: E402
import bench_sim  # noqa: E402
import bench_streaming  # noqa: E402
import bench_training  # noqa: E402

# (benchmark, what is measured, key of the subject's figure, baseline's, ratio's, target ratio, how the target reads)
ROWS = (
    (
        "training",
        "batched Baum-Welch vs hmmlearn fit (600 windows, 30 iterations, 2/5/7 states)",
        bench_training,
        [],
        "ratio_min",
        "none set; the grids' share of a run",
    ),
    (
        "ingest",
        "pipeline ingest (decode+checks+resample+Parquet) vs mcap iter_decoded_messages",
        bench_ingest,
        [],
        "ratio",
        "msg/s >= 500k",
    ),
    ("scoring", "batched window scorer vs hmmlearn score() loop", bench_scoring, [], "min_round_ratio", ">= 500x in every round"),
    (
        "streaming",
        "4HMMs step per tick, p99 over 10,000 ticks, vs hmmlearn score() of the same windows",
        bench_streaming,
        [],
        "ratio",
        "p99 <= 100 us",
    ),
    (
        "simulation",
        "simulation loop + MCAP vs bare mj_step (real-time factors)",
        bench_sim,
        ["--repeats", "2"],
        "loop_and_mcap_over_bare",
        "loop + MCAP >= 300x real time",
    ),
)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="also write every benchmark's full result here")
    parser.add_argument("--only", nargs="+", choices=[r[0] for r in ROWS], help="run only these")
    args = parser.parse_args(argv)
    results = {}
    for name, what, module, module_args, key, target in ROWS:
        if args.only and name not in args.only:
            continue
        print(f"running {name} ...", file=sys.stderr, flush=True)
        load_before = os.getloadavg()[0]
        captured = io.StringIO()
        with contextlib.redirect_stdout(captured):
            result = module.main(module_args)
        results[name] = {
            "what": what,
            "target": target,
            "ratio_key": key,
            "load_before": load_before,
            "load_after": os.getloadavg()[0],
            "result": result,
        }
    print("| benchmark | measured | ratio | headline | target | load (1 min) before → after |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name, entry in results.items():
        result = entry["result"]
        headline = ", ".join(f"{k} {_short(result[k])}" for k in HEADLINES.get(name, ()) if k in result)
        print(
            f"| {name} | {entry['what']} | {_short(result[entry['ratio_key']])} | {headline} | {entry['target']} "
            f"| {entry['load_before']:.2f} → {entry['load_after']:.2f} |"
        )
    if args.json:
        args.json.write_text(json.dumps(results, indent=2, default=str) + "\n")
    return results


def _short(value) -> str:
    return (
        f"{value:,.1f}"
        if isinstance(value, float)
        else f"{value:,}"
        if isinstance(value, int) and not isinstance(value, bool)
        else str(value)
    )


# The numbers shown beside each ratio (keys of that benchmark's result).
HEADLINES = {
    "training": ("windows", "iterations"),
    "ingest": ("ours_msg_per_s", "baseline_msg_per_s"),
    "scoring": ("ratio", "batched_windows_per_s", "hmmlearn_windows_per_s"),
    "streaming": ("median_us", "p99_us", "baseline_median_us", "busy_loop_p99_us", "decisions_equal_batch"),
    "simulation": ("loop_and_mcap_rtf", "loop_rtf", "bare_mj_step_rtf"),
}


if __name__ == "__main__":
    main()
