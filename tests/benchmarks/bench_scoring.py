"""Benchmark: batched sliding-window scorer vs a loop of hmmlearn ``score()`` on the same windows.

Run from the repository root::

    python tests/benchmarks/bench_scoring.py [--ticks 20000] [--states 5] [--window 25]

Prints windows per second of both, their ratio (measured in the same run, same model, same
windows) and the largest absolute difference of the log-likelihoods, plus the cost of one
streaming push. The target of issue 4 is a ratio of at least 300.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from hmmlearn.hmm import GaussianHMM
from threadpoolctl import threadpool_limits

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from pipeline.model_file import HmmParams  # noqa: E402
from pipeline.scoring import StreamingScorer, score_windows  # noqa: E402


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=20000, help="stream length (25 Hz ticks)")
    parser.add_argument("--states", type=int, default=5)
    parser.add_argument("--features", type=int, default=3)
    parser.add_argument("--window", type=int, default=25)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--loop-windows", type=int, default=5000, help="windows the hmmlearn loop scores (its rate is per window)")
    args = parser.parse_args()

    params, model = make_model(args.states, args.features, args.seed)
    stream, _ = model.sample(args.ticks, random_state=args.seed)
    n_windows = args.ticks - args.window + 1

    batched_s = best_of(5, lambda: score_windows(params, stream, args.window))
    batched = score_windows(params, stream, args.window)

    n_loop = min(n_windows, args.loop_windows)
    reference = np.empty(n_loop)

    def loop() -> None:
        for start in range(n_loop):
            reference[start] = model.score(stream[start : start + args.window])

    # hmmlearn makes many tiny LAPACK calls; a multi-threaded OpenBLAS slows each one down a
    # lot on a busy machine, so the fair baseline is hmmlearn with one BLAS thread (its best).
    with threadpool_limits(limits=1, user_api="blas"):
        loop_s = best_of(1, loop)
    loop_default_s = best_of(1, loop)

    scorer = StreamingScorer(params, args.window)
    pushes = min(args.ticks, 2000)
    push_s = best_of(1, lambda: [scorer.push(tick) for tick in stream[:pushes]])

    batched_rate, loop_rate = n_windows / batched_s, n_loop / loop_s
    print(f"model: {args.states} states, {args.features} features, full covariance; window L={args.window}")
    print(f"windows scored: {n_windows} (stream of {args.ticks} ticks)")
    print(f"hmmlearn score() loop: {loop_rate:12.0f} windows/s ({n_loop} windows in {loop_s:.3f} s, 1 BLAS thread)")
    print(f"  same, default BLAS:  {n_loop / loop_default_s:12.0f} windows/s ({loop_default_s:.3f} s)")
    print(f"batched scorer:        {batched_rate:12.0f} windows/s ({batched_s * 1e3:.1f} ms, best of 5)")
    print(f"ratio:                 {batched_rate / loop_rate:12.1f} x (vs 1-thread hmmlearn)")
    difference = np.max(np.abs(batched[:n_loop] - reference))
    print(f"max |LL difference|:   {difference:.3e} over {n_loop} windows (max |LL| {np.max(np.abs(reference)):.1f})")
    print(f"streaming push:        {push_s / pushes * 1e6:12.1f} us per tick")


if __name__ == "__main__":
    main()
