"""Holm's correction, the paired tests and the completed-trials filter, on hand-made cases."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest
from scipy import stats as sps

from pipeline.evaluation.stats import completed_only, holm, paired, pairwise_tests, welch


def test_holm_against_a_hand_computation():
    # sorted: 0.005 ×4 = 0.02; 0.01 ×3 = 0.03; 0.03 ×2 = 0.06; 0.04 ×1 = 0.04 → kept at 0.06 (monotone)
    p = [0.01, 0.04, 0.03, 0.005]
    assert holm(p) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    # capped at 1; NaN stays NaN and does not count in m (m = 2 here)
    adjusted = holm([0.01, float("nan"), 0.7])
    assert adjusted[0] == pytest.approx(0.02) and np.isnan(adjusted[1]) and adjusted[2] == pytest.approx(0.7)
    assert holm([0.6, 0.6]) == pytest.approx([1.0, 1.0])
    assert holm([]).shape == (0,)


def test_paired_tests_match_scipy_and_drop_non_finite_pairs():
    a = np.array([0.9, 0.8, 0.95, 0.85, 0.7, np.nan])
    b = np.array([0.8, 0.75, 0.9, 0.7, 0.72, 0.5])
    n, t, p_t, w, p_w = paired(a, b)
    ref_t, ref_w = sps.ttest_rel(a[:5], b[:5]), sps.wilcoxon(a[:5], b[:5])
    assert n == 5
    assert (t, p_t) == pytest.approx((ref_t.statistic, ref_t.pvalue))
    assert (w, p_w) == pytest.approx((ref_w.statistic, ref_w.pvalue))
    # no difference at all: nothing to test; a constant non-zero difference is certain
    assert np.isnan(paired(np.ones(4), np.ones(4))[2])
    n, t, p_t, _, _ = paired(np.full(4, 2.0), np.ones(4))
    assert n == 4 and t == np.inf and p_t == 0.0
    with pytest.raises(ValueError, match="same length"):
        paired(np.ones(3), np.ones(4))


def _metrics(values_a, values_b, trials_a=None, trials_b=None, task="ROTATION", ended_b=None):
    trials_a = trials_a or [f"r{i}" for i in range(len(values_a))]
    trials_b = trials_b or [f"r{i}" for i in range(len(values_b))]
    frame = pl.DataFrame(
        {
            "method": ["A"] * len(values_a) + ["B"] * len(values_b),
            "task": [task] * (len(values_a) + len(values_b)),
            "trial_id": trials_a + trials_b,
            "accuracy": [float(v) for v in (*values_a, *values_b)],
        }
    )
    if ended_b is not None:
        frame = frame.with_columns(pl.Series("ended", ["completed"] * len(values_a) + list(ended_b)))
    return frame


def test_paired_test_sees_a_consistent_difference_that_welch_misses():
    # Trials vary a lot between people; B is better than A by about 0.02 for every one of them.
    base = np.array([0.40, 0.55, 0.62, 0.70, 0.81, 0.90])
    offsets = np.array([0.020, 0.018, 0.022, 0.019, 0.021, 0.020])
    tests = pairwise_tests(_metrics(base, base + offsets), "accuracy", ["A", "B"])
    row = tests.filter(pl.col("task") == "ROTATION").row(0, named=True)
    assert row["n_pairs"] == 6 and row["p"] > 0.5 and row["p_paired"] < 1e-6
    assert row["p_paired"] == pytest.approx(sps.ttest_rel(base, base + offsets).pvalue)
    assert row["p_wilcoxon"] == pytest.approx(sps.wilcoxon(base, base + offsets).pvalue)


def test_pairs_are_the_trial_ids_present_for_both_methods():
    tests = pairwise_tests(_metrics([0.9, 0.8, 0.7, 0.6], [0.5, 0.45, 0.4], trials_b=["r1", "r2", "r3"]), "accuracy", ["A", "B"])
    row = tests.filter(pl.col("task") == "ROTATION").row(0, named=True)
    assert (row["n_a"], row["n_b"], row["n_pairs"]) == (4, 3, 3)
    assert row["p_paired"] == pytest.approx(sps.ttest_rel([0.8, 0.7, 0.6], [0.5, 0.45, 0.4]).pvalue)


def test_significance_is_read_from_the_holm_corrected_welch_p():
    # Two groups: one raw p of about 0.03, the other ~0.5; with the Overall group, the family holds 3 tests.
    rot = _metrics([0.80, 0.82, 0.85, 0.79, 0.84], [0.84, 0.86, 0.88, 0.83, 0.90])
    tra = _metrics([0.5, 0.6, 0.7], [0.52, 0.58, 0.71], task="TRANSLATION", trials_a=["t0", "t1", "t2"], trials_b=["t0", "t1", "t2"])
    tests = pairwise_tests(pl.concat([rot, tra]), "accuracy", ["A", "B"])
    row = tests.filter(pl.col("task") == "ROTATION").row(0, named=True)
    raw = welch([0.80, 0.82, 0.85, 0.79, 0.84], [0.84, 0.86, 0.88, 0.83, 0.90])[1]
    assert row["p"] == pytest.approx(raw) and 0.01 < raw < 0.05
    assert row["p_holm"] > 0.05 and not row["significant"]  # the old "p < 0.05" said yes
    assert set(tests["family_size"]) == {3}
    assert list(tests["p_holm"]) == pytest.approx(list(holm(tests["p"].to_list())))


def test_abandoned_trials_are_not_tested():
    # B's trials were all abandoned with 0 switches-like values: tested on completed trials there is nothing.
    metrics = _metrics([0.7, 0.8, 0.9], [0.0, 0.0, 0.0], ended_b=["abandoned"] * 3)
    assert completed_only(metrics).filter(pl.col("method") == "B").height == 0
    row = pairwise_tests(completed_only(metrics), "accuracy", ["A", "B"]).row(0, named=True)
    assert row["n_b"] == 0 and np.isnan(row["p"]) and not row["significant"] and np.isnan(row["mean_b"])
    # without an ended column every trial counts (real data)
    assert completed_only(metrics.drop("ended")).height == 6
