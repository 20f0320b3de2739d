"""Ingest throughput on a 100k-message trial vs mcap-ros2's iter_decoded_messages on the same file.

Run by hand: ``python tests/benchmarks/bench_ingest.py``. Both sides read the same file in the
same run (best of 3 each); the ingest side includes CRC checks, CDR decoding, validation,
resampling, the source hash and the Parquet write. The load average is printed because the
machine may be shared: compare ratios measured in one run, not rates across runs.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from conftest import make_trial  # noqa: E402
from pipeline.core.config import DatasetConfig  # noqa: E402
from pipeline.io.ingest import run  # noqa: E402
from pipeline.io.mcap_writer import write_trial  # noqa: E402


def best_of(fn, repeats=3) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main(argv: list[str] | None = None, n_wrench: int = 50_000) -> dict:
    del argv  # no options; the signature matches the other benchmarks' (run_all.py)
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.integers(8_000_000, 12_000_000, size=n_wrench)).astype(np.int64)
    trial = make_trial(t, rng.normal(size=(n_wrench, 3)), rng.normal(size=(n_wrench, 3)))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "trial.mcap"
        write_trial(path, trial)
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        n_messages = sum(summary.statistics.channel_message_counts.values())

        def decoded():
            with open(path, "rb") as f:
                reader = make_reader(f, decoder_factories=[DecoderFactory()])
                for _ in reader.iter_decoded_messages(log_time_order=False):
                    pass

        cfg = DatasetConfig.from_dict("bench", {"max_gap_ms": 1000})
        ours = best_of(lambda: run([path], Path(tmp) / "frames.parquet", cfg))
        baseline = best_of(decoded)
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"messages in file: {n_messages}; load average {load} on {os.cpu_count()} cores")
    print(f"pipeline ingest (decode + checks + resample + Parquet): {n_messages / ours:,.0f} msg/s ({ours:.3f} s)")
    print(f"mcap iter_decoded_messages (decode only):             {n_messages / baseline:,.0f} msg/s ({baseline:.3f} s)")
    print(f"ratio (ingest rate / baseline rate): {baseline / ours:.2f}x")
    return {
        "messages": n_messages,
        "ours_msg_per_s": round(n_messages / ours),
        "baseline_msg_per_s": round(n_messages / baseline),
        "ratio": round(baseline / ours, 2),
        "load_avg": [round(x, 2) for x in os.getloadavg()],
    }


if __name__ == "__main__":
    main()
