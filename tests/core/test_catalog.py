"""The catalog of the study's names (every method has what every stage asks of it) and the registry of the
thesis' published values (each one where the thesis text prints it)."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.core import catalog, thesis
from pipeline.report import report_items


def test_every_method_has_a_colour_a_description_and_a_recorded_column():
    methods = set(catalog.METHOD_ORDER)
    assert set(catalog.METHOD_COLOURS) == set(catalog.METHOD_ABOUT) == set(catalog.RECORDED_COLUMN) == methods
    assert len(set(catalog.METHOD_COLOURS.values())) == len(methods)
    assert catalog.METHOD_ORDER[:4] == catalog.THESIS_METHODS and catalog.CV_METHOD in methods
    assert {m for m, _ in catalog.PER_TRIAL_TABLES} == set(catalog.THESIS_METHODS)


def test_the_catalog_imports_nothing_heavy():
    # Snakemake reads it while it builds the DAG.
    code = "import sys, pipeline.core.catalog; print(sorted(m for m in ('numpy', 'polars', 'scipy', 'mujoco') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]"


# --- the thesis' published values (pipeline.core.thesis) ------------------------------------------------

THESIS_TEXT = Path(__file__).resolve().parents[2].parent / "shared" / "reference" / "nguyen2016-thesis.txt"
# A header line of a thesis table starts with one of these (the two-line headers of Tables 19–22 end in "\tMean").
HEADER_STARTS = ("No. of States", "Number of states", "Evaluation\\Trial", "\tMean")
# Table 21's task headings as the thesis prints them → as the pipeline's CSV names them.
TABLE_21_TASKS = {"self-selected speeds": "self-selected", "fast rotation": "fast rotation", "slow translations": "slow translation"}
_NUMBER = re.compile(r"^\d+(\.\d+)?$")


@pytest.fixture(scope="module")
def thesis_lines() -> list[str]:
    if not THESIS_TEXT.is_file():
        pytest.skip(f"the thesis text is not at {THESIS_TEXT} (a clone without ../shared)")
    return THESIS_TEXT.read_text(encoding="utf-8").splitlines()


def _column_names(lines: list[str], row_line: int) -> list[str]:
    """The thesis' column headings of the table a row line (1-based) belongs to, lower case, one per field."""
    k = row_line - 1
    while not lines[k].startswith(HEADER_STARTS):
        k -= 1
    fields = lines[k].split("\t")
    if not lines[k].startswith("\tMean"):
        return [field.lower() for field in fields]
    tasks, task = [], ""
    for field in lines[k - 1].split("\t"):  # task names span their Mean and Deviation columns
        task = field.strip().lower() or task
        tasks.append(TABLE_21_TASKS.get(task, task))
    return [f"{task} {stat.lower()}" for task, stat in zip(tasks, fields)]


def _caption_below(lines: list[str], row_line: int) -> int:
    for line in lines[row_line:]:
        if match := re.match(r"^Table (\d+): [^\t]*$", line):
            return int(match.group(1))
    raise AssertionError(f"no table caption below line {row_line}")


def test_every_registered_value_has_a_report_item_a_known_unit_and_a_finite_value():
    table_items = {
        int(match.group(1))
        for item in report_items.THESIS_ITEMS
        if item.kind == "table" and (match := re.match(r"table_(\d{2})_", item.name))
    }
    cells = [(entry.table, entry.row, entry.column) for entry in thesis.THESIS_VALUES]
    assert len(cells) == len(set(cells)), "a cell is registered twice"
    for entry in thesis.THESIS_VALUES:
        assert entry.table in table_items, entry
        assert entry.unit in thesis.UNITS, entry
        assert math.isfinite(entry.value), entry
    # The tables the report regenerates as summaries and grids all have their values registered.
    assert {4, 8, 12, 19, 20, 21, 22, 23, 24} <= set(thesis.registered_tables())


def test_a_registered_value_refuses_an_unknown_unit_or_a_non_number():
    with pytest.raises(ValueError, match="unit must be one of"):
        thesis.ThesisValue(8, "5", "Accuracy (%)", "95.8", "percent", 745)
    with pytest.raises(ValueError, match="text must be a number"):
        thesis.ThesisValue(21, "Rotation (rad/s)", "Slow translation mean", "x", "rad/s", 867)


def test_every_registered_value_is_printed_at_its_row_and_column_in_the_thesis(thesis_lines):
    for entry in thesis.THESIS_VALUES:
        fields = thesis_lines[entry.line - 1].split("\t")
        # The row label is the first field; Tables 23 and 24 add the method in the second (first left blank below).
        row, method = fields[0].lower(), fields[1] if not _NUMBER.match(fields[1]) else ""
        assert row or method, (entry, fields)
        if row:
            assert entry.row.lower() == row or entry.row.lower().startswith(row + ": "), (entry, fields)
        if method:
            assert entry.row.endswith(": " + method), (entry, fields)
        names = _column_names(thesis_lines, entry.line)
        assert entry.column.lower() in names, (entry, names)
        assert fields[names.index(entry.column.lower())] == entry.text, (entry, fields)
        assert _caption_below(thesis_lines, entry.line) == entry.table, entry


@pytest.mark.parametrize("number", [4, 8, 12, 19, 20, 21, 22])
def test_every_number_of_a_summary_or_grid_table_is_registered(thesis_lines, number):
    caption = next(k for k, line in enumerate(thesis_lines) if re.match(rf"^Table {number}: [^\t]*$", line))
    k = caption - 1
    while not thesis_lines[k].startswith(HEADER_STARTS):
        k -= 1
    printed = [field for line in thesis_lines[k + 1 : caption] for field in line.split("\t")[1:] if _NUMBER.match(field)]
    assert len(printed) == len(thesis.values_of(number))


def test_spot_values_read_from_the_thesis_text(thesis_lines):
    # (table, row label as printed, field, registered row, registered column): the field counted by hand.
    spots = (
        (4, "5", 1, "5", "10"),
        (4, "2", 4, "2", "25"),
        (8, "5", 1, "5", "Accuracy (%)"),
        (12, "3", 2, "3", "HMMs in Translation mode"),
        (19, "4HMMs", 5, "4HMMs", "COMBINED mean"),
        (20, "SwitchFunc", 1, "SwitchFunc", "ROTATION mean"),
        (20, "2HMMs_RotTra", 4, "2HMMs_RotTra", "TRANSLATION deviation"),
        (21, "Translation (cm/s)", 5, "Translation (cm/s)", "Slow translation mean"),
        (22, "4HMMs", 4, "4HMMs", "Slow translation deviation"),
        (24, "4HMMs", 12, "Duration of Prediction Error (second): 4HMMs", "Avg."),
    )
    registered = {(e.table, e.row, e.column): e.text for e in thesis.THESIS_VALUES}
    for table, label, field, row, column in spots:
        caption = next(k for k, line in enumerate(thesis_lines) if re.match(rf"^Table {table}: [^\t]*$", line))
        line = next(line for line in reversed(thesis_lines[caption - 12 : caption]) if label in line.split("\t")[:2])
        assert registered[(table, row, column)] == line.split("\t")[field], (table, row, column)


def test_the_thesis_registry_imports_nothing_heavy():
    code = "import sys, pipeline.core.thesis; print(sorted(m for m in ('numpy', 'polars', 'scipy', 'mujoco') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]"
