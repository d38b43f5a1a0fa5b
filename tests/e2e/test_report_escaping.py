"""User text in every report format (issue "Hostile input II", item 9).

A parameter file named ``x"><img src=x onerror=alert(1)>.toml`` reached report.md and the
campaign's README.md as raw HTML, the campaign's report.html as a live ``<img onerror>`` (raw in
an ``alt`` attribute) and its file names (``heatmap_extended_"><img …>.png``); a case name
``=cmd|' /C calc'!A0`` was a live spreadsheet formula in envelope.csv; a backtick in a file
name closed its code span; a ``$`` in a scenario's name broke the figures (mathtext). The
outputs are held to tests/e2e/report_oracle.py.
"""

from __future__ import annotations

import csv
import html
import io
import json
import re
import shlex
import shutil
from pathlib import Path

import pytest
from report_oracle import (
    csv_problems,
    folder_problems,
    html_problems,
    latex_compile_problems,
    latex_problems,
    markdown_problems,
    pdflatex,
    render_markdown,
)

from berthcli.report.tables import Column, Table, fixed


class _Escape:
    """berthcli.report.escape, imported when first used (the end-to-end tests run on code
    without it too, to show what they catch)."""

    def __getattr__(self, name):
        from berthcli.report import escape as module

        return getattr(module, name)


escape = _Escape()

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"
REFERENCE = ROOT / "reference_data"
IMG = 'x"><img src=x onerror=alert(1)>'
FORMULA = "=cmd|' /C calc'!A0"
TICKS = "run`<b>x<b>``[c](javascript:alert(1))"  # a file name: no /


def hostile_params(folder: Path, name: str = IMG, source: str = "calibrated_1mms.toml",
                   traces: list[str] | None = None) -> Path:
    """A copy of a shipped parameter file under a hostile name (its record's traces renamed)."""
    text = (CONFIGS / source).read_text()
    if traces is not None:
        text = re.sub(r"traces = \[.*?\]", lambda m: "traces = " + json.dumps(traces), text,
                      count=1, flags=re.S)
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


def hostile_trace(folder: Path, stem: str, source: str = "mb_3mms") -> Path:
    path = folder / f"{stem}.csv"
    shutil.copy(REFERENCE / f"{source}.csv", path)
    shutil.copy(REFERENCE / f"{source}.meta.json", folder / f"{stem}.meta.json")
    return path


@pytest.fixture(scope="module")
def hostile_report(tmp_path_factory):
    """validate --report with a hostile parameter file and a hostile hold-out trace."""
    from berthcli.cli import main

    tmp = tmp_path_factory.mktemp("hostile")
    params = hostile_params(tmp)
    holdout = hostile_trace(tmp, TICKS)
    args = ["validate", "--params", str(params), "--holdout", str(holdout), "--solvers",
            "kernel", "--repeats", "1", "--out", str(tmp / "rep")]
    try:
        main(args)
    except SystemExit as exc:
        assert not exc.code, exc.code
    return tmp / "rep", params, holdout


def codes(markdown: str) -> list[str]:
    """The text of every code span of ``markdown`` as GitHub renders it."""
    return [html.unescape(c) for c in re.findall(r"<code>(.*?)</code>", render_markdown(markdown))]


def test_report_md_has_no_raw_html_or_link_from_file_names(hostile_report):
    folder, params, _ = hostile_report
    md = (folder / "report.md").read_text()
    assert markdown_problems(md) == []
    assert "javascript" not in " ".join(re.findall(r'href="([^"]*)"', render_markdown(md)))
    assert any(c.endswith(params.name) for c in codes(md))  # the name, as text


def test_report_html_shows_file_names_as_text(hostile_report):
    folder, params, holdout = hostile_report
    page = (folder / "report.html").read_text()
    assert html_problems(page) == []
    assert "onerror=alert(1)" in page  # as text
    assert "<b>" not in page


def test_backtick_in_a_file_name_cannot_close_its_code_span(hostile_report):
    """The hold-out's path went into `...` as it was: its backticks ended the span early."""
    folder, _, holdout = hostile_report
    spans = codes((folder / "report.md").read_text())
    assert any(c.endswith(holdout.name) for c in spans), spans[:5]


def test_reproduce_command_is_quoted_for_a_shell(hostile_report):
    folder, params, holdout = hostile_report
    md = (folder / "report.md").read_text()
    line = next(ln for ln in md.splitlines() if ln.startswith("Reproduce: "))
    code = re.fullmatch(r"Reproduce: (`+) ?(.*?) ?\1", line).group(2)
    words = shlex.split(code)
    assert words[words.index("--params") + 1] == str(params)
    assert words[words.index("--holdout") + 1] == str(holdout)


def test_tables_and_latex_of_the_hostile_report(hostile_report):
    """CSV, LaTeX and file names of the whole folder; pdfLaTeX compiles every table (the
    force table's δ̇ once stopped it: U+0307 is no character pdfLaTeX knows)."""
    folder, _, _ = hostile_report
    assert folder_problems(folder) == []


def test_latex_escapes_the_hostile_name():
    t = Table("x", f"caption {IMG} {FORMULA} $\\frac{{ 50 % #1 ~ ^ _ & {{}} \\ ` \u202e é 中",
              [Column("name"), Column("value", fixed(2), "r")],
              [[IMG, -1.5], [TICKS, None]], [f"note {escape.md_code(IMG)} {escape.md_text(TICKS)}"])
    tex = t.latex("tab:" + escape.latex_label(f"{IMG}:x"))
    assert latex_problems(tex) == []
    assert "\\textless{}img src=x onerror=alert(1)\\textgreater{}" in tex
    assert "\\'{e}" in tex and "[U+4E2D]" in tex and "\\textbackslash{}u202e" in tex
    if pdflatex():
        path = Path(__file__).parent / ".escape_test.tex"
        try:
            path.write_text(tex)
            assert latex_compile_problems([path]) == []
        finally:
            path.unlink(missing_ok=True)


def test_csv_cells_that_a_spreadsheet_would_run_get_a_quote():
    t = Table("x", "c", [Column("name"), Column("value", fixed(2), "r"), Column("text")],
              [[FORMULA, -1.5, "-0.25"], ["+1+1", -2, "@SUM(A1)"], ["\tx", 0.5, "\rx"],
               ["-", None, "plain"]])
    rows = list(csv.reader(io.StringIO(t.csv(), newline="")))
    assert rows[1] == ["'" + FORMULA, "-1.5", "-0.25"]  # numbers stay numbers
    assert rows[2] == ["'+1+1", "-2", "'@SUM(A1)"]
    assert rows[3][0] == "'\tx" and rows[3][2] == "'\rx"
    assert rows[4] == ["'-", "", "plain"]
    assert t.csv_neutralised()
    assert csv_problems(t.csv()) == []


@pytest.mark.parametrize("name", ["`", "a`b", "``x``", " `x` ", "x`", "a | b", "\\`"])
def test_code_spans_hold_any_backticks(name):
    for md in (f"a {escape.md_code(name)} b",
               "| h |\n| --- |\n| " + escape.md_cell(escape.md_code(name)) + " |"):
        assert codes(md) == [name], (md, render_markdown(md))
    got = html.unescape(escape.md_html(f"a {escape.md_code(name)} b"))
    assert got == f"a <code>{name}</code> b"


@pytest.mark.parametrize("text", [
    IMG, FORMULA, TICKS, "**b** _e_ ~~s~~ $x$", "# h", "- l", "1. o", "> q", "    c", "---",
    "https://evil.example/x www.evil.example a@evil.example", "[r]: http://evil", "![i](x.png)",
    "<!-- c -->", "&amp; &lt;b&gt;", "a\\", "x\r\ny\u202ez", "a|b", "<https://evil.example>",
])
def test_md_text_renders_as_the_text(text):
    for md in (escape.md_text(text), "| h |\n| --- |\n| " + escape.md_cell(escape.md_text(text))
               + " |"):
        shown = render_markdown(md)
        assert markdown_problems(md) == [], (md, shown)
        body = re.search(r"<(p|td)>(.*?)</\1>", shown, re.S)
        assert body is not None, shown
        assert html.unescape(body.group(2)).replace("\u2060", "") == escape.visible(text), shown
    assert escape.md_plain(escape.md_text(text)) == escape.visible(text)
    assert html.unescape(escape.md_html(escape.md_text(text))).replace("\u2060", "") == \
        escape.visible(text)


def test_dollars_in_a_scenario_name_do_not_break_the_figures(run_cli, tmp_path):
    """matplotlib read "$\\frac{$" in the figure titles as mathtext and raised."""
    text = (CONFIGS / "paper_1mms.toml").read_text()
    text = text.replace('name = "paper_1mms"', 'name = "$\\\\frac{$ x"', 1)
    text = text.replace('trace = "../reference_data/', f'trace = "{REFERENCE}/', 1)
    text = text.replace('params = "calibrated_1mms.toml"',
                        f'params = "{CONFIGS / "calibrated_1mms.toml"}"', 1)
    text = re.sub(r"params_extended = \[.*?\]", "", text, count=1, flags=re.S)
    scenario = tmp_path / "dollar.toml"
    scenario.write_text(text)
    r = run_cli("validate", "--scenario", scenario, "--solvers", "kernel", "--repeats", "1",
                "--out", tmp_path / "rep")
    assert r.code == 0, r.err
    assert folder_problems(tmp_path / "rep", latex=False) == []
    assert (tmp_path / "rep" / "positions_chaser.png").is_file()


def test_latex_label_holds_no_scenario_text(run_cli, tmp_path):
    """The \\label{tab:<scenario name>:...} of each .tex took the name raw: "x}\\input{y"."""
    text = (CONFIGS / "paper_1mms.toml").read_text()
    text = text.replace('name = "paper_1mms"', 'name = "x}\\\\input{/etc/passwd}%"', 1)
    text = text.replace('trace = "../reference_data/', f'trace = "{REFERENCE}/', 1)
    text = text.replace('params = "calibrated_1mms.toml"',
                        f'params = "{CONFIGS / "calibrated_1mms.toml"}"', 1)
    text = re.sub(r"params_extended = \[.*?\]", "", text, count=1, flags=re.S)
    scenario = tmp_path / "label.toml"
    scenario.write_text(text)
    r = run_cli("validate", "--scenario", scenario, "--solvers", "kernel", "--repeats", "1",
                "--out", tmp_path / "rep")
    assert r.code == 0, r.err
    for tex in (tmp_path / "rep").glob("*.tex"):
        assert latex_problems(tex.read_text()) == [], tex.name
        assert "\\input" not in tex.read_text()


# --------------------------------------------------------------------------------------------
# berth campaign validate
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def hostile_campaign(tmp_path_factory):
    """A 2-case campaign of a hostile name, scored with a parameter file of a hostile name whose
    record lists hostile traces (the model's key)."""
    pytest.importorskip("mujoco", reason='MuJoCo is the optional extra "multibody"')
    pytest.importorskip("distributed")
    from berthcli import api

    root = tmp_path_factory.mktemp("campaign")
    toml = root / "campaign.toml"
    toml.write_text(f'scenario = "{CONFIGS / "paper_3mms.toml"}"\ndesign = "grid"\nseed = 7\n'
                    'duration = 0.005\n[factors]\nspeed = [0.001, 0.004]\npreload = [130.0]\n')
    folder = root / "run"
    api.campaign_generate(toml, folder, workers=1)
    # case names are the design's own (case_000, ...; campaign validate refuses others since
    # issue 25 item 5): the campaign's file name is what a user names
    record = json.loads((folder / "campaign.json").read_text())
    record["campaign"] = f"{IMG} **ZQ1** [ZQ2](#x).toml"
    (folder / "campaign.json").write_text(json.dumps(record))
    params = hostile_params(root, source="calibrated_extended_joint.toml",
                            traces=[f"{IMG}.csv", "b`c.csv"])
    return folder, params


def test_campaign_report_escapes_every_name(run_cli, hostile_campaign, tmp_path):
    folder, params = hostile_campaign
    r = run_cli("campaign", "validate", folder, "--params", params, "--out", tmp_path / "rep")
    assert r.code == 0, r.err
    pieces = ("**ZQ1**", "[ZQ2](#x)")
    assert folder_problems(tmp_path / "rep", pieces) == []
    files = sorted(p.name for p in (tmp_path / "rep").iterdir())
    assert any(f.startswith("heatmap_extended_x_img_src_x_onerror_alert_1") for f in files), files
    page = (tmp_path / "rep" / "report.html").read_text()
    assert "onerror=alert(1)" in page and "<img src=x" not in page
    # the envelope CSVs' only text cells are the design's case names and berth's channel names:
    # no user text reaches them (a formula cell in a validate report:
    # test_csv_cells_that_a_spreadsheet_would_run_get_a_quote)
    with next((tmp_path / "rep").glob("envelope_*.csv")).open(newline="") as fh:
        assert [row["case"] for row in csv.DictReader(fh)] == ["case_000", "case_001"]
