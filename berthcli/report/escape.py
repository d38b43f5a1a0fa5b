"""User text in reports: one escaping function per output format, and the report's own Markdown.

User text is anything berth did not write itself: a file name or path, a scenario's ``name`` and
``description``, a trace's meta strings, a parameter file's calibration record, a model label
made from them, a campaign's case names and errors, a mission's name, a warning quoting a path.
It reaches the reports through exactly these functions:

- Markdown (report.md, the campaign README.md, reports/README.md, the tables printed on
  stdout): :func:`md_text` for prose (backslash escapes and entities, so it can open no tag,
  link, emphasis, code span, heading or list), :func:`md_code` for names and paths (a code span
  whose fence is longer than any run of backticks in the text, so a backtick cannot close it),
  :func:`md_link` for a link berth makes (its target percent-encoded). The Markdown berth writes
  is CommonMark with GitHub's tables and autolinks.
- HTML: :func:`html_text`, for text and for attribute values alike (every attribute berth writes
  is double-quoted; ``& < > " '`` are escaped). The report's Markdown becomes HTML through
  :func:`md_html`, which understands only what berth writes (code spans, ``**strong**``,
  ``[text](link)``, backslash escapes and entities) and links only relative paths, anchors and
  http(s) addresses.
- LaTeX: :func:`latex_escape` (every special character, and characters pdfLaTeX does not know
  as their code point), :func:`latex_label` for a ``\\label``; :func:`md_latex` for the
  report's Markdown.
- CSV: :func:`csv_cell`: a text cell beginning with ``= + - @``, a tab or a carriage return is
  prefixed with ``'`` so that a spreadsheet shows it as text rather than running it as a formula
  (OWASP, "CSV injection"); numbers, and text that is a plain number, are left alone.
- matplotlib: :func:`mpl_text` (a ``$`` would start mathtext, which can fail to parse).

Every format first makes control characters (line breaks, tabs, escape sequences) and the bidi
embedding, override and isolate controls visible as Python escapes (``\\n``, ``\\u202e``), so that
user text stays on one line and cannot reorder the text around it (:func:`visible`).

File names made from user text: :func:`berthcli.io.targets.safe_name`.
"""

from __future__ import annotations

import html
import re
import unicodedata
from dataclasses import dataclass
from urllib.parse import quote

# --------------------------------------------------------------------------------------------
# every format
# --------------------------------------------------------------------------------------------
_BIDI = frozenset("\u061c\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")
_ESCAPES = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}


def _visible_char(ch: str) -> str:
    if ch in _ESCAPES:
        return _ESCAPES[ch]
    code = ord(ch)
    if code < 0x100:
        return f"\\x{code:02x}"
    return f"\\u{code:04x}"


def _hidden(ch: str) -> bool:
    return ch in _BIDI or unicodedata.category(ch) in ("Cc", "Zl", "Zp")


def visible(text: object) -> str:
    """``text`` on one line, its control characters (C0, DEL, C1, the line and paragraph
    separators) and bidi embeddings, overrides and isolates written as Python escapes."""
    text = str(text)
    if not any(_hidden(ch) for ch in text):
        return text
    return "".join(_visible_char(ch) if _hidden(ch) else ch for ch in text)


# --------------------------------------------------------------------------------------------
# Markdown
# --------------------------------------------------------------------------------------------
_MD_ALWAYS = frozenset("\\`*[]|~$#{}^")
_MD_ENTITIES = {"&": "&amp;", "<": "&lt;", ">": "&gt;",
                "@": "&#8288;@"}  # a word joiner before @: GitHub links no e-mail address


def md_text(text: object) -> str:
    """``text`` as Markdown that renders as exactly ``text`` (after :func:`visible`), wherever it
    stands in a line, a table cell, a heading or a link's text: nothing in it is markup.

    Backslash before ``\\ ` * [ ] | ~ $ # { } ^``, before ``_`` unless inside a word (where
    it is never emphasis), before the ``:`` of ``://`` and the ``.`` of ``www.`` (GitHub's
    autolinks) and, at the start, before a ``-``, ``+`` or ``=`` followed by a space or another
    of it, or the ``.`` or ``)`` after a number followed by a space (a list, a heading underline,
    a rule); ``& < >`` and a space at either end as
    entities; a word joiner (U+2060, invisible) before ``@``, which no escape keeps GitHub from
    linking as an e-mail address.
    """
    text = visible(text)
    out: list[str] = []
    n = len(text)
    start = re.match(r"\d{1,9}(?=[.)](?: |$))", text)  # "1. " would start a list
    number_end = start.end() if start else -1
    for i, ch in enumerate(text):
        prev = text[i - 1] if i else ""
        nxt = text[i + 1] if i + 1 < n else ""
        if ch in _MD_ENTITIES:
            out.append(_MD_ENTITIES[ch])
        elif ch == " " and (i == 0 or i == n - 1):
            out.append("&#32;")  # not stripped from a paragraph or a table cell
        elif ch in _MD_ALWAYS:
            out.append("\\" + ch)
        elif ch == "_" and not (prev.isalnum() and nxt.isalnum()):
            out.append("\\_")
        elif ch == ":" and text.startswith("//", i + 1):
            out.append("\\:")
        elif ch == "." and text[max(0, i - 3):i].lower() == "www":
            out.append("\\.")
        elif (i == 0 and ch in "-+=" and nxt in ("", " ", ch)) or i == number_end:
            out.append("\\" + ch)
        else:
            out.append(ch)
    return "".join(out)


def md_code(text: object) -> str:
    """``text`` as a Markdown code span (shown literally, monospaced): its fence is one backtick
    longer than the longest run of backticks in it, padded with a space where CommonMark would
    otherwise take a backtick or a space at either end for part of the fence."""
    text = visible(text)
    if not text:
        return ""
    longest = max((len(m) for m in re.findall(r"`+", text)), default=0)
    fence = "`" * (longest + 1)
    pad = (text[0] in "` " or text[-1] in "` ") and text.strip(" ") != ""
    inner = f" {text} " if pad else text
    return f"{fence}{inner}{fence}"


def md_link(text_md: str, target: str) -> str:
    """A Markdown link berth makes: ``text_md`` is Markdown already (escape user text with
    :func:`md_text`), ``target`` a relative path or anchor, percent-encoded here."""
    return f"[{text_md}]({quote(target, safe='/#._-~')})"


def md_cell(text_md: str) -> str:
    """Markdown (escaped already) as a cell of a GitHub table: every ``|`` escaped once more,
    in code spans too (GitHub splits the row at each ``|`` without a backslash before it, then
    removes one backslash before each, before it reads the cell's Markdown)."""
    return text_md.replace("|", "\\|")


# --------------------------------------------------------------------------------------------
# HTML
# --------------------------------------------------------------------------------------------
def html_text(text: object) -> str:
    """``text`` as HTML text or as the value of a double-quoted attribute: ``& < > " '``
    escaped, after :func:`visible`."""
    return html.escape(visible(text), quote=True)


# --------------------------------------------------------------------------------------------
# LaTeX
# --------------------------------------------------------------------------------------------
_LATEX_SPECIAL = {
    "\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
    "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
    "<": r"\textless{}", ">": r"\textgreater{}", "|": r"\textbar{}", "`": r"\textasciigrave{}",
}  # fmt: skip
_LATEX_UNICODE = {
    "R²": "$R^2$", "δ̇": "$\\dot\\delta$", "Δ̇": "$\\dot\\Delta$", "²": "$^2$", "—": "---",
    "–": "--", "−": "$-$", "×": "$\\times$",
    "µ": "$\\mu$", "μ": "$\\mu$", "α": "$\\alpha$", "δ": "$\\delta$", "Δ": "$\\Delta$",
    "ε": "$\\varepsilon$", "≤": "$\\leq$", "≥": "$\\geq$", "≈": "$\\approx$", "·": "$\\cdot$",
    "’": "'", "‘": "`", "“": "``", "”": "''", "§": "\\S{}", "…": "\\ldots{}",
    "χ": "$\\chi$", "½": "$\\frac{1}{2}$", "°": "$^\\circ$", "ß": "\\ss{}", "æ": "\\ae{}",
    "Æ": "\\AE{}", "œ": "\\oe{}", "Œ": "\\OE{}", "ø": "\\o{}", "Ø": "\\O{}", "ł": "\\l{}",
    "Ł": "\\L{}", "¡": "!`", "¿": "?`", "£": "\\pounds{}",
}  # fmt: skip
_LATEX_LONGEST = max(len(k) for k in _LATEX_UNICODE)
_LATEX_ACCENTS = {"\u0300": "`", "\u0301": "'", "\u0302": "^", "\u0303": "~", "\u0308": '"',
                  "\u0304": "=", "\u0307": ".", "\u030a": "r", "\u030c": "v", "\u0327": "c",
                  "\u0306": "u", "\u030b": "H", "\u0328": "k"}  # fmt: skip


def _latex_char(ch: str) -> str:
    if ch in _LATEX_SPECIAL:
        return _LATEX_SPECIAL[ch]
    if ch in _LATEX_UNICODE:
        return _LATEX_UNICODE[ch]
    if " " <= ch <= "~":
        return ch
    base, *marks = unicodedata.normalize("NFD", ch)
    if " " <= base <= "~" and base.isalpha() and marks and all(m in _LATEX_ACCENTS
                                                                for m in marks):
        out = base if base not in "ij" else "\\" + base
        for m in marks:
            out = f"\\{_LATEX_ACCENTS[m]}{{{out}}}"
        return out
    return f"[U+{ord(ch):04X}]"  # a character pdfLaTeX has no glyph for: its code point


def latex_escape(text: object) -> str:
    """Plain text -> LaTeX for pdfLaTeX: every special escaped, the report's few symbols as
    math, accented Latin letters as accents, any other character as ``[U+XXXX]`` (after
    :func:`visible`), so that user text can neither run a command nor stop a document from
    compiling."""
    text = visible(text)
    out: list[str] = []
    i = 0
    while i < len(text):
        for size in range(_LATEX_LONGEST, 1, -1):  # R², δ̇ before R, ², δ
            if text[i:i + size] in _LATEX_UNICODE:
                out.append(_LATEX_UNICODE[text[i:i + size]])
                i += size
                break
        else:
            out.append(_latex_char(text[i]))
            i += 1
    return "".join(out)


def latex_label(text: object) -> str:
    """A ``\\label`` key made from ``text``: letters, digits and ``: . -`` kept, anything else
    a hyphen."""
    return re.sub(r"[^A-Za-z0-9:.-]+", "-", str(text)).strip("-") or "table"


# --------------------------------------------------------------------------------------------
# CSV
# --------------------------------------------------------------------------------------------
FORMULA_START = ("=", "+", "-", "@", "\t", "\r")
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
CSV_NOTE = ("A text cell of a CSV file that begins with ', followed by =, +, -, @, a tab or a "
            "carriage return, is user text (a name) that a spreadsheet would have run as a "
            "formula: berth prefixed it with ' (OWASP, CSV injection).")


def csv_cell(value: object) -> object:
    """A CSV cell: text that begins with ``= + - @``, a tab or a carriage return gets a leading
    ``'`` (a spreadsheet then shows it as text); numbers, and text that is a plain decimal
    number such as ``-1.5``, pass unchanged."""
    if isinstance(value, str) and value.startswith(FORMULA_START) \
            and not _NUMBER.fullmatch(value):
        return "'" + value
    return value


def csv_neutralised(value: object) -> bool:
    """Whether :func:`csv_cell` changes ``value``."""
    return csv_cell(value) is not value


# --------------------------------------------------------------------------------------------
# matplotlib
# --------------------------------------------------------------------------------------------
def mpl_text(text: object) -> str:
    """Text for a figure title, label or legend: every ``$`` escaped (matplotlib would read text
    between two as mathtext, and fail on what does not parse), after :func:`visible`."""
    return visible(text).replace("$", r"\$")


# --------------------------------------------------------------------------------------------
# the report's Markdown -> HTML, LaTeX, plain text
# --------------------------------------------------------------------------------------------
SAFE_LINK = re.compile(r"(?:https?://[^\s()<>&\"'\\]+|#[A-Za-z0-9_.-]*|"
                       r"[A-Za-z0-9_.%~-][A-Za-z0-9_./%~#-]*)")
_PUNCT = frozenset("!\"#$%&'()*+,-./:;<=>?@[\\]^_`{|}~")
_ENTITY = re.compile(r"&(?:#[0-9]{1,7}|#[xX][0-9a-fA-F]{1,6}|[A-Za-z][A-Za-z0-9]{1,31});")


@dataclass(frozen=True)
class _Node:
    kind: str  # text | code | strong | link
    text: str = ""
    children: tuple[_Node, ...] = ()
    target: str = ""


def _parse(md: str, i: int = 0, stop: str = "") -> tuple[list[_Node], int, bool]:
    """Inline nodes of ``md`` from ``i`` up to ``stop`` (unescaped, outside code spans):
    (nodes, index after ``stop``, whether ``stop`` was found)."""
    nodes: list[_Node] = []
    buf: list[str] = []

    def flush() -> None:
        if buf:
            nodes.append(_Node("text", "".join(buf)))
            buf.clear()

    n = len(md)
    while i < n:
        if stop and md.startswith(stop, i):
            flush()
            return nodes, i + len(stop), True
        ch = md[i]
        if ch == "\\" and i + 1 < n and md[i + 1] in _PUNCT:
            buf.append(md[i + 1])
            i += 2
        elif ch == "&" and (m := _ENTITY.match(md, i)):
            if not (m.group(0) == "&#8288;" and md.startswith("@", m.end())):  # md_text's joiner
                buf.append(html.unescape(m.group(0)))
            i = m.end()
        elif ch == "`":
            run = len(md[i:]) - len(md[i:].lstrip("`"))
            close = re.compile(r"(?<!`)" + "`" * run + r"(?!`)")
            m = close.search(md, i + run)
            if m is None:
                buf.append("`" * run)
                i += run
                continue
            content = md[i + run:m.start()]
            if len(content) >= 2 and content[0] == content[-1] == " " and content.strip(" "):
                content = content[1:-1]
            flush()
            nodes.append(_Node("code", content))
            i = m.end()
        elif md.startswith("**", i):
            inner, j, found = _parse(md, i + 2, "**")
            if found and inner:
                flush()
                nodes.append(_Node("strong", children=tuple(inner)))
                i = j
            else:
                buf.append("**")
                i += 2
        elif ch == "[":
            inner, j, found = _parse(md, i + 1, "]")
            m = SAFE_LINK.match(md, j + 1) if found and md.startswith("(", j) else None
            if m is not None and md.startswith(")", m.end()):
                flush()
                nodes.append(_Node("link", children=tuple(inner), target=m.group(0)))
                i = m.end() + 1
            else:
                buf.append("[")
                i += 1
        else:
            buf.append(ch)
            i += 1
    flush()
    return nodes, i, False


def _render(nodes: list[_Node] | tuple[_Node, ...], fmt: str) -> str:
    out = []
    for node in nodes:
        if node.kind in ("text", "code"):
            text = node.text
            if fmt == "html":
                text = html.escape(text, quote=True)
                out.append(f"<code>{text}</code>" if node.kind == "code" else text)
            elif fmt == "latex":
                out.append(latex_escape(text))
            else:
                out.append(text)
        elif node.kind == "strong":
            inner = _render(node.children, fmt)
            out.append({"html": f"<strong>{inner}</strong>", "latex": f"\\textbf{{{inner}}}"}
                       .get(fmt, inner))
        else:
            inner = _render(node.children, fmt)
            if fmt == "html":
                out.append(f'<a href="{html.escape(node.target, quote=True)}">{inner}</a>')
            else:
                out.append(inner)
    return "".join(out)


def md_html(md: str) -> str:
    """The report's inline Markdown -> HTML: code spans, ``**strong**``, ``[text](link)`` (an
    ``<a>`` only for a relative path, an anchor or an http(s) address: else its text), backslash
    escapes and entities; everything else is text, escaped."""
    return _render(_parse(md)[0], "html")


def md_latex(md: str) -> str:
    """The report's inline Markdown -> LaTeX (code spans as plain text, links as their text)."""
    return _render(_parse(md)[0], "latex")


def md_plain(md: str) -> str:
    """The report's inline Markdown -> the plain text a reader sees (for an ``alt`` attribute, a
    page title, an anchor)."""
    return _render(_parse(md)[0], "plain")
