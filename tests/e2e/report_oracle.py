"""What a report may hold when user text went into it: an oracle for every format berth writes.

Independent of :mod:`berthcli.report.escape` (it reads the outputs as a browser, a Markdown
renderer, a spreadsheet and pdfLaTeX would): the regression tests (tests/e2e/
test_report_escaping.py) and the report fuzz (benchmarks/fuzz_reports.py) use it.

- HTML: parsed with :mod:`html.parser`; only the elements and attributes berth's renderers emit
  are allowed, each attribute's value of the form berth writes (an ``href`` an anchor or a
  relative file name, an ``src`` an embedded PNG), no comment, no declaration but the doctype.
- Markdown: rendered as GitHub renders it (cmark-gfm with its tables and autolinks, through
  ``cmarkgfm`` when installed, else markdown-it-py's CommonMark with tables, which has no
  autolinks), raw HTML kept, then held to the same HTML rules: no raw HTML (the rendering with
  raw HTML dropped must be the same), no link but to an anchor or a relative file.
- CSV: no text cell begins with ``= + - @``, a tab or a carriage return (a spreadsheet formula),
  numbers aside.
- LaTeX: ASCII only, every ``\\label`` a plain key, only the commands berth writes, no ``%``
  comment, ``#``, ``^``, ``_`` or ``~`` outside math but berth's own, balanced braces and ``$``,
  as many ``&`` per row as columns; compiled by pdfLaTeX when it is installed.
- File names: letters, digits and ``. _ -`` only, no leading dot but berth's manifest.
- Markers: a hostile piece of text holding a marker (``ZQ7``) must show wherever the marker
  shows, whole: had its markup been read (``**ZQ7**`` as bold, ``[ZQ7](#x)`` as a link, a
  backtick closing a code span early), the marker would stand without it.
"""

from __future__ import annotations

import csv
import io
import re
import shutil
import subprocess
import tempfile
from html.parser import HTMLParser
from pathlib import Path

# --------------------------------------------------------------------------------------------
# HTML
# --------------------------------------------------------------------------------------------
ALLOWED = {
    "html": {"lang"}, "head": set(), "meta": {"charset", "name", "content"}, "title": set(),
    "style": set(), "body": set(), "h1": {"id"}, "h2": {"id"}, "h3": {"id"}, "p": {"class"},
    "ul": {"class"}, "li": set(), "div": {"class"}, "table": set(), "caption": set(),
    "thead": set(), "tbody": set(), "tr": set(), "th": {"class", "align", "style", "title"},
    "td": {"class", "align", "style"}, "code": set(), "strong": set(), "em": set(), "a": {"href"},
    "figure": set(), "img": {"src", "alt"}, "figcaption": set(),
}  # fmt: skip
CLASSES = {"num", "txt", "notes", "scroll"}
SAFE_FILE = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]*(?:/[A-Za-z0-9_-][A-Za-z0-9._-]*)*")
ANCHOR = re.compile(r"#[\w-]*")
MARKER = re.compile(r"ZQ\d+")
JOINER = "\u2060"  # berth puts a word joiner before an @ in Markdown (no e-mail autolink)


class _Parser(HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.problems: list[str] = []
        self.texts: list[str] = []
        self.counts: dict[str, int] = {}

    def handle_starttag(self, tag, attrs):
        self.counts[tag] = self.counts.get(tag, 0) + 1
        if tag not in ALLOWED:
            self.problems.append(f"element <{tag}>")
            return
        for name, value in attrs:
            if name not in ALLOWED[tag]:
                self.problems.append(f"attribute {name} of <{tag}>")
                continue
            value = value or ""
            bad = {
                "href": lambda v: not (ANCHOR.fullmatch(v) or SAFE_FILE.fullmatch(v)),
                "src": lambda v: not (v.startswith("data:image/png;base64,")
                                      or (SAFE_FILE.fullmatch(v) and v.endswith(".png"))),
                "class": lambda v: v not in CLASSES,
                "align": lambda v: v not in ("left", "right", "center"),
                # markdown-it-py aligns table columns by style, cmark-gfm by align
                "style": lambda v: not re.fullmatch(r"text-align:(left|right|center)", v),
                "id": lambda v: not re.fullmatch(r"[\w-]*", v),
                "lang": lambda v: v != "en",
                "charset": lambda v: v.lower() != "utf-8",
                "name": lambda v: v != "viewport",
                "content": lambda v: v != "width=device-width, initial-scale=1",
            }.get(name, lambda v: False)
            if bad(value):
                self.problems.append(f"{name}={value[:80]!r} on <{tag}>")
            if name == "alt":
                self.texts.append(value)

    handle_startendtag = handle_starttag

    def handle_data(self, data):
        self.texts.append(data)

    def handle_comment(self, data):
        self.problems.append(f"comment <!--{data[:40]}")

    def handle_decl(self, decl):
        if decl.lower() != "doctype html":
            self.problems.append(f"declaration <!{decl[:40]}>")

    def unknown_decl(self, data):
        self.problems.append(f"declaration <![{data[:40]}")

    def handle_pi(self, data):
        self.problems.append(f"processing instruction <?{data[:40]}")


def parse_html(text: str) -> _Parser:
    p = _Parser()
    p.feed(text)
    p.close()
    for tag in ("title", "style"):
        if p.counts.get(tag, 0) > 1:
            p.problems.append(f"{p.counts[tag]} <{tag}> elements")
    return p


def html_problems(text: str, pieces: tuple[str, ...] = ()) -> list[str]:
    """What in an HTML page berth's renderer did not write itself."""
    p = parse_html(text)
    return p.problems + marker_problems(p.texts, pieces)


# --------------------------------------------------------------------------------------------
# Markdown
# --------------------------------------------------------------------------------------------
def render_markdown(text: str, raw_html: bool = True) -> str:
    """``text`` as GitHub renders it: raw HTML kept (``raw_html``) or dropped."""
    try:
        import cmarkgfm
        from cmarkgfm.cmark import Options
    except ImportError:
        from markdown_it import MarkdownIt

        return MarkdownIt("commonmark", {"html": raw_html}).enable("table").render(text)
    options = Options.CMARK_OPT_UNSAFE if raw_html else 0
    return cmarkgfm.markdown_to_html_with_extensions(
        text, options=options, extensions=["table", "autolink", "strikethrough"])


def markdown_problems(text: str, pieces: tuple[str, ...] = ()) -> list[str]:
    """Raw HTML, links and markup from user text in a Markdown document."""
    shown = render_markdown(text)
    problems = html_problems(shown, pieces)
    if shown != render_markdown(text, raw_html=False):
        problems.append("raw HTML in the Markdown")
    return problems


# --------------------------------------------------------------------------------------------
# markers
# --------------------------------------------------------------------------------------------
def marker_problems(texts: list[str], pieces: tuple[str, ...]) -> list[str]:
    """Each text (one HTML text node or attribute value) shows every marker of ``pieces`` only
    inside its whole piece."""
    whole = {MARKER.search(p).group(0): p for p in pieces if MARKER.search(p)}
    problems = []
    for text in texts:
        if NAME.fullmatch(text) and text.endswith((".csv", ".tex", ".png", ".md")):
            continue  # a file name berth made safe from user text: the markup is gone, rightly
        text = text.replace(JOINER, "")
        for m in MARKER.finditer(text):
            piece = whole.get(m.group(0))
            if piece is None:
                continue
            k = piece.index(m.group(0))
            start = m.start() - k
            if text[max(0, start):start + len(piece)] != piece:
                around = text[max(0, m.start() - 30):m.end() + 30]
                problems.append(f"{piece!r} read as markup: {around!r}")
    return problems


# --------------------------------------------------------------------------------------------
# CSV
# --------------------------------------------------------------------------------------------
NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?inf|nan")
FORMULA = ("=", "+", "-", "@", "\t", "\r")


def csv_problems(text: str) -> list[str]:
    """Text cells a spreadsheet would run as formulas."""
    out = []
    for i, row in enumerate(csv.reader(io.StringIO(text, newline="")), start=1):
        for cell in row:
            if cell.startswith(FORMULA) and not NUMBER.fullmatch(cell):
                out.append(f"row {i}: formula cell {cell[:60]!r}")
    return out


# --------------------------------------------------------------------------------------------
# LaTeX
# --------------------------------------------------------------------------------------------
COMMANDS = {
    "begin", "end", "caption", "label", "centering", "toprule", "midrule", "bottomrule",
    "resizebox", "linewidth", "par", "smallskip", "footnotesize", "textbackslash",
    "textasciitilde", "textasciicircum", "textless", "textgreater", "textbar",
    "textasciigrave", "textbf", "mu", "times", "leq", "geq", "approx", "cdot", "alpha", "delta",
    "Delta", "varepsilon", "chi", "frac", "circ", "dot", "S", "ldots", "ss", "ae", "AE", "oe",
    "OE", "o", "O", "l", "L", "pounds", "i", "j", "r", "v", "c", "u", "H", "k",
}  # fmt: skip
SYMBOLS = set("&%$#_{}\\'`^~\"=.")


def latex_problems(text: str) -> list[str]:
    """Specials and commands in a .tex table that berth did not write."""
    out = []
    if not text.isascii():
        out.append("non-ASCII characters: " + repr(sorted({c for c in text if ord(c) > 127}))[:80])
    for label in re.findall(r"\\label\{([^}]*)\}", text):
        if not re.fullmatch(r"[A-Za-z0-9:.-]+", label):
            out.append(f"label {label!r}")
    spec = re.search(r"\\begin\{tabular\}\{([lrc]*)\}", text)
    columns = len(spec.group(1)) if spec else None
    in_rows = False
    depth = 0  # across lines: \resizebox{...}{%  ...  \end{tabular}}
    for n, line in enumerate(text.splitlines(), start=1):
        if n == 1 and line.startswith("% generated by berth"):
            continue
        math, amps, i = False, 0, 0
        while i < len(line):
            ch = line[i]
            if ch == "\\":
                m = re.match(r"\\([A-Za-z]+|.)", line[i:])
                name = m.group(1) if m else ""
                if name.isalpha() and name not in COMMANDS:
                    out.append(f"line {n}: command \\{name}")
                elif not name.isalpha() and name not in SYMBOLS:
                    out.append(f"line {n}: control symbol \\{name!s}")
                i += len(name) + 1
                continue
            if ch == "{":
                depth += 1
            elif ch == "}":
                depth -= 1
                if depth < 0:
                    out.append(f"line {n}: unbalanced }}")
                    depth = 0
            elif ch == "$":
                math = not math
            elif ch == "%" and not line.endswith("{%"):
                out.append(f"line {n}: % comment")
            elif ch in "#" or (ch in "^_" and not math):
                out.append(f"line {n}: {ch!r} outside math")
            elif ch == "~":
                out.append(f"line {n}: ~")
            elif ch == "&":
                amps += 1
            i += 1
        if math:
            out.append(f"line {n}: unbalanced $")
        if "\\midrule" in line:
            in_rows = True
        elif "\\bottomrule" in line:
            in_rows = False
        elif in_rows and columns is not None and amps != columns - 1:
            out.append(f"line {n}: {amps} & for {columns} columns")
    if depth:
        out.append("unbalanced braces")
    return out


def pdflatex() -> str | None:
    return shutil.which("pdflatex")


def latex_compile_problems(files: list[Path], timeout: float = 60.0) -> list[str]:
    """Compile every table of ``files`` in one article with pdfLaTeX (when installed)."""
    exe = pdflatex()
    if exe is None or not files:
        return []
    with tempfile.TemporaryDirectory(prefix="berth-tex-") as tmp:
        body = "\n".join(f"\\input{{t{i}}}\\clearpage" for i in range(len(files)))
        for i, f in enumerate(files):
            shutil.copy(f, Path(tmp) / f"t{i}.tex")
        (Path(tmp) / "doc.tex").write_text(
            "\\documentclass{article}\\usepackage{booktabs}\\usepackage{graphicx}\n"
            f"\\begin{{document}}\n{body}\n\\end{{document}}\n")
        try:
            r = subprocess.run([exe, "-interaction=nonstopmode", "-halt-on-error",
                                "-no-shell-escape", "-draftmode", "doc.tex"], cwd=tmp,
                               capture_output=True, text=True, errors="replace",
                               timeout=timeout)
        except subprocess.TimeoutExpired:
            return ["pdflatex: no end (a table that never finishes)"]
        if r.returncode != 0:
            errors = [ln for ln in r.stdout.splitlines() if ln.startswith("!")]
            return ["pdflatex: " + (errors[0] if errors else r.stdout[-300:])]
    return []


# --------------------------------------------------------------------------------------------
# file names
# --------------------------------------------------------------------------------------------
NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]*")


def name_problems(folder: Path) -> list[str]:
    """Entries below ``folder`` whose name is not a plain, safe file name."""
    out = []
    for path in sorted(Path(folder).rglob("*")):
        name = path.name
        if name == ".berth-manifest.json":
            continue
        if not NAME.fullmatch(name) or len(name.encode()) > 255:
            out.append(f"file name {str(path.relative_to(folder))!r}")
    return out


def folder_problems(folder: Path, pieces: tuple[str, ...] = (), latex: bool = True) -> list[str]:
    """Every check above on every file of a report folder."""
    folder = Path(folder)
    out = name_problems(folder)
    texs = []
    for path in sorted(folder.rglob("*")):
        if not path.is_file():
            continue
        where = str(path.relative_to(folder))
        suffix = path.suffix.lower()
        if suffix in (".md", ".html", ".csv", ".tex"):
            text = path.read_text(encoding="utf-8", errors="replace")
            if suffix == ".md":
                found = markdown_problems(text, pieces)
            elif suffix == ".html":
                found = html_problems(text, pieces)
            else:
                found = csv_problems(text) if suffix == ".csv" else latex_problems(text)
            out += [f"{where}: {p}" for p in found]
            if suffix == ".tex":
                texs.append(path)
    if latex:
        out += latex_compile_problems(texs)
    return out
