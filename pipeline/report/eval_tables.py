"""Thesis-style result tables (Tables 5–7, 9–11, 13–24), rounded as the thesis rounds.

Every table built from per-trial metrics says how the trials ended: a trial is ``completed``,
``abandoned`` (the simulated person gave up) or ``timed_out`` (the simulator's cap on a trial's
duration stopped it; :func:`pipeline.evaluation.metrics.trial_ending`). Per-trial tables show it as a row;
summary tables count completions and report means and deviations over the completed trials, with
the all-trials values beside them.

The verbs' entry points are here (``run_tables``: Tables 5–7, 9–11, 13–24 of the simulated study;
``run_replay_agreement_table``: an unlabelled recording's replay; ``run_recorded_tables``: a labelled
recorded dataset's replay); Table 21 and the simulated person against the published behaviour are
built in :mod:`pipeline.report.behaviour_tables`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl

from pipeline.core.catalog import CAMPAIGNS, FIXED_CAMPAIGNS, METHOD_ORDER, PER_TRIAL_TABLES, TASKS
from pipeline.evaluation.stats import COMPLETED, OVERALL, completed_only, summarize
from pipeline.core.tables import Table, table_stem, write_table
from pipeline.report.behaviour_tables import behaviour_table, speeds_table
from pipeline.report.table_text import STOPPED_SHORT, fixed as _f


@dataclass(frozen=True)
class Placement:
    """Where the report shows a table its own item list (pipeline.report.report_items.THESIS_ITEMS) does not name:
    at the end of ``section`` (a key of pipeline.report.report_items.SECTIONS), named ``label``."""

    label: str
    section: str
    subsection: str = ""


# Every table :func:`run_tables` writes, by file stem: the workflow declares them as its outputs, and
# the report shows each one, a table the thesis' chapter has where THESIS_ITEMS puts it (None here),
# any other where its Placement says. Adding a table: its function, its line in run_tables, its entry here.
EVAL_TABLES: dict[str, Placement | None] = {
    **{f"table_{n:02d}_{task.lower()}_{method.lower()}": None for (method, task), n in PER_TRIAL_TABLES.items()},
    **dict.fromkeys(
        (
            "table_19_switches",
            "table_20_accuracy",
            "table_21_speeds",
            "table_22_fast_slow_accuracy",
            "table_23_fast_rotation",
            "table_24_slow_translation",
            "table_welch_tests",
            "table_welch_tests_fast_slow",
            "table_detection_latency",
            "table_sim_behaviour",
        )
    ),
}


SIM_NOTE = "Simulated closed-loop trials (MuJoCo testbed), the recognizer deciding the robot's mode at 25 Hz."
RUN_NOTE = (
    "Run: from intent onset (the first tick whose protocol intent is not rest: when the person's planned motion "
    "starts, not when the board starts moving, which usually follows) to the last such tick, both included; an "
    "abandoned trial's run ends where the person gave up (the intent turns to rest there), a timed-out trial's "
    "where the simulator's cap stopped the recording."
)
ENDED_NOTE = (
    "Ended: completed (every attempt's path done), abandoned (the simulated person gave up after making no "
    "progress; 'abandoned at' gives the trial clock, s since the recording's first tick, when the intent turned "
    "to rest), or timed out (the simulator stops a trial at a cap on its duration, 3 × each attempt's nominal "
    "duration plus its pauses, settling and the longest patience, plus 5 s; 'timed out at' gives the cap: the "
    "person had not finished)."
)
# The same for recorded trials, in their own words: a recording is scored as it was recorded.
RECORDED_RUN_NOTE = (
    "Run: from the first tick the labels give a non-rest intent to the last, both included; a recorded "
    "trial is scored whole, as it was recorded."
)


def _n_completed(rows: pl.DataFrame) -> int:
    return completed_only(rows).height


def _ended_cell(row: dict) -> str:
    ended = row.get("ended", COMPLETED)
    if ended == COMPLETED:
        return COMPLETED
    label = STOPPED_SHORT.get(ended, ended)
    at = row.get("stopped_at_s")
    return f"{label} at {at:.2f} s" if at is not None and np.isfinite(at) else label


def stopped_short_note(metrics: pl.DataFrame) -> tuple[str, ...]:
    """How many trials stopped short and why (per method and task), with the caps of those timed out; () when none."""
    if "ended" not in metrics.columns:
        return ()
    short = metrics.filter(pl.col("ended") != COMPLETED)
    if not short.height:
        return ()
    parts = []
    for ended, label in STOPPED_SHORT.items():
        rows = short.filter(pl.col("ended") == ended).sort("method", "task", "trial_id")
        if not rows.height:
            continue
        where = ", ".join(f"{r['method']} {r['task']} {r['trial_id']}" for r in rows.iter_rows(named=True))
        caps = ""
        if ended == "timed_out" and "stopped_at_s" in rows.columns:
            at = rows["stopped_at_s"].drop_nans().drop_nulls()
            if at.len():
                caps = f"; caps {_f(at.min())} s" if _f(at.min()) == _f(at.max()) else f"; caps {_f(at.min())}–{_f(at.max())} s"
        parts.append(f"{label}: {rows.height} ({where}{caps})")
    return ("Trials that stopped short — " + "; ".join(parts) + ". They are not counted as completed.",)


def _pooled_note(tasks: Sequence[str]) -> str:
    if len(tasks) == 1:
        return f"Overall holds the trials of the one task ({tasks[0]}): the same trials again, not a further task."
    return f"Overall pools the trials of the {len(tasks)} tasks ({', '.join(tasks)}), so it is not a further independent task."


def per_trial_table(metrics: pl.DataFrame, method: str, task: str, extra_notes: Sequence[str] = ()) -> Table:
    """Tables 5–7, 9–11, 13–18: one column per trial, then the average over all trials and over the completed ones.

    Rows: switches, run time, error duration, accuracy, and how each trial ended (``ended``,
    ``stopped_at_s`` of :func:`pipeline.evaluation.evaluate.trial_metrics_table`; without those columns
    every trial counts as completed).
    """
    rows = metrics.filter((pl.col("method") == method) & (pl.col("task") == task)).sort("trial_id")
    done = completed_only(rows)
    n = rows.height
    header = ("Evaluation\\Trial", *[str(i + 1) for i in range(n)], "Avg.", "Avg. completed")

    def line(label, column, scale, decimals, avg_decimals=None):
        values = [v * scale for v in rows[column].to_list()]
        completed = [v * scale for v in done[column].to_list()]
        avg = avg_decimals or decimals
        return (
            label,
            *[_f(v, decimals) for v in values],
            _f(float(np.mean(values)) if values else np.nan, avg),
            _f(float(np.mean(completed)) if completed else np.nan, avg),
        )

    ended = tuple(_ended_cell(r) for r in rows.iter_rows(named=True))
    body = (
        line("No. of switching", "n_switches", 1, 0, 2),
        line("Run time (second)", "run_time_s", 1, 2),
        line("Duration of Prediction Error (second)", "error_s", 1, 2),
        line("Accuracy (%)", "accuracy", 100, 1),
        ("Ended", *ended, f"{done.height}/{n} completed", ""),
    )
    number = PER_TRIAL_TABLES[(method, task)]
    trials = ", ".join(rows["trial_id"].to_list())
    notes = (
        SIM_NOTE,
        RUN_NOTE,
        ENDED_NOTE,
        f"Avg.: mean over all {n} trials; Avg. completed: over the {done.height} completed.",
        *extra_notes,
        f"Trials: {trials}.",
    )
    return Table(number, f"{task.lower()}_{method.lower()}", f"Results task {task} using {method}", header, body, notes)


def summary_table(
    metrics: pl.DataFrame,
    value: str,
    number: int,
    slug: str,
    caption: str,
    scale: float,
    decimals: int,
    tasks=TASKS,
    group: str = "task",
    labels: dict[str, str] | None = None,
    notes=(SIM_NOTE,),
    simulated: bool = True,
) -> Table:
    """Tables 19, 20, 22: per method and task (and overall) the completed trials, mean and deviation
    (sample SD) of ``value`` over them, and mean and deviation over all trials beside them.

    A group with no completed trial shows "–" for its mean and deviation (no value to rank).
    """
    done = summarize(completed_only(metrics), value, group)
    every = summarize(metrics, value, group)
    labels = labels or {}
    header = ["Methods"]
    for task in (*tasks, OVERALL):
        label = labels.get(task, task)
        header += [
            f"{label} completed",
            f"{label} mean",
            f"{label} deviation",
            f"{label} mean (all trials)",
            f"{label} deviation (all trials)",
        ]

    def cell(summary, method, task):
        """(n, mean, sd) of one method and group, scaled; (0, NaN, NaN) when it has no rows."""
        found = summary.filter((pl.col("method") == method) & (pl.col(group) == task))
        if not found.height:
            return 0, np.nan, np.nan
        mean, sd = found["mean"][0], found["sd"][0]
        return (int(found["n"][0]), np.nan if mean is None else mean * scale, np.nan if sd is None else sd * scale)

    body = []
    for method in methods_in(metrics):
        row = [method]
        for task in (*tasks, OVERALL):
            n_done, mean, sd = cell(done, method, task)
            n_all, mean_all, sd_all = cell(every, method, task)
            row += [f"{n_done}/{n_all}", _f(mean, decimals), _f(sd, decimals), _f(mean_all, decimals), _f(sd_all, decimals)]
        body.append(tuple(row))
    if simulated:
        how = (
            "Completed: trials completed / all trials. Mean and deviation (sample SD) over the completed trials; "
            "'(all trials)' also counts the trials that stopped short: abandoned (the person gave up) or timed out (the "
            "simulator's cap on a trial's duration stopped it before the person finished)."
        )
        endings = (*stopped_short_note(metrics), RUN_NOTE)
    else:
        how = (
            "Completed: trials scored / all trials (every recorded trial is scored whole, so the two agree). Mean and "
            "deviation (sample SD) over the trials."
        )
        endings = (RECORDED_RUN_NOTE,)
    return Table(number, slug, caption, tuple(header), tuple(body), (*notes, how, *endings, _pooled_note(tasks)))


def fast_slow_trials_table(metrics: pl.DataFrame, task: str, extra_notes: Sequence[str] = ()) -> Table:
    """Tables 23 and 24: run time, how each trial ended, and each method's error duration per trial.

    The methods replay one recording per trial, so the run and its ending are the same for all.
    """
    number, caption = (
        (23, "Results when fast rotation is required") if task == "ROTATION" else (24, "Results when slow translation is required")
    )
    subset = metrics.filter(pl.col("task") == task)
    trial_ids = sorted(subset["trial_id"].unique().to_list())
    header = ("Evaluation\\Trial", *[str(i + 1) for i in range(len(trial_ids))], "Avg.")
    first = subset.filter(pl.col("method") == METHOD_ORDER[0]).sort("trial_id")
    run = first["run_time_s"].to_list()
    body = [
        ("Run time (second)", *[_f(v) for v in run], _f(float(np.mean(run)) if run else np.nan)),
        ("Ended", *[_ended_cell(r) for r in first.iter_rows(named=True)], f"{_n_completed(first)}/{first.height} completed"),
    ]
    for method in methods_in(subset):
        errors = subset.filter(pl.col("method") == method).sort("trial_id")["error_s"].to_list()
        body.append(
            (f"Duration of Prediction Error (second): {method}", *[_f(v) for v in errors], _f(float(np.mean(errors)) if errors else np.nan))
        )
    slug = next(name for name in FIXED_CAMPAIGNS if CAMPAIGNS[name].task == task)  # its campaign's name
    note = (
        "The same simulated trials (robot held in the matching mode) replayed offline through every method.",
        RUN_NOTE,
        ENDED_NOTE,
        "Avg.: mean over all trials.",
        *extra_notes,
        f"Trials: {', '.join(trial_ids)}.",
    )
    return Table(number, slug, caption, header, tuple(body), note)


def _p(value: float) -> str:
    return "–" if value is None or not np.isfinite(value) else f"{value:.3g}"


def tests_table(
    tests: pl.DataFrame, slug: str, caption: str, family: str, tasks: Sequence[str], alpha: float = 0.05, simulated: bool = True
) -> Table:
    """The tests between methods (:func:`pipeline.evaluation.stats.pairwise_tests`), raw and Holm-corrected p beside each other.

    ``family`` names the evaluation the tests belong to (e.g. "closed-loop"); Holm's families
    are that evaluation's tests of one metric, and the note says so with their sizes.
    """
    header = (
        "Metric",
        "Task",
        "Method A",
        "Method B",
        "n A",
        "n B",
        "Mean A",
        "Mean B",
        "Welch t",
        "Welch p",
        "Welch p (Holm)",
        "Pairs",
        "Paired t",
        "Paired p",
        "Paired p (Holm)",
        "Wilcoxon W",
        "Wilcoxon p",
        "Wilcoxon p (Holm)",
        f"Holm-corrected Welch p < {alpha:g}",
    )
    body = tuple(
        (
            r["metric"],
            r["task"],
            r["method_a"],
            r["method_b"],
            str(r["n_a"]),
            str(r["n_b"]),
            _f(r["mean_a"], 3),
            _f(r["mean_b"], 3),
            _f(r["t"], 2),
            _p(r["p"]),
            _p(r["p_holm"]),
            str(r["n_pairs"]),
            _f(r["t_paired"], 2),
            _p(r["p_paired"]),
            _p(r["p_paired_holm"]),
            _f(r["w"], 1),
            _p(r["p_wilcoxon"]),
            _p(r["p_wilcoxon_holm"]),
            "yes" if r["significant"] else "no",
        )
        for r in tests.iter_rows(named=True)
    )
    families = []
    for metric in tests["metric"].unique(maintain_order=True).to_list():
        sub = tests.filter(pl.col("metric") == metric)
        n_pairs_of_methods = sub.filter(pl.col("task") == sub["task"][0]).height
        n_groups = sub["task"].n_unique()
        finite = {
            name: int(np.isfinite(sub[col].to_numpy()).sum())
            for name, col in (("Welch", "p"), ("paired t", "p_paired"), ("Wilcoxon", "p_wilcoxon"))
        }
        families.append(
            f"{metric}: {sub.height} tests ({n_pairs_of_methods} pairs × {n_groups} groups: "
            f"{', '.join(sub['task'].unique(maintain_order=True).to_list())}), of which with a p-value "
            + ", ".join(f"{name} {k}" for name, k in finite.items())
        )
    notes = (
        (
            "Tests on the completed trials only (n A, n B: completed trials of each method; Pairs: trial ids completed by "
            "both, the same simulated person facing both methods)."
            if simulated
            else "Tests over the recorded trials (n A, n B: trials of each method; Pairs: the same recorded trial replayed "
            "through both methods)."
        ),
        "Welch's t-test (unequal variances, scipy.stats.ttest_ind), paired t-test (scipy.stats.ttest_rel) and Wilcoxon "
        "signed-rank test (scipy.stats.wilcoxon, zero differences dropped), all two-sided; '–' where a test is undefined "
        "(fewer than 2 values or pairs, or no variance and no difference).",
        f"Holm's correction per family, each test on its own; a family is the {family} tests of one metric — "
        + "; ".join(families)
        + f". The last column and the figures' stars use the Holm-corrected Welch p (α = {alpha:g}).",
        _pooled_note(tasks) + " Its tests share trials with the per-task ones.",
    )
    return Table(None, slug, caption, header, body, notes)


def latency_table(
    latencies: pl.DataFrame,
    hold_s: float = 0.2,
    extra_notes: Sequence[str] = (),
    slug: str = "detection_latency",
    caption: str = "Detection latency per method and task",
    simulated: bool = True,
) -> Table:
    """Detection latency (not in the thesis) per method and task, over the intent changes that needed a change of decision.

    ``latencies``: ``method, task, intent, latency_s`` and ``change_needed`` (absent: every row
    counts as needing one). Changes the decision already matched are counted apart.
    """
    header = ("Method", "Task", "Changes needing a new decision", "No change needed", "Detected (%)", "Mean (s)", "SD (s)", "Median (s)")
    needed_col = "change_needed" in latencies.columns
    body = []
    for method in methods_in(latencies):
        for task in (*TASKS, OVERALL):
            sub = latencies.filter(pl.col("method") == method)
            if task != OVERALL:
                sub = sub.filter(pl.col("task") == task)
            needed = sub.filter(pl.col("change_needed")) if needed_col else sub
            values = needed["latency_s"].to_numpy()
            found = values[np.isfinite(values)]
            body.append(
                (
                    method,
                    task,
                    str(len(values)),
                    str(sub.height - needed.height),
                    _f(100 * len(found) / len(values), 1) if len(values) else "–",
                    _f(found.mean() if len(found) else np.nan),
                    _f(found.std(ddof=1) if len(found) > 1 else np.nan),
                    _f(np.median(found) if len(found) else np.nan),
                )
            )
    notes = (
        "Intent changes: the run's onset and every later start of a new non-rest intent. A change needs a new decision "
        "when the decision in force at it (that of the tick before) differs from the new intent; the others "
        "(e.g. a ROTATION onset while the recognizer already says rotation from its initial decision) are counted under "
        "'No change needed' and have no latency.",
        f"Latency: from the change to the first decision that matches the new intent and holds for ≥ {hold_s:g} s within that "
        "intent's stretch; undetected changes are left out of mean/SD/median. "
        + ("All trials, those that stopped short included." if simulated else "All trials."),
        RUN_NOTE if simulated else RECORDED_RUN_NOTE,
        *extra_notes,
    )
    return Table(None, slug, caption, header, tuple(body), notes)


def methods_in(frame: pl.DataFrame) -> list[str]:
    """The methods of ``frame`` in the study's order (the fifth only where it ran)."""
    present = set(frame["method"].to_list())
    return [m for m in METHOD_ORDER if m in present]


def write_all(tables: list[Table], directory: str | Path, variant: str | None = None) -> list[Path]:
    written = []
    for table in tables:
        written += write_table(table, table_stem(directory, table.number, table.slug, variant))
    return written


# --- the verbs' entry points: read the evaluation files, write every table ---------------------------


def run_tables(
    out_dir: str | Path,
    closed_metrics: str | Path,
    closed_latencies: str | Path,
    closed_tests: str | Path,
    fixed_metrics: str | Path,
    fixed_tests: str | Path,
    speed_frames,
    switchfunc: str | Path | None = None,
    cv_variant: str | Path | None = None,
) -> list[Path]:
    """Tables 5–7, 9–11, 13–24, the tests between methods and the detection latencies.

    ``switchfunc``: SwitchFunc's parameter file; its values and fitting data go into the notes
    of the tables that show SwitchFunc (16–20, 22–24). ``cv_variant``: 2HMMs_CV's summary
    (``selection.json`` of train-variant), said in the notes of the tables that show it.
    """
    from pipeline.evaluation.evaluate import measured_speeds
    from pipeline.io.frames import read_frames
    from pipeline.recognize.factory import read_switchfunc, switchfunc_note
    from pipeline.core.fileio import read_parquet
    from pipeline.models.variant_file import cv_variant_note

    closed = read_parquet(closed_metrics)[0]
    fixed = read_parquet(fixed_metrics)[0]
    sf_only = (switchfunc_note(switchfunc),) if switchfunc else ()
    cv_note = (cv_variant_note(cv_variant),) if cv_variant else ()
    sf_note = sf_only + cv_note  # the tables that show every method
    tables = [per_trial_table(closed, m, t, sf_only if m == "SwitchFunc" else ()) for (m, t) in PER_TRIAL_TABLES]
    closed_notes = (SIM_NOTE, *sf_note)
    tables.append(
        summary_table(closed, "n_switches", 19, "switches", "Number of mode switching with different methods", 1, 2, notes=closed_notes)
    )
    tables.append(
        summary_table(closed, "accuracy", 20, "accuracy", "Accuracy of predictions with different methods", 100, 1, notes=closed_notes)
    )
    speeds = measured_speeds(read_frames(speed_frames))
    tables.append(speeds_table(speeds))
    force = None
    if switchfunc:
        fitted = read_switchfunc(switchfunc)
        force = (fitted.mu, fitted.sigma)
    tables.append(behaviour_table(speeds, closed, force))
    fast_slow_note = (
        "Fast ROTATION (robot held in rotation mode) and slow TRANSLATION (held in translation mode), "
        "replayed offline through every method.",
        *sf_note,
    )
    fast_slow_tasks = ("ROTATION", "TRANSLATION")
    tables.append(
        summary_table(
            fixed,
            "accuracy",
            22,
            "fast_slow_accuracy",
            "Accuracies in fast rotation and slow translation tasks",
            100,
            1,
            tasks=fast_slow_tasks,
            labels={"ROTATION": "Fast rotation", "TRANSLATION": "Slow translation"},
            notes=fast_slow_note,
        )
    )
    tables.append(fast_slow_trials_table(fixed, "ROTATION", sf_note))
    tables.append(fast_slow_trials_table(fixed, "TRANSLATION", sf_note))
    closed_tests_frame, closed_meta = read_parquet(closed_tests)
    fixed_tests_frame, fixed_meta = read_parquet(fixed_tests)
    tables.append(
        tests_table(
            closed_tests_frame,
            "welch_tests",
            "Tests between methods (Welch, paired t, Wilcoxon; Holm-corrected): accuracy and number of switches, per task and overall",
            "closed-loop",
            TASKS,
            float(closed_meta.get("alpha", 0.05)),
        )
    )
    tables.append(
        tests_table(
            fixed_tests_frame,
            "welch_tests_fast_slow",
            "Tests between methods in fast rotation and slow translation (Welch, paired t, Wilcoxon; Holm-corrected)",
            "fast rotation / slow translation",
            fast_slow_tasks,
            float(fixed_meta.get("alpha", 0.05)),
        )
    )
    latencies, latency_meta = read_parquet(closed_latencies)
    tables.append(latency_table(latencies, float(latency_meta.get("hold_s", 0.2)), cv_note))
    # The workflow declares EVAL_TABLES as this step's outputs: a table written here is listed there.
    stems = {table_stem(Path(out_dir), t.number, t.slug, None).name for t in tables}
    if stems != set(EVAL_TABLES):
        raise AssertionError(f"tables {sorted(stems ^ set(EVAL_TABLES))}: written by run_tables or listed in EVAL_TABLES, not both")
    return write_all(tables, out_dir)


def run_replay_agreement_table(predictions_path: str | Path, out_dir: str | Path, dataset: str) -> list[Path]:
    """Open-loop replay of a recording: switches and agreement with its recorded online decisions."""
    from pipeline.core.fileio import read_parquet
    from pipeline.recognize.replay import agreement

    predictions = read_parquet(predictions_path)[0]
    summary = agreement(predictions).sort("trial_id", "method")
    header = ("Trial", "Method", "Ticks", "Switches", "Share rotation (%)", "Recorded ticks", "Agreement with recorded (%)")
    body = tuple(
        (
            r["trial_id"],
            r["method"],
            str(r["n_ticks"]),
            str(r["n_switches"]),
            _f(100 * r["share_rotation"], 1),
            str(r["n_recorded"]),
            _f(100 * r["agreement"], 1) if r["n_recorded"] else "–",
        )
        for r in summary.iter_rows(named=True)
    )
    notes = (
        f"Every method replayed open loop over the {dataset} recording's 25 Hz frames. The HMM methods are compared "
        "with the recording's online 2-HMM decisions, SwitchFunc with its online switching-function decisions.",
    )
    if set(predictions["truth"].unique().to_list()) <= {"unknown", None}:
        notes += (
            "The recording holds no intent labels (intent 'unknown' at every tick): neither accuracy nor detection "
            "latency can be measured on it, only switches and agreement.",
        )
    table = Table(None, "replay_agreement", f"Open-loop replay of the {dataset} recording", header, body, notes)
    return write_all([table], out_dir, dataset)


MODEL_SOURCES = {
    "own": "trained on the dataset's own train-split windows (SwitchFunc fitted on the labelled ticks of its train-split trials)",
    "sim": "the simulation's models (trained on the simulated campaigns): sim-to-real",
}


def run_recorded_tables(
    metrics_path: str | Path, latencies_path: str | Path, tests_path: str | Path, out_dir: str | Path, dataset: str, source: str
) -> list[Path]:
    """A labelled recorded dataset replayed offline through methods with one source of models: accuracy
    and switches per method and task (as Tables 20 and 19), the tests between methods, detection latency.

    Files ``table_replay_{accuracy,switches,tests,latency}_<source>_<dataset>``.
    """
    from pipeline.core.fileio import read_parquet

    if source not in MODEL_SOURCES:
        raise ValueError(f"source: expected one of {sorted(MODEL_SOURCES)}, got {source!r}")
    metrics = read_parquet(metrics_path)[0]
    tests, tests_meta = read_parquet(tests_path)
    latencies, latency_meta = read_parquet(latencies_path)
    present = set(metrics["task"].to_list())
    tasks = tuple(t for t in TASKS if t in present) + tuple(sorted(present - set(TASKS)))
    trials = ", ".join(sorted(set(metrics["trial_id"].to_list())))
    where = (
        f"Recorded dataset {dataset}, replayed offline at 25 Hz over the frames of its test-split trials ({trials}: "
        "the trials its own models never saw), against their labels; ticks no label covers are not scored. The "
        f"robot's mode is as recorded: the recognizers decide, nothing acts on the robot. Models: {MODEL_SOURCES[source]}.",
    )
    tables = [
        summary_table(
            metrics,
            "accuracy",
            None,
            f"replay_accuracy_{source}",
            f"{dataset}: accuracy of every method's decisions against the labels ({source} models)",
            100,
            1,
            tasks=tasks,
            notes=where,
            simulated=False,
        ),
        summary_table(
            metrics,
            "n_switches",
            None,
            f"replay_switches_{source}",
            f"{dataset}: mode switches of every method ({source} models)",
            1,
            2,
            tasks=tasks,
            notes=where,
            simulated=False,
        ),
        tests_table(
            tests,
            f"replay_tests_{source}",
            f"{dataset}: tests between methods ({source} models; Welch, paired t, Wilcoxon; Holm-corrected)",
            f"{dataset} replay",
            tasks,
            float(tests_meta.get("alpha", 0.05)),
            simulated=False,
        ),
        latency_table(
            latencies,
            float(latency_meta.get("hold_s", 0.2)),
            where,
            f"replay_latency_{source}",
            f"{dataset}: detection latency per method and task ({source} models)",
            simulated=False,
        ),
    ]
    return write_all(tables, out_dir, dataset)
