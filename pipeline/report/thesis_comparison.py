"""The thesis' published cells beside this run's: pairing, difference, nearness, and the table the page shows.

Each numbered thesis table whose cells :data:`pipeline.core.thesis.THESIS_VALUES` registers is
followed on the page by :func:`render_comparison`: every published cell (as printed in the thesis'
tables of chapter 4), this run's cell of the same row label and column heading
(:func:`compare_cells`: nothing is looked up by position), their difference from the printed digits
(:func:`cell_difference`) and whether it is near (:func:`is_near`, :data:`pipeline.core.thesis.NEAR_RULE`).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from decimal import Decimal

from pipeline.core.thesis import NEAR_RULE, UNITS, ThesisValue, near_tolerance
from pipeline.report.report_html import TableContent, render_table

NOT_PRODUCED = "not produced"  # a published cell this run's table does not have
_NUMBER = re.compile(r"^[+-]?\d+(?:\.\d+)?$")
_TABLE_NUMBER = re.compile(r"^table_(\d{2})_")
# What stands beside the thesis' cells, where a reader could take another column for it.
_COMPARISON_NOTES: dict[int, str] = {
    **{
        number: "This run: Avg. (mean over all its trials, as the thesis' Avg. is over its ten)."
        for number in (5, 6, 7, 9, 10, 11, 13, 14, 15, 16, 17, 18, 23, 24)
    },
    8: "The thesis' Table 8 is tested on its held-out 2016 sequences (not in ../shared): beside the simulated table it "
    "compares other data; beside the kuka2016 table, the thesis' training sequences split 2:1 by this pipeline "
    "(unless the held-out files are given as test_sequences).",
    **{
        number: "This run: mean and deviation (sample SD) over the completed trials; the thesis' person completed every trial."
        for number in (19, 20, 22)
    },
    21: "The thesis measured no fast translation and no slow rotation ('x'); those cells are not registered.",
}


@dataclass(frozen=True)
class CellComparison:
    """One published cell beside this run's.

    Attributes
    ----------
    entry : ThesisValue
    reproduced : str or None
        The reproduced CSV's cell as written; None when the table, its row or its column is absent.
    difference : str or None
        ``reproduced − thesis`` in the entry's unit (percentages in points); None unless both are numbers.
    """

    entry: ThesisValue
    reproduced: str | None
    difference: str | None


def thesis_table_number(name: str) -> int | None:
    """The thesis' number of a table stem or pattern (``table_08_*_kuka2016`` → 8), None for unnumbered tables."""
    match = _TABLE_NUMBER.match(name)
    return int(match.group(1)) if match else None


def _decimals(number: str) -> int:
    return len(number.split(".", 1)[1]) if "." in number else 0


def cell_difference(reproduced: str, thesis: str) -> str | None:
    """``reproduced − thesis`` from the printed digits (Decimal, so no binary rounding), to the finer of the two
    precisions; None when either is not a plain number (e.g. "–", "x", "85.1 / 93.1")."""
    reproduced, thesis = reproduced.strip(), thesis.strip()
    if not (_NUMBER.match(reproduced) and _NUMBER.match(thesis)):
        return None
    delta = Decimal(reproduced) - Decimal(thesis)
    places = max(_decimals(reproduced), _decimals(thesis))
    return f"{Decimal(0):.{places}f}" if delta == 0 else f"{delta:+.{places}f}"


def compare_cells(entries: Sequence[ThesisValue], table: TableContent | None) -> tuple[CellComparison, ...]:
    """Each registered cell beside the reproduced table's cell of the same row label and column heading (pure).

    ``table`` None (not produced), a missing row or column, or an empty cell give ``reproduced`` None:
    nothing is looked up by position, so a reordered or shorter table cannot pair the wrong cells.
    """
    out = []
    for entry in entries:
        cell = None
        if table is not None and entry.column in table.header[1:]:
            k = table.header.index(entry.column)
            row = next((r for r in table.rows if r and r[0] == entry.row), None)
            if row is not None and k < len(row) and row[k].strip():
                cell = row[k]
        out.append(CellComparison(entry, cell, None if cell is None else cell_difference(cell, entry.text)))
    return tuple(out)


def is_near(comparison: CellComparison) -> bool | None:
    """Whether this run's cell is near the thesis' (:data:`pipeline.core.thesis.NEAR_RULE`); None when there is no difference to judge."""
    if comparison.difference is None:
        return None
    tolerance = near_tolerance(float(comparison.entry.text), comparison.entry.unit)
    # on the printed digits, so that 92.0 vs 87.0 is exactly 5 points
    return abs(Decimal(comparison.difference)) <= Decimal(str(round(tolerance, 9)))


def _unit_cell(unit: str) -> str:
    return unit if UNITS[unit] == unit else f"{unit} (difference in {UNITS[unit]})"


def render_comparison(number: int, comparisons: Sequence[CellComparison], anchor: str = "") -> str:
    """The thesis' cells, this run's and their difference, as a table in the page's style."""
    units = sorted({c.entry.unit for c in comparisons})
    # One unit goes into the headings; a table of several (Table 21, the per-trial averages) gets a column.
    one = units[0] if len(units) == 1 else None
    header = (
        "Row",
        "Column",
        f"Thesis ({one})" if one else "Thesis",
        f"This run ({one})" if one else "This run",
        f"This run − thesis ({UNITS[one]})" if one else "This run − thesis",
        *(() if one else ("Unit",)),
        "Near",
    )
    near = [is_near(c) for c in comparisons]
    rows = tuple(
        (
            c.entry.row,
            c.entry.column,
            c.entry.text,
            NOT_PRODUCED if c.reproduced is None else c.reproduced,
            "–" if c.difference is None else c.difference,
            *(() if one else (_unit_cell(c.entry.unit),)),
            {True: "yes", False: "no", None: "–"}[k],
        )
        for c, k in zip(comparisons, near)
    )
    lines = sorted({c.entry.line for c in comparisons})
    compared = sum(k is not None for k in near)
    where = f"line {lines[0]}" if len(lines) == 1 else f"lines {lines[0]}–{lines[-1]}"
    absent = len(comparisons) - sum(c.reproduced is not None for c in comparisons)
    notes = [
        f"{compared} cells compared, {sum(k is True for k in near)} {NEAR_RULE}"
        + (f"; {absent} published cells not produced by this run" if absent else "")
        + ". "
        f"Thesis: as printed in Table {number} (reference/nguyen2016-thesis.txt, {where}); this run: the cell of the "
        "same row and column in the table above; difference = this run − thesis in the table's unit, percentages in "
        "percentage points. Near is closeness only: whether a difference is a finding is for the tests "
        "(table_findings)."
    ]
    if number in _COMPARISON_NOTES:
        notes.append(_COMPARISON_NOTES[number])
    content = TableContent(f"Table {number}: the thesis' published values beside this run's", header, rows, tuple(notes))
    return render_table(content, anchor=anchor)
