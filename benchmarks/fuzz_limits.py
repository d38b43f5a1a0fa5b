"""Fuzz the real ``berth`` command under resource limits and on edited campaign folders.

    python benchmarks/fuzz_limits.py                          # both families, 50 runs each
    python benchmarks/fuzz_limits.py --family campaign --runs 1500 --seed 7 --jobs 2 --json

Each run is ``python -m berthcli ...`` in a subprocess of its own (a fresh folder, its own
session, killed with its process group after ``--timeout`` s: a timeout is a hang), generated
from ``--seed`` and the run's index, so any run can be replayed alone (``--only I``). The
longest runs the work budgets allow (1e8 fixed-step substeps, ~100 s; 1e7 timed realtime steps,
~2 min) finish within the default timeout, or are not drawn (``--steps 10000000`` exactly).

Families:

- ``limits``: a random command (``simulate``, ``calibrate`` with few iterations, ``validate
  --solvers kernel --repeats 1``, ``orbit propagate`` with huge spans, ``simulate --solver
  fixed`` and ``realtime`` with extreme ``--step`` / ``--substeps`` / ``--steps``) under random
  limits set in ``preexec_fn``: RLIMIT_AS (``ulimit -v``, 64 MiB to 4 GiB; below ~48 MiB the
  interpreter and typer fail before any of berth's code runs), RLIMIT_NOFILE (5 to 256; with 4
  or fewer the interpreter cannot start: site opens a .pth file and a module at once),
  RLIMIT_FSIZE, RLIMIT_CPU.
- ``campaign``: a small campaign generated once by ``berth campaign generate`` (the grid of
  configs/campaign_envelope.toml cut to 4 cases of 30 ms), then per run one or two random edits
  of a copy of its folder (``manifest.csv`` cells changed, rows dropped, duplicated, renamed or
  reordered, sha256 wrong, traces changed, moved outside, symlinked from outside, sidecars
  edited or swapped, ``campaign.json`` nested, truncated, with huge values or edited keys) and
  ``berth campaign validate`` on it (now and then ``calibrate --campaign`` or a ``campaign
  generate`` re-run into it).

Outcomes: ``ok`` (exit 0 with a valid result), ``clean error`` (exit 1 or 2, exactly one line on
stderr, ``berth: error:`` or ``berth: computation failed:``, no traceback), ``limit stop``
(killed by the signal its RLIMIT_CPU asks for), ``unclear error`` (exit 1 or 2 otherwise: several
lines, or a library's own line), ``traceback``, ``hang``, ``crash`` (killed by a signal not asked
for), ``accepted-wrong`` (exit 0 on an edited campaign whose scores differ from the unedited
one's, or on a run that integrated nothing: a fixed-step run whose steps do not cover its span,
an orbit whose states are not finite or not one per time).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import random
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CONFIGS = REPO / "configs"
REFERENCE = REPO / "reference_data"
OUTCOMES = ("ok", "clean error", "limit stop", "unclear error", "traceback", "hang", "crash",
            "accepted-wrong")  # fmt: skip
FAILURES = frozenset({"unclear error", "traceback", "hang", "crash", "accepted-wrong"})
MiB = 1 << 20


@dataclass
class Run:
    """One run: the command line (after ``python -m berthcli``), its limits, what it edited and
    how its success is judged."""

    family: str
    index: int
    argv: list[str]
    limits: dict[str, int] = field(default_factory=dict)  # RLIMIT name -> soft limit
    edits: list[str] = field(default_factory=list)
    check: str = ""  # how an exit 0 is judged (see judge_success)
    setup: dict = field(default_factory=dict)  # campaign: the edits to make, as data

    def label(self) -> str:
        parts = [f"#{self.index}"]
        if self.limits:
            parts.append(" ".join(f"{k}={v}" for k, v in self.limits.items()))
        if self.edits:
            parts.append("; ".join(self.edits))
        parts.append("berth " + " ".join(self.argv))
        return " | ".join(parts)


# ============================================================================================
# the limits family
# ============================================================================================
MB_1MMS = str(REFERENCE / "mb_1mms.csv")
MB_1MMS_LONG = str(REFERENCE / "mb_1mms_long.csv")
FREE = ["--params", str(CONFIGS / "calibrated_free_joint.toml"), "--scenario",
        str(CONFIGS / "free_running.toml")]  # fmt: skip
STEPS = ["1e-300", "1e-12", "1e-9", "9.9e-7", "1e-6", "1e-5", "1e-4", "5e-4", "1e-3", "2e-3",
         "0.01", "0.5", "1e3", "1e300", "0", "-1e-3", "nan", " 1e-3", "1e-3\t"]
SUBSTEPS = ["1", "2", "5", "10", "20", "100", "1000", "10000", "10001", "0", "-1"]
ORBIT_TIMES = ["0,1e12", "0,-1e12", "0,5.8e6", "0,5.9e6", "0,1e300", "0,600,1e9", "1e15",
               "0," + ",".join(str(60 * i) for i in range(1, 400)), "0,-6e6", "0,86400"]


def limits_run(index: int, rng: random.Random) -> Run:
    kind = rng.choice(["simulate", "calibrate", "validate", "orbit", "fixed", "realtime"])
    check = ""
    if kind == "simulate":
        argv = ["simulate", "--trace", rng.choice([MB_1MMS, MB_1MMS_LONG]), "--out", "sim.csv",
                "--json"]
        check = "simulate"
    elif kind == "calibrate":
        argv = ["calibrate", MB_1MMS, "--iterations", str(rng.randint(1, 3)), "--particles",
                str(rng.randint(2, 6)), "--no-polish", "--json"]
        if rng.random() < 0.3:
            argv += ["--out", "p.toml"]
        check = "json"
    elif kind == "validate":
        argv = ["validate", *([MB_1MMS] if rng.random() < 0.5 else []), "--solvers", "kernel",
                "--repeats", "1", "--json"]
        if rng.random() < 0.2:
            argv += ["--out", "report"]
        check = "json"
    elif kind == "orbit":
        model = rng.choice(["two-body", "two-body", "hcw", "ya"])
        argv = ["orbit", "propagate", "--state", "-100,0,0,0,0,0", "--times",
                rng.choice(ORBIT_TIMES), "--a", rng.choice(["7000", "6800", "42164", "1e6"]),
                "--model", model, "--json"]
        if model == "ya":
            argv += ["--e", rng.choice(["0", "0.1", "0.9"])]
        check = "orbit"
    elif kind == "fixed":
        argv = ["simulate", "--solver", "fixed", *FREE, "--trace", MB_1MMS_LONG, "--out",
                "sim.csv", "--json"]
        if rng.random() < 0.8:
            argv += ["--step", rng.choice(STEPS)]
        if rng.random() < 0.6:
            argv += ["--substeps", rng.choice(SUBSTEPS)]
        check = "fixed"
    else:
        argv = ["realtime", *FREE, "--json"]
        if rng.random() < 0.8:
            argv += ["--step", rng.choice(STEPS)]
        if rng.random() < 0.5:
            argv += ["--substeps", rng.choice(SUBSTEPS)]
        # 1e7 steps (the most, ~2 min of Python calls) is bounded but longer than a timeout
        argv += ["--steps", rng.choice(["1", "100", "1000", "100000", "1000000", "10000001",
                                        "100000000"])]
        check = "realtime"
    limits: dict[str, int] = {}
    if rng.random() < 0.75:
        limits["RLIMIT_AS"] = int(math.exp(rng.uniform(math.log(64 * MiB), math.log(4096 * MiB))))
    if rng.random() < 0.2:  # below 5 the interpreter's own start-up fails (site's .pth files)
        limits["RLIMIT_NOFILE"] = rng.choice([5, 6, 8, 12, 16, 32, 64, 256])
    if rng.random() < 0.2:
        limits["RLIMIT_FSIZE"] = rng.choice([0, 1, 1024, 64 * 1024, 1 * MiB, 16 * MiB])
    if rng.random() < 0.2:
        limits["RLIMIT_CPU"] = rng.choice([1, 2, 3, 5, 10, 30])
    return Run("limits", index, argv, limits, check=check)


# ============================================================================================
# the campaign family
# ============================================================================================
CAMPAIGN_TOML = """# configs/campaign_envelope.toml cut to 4 cases of 30 ms (fuzz_limits.py)
scenario = "{scenario}"
design = "grid"
seed = 7
duration = 0.03

[factors]
speed = [0.001, 0.003]
direction = [[1.0, 1.0, 1.0], [2.0, -1.0, 1.5]]
preload = [150.0]
"""

# (kind, weight): each draws its parameters from the run's rng in apply_edit
EDITS = [
    ("factor_cell", 6), ("status_cell", 2), ("trace_cell", 3), ("sha_cell", 3), ("wall_cell", 1),
    ("error_cell", 1), ("case_cell", 3), ("drop_row", 2), ("duplicate_row", 2),
    ("reorder_rows", 1), ("header", 2), ("extra_field", 1), ("truncate_manifest", 1),
    ("manifest_bytes", 1), ("crlf", 1), ("trace_number", 3), ("trace_row", 1),
    ("trace_swap", 2), ("trace_outside", 2), ("trace_symlink_out", 2), ("trace_delete", 1),
    ("sidecar", 2), ("sidecar_swap", 1), ("sidecar_delete", 1), ("manifest_symlink_out", 1),
    ("record_symlink_out", 1), ("json_nested", 2), ("json_key", 5), ("json_truncate", 1),
    ("json_huge", 1), ("stray_file", 1),
]  # fmt: skip
NESTED = 100_000


def campaign_run(index: int, rng: random.Random) -> Run:
    kinds, weights = zip(*EDITS, strict=True)
    n = 1 if rng.random() < 0.75 else 2
    edits = []
    while len(edits) < n:
        kind = rng.choices(kinds, weights)[0]
        seed = rng.randrange(1 << 30)
        edits.append((kind, seed))
    # a deleted trace whose row was dropped or marked failed is what an interrupted or failed
    # generate leaves: no reader can tell, so it is not drawn
    ks = {k for k, _ in edits}
    if "trace_delete" in ks and ks & {"drop_row", "status_cell"}:
        edits = edits[:1]
    r = rng.random()
    if r < 0.05:
        argv = ["calibrate", "--campaign", "DIR", "--train", rng.choice(["0.5", "case_000",
                "case_000,case_001"]), "--iterations", "1", "--particles", "2", "--no-polish",
                "--json"]  # fmt: skip
        check = "json"
    elif r < 0.09:
        argv = ["campaign", "generate", "CAMPAIGN", "--out", "DIR", "--workers", "1", "--json"]
        check = "json"
    else:
        argv = ["campaign", "validate", "DIR", "--json"]
        if rng.random() < 0.15:
            argv += ["--out", "report"]
        check = "campaign"
    return Run("campaign", index, argv, check=check, setup={"edits": edits})


def _manifest(folder: Path) -> list[list[str]]:
    import csv

    with (folder / "manifest.csv").open(newline="", encoding="utf-8") as fh:
        return list(csv.reader(fh))


def _write_manifest(folder: Path, table: list[list[str]], ending: str = "\n") -> None:
    (folder / "manifest.csv").write_text("".join(",".join(r) + ending for r in table))


CELLS = ["", " ", "fast", "nan", "inf", "1e400", "-1", "0", "1_0", "0x10", "\u00a00.001",
         "0.001 ", " 0.003", "1e-3", "0.0010", "0.002", "0.003", "1.0 1.0 1.0",
         "0.5773502691896258 0.5773502691896258 0.5773502691896258", "9" * 400, "é", '"0.001"',
         "ok", "failed", "case_000", "case_001.csv", "../x.csv", "/etc/passwd", "x" * 300]


def apply_edit(folder: Path, outside: Path, kind: str, seed: int) -> str:
    """Edit the campaign folder copy; return a description."""
    rng = random.Random(seed)
    table = _manifest(folder)
    head, rows = table[0], table[1:]
    i = rng.randrange(len(rows))
    col = {name: j for j, name in enumerate(head)}
    traces = sorted(folder.glob("case_*.csv"))
    trace = rng.choice(traces)
    if kind in ("factor_cell", "status_cell", "trace_cell", "sha_cell", "wall_cell",
                "error_cell", "case_cell"):
        name = {"factor_cell": rng.choice(head[1:col["status"]]), "status_cell": "status",
                "trace_cell": "trace", "sha_cell": "sha256", "wall_cell": "wall_s",
                "error_cell": "error", "case_cell": "case"}[kind]
        pool = CELLS + [r[col[name]] for r in rows]
        if name == "sha256":
            pool += ["0" * 64, rows[i][col[name]].upper(), rows[(i + 1) % len(rows)][col[name]],
                     rows[i][col[name]][:-1] + "0"]
        if name == "status":
            pool += ["ok", "failed", "OK"]
        value = rng.choice(pool)
        if "," in value:
            value = f'"{value}"'
        rows[i][col[name]] = value
        _write_manifest(folder, [head, *rows])
        return f"manifest row {i + 2} {name} = {value!r}"
    if kind == "drop_row":
        del rows[i]
        _write_manifest(folder, [head, *rows])
        return f"manifest row {i + 2} dropped"
    if kind == "duplicate_row":
        rows.insert(rng.randrange(len(rows) + 1), list(rows[i]))
        _write_manifest(folder, [head, *rows])
        return f"manifest row {i + 2} duplicated"
    if kind == "reorder_rows":
        rng.shuffle(rows)
        _write_manifest(folder, [head, *rows])
        return "manifest rows reordered"
    if kind == "header":
        j = rng.randrange(len(head))
        head[j] = rng.choice(["velocity", "", "case", "status", head[j].upper(), "speed"])
        _write_manifest(folder, [head, *rows])
        return f"manifest header field {j + 1} = {head[j]!r}"
    if kind == "extra_field":
        rows[i].append("x")
        _write_manifest(folder, [head, *rows])
        return f"manifest row {i + 2}: an extra field"
    if kind == "truncate_manifest":
        text = (folder / "manifest.csv").read_bytes()
        cut = rng.randrange(len(text))
        (folder / "manifest.csv").write_bytes(text[:cut])
        return f"manifest cut at byte {cut}"
    if kind == "manifest_bytes":
        blob = rng.choice([b"\x00\x01\x02", "case,status\n".encode("utf-16"), bytes(range(256)),
                           b""])
        (folder / "manifest.csv").write_bytes(blob)
        return f"manifest replaced by {len(blob)} bytes"
    if kind == "crlf":
        _write_manifest(folder, table, "\r\n")
        return "manifest with CRLF line ends"
    if kind == "trace_number":
        lines = trace.read_text().splitlines()
        k = rng.randrange(1, len(lines))
        cells = lines[k].split(",")
        j = rng.randrange(len(cells))
        cells[j] = rng.choice(["0", "1e-3", cells[j] + "1", "-" + cells[j], " " + cells[j]])
        lines[k] = ",".join(cells)
        trace.write_text("\n".join(lines) + "\n")
        return f"{trace.name} row {k + 1} field {j + 1} = {cells[j]!r}"
    if kind == "trace_row":
        with trace.open("a") as fh:
            fh.write(trace.read_text().splitlines()[-1] + "\n")
        return f"{trace.name}: last row repeated"
    if kind == "trace_swap":
        other = rng.choice([t for t in traces if t != trace])
        shutil.copy(other, trace)
        return f"{trace.name} replaced by {other.name}"
    if kind == "trace_outside":
        target = outside / trace.name
        row = [r[0] for r in rows].index(trace.stem)  # first: an edit applies whole or not
        shutil.move(trace, target)
        rows[row][col["trace"]] = str(target)
        _write_manifest(folder, [head, *rows])
        return f"{trace.name} moved outside, the manifest pointing at it"
    if kind == "trace_symlink_out":
        target = outside / trace.name
        shutil.move(trace, target)
        trace.symlink_to(target)
        return f"{trace.name} a symlink to a copy outside"
    if kind == "trace_delete":
        trace.unlink()
        return f"{trace.name} deleted"
    if kind == "sidecar":
        side = trace.with_name(trace.stem + ".meta.json")
        meta = json.loads(side.read_text())
        key = rng.choice(["rows", "campaign", "units", "derived", "notes", "window", "columns"])
        meta[key] = rng.choice([None, [], {}, "x", 5, 1e300, [1, 2], {"case": "case_999"},
                                {"t": "ms"}])
        side.write_text(json.dumps(meta))
        return f"{side.name}: {key} = {meta[key]!r}"
    if kind == "sidecar_swap":
        other = rng.choice([t for t in traces if t != trace])
        shutil.copy(other.with_name(other.stem + ".meta.json"),
                    trace.with_name(trace.stem + ".meta.json"))
        return f"{trace.stem}.meta.json replaced by {other.stem}'s"
    if kind == "sidecar_delete":
        trace.with_name(trace.stem + ".meta.json").unlink()
        return f"{trace.stem}.meta.json deleted"
    if kind in ("manifest_symlink_out", "record_symlink_out"):
        name = "manifest.csv" if kind == "manifest_symlink_out" else "campaign.json"
        target = outside / name
        shutil.move(folder / name, target)
        (folder / name).symlink_to(target)
        return f"{name} a symlink to a copy outside"
    record = folder / "campaign.json"
    if kind == "json_nested":
        depth = rng.choice([65, 1000, NESTED])
        text = record.read_text().rstrip()[:-1] + ', "deep": ' + "[" * depth + "]" * depth + "}"
        record.write_text(text)
        return f"campaign.json: a key nested {depth} deep"
    if kind == "json_truncate":
        text = record.read_bytes()
        cut = rng.randrange(len(text))
        record.write_bytes(text[:cut])
        return f"campaign.json cut at byte {cut}"
    if kind in ("json_huge", "json_key"):
        try:  # an earlier edit of this run may have left a record no parser reads
            data = json.loads(record.read_text())
        except (ValueError, RecursionError):
            return f"{kind} not applied: campaign.json is already unreadable"
    if kind == "json_huge":
        data["notes"] = "x" * rng.choice([1000, 20 * MiB])
        record.write_text(json.dumps(data))
        return f"campaign.json: notes of {len(data['notes'])} characters"
    if kind == "stray_file":
        (folder / rng.choice(["notes.txt", "case_009.csv", ".hidden"])).write_text("x\n")
        return "a stray file in the folder"
    # json_key: one key of the record set to another value
    paths = [("duration",), ("scenario",), ("scenario_sha256",), ("fingerprint",), ("design",),
             ("seed",), ("samples",), ("campaign",), ("generator",), ("factors",),
             ("factors", "speed"), ("cases",), ("cases", 0), ("cases", 0, "case"),
             ("cases", 0, "trace"), ("cases", 0, "factors"), ("cases", 0, "factors", "speed"),
             ("cases", 1, "factors", "direction"), ("cases", 0, "factors", "preload")]
    path = rng.choice(paths)
    value = rng.choice([None, 0, -1, 1e300, 1e-300, "", "x", [], {}, [1, 2, 3], True,
                        "case_001", 0.005, 0.003, [0.0, 0.0, 1.0], 150.0, 1000.0,
                        "/nonexistent/s.toml", "0" * 64, 10**30])
    node = data
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    record.write_text(json.dumps(data))
    return f"campaign.json {'.'.join(map(str, path))} = {value!r}"


# ============================================================================================
# running and judging
# ============================================================================================
@dataclass
class Context:
    """What every run needs: the base campaign, its unedited scores, the timeout."""

    root: Path
    campaign_toml: Path
    campaign: Path
    baseline: list | None
    timeout: float
    python: str


def _limit(limits: dict[str, int]):
    def apply() -> None:
        for name, soft in limits.items():
            which = getattr(resource, name)
            hard = soft + 1 if name == "RLIMIT_CPU" else soft
            resource.setrlimit(which, (soft, hard))

    return apply


def execute(ctx: Context, run: Run) -> tuple[str, str]:
    """(outcome, detail) of one run."""
    with tempfile.TemporaryDirectory(prefix="berth-fuzz-", dir=ctx.root) as tmp:
        work = Path(tmp)
        argv = list(run.argv)
        if run.family == "campaign":
            folder, outside = work / "camp", work / "outside"
            shutil.copytree(ctx.campaign, folder, symlinks=True)
            outside.mkdir()
            for kind, seed in run.setup["edits"]:
                try:
                    run.edits.append(apply_edit(folder, outside, kind, seed))
                except (OSError, ValueError, KeyError, IndexError, TypeError) as exc:
                    # an earlier edit left nothing for this one to edit (a binary manifest)
                    run.edits.append(f"{kind}: not applicable after the edit before "
                                     f"({type(exc).__name__})")
            argv = [str(folder) if a == "DIR" else str(ctx.campaign_toml) if a == "CAMPAIGN"
                    else a for a in argv]
        start = time.monotonic()
        proc = subprocess.Popen([ctx.python, "-m", "berthcli", *argv], cwd=work,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                preexec_fn=_limit(run.limits), start_new_session=True)
        try:
            out, err = proc.communicate(timeout=ctx.timeout)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            return "hang", f"no end after {ctx.timeout:g} s"
        finally:
            with contextlib.suppress(ProcessLookupError):  # leftovers (Dask workers)
                os.killpg(proc.pid, signal.SIGKILL)
        wall = time.monotonic() - start
        text = err.decode("utf-8", "replace")
        code = proc.returncode
        if code < 0:
            sig = -code
            asked = "RLIMIT_CPU" in run.limits and sig in (signal.SIGXCPU, signal.SIGKILL)
            asked |= "RLIMIT_FSIZE" in run.limits and sig == signal.SIGXFSZ
            name = signal.Signals(sig).name
            return ("limit stop" if asked else "crash"), f"{name} after {wall:.1f} s: {text[-300:]}"
        if "Traceback (most recent call last)" in text:
            return "traceback", text.strip().splitlines()[-1][:300]
        if code != 0:
            lines = [ln for ln in text.splitlines() if ln.strip()]
            clean = len(lines) == 1 and lines[0].startswith(("berth: error: ",
                                                              "berth: computation failed: "))
            return ("clean error" if clean else "unclear error"), " / ".join(lines)[:400]
        why = judge_success(ctx, run, work, out.decode("utf-8", "replace"))
        return ("accepted-wrong", why) if why else ("ok", "")


def judge_success(ctx: Context, run: Run, work: Path, out: str) -> str:
    """Why an exit 0 is wrong ("" when it is right)."""
    if run.check == "":
        return ""
    try:
        summary = json.loads(out)
    except ValueError:
        return f"stdout is not one JSON object: {out[:200]!r}"
    if run.check == "simulate":
        return "" if (work / "sim.csv").is_file() else "no sim.csv written"
    if run.check == "fixed":  # the communication steps must cover the run's span
        steps, step = summary.get("steps"), summary.get("step_s")
        span = summary.get("sim_s")
        if not (isinstance(steps, int) and steps >= 1 and step * steps >= span * (1 - 1e-9)):
            return f"integrated nothing: steps {steps} of {step} s over {span} s"
        return "" if (work / "sim.csv").is_file() else "no sim.csv written"
    if run.check == "realtime":
        want = int(run.argv[run.argv.index("--steps") + 1])
        if summary.get("steps") != want or not summary.get("simulated_s", 0) > 0:
            return f"timed {summary.get('steps')} steps, asked {want}"
        return ""
    if run.check == "orbit":
        times = run.argv[run.argv.index("--times") + 1].split(",")
        states = summary.get("states", [])
        ok = len(states) == len(times) and all(
            len(s) == 6 and all(isinstance(v, float | int) and math.isfinite(v) for v in s)
            for s in states)
        return "" if ok else f"{len(states)} states for {len(times)} times, or not finite"
    if run.check == "campaign":
        cases = _normalise(summary.get("cases"))
        if ctx.baseline is not None and cases != ctx.baseline:
            diff = [c["case"] for c, b in zip(cases or [], ctx.baseline, strict=False) if c != b]
            return f"scored other than the unedited campaign (cases {diff or 'listed'})"
    return ""


def _normalise(obj):
    """A summary without the folder it was read from (traces are named by their path)."""
    if isinstance(obj, dict):
        return {k: _normalise(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_normalise(v) for v in obj]
    if isinstance(obj, str) and obj.endswith(".csv"):
        return Path(obj).name
    return obj


def setup_campaign(root: Path, python: str, timeout: float) -> tuple[Path, Path, list]:
    """Generate the base campaign once and score it unedited."""
    toml = root / "campaign.toml"
    toml.write_text(CAMPAIGN_TOML.format(scenario=CONFIGS / "paper_3mms.toml"))
    folder = root / "base"
    subprocess.run([python, "-m", "berthcli", "campaign", "generate", str(toml), "--out",
                    str(folder), "--workers", "1"], check=True, capture_output=True,
                   timeout=10 * timeout)
    done = subprocess.run([python, "-m", "berthcli", "campaign", "validate", str(folder),
                           "--json"], check=True, capture_output=True, timeout=10 * timeout)
    return toml, folder, _normalise(json.loads(done.stdout)["cases"])


def warm_up(python: str, root: Path) -> None:
    """Load (or compile) every kernel the runs use once, without limits."""
    for argv in (["simulate", "--trace", MB_1MMS, "--out", "w.csv"],
                 ["calibrate", MB_1MMS, "--iterations", "1", "--particles", "2", "--no-polish"],
                 ["validate", "--solvers", "kernel", "--repeats", "1"],
                 ["simulate", "--solver", "fixed", *FREE, "--trace", MB_1MMS_LONG, "--out",
                  "w.csv"],
                 ["realtime", *FREE, "--steps", "10"]):
        subprocess.run([python, "-m", "berthcli", *argv], cwd=root, capture_output=True)


_CTX: Context | None = None


def _init(ctx: Context) -> None:
    global _CTX
    _CTX = ctx


def _one(args: tuple[str, int, int]) -> tuple[str, int, str, str, str]:
    family, seed, index = args
    assert _CTX is not None
    run = make_run(family, seed, index)
    outcome, detail = execute(_CTX, run)
    return family, index, outcome, detail, run.label()


def make_run(family: str, seed: int, index: int) -> Run:
    rng = random.Random(f"{family}:{seed}:{index}")
    return limits_run(index, rng) if family == "limits" else campaign_run(index, rng)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", choices=("limits", "campaign", "all"), default="all")
    ap.add_argument("--runs", type=int, default=50, help="runs per family (default 50)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=240.0,
                    help="s per run before it counts as a hang (default 240: a run at the "
                    "fixed-step work budget takes ~100 s)")
    ap.add_argument("--jobs", type=int, default=1, help="runs at a time")
    ap.add_argument("--only", type=int, help="run this index alone (replay)")
    ap.add_argument("--python", default=sys.executable,
                    help="interpreter that runs python -m berthcli (default: this one)")
    ap.add_argument("--json", action="store_true", help="print the counts as one JSON object")
    ap.add_argument("-v", "--verbose", action="store_true", help="every run's outcome on stderr")
    args = ap.parse_args()
    families = ["limits", "campaign"] if args.family == "all" else [args.family]
    root = Path(tempfile.mkdtemp(prefix="berth-fuzz-limits-"))
    try:
        warm_up(args.python, root)
        toml = folder = baseline = None
        if "campaign" in families:
            toml, folder, baseline = setup_campaign(root, args.python, args.timeout)
        ctx = Context(root, toml, folder, baseline, args.timeout, args.python)
        indices = [args.only] if args.only is not None else range(args.runs)
        work = [(f, args.seed, i) for f in families for i in indices]
        counts = {f: Counter() for f in families}
        examples: dict[str, dict[str, list[str]]] = {f: {} for f in families}
        start = time.monotonic()
        with ProcessPoolExecutor(args.jobs, initializer=_init, initargs=(ctx,)) as pool:
            for n, (family, _index, outcome, detail, label) in enumerate(
                    pool.map(_one, work), start=1):
                counts[family][outcome] += 1
                if args.verbose:
                    print(f"{family} {outcome}: {label} -> {detail[:200]}", file=sys.stderr)
                if outcome in FAILURES or args.only is not None:
                    examples[family].setdefault(outcome, [])
                    if len(examples[family][outcome]) < 10:
                        examples[family][outcome].append(f"{label} -> {detail}")
                if n % 50 == 0:
                    print(f"{n}/{len(work)} in {time.monotonic() - start:.0f} s: "
                          + "; ".join(f"{f} {dict(c)}" for f, c in counts.items()),
                          file=sys.stderr, flush=True)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    table = {f: {k: counts[f].get(k, 0) for k in OUTCOMES} | {"runs": sum(counts[f].values())}
             for f in families}
    if args.json:
        print(json.dumps({"seed": args.seed, "counts": table, "examples": examples}, indent=1))
        return
    print("| family | runs | " + " | ".join(OUTCOMES) + " |")
    print("| --- | ---: | " + " | ".join("---:" for _ in OUTCOMES) + " |")
    for f, row in table.items():
        print(f"| {f} | {row['runs']} | " + " | ".join(str(row[k]) for k in OUTCOMES) + " |")
    for f, by_kind in examples.items():
        for kind, items in by_kind.items():
            print(f"\n{f}, {kind}:")
            for item in items:
                print(f"  - {item}")


if __name__ == "__main__":
    main()
