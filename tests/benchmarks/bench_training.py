"""Benchmark: the batched Baum–Welch vs hmmlearn's ``fit`` on the same windows, from the same model.

Run by hand: ``python tests/benchmarks/bench_training.py [--windows 600] [--states 2,5,7] [--iterations 30]``.
Both sides run the same number of EM iterations (no early stop) from the same k-means initial
model on the same windows (smooth random walks, 25 ticks, 3 features), with one BLAS thread each
(threadpoolctl; hmmlearn's many tiny LAPACK calls are slower with more). The figure of merit is
the ratio of the two times, measured in the same run; the largest relative difference of the
log-likelihood histories shows that both computed the same fit.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from pipeline.models import baum_welch  # noqa: E402
from pipeline.models.hmm import kmeans_initial_params, to_hmmlearn  # noqa: E402

FLOOR = 1e-4


def make_windows(n_windows: int, length: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    walk = np.cumsum(rng.normal(size=(n_windows, length, 3)), axis=1) * 0.3
    return walk + rng.normal(scale=2.0, size=(n_windows, 1, 3))


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--windows", type=int, default=600, help="training windows (a large grid cell has ~600)")
    parser.add_argument("--length", type=int, default=25)
    parser.add_argument("--states", default="2,5,7")
    parser.add_argument("--iterations", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    sequences = make_windows(args.windows, args.length, args.seed)
    rows = []
    for n_states in (int(s) for s in args.states.split(",")):
        initial, _, _ = kmeans_initial_params(sequences, n_states, np.random.default_rng(n_states), FLOOR)
        prior = FLOOR * np.broadcast_to(np.eye(3), (n_states, 3, 3))
        model = to_hmmlearn(initial, n_iter=args.iterations, tol=-np.inf, covars_prior=np.array(prior), params="stmc")
        with threadpool_limits(limits=1, user_api="blas"):
            start = time.perf_counter()
            model.fit(sequences.reshape(-1, 3), np.full(args.windows, args.length))
            hmmlearn_s = time.perf_counter() - start
            batched_s = float("inf")
            for _ in range(3):  # best of 3 (the hmmlearn side runs once: it is ~100x longer)
                start = time.perf_counter()
                result = baum_welch.fit(sequences, initial, n_iter=args.iterations, tol=-np.inf, covars_prior=prior)
                batched_s = min(batched_s, time.perf_counter() - start)
        reference = np.array(model.monitor_.history)
        rows.append(
            {
                "states": n_states,
                "hmmlearn_s": round(hmmlearn_s, 4),
                "batched_s": round(batched_s, 4),
                "ratio": round(hmmlearn_s / batched_s, 1),
                "max_rel_ll_difference": float(np.max(np.abs(np.array(result.history) - reference) / np.abs(reference))),
            }
        )
    summary = {
        "windows": args.windows,
        "iterations": args.iterations,
        "rows": rows,
        "ratio_min": min(r["ratio"] for r in rows),
        "blas_threads": 1,
        "load_avg_1min": [load_before, os.getloadavg()[0]],
    }
    print(json.dumps(summary, indent=2))
    return summary


if __name__ == "__main__":
    main()
