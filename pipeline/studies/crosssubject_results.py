"""The cross-subject study's results: its methods, protocols and result columns, the tests of the gap between
within-subject and leave-one-subject-out accuracy per method (Welch's t-test), the table of per-subject
accuracies (mean ± sd) and its figure. The study itself (folds, training, scoring) is
:mod:`pipeline.studies.crosssubject`."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import polars as pl

from pipeline.core.tables import Table
from pipeline.evaluation.stats import paired, welch
from pipeline.report.grid_tables import format_percent
from pipeline.core.catalog import HMM_METHODS
from pipeline.core.errors import PipelineError
from pipeline.sim.config import SimConfig

METHODS: tuple[str, ...] = (*HMM_METHODS, "SwitchFunc")
PROTOCOLS: tuple[str, ...] = ("within", "cross")
FOUR_HMM_MODES: tuple[str, ...] = ("rotation", "translation")
RESULT_COLUMNS = (
    "protocol",
    "subject",
    "method",
    "n_states",
    "n_train",
    "n_test",
    "n_correct",
    "accuracy",
    "f0",
    "delta",
    "training_subjects",
)
TABLE_SLUG = "cross_subject"
FIGURE_STEM = "figure_cross_subject"


# --- tests, table, figure ------------------------------------------------------------------


def gap_tests(results: pl.DataFrame) -> pl.DataFrame:
    """Per method: within and cross mean and sd over subjects, within − cross, Welch's t-test and the paired t-test.

    Returns ``method, n_subjects, mean_within, sd_within, mean_cross, sd_cross, gap, t, p,
    t_paired, p_paired`` (accuracies as fractions; sd with ddof = 1).
    """
    rows = []
    for method in METHODS:
        by = {}
        for protocol in PROTOCOLS:
            part = results.filter((pl.col("method") == method) & (pl.col("protocol") == protocol)).sort("subject")
            by[protocol] = part
        within, cross = (by[p]["accuracy"].to_numpy().astype(float) for p in PROTOCOLS)
        if by["within"]["subject"].to_list() != by["cross"]["subject"].to_list():
            raise PipelineError("crosssubject", "subject", f"expected the same subjects in both protocols for {method}")
        t, p = welch(within, cross)
        _, t_paired, p_paired, _, _ = paired(within, cross)
        rows.append(
            {
                "method": method,
                "n_subjects": len(within),
                "mean_within": float(np.mean(within)),
                "sd_within": float(np.std(within, ddof=1)),
                "mean_cross": float(np.mean(cross)),
                "sd_cross": float(np.std(cross, ddof=1)),
                "gap": float(np.mean(within) - np.mean(cross)),
                "t": t,
                "p": p,
                "t_paired": t_paired,
                "p_paired": p_paired,
            }
        )
    return pl.DataFrame(rows)


def _pct(value: float) -> str:
    return format_percent(value) if np.isfinite(value) else "—"


def _p(value: float) -> str:
    if not np.isfinite(value):
        return "—"
    return "< 0.001" if value < 0.001 else f"{value:.3f}"


def _windows_per_subject(values: Sequence[int]) -> str:
    low, high = int(min(values)), int(max(values))
    return str(low) if low == high else f"{low}–{high}"


def subject_spread(sim: SimConfig, subjects: Sequence[str], seed: int) -> str:
    """A sentence: the range over the subjects of the person parameters that differ most between people."""
    from pipeline.sim.person import draw_subject

    drawn = [draw_subject(s, seed, sim.person) for s in subjects]

    def span(name: str, scale: float = 1.0, digits: int = 0, unit: str = "") -> str:
        values = [getattr(d, name) * scale for d in drawn]
        return f"{min(values):.{digits}f}–{max(values):.{digits}f}{unit}"

    return (
        f"The {len(drawn)} simulated subjects' drawn parameters span: arm stiffness {span('stiffness', unit=' N/m')}, "
        f"damping {span('damping', unit=' N·s/m')}, force cap {span('max_force', digits=1, unit=' N')}, perception delay "
        f"{span('delay', 1000, unit=' ms')}, weight share {span('weight_share', digits=2)}, speed preference "
        f"{span('speed_factor', digits=2)} × Table 21, along-board share {span('along_board_share', digits=2)}, "
        f"sub-movements {span('submovement_hz', digits=1, unit=' Hz')} (ranges of PersonConfig, pipeline/sim/config.py)."
    )


def cross_subject_table(results: pl.DataFrame, tests: pl.DataFrame, notes: Sequence[str] = ()) -> Table:
    """One row per method: states, subjects, test windows per subject, training windows (SwitchFunc: fitted ticks),
    within and cross mean ± sd, the gap and its tests."""
    rows = []
    for method in METHODS:
        test = tests.filter(pl.col("method") == method).row(0, named=True)
        mine = results.filter(pl.col("method") == method)
        within = mine.filter(pl.col("protocol") == "within")
        states = sorted(set(mine["n_states"].to_list()))
        cross = mine.filter(pl.col("protocol") == "cross")
        unit = " ticks" if method == "SwitchFunc" else ""
        rows.append(
            (
                method,
                " / ".join(states),
                str(test["n_subjects"]),
                _windows_per_subject(within["n_test"].to_list()),
                f"{within['n_train'].mean():.0f} / {cross['n_train'].mean():.0f}{unit}",
                f"{_pct(test['mean_within'])} ± {_pct(test['sd_within'])}",
                f"{_pct(test['mean_cross'])} ± {_pct(test['sd_cross'])}",
                f"{100 * test['gap']:+.1f}",
                f"{test['t']:.2f}" if np.isfinite(test["t"]) else "—",
                _p(test["p"]),
                _p(test["p_paired"]),
            )
        )
    header = (
        "Method",
        "States",
        "Subjects",
        "Test windows per subject",
        "Training windows, within / cross (mean)",
        "Within-subject accuracy (%)",
        "Cross-subject accuracy (%)",
        "Within − cross (pp)",
        "Welch t",
        "Welch p",
        "Paired t p",
    )
    return Table(
        number=None,
        slug=TABLE_SLUG,
        caption="Cross-subject evaluation: leave-one-subject-out against within-subject, window accuracy (mean ± sd over subjects)",
        header=header,
        rows=tuple(rows),
        notes=tuple(notes),
    )


def figure_cross_subject(results: pl.DataFrame, tests: pl.DataFrame):
    """Per method: each subject's within and cross accuracy (dots joined per subject), mean ± sd bars, Welch stars."""
    from matplotlib import rc_context
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from pipeline.report.figure_style import STYLE, method_colour, stars

    with rc_context(STYLE):
        fig = Figure(figsize=(7.5, 4.2), layout="constrained")
        ax = fig.add_subplot()
        offset = 0.2
        for i, method in enumerate(METHODS):
            colour = method_colour(method)
            values = {}
            for j, protocol in enumerate(PROTOCOLS):
                part = results.filter((pl.col("method") == method) & (pl.col("protocol") == protocol)).sort("subject")
                values[protocol] = 100 * part["accuracy"].to_numpy().astype(float)
                x = i + (j - 0.5) * 2 * offset
                mean, sd = float(np.mean(values[protocol])), float(np.std(values[protocol], ddof=1))
                ax.bar(
                    x,
                    mean,
                    width=0.34,
                    color=colour,
                    alpha=0.85 if protocol == "within" else 0.35,
                    edgecolor=colour,
                    hatch=None if protocol == "within" else "//",
                    linewidth=1.0,
                )
                ax.errorbar(x, mean, yerr=sd, color="#222222", capsize=3, linewidth=1.0, zorder=4)
            n = len(values["within"])
            # Subjects spread sideways by rank, not at random (the figure must be the same bytes on rerun).
            spread = (np.arange(n) - (n - 1) / 2) * (0.16 / max(n - 1, 1))
            xs_w, xs_c = i - offset + spread, i + offset + spread
            for k in range(n):
                ax.plot([xs_w[k], xs_c[k]], [values["within"][k], values["cross"][k]], color="#555555", linewidth=0.5, alpha=0.6, zorder=5)
            ax.scatter(xs_w, values["within"], s=12, color="white", edgecolor="#222222", linewidth=0.7, zorder=6)
            ax.scatter(xs_c, values["cross"], s=12, color="#222222", linewidth=0.0, zorder=6)
            p = tests.filter(pl.col("method") == method)["p"][0]
            top = max(float(np.max(values["within"])), float(np.max(values["cross"])))
            mark = stars(p) if np.isfinite(p) else ""
            ax.text(i, min(top + 3.0, 104.0), f"{mark or 'n.s.'}\nWelch p = {_p(p)}", ha="center", va="bottom", fontsize=7.5)
        ax.axhline(50.0, color="#999999", linewidth=0.8, linestyle=":", zorder=1)
        ax.set_xticks(range(len(METHODS)), METHODS)
        ax.set_ylim(0.0, 115.0)
        ax.set_yticks(range(0, 101, 20))
        ax.set_ylabel("window accuracy (%)")
        n_subjects = results["subject"].n_unique()
        ax.set_title(f"Window accuracy per subject, {n_subjects} simulated subjects")
        handles = [
            Patch(facecolor="#8C8C8C", alpha=0.85, edgecolor="#8C8C8C", label="within subject (mean ± sd)"),
            Patch(facecolor="#8C8C8C", alpha=0.35, edgecolor="#8C8C8C", hatch="//", label="leave-one-subject-out"),
            Line2D(
                [],
                [],
                marker="o",
                linestyle="",
                markersize=4,
                markerfacecolor="white",
                markeredgecolor="#222222",
                label="a subject, within",
            ),
            Line2D([], [], marker="o", linestyle="", markersize=4, color="#222222", label="a subject, cross"),
        ]
        fig.legend(handles=handles, loc="outside lower center", ncols=4, frameon=False)
    return fig
