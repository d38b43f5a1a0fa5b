"""Report injection fuzz: hostile names through every report berth writes (issue "Hostile input
II", item 9).

    python benchmarks/fuzz_reports.py                       # 50 runs, seed 9
    python benchmarks/fuzz_reports.py --runs 1500 --seed 9 --json > after.json
    python benchmarks/fuzz_reports.py --show before.json after.json

Each run draws (seeded) hostile names: quotes, angle brackets, backticks, ``](javascript:…)``,
``<script>``, ``=cmd|' /C calc'!A0``, CR LF, unicode, RTL marks, very long names, path
separators, ``..``, TeX and mathtext specials, Markdown block starts, autolinks. It puts them
in parameter file names, scenario names and descriptions, trace file names and meta strings, a
parameter file's calibration record, campaign, case and failure texts, and runs the real
command in a forked child (tests/e2e/fuzz_harness.py: timeout, memory limit):

- ``validate``: ``berth validate [TRACE] --scenario S --solvers kernel --repeats 1 --out R``
  (a hold-out and an extended model now and then);
- ``campaign``: ``berth campaign validate DIR --params P --out R`` on a 2-case campaign
  generated once, its record renamed (the cases keep the design's names, which
  campaign validate holds them to);
- ``fit-contact``: the table on stdout and ``--plot``;
- ``calibrate``: ``--iterations 2 --particles 4 --no-polish``, the table on stdout.

Every file written is held to tests/e2e/report_oracle.py (HTML elements and attributes berth's
renderer emits and nothing else, Markdown without raw HTML or links from user text, CSV text
cells without a formula start, LaTeX with no special from user text and compiling with
pdfLaTeX when installed, safe file names, nothing written outside the output), and so is the
Markdown printed on stdout. Outcomes: ok, clean error (exit 2 with one ``berth: error:`` line,
or 1 with ``berth: computation failed:``), unclear error, traceback, hang, injected (a run that
succeeded and wrote user text as markup).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import random
import re
import shutil
import sys
import tempfile
import time
from collections import Counter, defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "e2e"))

from fuzz_harness import Case, run_case, warm_up  # noqa: E402
from report_oracle import folder_problems, markdown_problems, name_problems  # noqa: E402

CONFIGS = REPO / "configs"
REFERENCE = REPO / "reference_data"
OUTCOMES = ("ok", "clean error", "unclear error", "traceback", "hang", "injected")
FAMILIES = ("validate", "campaign", "fit-contact", "calibrate")
WEIGHTS = (1, 1, 8, 8)  # validate takes ~10 s a run, campaign ~5 s, the others ~1.5 s
TIMEOUT = 180.0

# "ZQ" becomes a marker (ZQ<n>): the oracle finds any of these read as markup
MARKED = (
    "**ZQ**", "_ZQ_", "*ZQ*", "~~ZQ~~", "`ZQ`", "``ZQ``", "[ZQ](#x)", "[ZQ](javascript:alert(1))",
    "<b>ZQ</b>", "# ZQ", "- ZQ", "1. ZQ", "> ZQ", "    ZQ", "[ZQ]: http://evil", "![ZQ](x.png)",
    "https://evil.example/ZQ", "www.ZQ.example", "ZQ@evil.example", "<https://ZQ.example>",
    "$ZQ$", "&lt;ZQ&gt;", "&amp;ZQ",
)  # fmt: skip
PLAIN = (
    '"', "'", "<", ">", "`", "``", "```", "&", "](javascript:alert(1))",
    "<script>alert(1)</script>", "<img src=x onerror=alert(1)>", '" onmouseover="alert(1)',
    "' onmouseover='alert(1)", "<!--", "-->", "<![CDATA[", "<?xml", "=cmd|' /C calc'!A0",
    "+1+1", "-2+3", "@SUM(A1)", "\t=1", "\r\n", "\n", "\r", "\x1b[31m", "\u200f", "\u202e",
    "\u2066", "é", "Ωµ", "中文", "😀", "e\u0301", "$\\frac{$", "$", "\\", "{", "}", "%", "#",
    "^", "~", "|", "\\input{/etc/passwd}", "\\def\\x{}", "..", "---", "===", " ", "\u2028",
)  # fmt: skip
SEPARATORS = ("/", "../", "a/b", "./")
SAFE_CHARS = "abcxyz_019"


class Names:
    """Seeded hostile names of one run, and the marked pieces they hold."""

    def __init__(self, rng: random.Random):
        self.rng = rng
        self.pieces: list[str] = []
        self.count = 0

    def text(self, paths: bool = True, marked: bool = True, long: bool = True) -> str:
        rng = self.rng
        parts = []
        for _ in range(rng.randint(1, 4)):
            kind = rng.random()
            if kind < 0.35 and marked:
                piece = rng.choice([p for p in MARKED if paths or "/" not in p])
                self.count += 1
                piece = piece.replace("ZQ", f"ZQ{self.count}")
                self.pieces.append(piece)
                parts.append(piece)
            elif kind < 0.9:
                parts.append(rng.choice([p for p in PLAIN if paths or "/" not in p]))
            elif paths:
                parts.append(rng.choice(SEPARATORS))
            else:
                parts.append(rng.choice(SAFE_CHARS))
        if long and rng.random() < 0.1:
            parts.append("L" * rng.randint(100, 150))
        text = "".join(parts)
        return text if rng.random() < 0.5 else rng.choice(SAFE_CHARS) + text

    def file(self, suffix: str) -> str:
        """A file name (no separator, no NUL, at most 200 bytes with ``suffix``)."""
        name = self.text(paths=False)
        while len((name + suffix).encode()) > 200:
            name = name[:-1]
        if name in ("", ".", "..") or name.startswith("-"):
            name = "f" + name
        return name + suffix


def toml_str(text: str) -> str:
    """A TOML basic string of ``text`` (control characters as \\u escapes)."""
    out = ['"']
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return "".join(out) + '"'


def _sub(text: str, key: str, value: str) -> str:
    """Replace the TOML line ``key = ...`` (first one) with ``key = value``."""
    return re.sub(rf"(?m)^{re.escape(key)} = .*$", lambda m: f"{key} = {value}", text, count=1)


def _params(names: Names, files: dict[str, bytes], folder: str, source: str,
            record_traces: bool) -> str:
    """A copy of a shipped parameter file under a hostile name; its record's traces, history
    and strings hostile too. Returns its relative path."""
    text = (CONFIGS / source).read_text()
    rng = names.rng
    if record_traces:
        traces = [names.file(".csv") for _ in range(rng.randint(1, 2))]
        text = re.sub(r"traces = \[.*?\]", lambda m: "traces = [" + ", ".join(
            toml_str(t) for t in traces) + "]", text, count=1, flags=re.S)
    if rng.random() < 0.4:
        history = names.file(".history.csv")
        shutil_src = CONFIGS / source.replace(".toml", ".history.csv")
        if shutil_src.is_file():
            files[f"{folder}/{history}"] = shutil_src.read_bytes()
            text = _sub(text, "history", toml_str(history))
    if rng.random() < 0.3:
        for key in ("normalise", "stopped_by", "channels"):
            text = _sub(text, key, toml_str(names.text()))
    path = f"{folder}/{names.file('.toml')}"
    files[path] = text.encode()
    return path


def _trace(names: Names, files: dict[str, bytes], folder: str, source: str,
           long: bool = False) -> str:
    """A hostile-named copy of a bundled trace, its meta strings hostile; with ``long``, its
    ``_long`` sibling too (the horizons)."""
    stem = names.file("")
    meta = json.loads((REFERENCE / f"{source}.meta.json").read_text())
    if names.rng.random() < 0.5:
        meta["generator"] = names.text()
        meta["engine"] = names.text()
        meta["engine_version"] = names.text()
    files[f"{folder}/{stem}.csv"] = (REFERENCE / f"{source}.csv").read_bytes()
    files[f"{folder}/{stem}.meta.json"] = json.dumps(meta).encode()
    if long and (REFERENCE / f"{source}_long.csv").is_file():
        files[f"{folder}/{stem}_long.csv"] = (REFERENCE / f"{source}_long.csv").read_bytes()
        files[f"{folder}/{stem}_long.meta.json"] = (
            REFERENCE / f"{source}_long.meta.json").read_bytes()
    return f"{folder}/{stem}.csv"


def _scenario(names: Names, files: dict[str, bytes], folder: str, source: str,
              trace: str | None, params: str | None, extended: str | None) -> str:
    text = (CONFIGS / source).read_text()
    text = _sub(text, "name", toml_str(names.text()))
    text = _sub(text, "description", toml_str(names.text()))
    text = _sub(text, "trace", toml_str(str(Path("..") / trace) if trace else
                                        str(REFERENCE / "mb_1mms.csv")))
    text = _sub(text, "params", toml_str(str(Path("..") / params) if params else
                                         str(CONFIGS / "calibrated_1mms.toml")))
    text = re.sub(r"params_extended = \[.*?\]", lambda m: (
        f"params_extended = [{toml_str(str(Path('..') / extended))}]" if extended else ""),
        text, count=1, flags=re.S)
    path = f"{folder}/{names.file('.toml')}"
    files[path] = text.encode()
    return path


def _dirs(names: Names) -> tuple[str, str]:
    """Two hostile folder names (scenarios and traces live in different ones)."""
    return names.file(""), names.file("")


# --------------------------------------------------------------------------------------------
# the families
# --------------------------------------------------------------------------------------------
def validate_case(names: Names) -> tuple[list[str], dict[str, bytes], list[str], bool]:
    rng = names.rng
    files: dict[str, bytes] = {}
    sdir, tdir = _dirs(names)
    trace = _trace(names, files, tdir, "mb_1mms", long=rng.random() < 0.15)
    params = _params(names, files, tdir, "calibrated_1mms.toml", rng.random() < 0.5)
    extended = (_params(names, files, tdir, "calibrated_extended_1mms.toml", True)
                if rng.random() < 0.15 else None)
    own = rng.random() < 0.6
    scenario = _scenario(names, files, sdir, "paper_1mms.toml", trace if own else None, params,
                         extended)
    argv = ["validate"] + ([] if own else [trace]) + ["--scenario", scenario, "--solvers",
                                                      "kernel", "--repeats", "1"]
    if rng.random() < 0.25:
        argv += ["--holdout", _trace(names, files, tdir, "mb_3mms")]
    json_out = rng.random() < 0.3
    argv += ["--out", "rep"] + (["--json"] if json_out else [])
    return argv, files, ["rep"], not json_out


_CAMPAIGN: dict[str, bytes] = {}


def base_campaign(work: Path) -> dict[str, bytes]:
    """The files of a 2-case campaign (5 ms of contact each), generated once per work folder."""
    if _CAMPAIGN:
        return _CAMPAIGN
    folder = work / "campaign"
    if not (folder / "manifest.csv").is_file():
        from berthcli import api

        toml = work / "campaign.toml"
        toml.write_text(f'scenario = "{CONFIGS / "paper_3mms.toml"}"\ndesign = "grid"\nseed = 7\n'
                        "duration = 0.005\n[factors]\nspeed = [0.001, 0.004]\n"
                        "preload = [130.0]\n")
        api.campaign_generate(toml, folder, workers=1)
    for path in folder.iterdir():
        _CAMPAIGN[path.name] = path.read_bytes()
    return _CAMPAIGN


def campaign_case(names: Names, work: Path) -> tuple[list[str], dict[str, bytes], list[str],
                                                      bool]:
    rng = names.rng
    files: dict[str, bytes] = {}
    base = base_campaign(work)
    folder = names.file("")
    record = json.loads(base["campaign.json"])
    rows = list(csv.DictReader(io.StringIO(base["manifest.csv"].decode())))
    # the cases keep the design's names (case_000, ...): campaign validate refuses any other
    # (Hostile input II, item 5); the campaign's name is the user's
    record["campaign"] = names.text()
    if rng.random() < 0.3:  # a failed case with a hostile error (shown cut to 60 characters)
        rows[-1]["status"] = "failed"
        rows[-1]["error"] = names.text(marked=False)
    out = io.StringIO()
    w = csv.DictWriter(out, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    for name, data in base.items():
        files[f"{folder}/{name}"] = data
    files[f"{folder}/campaign.json"] = json.dumps(record).encode()
    files[f"{folder}/manifest.csv"] = out.getvalue().encode()
    source = "calibrated_extended_joint.toml" if rng.random() < 0.7 else "calibrated_3mms.toml"
    params = _params(names, files, names.file(""), source, True)
    json_out = rng.random() < 0.3
    argv = ["campaign", "validate", folder, "--params", params, "--out", "rep"]
    return argv + (["--json"] if json_out else []), files, ["rep"], not json_out


def fit_contact_case(names: Names) -> tuple[list[str], dict[str, bytes], list[str], bool]:
    files: dict[str, bytes] = {}
    sdir, tdir = _dirs(names)
    trace = _trace(names, files, tdir, "mb_1mms")
    scenario = _scenario(names, files, sdir, "paper_1mms.toml", trace, None, None)
    argv = ["fit-contact", trace, "--scenario", scenario]
    if names.rng.random() < 0.4:
        argv += ["--plot", "plots/fit.png"]
    return argv, files, [], True


def calibrate_case(names: Names) -> tuple[list[str], dict[str, bytes], list[str], bool]:
    files: dict[str, bytes] = {}
    sdir, tdir = _dirs(names)
    trace = _trace(names, files, tdir, "mb_1mms")
    scenario = _scenario(names, files, sdir, "paper_1mms.toml", trace, None, None)
    argv = ["calibrate", trace, "--scenario", scenario, "--iterations", "2", "--particles", "4",
            "--no-polish", "--out", "cal/cal.toml"]
    return argv, files, [], True


def make_case(family: str, seed: int, run: int, work: Path, latex: bool) -> Case:
    names = Names(random.Random(f"{seed}:{run}"))
    if family == "validate":
        argv, files, outs, md_stdout = validate_case(names)
    elif family == "campaign":
        argv, files, outs, md_stdout = campaign_case(names, work)
    elif family == "fit-contact":
        argv, files, outs, md_stdout = fit_contact_case(names)
    else:
        argv, files, outs, md_stdout = calibrate_case(names)
    pieces = tuple(names.pieces)
    inputs = {Path(p).parts[0] for p in files}

    def check(tmp: Path, out: str) -> str | None:
        problems = []
        for o in outs:
            if (tmp / o).is_dir():
                problems += folder_problems(tmp / o, pieces, latex=latex)
        if md_stdout and out.strip():
            problems += [f"stdout: {p}" for p in markdown_problems(out, pieces)]
        extra = {p.name for p in tmp.iterdir()} - inputs - set(outs) - {
            ".stdout", ".stderr", "plots", "cal"}
        problems += [f"written outside the output: {e!r}" for e in sorted(extra)]
        for folder in ("plots", "cal"):
            if (tmp / folder).is_dir():
                problems += name_problems(tmp / folder)
        return "; ".join(problems[:8]) if problems else None

    return Case(family, argv, files, check=check, label=f"run {run}, seed {seed}")


def warm_extended() -> None:
    """Load the extended model's kernels and matplotlib once, before the forks."""
    import matplotlib.figure  # noqa: F401

    from berthcli.cli import main as berth

    with tempfile.TemporaryDirectory(prefix="berth-fuzz-warm-") as tmp:
        old = sys.stderr
        try:
            sys.stderr = io.StringIO()
            berth(["-q", "simulate", "--model", "extended", "--params",
                   str(CONFIGS / "calibrated_extended_1mms.toml"), "--out", f"{tmp}/w.csv"])
        except SystemExit:
            pass
        finally:
            sys.stderr = old


# --------------------------------------------------------------------------------------------
# running and counting
# --------------------------------------------------------------------------------------------
KINDS = {"malformed accepted": "injected", "computation error": "clean error"}


def run(runs: int, seed: int, families: list[str], timeout: float, latex: bool,
        work: Path, save: Path | None = None) -> dict:
    weights = [WEIGHTS[FAMILIES.index(f)] for f in families]
    order = random.Random(seed).choices(families, weights, k=runs)
    tally: dict[str, Counter] = defaultdict(Counter)
    examples: dict[str, list[str]] = defaultdict(list)
    start = time.monotonic()
    for i, family in enumerate(order):
        case = make_case(family, seed, i, work, latex)
        outcome = run_case(case, timeout=timeout)
        kind = KINDS.get(outcome.kind, outcome.kind)
        tally[family][kind] += 1
        key = f"{family}: {kind}"
        if kind not in ("ok", "clean error") and len(examples[key]) < 5:
            examples[key].append(f"{case!r} -> {outcome.detail[:600]}")
        if save is not None and ((i + 1) % 10 == 0 or i + 1 == runs):
            save.write_text(json.dumps(_result(seed, i + 1, start, tally, examples, families),
                                       indent=1))
        if (i + 1) % 25 == 0:
            done = {k: sum(c[k] for c in tally.values()) for k in OUTCOMES}
            print(f"{i + 1}/{runs} in {time.monotonic() - start:.0f} s: {done}", file=sys.stderr)
    return _result(seed, runs, start, tally, examples, families)


def _result(seed, runs, start, tally, examples, families) -> dict:
    counts = {f: {k: tally[f].get(k, 0) for k in OUTCOMES} | {"runs": sum(tally[f].values())}
              for f in families if tally[f]}
    return {"seed": seed, "runs": runs, "seconds": round(time.monotonic() - start),
            "counts": counts, "examples": dict(examples)}


def show(results: list[dict], labels: list[str]) -> None:
    """A Markdown table: one row per family and run, and the totals."""
    head = ["family", "run", "runs", *OUTCOMES]
    print("| " + " | ".join(head) + " |")
    print("| " + " | ".join(["---", "---"] + ["---:"] * (len(head) - 2)) + " |")
    families = list(dict.fromkeys(f for r in results for f in r["counts"]))
    for family in [*families, "all"]:
        for result, label in zip(results, labels, strict=True):
            rows = (result["counts"].values() if family == "all"
                    else [result["counts"].get(family)])
            rows = [r for r in rows if r]
            if rows:
                total = {k: sum(r[k] for r in rows) for k in ("runs", *OUTCOMES)}
                print("| " + " | ".join([family, Path(label).stem, str(total["runs"])]
                                        + [str(total[k]) for k in OUTCOMES]) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--seed", type=int, default=9)
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--timeout", type=float, default=TIMEOUT,
                    help="s per run before it counts as a hang")
    ap.add_argument("--no-latex", action="store_true", help="do not compile the .tex tables")
    ap.add_argument("--work", type=Path, help="folder for the campaign generated once "
                    "(default: a temporary one)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--save", type=Path, metavar="JSON",
                    help="also write the --json object to this file every 10 runs")
    ap.add_argument("--show", nargs="+", metavar="JSON",
                    help="print the table of earlier --json runs (e.g. before and after) and exit")
    args = ap.parse_args()
    if args.show:
        show([json.loads(Path(f).read_text()) for f in args.show], args.show)
        return
    families = args.families.split(",")
    unknown = set(families) - set(FAMILIES)
    if unknown:
        ap.error(f"--families: unknown {sorted(unknown)}; known: {', '.join(FAMILIES)}")
    work = args.work or Path(tempfile.mkdtemp(prefix="berth-fuzz-reports-"))
    work.mkdir(parents=True, exist_ok=True)
    warm_up()
    warm_extended()

    if "campaign" in families:
        base_campaign(work)
    try:
        result = run(args.runs, args.seed, families, args.timeout, not args.no_latex, work,
                     args.save)
    finally:
        if args.work is None:
            shutil.rmtree(work, ignore_errors=True)
    if args.json:
        print(json.dumps(result, indent=1))
        return
    show([result], ["this run"])
    for key, items in result["examples"].items():
        print(f"\n{key}:")
        for item in items:
            print(f"  - {item}")


if __name__ == "__main__":
    main()
