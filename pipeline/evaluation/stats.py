"""Summaries and tests between methods (thesis chapter 4, Tables 19, 20, 22; Figs. 33–35).

- :func:`summarize`: mean and sample sd per method and group (task), plus "Overall", which
  pools every group's trials (for the closed loop: the three tasks).
- :func:`pairwise_tests`: for every pair of methods, per group and overall, Welch's t-test
  (unpaired, as the thesis), and — because the trials are paired across methods by
  ``trial_id`` (the same simulated person faces every method) — a paired t-test and a Wilcoxon
  signed-rank test on the trial ids present for both methods; then Holm's correction of each
  test's p-values within a family (:func:`holm`; by default one family per metric).
- :func:`completed_only`: the trials that ended as planned (``ended == "completed"``); tables,
  tests and figures rank methods on these.
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Sequence

import numpy as np
import polars as pl

OVERALL = "Overall"
COMPLETED = "completed"  # pipeline.evaluation.metrics.COMPLETED (kept here so figures need not import metrics)
# Test → (its raw p column, its Holm-corrected p column)
P_COLUMNS = {"welch": ("p", "p_holm"), "paired_t": ("p_paired", "p_paired_holm"), "wilcoxon": ("p_wilcoxon", "p_wilcoxon_holm")}


def completed_only(metrics: pl.DataFrame) -> pl.DataFrame:
    """Rows whose ``ended`` is ``completed``; all rows when there is no ``ended`` column (no end reasons known)."""
    return metrics.filter(pl.col("ended") == COMPLETED) if "ended" in metrics.columns else metrics


def summarize(metrics: pl.DataFrame, value: str, group: str = "task") -> pl.DataFrame:
    """Mean and sample sd (ddof=1, as the thesis reports) of ``value`` per method and group, plus overall.

    Returns ``method, <group>, mean, sd, n``; the ``Overall`` rows pool every group's rows of the method.
    """
    per_group = metrics.group_by("method", group).agg(
        pl.col(value).mean().alias("mean"), pl.col(value).std(ddof=1).alias("sd"), pl.len().alias("n")
    )
    overall = metrics.group_by("method").agg(
        pl.lit(OVERALL).alias(group), pl.col(value).mean().alias("mean"), pl.col(value).std(ddof=1).alias("sd"), pl.len().alias("n")
    )
    return pl.concat([per_group, overall.select(per_group.columns)]).sort("method", group)


def welch(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Welch's t statistic and two-sided p (``scipy.stats.ttest_ind(equal_var=False)``) of the finite values.

    NaN when a sample has fewer than 2 values, or both are constant and equal (no variance to
    test); two constant samples with different values differ with certainty: t = ±inf, p = 0.
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if len(a) < 2 or len(b) < 2:
        return float("nan"), float("nan")
    if np.ptp(a) == 0 and np.ptp(b) == 0:
        return (float("nan"), float("nan")) if a[0] == b[0] else (float("inf") * np.sign(a[0] - b[0]), 0.0)
    from scipy import stats  # ~0.5 s to import: only the verbs that test pay it

    result = stats.ttest_ind(a, b, equal_var=False)
    return float(result.statistic), float(result.pvalue)


def paired(a: np.ndarray, b: np.ndarray) -> tuple[int, float, float, float, float]:
    """Paired tests of equal-length samples ``a[i]``, ``b[i]`` (the same trial under two methods).

    Pairs where either value is not finite are dropped. Returns ``(n_pairs, t, p_t, w, p_w)``:
    the paired t-test (``scipy.stats.ttest_rel``) and the Wilcoxon signed-rank test
    (``scipy.stats.wilcoxon`` with its defaults: zero differences dropped, exact p for small
    samples without ties, normal approximation otherwise), both two-sided. NaN when there are
    fewer than 2 pairs or every difference is 0; when all differences are equal and non-zero,
    the t-test reports t = ±inf, p = 0 (as :func:`welch` does for constant samples).
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape:
        raise ValueError(f"a and b must have the same length (got {a.shape}, {b.shape})")
    keep = np.isfinite(a) & np.isfinite(b)
    a, b = a[keep], b[keep]
    n = int(len(a))
    nan = float("nan")
    d = a - b
    if n < 2 or not np.any(d != 0):
        return n, nan, nan, nan, nan
    from scipy import stats

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy warns when it falls back to the normal approximation
        w = stats.wilcoxon(a, b)
        if np.ptp(d) == 0:
            t, p_t = float("inf") * np.sign(d[0]), 0.0
        else:
            result = stats.ttest_rel(a, b)
            t, p_t = float(result.statistic), float(result.pvalue)
    return n, t, p_t, float(w.statistic), float(w.pvalue)


def holm(p_values: Sequence[float]) -> np.ndarray:
    """Holm's step-down adjusted p-values of one family, in the input order.

    With the m finite p-values sorted ascending, p_(1) ≤ … ≤ p_(m), the adjusted value is
    max over j ≤ i of min(1, (m − j + 1) · p_(j)); rejecting where it is < α controls the
    family-wise error rate at α. NaN entries stay NaN and do not count in m. Ties keep their order.
    """
    p = np.asarray(p_values, dtype=float)
    adjusted = np.full(p.shape, np.nan)
    finite = np.flatnonzero(np.isfinite(p))
    m = len(finite)
    running = 0.0
    for rank, index in enumerate(finite[np.argsort(p[finite], kind="stable")]):
        running = max(running, min(1.0, (m - rank) * p[index]))
        adjusted[index] = running
    return adjusted


def pairwise_tests(metrics: pl.DataFrame, value: str, methods: Sequence[str], group: str = "task", alpha: float = 0.05) -> pl.DataFrame:
    """Welch, paired t and Wilcoxon tests of ``value`` for every pair of methods, per group and overall.

    ``metrics`` holds one row per (method, trial) with ``method, <group>, trial_id, <value>``
    (pass :func:`completed_only` rows to test completed trials only). The paired tests use the
    trial ids present for both methods. Holm's correction (:func:`holm`) runs over the rows
    returned here — one family: every pair × every group (Overall included) of this ``value`` —
    separately for each test. ``significant`` is Holm-corrected Welch p < ``alpha``.

    Returns
    -------
    polars.DataFrame
        ``metric, <group>, method_a, method_b, n_a, n_b, mean_a, mean_b, t, p, p_holm, n_pairs,
        t_paired, p_paired, p_paired_holm, w, p_wilcoxon, p_wilcoxon_holm, family_size, significant``
        (``family_size``: finite Welch p-values in the family).
    """
    rows = []
    groups = sorted(metrics[group].unique().to_list()) + [OVERALL]
    for g in groups:
        subset = metrics if g == OVERALL else metrics.filter(pl.col(group) == g)
        for a, b in itertools.combinations(methods, 2):
            rows_a = subset.filter(pl.col("method") == a).select("trial_id", value)
            rows_b = subset.filter(pl.col("method") == b).select("trial_id", value)
            xa, xb = rows_a[value].to_numpy().astype(float), rows_b[value].to_numpy().astype(float)
            t, p = welch(xa, xb)
            both = rows_a.join(rows_b, on="trial_id", suffix="_b").sort("trial_id")
            n_pairs, t_paired, p_paired, w, p_w = paired(both[value].to_numpy().astype(float), both[f"{value}_b"].to_numpy().astype(float))
            rows.append(
                {
                    "metric": value,
                    group: g,
                    "method_a": a,
                    "method_b": b,
                    "n_a": len(xa),
                    "n_b": len(xb),
                    "mean_a": float(np.nanmean(xa)) if np.isfinite(xa).any() else np.nan,
                    "mean_b": float(np.nanmean(xb)) if np.isfinite(xb).any() else np.nan,
                    "t": t,
                    "p": p,
                    "n_pairs": n_pairs,
                    "t_paired": t_paired,
                    "p_paired": p_paired,
                    "w": w,
                    "p_wilcoxon": p_w,
                }
            )
    schema = {
        "metric": pl.String,
        group: pl.String,
        "method_a": pl.String,
        "method_b": pl.String,
        "n_a": pl.Int64,
        "n_b": pl.Int64,
        "mean_a": pl.Float64,
        "mean_b": pl.Float64,
        "t": pl.Float64,
        "p": pl.Float64,
        "n_pairs": pl.Int64,
        "t_paired": pl.Float64,
        "p_paired": pl.Float64,
        "w": pl.Float64,
        "p_wilcoxon": pl.Float64,
    }
    tests = pl.DataFrame(rows, schema=schema)
    adjusted = {holm_col: holm(tests[raw].to_numpy()) for raw, holm_col in P_COLUMNS.values()}
    tests = tests.with_columns(
        *[pl.Series(col, values) for col, values in adjusted.items()],
        pl.lit(int(np.isfinite(tests["p"].to_numpy()).sum()), dtype=pl.Int64).alias("family_size"),
    )
    tests = tests.with_columns(
        pl.Series("significant", np.isfinite(adjusted["p_holm"]) & (np.nan_to_num(adjusted["p_holm"], nan=1.0) < alpha))
    )
    order = [
        "metric",
        group,
        "method_a",
        "method_b",
        "n_a",
        "n_b",
        "mean_a",
        "mean_b",
        "t",
        "p",
        "p_holm",
        "n_pairs",
        "t_paired",
        "p_paired",
        "p_paired_holm",
        "w",
        "p_wilcoxon",
        "p_wilcoxon_holm",
        "family_size",
        "significant",
    ]
    return tests.select(order)
