"""A report as a list of blocks (headings, paragraphs, lists, tables, figures), rendered to
Markdown and to one self-contained HTML page (figures embedded as base64 PNG)."""

from __future__ import annotations

import base64
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from berthcli.report.escape import (
    CSV_NOTE,
    html_text,
    md_html,
    md_link,
    md_plain,
    md_text,
)
from berthcli.report.tables import Table
from berthcli.report.validation_figures import FigureFile


@dataclass(frozen=True)
class Heading:
    level: int
    text: str


@dataclass(frozen=True)
class Para:
    text: str


@dataclass(frozen=True)
class Items:
    items: tuple[str, ...]


@dataclass(frozen=True)
class TableBlock:
    table: Table


@dataclass(frozen=True)
class FigureBlock:
    figure: FigureFile


Block = Heading | Para | Items | TableBlock | FigureBlock


def slug(text_md: str) -> str:
    """The anchor GitHub gives a Markdown heading (its text lower case, punctuation dropped,
    spaces as hyphens); report.html uses the same ids, so the contents links work in both."""
    import re

    text = re.sub(r"[^\w\- ]", "", md_plain(text_md).lower())
    return text.replace(" ", "-")


def markdown(blocks: Sequence[Block]) -> str:
    """The report as Markdown; figures are links to the PNG files beside it."""
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append("#" * b.level + " " + b.text)
        elif isinstance(b, Para):
            out.append(b.text)
        elif isinstance(b, Items):
            out.append("\n".join(f"- {item}" for item in b.items))
        elif isinstance(b, TableBlock):
            out.append(b.table.markdown().rstrip("\n"))
            out.append(_files_line(b.table))
        else:
            out.append(f"!{md_link(b.figure.heading, b.figure.name)}\n\n*{b.figure.caption}*")
    return "\n\n".join(out) + "\n"


def _files_line(table: Table) -> str:
    """The links to a table's CSV and LaTeX files (report.md), and what a ``'`` before a CSV
    cell means when the table has one."""
    name = table.name
    line = (f"Files: {md_link(md_text(name + '.csv'), name + '.csv')}, "
            f"{md_link(md_text(name + '.tex'), name + '.tex')}")
    return line + (f". {CSV_NOTE}" if table.csv_neutralised() else "")


CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; line-height: 1.5;
       color: #1b1b1b; max-width: 1250px; margin: 2em auto; padding: 0 1em; }
h1 { border-bottom: 2px solid #1f4e79; padding-bottom: .2em; }
h2 { border-bottom: 1px solid #ccc; padding-bottom: .15em; margin-top: 2em; }
code { background: #f3f3f3; padding: 0 .25em; border-radius: 3px; font-size: 90%; }
.scroll { overflow-x: auto; max-width: 100%; }
table { border-collapse: collapse; margin: 1em 0 .3em; font-size: 88%; }
caption { caption-side: top; text-align: left; font-weight: 600; padding-bottom: .4em; }
th, td { padding: .25em .7em; border-bottom: 1px solid #ddd; }
th.num { white-space: normal; }  /* a long header wraps; its numbers do not */
td.txt { min-width: 7em; }
thead th { border-top: 2px solid #333; border-bottom: 1px solid #333; }
tbody tr:last-child td { border-bottom: 2px solid #333; }
tbody tr:nth-child(even) { background: #f7f9fb; }
.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
.txt { text-align: left; }
ul.notes { font-size: 88%; color: #444; margin-top: .2em; }
figure { margin: 1em 0 2em; }
figure img { max-width: 100%; height: auto; border: 1px solid #e5e5e5; }
figcaption { font-size: 90%; color: #444; }
"""


def html_document(blocks: Sequence[Block], folder: Path, title: str) -> str:
    """The report as one self-contained HTML page: figures embedded as base64 PNG."""
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           '<meta name="viewport" content="width=device-width, initial-scale=1">',
           f"<title>{html_text(title)}</title>", f"<style>{CSS}</style>", "</head>", "<body>"]
    for b in blocks:
        if isinstance(b, Heading):
            out.append(f'<h{b.level} id="{html_text(slug(b.text))}">{md_html(b.text)}'
                       f"</h{b.level}>")
        elif isinstance(b, Para):
            out.append(f"<p>{md_html(b.text)}</p>")
        elif isinstance(b, Items):
            out.append("<ul>" + "".join(f"<li>{md_html(i)}</li>" for i in b.items) + "</ul>")
        elif isinstance(b, TableBlock):
            note = (f'<p class="notes">{html_text(CSV_NOTE)}</p>'
                    if b.table.csv_neutralised() else "")
            out.append(f'<div class="scroll">{b.table.html()}{note}</div>')
        else:
            data = base64.b64encode((folder / b.figure.name).read_bytes()).decode("ascii")
            out.append(
                f'<figure><img src="data:image/png;base64,{data}" '
                f'alt="{html_text(md_plain(b.figure.heading))}">'
                f"<figcaption>{md_html(b.figure.caption)}</figcaption></figure>"
            )
    out += ["</body>", "</html>"]
    return "\n".join(out) + "\n"
