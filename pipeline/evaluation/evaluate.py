"""Evaluation (DESIGN.md stages 6–7): recognizers in the loop and offline, metrics, t-tests.

- ``trial_metrics_table``: the per-trial metrics and detection latencies of predictions, with
  the trial's task, speed and how it ended (completed / abandoned) from the frames.
- ``run_evaluate``: those, and the tests between methods on the completed trials.
- ``measured_speeds``: Table 21's speeds, one per run (method × trial).

Recognizers and SwitchFunc's parameters come from :mod:`pipeline.recognize.factory`; the closed loop
(:mod:`pipeline.sim.closed_loop`), the offline replay (:mod:`pipeline.recognize.replay`) and the tables
(:mod:`pipeline.report.eval_tables`) are modules of their own.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import polars as pl

from pipeline.core.catalog import METHOD_ORDER, TICK_S
from pipeline.core.errors import PipelineError
from pipeline.core.fileio import read_parquet
from pipeline.io.frames import read_frames
from pipeline.evaluation.metrics import trial_ending, trial_metrics

RECOGNIZER_COLUMN = "meta_recognizer"  # who decided the robot's mode in a simulated recording
END_REASON_COLUMN = "meta_end_reason"  # the simulator's end reason per attempt (path_done / patience)
ATTEMPTS_COLUMN = "meta_n_attempts"  # the attempts the simulated trial planned (fewer reasons: the cap stopped it)
CEILING_COLUMN = "meta_force_ceiling"  # the force the simulated person learned to keep under ("" = none)


def recording_keys(frames: pl.DataFrame) -> list[str]:
    """Columns that tell one recording from another: ``trial_id``, and the recording's recognizer when
    known (closed-loop runs of different methods share trial ids)."""
    return ["trial_id"] + ([RECOGNIZER_COLUMN] if RECOGNIZER_COLUMN in frames.columns else [])


def _trial_info(frames: pl.DataFrame) -> dict[str, list[dict]]:
    """trial_id → one dict per recording of it: ``recognizer, task, speed, end_reason, n_attempts, force_ceiling``
    (None where absent)."""
    keys = recording_keys(frames)
    columns = [c for c in ("task", "speed", END_REASON_COLUMN, ATTEMPTS_COLUMN, CEILING_COLUMN) if c in frames.columns]
    grouped = frames.group_by(keys, maintain_order=True).agg(*[pl.col(c).cast(pl.String).first() for c in columns])
    info: dict[str, list[dict]] = {}
    for row in grouped.iter_rows(named=True):
        info.setdefault(row["trial_id"], []).append(
            {
                "recognizer": row.get(RECOGNIZER_COLUMN),
                "task": row.get("task"),
                "speed": row.get("speed"),
                "end_reason": row.get(END_REASON_COLUMN),
                "n_attempts": _attempts(row.get(ATTEMPTS_COLUMN)),
                "force_ceiling": row.get(CEILING_COLUMN),
            }
        )
    return info


def _attempts(value: str | None) -> int | None:
    """The planned attempts of a recording's metadata (validated as digits on ingest); None when absent."""
    return int(value) if value else None


def _recording_of(info: dict[str, list[dict]], method: str, trial_id: str) -> dict:
    """The recording a method's predictions of a trial were made on: the trial's only recording, or,
    when several share the trial id (closed loop), the one whose recognizer is ``method``."""
    candidates = info.get(trial_id, [])
    if len(candidates) <= 1:
        return candidates[0] if candidates else {}
    mine = [c for c in candidates if c["recognizer"] == method]
    if len(mine) != 1:
        raise PipelineError(
            "frames",
            "trial_id",
            f"expected one recording of trial {trial_id!r} by {method!r} among {len(candidates)} with that id, got {len(mine)}",
        )
    return mine[0]


def trial_metrics_table(predictions: pl.DataFrame, frames: pl.DataFrame, hold_s: float = 0.2) -> tuple[pl.DataFrame, pl.DataFrame]:
    """Per-trial metrics and every intent change of predictions against their trials' frames.

    Parameters
    ----------
    predictions : polars.DataFrame
        The predictions contract (``method, trial_id, tick, t_s, predicted, truth``).
    frames : polars.DataFrame
        Frames of the recordings the predictions were made on (task, speed, and the simulator's
        ``meta_end_reason`` / ``meta_n_attempts`` / ``meta_recognizer`` where present; a trial
        without an end reason, e.g. real data, counts as completed).

    Returns
    -------
    metrics : polars.DataFrame
        Per (method, trial): ``method, task, speed, trial_id, n_switches, run_time_s, error_s,
        accuracy, ended, stopped_at_s, force_ceiling`` — ``ended`` is ``completed``, ``abandoned``
        (the person gave up) or ``timed_out`` (the simulator's duration cap stopped the recording);
        ``stopped_at_s`` the trial clock (s) when the intent then turned to rest, or when the cap
        stopped it; NaN when completed (:func:`pipeline.evaluation.metrics.trial_ending`); ``force_ceiling`` the
        simulated person's learned ceiling (``rotation:11.067``; "" when none or not simulated).
    changes : polars.DataFrame
        ``method, task, trial_id, change, intent, change_needed, latency_s``: every intent change
        of the run (``change`` numbers them from 0 = onset); ``change_needed`` False where the
        decision in force already matched the new intent (latency NaN then; see
        :mod:`pipeline.evaluation.metrics`).
    """
    info = _trial_info(frames)
    rows, latencies = [], []
    for (method, trial_id), group in predictions.sort("method", "trial_id", "tick").group_by(["method", "trial_id"], maintain_order=True):
        decided = group["predicted"].to_numpy()
        intent = group["truth"].to_numpy()
        m = trial_metrics(decided, intent, hold_s)
        meta = _recording_of(info, method, trial_id)
        ended, stopped_at = trial_ending(meta.get("end_reason"), intent, group["t_s"].to_numpy(), meta.get("n_attempts"))
        task = meta.get("task") or ""
        rows.append(
            {
                "method": method,
                "task": task,
                "speed": meta.get("speed") or "",
                "trial_id": trial_id,
                "n_switches": m.n_switches,
                "run_time_s": m.run_time_s,
                "error_s": m.error_s,
                "accuracy": m.accuracy,
                "ended": ended,
                "stopped_at_s": stopped_at,
                "force_ceiling": meta.get("force_ceiling") or "",
            }
        )
        for k, change in enumerate(m.changes):
            latencies.append(
                {
                    "method": method,
                    "task": task,
                    "trial_id": trial_id,
                    "change": k,
                    "intent": change.intent,
                    "change_needed": change.change_needed,
                    "latency_s": change.latency_s,
                }
            )
    schema_m = {
        "method": pl.String,
        "task": pl.String,
        "speed": pl.String,
        "trial_id": pl.String,
        "n_switches": pl.Int64,
        "run_time_s": pl.Float64,
        "error_s": pl.Float64,
        "accuracy": pl.Float64,
        "ended": pl.String,
        "stopped_at_s": pl.Float64,
        "force_ceiling": pl.String,
    }
    schema_l = {
        "method": pl.String,
        "task": pl.String,
        "trial_id": pl.String,
        "change": pl.Int64,
        "intent": pl.String,
        "change_needed": pl.Boolean,
        "latency_s": pl.Float64,
    }
    return pl.DataFrame(rows, schema=schema_m), pl.DataFrame(latencies, schema=schema_l)


# --- stage entry points (the CLI verbs call these) --------------------------------------------


def run_evaluate(
    predictions_paths,
    frames_paths,
    out_metrics: str | Path,
    out_latencies: str | Path,
    out_tests: str | Path,
    hold_s: float = 0.2,
    alpha: float = 0.05,
    group: str = "task",
) -> pl.DataFrame:
    """Per-trial metrics, intent changes with latencies, and tests between methods of predictions files.

    The tests (:func:`pipeline.evaluation.stats.pairwise_tests`: Welch, paired t, Wilcoxon; accuracy and
    switches) use the completed trials only; Holm's correction runs within each metric's family
    of these files (e.g. the closed loop's 24 accuracy tests: 6 pairs × 3 tasks + Overall).
    """
    from pipeline.core.fileio import write_parquet
    from pipeline.evaluation.stats import completed_only, pairwise_tests

    predictions = pl.concat([read_parquet(p, ("method", "trial_id", "tick", "t_s", "predicted", "truth"))[0] for p in predictions_paths])
    frames = read_frames(frames_paths)
    metrics, latencies = trial_metrics_table(predictions, frames, hold_s)
    methods = [m for m in METHOD_ORDER if m in set(metrics["method"])]
    completed = completed_only(metrics)
    tests = pl.concat([pairwise_tests(completed, value, methods, group, alpha) for value in ("accuracy", "n_switches")])
    meta = {
        "hold_s": hold_s,
        "alpha": alpha,
        "tested": "completed trials",
        "correction": "holm per metric",
        "predictions": [Path(p).as_posix() for p in predictions_paths],
    }
    write_parquet(metrics, out_metrics, {"contract": "trial_metrics", **meta})
    write_parquet(latencies, out_latencies, {"contract": "latencies", **meta})
    write_parquet(tests, out_tests, {"contract": "method_tests", **meta})
    return metrics


def measured_speeds(frames: pl.DataFrame) -> pl.DataFrame:
    """Table 21: one speed per run, i.e. per recording (method × trial in the closed loop).

    Speed = |Δyaw| (rad, ROTATION) or the grip's displacement (m, otherwise) between the run's
    first and last tick (intent onset to the last non-rest tick, :mod:`pipeline.evaluation.metrics`) / run
    time. Closed-loop recordings of one trial id by different methods (``meta_recognizer``) are
    separate runs; a recording with fewer than 2 non-rest ticks has none.

    Returns ``trial_id, recognizer, task, setting, ended, speed`` (``recognizer`` null when the
    frames do not say; ``ended`` from :func:`pipeline.evaluation.metrics.trial_ending`).
    """
    keys = recording_keys(frames)
    rows = []
    for _, trial in frames.sort(*keys, "tick").group_by(keys, maintain_order=True):
        active = trial.filter(pl.col("intent").is_in(["rotation", "translation"]))
        if active.height < 2:
            continue
        duration = (active["t_s"][-1] - active["t_s"][0]) + TICK_S  # the last tick lasts one tick too
        task = trial["task"][0]
        if task == "ROTATION":
            speed = abs(active["yaw"][-1] - active["yaw"][0]) / duration
        else:
            speed = float(np.hypot(active["x"][-1] - active["x"][0], active["y"][-1] - active["y"][0])) / duration
        reason = trial[END_REASON_COLUMN][0] if END_REASON_COLUMN in trial.columns else None
        attempts = _attempts(trial[ATTEMPTS_COLUMN][0]) if ATTEMPTS_COLUMN in trial.columns else None
        ended, _ = trial_ending(reason, trial["intent"].cast(pl.String).to_numpy(), trial["t_s"].to_numpy(), attempts)
        rows.append(
            {
                "trial_id": trial["trial_id"][0],
                "recognizer": trial[RECOGNIZER_COLUMN][0] if RECOGNIZER_COLUMN in trial.columns else None,
                "task": task,
                "setting": trial["speed"][0],
                "ended": ended,
                "speed": speed,
            }
        )
    return pl.DataFrame(
        rows,
        schema={
            "trial_id": pl.String,
            "recognizer": pl.String,
            "task": pl.String,
            "setting": pl.String,
            "ended": pl.String,
            "speed": pl.Float64,
        },
    )
