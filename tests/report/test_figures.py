"""Figures: every figure builds from small synthetic inputs, files are byte-identical on rerun."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from pipeline.core import catalog
from pipeline.report import figure_style, figures, selection_figures, summary_figures, trial_figures
from pipeline.core.errors import PipelineError
from pipeline.core.fileio import write_parquet
from pipeline.models.grid import CELL_FORMAT
from pipeline.report.grid_tables import THESIS_GRID_TABLES, format_percent
from pipeline.evaluation.stats import pairwise_tests

TICK_S = 0.04
INTENT_DTYPE = pl.Enum(["rotation", "translation", "rest", "unknown"])


# --- synthetic inputs (built here, never committed) -------------------------------------------


def trial_frames(trial_id: str, task: str, rng: np.random.Generator, speed: str = "self_selected") -> pl.DataFrame:
    """One trial: 1 s rest, the motion of ``task``, 1 s rest; wrench that looks like its intent."""
    rest = 25
    if task == "ROTATION":
        plan = [("rotation", 190 if speed == "self_selected" else 100)]
    elif task == "TRANSLATION":
        plan = [("translation", 150 if speed == "self_selected" else 200)]
    else:
        plan = [("translation", 120), ("rotation", 150)]
    intent = ["rest"] * rest + [i for i, n in plan for _ in range(n)] + ["rest"] * rest
    n = len(intent)
    x, y, yaw = np.zeros(n), np.zeros(n), np.zeros(n)
    k = rest
    for name, length in plan:
        s = np.linspace(0, 1, length)
        if name == "translation":
            y[k : k + length] = y[k - 1] + 0.6 * s
            x[k : k + length] = x[k - 1]
            yaw[k : k + length] = yaw[k - 1]
        else:
            x[k : k + length], y[k : k + length] = x[k - 1], y[k - 1]
            yaw[k : k + length] = yaw[k - 1] + (np.pi if task == "ROTATION" else 0.75 * np.pi) * s
        k += length
    x[k:], y[k:], yaw[k:] = x[k - 1], y[k - 1], yaw[k - 1]
    code = np.array([{"rotation": 1.0, "translation": -1.0}.get(i, 0.0) for i in intent])
    noise = rng.normal(0, 1, (n, 6))
    return pl.DataFrame(
        {
            "trial_id": [trial_id] * n,
            "tick": np.arange(n, dtype=np.int32),
            "t_s": np.arange(n) * TICK_S,
            "fx": 8.0 * (code < 0) + 1.5 * noise[:, 0],
            "fy": 6.0 * (code < 0) + 1.5 * noise[:, 1],
            "fz": noise[:, 2],
            "tx": 0.1 * noise[:, 3],
            "ty": 0.8 * (code > 0) + 0.2 * noise[:, 4],
            "tz": 1.2 * (code > 0) + 0.15 * noise[:, 5],
            "x": x,
            "y": y,
            "yaw": yaw,
            "mode": pl.Series(["impedance"] * n),
            "intent": pl.Series(intent, dtype=INTENT_DTYPE),
            "task": [task] * n,
            "speed": [speed] * n,
            "subject": ["s1"] * n,
            "hand": ["right"] * n,
            "direction": ["forward"] * n,
        }
    )


def decisions(frames: pl.DataFrame, method: str, rng: np.random.Generator, error_rate: float) -> pl.DataFrame:
    """A method's decisions: the intent, delayed 6 ticks, with a few wrong stretches."""
    truth = frames["intent"].cast(pl.String).to_numpy()
    decided = np.where(truth == "rest", "rotation", truth)
    decided = np.concatenate([["rotation"] * 6, decided[:-6]])
    flips = rng.random(len(decided)) < error_rate / 8
    for start in np.flatnonzero(flips):
        decided[start : start + 8] = np.where(decided[start : start + 8] == "rotation", "translation", "rotation")
    n = frames.height
    has_ll = method != "SwitchFunc"
    return pl.DataFrame(
        {
            "method": [method] * n,
            "trial_id": frames["trial_id"],
            "tick": frames["tick"],
            "t_s": frames["t_s"],
            "predicted": decided,
            "truth": truth,
            "ll_rotation": rng.normal(-50, 5, n) if has_ll else np.full(n, np.nan),
            "ll_translation": rng.normal(-50, 5, n) if has_ll else np.full(n, np.nan),
            "recorded": pl.Series([None] * n, dtype=pl.String),
        }
    )


ERROR_RATE = {"2HMMs_OnlyImp": 0.2, "2HMMs_RotTra": 0.1, "4HMMs": 0.1, "SwitchFunc": 0.04, "2HMMs_CV": 0.08}


def campaign(rng: np.random.Generator, n_trials: int = 4):
    """Frames, predictions, metrics and latencies of a small evaluation (self-selected + fast/slow)."""
    from pipeline.evaluation.metrics import trial_metrics

    frames, predictions, metric_rows, latency_rows = [], [], [], []
    specs = [(task, "self_selected") for task in summary_figures.TASKS] + [("ROTATION", "fast"), ("TRANSLATION", "slow")]
    for task, speed in specs:
        for k in range(n_trials):
            trial_id = f"{task.lower()}_{speed}_{k:02d}"
            trial = trial_frames(trial_id, task, rng, speed)
            frames.append(trial)
            for method in figure_style.METHODS:
                rate = ERROR_RATE[method] if speed == "self_selected" or method != "SwitchFunc" else 0.9
                pred = decisions(trial, method, rng, rate)
                predictions.append(pred)
                m = trial_metrics(pred["predicted"].to_numpy(), pred["truth"].to_numpy())
                metric_rows.append(
                    {
                        "method": method,
                        "task": task,
                        "speed": speed,
                        "trial_id": trial_id,
                        "n_switches": m.n_switches,
                        "run_time_s": m.run_time_s,
                        "error_s": m.error_s,
                        "accuracy": m.accuracy,
                        "ended": "completed",
                        "stopped_at_s": float("nan"),
                    }
                )
                for change, c in enumerate(m.changes):
                    latency_rows.append(
                        {
                            "method": method,
                            "task": task,
                            "trial_id": trial_id,
                            "change": change,
                            "intent": c.intent,
                            "change_needed": c.change_needed,
                            "latency_s": c.latency_s,
                        }
                    )
    return (pl.concat(frames), pl.concat(predictions), pl.DataFrame(metric_rows), pl.DataFrame(latency_rows))


def grid_cells(spec_number: int, rng: np.random.Generator) -> list[dict]:
    spec = THESIS_GRID_TABLES[spec_number]
    method = {4: "2HMMs_OnlyImp", 8: "2HMMs_RotTra", 12: "4HMMs"}[spec_number]
    states = range(2, 8) if spec_number == 8 else range(2, 6)
    cells = []
    for n in states:
        for key, _ in spec.columns:
            n_test = 60
            n_correct = int(rng.integers(50, 59))
            cells.append(
                {
                    "format": CELL_FORMAT,
                    "method": method,
                    "column": key,
                    "n_states": n,
                    "window": int(key) if key.isdigit() else 25,
                    "n_test": n_test,
                    "n_correct": n_correct,
                    "accuracy": n_correct / n_test,
                }
            )
    return cells


@pytest.fixture
def evaluation(rng):
    return campaign(rng)


def self_selected(metrics: pl.DataFrame) -> pl.DataFrame:
    return metrics.filter(pl.col("speed") == "self_selected")


# --- pure figure functions --------------------------------------------------------------------


def test_grip_paths_person_is_a_board_length_from_the_robot_along_flange_x():
    frames = pl.DataFrame({"x": [0.0, 0.1], "y": [0.0, 0.2], "yaw": [0.0, np.pi / 2]})
    robot, person = trial_figures.grip_paths(frames)
    np.testing.assert_allclose(robot, [[0.0, 0.0], [0.1, 0.2]])
    np.testing.assert_allclose(person, [[0.571, 0.0], [0.1, 0.771]], atol=1e-12)


def test_every_method_has_one_colour():
    assert set(catalog.METHOD_COLOURS) == set(figure_style.METHODS)
    assert len(set(catalog.METHOD_COLOURS.values())) == len(figure_style.METHODS)


@pytest.mark.parametrize("task", summary_figures.TASKS)
def test_trial_figure_has_wrench_decision_and_path_panels(evaluation, task):
    frames, predictions, metrics, _ = evaluation
    trial_id = figures.representative_trial(self_selected(metrics), task=task, speed="self_selected", methods=("4HMMs",))
    fig = trial_figures.figure_trial(frames, predictions, trial_id)
    labels = [(ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes]
    assert ("", "force (N)") in labels and ("", "torque (N·m)") in labels
    assert ("time (s)", "") in labels
    assert ("x (m, base frame)", "y (m, base frame)") in labels
    decision_ax = next(ax for ax in fig.axes if ax.get_xlabel() == "time (s)")
    assert [t.get_text() for t in decision_ax.get_yticklabels()] == ["0 translation", "1 rotation"]


def test_trial_figure_names_the_missing_trial(evaluation):
    frames, predictions, _, _ = evaluation
    with pytest.raises(ValueError, match="no frames of trial 'nope'"):
        trial_figures.figure_trial(frames, predictions, "nope")


def test_fast_slow_figure_stacks_one_row_per_method(evaluation):
    frames, predictions, metrics, _ = evaluation
    cases = {"Fast rotation": (frames, predictions, "rotation_fast_00"), "Slow translation": (frames, predictions, "translation_slow_00")}
    fig = trial_figures.figure_fast_slow(cases)
    assert len(fig.axes) == 2 * len(figure_style.METHODS)
    titles = [ax.get_title(loc="left") for ax in fig.axes]
    for method in figure_style.METHODS:
        assert sum(title.startswith(f"{method}: accuracy") for title in titles) == 2


def test_bar_brackets_only_for_significant_pairs():
    metrics = pl.DataFrame(
        {
            "method": ["2HMMs_OnlyImp"] * 4 + ["SwitchFunc"] * 4 + ["4HMMs"] * 4,
            "task": ["ROTATION"] * 12,
            "trial_id": [f"r{k}" for k in range(4)] * 3,
            "accuracy": [0.5, 0.55, 0.6, 0.52, 0.95, 0.97, 0.96, 0.98, 0.52, 0.58, 0.55, 0.6],
            "n_switches": [1] * 12,
        }
    )
    welch = pairwise_tests(metrics, "accuracy", ["2HMMs_OnlyImp", "4HMMs", "SwitchFunc"])
    significant = welch.filter(pl.col("significant") & (pl.col("task") == "ROTATION")).height
    assert significant == 2  # SwitchFunc against each of the others
    fig = summary_figures.figure_summary_bars(
        metrics, "accuracy", welch, groups=[("ROTATION", "ROTATION")], ylabel="accuracy (%)", title="t", scale=100
    )
    marks = [t.get_text() for t in fig.axes[0].texts]
    assert len(marks) == significant and all(set(mark) == {"*"} for mark in marks)


def test_bar_stars_come_from_the_holm_corrected_p():
    metrics = pl.DataFrame(
        {
            "method": ["4HMMs"] * 2 + ["SwitchFunc"] * 2,
            "task": ["ROTATION"] * 4,
            "trial_id": ["r0", "r1"] * 2,
            "accuracy": [0.5, 0.6, 0.9, 0.95],
        }
    )
    welch = pl.DataFrame(
        {"metric": ["accuracy"], "task": ["ROTATION"], "method_a": ["4HMMs"], "method_b": ["SwitchFunc"], "p": [0.004], "p_holm": [0.2]}
    )
    fig = summary_figures.figure_summary_bars(metrics, "accuracy", welch, groups=[("ROTATION", "ROTATION")], ylabel="a", title="t")
    assert [t.get_text() for t in fig.axes[0].texts] == []  # raw p = 0.004 would have given "**"
    fig = summary_figures.figure_summary_bars(
        metrics, "accuracy", welch.with_columns(pl.lit(0.004).alias("p_holm")), groups=[("ROTATION", "ROTATION")], ylabel="a", title="t"
    )
    assert [t.get_text() for t in fig.axes[0].texts] == ["**"]


def test_bars_leave_out_a_method_with_no_completed_trial():
    # SwitchFunc: every COMBINED trial abandoned at 0 switches. The old figure drew a 0.00 ± 0.00 bar,
    # the lowest, and (with brackets="best") ranked it best.
    metrics = pl.DataFrame(
        {
            "method": ["4HMMs"] * 4 + ["SwitchFunc"] * 4,
            "task": ["COMBINED"] * 8,
            "trial_id": [f"c{k}" for k in range(4)] * 2,
            "n_switches": [1, 2, 1, 3, 0, 0, 0, 0],
            "accuracy": [0.9] * 8,
            "ended": ["completed", "completed", "completed", "abandoned"] + ["abandoned"] * 4,
        }
    )
    welch = pairwise_tests(metrics, "n_switches", ["4HMMs", "SwitchFunc"])  # all trials: p ≈ 0.04
    assert welch.filter(pl.col("task") == "COMBINED")["p_holm"][0] < 0.1
    fig = summary_figures.figure_summary_bars(
        metrics, "n_switches", welch, groups=[("COMBINED", "COMBINED")], ylabel="n", title="t", better="lower", brackets="best"
    )
    ax = fig.axes[0]
    heights = [patch.get_height() for patch in ax.patches]
    assert heights == pytest.approx([np.mean([1, 2, 1])])  # one bar: 4HMMs over its completed trials
    texts = [t.get_text() for t in ax.texts]
    assert "no completed trial" in texts and "3/4" in texts
    assert not any(set(t) == {"*"} for t in texts)  # no bracket against a method without a bar
    assert "no bar: no completed trial, not ranked" in fig.get_supxlabel()


def test_a_bar_of_mean_zero_is_drawn_as_a_line():
    metrics = pl.DataFrame(
        {
            "method": ["4HMMs"] * 2 + ["SwitchFunc"] * 2,
            "task": ["TRANSLATION"] * 4,
            "trial_id": ["t0", "t1"] * 2,
            "accuracy": [0.5, 0.6, 0.0, 0.0],
        }
    )
    fig = summary_figures.figure_summary_bars(
        metrics,
        "accuracy",
        pl.DataFrame({"task": [], "method_a": [], "method_b": [], "p": []}),
        groups=[("TRANSLATION", "TRANSLATION")],
        ylabel="a",
        title="t",
        scale=100,
    )
    lines = [c for c in fig.axes[0].collections if c.get_linewidth()[0] == 3.0]
    assert len(lines) == 1 and lines[0].get_colors()[0][:3] == pytest.approx(
        tuple(int(catalog.METHOD_COLOURS["SwitchFunc"][i : i + 2], 16) / 255 for i in (1, 3, 5))
    )


def test_bracket_levels_do_not_overlap():
    pairs = [(0, 1), (0, 3), (1, 2), (2, 3), (0, 2)]
    levels = summary_figures._bracket_levels(pairs)
    for i in range(len(pairs)):
        for j in range(i + 1, len(pairs)):
            if levels[i] == levels[j]:
                assert pairs[i][1] < pairs[j][0] or pairs[j][1] < pairs[i][0]
    assert levels[0] == 0 and levels[3] == 0  # adjacent narrow pairs share the lowest level


@pytest.mark.parametrize("number", [4, 8, 12])
def test_selection_heatmap_prints_every_cell_as_the_table_rounds(rng, number):
    cells = grid_cells(number, rng)
    fig = selection_figures.figure_selection_grid(cells, THESIS_GRID_TABLES[number], selected=[(3, cells[0]["column"])])
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert sorted(texts) == sorted(format_percent(Fraction(c["n_correct"], c["n_test"])) for c in cells)
    assert fig.axes[0].get_ylabel() == "number of states"


def test_latency_figure_counts_missed_changes():
    latencies = pl.DataFrame(
        {
            "method": ["4HMMs"] * 3 + ["SwitchFunc"] * 3,
            "intent": ["rotation", "rotation", "translation"] * 2,
            "latency_s": [0.2, float("nan"), 0.4, 0.1, 0.3, 0.5],
        }
    )
    fig = summary_figures.figure_latencies(latencies)
    ticks = [t.get_text() for t in fig.axes[0].get_xticklabels()]
    assert ticks == ["4HMMs\nn = 2\nmissed 1", "SwitchFunc\nn = 2"]
    assert fig.axes[0].get_ylabel() == "detection latency (s)"


def test_latency_figure_counts_changes_needing_no_new_decision_apart():
    latencies = pl.DataFrame(
        {
            "method": ["4HMMs"] * 3,
            "intent": ["rotation"] * 3,
            "change_needed": [True, False, False],
            "latency_s": [0.4, float("nan"), float("nan")],
        }
    )
    fig = summary_figures.figure_latencies(latencies)
    assert [t.get_text() for t in fig.axes[0].get_xticklabels()] == ["4HMMs\nn = 1\nno change\nneeded 2"]


# --- files ------------------------------------------------------------------------------------


def test_save_figure_is_byte_identical_and_drops_volatile_metadata(tmp_path, rng):
    cells = grid_cells(12, rng)
    first = figure_style.save_figure(selection_figures.figure_selection_grid(cells, THESIS_GRID_TABLES[12]), tmp_path / "a" / "f")
    second = figure_style.save_figure(selection_figures.figure_selection_grid(cells, THESIS_GRID_TABLES[12]), tmp_path / "b" / "f")
    for one, two in zip(first, second):
        assert one.read_bytes() == two.read_bytes()
    png, svg = first
    assert png.read_bytes().startswith(b"\x89PNG") and b"Software" not in png.read_bytes()
    assert b"<dc:date>" not in svg.read_bytes()
    assert not list((tmp_path / "a").glob(".*tmp*"))


def _write_inputs(root: Path, rng: np.random.Generator) -> dict:
    frames, predictions, metrics, latencies = campaign(rng, n_trials=3)
    paths = {}
    for name, frame in (("frames", frames), ("predictions", predictions), ("metrics", metrics), ("latencies", latencies)):
        paths[name] = root / f"{name}.parquet"
        write_parquet(frame, paths[name], {"what": name})
    grids = {}
    for number in (4, 8, 12):
        grids[number] = []
        for k, cell in enumerate(grid_cells(number, rng)):
            path = root / "grid" / str(number) / f"cell_{k:02d}" / "cell.json"
            path.parent.mkdir(parents=True)
            path.write_text(json.dumps(cell))
            grids[number].append(path)
    paths["grids"] = grids
    return paths


def test_run_figures_writes_every_figure_twice_identically(tmp_path, rng):
    inputs = _write_inputs(tmp_path / "in", rng)
    kwargs = dict(
        frames=[inputs["frames"]],
        predictions=[inputs["predictions"]],
        metrics=[inputs["metrics"]],
        fast_slow_frames=[inputs["frames"]],
        fast_slow_predictions=[inputs["predictions"]],
        latencies=[inputs["latencies"]],
        grids=inputs["grids"],
        grid_real=inputs["grids"][8],
    )
    first = figures.run_figures(tmp_path / "one", **kwargs)
    second = figures.run_figures(tmp_path / "two", **kwargs)
    names = sorted(path.name for path in first)
    expected = sorted(
        [
            *figures.FIGURE_STEMS.values(),
            *(figures.selection_stem(THESIS_GRID_TABLES[n]) for n in (4, 8, 12)),
            figures.selection_stem(THESIS_GRID_TABLES[8], "kuka2016"),
        ]
    )
    assert names == sorted(f"{stem}.{ext}" for stem in expected for ext in ("png", "svg"))
    for one, two in zip(first, second):
        assert one.read_bytes() == two.read_bytes(), one.name


def test_run_figures_refuses_frames_of_several_closed_loop_runs(tmp_path, rng):
    inputs = _write_inputs(tmp_path / "in", rng)
    with pytest.raises(PipelineError, match="expected each \\(trial_id, tick\\) once"):
        figures.run_figures(
            tmp_path / "out", frames=[inputs["frames"], inputs["frames"]], predictions=[inputs["predictions"]], metrics=[inputs["metrics"]]
        )
    assert not (tmp_path / "out").exists()
