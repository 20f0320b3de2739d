"""HTML pieces of ``reports/report.html``: its style sheet, escaping, tables and embedded figures.

Pure functions from text and PNG bytes to HTML strings, the same input always giving the same bytes
(no clock, no random ids); :mod:`pipeline.report.report` assembles the page from them.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass


@dataclass(frozen=True)
class TableContent:
    """A table as the page shows it: title line, header, body rows and notes (all text)."""

    title: str
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    notes: tuple[str, ...] = ()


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


def escape(text: object) -> str:
    """``text`` as HTML text or attribute value (quotes escaped too)."""
    return html.escape(str(text), quote=True)


def render_table(table: TableContent, anchor: str = "") -> str:
    """An HTML table with a caption and the notes under it."""
    numeric = re.compile(r"^[\s\-−+]?[\d.,]+\s*%?$|^x$|^—$|^$")
    # in a box of its own that scrolls sideways: a wide table (Tables 19, 20: 21 columns) stays on the page
    out = [
        '<div class="scroll">',
        f'<table id="{escape(anchor)}">' if anchor else "<table>",
        f"<caption>{escape(table.title)}</caption>",
        "<thead><tr>",
    ]
    out += [f"<th>{escape(cell)}</th>" for cell in table.header]
    out.append("</tr></thead><tbody>")
    for row in table.rows:
        cells = []
        for k, cell in enumerate(row):
            style = "" if k == 0 or numeric.match(cell) else ' style="text-align:left"'
            cells.append(f"<td{style}>{escape(cell)}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</tbody></table></div>")
    if table.notes:
        out.append('<p class="notes">' + "<br>".join(escape(note) for note in table.notes) + "</p>")
    return "\n".join(out)


def render_figure(png: bytes, caption: str, name: str, anchor: str = "") -> str:
    data = base64.b64encode(png).decode("ascii")
    ident = f' id="{escape(anchor)}"' if anchor else ""
    return (
        f'<figure{ident}><img alt="{escape(caption)}" src="data:image/png;base64,{data}">'
        f"<figcaption>{escape(caption)} <code>{escape(name)}.png</code> (SVG beside it)</figcaption></figure>"
    )
