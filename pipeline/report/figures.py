"""Every figure of the report from the pipeline's files: thesis chapter 4 (Figs. 29–35), grid heatmaps, latencies.

Each figure has a pure function on in-memory data (polars DataFrames, cell dicts) that returns a
:class:`matplotlib.figure.Figure`: single trials in :mod:`pipeline.report.trial_figures`, summaries
and latencies in :mod:`pipeline.report.summary_figures`, grid heatmaps in
:mod:`pipeline.report.selection_figures`; :func:`pipeline.report.figure_style.save_figure` writes
one as PNG and SVG, byte-identical on rerun. :func:`run_figures` (this module) reads the pipeline's
files, chooses the trials shown (:func:`representative_trial`) and writes every figure under
``reports/figures/`` with the names of DESIGN.md (``figure_NN_<slug>``, ``_kuka2016`` before the
extension for real-data variants, no number for figures the thesis does not have).

Figures are built on :class:`~matplotlib.figure.Figure` directly (never ``pyplot``), so no global
figure registry grows and the Agg canvas is used whatever backend the caller set.

File names
----------
=========================================  ==============================================
``figure_29_translation_4hmms``            a TRANSLATION trial with 4HMMs (thesis Fig. 29)
``figure_30_rotation_4hmms``               a ROTATION trial with 4HMMs (Fig. 30)
``figure_31_combined_4hmms``               a COMBINED trial with 4HMMs (Fig. 31)
``figure_32_fast_rotation_slow_translation``  every method on one fast-rotation and one slow-translation trial
``figure_33_switches``                     switches per task and method, mean ± sd over completed trials, Holm-corrected Welch stars
``figure_34_accuracy``                     accuracy per task and method
``figure_35_fast_slow_accuracy``           accuracy in fast rotation and slow translation
``figure_selection_<table slug>``          heatmap of Tables 4, 8, 12 (slug of ``THESIS_GRID_TABLES``)
``figure_selection_rottra_states_kuka2016``  Table 8 on the real kuka2016 sequences
``figure_latency_distributions``           detection latency per method and new intent
=========================================  ==============================================
"""

from __future__ import annotations

import contextlib
import json
import logging
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
from matplotlib.figure import Figure

from pipeline.core.errors import PipelineError
from pipeline.core.fileio import read_parquet
from pipeline.evaluation.stats import completed_only, pairwise_tests
from pipeline.models.grid import read_cell
from pipeline.report.grid_tables import THESIS_GRID_TABLES, GridTableSpec
from pipeline.report.figure_style import METHODS, as_text, save_figure
from pipeline.report.selection_figures import figure_selection_grid
from pipeline.report.summary_figures import figure_accuracy, figure_fast_slow_accuracy, figure_latencies, figure_switches
from pipeline.report.trial_figures import figure_fast_slow, figure_trial
from pipeline.core.catalog import FIGURE_STEMS, selection_figure_stem

log = logging.getLogger(__name__)

SELF_SELECTED, FAST, SLOW = "self_selected", "fast", "slow"  # the campaigns' speed settings

FIGURE_NUMBERS = {"TRANSLATION": 29, "ROTATION": 30, "COMBINED": 31}


def selection_stem(spec: GridTableSpec, variant: str | None = None) -> str:
    """``figure_selection_<slug>[_<variant>]``: the heatmap of a selection-grid table."""
    return selection_figure_stem(spec.slug, variant)


def _selected_cells(selection: Mapping[str, Any]) -> list[tuple[int, str]]:
    return [(entry["n_states"], entry["column"]) for entry in selection.get("selected", {}).values()]


# --- choosing the trials shown ----------------------------------------------------------------


def representative_trial(metrics: pl.DataFrame, *, task: str, speed: str | None, methods: Sequence[str]) -> str:
    """The trial of ``task`` (and ``speed``) with every method, whose mean accuracy is nearest the median.

    Ties go to the smaller trial id, so the choice is stable.
    """
    subset = metrics.filter(pl.col("task") == task)
    if speed is not None and "speed" in subset.columns:
        subset = subset.filter(pl.col("speed") == speed)
    subset = subset.filter(pl.col("method").is_in(list(methods)))
    per_trial = (
        subset.group_by("trial_id")
        .agg(pl.col("method").n_unique().alias("n"), pl.col("accuracy").mean().alias("accuracy"))
        .filter(pl.col("n") == len(set(methods)))
        .drop_nans("accuracy")
        .sort("trial_id")
    )
    if per_trial.height == 0:
        raise ValueError(f"no {task} trial{f' at {speed} speed' if speed else ''} has metrics of {list(methods)}")
    median = float(per_trial["accuracy"].median())
    distance = (per_trial["accuracy"] - median).abs().to_numpy()
    return str(per_trial["trial_id"][int(np.argmin(distance))])


# --- the edge ---------------------------------------------------------------------------------


def _read_all(paths: Sequence[Path], what: str, required: Sequence[str]) -> pl.DataFrame:
    frames = []
    for path in paths:
        frame, _ = read_parquet(path, required)
        frames.append(as_text(frame, "intent", "mode", "predicted", "truth", "method", "task", "speed", "trial_id"))
    if not frames:
        raise PipelineError(what, "", "expected at least one Parquet file, got none")
    return pl.concat(frames, how="diagonal_relaxed")


def _unique_ticks(frames: pl.DataFrame, paths: Sequence[Path]) -> pl.DataFrame:
    doubled = frames.group_by("trial_id", "tick").len().filter(pl.col("len") > 1)
    if doubled.height:
        trial_id = doubled.sort("trial_id", "tick")["trial_id"][0]
        raise PipelineError(
            ", ".join(str(p) for p in paths),
            "trial_id",
            f"expected each (trial_id, tick) once, got trial {trial_id!r} in several files "
            "(closed-loop runs of different methods share trial ids: pass one method's frames)",
        )
    return frames


def _speed_filter(metrics: pl.DataFrame, speeds: Sequence[str]) -> pl.DataFrame:
    if "speed" not in metrics.columns:
        return metrics
    return metrics.filter(pl.col("speed").is_in(list(speeds)))


@contextlib.contextmanager
def _closing(fig: Figure) -> Iterator[Figure]:
    try:
        yield fig
    finally:
        fig.clear()


def run_figures(
    out_dir: Path,
    *,
    frames: Sequence[Path],
    predictions: Sequence[Path],
    metrics: Sequence[Path],
    fast_slow_frames: Sequence[Path] = (),
    fast_slow_predictions: Sequence[Path] = (),
    latencies: Sequence[Path] = (),
    welch: Path | None = None,
    welch_fast_slow: Path | None = None,
    grids: Mapping[int, Sequence[Path]] | None = None,
    selections: Mapping[int, Sequence[Path]] | None = None,
    grid_real: Sequence[Path] = (),
    selection_real: Path | None = None,
    real_name: str = "kuka2016",
    trials: Mapping[str, str] | None = None,
) -> list[Path]:
    """Read the pipeline's files and write every figure (PNG + SVG) into ``out_dir``.

    Parameters
    ----------
    out_dir : Path
        Usually ``reports/figures``.
    frames, predictions : sequence of Path
        Frames and predictions of the closed-loop 4HMMs runs (Figs. 29–31), e.g.
        ``processed/sim/eval_<task>/4HMMs/frames.parquet`` and
        ``processed/sim/eval/closed_loop/eval_<task>/4HMMs.parquet``. Several files are concatenated;
        a (trial_id, tick) that occurs twice is refused (closed-loop runs of different methods
        share trial ids, so pass one method's frames only).
    metrics, latencies : sequence of Path
        Trial metrics and detection latencies. Self-selected trials (``speed ==
        "self_selected"``) feed Figs. 29–31, 33, 34 and the latency figure; fast rotation and
        slow translation (``speed`` ``"fast"``/``"slow"``) Figs. 32, 35.
    fast_slow_frames, fast_slow_predictions : sequence of Path
        The fixed-mode fast-rotation and slow-translation trials, replayed by every method
        (Fig. 32): ``processed/sim/<campaign>/frames.parquet``, ``processed/sim/eval/fixed/<campaign>.parquet``.
    welch : Path, optional
        :func:`pipeline.evaluation.stats.pairwise_tests` of the self-selected trials (``metric`` accuracy and
        n_switches); computed from the completed trials of ``metrics`` when not given.
    welch_fast_slow : Path, optional
        The same for the fast/slow trials (accuracy); computed from ``metrics`` when not given.
    grids : mapping of table number → cell.json paths
        Tables 4, 8, 12 (:data:`pipeline.report.grid_tables.THESIS_GRID_TABLES`).
    selections : mapping of table number → selection.json paths, optional
        Outlines the selected cells.
    grid_real, selection_real, real_name
        Table 8 on the sequences of the real dataset ``real_name`` (a kuka2016 dataset);
        its heatmap is ``figure_selection_rottra_states_<real_name>``.
    trials : mapping, optional
        Trial ids to show instead of the representative ones: keys ``TRANSLATION``, ``ROTATION``,
        ``COMBINED``, ``fast``, ``slow``.

    Returns
    -------
    list of Path
        Every file written, PNG then SVG per figure, in the order above. A figure whose input is
        missing (e.g. no fast/slow trials) is skipped with a log line, never half-written.
    """
    out_dir = Path(out_dir)
    trials = dict(trials or {})
    written: list[Path] = []

    def emit(fig: Figure, stem: str) -> None:
        with _closing(fig):
            written.extend(save_figure(fig, out_dir / stem))

    metrics_all = _read_all(metrics, "metrics", ("method", "task", "trial_id", "n_switches", "accuracy"))
    methods = [m for m in METHODS if m in set(metrics_all["method"].unique().to_list())]
    self_selected = _speed_filter(metrics_all, (SELF_SELECTED,))
    fast_slow = _speed_filter(metrics_all, (FAST, SLOW)) if "speed" in metrics_all.columns else metrics_all.clear()
    fast_slow = (
        fast_slow.filter(
            ((pl.col("task") == "ROTATION") & (pl.col("speed") == FAST)) | ((pl.col("task") == "TRANSLATION") & (pl.col("speed") == SLOW))
        )
        if fast_slow.height
        else fast_slow
    )

    frame_columns = ("trial_id", "tick", "t_s", "fx", "ty", "tz", "x", "y", "yaw", "intent")
    prediction_columns = ("method", "trial_id", "tick", "predicted")
    if frames and predictions:
        frames_all = _unique_ticks(_read_all(frames, "frames", frame_columns), frames)
        predictions_all = _read_all(predictions, "predictions", prediction_columns)
        for task in ("TRANSLATION", "ROTATION", "COMBINED"):
            try:
                trial_id = trials.get(task) or representative_trial(self_selected, task=task, speed=SELF_SELECTED, methods=("4HMMs",))
                fig = figure_trial(
                    frames_all,
                    predictions_all,
                    trial_id,
                    method="4HMMs",
                    title=f"Figure {FIGURE_NUMBERS[task]}: {task} task with 4HMMs (trial {trial_id})",
                )
            except ValueError as exc:
                log.warning("%s not drawn: %s", FIGURE_STEMS[task], exc)
                continue
            emit(fig, FIGURE_STEMS[task])
    if fast_slow_frames and fast_slow_predictions:
        fs_frames = _unique_ticks(_read_all(fast_slow_frames, "fast_slow_frames", frame_columns), fast_slow_frames)
        fs_predictions = _read_all(fast_slow_predictions, "fast_slow_predictions", prediction_columns)
        try:
            cases = {}
            for label, task, speed in (("Fast rotation", "ROTATION", FAST), ("Slow translation", "TRANSLATION", SLOW)):
                trial_id = trials.get(speed) or representative_trial(fast_slow, task=task, speed=speed, methods=methods)
                cases[label] = (fs_frames, fs_predictions, trial_id)
            emit(figure_fast_slow(cases, methods=methods, title="Figure 32: fast rotation and slow translation"), FIGURE_STEMS["fast_slow"])
        except ValueError as exc:
            log.warning("%s not drawn: %s", FIGURE_STEMS["fast_slow"], exc)

    if welch is not None:
        welch_self = _read_all([welch], "welch", ("metric", "task", "method_a", "method_b", "p"))
    else:
        welch_self = pl.concat([pairwise_tests(completed_only(self_selected), value, methods) for value in ("accuracy", "n_switches")])
    if self_selected.height:
        emit(figure_switches(self_selected, welch_self), FIGURE_STEMS["switches"])
        emit(figure_accuracy(self_selected, welch_self), FIGURE_STEMS["accuracy"])
    if fast_slow.height:
        welch_fs = (
            _read_all([welch_fast_slow], "welch_fast_slow", ("task", "method_a", "method_b", "p"))
            if welch_fast_slow is not None
            else pairwise_tests(completed_only(fast_slow), "accuracy", methods)
        )
        emit(figure_fast_slow_accuracy(fast_slow, welch_fs), FIGURE_STEMS["fast_slow_accuracy"])
    else:
        log.warning("%s not drawn: no fast-rotation or slow-translation trials in the metrics", FIGURE_STEMS["fast_slow_accuracy"])

    def selected(paths: Sequence[Path] | Path | None) -> list[tuple[int, str]]:
        if paths is None:
            return []
        out = []
        for path in [paths] if isinstance(paths, Path) else paths:
            out.extend(_selected_cells(json.loads(Path(path).read_text(encoding="utf-8"))))
        return out

    for number, paths in sorted((grids or {}).items()):
        spec = THESIS_GRID_TABLES[number]
        cells = [read_cell(path) for path in paths]
        if cells:
            emit(
                figure_selection_grid(
                    cells,
                    spec,
                    selected=selected((selections or {}).get(number)),
                    title=f"Table {number}: balanced test accuracy of the {cells[0]['method']} grid",
                ),
                selection_stem(spec),
            )
    if grid_real:
        spec = THESIS_GRID_TABLES[8]
        cells = [read_cell(path) for path in grid_real]
        emit(
            figure_selection_grid(
                cells, spec, selected=selected(selection_real), title=f"Table 8 on the real {real_name} sequences: balanced test accuracy"
            ),
            selection_stem(spec, real_name),
        )

    if latencies:
        latency_table = _read_all(latencies, "latencies", ("method", "intent", "latency_s"))
        emit(figure_latencies(latency_table, methods=methods or METHODS), FIGURE_STEMS["latencies"])
    return written
