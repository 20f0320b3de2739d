"""The figures' fixed style, method colours, significance stars and byte-identical saving.

Every figure of the pipeline (the thesis' chapter 4 figures in :mod:`pipeline.report.trial_figures`,
:mod:`pipeline.report.summary_figures` and :mod:`pipeline.report.selection_figures`, and the studies'
own figures) is drawn under :data:`STYLE` and written by :func:`save_figure`, so that a figure looks
the same whatever the user's matplotlibrc and its PNG and SVG are the same bytes on every rerun. A
study that draws a figure needs only this module, not the chapter 4 figures.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
from matplotlib import rc_context
from matplotlib.figure import Figure

from pipeline.core.catalog import METHOD_COLOURS, METHOD_ORDER
from pipeline.core.fileio import atomic_path

METHODS: tuple[str, ...] = METHOD_ORDER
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


def styled(fn):
    """Build the figure under :data:`STYLE` (rcParams are read when artists are created)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with rc_context(STYLE):
            return fn(*args, **kwargs)

    return wrapper


def method_colour(method: str) -> str:
    """The method's colour; grey for a method outside :data:`METHODS`."""
    return METHOD_COLOURS.get(method, "#7F7F7F")


def stars(p: float) -> str:
    """``*`` p < 0.05, ``**`` p < 0.01, ``***`` p < 0.001 (the figures pass Holm-corrected Welch p)."""
    if not np.isfinite(p):
        return ""
    return "***" if p < 0.001 else "**" if p < 0.01 else "*" if p < 0.05 else ""


def as_text(frame: pl.DataFrame, *columns: str) -> pl.DataFrame:
    """``frame`` with those of ``columns`` it has cast to text (Parquet files may hold them as categories)."""
    return frame.with_columns(pl.col(c).cast(pl.String) for c in columns if c in frame.columns)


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
