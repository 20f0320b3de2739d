"""Summaries with significance (thesis chapter 4, Figs. 33–35) and the detection latencies.

:func:`figure_summary_bars` draws mean ± sd over the completed trials per task and method, with
brackets and stars of the Holm-corrected Welch tests between methods; :func:`figure_switches` (Fig.
33), :func:`figure_accuracy` (Fig. 34) and :func:`figure_fast_slow_accuracy` (Fig. 35) are its thesis
settings. :func:`figure_latencies` shows how long each method takes to follow a change of intent.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
import polars as pl
from matplotlib.figure import Figure

from pipeline.evaluation.stats import OVERALL, completed_only
from pipeline.report.figure_style import METHODS, as_text, method_colour, stars, styled

TASKS: tuple[str, ...] = ("ROTATION", "TRANSLATION", "COMBINED")


def _bracket_levels(pairs: Sequence[tuple[int, int]]) -> list[int]:
    """Stack brackets: narrow ones low, each on the lowest level where it overlaps no other."""
    order = sorted(range(len(pairs)), key=lambda k: (pairs[k][1] - pairs[k][0], pairs[k][0]))
    levels = [0] * len(pairs)
    taken: list[list[tuple[int, int]]] = []
    for k in order:
        lo, hi = pairs[k]
        level = 0
        while level < len(taken) and any(not (hi < a or lo > b) for a, b in taken[level]):
            level += 1
        if level == len(taken):
            taken.append([])
        taken[level].append((lo, hi))
        levels[k] = level
    return levels


@styled
def figure_summary_bars(
    metrics: pl.DataFrame,
    value: str,
    welch: pl.DataFrame,
    *,
    groups: Sequence[tuple[str, str]],
    ylabel: str,
    title: str,
    scale: float = 1.0,
    better: Literal["higher", "lower"] = "higher",
    brackets: Literal["all", "best"] = "all",
    methods: Sequence[str] = METHODS,
    ylim: tuple[float, float] | None = None,
) -> Figure:
    """Bars of mean ± sd (ddof = 1) over the completed trials per group and method, with significance brackets.

    Only completed trials are drawn and compared (``ended == "completed"``; all trials when
    ``metrics`` has no ``ended`` column). A bar with fewer completed than all trials carries
    "k/n" at its foot; a method with no completed trial in a group gets no bar, the words "no
    completed trial" in its place, and takes no part in that group's ranking or brackets.

    Parameters
    ----------
    metrics : polars.DataFrame
        Trial metrics (``method, task, <value>``, optionally ``ended``), already restricted to
        the trials of the figure.
    value : str
        Metric column, e.g. ``"accuracy"`` (0–1) or ``"n_switches"``.
    welch : polars.DataFrame
        :func:`pipeline.evaluation.stats.pairwise_tests` output for ``value`` (``task, method_a, method_b``
        and ``p_holm``, or ``p`` in files without it); ``task`` holds the group keys and
        ``"Overall"``. Brackets and stars come from the Holm-corrected Welch p.
    groups : sequence of (key, label)
        Group keys in ``metrics["task"]`` (and :data:`pipeline.evaluation.stats.OVERALL` for all trials) with
        the x-axis labels.
    scale : float
        Multiplies means and sds (100 for accuracy in %).
    better : {"higher", "lower"}
        Which mean is best; used only with ``brackets="best"``, among the methods with a bar.
    brackets : {"all", "best"}
        Brackets for every significant pair, or only for pairs with the group's best method.
    """
    methods = [m for m in methods if m in set(metrics["method"].unique().to_list())]
    if not methods:
        raise ValueError("metrics has none of the methods")
    done = completed_only(metrics)
    p_column = "p_holm" if "p_holm" in welch.columns else "p"
    p_values: dict[tuple[str, str, str], float] = {}
    tests = welch.filter(pl.col("metric") == value) if "metric" in welch.columns else welch
    for row in tests.iter_rows(named=True):
        p_values[(str(row["task"]), row["method_a"], row["method_b"])] = row[p_column]
        p_values[(str(row["task"]), row["method_b"], row["method_a"])] = row[p_column]

    n_methods = len(methods)
    width = 0.8 / n_methods
    fig = Figure(figsize=(max(6.0, 1.9 * len(groups) + 1.6), 4.6), layout="constrained")
    ax = fig.add_subplot()
    ax.grid(axis="x", visible=False)
    tops: dict[tuple[int, int], float] = {}
    means: dict[tuple[int, int], float] = {}
    empty: list[float] = []  # x of the methods with trials but none completed
    partial: list[tuple[float, str]] = []  # x and "k/n" of bars over part of the trials
    legend_done: set[str] = set()
    for g, (key, _) in enumerate(groups):
        subset = metrics if key == OVERALL else metrics.filter(pl.col("task") == key)
        subset_done = done if key == OVERALL else done.filter(pl.col("task") == key)
        for m, method in enumerate(methods):
            x = g + (m - (n_methods - 1) / 2) * width
            n_all = subset.filter(pl.col("method") == method).height
            sample = subset_done.filter(pl.col("method") == method)[value].drop_nulls().drop_nans().to_numpy() * scale
            if len(sample) == 0:
                if n_all:
                    empty.append(x)
                continue
            mean = float(np.mean(sample))
            sd = float(np.std(sample, ddof=1)) if len(sample) > 1 else 0.0
            ax.bar(
                x,
                mean,
                width * 0.92,
                yerr=sd,
                color=method_colour(method),
                edgecolor="white",
                linewidth=0.5,
                error_kw={"elinewidth": 1.0, "capsize": 3, "capthick": 1.0, "ecolor": "#222222"},
                label=method if method not in legend_done else None,
                zorder=2,
            )
            legend_done.add(method)
            if mean == 0.0:
                # a bar of height 0 draws nothing: a line in the method's colour shows it is there
                ax.hlines(0.0, x - width * 0.46, x + width * 0.46, colors=method_colour(method), linewidth=3.0, zorder=3)
            tops[(g, m)] = mean + sd
            means[(g, m)] = mean
            n_done = subset_done.filter(pl.col("method") == method).height
            if n_done < n_all:
                partial.append((x, f"{n_done}/{n_all}"))

    y_top = max(tops.values(), default=1.0)
    y_low = ylim[0] if ylim else 0.0
    span = (ylim[1] if ylim else y_top) - y_low
    step = 0.075 * span
    highest = y_top
    for g, (key, _) in enumerate(groups):
        present = [m for m in range(n_methods) if (g, m) in means]
        if len(present) < 2:
            continue
        best = (max if better == "higher" else min)(present, key=lambda m: means[(g, m)])
        pairs = []
        for i, a in enumerate(present):
            for b in present[i + 1 :]:
                if brackets == "best" and best not in (a, b):
                    continue
                mark = stars(p_values.get((key, methods[a], methods[b]), float("nan")))
                if mark:
                    pairs.append((a, b, mark))
        base = max(tops[(g, m)] for m in present) + 0.4 * step
        for (a, b, mark), level in zip(pairs, _bracket_levels([(a, b) for a, b, _ in pairs])):
            xa = g + (a - (n_methods - 1) / 2) * width
            xb = g + (b - (n_methods - 1) / 2) * width
            y = base + level * step
            ax.plot([xa, xa, xb, xb], [y - 0.25 * step, y, y, y - 0.25 * step], color="#222222", linewidth=0.8, zorder=3)
            ax.text((xa + xb) / 2, y - 0.05 * step, mark, horizontalalignment="center", verticalalignment="bottom", fontsize=9, zorder=3)
            highest = max(highest, y + 0.6 * step)
    for x in empty:
        ax.text(
            x,
            y_low + 0.03 * span,
            "no completed trial",
            rotation=90,
            horizontalalignment="center",
            verticalalignment="bottom",
            fontsize=7,
            color="#555555",
            zorder=3,
        )
    for x, label in partial:
        # on a light box: readable on every bar colour, and on a bar of height 0
        ax.text(
            x,
            y_low + 0.02 * span,
            label,
            horizontalalignment="center",
            verticalalignment="bottom",
            fontsize=6.5,
            color="#222222",
            zorder=4,
            bbox={"boxstyle": "round,pad=0.15", "facecolor": "white", "edgecolor": "none", "alpha": 0.8},
        )
    ax.set_xticks(range(len(groups)), [label for _, label in groups])
    ax.set_xlim(-0.55, len(groups) - 0.45)
    ax.set_ylim(y_low, max(highest, ylim[1] if ylim else 0.0) + 0.05 * span)
    ax.set_ylabel(ylabel)
    if ylim:
        # Ticks stop at the scale's end (100 %): the room above is for the brackets only.
        ticks = [t for t in ax.get_yticks() if ylim[0] <= t <= ylim[1] + 1e-9]
        ax.set_yticks(ticks)
    ax.axhline(0.0, color="black", linewidth=0.8)
    handles, labels = ax.get_legend_handles_labels()
    ordered = sorted(zip(handles, labels), key=lambda hl: methods.index(hl[1]))
    fig.legend([h for h, _ in ordered], [lab for _, lab in ordered], loc="outside right upper", title="method", frameon=False)
    fig.supxlabel(
        "bars: mean ± sd over the completed trials; k/n at a bar's foot: completed of all trials\n"
        "a coloured line at 0: mean 0; no bar: no completed trial, not ranked\nbrackets: Welch's t-test, Holm-corrected per metric, "
        "* p < 0.05, ** p < 0.01, *** p < 0.001" + (" (pairs with the best method)" if brackets == "best" else ""),
        fontsize=7.5,
        color="#444444",
        x=0.99,
        horizontalalignment="right",
        multialignment="right",
    )
    ax.set_title(title, loc="left")
    return fig


def figure_switches(metrics: pl.DataFrame, welch: pl.DataFrame, **kwargs) -> Figure:
    """Thesis Fig. 33: mode switches per task and method (self-selected speed), completed trials (:func:`figure_summary_bars`)."""
    groups = [(task, task) for task in TASKS] + [(OVERALL, OVERALL)]
    return figure_summary_bars(
        metrics,
        "n_switches",
        welch,
        groups=groups,
        ylabel="mode switches per trial",
        title="Number of mode switches with different methods",
        better="lower",
        **kwargs,
    )


def figure_accuracy(metrics: pl.DataFrame, welch: pl.DataFrame, **kwargs) -> Figure:
    """Thesis Fig. 34: accuracy per task and method (self-selected speed), in %, completed trials."""
    groups = [(task, task) for task in TASKS] + [(OVERALL, OVERALL)]
    return figure_summary_bars(
        metrics,
        "accuracy",
        welch,
        groups=groups,
        ylabel="accuracy (%)",
        scale=100.0,
        title="Accuracy of recognition with different methods",
        better="higher",
        ylim=(0.0, 100.0),
        **kwargs,
    )


def figure_fast_slow_accuracy(metrics: pl.DataFrame, welch: pl.DataFrame, **kwargs) -> Figure:
    """Thesis Fig. 35: accuracy in fast rotation (ROTATION trials) and slow translation (TRANSLATION), in %, completed trials."""
    groups = [("ROTATION", "Fast rotation"), ("TRANSLATION", "Slow translation"), (OVERALL, OVERALL)]
    return figure_summary_bars(
        metrics,
        "accuracy",
        welch,
        groups=groups,
        ylabel="accuracy (%)",
        scale=100.0,
        title="Accuracy in fast rotation and slow translation",
        better="higher",
        ylim=(0.0, 100.0),
        **kwargs,
    )


# --- detection latencies ----------------------------------------------------------------------


@styled
def figure_latencies(latencies: pl.DataFrame, *, methods: Sequence[str] = METHODS, title: str | None = None) -> Figure:
    """Detection latency per method, one panel per new intent: box plot with every change as a dot.

    Only the intent changes that needed a change of decision are drawn and counted in ``n``;
    those the decision already matched (``change_needed`` False) are counted under the box as
    "no change needed k".

    Parameters
    ----------
    latencies : polars.DataFrame
        ``method, intent, latency_s`` (s; NaN when the change was never detected: counted under
        the box as missed, not drawn), optionally ``change_needed`` (absent: every row needed one).
    """
    latencies = as_text(latencies, "intent")
    if "change_needed" not in latencies.columns:
        latencies = latencies.with_columns(pl.lit(True).alias("change_needed"))
    methods = [m for m in methods if m in set(latencies["method"].unique().to_list())]
    intents = [i for i in ("rotation", "translation") if i in set(latencies["intent"].unique().to_list())]
    if not methods or not intents:
        raise ValueError("latencies has no rows of the methods or of a rotation/translation intent")
    fig = Figure(figsize=(4.2 * len(intents) + 0.6, 4.4), layout="constrained")
    axes = fig.subplots(1, len(intents), sharey=True, squeeze=False)[0]
    jitter = np.random.default_rng(0)  # fixed: the dots land in the same place on every run
    finite = latencies.filter(pl.col("change_needed"))["latency_s"].cast(pl.Float64).fill_null(float("nan")).to_numpy()
    finite = finite[np.isfinite(finite)]
    top = 1.08 * float(finite.max()) if len(finite) and finite.max() > 0 else 1.0
    for ax, intent in zip(axes, intents):
        labels = []
        for m, method in enumerate(methods):
            rows = latencies.filter((pl.col("method") == method) & (pl.col("intent") == intent))
            values = rows.filter(pl.col("change_needed"))["latency_s"]
            values = values.cast(pl.Float64).fill_null(float("nan")).to_numpy()
            not_needed = rows.height - len(values)
            detected = values[np.isfinite(values)]
            colour = method_colour(method)
            if len(detected):
                box = ax.boxplot(
                    [detected],
                    positions=[m],
                    widths=0.55,
                    showfliers=False,
                    patch_artist=True,
                    medianprops={"color": "black", "linewidth": 1.4},
                )
                for patch in box["boxes"]:
                    patch.set(facecolor=colour, alpha=0.35, edgecolor=colour)
                for part in ("whiskers", "caps"):
                    for line in box[part]:
                        line.set(color=colour)
                ax.scatter(
                    m + jitter.uniform(-0.18, 0.18, len(detected)), detected, s=9, color=colour, edgecolor="none", alpha=0.8, zorder=3
                )
            missed = int(len(values) - len(detected))
            labels.append(
                f"{method}\nn = {len(values)}"
                + (f"\nmissed {missed}" if missed else "")
                + (f"\nno change\nneeded {not_needed}" if not_needed else "")
            )
        ax.set_xticks(range(len(methods)), labels)
        ax.set_xlim(-0.6, len(methods) - 0.4)
        ax.grid(axis="x", visible=False)
        ax.set_title(f"change to {intent}", loc="left")
        ax.set_ylim(0.0, top)
    axes[0].set_ylabel("detection latency (s)")
    fig.suptitle(
        title or "Detection latency: from a change of intent that needed a new decision to a held correct decision",
        fontsize=11,
        x=0.01,
        horizontalalignment="left",
    )
    return fig
