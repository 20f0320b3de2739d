"""Thesis-style figures (chapter 4, Figs. 29–35), selection-grid heatmaps and detection latencies.

Each figure has a pure function on in-memory data (polars DataFrames, cell dicts) that returns a
:class:`matplotlib.figure.Figure`; :func:`save_figure` writes it as PNG and SVG, byte-identical on
rerun; :func:`run_figures` reads the pipeline's files and writes every figure under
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
import functools
import json
import logging
from collections.abc import Iterator, Mapping, Sequence
from fractions import Fraction
from pathlib import Path
from typing import Any, Literal

import numpy as np
import polars as pl
from matplotlib import rc_context
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from pipeline.core.catalog import METHOD_COLOURS, METHOD_ORDER
from pipeline.core.errors import PipelineError
from pipeline.core.fileio import atomic_path, read_parquet
from pipeline.core.catalog import TICK_S
from pipeline.evaluation.metrics import trial_metrics
from pipeline.models.grid import balanced_accuracy, read_cell
from pipeline.report.grid_tables import THESIS_GRID_TABLES, GridTableSpec, format_percent
from pipeline.evaluation.stats import OVERALL, completed_only, pairwise_tests

log = logging.getLogger(__name__)

METHODS: tuple[str, ...] = METHOD_ORDER
TASKS: tuple[str, ...] = ("ROTATION", "TRANSLATION", "COMBINED")
SELF_SELECTED, FAST, SLOW = "self_selected", "fast", "slow"  # the campaigns' speed settings
# The thesis' time-series figures code the decision as 0 = translation, 1 = rotation.
DECISION_CODE: dict[str, float] = {"translation": 0.0, "rotation": 1.0}
LEVER_M = 0.571  # R to H along the board (thesis section 3.1: the board is 571 mm long)
# Grips and wrench features: the colours of the Rerun recordings (pipeline.report.recording).
COLOUR_ROBOT = "#1F77B4"
COLOUR_PERSON = "#FF7F0E"
COLOUR_INTENT = "#3A3A3A"
COLOUR_ERROR = "#D62728"
FEATURE_COLOURS = {"fx": "#1F77B4", "ty": "#9467BD", "tz": "#2CA02C"}
HASH_SALT = "comanip-intent"

# Fixed style, so a figure does not depend on the user's matplotlibrc.
STYLE: dict[str, Any] = {
    "font.family": "DejaVu Sans",
    "font.size": 9.0,
    "axes.titlesize": 10.0,
    "axes.labelsize": 9.0,
    "legend.fontsize": 8.0,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "figure.dpi": 100.0,
    "savefig.dpi": 150.0,
    "svg.hashsalt": HASH_SALT,  # SVG element ids are hashed from this; fixed → same ids each run
    "svg.fonttype": "path",
    "path.simplify": True,
}

FIGURE_STEMS: dict[str, str] = {
    "TRANSLATION": "figure_29_translation_4hmms",
    "ROTATION": "figure_30_rotation_4hmms",
    "COMBINED": "figure_31_combined_4hmms",
    "fast_slow": "figure_32_fast_rotation_slow_translation",
    "switches": "figure_33_switches",
    "accuracy": "figure_34_accuracy",
    "fast_slow_accuracy": "figure_35_fast_slow_accuracy",
    "latencies": "figure_latency_distributions",
}
FIGURE_NUMBERS = {"TRANSLATION": 29, "ROTATION": 30, "COMBINED": 31}


def selection_stem(spec: GridTableSpec, variant: str | None = None) -> str:
    """``figure_selection_<slug>[_<variant>]``: the heatmap of a selection-grid table."""
    return f"figure_selection_{spec.slug}" + (f"_{variant}" if variant else "")


def _styled(fn):
    """Build the figure under :data:`STYLE` (rcParams are read when artists are created)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with rc_context(STYLE):
            return fn(*args, **kwargs)

    return wrapper


def method_colour(method: str) -> str:
    """The method's colour; grey for a method outside :data:`METHODS`."""
    return METHOD_COLOURS.get(method, "#7F7F7F")


# --- saving -----------------------------------------------------------------------------------


def save_figure(fig: Figure, stem: str | Path) -> tuple[Path, Path]:
    """Write ``<stem>.png`` and ``<stem>.svg`` atomically; same figure → same bytes.

    PNG: the ``Software`` text chunk (matplotlib's version string) is dropped; Agg writes no
    time. SVG: no ``dc:date``, and element ids come from the fixed ``svg.hashsalt``.
    """
    stem = Path(stem)
    png, svg = stem.with_name(stem.name + ".png"), stem.with_name(stem.name + ".svg")
    with rc_context(STYLE):
        with atomic_path(png) as tmp:
            fig.savefig(tmp, format="png", metadata={"Software": None})
        with atomic_path(svg) as tmp:
            fig.savefig(tmp, format="svg", metadata={"Date": None})
    return png, svg


# --- one trial: figures 29–31 -----------------------------------------------------------------


def _as_text(frame: pl.DataFrame, *columns: str) -> pl.DataFrame:
    return frame.with_columns(pl.col(c).cast(pl.String) for c in columns if c in frame.columns)


def grip_paths(frames: pl.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Positions of the robot's grip R and the person's grip H in the base frame.

    R is the flange position ``(x, y)``; H is R + :data:`LEVER_M` along the flange x axis, which
    points along the board towards the person (DESIGN.md, the MCAP contract).

    Returns
    -------
    robot, person : ndarray, shape (n_ticks, 2), m
    """
    robot = frames.select("x", "y").to_numpy().astype(float)
    yaw = frames["yaw"].to_numpy().astype(float)
    person = robot + LEVER_M * np.column_stack([np.cos(yaw), np.sin(yaw)])
    return robot, person


def _code(values: Sequence[str | None]) -> np.ndarray:
    """0 = translation, 1 = rotation; rest, unknown and missing are NaN (gaps in the plot)."""
    return np.array([DECISION_CODE.get(v, np.nan) if v is not None else np.nan for v in values], dtype=float)


def _trial_decisions(frames: pl.DataFrame, predictions: pl.DataFrame, method: str, trial_id: str) -> pl.DataFrame:
    """Frames of one trial joined with one method's decisions, by tick (left join: every frame)."""
    trial = _as_text(frames.filter(pl.col("trial_id") == trial_id), "intent", "mode").sort("tick")
    if trial.height == 0:
        raise ValueError(f"no frames of trial {trial_id!r}")
    decided = _as_text(predictions.filter((pl.col("trial_id") == trial_id) & (pl.col("method") == method)),
                       "predicted").select("tick", "predicted")
    if decided.height == 0:
        raise ValueError(f"no predictions of {method!r} for trial {trial_id!r}")
    return trial.join(decided, on="tick", how="left", maintain_order="left")


def _plot_decision(ax, t_s: np.ndarray, intent: Sequence[str], predicted: Sequence[str | None], colour: str,
                   *, legend: bool) -> float:
    """Intent (thick grey) and decision (method colour) as steps; ticks in error shaded. Returns accuracy."""
    intent_code, decided_code = _code(intent), _code(predicted)
    wrong = np.isfinite(intent_code) & (decided_code != intent_code)
    ax.fill_between(t_s, -0.12, 1.12, where=wrong, step="post", color=COLOUR_ERROR, alpha=0.15, linewidth=0,
                    label="error")
    ax.step(t_s, intent_code, where="post", color=COLOUR_INTENT, linewidth=3.2, alpha=0.35, label="intent")
    ax.step(t_s, decided_code, where="post", color=colour, linewidth=1.3, label="decision")
    ax.set_ylim(-0.15, 1.15)
    ax.set_yticks([0, 1], ["0 translation", "1 rotation"])
    ax.grid(axis="y", visible=False)
    if legend:
        ax.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncols=3, frameon=False, borderaxespad=0.1)
    decided = np.array([p if p is not None else "none" for p in predicted])
    return trial_metrics(decided, np.asarray(intent)).accuracy


@_styled
def figure_trial(frames: pl.DataFrame, predictions: pl.DataFrame, trial_id: str, *, method: str = "4HMMs",
                 title: str | None = None) -> Figure:
    """A trial with one method (thesis Figs. 29–31).

    Left, over time: the wrench features (Fx in N; Ty, Tz in N·m, calibrated, flange frame) and
    the decision against the intent (0 = translation, 1 = rotation; rest is a gap). Right: the
    paths of both grips in the plane, with the board drawn once a second.

    Parameters
    ----------
    frames : polars.DataFrame
        The frames contract (at least ``trial_id, tick, t_s, fx, ty, tz, x, y, yaw, intent``).
    predictions : polars.DataFrame
        The predictions contract (``method, trial_id, tick, predicted``).
    trial_id, method : str
    title : str, optional
        Figure title; default names the task, the method and the trial.
    """
    trial = _trial_decisions(frames, predictions, method, trial_id)
    t_s = trial["t_s"].to_numpy()
    fig = Figure(figsize=(11.0, 5.6), layout="constrained")
    # Two subfigures, so the legend under the path does not shorten the time-series panels.
    left, right = fig.subfigures(1, 2, width_ratios=(1.75, 1.0))
    grid = left.add_gridspec(3, 1, height_ratios=(1.0, 1.0, 0.8))
    ax_force = left.add_subplot(grid[0])
    ax_torque = left.add_subplot(grid[1], sharex=ax_force)
    ax_decision = left.add_subplot(grid[2], sharex=ax_force)
    ax_path = right.add_subplot()

    ax_force.plot(t_s, trial["fx"].to_numpy(), color=FEATURE_COLOURS["fx"], linewidth=1.0, label="Fx")
    ax_force.set_ylabel("force (N)")
    for feature in ("ty", "tz"):
        ax_torque.plot(t_s, trial[feature].to_numpy(), color=FEATURE_COLOURS[feature], linewidth=1.0,
                       label=feature.capitalize())
    ax_torque.set_ylabel("torque (N·m)")
    for ax in (ax_force, ax_torque):
        ax.axhline(0.0, color="black", linewidth=0.6, alpha=0.5)
        ax.tick_params(labelbottom=False)
        # Legends above the panel, right-aligned: inside, they hid the data wherever they sat.
        ax.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncols=2, frameon=False, borderaxespad=0.1)
    accuracy = _plot_decision(ax_decision, t_s, trial["intent"].to_list(), trial["predicted"].to_list(),
                              method_colour(method), legend=True)
    ax_decision.set_xlabel("time (s)")
    ax_decision.set_xlim(t_s[0], t_s[-1])
    ax_force.set_title("Force at the robot's grip R (flange frame)", loc="left")
    ax_torque.set_title("Torques at R", loc="left")
    ax_decision.set_title(f"{method}: accuracy {100 * accuracy:.1f} %", loc="left")

    robot, person = grip_paths(trial)
    every = max(1, int(round(1.0 / TICK_S)))
    for i in range(0, len(robot), every):
        ax_path.plot([robot[i, 0], person[i, 0]], [robot[i, 1], person[i, 1]], color="#8C6D46", alpha=0.25,
                     linewidth=0.8, zorder=1)
    for i, style in ((0, "-"), (len(robot) - 1, "--")):
        ax_path.plot([robot[i, 0], person[i, 0]], [robot[i, 1], person[i, 1]], color="#8C6D46", linewidth=2.2,
                     linestyle=style, zorder=2, label="board at start" if i == 0 else "board at end")
    ax_path.plot(robot[:, 0], robot[:, 1], color=COLOUR_ROBOT, linewidth=1.6, label="robot grip R", zorder=3)
    ax_path.plot(person[:, 0], person[:, 1], color=COLOUR_PERSON, linewidth=1.6, label="person's grip H", zorder=3)
    for points, colour in ((robot, COLOUR_ROBOT), (person, COLOUR_PERSON)):
        ax_path.plot(*points[0], marker="o", color=colour, markersize=6, zorder=4)
        ax_path.plot(*points[-1], marker="s", color=colour, markersize=6, zorder=4)
    ax_path.set_aspect("equal", adjustable="datalim")
    ax_path.set_xlabel("x (m, base frame)")
    ax_path.set_ylabel("y (m, base frame)")
    ax_path.set_title("Paths in the plane (○ start, □ end)", loc="left")
    # Below the plot: a legend inside sat on the board lines, whatever the path's shape.
    ax_path.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncols=2, frameon=False)
    task = str(trial["task"][0]) if "task" in trial.columns else ""
    fig.suptitle(title or f"{task} task with {method}, trial {trial_id}".strip(), fontsize=11, x=0.01,
                 horizontalalignment="left")
    return fig


@_styled
def figure_fast_slow(cases: Mapping[str, tuple[pl.DataFrame, pl.DataFrame, str]], *,
                     methods: Sequence[str] = METHODS, title: str | None = None) -> Figure:
    """The methods' decisions on the same trials, stacked (thesis Fig. 32).

    Parameters
    ----------
    cases : mapping of column title → (frames, predictions, trial_id)
        Thesis order: ``{"Fast rotation": ..., "Slow translation": ...}``; one column each.
    methods : sequence of str
        One row each, top to bottom.
    """
    if not cases:
        raise ValueError("cases must not be empty")
    fig = Figure(figsize=(5.2 * len(cases) + 1.0, 1.35 * len(methods) + 1.4), layout="constrained")
    panels = fig.subfigures(1, len(cases), squeeze=False)[0]
    first_axes = None
    for column, (panel, (label, (frames, predictions, trial_id))) in enumerate(zip(panels, cases.items())):
        axes = panel.subplots(len(methods), 1, sharex=True, squeeze=False)[:, 0]
        first_axes = first_axes if first_axes is not None else axes[0]
        for ax, method in zip(axes, methods):
            trial = _trial_decisions(frames, predictions, method, trial_id)
            t_s = trial["t_s"].to_numpy()
            accuracy = _plot_decision(ax, t_s, trial["intent"].to_list(), trial["predicted"].to_list(),
                                      method_colour(method), legend=False)
            # Method and accuracy as the panel's title: inside the axes they covered the steps.
            ax.set_title(f"{method}: accuracy {100 * accuracy:.1f} %", loc="left", fontsize=8.5,
                         color=method_colour(method), fontweight="bold", pad=2.0)
            ax.set_xlim(t_s[0], t_s[-1])
            if column:
                ax.tick_params(labelleft=False)
        axes[-1].set_xlabel("time (s)")
        panel.suptitle(f"{label} (trial {trial_id})", x=0.02, horizontalalignment="left", fontsize=10)
    handles, labels = first_axes.get_legend_handles_labels()
    relabel = {"error": "decision ≠ intent", "decision": "decision (colour of the method)"}
    fig.legend(handles, [relabel.get(lab, lab) for lab in labels],
               loc="outside lower center", ncols=3)
    fig.suptitle(title or "Decisions of every method on the same trials", fontsize=11, x=0.01,
                 horizontalalignment="left")
    return fig


# --- summaries with significance: figures 33–35 -----------------------------------------------


def stars(p: float) -> str:
    """``*`` p < 0.05, ``**`` p < 0.01, ``***`` p < 0.001 (the figures pass Holm-corrected Welch p)."""
    if not np.isfinite(p):
        return ""
    return "***" if p < 0.001 else "**" if p < 0.01 else "*" if p < 0.05 else ""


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


@_styled
def figure_summary_bars(metrics: pl.DataFrame, value: str, welch: pl.DataFrame, *,
                        groups: Sequence[tuple[str, str]], ylabel: str, title: str, scale: float = 1.0,
                        better: Literal["higher", "lower"] = "higher", brackets: Literal["all", "best"] = "all",
                        methods: Sequence[str] = METHODS, ylim: tuple[float, float] | None = None) -> Figure:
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
            ax.bar(x, mean, width * 0.92, yerr=sd, color=method_colour(method), edgecolor="white", linewidth=0.5,
                   error_kw={"elinewidth": 1.0, "capsize": 3, "capthick": 1.0, "ecolor": "#222222"},
                   label=method if method not in legend_done else None, zorder=2)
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
            for b in present[i + 1:]:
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
            ax.plot([xa, xa, xb, xb], [y - 0.25 * step, y, y, y - 0.25 * step], color="#222222", linewidth=0.8,
                    zorder=3)
            ax.text((xa + xb) / 2, y - 0.05 * step, mark, horizontalalignment="center", verticalalignment="bottom",
                    fontsize=9, zorder=3)
            highest = max(highest, y + 0.6 * step)
    for x in empty:
        ax.text(x, y_low + 0.03 * span, "no completed trial", rotation=90, horizontalalignment="center",
                verticalalignment="bottom", fontsize=7, color="#555555", zorder=3)
    for x, label in partial:
        # on a light box: readable on every bar colour, and on a bar of height 0
        ax.text(x, y_low + 0.02 * span, label, horizontalalignment="center", verticalalignment="bottom",
                fontsize=6.5, color="#222222", zorder=4,
                bbox={"boxstyle": "round,pad=0.15", "facecolor": "white", "edgecolor": "none", "alpha": 0.8})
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
    fig.legend([h for h, _ in ordered], [lab for _, lab in ordered], loc="outside right upper", title="method",
               frameon=False)
    fig.supxlabel("bars: mean ± sd over the completed trials; k/n at a bar's foot: completed of all trials\n"
                  "a coloured line at 0: mean 0; no bar: no completed trial, not ranked\nbrackets: Welch's t-test, Holm-corrected per metric, "
                  "* p < 0.05, ** p < 0.01, *** p < 0.001" + (" (pairs with the best method)" if brackets == "best" else ""),
                  fontsize=7.5, color="#444444", x=0.99, horizontalalignment="right", multialignment="right")
    ax.set_title(title, loc="left")
    return fig


def figure_switches(metrics: pl.DataFrame, welch: pl.DataFrame, **kwargs) -> Figure:
    """Thesis Fig. 33: mode switches per task and method (self-selected speed), completed trials (:func:`figure_summary_bars`)."""
    groups = [(task, task) for task in TASKS] + [(OVERALL, OVERALL)]
    return figure_summary_bars(metrics, "n_switches", welch, groups=groups, ylabel="mode switches per trial",
                               title="Number of mode switches with different methods", better="lower", **kwargs)


def figure_accuracy(metrics: pl.DataFrame, welch: pl.DataFrame, **kwargs) -> Figure:
    """Thesis Fig. 34: accuracy per task and method (self-selected speed), in %, completed trials."""
    groups = [(task, task) for task in TASKS] + [(OVERALL, OVERALL)]
    return figure_summary_bars(metrics, "accuracy", welch, groups=groups, ylabel="accuracy (%)", scale=100.0,
                               title="Accuracy of recognition with different methods", better="higher",
                               ylim=(0.0, 100.0), **kwargs)


def figure_fast_slow_accuracy(metrics: pl.DataFrame, welch: pl.DataFrame, **kwargs) -> Figure:
    """Thesis Fig. 35: accuracy in fast rotation (ROTATION trials) and slow translation (TRANSLATION), in %, completed trials."""
    groups = [("ROTATION", "Fast rotation"), ("TRANSLATION", "Slow translation"), (OVERALL, OVERALL)]
    return figure_summary_bars(metrics, "accuracy", welch, groups=groups, ylabel="accuracy (%)", scale=100.0,
                               title="Accuracy in fast rotation and slow translation", better="higher",
                               ylim=(0.0, 100.0), **kwargs)


# --- selection grids --------------------------------------------------------------------------


@_styled
def figure_selection_grid(cells: Sequence[Mapping[str, Any]], spec: GridTableSpec, *, title: str | None = None,
                          selected: Sequence[tuple[int, str]] = ()) -> Figure:
    """Heatmap of a model-selection grid (thesis Tables 4, 8, 12): balanced test accuracy per cell, in %.

    Parameters
    ----------
    cells : sequence of cell mappings (``cell.json`` contents: ``column, n_states, n_correct, n_test``)
    spec : GridTableSpec
        The table's layout (``THESIS_GRID_TABLES[number]``): its columns and headings.
    selected : sequence of (n_states, column)
        Cells to outline as the selected model(s).
    """
    # The table's columns, then any a configured grid adds (other window lengths), headed by their key.
    keys = [key for key, _ in spec.columns if key in {cell["column"] for cell in cells}]
    keys += sorted({cell["column"] for cell in cells} - set(keys), key=lambda k: (not k.isdigit(), int(k) if k.isdigit() else 0, k))
    grid: dict[tuple[int, str], Fraction] = {}
    for cell in cells:
        grid[(cell["n_states"], cell["column"])] = balanced_accuracy(cell)
    if not grid:
        raise ValueError("cells must not be empty")
    states = sorted({n for n, _ in grid})
    values = np.full((len(states), len(keys)), np.nan)
    for (n, key), accuracy in grid.items():
        values[states.index(n), keys.index(key)] = float(accuracy) * 100
    finite = values[np.isfinite(values)]
    # Colour scale from a round number below the worst cell to 100 %, at least 10 points wide:
    # scaled min-to-max, 95 % and 97.5 % looked as far apart as 50 % and 100 %.
    high = 100.0
    low = min(5.0 * np.floor(float(finite.min()) / 5.0), high - 10.0)
    width = 2.2 + 0.95 * len(keys) + (1.2 if len(keys) < 3 else 0.0)
    fig = Figure(figsize=(max(4.6, width), 0.5 * len(states) + 1.9), layout="constrained")
    ax = fig.add_subplot()
    ax.grid(visible=False)
    image = ax.imshow(values, cmap="viridis", vmin=low, vmax=high, aspect="auto")
    for r, n in enumerate(states):
        for c, key in enumerate(keys):
            if (n, key) not in grid:
                ax.text(c, r, "—", horizontalalignment="center", verticalalignment="center", color="#666666")
                continue
            shade = (values[r, c] - low) / (high - low)
            ax.text(c, r, format_percent(grid[(n, key)]), horizontalalignment="center", verticalalignment="center",
                    fontsize=9, color="black" if shade > 0.55 else "white",
                    fontweight="bold" if (n, key) in set(selected) else "normal")
    for n, key in selected:
        if n in states and key in keys:
            ax.add_patch(Rectangle((keys.index(key) - 0.5, states.index(n) - 0.5), 1, 1, fill=False,
                                   edgecolor="#D62728", linewidth=2.5))
    # Table 8 has one column headed "Accuracy (%)": on a heatmap its key (the window) says more.
    named = dict(spec.columns)
    headings = [f"L = {key}" if named.get(key, "Accuracy").startswith("Accuracy") and spec.number == 8
                else named.get(key, key) for key in keys]
    ax.set_xticks(range(len(keys)), headings)
    ax.set_yticks(range(len(states)), [str(n) for n in states])
    ax.set_ylabel("number of states")
    by_mode = all(not key.isdigit() for key in keys)
    ax.set_xlabel("robot mode of the training data" if by_mode else "sequence length L (ticks of 40 ms)")
    ax.spines[:].set_visible(False)
    bar = fig.colorbar(image, ax=ax, shrink=0.9)
    bar.set_label("balanced test accuracy (%)")
    fig.suptitle(title or f"Table {spec.number}: balanced test accuracy", fontsize=10, x=0.02, horizontalalignment="left",
                 wrap=True)
    if selected:
        ax.set_title("red box: selected model", loc="left", fontsize=8, color="#D62728")
    return fig


def _selected_cells(selection: Mapping[str, Any]) -> list[tuple[int, str]]:
    return [(entry["n_states"], entry["column"]) for entry in selection.get("selected", {}).values()]


# --- detection latencies ----------------------------------------------------------------------


@_styled
def figure_latencies(latencies: pl.DataFrame, *, methods: Sequence[str] = METHODS,
                     title: str | None = None) -> Figure:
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
    latencies = _as_text(latencies, "intent")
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
                box = ax.boxplot([detected], positions=[m], widths=0.55, showfliers=False, patch_artist=True,
                                 medianprops={"color": "black", "linewidth": 1.4})
                for patch in box["boxes"]:
                    patch.set(facecolor=colour, alpha=0.35, edgecolor=colour)
                for part in ("whiskers", "caps"):
                    for line in box[part]:
                        line.set(color=colour)
                ax.scatter(m + jitter.uniform(-0.18, 0.18, len(detected)), detected, s=9, color=colour,
                           edgecolor="none", alpha=0.8, zorder=3)
            missed = int(len(values) - len(detected))
            labels.append(f"{method}\nn = {len(values)}" + (f"\nmissed {missed}" if missed else "")
                          + (f"\nno change\nneeded {not_needed}" if not_needed else ""))
        ax.set_xticks(range(len(methods)), labels)
        ax.set_xlim(-0.6, len(methods) - 0.4)
        ax.grid(axis="x", visible=False)
        ax.set_title(f"change to {intent}", loc="left")
        ax.set_ylim(0.0, top)
    axes[0].set_ylabel("detection latency (s)")
    fig.suptitle(title or "Detection latency: from a change of intent that needed a new decision to a held correct "
                 "decision", fontsize=11,
                 x=0.01, horizontalalignment="left")
    return fig


# --- choosing the trials shown ----------------------------------------------------------------


def representative_trial(metrics: pl.DataFrame, *, task: str, speed: str | None, methods: Sequence[str]) -> str:
    """The trial of ``task`` (and ``speed``) with every method, whose mean accuracy is nearest the median.

    Ties go to the smaller trial id, so the choice is stable.
    """
    subset = metrics.filter(pl.col("task") == task)
    if speed is not None and "speed" in subset.columns:
        subset = subset.filter(pl.col("speed") == speed)
    subset = subset.filter(pl.col("method").is_in(list(methods)))
    per_trial = (subset.group_by("trial_id").agg(pl.col("method").n_unique().alias("n"),
                                                 pl.col("accuracy").mean().alias("accuracy"))
                 .filter(pl.col("n") == len(set(methods))).drop_nans("accuracy").sort("trial_id"))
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
        frames.append(_as_text(frame, "intent", "mode", "predicted", "truth", "method", "task", "speed", "trial_id"))
    if not frames:
        raise PipelineError(what, "", "expected at least one Parquet file, got none")
    return pl.concat(frames, how="diagonal_relaxed")


def _unique_ticks(frames: pl.DataFrame, paths: Sequence[Path]) -> pl.DataFrame:
    doubled = frames.group_by("trial_id", "tick").len().filter(pl.col("len") > 1)
    if doubled.height:
        trial_id = doubled.sort("trial_id", "tick")["trial_id"][0]
        raise PipelineError(", ".join(str(p) for p in paths), "trial_id",
                            f"expected each (trial_id, tick) once, got trial {trial_id!r} in several files "
                            "(closed-loop runs of different methods share trial ids: pass one method's frames)")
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
    fast_slow = fast_slow.filter(((pl.col("task") == "ROTATION") & (pl.col("speed") == FAST))
                                 | ((pl.col("task") == "TRANSLATION") & (pl.col("speed") == SLOW))) \
        if fast_slow.height else fast_slow

    frame_columns = ("trial_id", "tick", "t_s", "fx", "ty", "tz", "x", "y", "yaw", "intent")
    prediction_columns = ("method", "trial_id", "tick", "predicted")
    if frames and predictions:
        frames_all = _unique_ticks(_read_all(frames, "frames", frame_columns), frames)
        predictions_all = _read_all(predictions, "predictions", prediction_columns)
        for task in ("TRANSLATION", "ROTATION", "COMBINED"):
            try:
                trial_id = trials.get(task) or representative_trial(self_selected, task=task, speed=SELF_SELECTED,
                                                                    methods=("4HMMs",))
                fig = figure_trial(frames_all, predictions_all, trial_id, method="4HMMs",
                                   title=f"Figure {FIGURE_NUMBERS[task]}: {task} task with 4HMMs (trial {trial_id})")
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
            emit(figure_fast_slow(cases, methods=methods, title="Figure 32: fast rotation and slow translation"),
                 FIGURE_STEMS["fast_slow"])
        except ValueError as exc:
            log.warning("%s not drawn: %s", FIGURE_STEMS["fast_slow"], exc)

    if welch is not None:
        welch_self = _read_all([welch], "welch", ("metric", "task", "method_a", "method_b", "p"))
    else:
        welch_self = pl.concat([pairwise_tests(completed_only(self_selected), value, methods)
                                for value in ("accuracy", "n_switches")])
    if self_selected.height:
        emit(figure_switches(self_selected, welch_self), FIGURE_STEMS["switches"])
        emit(figure_accuracy(self_selected, welch_self), FIGURE_STEMS["accuracy"])
    if fast_slow.height:
        welch_fs = (_read_all([welch_fast_slow], "welch_fast_slow", ("task", "method_a", "method_b", "p"))
                    if welch_fast_slow is not None else pairwise_tests(completed_only(fast_slow), "accuracy", methods))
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
            emit(figure_selection_grid(cells, spec, selected=selected((selections or {}).get(number)),
                                       title=f"Table {number}: balanced test accuracy of the {cells[0]['method']} grid"),
                 selection_stem(spec))
    if grid_real:
        spec = THESIS_GRID_TABLES[8]
        cells = [read_cell(path) for path in grid_real]
        emit(figure_selection_grid(cells, spec, selected=selected(selection_real),
                                   title=f"Table 8 on the real {real_name} sequences: balanced test accuracy"),
             selection_stem(spec, real_name))

    if latencies:
        latency_table = _read_all(latencies, "latencies", ("method", "intent", "latency_s"))
        emit(figure_latencies(latency_table, methods=methods or METHODS), FIGURE_STEMS["latencies"])
    return written
