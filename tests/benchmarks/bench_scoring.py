"""Benchmark: batched sliding-window scorer vs a loop of hmmlearn ``score()`` on the same windows.

Run from the repository root::

    python tests/benchmarks/bench_scoring.py [--ticks 20000] [--states 5] [--window 25] [--rounds 3]

Both sides run with one BLAS thread (``threadpool_limits(1, "blas")`` around each): hmmlearn
makes many tiny LAPACK calls, which a multi-threaded OpenBLAS slows down a lot on a busy
machine, so one thread is its best; the batched scorer calls no BLAS on its hot path. The two
are measured in alternating rounds (same model, same windows, same process), each side's best
time over the rounds is kept, and the ratio of the best rates is the figure of merit; the
lowest per-round ratio is printed too. Target: a ratio of at least 500.
Also prints the largest absolute difference of the log-likelihoods and the cost of one
streaming push. ``main()`` returns the headline numbers as a dict.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
from hmmlearn.hmm import GaussianHMM
from threadpoolctl import threadpool_limits

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from pipeline.models.model_file import HmmParams  # noqa: E402
from pipeline.models.scoring import StreamingScorer, score_windows  # noqa: E402

TARGET_RATIO = 500.0


def make_model(n_states: int, n_features: int, seed: int) -> tuple[HmmParams, GaussianHMM]:
    rng = np.random.default_rng(seed)
    factors = rng.normal(size=(n_states, n_features, n_features))
    params = HmmParams(
        rng.dirichlet(np.ones(n_states)),
        rng.dirichlet(np.ones(n_states), size=n_states),
        rng.normal(scale=2.0, size=(n_states, n_features)),
        factors @ factors.transpose(0, 2, 1) + 0.1 * np.eye(n_features),
    )
    model = GaussianHMM(n_components=n_states, covariance_type="full")
    model.n_features = n_features
    model.startprob_, model.transmat_ = np.array(params.startprob), np.array(params.transmat)
    model.means_, model.covars_ = np.array(params.means), np.array(params.covars)
    return params, model


def best_of(repeats: int, run) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return min(times)


def load_average() -> float | None:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else None


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=20000, help="stream length (25 Hz ticks)")
    parser.add_argument("--states", type=int, default=5)
    parser.add_argument("--features", type=int, default=3)
    parser.add_argument("--window", type=int, default=25)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds of both measurements")
    parser.add_argument(
        "--loop-windows", type=int, default=2000, help="windows the hmmlearn loop scores per round (its rate is per window)"
    )
    args = parser.parse_args(argv)
    load_before = load_average()

    params, model = make_model(args.states, args.features, args.seed)
    stream, _ = model.sample(args.ticks, random_state=args.seed)
    n_windows = args.ticks - args.window + 1
    n_loop = min(n_windows, args.loop_windows)
    reference = np.empty(n_loop)

    def loop() -> None:
        for start in range(n_loop):
            reference[start] = model.score(stream[start : start + args.window])

    batched_times, loop_times = [], []
    with threadpool_limits(limits=1, user_api="blas"):
        batched = score_windows(params, stream, args.window)  # warm-up (and the numbers compared)
        for _ in range(args.rounds):
            batched_times.append(best_of(5, lambda: score_windows(params, stream, args.window)))
            loop_times.append(best_of(1, loop))
        scorer = StreamingScorer(params, args.window)
        pushes = min(args.ticks, 5000)
        push_times = []
        for tick in stream[:pushes]:
            start = time.perf_counter_ns()
            scorer.push(tick)
            push_times.append(time.perf_counter_ns() - start)

    batched_rate, loop_rate = n_windows / min(batched_times), n_loop / min(loop_times)
    ratio = batched_rate / loop_rate
    round_ratios = [(n_windows / b) / (n_loop / lo) for b, lo in zip(batched_times, loop_times)]
    difference = float(np.max(np.abs(batched[:n_loop] - reference)))
    push_us = float(np.median(push_times) / 1e3)
    load_after = load_average()

    print(f"model: {args.states} states, {args.features} features, full covariance; window L={args.window}")
    print(f"windows scored: {n_windows} (stream of {args.ticks} ticks); BLAS pinned to 1 thread for both sides")
    print(f"hmmlearn score() loop: {loop_rate:12.0f} windows/s ({n_loop} windows in {min(loop_times):.3f} s, best of {args.rounds} rounds)")
    print(f"batched scorer:        {batched_rate:12.0f} windows/s ({min(batched_times) * 1e3:.1f} ms, best of {5 * args.rounds})")
    print(
        f"ratio:                 {ratio:12.1f} x (target >= {TARGET_RATIO:.0f}; per round: {', '.join(f'{r:.0f}' for r in round_ratios)})"
    )
    print(f"max |LL difference|:   {difference:.3e} over {n_loop} windows (max |LL| {np.max(np.abs(reference)):.1f})")
    print(f"streaming push:        {push_us:12.1f} us per tick (median of {pushes}, one model)")
    print(f"load average (1 min):  {load_before} before, {load_after} after ({os.cpu_count()} CPUs)")
    return {
        "ratio": ratio,
        "min_round_ratio": min(round_ratios),
        "batched_windows_per_s": batched_rate,
        "hmmlearn_windows_per_s": loop_rate,
        "max_abs_ll_difference": difference,
        "push_median_us": push_us,
        "load_avg_1min": (load_before, load_after),
    }


if __name__ == "__main__":
    main()
