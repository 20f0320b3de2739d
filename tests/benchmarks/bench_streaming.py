"""Benchmark: per-tick cost of a 4HMMs ``step`` (the robot-side decision) over a long stream.

Run from the repository root::

    python tests/benchmarks/bench_streaming.py [--ticks 10000] [--states 5] [--window 25] [--pin]

Four Gaussian HMMs (full covariance, features ty tz fx) are trained with
``pipeline.models.hmm.train_hmm`` on synthetic pushes, one per (robot mode, intent), and a
``FourHMMs`` recognizer (warm-up ``zeros``, as the workflow's config) steps through a stream of
``--ticks`` calibrated samples in which the person alternates rotation and translation pushes.
Every ``step`` is timed on its own (``perf_counter_ns``, garbage collector left on); the median,
p99 and max are printed in microseconds. Target: p99 <= 100 µs. On a shared machine
the p99 is mostly what other processes do to the loop (preemption, caches evicted): a busy loop
as long as a median step is timed the same way as a reference for that tail.

Baseline, measured in the same run on the same models and stream: per tick, hmmlearn's
``score()`` of the latest window (zero-filled before L ticks) under the four models (two
pairs), i.e. the work of a step done the straightforward way, over the first
``--baseline-ticks`` ticks. Both sides run with one BLAS thread (``threadpool_limits(1,
"blas")``); the step calls no BLAS. Afterwards the step's decisions are compared with the
batch face's (``FourHMMs.batch``, the batched scorer) on the whole stream.

``main()`` returns the headline numbers as a dict (``ratio``: baseline median over step median).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from pipeline.models.hmm import HmmTrainingConfig, to_hmmlearn, train_hmm  # noqa: E402
from pipeline.models.model_file import HmmModel  # noqa: E402
from pipeline.recognize.recognizers import FourHMMs  # noqa: E402

TARGET_P99_US = 100.0
AXES = ("fx", "fy", "fz", "tx", "ty", "tz")
FEATURES = ("ty", "tz", "fx")
R, T = "rotation", "translation"
# Typical (ty, tz, fx) of each (robot mode, intent).
CENTRES = {(R, R): (2.0, -1.0, 0.5), (R, T): (0.3, 0.2, 3.0), (T, R): (1.6, -0.6, 1.0), (T, T): (0.1, 0.4, 3.5)}


def pushes(rng: np.random.Generator, centre: np.ndarray, n: int, length: int) -> np.ndarray:
    """``n`` windows of ``length`` ticks wandering (AR(1)) around an intent's typical features."""
    x, dev = np.empty((n, length, 3)), rng.normal(size=(n, 3))
    for t in range(length):
        dev = 0.8 * dev + rng.normal(scale=0.6, size=(n, 3))
        x[:, t] = centre + dev
    return x


def trained_pairs(n_states: int, window: int, seed: int) -> dict[str, tuple[HmmModel, HmmModel]]:
    rng = np.random.default_rng(seed)
    config = HmmTrainingConfig(n_iter=50, n_restarts=1, seed=seed)
    pairs = {}
    for mode in (R, T):
        pair = []
        for intent in (R, T):
            trained = train_hmm(pushes(rng, np.array(CENTRES[mode, intent]), 60, window), n_states, config)
            pair.append(HmmModel(trained.params, FEATURES, window, intent, (mode,), "4HMMs", trained.record))
        pairs[mode] = tuple(pair)
    return pairs


def stream(rng: np.random.Generator, n_ticks: int) -> np.ndarray:
    """Calibrated samples (fx fy fz tx ty tz): stretches of 40-200 ticks of one intent at a time."""
    x = rng.normal(scale=0.5, size=(n_ticks, len(AXES)))
    columns = [AXES.index(f) for f in FEATURES]
    t, intent = 0, R
    while t < n_ticks:
        length = int(rng.integers(40, 200))
        x[t : t + length, columns] = pushes(rng, np.array(CENTRES[R, intent]), 1, length)[0][: n_ticks - t]
        t, intent = t + length, T if intent == R else R
    return x


def percentiles_us(times_ns: np.ndarray) -> tuple[float, float, float]:
    return (float(np.median(times_ns) / 1e3), float(np.percentile(times_ns, 99) / 1e3), float(times_ns.max() / 1e3))


def _busy(n: int) -> int:
    total = 0
    for i in range(n):
        total += i
    return total


def _busy_ns(n: int) -> float:
    start = time.perf_counter_ns()
    _busy(n)
    return float(time.perf_counter_ns() - start)


def load_average() -> float | None:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else None


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=10_000, help="stream length (25 Hz ticks)")
    parser.add_argument("--states", type=int, default=5, help="states of each of the four models (Table 12 uses 2-5)")
    parser.add_argument("--window", type=int, default=25)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--baseline-ticks", type=int, default=1000, help="ticks the hmmlearn baseline is timed over")
    parser.add_argument("--pin", action="store_true", help="pin the process to one core")
    args = parser.parse_args(argv)
    if args.pin and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    load_before = load_average()

    pairs = trained_pairs(args.states, args.window, args.seed)
    samples = stream(np.random.default_rng(args.seed + 1), args.ticks)
    four = FourHMMs(pairs, warmup="zeros")
    step = four.step
    clock = time.perf_counter_ns

    with threadpool_limits(limits=1, user_api="blas"):
        for sample in samples[:500]:  # warm caches and code paths
            step(sample)
        four.reset()
        step_ns = np.empty(args.ticks, dtype=np.int64)
        decisions = []
        for i, sample in enumerate(samples):
            start = clock()
            decision = step(sample)
            step_ns[i] = clock() - start
            decisions.append(decision)

        # Baseline: hmmlearn score() of the latest window under the four models, per tick.
        models = [to_hmmlearn(m.params) for mode in (R, T) for m in pairs[mode]]
        columns = [AXES.index(f) for f in FEATURES]
        n_base = min(args.baseline_ticks, args.ticks)
        padded = np.concatenate([np.zeros((args.window - 1, len(FEATURES))), samples[:n_base, columns]])
        base_ns = np.empty(n_base, dtype=np.int64)
        for t in range(n_base):
            start = clock()
            window = padded[t : t + args.window]
            for model in models:
                model.score(window)
            base_ns[t] = clock() - start

        # The machine's own tail: a busy loop as long as a median step, timed the same way.
        spin = max(1, int(np.median(step_ns) / max(1.0, _busy_ns(20_000) / 20_000)))
        busy_ns = np.empty(args.ticks, dtype=np.int64)
        for i in range(args.ticks):
            start = clock()
            _busy(spin)
            busy_ns[i] = clock() - start

    median_us, p99_us, max_us = percentiles_us(step_ns)
    busy_median_us, busy_p99_us, _ = percentiles_us(busy_ns)
    base_median_us, base_p99_us, base_max_us = percentiles_us(base_ns)
    load_after = load_average()

    # Same decisions as the batch face (imports polars, after the timing).
    import polars as pl

    batch = four.batch(pl.DataFrame({a: samples[:, i] for i, a in enumerate(AXES)}))
    decided = [d.decided for d in decisions]
    same = batch["predicted"].to_list() == decided
    ll = np.array([(d.ll_rotation, d.ll_translation) for d in decisions])
    ll_batch = batch.select("ll_rotation", "ll_translation").to_numpy()
    ll_rel = float(np.max(np.abs(ll - ll_batch) / np.maximum(np.abs(ll_batch), 1e-300)))
    switches = sum(a != b for a, b in zip(decided, decided[1:]))

    print(f"4HMMs: four models of {args.states} states, features {' '.join(FEATURES)}, window L={args.window}, warm-up zeros")
    print(
        f"stream: {args.ticks} ticks, {switches} decision switches; BLAS pinned to 1 thread for both sides"
        + ("; process pinned to one core" if args.pin else "")
    )
    print(
        f"4HMMs step:            median {median_us:8.1f} us   p99 {p99_us:8.1f} us   max {max_us:9.1f} us"
        f"   (target p99 <= {TARGET_P99_US:.0f} us)"
    )
    print(
        f"hmmlearn, 4 x score(): median {base_median_us:8.1f} us   p99 {base_p99_us:8.1f} us   max {base_max_us:9.1f} us   ({n_base} ticks)"
    )
    print(
        f"busy loop (reference): median {busy_median_us:8.1f} us   p99 {busy_p99_us:8.1f} us"
        "   (pure Python, no memory traffic: the tail this machine adds right now)"
    )
    print(f"ratio (baseline/step): median {base_median_us / median_us:8.1f} x  p99 {base_p99_us / p99_us:8.1f} x")
    print(f"decisions equal to the batch face: {same} ({args.ticks} ticks); max relative LL difference {ll_rel:.1e}")
    print(f"load average (1 min):  {load_before} before, {load_after} after ({os.cpu_count()} CPUs)")
    return {
        "median_us": median_us,
        "p99_us": p99_us,
        "max_us": max_us,
        "baseline_median_us": base_median_us,
        "baseline_p99_us": base_p99_us,
        "ratio": base_median_us / median_us,  # per-tick cost, baseline over step (medians)
        "ratio_median": base_median_us / median_us,
        "ratio_p99": base_p99_us / p99_us,
        "busy_loop_p99_us": busy_p99_us,
        "decisions_equal_batch": same,
        "max_relative_ll_difference": ll_rel,
        "switches": switches,
        "load_avg_1min": (load_before, load_after),
    }


if __name__ == "__main__":
    main()
