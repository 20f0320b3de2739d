"""Metric definitions on hand-made decision/intent sequences, and the Welch tests."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest
from scipy import stats

from pipeline.evaluation.metrics import change_latencies, count_switches, detection_latencies, trial_ending, trial_metrics
from pipeline.evaluation.stats import pairwise_tests, summarize, welch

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


def test_unlabelled_ticks_of_a_recording_are_not_scored():
    """A recorded trial whose annotation covers only its middle: 'unknown' before and after reads as rest."""
    U = "unknown"
    intent = np.array([U] * 5 + [T] * 10 + [R] * 10 + [U] * 5)
    decided = np.array([R] * 5 + [T] * 10 + [R] * 10 + [T] * 5)
    m = trial_metrics(decided, intent)
    assert m.run_time_s == pytest.approx(20 * 0.04) and m.error_s == 0.0 and m.accuracy == 1.0
    assert m.n_switches == 1 and len(m.changes) == 2
    same = trial_metrics(decided, np.where(intent == U, S, intent))
    assert (m.run_time_s, m.error_s, m.n_switches) == (same.run_time_s, same.error_s, same.n_switches)


def test_combined_task_ideal_has_one_switch_and_full_accuracy():
    intent = np.array([S] * 3 + [T] * 20 + [R] * 20)
    decided = np.array([R] * 3 + [T] * 20 + [R] * 20)
    m = trial_metrics(decided, intent)
    assert (m.n_switches, m.error_s, m.accuracy) == (1, 0.0, 1.0)
    assert m.latencies_s == (0.0, 0.0) and m.n_no_change_needed == 0


def test_onset_already_decided_needs_no_change_and_has_no_latency():
    # A ROTATION trial: the recognizer says rotation from its initial decision all along. The old
    # metric reported a latency of 0.00 s for the onset; no decision had to change.
    intent = np.array([S] * 5 + [R] * 20 + [S] * 5)
    decided = np.array([R] * 30)
    assert detection_latencies(decided, intent) == []
    m = trial_metrics(decided, intent)
    assert m.latencies_s == () and m.n_no_change_needed == 1
    (change,) = m.changes
    assert (change.tick, change.intent, change.change_needed) == (5, R, False) and np.isnan(change.latency_s)


def test_change_needed_is_judged_on_the_decision_before_the_change():
    # COMBINED: the decision turns to rotation one tick before the intent does (no change needed
    # then), and is translation at onset (needed: detected after 3 ticks).
    intent = np.array([S] * 2 + [T] * 10 + [R] * 10)
    decided = np.array([R] * 5 + [T] * 6 + [R] * 11)
    changes = change_latencies(decided, intent)
    assert [(c.tick, c.intent, c.change_needed) for c in changes] == [(2, T, True), (12, R, False)]
    assert changes[0].latency_s == pytest.approx(0.12)
    assert detection_latencies(decided, intent) == pytest.approx([0.12])
    # at a recording's first tick there is no tick before: that tick's own decision is in force
    assert not change_latencies(np.array([T] * 4), np.array([T] * 4))[0].change_needed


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


def test_trial_ending_from_the_end_reason():
    intent = np.array([S] * 3 + [T] * 5 + [S] * 4)
    t_s = 10.0 + np.arange(12) * 0.04
    assert trial_ending("path_done", intent, t_s)[0] == "completed"
    assert trial_ending(None, intent, t_s)[0] == "completed"  # real data: no end reason
    ended, at = trial_ending("patience", intent, t_s)
    # the intent turns to rest at tick 8 (last non-rest tick 7 + one tick)
    assert ended == "abandoned" and at == pytest.approx(10.0 + 8 * 0.04)
    assert np.isnan(trial_ending("path_done", intent, t_s)[1])
    # several attempts: the first given up is the second stretch of motion
    intent2 = np.array([S] * 2 + [R] * 3 + [S] * 2 + [R] * 4 + [S] * 2)
    ended, at = trial_ending("path_done,patience", intent2, np.arange(13) * 0.04)
    assert ended == "abandoned" and at == pytest.approx(11 * 0.04)


def test_a_trial_the_cap_stopped_is_timed_out_not_completed():
    # The simulator writes an end reason per attempt that ended; the cap stops the recording mid-attempt,
    # so the stopped attempt has none: fewer reasons than planned attempts.
    intent = np.array([S] * 3 + [R] * 9)  # still moving at the recording's last tick
    t_s = 5.0 + np.arange(12) * 0.04
    for reasons, n_attempts in (("", 1), ("", None), ("path_done", 2), ("path_done,path_done", 3), ([], 1)):
        ended, at = trial_ending(reasons, intent, t_s, n_attempts)
        assert ended == "timed_out", (reasons, n_attempts)
        assert at == pytest.approx(5.0 + 12 * 0.04)  # the recording's end: its last tick + one tick
    assert trial_ending("path_done,path_done", intent, t_s, 2) == ("completed", pytest.approx(float("nan"), nan_ok=True))
    # a give-up before the cap is what stopped the trial first
    assert trial_ending("patience", intent, t_s, 2)[0] == "abandoned"
    assert trial_ending(None, intent, t_s, 2)[0] == "completed"  # no end reasons known (real data)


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
    metrics = pl.DataFrame(
        {
            "method": ["A"] * 4 + ["B"] * 4,
            "task": ["ROTATION", "ROTATION", "TRANSLATION", "TRANSLATION"] * 2,
            "accuracy": [0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.35],
        }
    )
    summary = summarize(metrics, "accuracy")
    overall_a = summary.filter((pl.col("method") == "A") & (pl.col("task") == "Overall"))
    assert overall_a["mean"][0] == pytest.approx(0.75) and overall_a["sd"][0] == pytest.approx(np.std([0.9, 0.8, 0.7, 0.6], ddof=1))
    metrics = metrics.with_columns(pl.Series("trial_id", ["r1", "r2", "t1", "t2"] * 2))
    tests = pairwise_tests(metrics, "accuracy", ["A", "B"])
    assert tests.height == 3 and set(tests["task"]) == {"ROTATION", "TRANSLATION", "Overall"}
    overall = tests.filter(pl.col("task") == "Overall")
    assert overall["p"][0] == pytest.approx(stats.ttest_ind([0.9, 0.8, 0.7, 0.6], [0.5, 0.4, 0.3, 0.35], equal_var=False).pvalue)
    assert overall["significant"][0]
