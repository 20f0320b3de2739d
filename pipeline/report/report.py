"""``reports/report.html``: one self-contained page in the order of the thesis' chapter 4.

:func:`build_report` is pure: expected items, table contents, PNG bytes, the list of Rerun
files and the provenance in, one HTML string out (the same inputs always give the same
bytes: no clock, no random ids, no absolute paths). :func:`run_report` reads the Markdown/CSV
tables under ``reports/tables/``, the PNGs under ``reports/figures/`` and the ``.rrd`` files
under ``reports/rerun/``, and writes the page atomically.

Every table and figure the page should hold is named up front by a :class:`ReportItem`
(:data:`THESIS_ITEMS` is the list of DESIGN.md); an item whose file is absent is shown as "not
produced" where it belongs and listed at the top, instead of failing the build.
"""

from __future__ import annotations

import base64
import csv
import fnmatch
import html
import importlib.metadata
import io
import os
import platform
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from decimal import Decimal
from pathlib import Path
from typing import Literal

from pipeline import __version__
from pipeline.core.errors import PipelineError
from pipeline.core.fileio import atomic_path, sha256_file
from pipeline.core.catalog import METHOD_ABOUT, METHOD_COLOURS
from pipeline.report.figures import METHODS
from pipeline.evaluation.findings import CAUSE_SEPARATOR, NO_CAUSE, REPRODUCED
from pipeline.sim.config import SimConfig
from pipeline.core.thesis import NEAR_RULE, THESIS_VALUES, UNITS, ThesisValue, near_tolerance

SECTIONS: tuple[tuple[str, str], ...] = (
    ("findings", "What this run finds"),
    ("setup", "Setup and parameters"),
    ("selection", "Model selection"),
    ("methods", "Results per method"),
    ("summaries", "Summaries with significance"),
    ("fast_slow", "Fast rotation and slow translation"),
    ("real", "Real-data results (kuka2016)"),  # the kind of dataset: the thesis robot's files
    ("recorded", "Recorded datasets"),
    ("validation", "Is the simulation real enough?"),
    ("cross_subject", "Across simulated subjects (beyond the thesis)"),
    ("rerun", "Rerun recordings"),
    ("provenance", "What produced this report"),
)
# Packages whose versions decide the numbers and the files (importlib.metadata names).
PACKAGES: tuple[str, ...] = ("numpy", "scipy", "polars", "pyarrow", "hmmlearn", "scikit-learn", "mujoco", "mcap",
                             "mcap-ros2-support", "matplotlib", "rerun-sdk", "snakemake")


@dataclass(frozen=True)
class ReportItem:
    """One table or figure the report should show.

    Attributes
    ----------
    kind : {"table", "figure"}
    name : str
        File stem under the tables or figures folder (no extension), or an ``fnmatch`` pattern
        such as ``"table_04_*"`` (:func:`find_products` keeps a dataset's files, ending in
        ``_<dataset>``, to the items whose names end so: ``table_08_*`` is the simulated Table 8 only).
    label : str
        How the page names it ("Table 4", "Figure 29", "Welch's t-tests").
    section : str
        Key of :data:`SECTIONS` (not ``rerun`` or ``provenance``, which the page writes itself).
    subsection : str
        Optional heading the item sits under inside its section.
    caption : str
        Figure caption shown under the image (default: the label).
    """

    kind: Literal["table", "figure"]
    name: str
    label: str
    section: str
    subsection: str = ""
    caption: str = ""
    thesis_values: bool = True  # show the thesis' published cells beside it (a numbered thesis table)

    def __post_init__(self) -> None:
        if self.kind not in ("table", "figure"):
            raise ValueError(f"kind must be 'table' or 'figure' (got {self.kind!r})")
        if self.section not in dict(SECTIONS) or self.section in ("rerun", "provenance"):
            raise ValueError(f"section must be one of {[k for k, _ in SECTIONS[:-2]]} (got {self.section!r})")

    def matches(self, stem: str) -> bool:
        return fnmatch.fnmatchcase(stem, self.name)


def _t(number: int, section: str, subsection: str = "") -> ReportItem:
    return ReportItem("table", f"table_{number:02d}_*", f"Table {number}", section, subsection)


# The thesis' captions (chapters 4 and 5), with what the regenerated figure adds.
FIGURE_CAPTIONS = {
    29: "Example of translation movement using 4HMMs: wrench features, decision vs intent "
        "(0 = translation, 1 = rotation), paths of both grips.",
    30: "Example of rotation movement using 4HMMs.",
    31: "Example of translation followed by rotation using 4HMMs.",
    32: "Fast rotation (left) and slow translation (right): every method's decisions on the same trials.",
    33: "Number of switching mode with different methods. Error bars represent ± deviation of number of switches "
        "across the completed trials (k/n at a bar's foot: completed of all trials; a method with no completed trial in "
        "a task has no bar and is not ranked). Stars indicate significance (Welch's t-test, Holm-corrected per metric).",
    34: "Comparison of accuracies of recognition using different methods. Error bars represent ± deviation of "
        "accuracy across the completed trials (no bar: no completed trial, not ranked). Stars indicate significance "
        "(Welch's t-test, Holm-corrected per metric).",
    35: "Accuracy in fast rotation and slow translation. Error bars represent ± deviation of accuracy across the "
        "completed trials. Stars indicate significance (Welch's t-test, Holm-corrected per metric).",
}


def _f(number: int, section: str, subsection: str = "") -> ReportItem:
    return ReportItem("figure", f"figure_{number:02d}_*", f"Figure {number}", section, subsection,
                      f"Figure {number}: {FIGURE_CAPTIONS.get(number, '')}".rstrip(": "))


_PER_METHOD = (("2HMMs_OnlyImp (thesis 4.1)", (5, 6, 7)), ("2HMMs_RotTra (thesis 4.2)", (9, 10, 11)),
               ("4HMMs (thesis 4.3)", (13, 14, 15)), ("SwitchFunc (thesis 4.4)", (16, 17, 18)))

FINDINGS_CLAIMS = "table_findings_claims"  # pipeline.evaluation.findings: one row per claim, its verdict and sentence
SIM_VERDICT = "table_sim_validation_verdict"  # pipeline.studies.validate: the out-of-sample checks, a sentence first
THESIS_ITEMS: tuple[ReportItem, ...] = (
    ReportItem("table", FINDINGS_CLAIMS, "The thesis' claims, one by one", "findings", thesis_values=False),
    ReportItem("table", "table_findings", "Every comparison behind the claims", "findings", thesis_values=False),
    _t(4, "selection", "2HMMs_OnlyImp: states × sequence length"),
    ReportItem("figure", "figure_selection_onlyimp_states_lengths", "Heatmap of Table 4", "selection",
               "2HMMs_OnlyImp: states × sequence length"),
    _t(8, "selection", "2HMMs_RotTra: states"),
    ReportItem("figure", "figure_selection_rottra_states", "Heatmap of Table 8", "selection", "2HMMs_RotTra: states"),
    _t(12, "selection", "4HMMs: states per robot mode"),
    ReportItem("figure", "figure_selection_4hmms_states", "Heatmap of Table 12", "selection",
               "4HMMs: states per robot mode"),
    _f(29, "methods", "Examples with 4HMMs"),
    _f(30, "methods", "Examples with 4HMMs"),
    _f(31, "methods", "Examples with 4HMMs"),
    *(_t(number, "methods", heading) for heading, numbers in _PER_METHOD for number in numbers),
    _t(19, "summaries", "Mode switches"),
    _f(33, "summaries", "Mode switches"),
    _t(20, "summaries", "Accuracy"),
    _f(34, "summaries", "Accuracy"),
    ReportItem("table", "table_welch_tests", "Tests between methods (Welch, paired t, Wilcoxon; raw and Holm-corrected p)", "summaries",
               "Significance"),
    ReportItem("figure", "figure_latency_distributions", "Detection latencies", "summaries", "Detection latency"),
    ReportItem("table", "table_detection_latency", "Detection latency per method and task", "summaries",
               "Detection latency"),
    _t(21, "fast_slow"),
    _f(32, "fast_slow"),
    _t(22, "fast_slow"),
    _f(35, "fast_slow"),
    _t(23, "fast_slow"),
    _t(24, "fast_slow"),
    ReportItem("table", "table_welch_tests_fast_slow", "Tests between methods, fast rotation and slow translation",
               "fast_slow"),
    ReportItem("table", SIM_VERDICT, "Out-of-sample checks of the simulation", "validation"),
    ReportItem("table", "table_sim_validation", "Simulated windows against the real kuka2016 windows", "validation"),
    ReportItem("figure", "figure_sim_validation", "Window statistics, simulated beside real", "validation",
               caption="Window mean, |mean|, sd and lag-1 autocorrelation inside a window per feature and intent: "
                       "simulated (rotation- and translation-mode training campaigns) beside the real kuka2016 windows."),
    ReportItem("table", "table_sim_validation_statistics", "Window statistics, simulated beside real (medians, quartiles)",
               "validation"),
    ReportItem("table", "table_sim_calibration", "Where the simulated person's and sensor's values come from, "
               "beside what the recordings give", "validation"),
    ReportItem("table", "table_sim_behaviour", "The simulated person against the published behaviour (Table 21, "
               "section 4.5, how the trials ended)", "validation"),
    ReportItem("table", "table_cross_subject", "Cross-subject evaluation: within-subject against leave-one-subject-out",
               "cross_subject"),
    ReportItem("figure", "figure_cross_subject", "Per-subject accuracy, within-subject and leave-one-subject-out",
               "cross_subject",
               caption="Window accuracy of each simulated subject's test trials, trained within subject (solid bar, "
                       "open dots) and on the other subjects (hatched bar, filled dots), joined per subject; bars "
                       "mean ± sd over subjects; Welch's t-test of within against cross (uncorrected)."),
)


def eval_table_items() -> tuple[ReportItem, ...]:
    """The evaluation's tables that :data:`THESIS_ITEMS` does not name, where their own entry of
    :data:`pipeline.report.eval_tables.EVAL_TABLES` puts them (at the end of that section)."""
    from pipeline.report.eval_tables import EVAL_TABLES

    return tuple(ReportItem("table", stem, placed.label, placed.section, placed.subsection, thesis_values=False)
                 for stem, placed in EVAL_TABLES.items() if placed is not None)


def real_items(name: str | None) -> tuple[ReportItem, ...]:
    """What the reference kuka2016 dataset ``name`` adds to the page (nothing when there is none)."""
    if name is None:
        return ()
    return (
        ReportItem("table", f"table_08_*_{name}", f"Table 8 on the {name} sequences", "real",
                   "Model selection on the recorded 2016 sequences"),
        ReportItem("figure", f"figure_selection_rottra_states_{name}", f"Heatmap of Table 8 ({name})", "real",
                   "Model selection on the recorded 2016 sequences"),
        ReportItem("table", f"table_replay_agreement_{name}", f"{name} replay: agreement with the online decisions",
                   "real", "Replay of the recorded 2016 log"),
        ReportItem("table", "table_robot_identification", "Robot identification: real log vs simulation", "real",
                   "Robot identification from the recorded 2016 log"),
        ReportItem("table", f"table_variants_{name}", f"Recognizer variants on the {name} windows (beyond the thesis; "
                   "thesis Table 8: 95.8 %)", "real", "Beyond the thesis: recognizer variants"),
        ReportItem("figure", f"figure_variants_window_{name}", f"Accuracy against window length ({name})", "real",
                   "Beyond the thesis: recognizer variants",
                   caption=f"Balanced accuracy against window length L on the {name} windows: per L the best cv accuracy "
                           "(grouped cross-validation on the train split) and the test accuracy of that variant, the thesis' "
                           "setting, and the thesis' 95.8 % (Table 8, 5 states, L = 25)."),
    )


@dataclass(frozen=True)
class TableContent:
    """A table as the page shows it: title line, header, body rows and notes (all text)."""

    title: str
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class Provenance:
    """What produced the page.

    Attributes
    ----------
    config_hash : str
        Hash of the workflow configuration (``pipeline.core.config.config_hash``).
    data_date : str
        When the data were recorded or simulated, as given by the caller (e.g. from the MCAP
        metadata); never the build's wall clock, so that rebuilding gives the same page.
    versions : mapping of package → version
    data_files : sequence of (name, sha256)
        Input files that identify the data (optional).
    """

    config_hash: str
    data_date: str
    versions: Mapping[str, str]
    data_files: Sequence[tuple[str, str]] = ()


# --- reading the products ---------------------------------------------------------------------


_MD_TITLE = re.compile(r"^\*\*(.+)\*\*\s*$")
_MD_NOTE = re.compile(r"^\*(.+?)\*\s*$")


def read_table(stem: Path) -> TableContent:
    """A table from ``<stem>.csv`` (cells) and ``<stem>.md`` (title and notes, when present).

    The CSV is what tools read, so the cells come from it verbatim; the Markdown file written by
    :func:`pipeline.core.tables.write_table` adds the bold title line and the italic notes.
    """
    csv_path = stem.with_name(stem.name + ".csv")
    try:
        rows = list(csv.reader(io.StringIO(csv_path.read_text(encoding="utf-8"))))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise PipelineError(csv_path, "", f"expected a CSV table, got {exc.__class__.__name__}: {exc}") from None
    if not rows:
        raise PipelineError(csv_path, "", "expected a header row, got an empty file")
    title, notes = stem.name, []
    md_path = stem.with_name(stem.name + ".md")
    if md_path.exists():
        for line in md_path.read_text(encoding="utf-8").splitlines():
            line = line.rstrip()
            if (match := _MD_TITLE.match(line)) and title == stem.name:
                title = match.group(1)
            elif (match := _MD_NOTE.match(line)) and not line.startswith("**"):
                notes.append(match.group(1).replace(r"\|", "|"))
    return TableContent(title=title, header=tuple(rows[0]), rows=tuple(tuple(r) for r in rows[1:]), notes=tuple(notes))


def find_products(expected: Sequence[ReportItem], tables_dir: Path, figures_dir: Path,
                  datasets: Sequence[str] = ()) -> dict[ReportItem, Path | None]:
    """The file stem each expected item resolves to (the first match in name order), or None.

    ``datasets``: recorded datasets whose files end in ``_<name>``; such a file is matched only by
    an item whose own name ends so (``table_08_*`` is the simulated Table 8, never a dataset's).
    """
    table_stems = sorted({p.with_suffix("") for p in Path(tables_dir).glob("*.csv")}) if Path(tables_dir).is_dir() else []
    figure_stems = sorted({p.with_suffix("") for p in Path(figures_dir).glob("*.png")}) if Path(figures_dir).is_dir() else []
    suffixes = tuple(f"_{name}" for name in datasets)

    def fits(item: ReportItem, stem: str) -> bool:
        own = next((x for x in suffixes if stem.endswith(x)), None)
        return item.matches(stem) and (own is None or item.name.endswith(own))

    found: dict[ReportItem, Path | None] = {}
    for item in expected:
        stems = table_stems if item.kind == "table" else figure_stems
        found[item] = next((stem for stem in stems if fits(item, stem.name)), None)
    return found


STUDY_TABLES = (("replay_accuracy", "accuracy against the labels"), ("replay_switches", "mode switches"),
                ("replay_tests", "tests between methods"), ("replay_latency", "detection latency"))
STUDY_SOURCES = {"own": "with its own models", "sim": "with the simulation's models (sim-to-real)"}


def recorded_items(config: Mapping) -> tuple[ReportItem, ...]:
    """What the study of each labelled recorded dataset (``datasets.<name>.study``) adds to the page."""
    items: list[ReportItem] = []
    for name in recorded_names(config):
        section = config["datasets"][name]
        study = section.get("study") if isinstance(section, Mapping) else None
        if not study:
            continue
        for number, slug in ((8, "rottra_states"), (12, "4hmms_states")):
            if number in study.get("grids", []):
                items.append(ReportItem("table", f"table_{number:02d}_{slug}_{name}", f"Table {number} on {name}",
                                        "recorded", f"{name}: model selection on its windows", thesis_values=False))
        for source, key in (("own", "own_methods"), ("sim", "sim_methods")):
            if study.get(key):
                items += [ReportItem("table", f"table_{table}_{source}_{name}", f"{name} {STUDY_SOURCES[source]}: {what}",
                                     "recorded", f"{name}: its test trials replayed {STUDY_SOURCES[source]}",
                                     thesis_values=False)
                          for table, what in STUDY_TABLES]
    return tuple(items)


def recorded_names(config: Mapping) -> tuple[str, ...]:
    """Every recorded dataset of the config (:func:`pipeline.core.config.recorded_dataset_names`)."""
    from pipeline.core.config import recorded_dataset_names

    return tuple(recorded_dataset_names(config))


def software_versions(packages: Sequence[str] = PACKAGES) -> dict[str, str]:
    """Installed versions (importlib.metadata), ``pipeline`` and Python first; absent ones say so."""
    versions = {"pipeline": __version__, "python": platform.python_version()}
    for name in packages:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def setup_rows(sim: SimConfig) -> list[tuple[str, str, str]]:
    """Table 2 and the simulated testbed as (parameter, value, note) rows."""
    r, b, p, s = sim.robot, sim.board, sim.protocol, sim.sensor

    def mean_sd(pair: tuple[float, float], scale: float = 1.0, digits: int = 2) -> str:
        return f"{pair[0] * scale:.{digits}f} ± {pair[1] * scale:.{digits}f}"

    return [
        ("virtual mass m_x, m_y", f"{r.m_x:g} kg, {r.m_y:g} kg", "Table 2: admittance F = m·a + b·v, flange frame"),
        ("damping b_x, b_y", f"{r.b_x:g} kg/s, {r.b_y:g} kg/s", "Table 2"),
        ("virtual inertia i", f"{r.i_z:g} kg·m²", "Table 2: rotation about z at R"),
        ("rotational damping c", f"{r.c_z:g} kg·m²/s", "Table 2"),
        ("dead zone on Fx, Fy", f"± {r.dead_zone_n:g} N", "none on Tz; translation mode sets Tz = 0, rotation mode Fy = 0"),
        ("control rate", f"{r.control_hz:g} Hz", "Euler step of the admittance, position servo (SmartServo-like)"),
        ("servo lag x/y, yaw", f"{sim.servo.lag_s:g} s, {sim.servo.lag_yaw_s:g} s", "first-order lag of the servo set-point"),
        ("servo dead time x/y, yaw", f"{sim.servo.dead_time_s:g} s, {sim.servo.dead_time_yaw_s:g} s",
         "commanded steps take effect this much later"),
        ("board", f"{1000 * b.length_m:.0f} × {1000 * b.width_m:.0f} × {1000 * b.thickness_m:.0f} mm, {b.mass_kg:g} kg",
         "robot grips one end (R), the person the other (H)"),
        ("sensor", f"{s.kind}, white noise sd Fx/Fy {s.white_sd[0]:g} N", "wrench estimated from joint torques"),
        ("recognition rate", "25 Hz (40 ms ticks)", "causal as-of resampling of the 100 Hz streams"),
        ("TRANSLATION path", f"{100 * p.translation_m:.0f} cm straight line", "thesis section 3.5"),
        ("ROTATION path", f"{p.rotation_rad * 180 / 3.141592653589793:.0f}° about R", ""),
        ("COMBINED path", f"{100 * p.translation_m:.0f} cm then {p.combined_rotation_rad * 180 / 3.141592653589793:.0f}°",
         "without stopping"),
        ("self-selected speeds", f"rotation {mean_sd(p.speed_rotation)} rad/s; translation "
         f"{mean_sd(p.speed_translation, 100)} cm/s", "Table 21"),
        ("fast rotation, slow translation", f"{mean_sd(p.speed_fast_rotation)} rad/s; "
         f"{mean_sd(p.speed_slow_translation, 100)} cm/s", "Table 21; robot held in the matching mode"),
        ("trials per task", f"{p.eval_trials}", "closed loop, per method; half in each direction"),
        ("trials per fixed-mode campaign", f"{p.fixed_trials}", "fast rotation, slow translation; half in each direction"),
        ("training trials", f"{2 * p.train_trials_per_intent} per robot mode, {p.train_attempts_per_trial} attempts each",
         "half rotation, half translation"),
        ("simulated subjects", f"{len(p.subjects)} ({', '.join(p.subjects[:3])}{', …' if len(p.subjects) > 3 else ''})",
         "trials go to the subjects in turn"),
    ]


# --- rendering --------------------------------------------------------------------------------


CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Helvetica,Arial,sans-serif;max-width:1180px;margin:2em auto;
padding:0 1.2em;color:#1d1d1d;line-height:1.45}
h1{font-size:1.6em;margin-bottom:.2em}h2{border-bottom:2px solid #ddd;padding-bottom:.2em;margin-top:2.2em}
h3{margin-top:1.6em;color:#333}
table{border-collapse:collapse;margin:.6em 0 .3em;font-size:.88em}
th,td{border-top:1px solid #ccc;border-bottom:1px solid #ccc;padding:.25em .6em;text-align:right}
th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}
caption{caption-side:top;text-align:left;font-weight:600;padding:.3em 0}
.notes{font-size:.8em;color:#555;margin:0 0 1.2em}
figure{margin:1em 0 1.8em}figure img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{font-size:.85em;color:#444}
.missing{color:#9a3412;background:#fff7ed;border-left:4px solid #f97316;padding:.3em .7em}
code{background:#f4f4f4;padding:0 .25em;border-radius:3px}
.swatch{display:inline-block;width:.9em;height:.9em;border-radius:2px;vertical-align:-.1em;margin-right:.35em}
nav ol{columns:2}
.scroll{overflow-x:auto;max-width:100%}
.findings li{margin:.3em 0}
"""


def _e(text: object) -> str:
    return html.escape(str(text), quote=True)


def _anchor(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


def render_table(table: TableContent, anchor: str = "") -> str:
    """An HTML table with a caption and the notes under it."""
    numeric = re.compile(r"^[\s\-−+]?[\d.,]+\s*%?$|^x$|^—$|^$")
    # in a box of its own that scrolls sideways: a wide table (Tables 19, 20: 21 columns) stays on the page
    out = ['<div class="scroll">', f'<table id="{_e(anchor)}">' if anchor else "<table>",
           f"<caption>{_e(table.title)}</caption>", "<thead><tr>"]
    out += [f"<th>{_e(cell)}</th>" for cell in table.header]
    out.append("</tr></thead><tbody>")
    for row in table.rows:
        cells = []
        for k, cell in enumerate(row):
            style = "" if k == 0 or numeric.match(cell) else ' style="text-align:left"'
            cells.append(f"<td{style}>{_e(cell)}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</tbody></table></div>")
    if table.notes:
        out.append('<p class="notes">' + "<br>".join(_e(note) for note in table.notes) + "</p>")
    return "\n".join(out)


def render_figure(png: bytes, caption: str, name: str, anchor: str = "") -> str:
    data = base64.b64encode(png).decode("ascii")
    ident = f' id="{_e(anchor)}"' if anchor else ""
    return (f"<figure{ident}><img alt=\"{_e(caption)}\" src=\"data:image/png;base64,{data}\">"
            f"<figcaption>{_e(caption)} <code>{_e(name)}.png</code> (SVG beside it)</figcaption></figure>")


def _missing(item: ReportItem) -> str:
    where = "reports/tables/" if item.kind == "table" else "reports/figures/"
    ext = ".csv" if item.kind == "table" else ".png"
    return f'<p class="missing">{_e(item.label)}: not produced (expected <code>{_e(where + item.name + ext)}</code>)</p>'


NOT_PRODUCED = "not produced"  # a published cell this run's table does not have
_NUMBER = re.compile(r"^[+-]?\d+(?:\.\d+)?$")
_TABLE_NUMBER = re.compile(r"^table_(\d{2})_")
# What stands beside the thesis' cells, where a reader could take another column for it.
_COMPARISON_NOTES: dict[int, str] = {
    **{number: "This run: Avg. (mean over all its trials, as the thesis' Avg. is over its ten)." for number in
       (5, 6, 7, 9, 10, 11, 13, 14, 15, 16, 17, 18, 23, 24)},
    8: "The thesis' Table 8 is tested on its held-out 2016 sequences (not in ../shared): beside the simulated table it "
       "compares other data; beside the kuka2016 table, the thesis' training sequences split 2:1 by this pipeline "
       "(unless the held-out files are given as test_sequences).",
    **{number: "This run: mean and deviation (sample SD) over the completed trials; the thesis' person completed "
               "every trial." for number in (19, 20, 22)},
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
    """Whether this run's cell is near the thesis' (:data:`NEAR_RULE`); None when there is no difference to judge."""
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
    header = ("Row", "Column", f"Thesis ({one})" if one else "Thesis", f"This run ({one})" if one else "This run",
              f"This run − thesis ({UNITS[one]})" if one else "This run − thesis", *(() if one else ("Unit",)), "Near")
    near = [is_near(c) for c in comparisons]
    rows = tuple((c.entry.row, c.entry.column, c.entry.text, NOT_PRODUCED if c.reproduced is None else c.reproduced,
                  "–" if c.difference is None else c.difference, *(() if one else (_unit_cell(c.entry.unit),)),
                  {True: "yes", False: "no", None: "–"}[k])
                 for c, k in zip(comparisons, near))
    lines = sorted({c.entry.line for c in comparisons})
    compared = sum(k is not None for k in near)
    where = f"line {lines[0]}" if len(lines) == 1 else f"lines {lines[0]}–{lines[-1]}"
    absent = len(comparisons) - sum(c.reproduced is not None for c in comparisons)
    notes = [f"{compared} cells compared, {sum(k is True for k in near)} {NEAR_RULE}"
             + (f"; {absent} published cells not produced by this run" if absent else "") + ". "
             f"Thesis: as printed in Table {number} (reference/nguyen2016-thesis.txt, {where}); this run: the cell of the "
             "same row and column in the table above; difference = this run − thesis in the table's unit, percentages in "
             "percentage points. Near is closeness only: whether a difference is a finding is for the tests "
             "(table_findings)."]
    if number in _COMPARISON_NOTES:
        notes.append(_COMPARISON_NOTES[number])
    content = TableContent(f"Table {number}: the thesis' published values beside this run's", header, rows, tuple(notes))
    return render_table(content, anchor=anchor)


def build_report(
    expected: Sequence[ReportItem],
    *,
    tables: Mapping[str, TableContent],
    figures: Mapping[str, bytes],
    resolved: Mapping[ReportItem, str | None],
    rerun_files: Sequence[str],
    setup: Sequence[tuple[str, str, str]],
    provenance: Provenance,
    title: str = "Intent recognition in human–robot co-manipulation: results",
    thesis_values: Sequence[ThesisValue] = THESIS_VALUES,
) -> str:
    """The page (pure).

    Parameters
    ----------
    expected : sequence of ReportItem
        Everything the page should show, in order within each section (e.g. :data:`THESIS_ITEMS`).
    tables, figures : mapping of file stem → content
        Table contents and PNG bytes of the items that were produced.
    resolved : mapping of item → file stem or None
        Which stem each expected item is (None: not produced).
    rerun_files : sequence of str
        ``.rrd`` paths relative to the page's folder, in display order.
    setup : sequence of (parameter, value, note)
        The setup table (see :func:`setup_rows`).
    provenance : Provenance
    thesis_values : sequence of ThesisValue
        The thesis' published cells (:data:`pipeline.core.thesis.THESIS_VALUES`); each numbered table
        item with registered cells is followed by them beside its own (or "not reproduced").
    """
    missing = [item for item in expected if resolved.get(item) is None]
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
           '<meta name="viewport" content="width=device-width, initial-scale=1">',
           f"<title>{_e(title)}</title>", f"<style>{CSS}</style>", "</head><body>", f"<h1>{_e(title)}</h1>",
           f"<p>Regenerated thesis chapter 4 (Nguyen 2016). Configuration <code>{_e(provenance.config_hash)}</code>, "
           f"data of {_e(provenance.data_date)}, pipeline {_e(provenance.versions.get('pipeline', __version__))}. "
           f"{len(expected) - len(missing)} of {len(expected)} expected tables and figures present.</p>"]
    out.append("<nav><ol>" + "".join(f'<li><a href="#{key}">{_e(heading)}</a></li>' for key, heading in SECTIONS)
               + "</ol></nav>")
    if missing:
        out.append('<div class="missing"><strong>Not produced:</strong> '
                   + ", ".join(_e(item.label) for item in missing) + "</div>")

    for key, heading in SECTIONS:
        out.append(f'<h2 id="{key}">{_e(heading)}</h2>')
        if key == "setup":
            out.append("<p>The simulated testbed of thesis sections 3.1–3.5 (MuJoCo): a person and the robot carry a "
                       "board; the robot decides from its wrist wrench alone whether the person wants to rotate the "
                       "board about its grip R or translate it, and switches its admittance mode.</p>")
            out.append(render_table(TableContent("Table 2 and the simulated testbed", ("parameter", "value", "note"),
                                                 tuple(tuple(row) for row in setup))))
            out.append("<p>Methods (thesis Table 3), one colour each in every figure:</p><ul>")
            for method in METHODS:
                out.append(f'<li><span class="swatch" style="background:{METHOD_COLOURS[method]}"></span>'
                           f"<strong>{_e(method)}</strong>: {_e(METHOD_ABOUT[method])}</li>")
            out.append("</ul>")
        if key == "recorded":
            if any(item.section == key for item in expected):
                out.append("<p>Each recorded dataset with a <code>study:</code> section: the thesis' grids on its own "
                           "windows, then its test-split trials (which its own models never saw) replayed offline "
                           "through the methods, with its own models and/or the simulation's, against its labels.</p>")
            else:
                out.append("<p>No recorded dataset with a <code>study:</code> section in this run's configuration "
                           "(README: bringing your own robot's bags).</p>")
        if key == "findings":
            out.append(_findings_section(_produced(expected, resolved, tables, FINDINGS_CLAIMS)))
        if key == "validation":
            verdict = _produced(expected, resolved, tables, SIM_VERDICT)
            out.append("<p>Every simulated number above stands on the simulated person and sensor. Here their "
                       "windows are held against the real 2016 ones with the recognizers' own features and window "
                       "length: HMMs trained on one side and tested on the other, a classifier asked to tell them "
                       "apart, and the statistics the two differ in. The simulator's values come from the real "
                       "train split and published facts (the calibration table below); the checks that judge it are "
                       "on the real test split, which fed no calibration. Rows on the windows the person was "
                       "calibrated on say so (in-sample).</p>")
            if verdict is not None and verdict.notes:
                out.append(f"<p><strong>{_e(verdict.notes[0])}</strong></p>")
        if key == "cross_subject":
            out.append(_cross_subject_section())
        if key == "rerun":
            out.append(_rerun_section(rerun_files, provenance.versions.get("rerun-sdk", "")))
            continue
        if key == "provenance":
            out.append(_provenance_section(provenance))
            continue
        subsection = None
        for item in (i for i in expected if i.section == key):
            if item.subsection and item.subsection != subsection:
                out.append(f"<h3>{_e(item.subsection)}</h3>")
            subsection = item.subsection
            stem = resolved.get(item)
            if stem is None:
                out.append(_missing(item))
            elif item.kind == "table":
                out.append(render_table(tables[stem], anchor=stem))
            else:
                out.append(render_figure(figures[stem], item.caption or item.label + ".", stem, anchor=stem))
            number = thesis_table_number(item.name) if item.kind == "table" and item.thesis_values else None
            published = [entry for entry in thesis_values if entry.table == number]
            if number is not None and published:
                # Shown for a table that was not produced too: the reader still sees what the thesis had.
                out.append(render_comparison(number, compare_cells(published, tables.get(stem) if stem else None),
                                             anchor=f"{stem or _anchor(item.label)}-thesis"))
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def _produced(expected: Sequence[ReportItem], resolved: Mapping[ReportItem, str | None],
              tables: Mapping[str, TableContent], name: str) -> TableContent | None:
    """The content of the expected table item named ``name``, when it was produced."""
    stem = next((resolved.get(item) for item in expected if item.name == name), None)
    return tables.get(stem) if stem else None


def _findings_section(claims: TableContent | None) -> str:
    """The report's first words: how many of the thesis' claims this run reproduces, one sentence per claim it
    does not, and each likely cause once, numbered (all from ``table_findings_claims``)."""
    if claims is None:
        return ('<p class="missing">The findings (table_findings_claims) were not produced: this page cannot say which of '
                "the thesis' claims this run reproduces.</p>")
    col = {name: claims.header.index(name) for name in ("Claim", "Thesis line", "Data", "Verdict", "This run", "Likely cause")}
    verdicts = [row[col["Verdict"]] for row in claims.rows]
    tally = ", ".join(f"{verdicts.count(v)} {v}" for v in dict.fromkeys(verdicts))
    off = [row for row in claims.rows if row[col["Verdict"]] != REPRODUCED]

    def causes_of(row) -> list[str]:  # a claim's causes; "none shown" is said in its line, not numbered
        return [cause for cause in row[col["Likely cause"]].split(CAUSE_SEPARATOR) if cause and cause != NO_CAUSE]

    causes = list(dict.fromkeys(cause for row in off for cause in causes_of(row)))
    out = [f"<p>This run tests {len(claims.rows)} claims that the thesis' chapters 4 and 5 make: {_e(tally)}.</p>"]
    if not off:
        out.append("<p>It reproduces every claim it tests.</p>")
        return "\n".join(out)
    out.append('<p>Where it disagrees with the thesis:</p><ul class="findings">')
    for row in off:
        refs = [f"({causes.index(cause) + 1})" for cause in causes_of(row)]
        ref = f" Likely cause{'s' if len(refs) > 1 else ''}: {', '.join(refs)}." if refs else " This run shows no likely cause."
        out.append(f"<li><strong>{_e(row[col['Claim']])}</strong> (thesis line {_e(row[col['Thesis line']])}, "
                   f"{_e(row[col['Data']])}) — {_e(row[col['Verdict']])}: {_e(row[col['This run']])}.{_e(ref)}</li>")
    out.append("</ul>")
    if causes:
        out.append('<p>Likely causes, where this run shows one:</p><ol class="findings">')
        out += [f"<li>{_e(cause)}</li>" for cause in causes]
        out.append("</ol>")
    return "\n".join(out)


def _cross_subject_section() -> str:
    """The cross-subject section's introduction (its table and figure follow as items)."""
    return ("<p>The thesis had one person, and so has the default study. Here a campaign of its own simulates "
            "several people, each drawn from the person model's ranges (arm stiffness, damping, force cap, "
            "perception delay, weight share, speed preference, ...; the table's notes give their spread), each with "
            "training trials in the three robot modes and a train/test split of its own. Every method is trained "
            "within subject and leave-one-subject-out, and both are tested on the same windows of the subject's test "
            "trials: how much a recognizer trained on other people loses on a new one "
            "(<code>pipeline cross-subject</code>).</p>")


def _rerun_section(rerun_files: Sequence[str], rerun_version: str) -> str:
    pin = f"=={rerun_version}" if rerun_version and rerun_version != "not installed" else ""
    out = ["<p>Each <code>.rrd</code> file holds one trial: the board and both grips in the plane, the wrench, "
           "both log-likelihoods, the decision against the intent and the robot mode, on the "
           "<code>sim_time</code> and <code>tick</code> timelines. Open one with the Rerun viewer of the SDK that "
           f"wrote it (<code>pip install rerun-sdk{_e(pin)}</code>), from the folder of this page:</p>",
           "<pre><code>rerun &lt;file&gt;</code></pre>"]
    if not rerun_files:
        out.append('<p class="missing">Rerun recordings: not produced (no .rrd files found)</p>')
        return "\n".join(out)
    out.append(f"<p>For example <code>rerun {_e(rerun_files[0])}</code>. {len(rerun_files)} recordings:</p>")
    groups: dict[str, list[str]] = {}
    for path in rerun_files:
        groups.setdefault(os.path.dirname(path) or ".", []).append(path)
    for folder, paths in groups.items():
        out.append(f"<details{' open' if len(groups) == 1 else ''}><summary><code>{_e(folder)}/</code> "
                   f"({len(paths)})</summary><ul>")
        out += [f'<li><a href="{_e(path)}"><code>{_e(os.path.basename(path))}</code></a></li>' for path in paths]
        out.append("</ul></details>")
    return "\n".join(out)


def _provenance_section(provenance: Provenance) -> str:
    out = [f"<p>Configuration hash <code>{_e(provenance.config_hash)}</code>; date of the data: "
           f"{_e(provenance.data_date)}. The page holds no build time, so rebuilding from the same files gives "
           "the same bytes.</p>"]
    out.append(render_table(TableContent("Software versions", ("package", "version"),
                                         tuple((name, version) for name, version in provenance.versions.items()))))
    if provenance.data_files:
        out.append(render_table(TableContent("Input data", ("file", "sha256"),
                                             tuple((name, digest) for name, digest in provenance.data_files))))
    return "\n".join(out)


# --- the edge ---------------------------------------------------------------------------------


def run_report(
    out_html: Path,
    tables_dir: Path,
    figures_dir: Path,
    rerun_dir: Path,
    *,
    expected: Sequence[ReportItem],
    config_hash: str,
    data_date: str,
    sim: SimConfig | None = None,
    data_files: Sequence[Path] = (),
    packages: Sequence[str] = PACKAGES,
    datasets: Sequence[str] = (),
) -> Path:
    """Read the tables, figures and recordings and write the page atomically.

    Parameters
    ----------
    out_html : Path
        Usually ``reports/report.html``; links to the ``.rrd`` files are relative to its folder.
    tables_dir, figures_dir, rerun_dir : Path
        ``reports/tables``, ``reports/figures``, ``reports/rerun`` (absent folders are fine:
        their items are listed as not produced).
    expected : sequence of ReportItem
        What the page should show; :data:`THESIS_ITEMS` for the thesis' chapter 4.
    config_hash, data_date : str
        Shown as given (``data_date`` from the data, e.g. MCAP metadata, never the clock).
    sim : SimConfig, optional
        The testbed configuration for the setup table; the defaults when not given.
    data_files : sequence of Path
        Files whose sha256 identify the data (e.g. the frames Parquet files).
    datasets : sequence of str
        The recorded datasets' names (see :func:`find_products`).
    """
    out_html = Path(out_html)
    resolved_paths = find_products(expected, Path(tables_dir), Path(figures_dir), datasets)
    tables: dict[str, TableContent] = {}
    figures: dict[str, bytes] = {}
    resolved: dict[ReportItem, str | None] = {}
    for item, stem in resolved_paths.items():
        resolved[item] = stem.name if stem is not None else None
        if stem is None:
            continue
        if item.kind == "table":
            tables[stem.name] = read_table(stem)
        else:
            figures[stem.name] = stem.with_name(stem.name + ".png").read_bytes()
    rerun_dir = Path(rerun_dir)
    rrd = sorted(rerun_dir.rglob("*.rrd")) if rerun_dir.is_dir() else []
    base = out_html.parent.resolve()
    rerun_files = [Path(os.path.relpath(path.resolve(), base)).as_posix() for path in rrd]
    provenance = Provenance(config_hash=config_hash, data_date=data_date, versions=software_versions(packages),
                            data_files=tuple((Path(p).name, sha256_file(p)) for p in data_files))
    page = build_report(expected, tables=tables, figures=figures, resolved=resolved, rerun_files=rerun_files,
                        setup=setup_rows(sim or SimConfig()), provenance=provenance)
    with atomic_path(out_html) as tmp:
        tmp.write_bytes(page.encode("utf-8"))
    return out_html
