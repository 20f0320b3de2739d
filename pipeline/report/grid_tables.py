"""The model-selection grid tables (thesis Tables 4, 8, 12) from the grid cells' ``cell.json`` files.

Each cell shows its balanced accuracy (:func:`pipeline.models.grid.balanced_accuracy`) in the
thesis' layout: rows are numbers of states, columns the window lengths (Table 4), the one pooled
column (Table 8) or the robot modes (Table 12). Below them come the rows the thesis did not have
but a reader needs to judge the numbers: per-intent recall, the majority-class baseline and the
windows per intent, then notes on balancing, the test split and the selected model(s).
:func:`format_percent` rounds every percentage here and in the other tables that quote grid-style
shares (the figures, the cross-subject study).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from decimal import ROUND_HALF_UP, Decimal
from fractions import Fraction
from pathlib import Path
from typing import Any, Mapping, Sequence

from pipeline.core.tables import Table, write_table
from pipeline.io.sequences import SPLITS
from pipeline.models.grid import balanced_accuracy, has_intent_counts, intent_recall, read_cell
from pipeline.core.trial import LABELLED_INTENTS
from pipeline.core.catalog import GRIDS


@dataclass(frozen=True)
class GridTableSpec:
    """Layout of a selection-grid table.

    Attributes
    ----------
    number : int
        Thesis table number (4, 8, 12).
    slug : str
        File-name part (``table_NN_<slug>``).
    caption : str
    corner : str
        Heading of the row-label column (the thesis' corner cell).
    columns : tuple of (key, heading)
        Cell ``column`` keys in table order, with their headings.
    """

    number: int
    slug: str
    caption: str
    corner: str
    columns: tuple[tuple[str, str], ...]


THESIS_GRID_TABLES: dict[int, GridTableSpec] = {
    4: GridTableSpec(
        4,
        GRIDS[4].slug,
        "Accuracy of predictions with different number of states and sequence lengths",
        "No. of States\\length",
        tuple((str(length), str(length)) for length in (10, 15, 20, 25, 30, 35)),
    ),
    8: GridTableSpec(
        8,
        GRIDS[8].slug,
        "Accuracy when using HMMs with different number of states",
        "Number of states",
        (("25", "Accuracy (%)"),),
    ),
    12: GridTableSpec(
        12,
        GRIDS[12].slug,
        "Accuracy when using HMMs with different number of states",
        "No. of States\\Cases",
        (("rotation", "HMMs in Rotation mode"), ("translation", "HMMs in Translation mode")),
    ),
}


def format_percent(fraction: float | Fraction, decimals: int = 1) -> str:
    """``77/80 → "96.3"``: percent with ``decimals`` places, rounded half up from the exact value.

    Pass a :class:`fractions.Fraction` (correct / total) to round the exact share, as a person
    reading the counts would; a float is rounded from its binary value.
    """
    if isinstance(fraction, float) and not math.isfinite(fraction):
        raise ValueError(f"fraction must be finite (got {fraction!r})")
    exact = Fraction(fraction) * 100
    quantum = Decimal(1).scaleb(-decimals)
    value = (Decimal(exact.numerator) / Decimal(exact.denominator)).quantize(quantum, rounding=ROUND_HALF_UP)
    return f"{value:.{decimals}f}"


def _majority_baseline(cell: Mapping[str, Any]) -> Fraction:
    """Share of a cell's test windows of its more frequent intent, exactly."""
    counts = [cell["intents"][intent]["n_test"] for intent in LABELLED_INTENTS]
    return Fraction(max(counts), sum(counts))


def grid_table(cells: Sequence[Mapping[str, Any]], spec: GridTableSpec, notes: Sequence[str] = ()) -> Table:
    """The table of a complete grid: rows = numbers of states, columns = the cells' columns (pure).

    Each cell shows :func:`pipeline.models.grid.balanced_accuracy` in %. Columns come in
    ``spec.columns`` order with its headings; a column the spec does not name (a grid configured
    with other window lengths) follows, headed by its key. When the cells carry per-intent counts
    (every cell :func:`pipeline.models.grid.train_cell` writes), rows follow the thesis' rows:
    ``<n> states: recall R / T`` (recall of rotation / translation, %), ``Majority class``
    (accuracy of always answering the more frequent intent of the test windows, %), ``Train
    windows per intent`` and ``Test windows per intent`` (one number when the intents have as
    many, else ``R / T``). A value that differs between the cells of a column lists each. Raises
    ``ValueError`` if a (states, column) cell is missing or doubled.
    """
    headings = dict(spec.columns)
    present = {cell["column"] for cell in cells}
    others = sorted(present - set(headings), key=lambda k: (not k.isdigit(), int(k) if k.isdigit() else 0, k))
    keys = [key for key, _ in spec.columns if key in present] + others
    grid: dict[tuple[int, str], Mapping[str, Any]] = {}
    for cell in cells:
        key = (cell["n_states"], cell["column"])
        if key in grid:
            raise ValueError(f"two cells for {key[0]} states, column {key[1]!r}")
        grid[key] = cell
    states = sorted({n for n, _ in grid})
    missing = [(n, k) for n in states for k in keys if (n, k) not in grid]
    if missing:
        raise ValueError(f"missing cells (states, column): {missing}")
    rows = [(str(n), *(format_percent(balanced_accuracy(grid[(n, k)])) for k in keys)) for n in states]
    if cells and all(has_intent_counts(cell) for cell in cells):

        def recalls(cell: Mapping[str, Any]) -> str:
            return " / ".join("–" if r is None else format_percent(r) for r in (intent_recall(cell, i) for i in LABELLED_INTENTS))

        def per_intent(field: str):
            def text(cell: Mapping[str, Any]) -> str:
                counts = {cell["intents"][intent][field] for intent in LABELLED_INTENTS}
                return str(counts.pop()) if len(counts) == 1 else " / ".join(str(cell["intents"][i][field]) for i in LABELLED_INTENTS)

            return text

        def per_column(text) -> tuple[str, ...]:
            values = [list(dict.fromkeys(text(grid[(n, k)]) for n in states)) for k in keys]
            return tuple(v[0] if len(v) == 1 else ", ".join(v) for v in values)

        rows += [(f"{n} states: recall R / T", *(recalls(grid[(n, k)]) for k in keys)) for n in states]
        rows.append(("Majority class", *per_column(lambda cell: format_percent(_majority_baseline(cell)))))
        if all("n_train" in cell["intents"][intent] for cell in cells for intent in LABELLED_INTENTS):
            rows.append(("Train windows per intent", *per_column(per_intent("n_train"))))
        rows.append(("Test windows per intent", *per_column(per_intent("n_test"))))
    return Table(
        number=spec.number,
        slug=spec.slug,
        caption=spec.caption,
        header=(spec.corner, *(headings.get(k, k) for k in keys)),
        rows=tuple(rows),
        notes=tuple(notes),
    )


def balance_note(cells: Sequence[Mapping[str, Any]]) -> str:
    """The table note on balancing: rule, seed and windows per intent before balancing (per column).

    Empty when the cells do not record their windows (``windows`` of
    :func:`pipeline.models.grid.train_cell`).
    """
    if not cells or not all(isinstance(cell.get("windows"), Mapping) for cell in cells):
        return ""
    seeds = sorted({cell["windows"]["seed"] for cell in cells})
    by_column: dict[str, str] = {}
    for cell in sorted(cells, key=lambda c: (c["n_states"], c["column"])):
        counts = []
        for split in SPLITS:
            available = cell["windows"]["available"][split]
            totals = [sum(by_intent[intent] for by_intent in available.values()) for intent in LABELLED_INTENTS]
            counts.append(f"{split} {' / '.join(map(str, totals))}")
        by_column.setdefault(cell["column"], ", ".join(counts))
    if len(set(by_column.values())) == 1:
        listed = next(iter(by_column.values()))
    else:
        listed = "; ".join(f"{column}: {text}" for column, text in by_column.items())
    return (
        "Balanced per intent, as the thesis' 60 training and 30 test sequences per intent: in each split and "
        "condition a cell keeps as many windows of every intent as the rarest intent has there, drawn within "
        f"the split (seed {'/'.join(map(str, seeds))}; no window of a test trial is trained on); windows before "
        f"balancing, rotation / translation: {listed}."
    )


def run_table(
    cells: Sequence[Path],
    out_stem: Path,
    *,
    spec: GridTableSpec,
    selection: Path | None = None,
    notes: Sequence[str] = (),
) -> tuple[Path, Path, Path]:
    """Write a grid table as ``<out_stem>.md``, ``.tex`` and ``.csv``.

    Parameters
    ----------
    cells : sequence of Path
        Every ``cell.json`` of the grid.
    out_stem : Path
        E.g. ``reports/tables/table_08_rottra_states`` (see :func:`pipeline.core.tables.table_stem`).
    spec : GridTableSpec
        Usually ``THESIS_GRID_TABLES[number]``.
    selection : Path, optional
        The method's ``selection.json``; adds a note naming the selected model(s).
    notes : sequence of str
        Extra lines (e.g. the data source). Notes on what the numbers are, on balancing
        (:func:`balance_note`), on the test split used and the test-set sizes are always added.
    """
    results = [read_cell(path) for path in cells]
    splits = sorted({result.get("split", "") for result in results})
    sizes = sorted({result["n_test"] for result in results})
    all_notes = list(notes)
    if all(has_intent_counts(result) for result in results):
        all_notes.append(
            "Accuracy (%): balanced accuracy, the mean of the per-intent recalls (on the balanced test windows equal "
            "to plain accuracy); recall R / T: of rotation / translation windows; majority class: always answering "
            "the more frequent intent of the test windows."
        )
    balancing = balance_note(results)
    if balancing:
        all_notes.append(balancing)
    all_notes.append(f"Test split: {'; '.join(splits)}; {'/'.join(map(str, sizes))} test sequences per cell.")
    if selection is not None:
        chosen = json.loads(Path(selection).read_text(encoding="utf-8"))
        parts = []
        for group, entry in chosen["selected"].items():
            prefix = "" if group == "all" else f"{group}: "
            parts.append(f"{prefix}{entry['n_states']} states, length {entry['window']}")
        ranked = chosen.get("ranked_by", "accuracy").replace("_", " ")
        all_notes.append(f"Selected ({chosen['rule'].replace('_', ' ')}, ranked by {ranked}): {'; '.join(parts)}.")
    return write_table(grid_table(results, spec, all_notes), out_stem)
