"""Figures of single trials (thesis chapter 4, Figs. 29–32): wrench, decision against intent, grip paths.

:func:`figure_trial` draws one trial with one method (Figs. 29–31: a TRANSLATION, a ROTATION and a
COMBINED trial with 4HMMs); :func:`figure_fast_slow` stacks every method's decisions on the same
fast-rotation and slow-translation trials (Fig. 32). Both are pure: frames and predictions in, a
:class:`~matplotlib.figure.Figure` out (built on ``Figure`` directly, never ``pyplot``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import polars as pl
from matplotlib.figure import Figure

from pipeline.core.catalog import TICK_S
from pipeline.evaluation.metrics import trial_metrics
from pipeline.report.figure_style import METHODS, as_text, method_colour, styled
from pipeline.core.thesis import BOARD_LENGTH_M

# The thesis' time-series figures code the decision as 0 = translation, 1 = rotation.
DECISION_CODE: dict[str, float] = {"translation": 0.0, "rotation": 1.0}
LEVER_M = BOARD_LENGTH_M  # R to H along the board
# Grips and wrench features: the colours of the Rerun recordings (pipeline.report.recording).
COLOUR_ROBOT = "#1F77B4"
COLOUR_PERSON = "#FF7F0E"
COLOUR_INTENT = "#3A3A3A"
COLOUR_ERROR = "#D62728"
FEATURE_COLOURS = {"fx": "#1F77B4", "ty": "#9467BD", "tz": "#2CA02C"}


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
    trial = as_text(frames.filter(pl.col("trial_id") == trial_id), "intent", "mode").sort("tick")
    if trial.height == 0:
        raise ValueError(f"no frames of trial {trial_id!r}")
    decided = as_text(predictions.filter((pl.col("trial_id") == trial_id) & (pl.col("method") == method)), "predicted").select(
        "tick", "predicted"
    )
    if decided.height == 0:
        raise ValueError(f"no predictions of {method!r} for trial {trial_id!r}")
    return trial.join(decided, on="tick", how="left", maintain_order="left")


def _plot_decision(ax, t_s: np.ndarray, intent: Sequence[str], predicted: Sequence[str | None], colour: str, *, legend: bool) -> float:
    """Intent (thick grey) and decision (method colour) as steps; ticks in error shaded. Returns accuracy."""
    intent_code, decided_code = _code(intent), _code(predicted)
    wrong = np.isfinite(intent_code) & (decided_code != intent_code)
    ax.fill_between(t_s, -0.12, 1.12, where=wrong, step="post", color=COLOUR_ERROR, alpha=0.15, linewidth=0, label="error")
    ax.step(t_s, intent_code, where="post", color=COLOUR_INTENT, linewidth=3.2, alpha=0.35, label="intent")
    ax.step(t_s, decided_code, where="post", color=colour, linewidth=1.3, label="decision")
    ax.set_ylim(-0.15, 1.15)
    ax.set_yticks([0, 1], ["0 translation", "1 rotation"])
    ax.grid(axis="y", visible=False)
    if legend:
        ax.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncols=3, frameon=False, borderaxespad=0.1)
    decided = np.array([p if p is not None else "none" for p in predicted])
    return trial_metrics(decided, np.asarray(intent)).accuracy


@styled
def figure_trial(
    frames: pl.DataFrame, predictions: pl.DataFrame, trial_id: str, *, method: str = "4HMMs", title: str | None = None
) -> Figure:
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
        ax_torque.plot(t_s, trial[feature].to_numpy(), color=FEATURE_COLOURS[feature], linewidth=1.0, label=feature.capitalize())
    ax_torque.set_ylabel("torque (N·m)")
    for ax in (ax_force, ax_torque):
        ax.axhline(0.0, color="black", linewidth=0.6, alpha=0.5)
        ax.tick_params(labelbottom=False)
        # Legends above the panel, right-aligned: inside, they hid the data wherever they sat.
        ax.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncols=2, frameon=False, borderaxespad=0.1)
    accuracy = _plot_decision(ax_decision, t_s, trial["intent"].to_list(), trial["predicted"].to_list(), method_colour(method), legend=True)
    ax_decision.set_xlabel("time (s)")
    ax_decision.set_xlim(t_s[0], t_s[-1])
    ax_force.set_title("Force at the robot's grip R (flange frame)", loc="left")
    ax_torque.set_title("Torques at R", loc="left")
    ax_decision.set_title(f"{method}: accuracy {100 * accuracy:.1f} %", loc="left")

    robot, person = grip_paths(trial)
    every = max(1, int(round(1.0 / TICK_S)))
    for i in range(0, len(robot), every):
        ax_path.plot([robot[i, 0], person[i, 0]], [robot[i, 1], person[i, 1]], color="#8C6D46", alpha=0.25, linewidth=0.8, zorder=1)
    for i, style in ((0, "-"), (len(robot) - 1, "--")):
        ax_path.plot(
            [robot[i, 0], person[i, 0]],
            [robot[i, 1], person[i, 1]],
            color="#8C6D46",
            linewidth=2.2,
            linestyle=style,
            zorder=2,
            label="board at start" if i == 0 else "board at end",
        )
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
    fig.suptitle(title or f"{task} task with {method}, trial {trial_id}".strip(), fontsize=11, x=0.01, horizontalalignment="left")
    return fig


@styled
def figure_fast_slow(
    cases: Mapping[str, tuple[pl.DataFrame, pl.DataFrame, str]], *, methods: Sequence[str] = METHODS, title: str | None = None
) -> Figure:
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
            accuracy = _plot_decision(ax, t_s, trial["intent"].to_list(), trial["predicted"].to_list(), method_colour(method), legend=False)
            # Method and accuracy as the panel's title: inside the axes they covered the steps.
            ax.set_title(
                f"{method}: accuracy {100 * accuracy:.1f} %",
                loc="left",
                fontsize=8.5,
                color=method_colour(method),
                fontweight="bold",
                pad=2.0,
            )
            ax.set_xlim(t_s[0], t_s[-1])
            if column:
                ax.tick_params(labelleft=False)
        axes[-1].set_xlabel("time (s)")
        panel.suptitle(f"{label} (trial {trial_id})", x=0.02, horizontalalignment="left", fontsize=10)
    handles, labels = first_axes.get_legend_handles_labels()
    relabel = {"error": "decision ≠ intent", "decision": "decision (colour of the method)"}
    fig.legend(handles, [relabel.get(lab, lab) for lab in labels], loc="outside lower center", ncols=3)
    fig.suptitle(title or "Decisions of every method on the same trials", fontsize=11, x=0.01, horizontalalignment="left")
    return fig
