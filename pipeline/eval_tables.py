"""Thesis-style result tables (Tables 5–7, 9–11, 13–24), rounded as the thesis rounds."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import polars as pl

from .catalog import METHOD_ORDER, PER_TRIAL_TABLES, TASKS
from .stats import OVERALL, summarize
from .tables import Table, table_stem, write_table

SIM_NOTE = "Simulated closed-loop trials (MuJoCo testbed), the recognizer deciding the robot's mode at 25 Hz."
RUN_NOTE = ("Run: from intent onset (the first tick whose protocol intent is not rest: when the person's planned motion "
            "starts, not when the board starts moving, which usually follows) to the last such tick, both included; an "
            "abandoned trial's run ends where the person gave up (the intent turns to rest there).")


def _f(value: float, decimals: int = 2) -> str:
    return "–" if value is None or not np.isfinite(value) else f"{value:.{decimals}f}"


def _pooled_note(tasks: Sequence[str]) -> str:
    return f"Overall pools the trials of the {len(tasks)} tasks ({', '.join(tasks)}), so it is not a further independent task."


def per_trial_table(metrics: pl.DataFrame, method: str, task: str) -> Table:
    """Tables 5–7, 9–11, 13–18: one column per trial, then the average."""
    rows = metrics.filter((pl.col("method") == method) & (pl.col("task") == task)).sort("trial_id")
    n = rows.height
    header = ("Evaluation\\Trial", *[str(i + 1) for i in range(n)], "Avg.")

    def line(label, values, decimals, avg_decimals=None):
        values = list(values)
        return (label, *[_f(v, decimals) for v in values], _f(float(np.mean(values)) if values else np.nan, avg_decimals or decimals))

    body = (
        line("No. of switching", rows["n_switches"], 0, 2),
        line("Run time (second)", rows["run_time_s"], 2),
        line("Duration of Prediction Error (second)", rows["error_s"], 2),
        line("Accuracy (%)", rows["accuracy"] * 100, 1),
    )
    number = PER_TRIAL_TABLES[(method, task)]
    trials = ", ".join(rows["trial_id"].to_list())
    return Table(number, f"{task.lower()}_{method.lower()}", f"Results task {task} using {method}", header, body,
                 (SIM_NOTE, f"Trials: {trials}."))


def summary_table(metrics: pl.DataFrame, value: str, number: int, slug: str, caption: str, scale: float, decimals: int,
                  tasks=TASKS, group: str = "task", labels: dict[str, str] | None = None, notes=(SIM_NOTE,)) -> Table:
    """Tables 19, 20, 22: mean and deviation per method, per task and overall."""
    summary = summarize(metrics, value, group)
    labels = labels or {}
    header = ["Methods"]
    for task in (*tasks, OVERALL):
        header += [f"{labels.get(task, task)} mean", f"{labels.get(task, task)} deviation"]
    body = []
    for method in METHOD_ORDER:
        row = [method]
        for task in (*tasks, OVERALL):
            cell = summary.filter((pl.col("method") == method) & (pl.col(group) == task))
            mean = cell["mean"][0] * scale if cell.height else np.nan
            sd = cell["sd"][0] * scale if cell.height else np.nan
            row += [_f(mean, decimals), _f(sd, decimals)]
        body.append(tuple(row))
    return Table(number, slug, caption, tuple(header), tuple(body), tuple(notes))


def speeds_table(speeds: pl.DataFrame) -> Table:
    """Table 21: measured speeds, self-selected vs fast rotation / slow translation.

    ``speeds``: ``setting`` (self_selected/fast/slow), ``task``, ``speed`` (rad/s or m/s).
    """
    def cell(task, setting, scale):
        values = speeds.filter((pl.col("task") == task) & (pl.col("setting") == setting))["speed"].to_numpy() * scale
        if len(values) < 2:
            return ("x", "x")
        return (_f(values.mean()), _f(values.std(ddof=1)))

    body = (
        ("Rotation (rad/s)", *cell("ROTATION", "self_selected", 1), *cell("ROTATION", "fast", 1), "x", "x"),
        ("Translation (cm/s)", *cell("TRANSLATION", "self_selected", 100), "x", "x", *cell("TRANSLATION", "slow", 100)),
    )
    header = ("Tasks", "Self-selected mean", "Self-selected deviation", "Fast rotation mean", "Fast rotation deviation",
              "Slow translation mean", "Slow translation deviation")
    notes = ("Measured from the simulated trials: |Δyaw| or grip displacement over the run (motion onset to rest) / run time. "
             "Self-selected: closed-loop ROTATION and TRANSLATION trials of all methods; fast/slow: robot held in the matching mode.",)
    return Table(21, "speeds", "Self-selected speeds and fast rotation/ slow translation speed", header, body, notes)


def fast_slow_trials_table(metrics: pl.DataFrame, task: str) -> Table:
    """Tables 23 and 24: run time and each method's error duration per trial."""
    number, caption = (23, "Results when fast rotation is required") if task == "ROTATION" else (24, "Results when slow translation is required")
    subset = metrics.filter(pl.col("task") == task)
    trial_ids = sorted(subset["trial_id"].unique().to_list())
    header = ("Evaluation\\Trial", *[str(i + 1) for i in range(len(trial_ids))], "Avg.")
    run = subset.filter(pl.col("method") == METHOD_ORDER[0]).sort("trial_id")["run_time_s"].to_list()
    body = [("Run time (second)", *[_f(v) for v in run], _f(float(np.mean(run)) if run else np.nan))]
    for method in METHOD_ORDER:
        errors = subset.filter(pl.col("method") == method).sort("trial_id")["error_s"].to_list()
        body.append((f"Duration of Prediction Error (second): {method}", *[_f(v) for v in errors],
                     _f(float(np.mean(errors)) if errors else np.nan)))
    slug = "fast_rotation" if task == "ROTATION" else "slow_translation"
    note = ("The same simulated trials (robot held in the matching mode) replayed offline through all four methods.",
            f"Trials: {', '.join(trial_ids)}.")
    return Table(number, slug, caption, header, tuple(body), note)


def _p(value: float) -> str:
    return "–" if value is None or not np.isfinite(value) else f"{value:.3g}"


def tests_table(tests: pl.DataFrame, slug: str, caption: str, family: str, tasks: Sequence[str], alpha: float = 0.05) -> Table:
    """The tests between methods (:func:`pipeline.stats.pairwise_tests`), raw and Holm-corrected p beside each other.

    ``family`` names the evaluation the tests belong to (e.g. "closed-loop"); Holm's families
    are that evaluation's tests of one metric, and the note says so with their sizes.
    """
    header = ("Metric", "Task", "Method A", "Method B", "n A", "n B", "Mean A", "Mean B", "Welch t", "Welch p",
              "Welch p (Holm)", "Pairs", "Paired t", "Paired p", "Paired p (Holm)", "Wilcoxon W", "Wilcoxon p",
              "Wilcoxon p (Holm)", f"Holm-corrected Welch p < {alpha:g}")
    body = tuple(
        (r["metric"], r["task"], r["method_a"], r["method_b"], str(r["n_a"]), str(r["n_b"]), _f(r["mean_a"], 3),
         _f(r["mean_b"], 3), _f(r["t"], 2), _p(r["p"]), _p(r["p_holm"]), str(r["n_pairs"]), _f(r["t_paired"], 2),
         _p(r["p_paired"]), _p(r["p_paired_holm"]), _f(r["w"], 1), _p(r["p_wilcoxon"]), _p(r["p_wilcoxon_holm"]),
         "yes" if r["significant"] else "no")
        for r in tests.iter_rows(named=True))
    families = []
    for metric in tests["metric"].unique(maintain_order=True).to_list():
        sub = tests.filter(pl.col("metric") == metric)
        n_pairs_of_methods = sub.filter(pl.col("task") == sub["task"][0]).height
        n_groups = sub["task"].n_unique()
        finite = {name: int(np.isfinite(sub[col].to_numpy()).sum()) for name, col in
                  (("Welch", "p"), ("paired t", "p_paired"), ("Wilcoxon", "p_wilcoxon"))}
        families.append(f"{metric}: {sub.height} tests ({n_pairs_of_methods} pairs × {n_groups} groups: "
                        f"{', '.join(sub['task'].unique(maintain_order=True).to_list())}), of which with a p-value "
                        + ", ".join(f"{name} {k}" for name, k in finite.items()))
    notes = (
        "n A, n B: trials of each method; Pairs: trial ids present for both (the same simulated person facing both methods).",
        "Welch's t-test (unequal variances, scipy.stats.ttest_ind), paired t-test (scipy.stats.ttest_rel) and Wilcoxon "
        "signed-rank test (scipy.stats.wilcoxon, zero differences dropped), all two-sided; '–' where a test is undefined "
        "(fewer than 2 values or pairs, or no variance and no difference).",
        f"Holm's correction per family, each test on its own; a family is the {family} tests of one metric — "
        + "; ".join(families) + f". The last column and the figures' stars use the Holm-corrected Welch p (α = {alpha:g}).",
        _pooled_note(tasks) + " Its tests share trials with the per-task ones.",
    )
    return Table(None, slug, caption, header, body, notes)


def latency_table(latencies: pl.DataFrame, hold_s: float = 0.2) -> Table:
    """Detection latency (not in the thesis) per method and task, over the intent changes that needed a change of decision.

    ``latencies``: ``method, task, intent, latency_s`` and ``change_needed`` (absent: every row
    counts as needing one). Changes the decision already matched are counted apart.
    """
    header = ("Method", "Task", "Changes needing a new decision", "No change needed", "Detected (%)", "Mean (s)",
              "SD (s)", "Median (s)")
    needed_col = "change_needed" in latencies.columns
    body = []
    for method in METHOD_ORDER:
        for task in (*TASKS, OVERALL):
            sub = latencies.filter(pl.col("method") == method)
            if task != OVERALL:
                sub = sub.filter(pl.col("task") == task)
            needed = sub.filter(pl.col("change_needed")) if needed_col else sub
            values = needed["latency_s"].to_numpy()
            found = values[np.isfinite(values)]
            body.append((method, task, str(len(values)), str(sub.height - needed.height),
                         _f(100 * len(found) / len(values), 1) if len(values) else "–",
                         _f(found.mean() if len(found) else np.nan), _f(found.std(ddof=1) if len(found) > 1 else np.nan),
                         _f(np.median(found) if len(found) else np.nan)))
    notes = ("Intent changes: the run's onset and every later start of a new non-rest intent. A change needs a new decision "
             "when the decision in force at it (that of the tick before) differs from the new intent; the others "
             "(e.g. a ROTATION onset while the recognizer already says rotation from its initial decision) are counted under "
             "'No change needed' and have no latency.",
             f"Latency: from the change to the first decision that matches the new intent and holds for ≥ {hold_s:g} s within that "
             "intent's stretch; undetected changes are left out of mean/SD/median. All trials, abandoned ones included.",
             RUN_NOTE)
    return Table(None, "detection_latency", "Detection latency per method and task", header, tuple(body), notes)


def write_all(tables: list[Table], directory: str | Path, variant: str | None = None) -> list[Path]:
    written = []
    for table in tables:
        written += write_table(table, table_stem(directory, table.number, table.slug, variant))
    return written
