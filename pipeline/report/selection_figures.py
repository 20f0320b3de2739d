"""Heatmaps of the model-selection grids (thesis Tables 4, 8 and 12): balanced test accuracy per cell.

:func:`figure_selection_grid` draws one grid (states × sequence length, states, or states per robot
mode) from its ``cell.json`` contents, with the selected model outlined; the numbers printed in the
cells are rounded as the tables round them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from fractions import Fraction
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from pipeline.models.grid import balanced_accuracy
from pipeline.report.grid_tables import GridTableSpec, format_percent
from pipeline.report.figure_style import styled


@styled
def figure_selection_grid(
    cells: Sequence[Mapping[str, Any]], spec: GridTableSpec, *, title: str | None = None, selected: Sequence[tuple[int, str]] = ()
) -> Figure:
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
            ax.text(
                c,
                r,
                format_percent(grid[(n, key)]),
                horizontalalignment="center",
                verticalalignment="center",
                fontsize=9,
                color="black" if shade > 0.55 else "white",
                fontweight="bold" if (n, key) in set(selected) else "normal",
            )
    for n, key in selected:
        if n in states and key in keys:
            ax.add_patch(Rectangle((keys.index(key) - 0.5, states.index(n) - 0.5), 1, 1, fill=False, edgecolor="#D62728", linewidth=2.5))
    # Table 8 has one column headed "Accuracy (%)": on a heatmap its key (the window) says more.
    named = dict(spec.columns)
    headings = [
        f"L = {key}" if named.get(key, "Accuracy").startswith("Accuracy") and spec.number == 8 else named.get(key, key) for key in keys
    ]
    ax.set_xticks(range(len(keys)), headings)
    ax.set_yticks(range(len(states)), [str(n) for n in states])
    ax.set_ylabel("number of states")
    by_mode = all(not key.isdigit() for key in keys)
    ax.set_xlabel("robot mode of the training data" if by_mode else "sequence length L (ticks of 40 ms)")
    ax.spines[:].set_visible(False)
    bar = fig.colorbar(image, ax=ax, shrink=0.9)
    bar.set_label("balanced test accuracy (%)")
    fig.suptitle(title or f"Table {spec.number}: balanced test accuracy", fontsize=10, x=0.02, horizontalalignment="left", wrap=True)
    if selected:
        ax.set_title("red box: selected model", loc="left", fontsize=8, color="#D62728")
    return fig
