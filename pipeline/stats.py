"""Summaries and Welch's t-tests between methods (thesis chapter 4, Tables 19, 20, 22; Figs. 33–35)."""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
import polars as pl

OVERALL = "Overall"


def summarize(metrics: pl.DataFrame, value: str, group: str = "task") -> pl.DataFrame:
    """Mean and sample sd (ddof=1, as the thesis reports) of ``value`` per method and group, plus overall."""
    per_group = metrics.group_by("method", group).agg(
        pl.col(value).mean().alias("mean"), pl.col(value).std(ddof=1).alias("sd"), pl.len().alias("n"))
    overall = metrics.group_by("method").agg(
        pl.lit(OVERALL).alias(group), pl.col(value).mean().alias("mean"), pl.col(value).std(ddof=1).alias("sd"), pl.len().alias("n"))
    return pl.concat([per_group, overall.select(per_group.columns)]).sort("method", group)


def welch(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Welch's t statistic and two-sided p; NaN when both samples are constant (no variance to test).

    Two constant samples with different values differ with certainty: p = 0 is reported then.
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


def pairwise_welch(metrics: pl.DataFrame, value: str, methods: Sequence[str], group: str = "task",
                   alpha: float = 0.05) -> pl.DataFrame:
    """Welch's t-test of ``value`` for every pair of methods, per group and overall."""
    rows = []
    groups = sorted(metrics[group].unique().to_list()) + [OVERALL]
    for g in groups:
        subset = metrics if g == OVERALL else metrics.filter(pl.col(group) == g)
        for a, b in itertools.combinations(methods, 2):
            xa = subset.filter(pl.col("method") == a)[value].to_numpy()
            xb = subset.filter(pl.col("method") == b)[value].to_numpy()
            t, p = welch(xa, xb)
            rows.append({"metric": value, group: g, "method_a": a, "method_b": b,
                         "mean_a": float(np.mean(xa)) if len(xa) else np.nan,
                         "mean_b": float(np.mean(xb)) if len(xb) else np.nan,
                         "t": t, "p": p, "significant": bool(np.isfinite(p) and p < alpha)})
    return pl.DataFrame(rows)
