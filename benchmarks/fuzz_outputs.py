"""Seeded hostile runs of the real ``berth`` command against its outputs (Hostile input II).

Families (``--family``): ``paths`` (outputs that alias inputs by spelling, ``./``, ``..``,
symlinks, hard links, sidecar names; devices, FIFOs, folders, read-only folders, dangling links,
existing non-berth files, symlinked report folders), ``concurrency`` (2-3 writers on one target
while a reader checks every CSV + sidecar pair it can read whole), ``signals`` (SIGINT to the
process group, SIGTERM or SIGKILL at a random moment, then the next run in the folder) and
``stdout`` (closed, /dev/full, a pipe closed before or while berth writes, a file, --out
/dev/stdout). Every run is a subprocess of ``python -m berthcli`` in a scratch folder holding
copies of reference_data/mb_1mms.csv and its sidecar and a user's file; run ``i`` draws from
``random.Random(f"{seed}:{family}:{i}")``, so a run is replayed by its number.

Each run is classified:

- ``ok``: exit 0 and the outputs are right; ``interrupted``: a signal we sent was handled (130
  and ``berth: interrupted``, 143 and ``berth: terminated``) or SIGKILL ended it, and the old or
  the new complete output is there; ``clean error``: exit 1 or 2 with one line on stderr.
- bad: ``traceback`` (or an error of more than one line), ``hang`` (no exit within
  ``--timeout``), ``crash`` (death by a signal we did not send, or by SIGINT/SIGTERM unhandled),
  ``data loss`` (an input or a user's file changed or removed, or a torn CSV + sidecar pair read
  whole), ``accepted-wrong`` (exit 0 but the output is wrong or missing, or berth claimed success
  with its result undelivered), ``leftovers`` (temporaries left by a run that ended cleanly, or
  after the next run following a kill).

``--pythonpath DIR`` runs another checkout's code (e.g. a ``git archive`` of main) with this
interpreter. ``--json`` prints the counts as one JSON object instead of the tables.

    python benchmarks/fuzz_outputs.py --family all --runs 50 --seed 1
"""

from __future__ import annotations

import argparse
import concurrent.futures
import hashlib
import json
import os
import random
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MB = ROOT / "reference_data/mb_1mms.csv"
SCENARIO = ROOT / "configs/paper_1mms.toml"
MISSION = ROOT / "configs/mission_leo.toml"
GOOD = ("ok", "interrupted", "clean error")
BAD = ("traceback", "hang", "crash", "data loss", "accepted-wrong", "leftovers")
CLASSES = GOOD + BAD
FAMILIES = ("paths", "concurrency", "signals", "stdout")
SEVERITY = {c: i for i, c in enumerate(CLASSES)}

OPTS = {"timeout": 120.0, "env": dict(os.environ)}


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------
def berth(*args) -> list[str]:
    return [sys.executable, "-m", "berthcli", *map(str, args)]


def spawn(args, cwd, **kw) -> subprocess.Popen:
    return subprocess.Popen(berth(*args), cwd=cwd, env=OPTS["env"], start_new_session=True,
                            **kw)


def finish(proc: subprocess.Popen, timeout: float | None = None) -> tuple[int | None, str]:
    """(exit status or None on a hang, stderr)."""
    try:
        _, err = proc.communicate(timeout=timeout or OPTS["timeout"])
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        return None, ""
    return proc.returncode, (err or b"").decode("utf-8", "replace")


def run(args, cwd, stdout=subprocess.DEVNULL, **kw) -> tuple[int | None, str]:
    return finish(spawn(args, cwd, stdout=stdout, stderr=subprocess.PIPE, **kw))


def scratch(base: Path, name: str) -> Path:
    d = base / name
    d.mkdir(parents=True)
    shutil.copy(MB, d / "mb.csv")
    shutil.copy(MB.with_name("mb_1mms.meta.json"), d / "mb.meta.json")
    (d / "notes.txt").write_text("a user's notes\n")
    return d


def snapshot(folder: Path) -> dict[str, tuple]:
    """Every entry but berth's hidden ones: kind and content (a link's target)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        if any(part.startswith(".berth") or part.endswith(".berth-old")
               for part in Path(rel).parts):
            continue
        st = p.lstat()
        if stat.S_ISLNK(st.st_mode):
            out[rel] = ("link", os.readlink(p))
        elif stat.S_ISREG(st.st_mode):
            out[rel] = ("file", hashlib.sha256(p.read_bytes()).hexdigest())
        elif stat.S_ISDIR(st.st_mode):
            out[rel] = ("dir",)
        else:
            out[rel] = ("special", stat.S_IFMT(st.st_mode))
    return out


def leftovers(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")
                  if p.name.startswith(".berth-") and p.name != ".berth-manifest.json"
                  or p.name.endswith(".berth-old"))


def lost(before: dict, after: dict, allowed: set[str]) -> list[str]:
    """Entries of ``before`` (not ``allowed`` to change) that changed or vanished."""
    return [k for k, v in before.items() if k not in allowed and after.get(k) != v]


def one_line_error(err: str) -> bool:
    return len(err.strip().splitlines()) == 1 and "Traceback" not in err


def exit_class(code: int | None, err: str, sent: int | None = None) -> str:
    """The class a process's end gives, before its outputs are looked at."""
    if code is None:
        return "hang"
    if "Traceback" in err:
        return "traceback"
    if code < 0:
        return "interrupted" if sent == signal.SIGKILL and -code == sent else "crash"
    if sent in (signal.SIGINT, signal.SIGTERM) and code in (130, 143):
        want = (130, "berth: interrupted") if sent == signal.SIGINT else (
            143, "berth: terminated")
        return "interrupted" if (code, err.strip()) == want else "traceback"
    if code == 0:
        return "ok"
    if code in (1, 2):
        return "clean error" if one_line_error(err) else "traceback"
    return "crash"


def pair_state(csv: Path) -> tuple:
    state = []
    for p in (csv, csv.with_name(csv.stem + ".meta.json")):
        try:
            st = os.stat(p)
            state.append((st.st_ino, st.st_size, st.st_mtime_ns))
        except OSError:
            state.append(None)
    return tuple(state)


def pair_problem(csv: Path) -> str | None:
    """Why a CSV and its sidecar disagree, else None. As berth's reader (docs/formats.md): a
    pair that changed while read, or disagrees, is read again (a writer between its two
    renames), for 2 s; only a disagreement that lasts is one. A pair that keeps changing is not
    judged."""
    problem = None
    for _ in range(40):
        problem = _pair_problem_once(csv)
        if problem is None:
            return None
        time.sleep(0.05)
    return problem


def _pair_problem_once(csv: Path) -> str | None:
    meta = csv.with_name(csv.stem + ".meta.json")
    for _ in range(50):
        before = pair_state(csv)
        try:
            data = csv.read_bytes()
            side = json.loads(meta.read_bytes()) if meta.exists() else None
        except (OSError, ValueError):
            side = "unreadable"
            data = b""
        if pair_state(csv) != before:
            continue
        if side == "unreadable":
            return "sidecar unreadable"
        if side is None:
            return "no sidecar"
        rows = data.count(b"\n") - 1
        if side.get("rows") != rows:
            return f"sidecar rows {side.get('rows')} != {rows}"
        sha = side.get("csv_sha256")
        if sha is not None and sha != hashlib.sha256(data).hexdigest():
            return "csv_sha256 differs"
        lines = data.splitlines()
        window = side.get("window")
        if window and lines[1:] and float(lines[-1].split(b",")[0]) != window[1]:
            return "sidecar window is another run's"
        return None
    return None


def worst(*classes: str) -> str:
    return max(classes, key=SEVERITY.__getitem__)


# --------------------------------------------------------------------------------------------
# commands
# --------------------------------------------------------------------------------------------
WINDOWS = ("6.975:6.98", "6.975:6.99", "6.975:7.0")  # 51, 151, 251 rows


def import_args(out, rng) -> list:
    return ["import", "mb.csv", "--out", out, "--window", rng.choice(WINDOWS)]


def simulate_args(out, rng) -> list:
    return ["simulate", "--scenario", SCENARIO, "--trace", "mb.csv", "--t-end",
            rng.choice(("6.98", "6.99", "7.0")), "--out", out]


def validate_args(out) -> list:
    return ["validate", "mb.csv", "--scenario", SCENARIO, "--solvers", "kernel", "--repeats",
            "1", "--out", out]


def trace_args(out, rng) -> list:
    return (import_args if rng.random() < 0.5 else simulate_args)(out, rng)


# --------------------------------------------------------------------------------------------
# paths
# --------------------------------------------------------------------------------------------
def path_case(d: Path, rng: random.Random):
    """(argv, outputs allowed to change, expectation: "refuse" | "write" | "either", check of
    a written output)."""
    cases = ["same", "dot", "dotdot", "absolute", "noext", "txt", "sidecar", "symlink",
             "hardlink", "sidecar-link", "new", "link-new", "dangling", "folder", "below-file",
             "fifo-reader", "fifo-none", "null", "full", "readonly", "existing", "loop",
             "param-mission", "param-scenario", "param-notes", "param-ok", "report-link",
             "report-foreign", "report-user"]
    weights = [4] * 22 + [3, 3, 2, 2, 1, 1, 1]
    case = rng.choices(cases, weights)[0]
    if case.startswith("report"):
        return case, *report_case(d, case)
    if case.startswith("param"):
        return case, *param_case(d, case)
    check = trace_written
    expect = "refuse"
    out: str = {"same": "mb.csv", "dot": "./mb.csv", "dotdot": "sub/../mb.csv",
                "absolute": str(d / "mb.csv"), "noext": "mb", "txt": "mb.txt",
                "sidecar": "mb.meta.json"}.get(case, "out.csv")
    (d / "sub").mkdir()
    if case == "symlink":
        (d / "out.csv").symlink_to("mb.csv")
    elif case == "hardlink":
        os.link(d / "mb.csv", d / "out.csv")
    elif case == "sidecar-link":
        (d / "out.meta.json").symlink_to("mb.meta.json")
    elif case == "new":
        expect = "write"
    elif case == "link-new":
        (d / "out.csv").symlink_to("sub/new.csv")
        expect, check = "write", link_written
    elif case == "dangling":
        (d / "out.csv").symlink_to("nowhere/new.csv")
        expect, check = "either", link_kept
    elif case == "folder":
        out = "sub"
    elif case == "below-file":
        out = "notes.txt/out.csv"
    elif case == "loop":
        (d / "loop").symlink_to("loop")
        out = "loop/out.csv"
    elif case in ("fifo-reader", "fifo-none"):
        os.mkfifo(d / "out.csv")
        expect = "write" if case == "fifo-reader" else "refuse"
        check = stream_written
    elif case in ("null", "full"):
        os.mknod(d / "out.csv", stat.S_IFCHR | 0o666, os.makedev(1, 3 if case == "null" else 7))
        expect, check = ("write" if case == "null" else "refuse"), stream_written
    elif case == "readonly":
        out = "sub/out.csv"
        os.chmod(d / "sub", 0o555)
        expect = "either"  # root writes anyway
    elif case == "existing":
        (d / "out.csv").write_text("someone's table\n")
        expect = "write"  # named as the output: replaced, as cp would
    allowed = {out, str(Path(out).with_name(Path(out).stem + ".meta.json")), "sub/new.csv",
               "out.csv", "out.meta.json"} if expect != "refuse" else set()
    if case in ("fifo-reader", "null"):
        allowed = set()
    return case, trace_args(out, rng), allowed, expect, check


def param_case(d: Path, case: str):
    target = d / "p.toml"
    source = {"param-mission": MISSION, "param-scenario": SCENARIO,
              "param-ok": ROOT / "configs/calibrated_1mms.toml"}.get(case)
    if source is not None:
        shutil.copy(source, target)
    else:
        target.write_text("# my own notes\n[notes]\nwho = 'me'\n")
    ok = case == "param-ok"
    return (["fit-contact", "mb.csv", "--out", "p.toml"], {"p.toml"} if ok else set(),
            "write" if ok else "refuse", param_written)


def report_case(d: Path, case: str):
    if case == "report-link":
        (d / "real").mkdir()
        (d / "rep").symlink_to("real")
        return validate_args("rep"), {"real"}, "write", report_link_written
    if case == "report-foreign":
        (d / "rep").mkdir()
        (d / "rep" / "mine.txt").write_text("mine\n")
        return validate_args("rep"), set(), "refuse", None
    return validate_args("."), set(), "refuse", None


def trace_written(d: Path, out: str) -> str | None:
    return pair_problem(d / out)


def link_written(d: Path, out: str) -> str | None:
    if not (d / out).is_symlink():
        return "the link was replaced"
    return pair_problem(d / out)


def link_kept(d: Path, out: str) -> str | None:
    return None if (d / out).is_symlink() else "the link was replaced"


def stream_written(d: Path, out: str) -> str | None:
    mode = (d / out).lstat().st_mode
    if stat.S_ISREG(mode):
        return "the device or FIFO was replaced by a file"
    if (d / "out.meta.json").exists():
        return "a sidecar beside a device"
    return None


def param_written(d: Path, out: str) -> str | None:
    data = tomllib.loads((d / out).read_text())
    return None if "contact" in data and "arm" in data else "the merge lost a section"


def report_link_written(d: Path, out: str) -> str | None:
    if not (d / "rep").is_symlink():
        return "the link was replaced by a folder"
    return None if (d / "real" / "summary.json").is_file() else "no report where it points"


def fifo_reader(path: Path, stop: threading.Event, got: bytearray) -> threading.Thread:
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)

    def read():
        try:
            while True:
                try:
                    chunk = os.read(fd, 1 << 16)
                except BlockingIOError:
                    chunk = None
                if chunk:
                    got.extend(chunk)
                elif stop.is_set():
                    return
                else:
                    time.sleep(0.01)
        finally:
            os.close(fd)

    t = threading.Thread(target=read, daemon=True)
    t.start()
    return t


def run_paths(base: Path, i: int, rng: random.Random) -> tuple[str, str]:
    d = scratch(base, f"p{i}")
    case, args, allowed, expect, check = path_case(d, rng)
    out = str(args[args.index("--out") + 1])
    before = snapshot(d)
    stop, got, reader = threading.Event(), bytearray(), None
    if case == "fifo-reader":
        reader = fifo_reader(d / "out.csv", stop, got)
    code, err = run(args, d)
    stop.set()
    if reader is not None:
        reader.join()
    if (d / "sub").exists():
        os.chmod(d / "sub", 0o755)
    after = snapshot(d)
    cls = exit_class(code, err)
    detail = err.strip()[-200:]
    missing = lost(before, after, allowed | {out})
    if missing:
        return "data loss", f"{case}: {missing}"
    if cls in BAD:
        return cls, f"{case}: {detail}"
    if cls == "ok":
        if expect == "refuse":
            return "accepted-wrong", f"{case}: written, should be refused"
        problem = check(d, out) if check else None
        if case == "fifo-reader" and not got.startswith(b"t,chaser_x"):
            problem = "the FIFO's reader got no CSV"
        if problem:
            return "accepted-wrong", f"{case}: {problem}"
        new = set(after) - set(before) - allowed - {out}
        if new - {"out.meta.json", "sub/new.meta.json"} and not case.startswith("report"):
            return "accepted-wrong", f"{case}: stray files {sorted(new)}"
    elif expect == "write":
        return "accepted-wrong" if case != "readonly" else cls, f"{case}: refused: {detail}"
    if leftovers(d):
        return "leftovers", f"{case}: {leftovers(d)}"
    return cls, case


# --------------------------------------------------------------------------------------------
# concurrency
# --------------------------------------------------------------------------------------------
def run_concurrency(base: Path, i: int, rng: random.Random) -> tuple[str, str]:
    d = scratch(base, f"c{i}")
    report = rng.random() < 0.03
    writers = rng.choice((2, 2, 3))
    if report:
        assert run(validate_args("rep"), d)[0] == 0
        (d / "rep" / "mine.txt").write_text("a user's file\n")
        argvs = [validate_args("rep") for _ in range(writers)]
    else:
        argvs = [["import", "mb.csv", "--out", "out.csv", "--window", WINDOWS[k % 3]]
                 if rng.random() < 0.7 else simulate_args("out.csv", rng)
                 for k in range(writers)]
    before = snapshot(d)
    stop, torn = threading.Event(), []

    def reader():
        while not stop.is_set():
            if (d / "out.csv").exists():
                problem = pair_problem(d / "out.csv")
                if problem:
                    torn.append(problem)
            time.sleep(rng.uniform(0, 0.01))

    t = threading.Thread(target=reader, daemon=True)
    if not report:
        t.start()
    procs = []
    for argv in argvs:
        procs.append(spawn(argv, d, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE))
        time.sleep(rng.uniform(0, 0.3))
    ends = [finish(p) for p in procs]
    stop.set()
    if not report:
        t.join()
    classes = [exit_class(c, e) for c, e in ends]
    after = snapshot(d)
    allowed = {"out.csv", "out.meta.json", "rep"} | {k for k in after if k.startswith("rep/")}
    missing = lost(before, after, allowed)
    if report and (d / "rep" / "mine.txt").read_text() != "a user's file\n":
        missing.append("rep/mine.txt")
    if missing or torn:
        return "data loss", f"{missing or torn[:3]}"
    cls = worst(*classes)
    if cls in BAD:
        return cls, " | ".join(e.strip()[-150:] for _, e in ends)
    if not report and "ok" in classes and pair_problem(d / "out.csv"):
        return "data loss", f"final pair: {pair_problem(d / 'out.csv')}"
    if report and not (d / "rep" / "summary.json").is_file():
        return "accepted-wrong", "report missing"
    if leftovers(d):
        return "leftovers", f"{leftovers(d)}"
    return cls, f"{writers} writers" + (" of a report" if report else "")


# --------------------------------------------------------------------------------------------
# signals
# --------------------------------------------------------------------------------------------
def handles_sigterm(pid: int) -> bool:
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    line = next((x for x in text.splitlines() if x.startswith("SigCgt:")), "SigCgt: 0")
    return bool(int(line.split()[1], 16) & (1 << (signal.SIGTERM - 1)))


def signal_target(d: Path, rng: random.Random):
    """(argv, the output's files, a check of its state)."""
    kind = rng.choices(("import", "simulate", "calibrate", "validate"), (40, 35, 20, 5))[0]
    if kind == "validate":
        shutil.copytree(TEMPLATES["validate"], d / "rep", symlinks=True)
        (d / "rep" / "mine.txt").write_text("a user's file\n")
        return validate_args("rep"), ["rep"], report_state
    if kind == "calibrate":
        for name in ("cal.toml", "cal.history.csv", "cal.convergence.png"):
            shutil.copy(TEMPLATES["calibrate"] / name, d / name)
        argv = ["calibrate", "mb.csv", "--iterations", "3", "--particles", "4", "--no-polish",
                "--seed", str(rng.randrange(2, 1000)), "--out", "cal.toml"]
        return argv, ["cal.toml", "cal.history.csv", "cal.convergence.png"], calibration_state
    for name in ("out.csv", "out.meta.json"):
        shutil.copy(TEMPLATES["trace"] / name, d / name)
    argv = (import_args if kind == "import" else simulate_args)("out.csv", rng)
    return argv, ["out.csv", "out.meta.json"], lambda d: pair_problem(d / "out.csv")


def report_state(d: Path) -> str | None:
    rep = d / "rep"
    if not rep.is_dir():
        return "rep/ is gone"
    if (rep / "mine.txt").read_text() != "a user's file\n":
        return "the user's file in rep/ is gone"
    try:
        entries = json.loads((rep / ".berth-manifest.json").read_text())["entries"]
        json.loads((rep / "summary.json").read_text())
    except (OSError, ValueError, KeyError) as exc:
        return f"rep/ incomplete: {exc}"
    missing = [e for e in entries if not (rep / e).exists()]
    return f"rep/ lacks {missing}" if missing else None


def calibration_state(d: Path) -> str | None:
    record = tomllib.loads((d / "cal.toml").read_text())["calibration"]
    lines = (d / "cal.history.csv").read_text().splitlines()
    if float(lines[-1].split(",")[1]) != record["cost"]:
        return "the history is another run's than cal.toml"
    return None


def run_signals(base: Path, i: int, rng: random.Random) -> tuple[str, str]:
    d = scratch(base, f"s{i}")
    argv, files, state = signal_target(d, rng)
    sent = rng.choices((signal.SIGINT, signal.SIGTERM, signal.SIGKILL), (40, 40, 20))[0]
    before = snapshot(d)
    proc = spawn(argv, d, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    for _ in range(200):  # from the moment berth handles signals (main: ~1 s, then anyway)
        if handles_sigterm(proc.pid) or proc.poll() is not None:
            break
        time.sleep(0.005)
    time.sleep(rng.uniform(0, DURATION.get(argv[0], 2.0) * 1.2))
    delivered = proc.poll() is None
    if delivered:
        try:
            os.killpg(proc.pid, sent)
        except ProcessLookupError:
            delivered = False
    code, err = finish(proc)
    cls = exit_class(code, err, sent if delivered else None)
    if cls in BAD:
        return cls, f"{argv[0]} {signal.Signals(sent).name}: {code} {err.strip()[-200:]}"
    if cls == "interrupted" and sent != signal.SIGKILL and leftovers(d):
        return "leftovers", f"{argv[0]} {signal.Signals(sent).name}: own {leftovers(d)}"
    nxt, nerr = run(["import", "mb.csv", "--out", "next.csv"], d)
    if nxt != 0:
        return exit_class(nxt, nerr) if exit_class(nxt, nerr) in BAD else "accepted-wrong", \
            f"the next run: {nerr.strip()[-200:]}"
    after = snapshot(d)
    allowed = set(files) | {"next.csv", "next.meta.json"} | {k for k in after
                                                           if k.startswith("rep/")}
    missing = lost(before, after, allowed)
    problem = state(d)
    if missing or problem:
        return "data loss", f"{argv[0]} {signal.Signals(sent).name}: {missing or problem}"
    if leftovers(d):
        return "leftovers", f"{argv[0]} {signal.Signals(sent).name}: {leftovers(d)}"
    return cls, f"{argv[0]} {signal.Signals(sent).name}"


# --------------------------------------------------------------------------------------------
# stdout
# --------------------------------------------------------------------------------------------
def run_stdout(base: Path, i: int, rng: random.Random) -> tuple[str, str]:
    d = scratch(base, f"o{i}")
    kind = rng.choices(("simulate", "import", "orbit", "fit", "devstdout"), (25, 25, 20, 15, 15))[0]
    fault = rng.choice(("closed", "full", "pipe-before", "pipe-early", "file"))
    files = []
    if kind in ("simulate", "import"):
        make = simulate_args if kind == "simulate" else import_args
        argv = [*make("out.csv", rng), "--json"]
        files = ["out.csv", "out.meta.json"]
    elif kind == "orbit":
        argv = ["orbit", "propagate", "--a", "7000", "--state", "-100,0,0,0,0,0", "--times",
                ",".join(str(60 * k) for k in range(rng.randint(1, 400))), "--json"]
    elif kind == "fit":
        argv = ["fit-contact", "mb.csv"]
    else:
        argv = trace_args("/dev/stdout", rng)
    before = snapshot(d)
    kw: dict = {}
    got = bytearray()
    closer = None
    if fault == "closed":
        kw["preexec_fn"] = lambda: os.close(1)
        stdout = subprocess.DEVNULL
    elif fault == "full":
        stdout = open("/dev/full", "wb")  # noqa: SIM115
    elif fault == "file":
        stdout = open(d / "stdout.txt", "wb")  # noqa: SIM115
    else:
        r, w = os.pipe()
        stdout = w
        if fault == "pipe-before":
            os.close(r)
        else:
            keep = rng.randint(0, 4096)

            def early(r=r, keep=keep):
                while len(got) < keep:
                    chunk = os.read(r, keep - len(got))
                    if not chunk:
                        break
                    got.extend(chunk)
                os.close(r)

            closer = threading.Thread(target=early, daemon=True)
            closer.start()
    proc = spawn(argv, d, stdout=stdout, stderr=subprocess.PIPE, **kw)
    if stdout is subprocess.DEVNULL:
        pass
    elif isinstance(stdout, int):
        os.close(stdout)
    else:
        stdout.close()
    code, err = finish(proc)
    if closer is not None:
        closer.join(5)
    cls = exit_class(code, err)
    after = snapshot(d)
    missing = lost(before, after, set(files) | {"stdout.txt"})
    if missing:
        return "data loss", f"{kind} {fault}: {missing}"
    if cls in BAD:
        return cls, f"{kind} {fault}: {err.strip()[-200:]}"
    written = [f for f in files if (d / f).exists()]
    if cls == "clean error":
        if written:
            return "accepted-wrong", f"{kind} {fault}: failed, yet wrote {written}"
        if fault == "file" or "stdout" not in err:
            return "accepted-wrong", f"{kind} {fault}: {err.strip()[-200:]}"
    if cls == "ok":
        if fault in ("closed", "full", "pipe-before"):
            return "accepted-wrong", f"{kind} {fault}: exit 0, the result went nowhere"
        if files and pair_problem(d / "out.csv"):
            return "accepted-wrong", f"{kind} {fault}: {pair_problem(d / 'out.csv')}"
        if fault == "file":
            text = (d / "stdout.txt").read_bytes()
            if argv[-1] == "--json":
                try:
                    json.loads(text)
                except ValueError:
                    return "accepted-wrong", f"{kind}: stdout is not one JSON object"
            elif kind == "devstdout" and text.count(b"\n") < 50:
                return "accepted-wrong", "--out /dev/stdout: the CSV did not arrive"
    if leftovers(d):
        return "leftovers", f"{kind} {fault}: {leftovers(d)}"
    return cls, f"{kind} {fault}"


# --------------------------------------------------------------------------------------------
# driver
# --------------------------------------------------------------------------------------------
RUNNERS = {"paths": run_paths, "concurrency": run_concurrency, "signals": run_signals,
           "stdout": run_stdout}
TEMPLATES: dict[str, Path] = {}
DURATION: dict[str, float] = {}


def prepare(base: Path) -> None:
    """Old outputs the signal runs start from, and how long each command takes here."""
    rng = random.Random(0)
    for kind, argv in (
        ("trace", simulate_args("out.csv", rng)),
        ("calibrate", ["calibrate", "mb.csv", "--iterations", "3", "--particles", "4",
                       "--no-polish", "--seed", "1", "--out", "cal.toml"]),
        ("validate", validate_args("rep")),
    ):
        d = scratch(base, f"template-{kind}")
        start = time.perf_counter()
        code, err = run(argv, d)
        if code != 0:
            raise SystemExit(f"fuzz_outputs: the template run {argv} failed: {err}")
        DURATION[argv[0]] = time.perf_counter() - start
        TEMPLATES[kind] = d / "rep" if kind == "validate" else d
    d = scratch(base, "template-import")
    start = time.perf_counter()
    run(import_args("x.csv", rng), d)
    DURATION["import"] = time.perf_counter() - start


def one(family: str, base: Path, seed: int, i: int) -> tuple[str, str]:
    rng = random.Random(f"{seed}:{family}:{i}")
    try:
        return RUNNERS[family](base, i, rng)
    except Exception as exc:  # noqa: BLE001 - a harness fault is reported, not hidden
        return "accepted-wrong", f"harness: {type(exc).__name__}: {exc}"
    finally:
        shutil.rmtree(base / f"{family[0]}{i}", ignore_errors=True)


def table(family: str, counts: Counter, examples: dict) -> str:
    head = "| family | runs | " + " | ".join(CLASSES) + " |"
    rule = "| --- " * (len(CLASSES) + 2) + "|"
    row = f"| {family} | {sum(counts.values())} | " + " | ".join(
        str(counts.get(c, 0)) for c in CLASSES) + " |"
    lines = [head, rule, row]
    for cls in BAD:
        for i, what in examples.get(cls, [])[:3]:
            lines.append(f"\n- {cls}, run {i}: {what}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--family", choices=(*FAMILIES, "all"), default="all")
    ap.add_argument("--runs", type=int, default=50, help="runs per family (default 50)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2, help="runs at a time (default 2)")
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds before a hang")
    ap.add_argument("--pythonpath", help="run the berthcli found here (another checkout)")
    ap.add_argument("--json", action="store_true", help="counts as one JSON object")
    args = ap.parse_args()
    OPTS["timeout"] = args.timeout
    if args.pythonpath:
        OPTS["env"]["PYTHONPATH"] = str(Path(args.pythonpath).resolve())
    families = FAMILIES if args.family == "all" else (args.family,)
    base = Path(tempfile.mkdtemp(prefix="berth-fuzz-"))
    results = {}
    try:
        if "signals" in families:
            prepare(base)
        for family in families:
            counts: Counter = Counter()
            examples: dict[str, list] = {}
            with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
                futures = {pool.submit(one, family, base, args.seed, i): i
                           for i in range(args.runs)}
                for fut in concurrent.futures.as_completed(futures):
                    cls, what = fut.result()
                    counts[cls] += 1
                    if cls in BAD:
                        examples.setdefault(cls, []).append((futures[fut], what))
            results[family] = (counts, examples)
            if not args.json:
                print(f"\n### {family}\n\n{table(family, counts, examples)}", flush=True)
    finally:
        shutil.rmtree(base, ignore_errors=True)
    if args.json:
        print(json.dumps({f: {"counts": {c: counts.get(c, 0) for c in CLASSES},
                              "bad_examples": {k: v[:5] for k, v in ex.items()}}
                          for f, (counts, ex) in results.items()}, indent=1))
    bad = sum(counts.get(c, 0) for counts, _ in results.values() for c in BAD)
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
