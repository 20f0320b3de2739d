"""``reports/report.html``: one self-contained page in the order of the thesis' chapter 4.

:func:`build_report` is pure: expected items, table contents, PNG bytes, the list of Rerun
files and the provenance in, one HTML string out (the same inputs always give the same
bytes: no clock, no random ids, no absolute paths). :func:`run_report` reads the Markdown/CSV
tables under ``reports/tables/``, the PNGs under ``reports/figures/`` and the ``.rrd`` files
under ``reports/rerun/``, and writes the page atomically.

Every table and figure the page should hold is named up front by a
:class:`~pipeline.report.report_items.ReportItem` (:data:`pipeline.report.report_items.THESIS_ITEMS`
is the list of DESIGN.md); an item whose file is absent is shown as "not produced" where it belongs
and listed at the top, instead of failing the build. The HTML pieces are in
:mod:`pipeline.report.report_html`, the thesis' published cells beside this run's in
:mod:`pipeline.report.thesis_comparison`; this module reads the products, writes the sections' own
prose (findings, setup, validation, cross-subject, Rerun, provenance) and assembles the page.
"""

from __future__ import annotations

import csv
import datetime
import importlib.metadata
import io
import os
import platform
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from pipeline import __version__
from pipeline.core.errors import PipelineError
from pipeline.core.fileio import atomic_path, read_parquet, sha256_file
from pipeline.core.catalog import METHOD_ABOUT, METHOD_COLOURS
from pipeline.report.figure_style import METHODS
from pipeline.evaluation.findings import CAUSE_SEPARATOR, NO_CAUSE, REPRODUCED
from pipeline.sim.config import SimConfig
from pipeline.core.thesis import THESIS_VALUES, ThesisValue
from pipeline.report.report_html import CSS, TableContent, escape, render_figure, render_table
from pipeline.report.report_items import FINDINGS_CLAIMS, SECTIONS, SIM_VERDICT, ReportItem
from pipeline.report.thesis_comparison import compare_cells, render_comparison, thesis_table_number

# Packages whose versions decide the numbers and the files (importlib.metadata names).
PACKAGES: tuple[str, ...] = (
    "numpy",
    "scipy",
    "polars",
    "pyarrow",
    "hmmlearn",
    "scikit-learn",
    "mujoco",
    "mcap",
    "mcap-ros2-support",
    "matplotlib",
    "rerun-sdk",
    "snakemake",
)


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


def find_products(
    expected: Sequence[ReportItem], tables_dir: Path, figures_dir: Path, datasets: Sequence[str] = ()
) -> dict[ReportItem, Path | None]:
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
        (
            "servo dead time x/y, yaw",
            f"{sim.servo.dead_time_s:g} s, {sim.servo.dead_time_yaw_s:g} s",
            "commanded steps take effect this much later",
        ),
        (
            "board",
            f"{1000 * b.length_m:.0f} × {1000 * b.width_m:.0f} × {1000 * b.thickness_m:.0f} mm, {b.mass_kg:g} kg",
            "robot grips one end (R), the person the other (H)",
        ),
        ("sensor", f"{s.kind}, white noise sd Fx/Fy {s.white_sd[0]:g} N", "wrench estimated from joint torques"),
        ("recognition rate", "25 Hz (40 ms ticks)", "causal as-of resampling of the 100 Hz streams"),
        ("TRANSLATION path", f"{100 * p.translation_m:.0f} cm straight line", "thesis section 3.5"),
        ("ROTATION path", f"{p.rotation_rad * 180 / 3.141592653589793:.0f}° about R", ""),
        (
            "COMBINED path",
            f"{100 * p.translation_m:.0f} cm then {p.combined_rotation_rad * 180 / 3.141592653589793:.0f}°",
            "without stopping",
        ),
        (
            "self-selected speeds",
            f"rotation {mean_sd(p.speed_rotation)} rad/s; translation {mean_sd(p.speed_translation, 100)} cm/s",
            "Table 21",
        ),
        (
            "fast rotation, slow translation",
            f"{mean_sd(p.speed_fast_rotation)} rad/s; {mean_sd(p.speed_slow_translation, 100)} cm/s",
            "Table 21; robot held in the matching mode",
        ),
        ("trials per task", f"{p.eval_trials}", "closed loop, per method; half in each direction"),
        ("trials per fixed-mode campaign", f"{p.fixed_trials}", "fast rotation, slow translation; half in each direction"),
        (
            "training trials",
            f"{2 * p.train_trials_per_intent} per robot mode, {p.train_attempts_per_trial} attempts each",
            "half rotation, half translation",
        ),
        (
            "simulated subjects",
            f"{len(p.subjects)} ({', '.join(p.subjects[:3])}{', …' if len(p.subjects) > 3 else ''})",
            "trials go to the subjects in turn",
        ),
    ]


# --- the page ---------------------------------------------------------------------------------


def _anchor(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


def _missing(item: ReportItem) -> str:
    where = "reports/tables/" if item.kind == "table" else "reports/figures/"
    ext = ".csv" if item.kind == "table" else ".png"
    return f'<p class="missing">{escape(item.label)}: not produced (expected <code>{escape(where + item.name + ext)}</code>)</p>'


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
        Everything the page should show, in order within each section (e.g. :data:`~pipeline.report.report_items.THESIS_ITEMS`).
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
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{escape(title)}</title>",
        f"<style>{CSS}</style>",
        "</head><body>",
        f"<h1>{escape(title)}</h1>",
        f"<p>Regenerated thesis chapter 4 (Nguyen 2016). Configuration <code>{escape(provenance.config_hash)}</code>, "
        f"data of {escape(provenance.data_date)}, pipeline {escape(provenance.versions.get('pipeline', __version__))}. "
        f"{len(expected) - len(missing)} of {len(expected)} expected tables and figures present.</p>",
    ]
    out.append("<nav><ol>" + "".join(f'<li><a href="#{key}">{escape(heading)}</a></li>' for key, heading in SECTIONS) + "</ol></nav>")
    if missing:
        out.append('<div class="missing"><strong>Not produced:</strong> ' + ", ".join(escape(item.label) for item in missing) + "</div>")

    for key, heading in SECTIONS:
        out.append(f'<h2 id="{key}">{escape(heading)}</h2>')
        if key == "setup":
            out.append(
                "<p>The simulated testbed of thesis sections 3.1–3.5 (MuJoCo): a person and the robot carry a "
                "board; the robot decides from its wrist wrench alone whether the person wants to rotate the "
                "board about its grip R or translate it, and switches its admittance mode.</p>"
            )
            out.append(
                render_table(
                    TableContent("Table 2 and the simulated testbed", ("parameter", "value", "note"), tuple(tuple(row) for row in setup))
                )
            )
            out.append("<p>Methods (thesis Table 3), one colour each in every figure:</p><ul>")
            for method in METHODS:
                out.append(
                    f'<li><span class="swatch" style="background:{METHOD_COLOURS[method]}"></span>'
                    f"<strong>{escape(method)}</strong>: {escape(METHOD_ABOUT[method])}</li>"
                )
            out.append("</ul>")
        if key == "recorded":
            if any(item.section == key for item in expected):
                out.append(
                    "<p>Each recorded dataset with a <code>study:</code> section: the thesis' grids on its own "
                    "windows, then its test-split trials (which its own models never saw) replayed offline "
                    "through the methods, with its own models and/or the simulation's, against its labels.</p>"
                )
            else:
                out.append(
                    "<p>No recorded dataset with a <code>study:</code> section in this run's configuration "
                    "(README: bringing your own robot's bags).</p>"
                )
        if key == "findings":
            out.append(_findings_section(_produced(expected, resolved, tables, FINDINGS_CLAIMS)))
        if key == "validation":
            verdict = _produced(expected, resolved, tables, SIM_VERDICT)
            out.append(
                "<p>Every simulated number above stands on the simulated person and sensor. Here their "
                "windows are held against the real 2016 ones with the recognizers' own features and window "
                "length: HMMs trained on one side and tested on the other, a classifier asked to tell them "
                "apart, and the statistics the two differ in. The simulator's values come from the real "
                "train split and published facts (the calibration table below); the checks that judge it are "
                "on the real test split, which fed no calibration. Rows on the windows the person was "
                "calibrated on say so (in-sample).</p>"
            )
            if verdict is not None and verdict.notes:
                out.append(f"<p><strong>{escape(verdict.notes[0])}</strong></p>")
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
                out.append(f"<h3>{escape(item.subsection)}</h3>")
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
                out.append(
                    render_comparison(
                        number, compare_cells(published, tables.get(stem) if stem else None), anchor=f"{stem or _anchor(item.label)}-thesis"
                    )
                )
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def _produced(
    expected: Sequence[ReportItem], resolved: Mapping[ReportItem, str | None], tables: Mapping[str, TableContent], name: str
) -> TableContent | None:
    """The content of the expected table item named ``name``, when it was produced."""
    stem = next((resolved.get(item) for item in expected if item.name == name), None)
    return tables.get(stem) if stem else None


def _findings_section(claims: TableContent | None) -> str:
    """The report's first words: how many of the thesis' claims this run reproduces, one sentence per claim it
    does not, and each likely cause once, numbered (all from ``table_findings_claims``)."""
    if claims is None:
        return (
            '<p class="missing">The findings (table_findings_claims) were not produced: this page cannot say which of '
            "the thesis' claims this run reproduces.</p>"
        )
    col = {name: claims.header.index(name) for name in ("Claim", "Thesis line", "Data", "Verdict", "This run", "Likely cause")}
    verdicts = [row[col["Verdict"]] for row in claims.rows]
    tally = ", ".join(f"{verdicts.count(v)} {v}" for v in dict.fromkeys(verdicts))
    off = [row for row in claims.rows if row[col["Verdict"]] != REPRODUCED]

    def causes_of(row) -> list[str]:  # a claim's causes; "none shown" is said in its line, not numbered
        return [cause for cause in row[col["Likely cause"]].split(CAUSE_SEPARATOR) if cause and cause != NO_CAUSE]

    causes = list(dict.fromkeys(cause for row in off for cause in causes_of(row)))
    out = [f"<p>This run tests {len(claims.rows)} claims that the thesis' chapters 4 and 5 make: {escape(tally)}.</p>"]
    if not off:
        out.append("<p>It reproduces every claim it tests.</p>")
        return "\n".join(out)
    out.append('<p>Where it disagrees with the thesis:</p><ul class="findings">')
    for row in off:
        refs = [f"({causes.index(cause) + 1})" for cause in causes_of(row)]
        ref = f" Likely cause{'s' if len(refs) > 1 else ''}: {', '.join(refs)}." if refs else " This run shows no likely cause."
        out.append(
            f"<li><strong>{escape(row[col['Claim']])}</strong> (thesis line {escape(row[col['Thesis line']])}, "
            f"{escape(row[col['Data']])}) — {escape(row[col['Verdict']])}: {escape(row[col['This run']])}.{escape(ref)}</li>"
        )
    out.append("</ul>")
    if causes:
        out.append('<p>Likely causes, where this run shows one:</p><ol class="findings">')
        out += [f"<li>{escape(cause)}</li>" for cause in causes]
        out.append("</ol>")
    return "\n".join(out)


def _cross_subject_section() -> str:
    """The cross-subject section's introduction (its table and figure follow as items)."""
    return (
        "<p>The thesis had one person, and so has the default study. Here a campaign of its own simulates "
        "several people, each drawn from the person model's ranges (arm stiffness, damping, force cap, "
        "perception delay, weight share, speed preference, ...; the table's notes give their spread), each with "
        "training trials in the three robot modes and a train/test split of its own. Every method is trained "
        "within subject and leave-one-subject-out, and both are tested on the same windows of the subject's test "
        "trials: how much a recognizer trained on other people loses on a new one "
        "(<code>pipeline cross-subject</code>).</p>"
    )


def _rerun_section(rerun_files: Sequence[str], rerun_version: str) -> str:
    pin = f"=={rerun_version}" if rerun_version and rerun_version != "not installed" else ""
    out = [
        "<p>Each <code>.rrd</code> file holds one trial: the board and both grips in the plane, the wrench, "
        "both log-likelihoods, the decision against the intent and the robot mode, on the "
        "<code>sim_time</code> and <code>tick</code> timelines. Open one with the Rerun viewer of the SDK that "
        f"wrote it (<code>pip install rerun-sdk{escape(pin)}</code>), from the folder of this page:</p>",
        "<pre><code>rerun &lt;file&gt;</code></pre>",
    ]
    if not rerun_files:
        out.append('<p class="missing">Rerun recordings: not produced (no .rrd files found)</p>')
        return "\n".join(out)
    out.append(f"<p>For example <code>rerun {escape(rerun_files[0])}</code>. {len(rerun_files)} recordings:</p>")
    groups: dict[str, list[str]] = {}
    for path in rerun_files:
        groups.setdefault(os.path.dirname(path) or ".", []).append(path)
    for folder, paths in groups.items():
        out.append(f"<details{' open' if len(groups) == 1 else ''}><summary><code>{escape(folder)}/</code> ({len(paths)})</summary><ul>")
        out += [f'<li><a href="{escape(path)}"><code>{escape(os.path.basename(path))}</code></a></li>' for path in paths]
        out.append("</ul></details>")
    return "\n".join(out)


def _provenance_section(provenance: Provenance) -> str:
    out = [
        f"<p>Configuration hash <code>{escape(provenance.config_hash)}</code>; date of the data: "
        f"{escape(provenance.data_date)}. The page holds no build time, so rebuilding from the same files gives "
        "the same bytes.</p>"
    ]
    out.append(
        render_table(
            TableContent(
                "Software versions", ("package", "version"), tuple((name, version) for name, version in provenance.versions.items())
            )
        )
    )
    if provenance.data_files:
        out.append(
            render_table(TableContent("Input data", ("file", "sha256"), tuple((name, digest) for name, digest in provenance.data_files)))
        )
    return "\n".join(out)


# --- the edge ---------------------------------------------------------------------------------


def data_date_text(config: Mapping, sim: SimConfig, real_frames: str | Path | None, reference: str | None) -> str:
    """The date of the data, never the wall clock (the page must be reproducible): the simulated trials'
    seed and simulator config hash, and, given the frames of the real recording ``reference``
    (default kuka2016), the time (UTC) it started."""
    date = f"simulated trials: seed {config.get('seed')}, simulator config {sim.hash()}"
    if real_frames:
        frames, _ = read_parquet(real_frames)
        if "meta_start_unix_ms" in frames.columns:
            start = int(frames["meta_start_unix_ms"][0])
            day = datetime.datetime.fromtimestamp(start / 1000, tz=datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
            date += f"; real recording {reference or 'kuka2016'} started {day}"
    return date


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
        What the page should show; :data:`~pipeline.report.report_items.THESIS_ITEMS` for the thesis' chapter 4,
        :func:`~pipeline.report.report_items.expected_items` for a run's config.
    config_hash, data_date : str
        Shown as given (``data_date`` from the data, e.g. MCAP metadata, never the clock; :func:`data_date_text`).
    sim : SimConfig, optional
        The testbed configuration for the setup table; the defaults when not given.
    data_files : sequence of Path
        Files whose sha256 identify the data (e.g. the frames Parquet files).
    datasets : sequence of str
        The recorded datasets' names (see :func:`find_products`;
        :func:`~pipeline.report.report_items.suffixed_datasets` of a run's config).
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
    provenance = Provenance(
        config_hash=config_hash,
        data_date=data_date,
        versions=software_versions(packages),
        data_files=tuple((Path(p).name, sha256_file(p)) for p in data_files),
    )
    page = build_report(
        expected,
        tables=tables,
        figures=figures,
        resolved=resolved,
        rerun_files=rerun_files,
        setup=setup_rows(sim or SimConfig()),
        provenance=provenance,
    )
    with atomic_path(out_html) as tmp:
        tmp.write_bytes(page.encode("utf-8"))
    return out_html
