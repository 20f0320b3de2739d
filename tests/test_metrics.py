"""Metric definitions on hand-made decision/intent sequences, and the Welch tests."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest
from scipy import stats

from pipeline.metrics import count_switches, detection_latencies, trial_metrics
from pipeline.stats import pairwise_welch, summarize, welch

R, T, S = "rotation", "translation", "rest"


def test_switches_error_and_accuracy_inside_the_run():
    intent = [S, S] + [T] * 10 + [S, S]
    decided = [R, R] + [R, R, T, T, T, R, T, T, T, T] + [R, R]
    m = trial_metrics(np.array(decided), np.array(intent))
    # Run = ticks 2..11 (10 ticks = 0.4 s); wrong at 2, 3, 7; switches R→T, T→R, R→T inside the run.
    assert m.run_time_s == pytest.approx(0.40)
    assert m.error_s == pytest.approx(0.12)
    assert m.accuracy == pytest.approx(1 - 0.12 / 0.40)
    assert m.n_switches == 3
    assert count_switches(np.array(decided)) == 4  # the one after the run is not counted


def test_combined_task_ideal_has_one_switch_and_full_accuracy():
    intent = np.array([T] * 20 + [R] * 20)
    m = trial_metrics(intent.copy(), intent)
    assert (m.n_switches, m.error_s, m.accuracy) == (1, 0.0, 1.0)
    assert m.latencies_s == (0.0, 0.0)


def test_latency_needs_the_decision_to_hold_for_0_2_s():
    intent = np.array([S] * 3 + [T] * 15 + [R] * 15)
    decided = np.array([R] * 3 + [R, R, T, T, R] + [T] * 10 + [T, T, T, R, R, R, T, R, R, R, R, R, R, R, R])
    lat = detection_latencies(decided, intent)
    # Onset at tick 3: T at 5–6 does not hold 5 ticks; T from tick 8 holds → 5 ticks = 0.20 s.
    # Change to R at tick 18: R at 21–23 then T at 24; R from 25 holds → 7 ticks = 0.28 s.
    assert lat == pytest.approx([0.20, 0.28])


def test_latency_is_nan_when_never_detected():
    intent = np.array([R] * 10)
    assert np.isnan(detection_latencies(np.array([T] * 10), intent)[0])


def test_no_motion_gives_nan_accuracy():
    m = trial_metrics(np.array([R] * 5), np.array([S] * 5))
    assert m.run_time_s == 0 and np.isnan(m.accuracy)


def test_welch_matches_scipy_and_handles_constant_samples():
    a, b = np.array([0.9, 0.8, 0.95, 0.85]), np.array([0.7, 0.75, 0.6, 0.8, 0.65])
    t, p = welch(a, b)
    ref = stats.ttest_ind(a, b, equal_var=False)
    assert (t, p) == pytest.approx((ref.statistic, ref.pvalue))
    assert np.isnan(welch(np.zeros(4), np.zeros(4))[1])
    assert welch(np.zeros(4), np.full(4, 2.0))[1] == 0.0


def test_pairwise_and_summary_tables():
    metrics = pl.DataFrame({
        "method": ["A"] * 4 + ["B"] * 4,
        "task": ["ROTATION", "ROTATION", "TRANSLATION", "TRANSLATION"] * 2,
        "accuracy": [0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.35],
    })
    summary = summarize(metrics, "accuracy")
    overall_a = summary.filter((pl.col("method") == "A") & (pl.col("task") == "Overall"))
    assert overall_a["mean"][0] == pytest.approx(0.75) and overall_a["sd"][0] == pytest.approx(np.std([0.9, 0.8, 0.7, 0.6], ddof=1))
    tests = pairwise_welch(metrics, "accuracy", ["A", "B"])
    assert tests.height == 3 and set(tests["task"]) == {"ROTATION", "TRANSLATION", "Overall"}
    overall = tests.filter(pl.col("task") == "Overall")
    assert overall["p"][0] == pytest.approx(stats.ttest_ind([0.9, 0.8, 0.7, 0.6], [0.5, 0.4, 0.3, 0.35], equal_var=False).pvalue)
    assert overall["significant"][0]
