"""Thesis-style tables written three ways: Markdown, LaTeX (booktabs) and CSV.

A :class:`Table` holds already-formatted cell strings (the caller decides the rounding, as the
thesis rounds), a number and a caption. :func:`write_table` writes ``<stem>.md``, ``<stem>.tex``
and ``<stem>.csv`` atomically; the same table always gives the same bytes (UTF-8, ``\\n`` line
ends, no dates). File names follow DESIGN.md: ``reports/tables/table_NN_<slug>[_<variant>]``
(see :func:`table_stem`).
"""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass
from pathlib import Path

from pipeline.core.atomic import write_bytes_atomic

_LATEX_SPECIAL = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
}
_LATEX_RE = re.compile("|".join(re.escape(ch) for ch in _LATEX_SPECIAL))


def latex_escape(text: str) -> str:
    """Escape LaTeX's special characters in plain text."""
    return _LATEX_RE.sub(lambda match: _LATEX_SPECIAL[match.group(0)], text)


def _markdown_cell(text: str) -> str:
    return text.replace("|", r"\|").replace("\n", " ")


@dataclass(frozen=True)
class Table:
    """One table.

    Attributes
    ----------
    number : int or None
        The thesis' table number, or None for a table the thesis does not have.
    slug : str
        Short file-name part, ``[a-z0-9_]+`` (e.g. ``"rottra_states"``).
    caption : str
    header : tuple of str
        Column headings; the first is the row-label column (the thesis' corner cell).
    rows : tuple of tuple of str
        Formatted cells, each row as long as ``header``.
    notes : tuple of str
        Lines printed under the table (data source, split used, selected model, ...).
    align : str or None
        LaTeX/Markdown alignment per column, e.g. ``"lrr"``; default ``l`` then ``r``.
    """

    number: int | None
    slug: str
    caption: str
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    notes: tuple[str, ...] = ()
    align: str | None = None

    def __post_init__(self) -> None:
        if not re.fullmatch(r"[a-z0-9_]+", self.slug):
            raise ValueError(f"slug must match [a-z0-9_]+ (got {self.slug!r})")
        if self.number is not None and not (isinstance(self.number, int) and 0 < self.number < 100):
            raise ValueError(f"number must be an integer 1..99 or None (got {self.number!r})")
        width = len(self.header)
        if width == 0:
            raise ValueError("header must not be empty")
        for index, row in enumerate(self.rows):
            if len(row) != width:
                raise ValueError(f"rows[{index}] must have {width} cells (got {len(row)})")
        if self.align is not None and (len(self.align) != width or set(self.align) - set("lrc")):
            raise ValueError(f"align must be {width} letters of l/r/c (got {self.align!r})")

    @property
    def alignment(self) -> str:
        return self.align or "l" + "r" * (len(self.header) - 1)

    @property
    def title(self) -> str:
        """``"Table 4: <caption>"`` (or just the caption for an unnumbered table)."""
        return f"Table {self.number}: {self.caption}" if self.number is not None else self.caption


def to_markdown(table: Table) -> str:
    """GitHub-flavoured Markdown: bold title line, pipe table, notes in italics."""
    marks = {"l": ":---", "r": "---:", "c": ":---:"}
    lines = [f"**{_markdown_cell(table.title)}**", ""]
    lines.append("| " + " | ".join(_markdown_cell(cell) for cell in table.header) + " |")
    lines.append("| " + " | ".join(marks[a] for a in table.alignment) + " |")
    for row in table.rows:
        lines.append("| " + " | ".join(_markdown_cell(cell) for cell in row) + " |")
    if table.notes:
        lines.append("")
        lines.extend(
            f"*{_markdown_cell(note)}*  " if i < len(table.notes) - 1 else f"*{_markdown_cell(note)}*" for i, note in enumerate(table.notes)
        )
    return "\n".join(lines) + "\n"


def to_latex(table: Table) -> str:
    """A ``table`` float with a booktabs ``tabular`` (needs ``\\usepackage{booktabs}``)."""
    label = f"tab:{table.number:02d}_{table.slug}" if table.number is not None else f"tab:{table.slug}"
    lines = [
        r"\begin{table}[htbp]",
        r"\centering",
        rf"\caption{{{latex_escape(table.caption)}}}",
        rf"\label{{{label}}}",
        rf"\begin{{tabular}}{{{table.alignment}}}",
        r"\toprule",
        " & ".join(latex_escape(cell) for cell in table.header) + r" \\",
        r"\midrule",
    ]
    lines += [" & ".join(latex_escape(cell) for cell in row) + r" \\" for row in table.rows]
    lines += [r"\bottomrule", r"\end{tabular}"]
    if table.notes:
        lines.append(r"\par\smallskip")
        lines += [rf"{{\footnotesize {latex_escape(note)}\par}}" for note in table.notes]
    lines.append(r"\end{table}")
    return "\n".join(lines) + "\n"


def to_csv(table: Table) -> str:
    """Header and rows only (caption and notes live in the .md and .tex files)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(table.header)
    writer.writerows(table.rows)
    return buffer.getvalue()


def table_stem(directory: Path | str, number: int | None, slug: str, variant: str | None = None) -> Path:
    """``<directory>/table_NN_<slug>[_<variant>]`` (DESIGN.md), without extension.

    An unnumbered table (one the thesis does not have) is named ``table_<slug>[_<variant>]``.
    """
    name = f"table_{number:02d}_{slug}" if number is not None else f"table_{slug}"
    if variant:
        name += f"_{variant}"
    return Path(directory) / name


def write_table(table: Table, stem: Path | str) -> tuple[Path, Path, Path]:
    """Write ``<stem>.md``, ``<stem>.tex`` and ``<stem>.csv`` (each atomically); return the paths."""
    stem = Path(stem)
    paths = (stem.with_name(stem.name + ".md"), stem.with_name(stem.name + ".tex"), stem.with_name(stem.name + ".csv"))
    for path, text in zip(paths, (to_markdown(table), to_latex(table), to_csv(table))):
        write_bytes_atomic(path, text.encode("utf-8"))
    return paths
