"""The thesis' own published numbers (Nguyen 2016), for the report to show beside each reproduced table.

Transcribed by hand from ``../shared/reference/nguyen2016-thesis.txt`` (an OCR'd text whose tables
came out tab-separated and legible); every entry keeps the line it was read from, and
``tests/core/test_catalog.py`` checks each one against that line. Values are kept as printed
(``"100"``, ``"0.00"``, ``"2.520"``) so that the report shows what the thesis shows, and a
difference is computed from the printed digits, not from a binary float.

Each entry names its cell as the *reproduced* table's CSV does (row label in the first column,
column heading), so that :mod:`pipeline.report.thesis_comparison` can find the pipeline's value for it.
Imports nothing heavy (Snakemake may read it while it builds the DAG, as it reads
:mod:`pipeline.core.catalog`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# The board (line 664): 571 × 89 × 50 mm, 2.0 kg; its length is the grip-to-grip lever L (line 461).
BOARD_LENGTH_M = 0.571
BOARD_MASS_KG = 2.0
# The 2016 program's online calibration, added to the raw forces before the dead zone (N; the kuka2016
# README: Fx_cal = Fx − 3.6, Fy_cal = Fy + 3, Fz_cal = Fz − 14.5).
CALIBRATION_2016_N = {"fx": -3.6, "fy": 3.0, "fz": -14.5}

# The person's behaviour the simulated person is held against: Table 21's speeds (lines 867–868; the
# translation ones in m/s) and section 4.5's |F| = sqrt(fx² + fy²) over the interaction data (line 807).
THESIS_SPEEDS = {  # (task, setting): (mean, sd) in rad/s or m/s
    ("ROTATION", "self_selected"): (0.34, 0.05),
    ("TRANSLATION", "self_selected"): (0.1583, 0.0173),
    ("ROTATION", "fast"): (0.76, 0.04),
    ("TRANSLATION", "slow"): (0.0742, 0.0058),
}
THESIS_FORCE = (9.13, 5.33)  # mu, sigma (N)

# Unit of a registered value → unit of a difference between two such values.
UNITS: dict[str, str] = {
    "%": "percentage points",
    "switches": "switches",
    "s": "s",
    "rad/s": "rad/s",
    "cm/s": "cm/s",
}
# What the thesis prints where a value was not measured (Table 21's "x").
NOT_MEASURED = "x"
# How close a value of this run must come to a published one to count as near it (the report's
# cell comparisons; the findings' published-value claims).
NEAR_RULE = "within ±5 points (percentages) or ±10 % of the thesis' value (other units; ±0.1 where it is 0)"


def near_tolerance(published: float, unit: str) -> float:
    """The largest |this run − published| that is near (:data:`NEAR_RULE`), in the unit of ``published``
    (percentages in points)."""
    if unit == "%":
        return 5.0
    return 0.1 * abs(published) if published else 0.1


@dataclass(frozen=True)
class ThesisValue:
    """One published cell.

    Attributes
    ----------
    table : int
        The thesis' table number.
    row, column : str
        The cell as the reproduced table's CSV names it: first-column label and column heading.
    text : str
        The value exactly as the thesis prints it (e.g. ``"95.8"``).
    unit : str
        A key of :data:`UNITS` (``"%"``: a difference is in percentage points).
    line : int
        1-based line of ``nguyen2016-thesis.txt`` the value was read from.
    """

    table: int
    row: str
    column: str
    text: str
    unit: str
    line: int

    def __post_init__(self) -> None:
        if self.unit not in UNITS:
            raise ValueError(f"unit must be one of {sorted(UNITS)} (got {self.unit!r})")
        try:
            number = float(self.text)
        except ValueError:
            raise ValueError(f"text must be a number as printed (got {self.text!r})") from None
        if not math.isfinite(number):
            raise ValueError(f"text must be finite (got {self.text!r})")

    @property
    def value(self) -> float:
        return float(self.text)


def _rows(table: int, columns: tuple[str, ...], unit: str, rows: tuple[tuple[int, str, str], ...]) -> tuple[ThesisValue, ...]:
    """Entries of a block of (line, row label, the line's values separated by spaces); ``x`` is skipped."""
    out = []
    for line, row, printed in rows:
        cells = printed.split()
        if len(cells) != len(columns):
            raise ValueError(f"Table {table}, line {line}: {len(columns)} values expected (got {len(cells)})")
        out += [ThesisValue(table, row, column, text, unit, line) for column, text in zip(columns, cells) if text != NOT_MEASURED]
    return tuple(out)


def _averages(table: int, first_line: int, switches: str, run_time: str, error: str) -> tuple[ThesisValue, ...]:
    """The "Avg." column of a per-trial table (Tables 5–7, 9–11, 13–18): three consecutive lines.

    Only the average: the reproduced trials are other trials, so trial i of the thesis and trial i
    of the run have nothing in common but their number.
    """
    return (
        ThesisValue(table, "No. of switching", "Avg.", switches, "switches", first_line),
        ThesisValue(table, "Run time (second)", "Avg.", run_time, "s", first_line + 1),
        ThesisValue(table, "Duration of Prediction Error (second)", "Avg.", error, "s", first_line + 2),
    )


_SUMMARY_COLUMNS = tuple(f"{task} {stat}" for task in ("ROTATION", "TRANSLATION", "COMBINED", "Overall") for stat in ("mean", "deviation"))
_FAST_SLOW_COLUMNS = tuple(f"{task} {stat}" for task in ("Fast rotation", "Slow translation", "Overall") for stat in ("mean", "deviation"))
# Table 21's columns (its "x" cells, not measured, are left out of the rows)
_SPEED_COLUMNS = tuple(
    f"{setting} {stat}" for setting in ("Self-selected", "Fast rotation", "Slow translation") for stat in ("mean", "deviation")
)
_ERROR_ROW = "Duration of Prediction Error (second): "

THESIS_VALUES: tuple[ThesisValue, ...] = (
    # Table 4 (lines 708–712): 2HMMs_OnlyImp test accuracy (%), states × sequence length. Row 5 prints
    # 86.6 and 91.6 where its other cells round (52/60 and 55/60 of the test windows would round to
    # 86.7 and 91.7); kept as printed.
    *_rows(
        4,
        ("10", "15", "20", "25", "30", "35"),
        "%",
        (
            (709, "2", "88.3 90.0 95.0 96.7 96.7 96.7"),
            (710, "3", "90.0 93.3 93.3 95.0 95.0 95.0"),
            (711, "4", "88.3 88.3 95.0 95.0 95.0 95.0"),
            (712, "5", "86.6 91.6 96.7 95.0 95.0 95.0"),
        ),
    ),
    # Tables 5–7 (lines 717–733): 2HMMs_OnlyImp per trial, the Avg. column.
    *_averages(5, 717, "2.50", "8.74", "1.39"),
    *_averages(6, 724, "4.50", "8.28", "1.88"),
    *_averages(7, 731, "7.6", "11.86", "3.46"),
    # Table 8 (lines 741–747): 2HMMs_RotTra test accuracy (%) per number of states, L = 25.
    *_rows(
        8,
        ("Accuracy (%)",),
        "%",
        (
            (742, "2", "93.3"),
            (743, "3", "93.3"),
            (744, "4", "93.3"),
            (745, "5", "95.8"),
            (746, "6", "95.0"),
            (747, "7", "95.0"),
        ),
    ),
    # Tables 9–11 (lines 752–768): 2HMMs_RotTra per trial, the Avg. column (Table 9 heads its row "Run Time").
    *_averages(9, 752, "1.8", "8.3", "0.62"),
    *_averages(10, 759, "2.9", "7.40", "1.42"),
    *_averages(11, 766, "4.1", "10.18", "1.20"),
    # Table 12 (lines 776–780): 4HMMs test accuracy (%) per number of states and robot mode.
    *_rows(
        12,
        ("HMMs in Rotation mode", "HMMs in Translation mode"),
        "%",
        (
            (777, "2", "98.3 93.3"),
            (778, "3", "98.3 96.7"),
            (779, "4", "95.0 95.0"),
            (780, "5", "95.0 95.0"),
        ),
    ),
    # Tables 13–15 (lines 785–801): 4HMMs per trial; Tables 16–18 (lines 810–826): SwitchFunc per trial.
    *_averages(13, 785, "1.2", "9.25", "0.78"),
    *_averages(14, 792, "2.3", "7.77", "1.61"),
    *_averages(15, 799, "3.0", "10.07", "1.26"),
    *_averages(16, 810, "0", "11.54", "0"),
    *_averages(17, 817, "2", "6.24", "0.73"),
    *_averages(18, 824, "2.2", "9.93", "0.68"),
    # Table 19 (lines 832–838): number of mode switches, mean and deviation per task and overall.
    *_rows(
        19,
        _SUMMARY_COLUMNS,
        "switches",
        (
            (835, "2HMMs_OnlyImp", "2.50 1.72 4.50 2.55 7.60 4.17 4.87 3.59"),
            (836, "2HMMs_RotTra", "1.80 1.03 2.90 1.73 4.10 1.97 2.93 1.84"),
            (837, "4HMMs", "1.20 1.32 2.30 0.95 3.00 1.05 2.17 1.31"),
            (838, "SwitchFunc", "0.00 0.00 2.00 0.00 2.20 0.63 1.40 1.07"),
        ),
    ),
    # Table 20 (lines 842–848): accuracy (%). 2HMMs_OnlyImp ROTATION prints 84.8 where the prose
    # (line 706) says 84.7 %; Table 5's trials give 84.79, so the table's 84.8 is kept.
    *_rows(
        20,
        _SUMMARY_COLUMNS,
        "%",
        (
            (845, "2HMMs_OnlyImp", "84.8 10.9 78.1 6.5 73.1 12.5 78.7 11.0"),
            (846, "2HMMs_RotTra", "92.9 5.8 81.6 9.4 88.0 5.0 87.5 8.2"),
            (847, "4HMMs", "92.0 10.8 80.6 10.1 88.1 7.2 86.9 10.3"),
            (848, "SwitchFunc", "100 0 88.2 2.3 93.7 3.1 93.9 5.3"),
        ),
    ),
    # Table 21 (lines 865–868): speeds; "x" (not measured) is left out.
    *_rows(21, _SPEED_COLUMNS, "rad/s", ((867, "Rotation (rad/s)", "0.34 0.05 0.76 0.04 x x"),)),
    *_rows(21, _SPEED_COLUMNS, "cm/s", ((868, "Translation (cm/s)", "15.83 1.73 x x 7.42 0.58"),)),
    # Table 22 (lines 872–879, a blank line inside): accuracy (%) in fast rotation and slow translation.
    *_rows(
        22,
        _FAST_SLOW_COLUMNS,
        "%",
        (
            (875, "2HMMs_OnlyImp", "90.4 12.9 43.3 23.7 67.0 30.4"),
            (876, "2HMMs_RotTra", "93.7 4.7 62.9 14.5 78.3 19.0"),
            (878, "4HMMs", "92.9 8.6 69.7 20.1 81.3 19.2"),
            (879, "SwitchFunc", "10.7 4.0 2.0 4.5 6.4 6.0"),
        ),
    ),
    # Tables 23 (lines 883–888) and 24 (lines 892–897): run time and each method's error duration,
    # the Avg. column only (the trials are other trials, as in Tables 5–18).
    *_rows(
        23,
        ("Avg.",),
        "s",
        (
            (884, "Run time (second)", "4.02"),
            (885, _ERROR_ROW + "2HMMs_OnlyImp", "0.40"),
            (886, _ERROR_ROW + "2HMMs_RotTra", "0.25"),
            (887, _ERROR_ROW + "4HMMs", "0.29"),
            (888, _ERROR_ROW + "SwitchFunc", "3.58"),
        ),
    ),
    *_rows(
        24,
        ("Avg.",),
        "s",
        (
            (893, "Run time (second)", "7.69"),
            (894, _ERROR_ROW + "2HMMs_OnlyImp", "4.36"),
            (895, _ERROR_ROW + "2HMMs_RotTra", "2.83"),
            (896, _ERROR_ROW + "4HMMs", "2.23"),
            (897, _ERROR_ROW + "SwitchFunc", "7.53"),
        ),
    ),
)


def values_of(table: int) -> tuple[ThesisValue, ...]:
    """The registered cells of one thesis table, in registry order (empty when none)."""
    return tuple(entry for entry in THESIS_VALUES if entry.table == table)


def registered_tables() -> tuple[int, ...]:
    return tuple(sorted({entry.table for entry in THESIS_VALUES}))
