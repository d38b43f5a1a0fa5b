"""Report tables: one :class:`Table` rendered as Markdown, CSV, LaTeX (booktabs) and HTML.

A table holds typed cells (numbers stay numbers until rendered) and one formatter per column, so
the CSV carries the full values while the Markdown, LaTeX and HTML show them rounded, and an
undefined value (None or NaN) is an empty CSV cell and "—" everywhere else.

The caption, headers and cells are plain text (user text among them: file names, labels), escaped
here for each format by :mod:`berthcli.report.escape`; the notes are the report's Markdown (user
text in them escaped where it was put in).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from berthcli.report.escape import (
    csv_cell,
    csv_neutralised,
    html_text,
    latex_escape,
    md_cell,
    md_html,
    md_latex,
    md_text,
)

DASH = "—"
Cell = float | int | str | None


def undefined(value: Cell) -> bool:
    """None, or a float NaN (R² of a zero-variance channel)."""
    return value is None or (isinstance(value, float) and math.isnan(value))


def fixed(digits: int) -> Callable[[Cell], str]:
    """A formatter with ``digits`` decimals (R²: 4, as the paper's Table 7); text passes."""

    def fmt(value: Cell) -> str:
        if isinstance(value, str):
            return value
        return DASH if undefined(value) else f"{float(value):.{digits}f}"  # type: ignore[arg-type]

    return fmt


def significant(digits: int) -> Callable[[Cell], str]:
    """A formatter with ``digits`` significant figures (wall times span five decades); text
    passes."""

    def fmt(value: Cell) -> str:
        if isinstance(value, str):
            return value
        return DASH if undefined(value) else f"{float(value):.{digits}g}"  # type: ignore[arg-type]

    return fmt


def plain(value: Cell) -> str:
    """Text as is; numbers with 6 significant figures."""
    if undefined(value):
        return DASH
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def times(value: Cell) -> str:
    """A "× faster than real time" factor: whole numbers from 100 up, else 3 figures."""
    if undefined(value):
        return DASH
    v = float(value)  # type: ignore[arg-type]
    return f"{v:,.0f}" if v >= 100 else f"{v:.3g}"


@dataclass(frozen=True)
class Column:
    """A column: header text, cell formatter, alignment ("l" text, "r" numbers), and a short
    header for the HTML page (the full one in its tooltip) where the full one would wrap."""

    header: str
    fmt: Callable[[Cell], str] = plain
    align: str = "l"
    short: str | None = None


@dataclass(frozen=True)
class Table:
    """A report table; ``name`` is the file stem of its CSV and LaTeX files."""

    name: str
    caption: str
    columns: Sequence[Column]
    rows: Sequence[Sequence[Cell]]
    notes: Sequence[str] = field(default_factory=tuple)

    def cells(self) -> list[list[str]]:
        """The rows as displayed (formatted, "—" for undefined)."""
        return [[c.fmt(v) for c, v in zip(self.columns, row, strict=True)] for row in self.rows]

    # -- Markdown ------------------------------------------------------------------------------
    def markdown(self, caption: bool = True) -> str:
        """A GitHub-flavoured Markdown table, caption in bold above and notes below."""
        lines = [f"**{md_text(self.caption)}**", ""] if caption else []
        lines.append("| " + " | ".join(_md(c.header) for c in self.columns) + " |")
        lines.append("| " + " | ".join("---:" if c.align == "r" else "---"
                                       for c in self.columns) + " |")
        lines += ["| " + " | ".join(_md(v) for v in row) + " |" for row in self.cells()]
        if self.notes:
            lines.append("")
            lines += [f"{note}" if note.startswith("- ") else f"- {note}" for note in self.notes]
        return "\n".join(lines) + "\n"

    # -- CSV -----------------------------------------------------------------------------------
    def csv(self) -> str:
        """Header row and full-precision values; an undefined value is an empty cell; a text
        cell that a spreadsheet would run as a formula is prefixed with ``'``
        (:func:`berthcli.report.escape.csv_cell`)."""
        lines = [_csv_line([csv_cell(c.header) for c in self.columns])]
        lines += [_csv_line([_csv_value(csv_cell(v)) for v in row]) for row in self.rows]
        return "".join(lines)

    def csv_neutralised(self) -> bool:
        """Whether :meth:`csv` prefixed a text cell with ``'``."""
        return any(csv_neutralised(c.header) for c in self.columns) or any(
            csv_neutralised(v) for row in self.rows for v in row)

    # -- LaTeX ---------------------------------------------------------------------------------
    def latex(self, label: str) -> str:
        """A ``table`` float with a booktabs ``tabular`` (needs ``\\usepackage{booktabs}``);
        a table of more than 6 columns is scaled to the line width (``graphicx``)."""
        spec = "".join("r" if c.align == "r" else "l" for c in self.columns)
        wide = len(self.columns) > 6
        lines = [
            "% generated by berth validate; needs \\usepackage{booktabs}"
            + (" and \\usepackage{graphicx}" if wide else ""),
            "\\begin{table}[htbp]",
            "  \\centering",
            f"  \\caption{{{latex_escape(self.caption)}}}",
            f"  \\label{{{label}}}",
            *(["  \\resizebox{\\linewidth}{!}{%"] if wide else []),
            f"  \\begin{{tabular}}{{{spec}}}",
            "    \\toprule",
            "    " + " & ".join(latex_escape(c.header) for c in self.columns) + " \\\\",
            "    \\midrule",
        ]
        for row in self.cells():
            cells = [_latex_number(v) if c.align == "r" else latex_escape(v)
                     for c, v in zip(self.columns, row, strict=True)]
            lines.append("    " + " & ".join(cells) + " \\\\")
        lines += ["    \\bottomrule", "  \\end{tabular}" + ("}" if wide else "")]
        if self.notes:
            lines.append("  \\par\\smallskip\\footnotesize")
            lines += [f"  {md_latex(note.removeprefix('- '))}\\par" for note in self.notes]
        lines.append("\\end{table}")
        return "\n".join(lines) + "\n"

    # -- HTML ----------------------------------------------------------------------------------
    def html(self) -> str:
        """A ``<table>`` with a caption; numeric columns right-aligned by class."""
        cls = ["num" if c.align == "r" else "txt" for c in self.columns]
        out = [f"<table>\n<caption>{html_text(self.caption)}</caption>", "<thead><tr>"]
        out += [f'<th class="{k}" title="{html_text(c.header)}">{html_text(c.short)}</th>'
                if c.short else f'<th class="{k}">{html_text(c.header)}</th>'
                for k, c in zip(cls, self.columns, strict=True)]
        out.append("</tr></thead>\n<tbody>")
        for row in self.cells():
            out.append("<tr>" + "".join(f'<td class="{k}">{html_text(v)}</td>'
                                        for k, v in zip(cls, row, strict=True)) + "</tr>")
        out.append("</tbody>\n</table>")
        if self.notes:
            out.append('<ul class="notes">' + "".join(
                f"<li>{md_html(n.removeprefix('- '))}</li>" for n in self.notes) + "</ul>")
        return "\n".join(out) + "\n"


def _latex_number(text: str) -> str:
    """A numeric cell: a true minus sign for negatives (R² below 0)."""
    if text.startswith("-"):
        return "$-$" + latex_escape(text[1:])
    return latex_escape(text)


def _md(text: str) -> str:
    """A plain-text cell as Markdown in a table row."""
    return md_cell(md_text(text))


def _csv_line(cells: list[Any]) -> str:
    """One CSV record ending in LF, a cell holding a CR or LF quoted (the csv module quotes only
    the characters of its line terminator: with LF alone, a CR in a name split the record)."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\r\n").writerow(cells)
    return buf.getvalue()[:-2] + "\n"


def _csv_value(value: Cell) -> Any:
    if undefined(value):
        return ""
    if isinstance(value, float):
        return repr(value)
    return value

