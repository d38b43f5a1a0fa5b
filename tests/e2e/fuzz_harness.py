"""Hostile-input fuzzing of every berth reader (issue 14): cases, an isolated runner, an oracle.

A :class:`Case` is a set of files written into a fresh folder and one ``berth`` command line,
run through :func:`berthcli.cli.main` in a forked child (a timeout and a memory limit, so a hang
or a runaway allocation is an outcome, not a stuck test). The inputs are the bundled files
(reference_data/, configs/, configs/maps/) mutated: byte flips, truncation, deleted, duplicated
or shifted columns, extra trailing fields, decimal commas, other encodings, deep or huge JSON,
integers beyond the float range, wrong types, NaN/inf, ``1_000``, ...

The oracle: a run either succeeds with valid output, or exits 2 with exactly one line on stderr
that starts ``berth: error:`` and names the file, key or option (exit 1 with one
``berth: computation failed:`` line is allowed too: a valid input whose computation fails).
Success is checked against what the input says: a canonical trace is re-read by
:func:`model_trace`, an independent strict reader of the format documented in
:mod:`berthcli.io.traces`, and must give the same values bit for bit; a mutation known to make an
input malformed (an extra field on every row, a duplicated column, a wrong type, ...) must be
refused; imported samples whose source line was left alone must carry the source's values.

Outcomes: see :data:`OUTCOMES`. The tests (tests/e2e/test_fuzz.py) require every case to end in
:data:`ACCEPTED`; ``benchmarks/fuzz_counts.py`` counts the outcomes per reader.
"""

from __future__ import annotations

import io
import json
import math
import os
import pickle
import re
import resource
import select
import shutil
import signal
import sys
import tempfile
import time
import tomllib
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import strategies as st

REPO = Path(__file__).resolve().parents[2]
CONFIGS = REPO / "configs"
MAPS = CONFIGS / "maps"
REFERENCE = REPO / "reference_data"

OUTCOMES = ("ok", "clean error", "computation error", "unclear error", "traceback", "hang",
            "malformed accepted")  # fmt: skip
ACCEPTED = frozenset({"ok", "clean error", "computation error"})
DEFAULT_TIMEOUT = 60.0  # s per case before it counts as a hang (a normal case takes under 3 s)
MEMORY_HEADROOM = 3 << 30  # bytes of address space a case may add to the parent's

# Cases run in children forked from a process whose kernels already ran; numba's GNU OpenMP
# threading layer terminates a forked child that runs a parallel kernel ("fork() called from a
# process already using GNU OpenMP"), so the harness asks for a fork-safe layer. berth itself
# forks nothing after a parallel kernel ran.
os.environ.setdefault("NUMBA_THREADING_LAYER", "forksafe")
if "numba" in sys.modules:
    from numba.core import config as _numba_config

    _numba_config.THREADING_LAYER = os.environ["NUMBA_THREADING_LAYER"]

# the canonical trace format, written out here independently of berthcli.io.traces
CANONICAL = (
    "t", "chaser_x", "chaser_y", "chaser_z", "target_x", "target_y", "target_z", "ee_x", "ee_y",
    "ee_z", "chaser_vx", "chaser_vy", "chaser_vz", "target_vx", "target_vy", "target_vz",
    "ee_vx", "ee_vy", "ee_vz", "fn_sx", "fn_dx", "pen_sx", "pen_dx", "pen_rate_sx",
    "pen_rate_dx",
)  # fmt: skip
SI_UNITS = {"t": "s"} | {c: "m" for c in CANONICAL[1:10] + ("pen_sx", "pen_dx")}
SI_UNITS |= {c: "m/s" for c in CANONICAL[10:19] + ("pen_rate_sx", "pen_rate_dx")}
SI_UNITS |= {"fn_sx": "N", "fn_dx": "N"}
FLOAT_MAX = 1.7976931348623157e308
META_MAX_BYTES = 16 << 20
META_MAX_DEPTH = 64


# ============================================================================================
# running one case
# ============================================================================================
@dataclass
class Case:
    """Files to write (relative path -> bytes) and the command line to run among them.

    ``names``: strings of which an error message must hold at least one (the file, key or
    option at fault). ``must_refuse``: why the input is malformed, when it is known to be.
    ``check``: run in the child after a successful command; returns a reason when what was
    read or written is wrong (then the outcome is "malformed accepted").
    """

    reader: str
    argv: list[str]
    files: dict[str, bytes] = field(default_factory=dict)
    names: tuple[str, ...] = ()
    must_refuse: str | None = None
    check: Callable[[Path, str], str | None] | None = None
    label: str = ""

    def __repr__(self) -> str:  # what hypothesis prints for a failing example
        files = {k: f"{len(v)} bytes" for k, v in self.files.items()}
        return (f"Case({self.reader}: berth {' '.join(_short(a) for a in self.argv)}; "
                f"{self.label}; files {files}; must_refuse={self.must_refuse})")


def _short(text: str, n: int = 80) -> str:
    return text if len(text) <= n else text[:n] + f"...[{len(text)} chars]"


@dataclass
class Outcome:
    kind: str
    detail: str = ""
    code: Any = None
    err: str = ""
    seconds: float = 0.0

    def __str__(self) -> str:
        return f"{self.kind}: {self.detail}\n--- stderr (exit {self.code}) ---\n{self.err[-3000:]}"


def _vm_size() -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    return 0


def run_case(case: Case, timeout: float = DEFAULT_TIMEOUT) -> Outcome:
    """Run ``case`` in a forked child with a timeout and an address-space limit."""
    tmp = Path(tempfile.mkdtemp(prefix="berth-fuzz-"))
    limit = _vm_size() + MEMORY_HEADROOM
    start = time.monotonic()
    r, w = os.pipe()
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # child: never returns
        os.close(r)
        try:
            resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
            result = _child(case, tmp)
        except BaseException:  # noqa: B036 - the harness itself failed; report it
            result = Outcome("traceback", "harness: " + traceback.format_exc()[-2000:])
        data = pickle.dumps(result)
        view = memoryview(data)
        while view:
            n = os.write(w, view)
            view = view[n:]
        os._exit(0)
    os.close(w)
    chunks: list[bytes] = []
    deadline = start + timeout
    hung = False
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            hung = True
            break
        ready, _, _ = select.select([r], [], [], left)
        if ready:
            chunk = os.read(r, 1 << 16)
            if not chunk:
                break
            chunks.append(chunk)
    os.close(r)
    if hung:
        os.kill(pid, signal.SIGKILL)
    _, status = os.waitpid(pid, 0)
    shutil.rmtree(tmp, ignore_errors=True)
    seconds = time.monotonic() - start
    if hung:
        return Outcome("hang", f"no result after {timeout:g} s", seconds=seconds)
    try:
        outcome = pickle.loads(b"".join(chunks))
    except Exception:
        sig = os.WTERMSIG(status) if os.WIFSIGNALED(status) else None
        return Outcome("traceback", f"the child died (signal {sig}, status {status})",
                       seconds=seconds)
    outcome.seconds = seconds
    return outcome


def _child(case: Case, tmp: Path) -> Outcome:
    """In the forked child: write the files, run the command, classify."""
    os.chdir(tmp)
    for rel, data in case.files.items():
        p = tmp / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    out_f = open(tmp / ".stdout", "w+", encoding="utf-8", errors="replace")  # noqa: SIM115
    err_f = open(tmp / ".stderr", "w+", encoding="utf-8", errors="replace")  # noqa: SIM115
    os.dup2(out_f.fileno(), 1)
    os.dup2(err_f.fileno(), 2)
    sys.stdout, sys.stderr = out_f, err_f
    from berthcli.cli import main

    code: Any
    try:
        main(list(case.argv))
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException:  # noqa: B036 - what the user would see: a traceback
        traceback.print_exc(file=sys.stderr)
        code = "exception"
    sys.stdout.flush()
    sys.stderr.flush()
    out = (tmp / ".stdout").read_text(encoding="utf-8", errors="replace")
    err = (tmp / ".stderr").read_text(encoding="utf-8", errors="replace")
    return classify(case, code, out, err, tmp)


def classify(case: Case, code: Any, out: str, err: str, tmp: Path) -> Outcome:
    """The outcome of a finished run (see the module docstring)."""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if code == "exception" or "Traceback (most recent call last)" in err:
        last = lines[-1] if lines else ""
        return Outcome("traceback", last[:300], code, err)
    if code == 0:
        if case.must_refuse:
            return Outcome("malformed accepted", case.must_refuse, code, err)
        if case.check is not None:
            try:
                why = case.check(tmp, out)
            except Exception:
                why = "the check failed: " + traceback.format_exc()[-1500:]
            if why and why.startswith("TRACEBACK:"):
                return Outcome("traceback", why, code, err)
            if why:
                return Outcome("malformed accepted", why, code, err)
        return Outcome("ok", "", code, err)
    if code == 2:
        if len(lines) != 1 or not lines[0].startswith("berth: error:"):
            return Outcome("unclear error", f"{len(lines)} stderr lines", code, err)
        if case.names and not any(n in lines[0] for n in case.names):
            return Outcome("unclear error", f"names none of {case.names}", code, err)
        return Outcome("clean error", lines[0][:300], code, err)
    if code == 1 and len(lines) == 1 and lines[0].startswith("berth: computation failed:"):
        return Outcome("computation error", lines[0][:300], code, err)
    return Outcome("unclear error", f"exit {code}, {len(lines)} stderr lines", code, err)


# ============================================================================================
# independent model readers (the oracle for what a file says)
# ============================================================================================
_NUMBER = re.compile(r"[ \t]*[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?[ \t]*")


def model_trace(data: bytes) -> tuple[dict[str, np.ndarray] | None, list[str] | None, str]:
    """A strict reading of a canonical CSV: (columns, header, "") or (None, None, why not).

    UTF-8 (a BOM allowed); lines end in LF or CRLF; row 1 names the columns, each once, all
    canonical ones present; every later line (trailing empty lines aside) has as many
    comma-separated fields as the header, each a finite decimal number with optional spaces
    around it; at least 2 rows; t strictly increasing.
    """
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return None, None, "not UTF-8"
    if text.startswith("\ufeff"):
        text = text[1:]
    lines = text.split("\n")
    lines = [ln[:-1] if ln.endswith("\r") else ln for ln in lines]
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        return None, None, "empty"
    header = [h.strip(" \t") for h in lines[0].split(",")]
    if any(not h for h in header):
        return None, None, "empty column name"
    if len(set(header)) != len(header):
        return None, None, "duplicated column name"
    if any(c not in header for c in CANONICAL):
        return None, None, "canonical column missing"
    rows = lines[1:]
    if len(rows) < 2:
        return None, None, "fewer than 2 rows"
    table = np.empty((len(rows), len(header)))
    for i, line in enumerate(rows):
        cells = line.split(",")
        if len(cells) != len(header):
            return None, None, f"row {i + 2}: {len(cells)} fields, header {len(header)}"
        for j, cell in enumerate(cells):
            if not _NUMBER.fullmatch(cell):
                return None, None, f"row {i + 2} field {j + 1}: {cell!r} is not a number"
            v = float(cell)
            if not math.isfinite(v):
                return None, None, f"row {i + 2} field {j + 1}: not finite"
            table[i, j] = v
    cols = {c: table[:, header.index(c)] for c in CANONICAL}
    if not (np.diff(cols["t"]) > 0).all():
        return None, None, "t not strictly increasing"
    return cols, header, ""


def _json_depth(obj: Any) -> int:
    depth, stack = 0, [(obj, 1)]
    while stack:
        node, d = stack.pop()
        depth = max(depth, d)
        if isinstance(node, dict):
            stack.extend((v, d + 1) for v in node.values())
        elif isinstance(node, list):
            stack.extend((v, d + 1) for v in node)
    return depth


def model_meta(data: bytes, header: list[str] | None, rows: int | None) -> str:
    """Why a meta sidecar is not valid for the CSV it describes ("" when it is valid).

    A UTF-8 JSON object of at most 16 MiB, nested at most 64 deep, every number finite; the
    keys berth reads typed (generator, engine, engine_version: text; window: two numbers or
    null) and
    those that describe the CSV true to it (rows, columns; units SI for the canonical columns).
    """
    if len(data) > META_MAX_BYTES:
        return "too big"
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return "not UTF-8"
    if text.startswith("\ufeff"):
        text = text[1:]

    def bad_constant(name: str) -> Any:
        raise ValueError(name)

    def finite_float(s: str) -> float:
        v = float(s)
        if not math.isfinite(v):
            raise ValueError(s)
        return v

    try:
        meta = json.loads(text, parse_constant=bad_constant, parse_float=finite_float)
    except (ValueError, RecursionError):
        return "not valid JSON (or a non-finite number, or an integer too long)"
    if not isinstance(meta, dict):
        return "not an object"
    if _json_depth(meta) > META_MAX_DEPTH:
        return "too deep"
    for key in ("generator", "engine", "engine_version"):
        if key in meta and not isinstance(meta[key], str):
            return f"{key} not text"
    if meta.get("window") is not None:  # null: not windowed (berth import writes that)
        w = meta["window"]
        if not (isinstance(w, list) and len(w) == 2
                and all(isinstance(x, int | float) and not isinstance(x, bool) for x in w)
                and all(math.isfinite(float(x)) for x in w)):
            return "window not two numbers"
    if "rows" in meta:
        r = meta["rows"]
        if isinstance(r, bool) or not isinstance(r, int) or (rows is not None and r != rows):
            return "rows wrong"
    if "columns" in meta:
        c = meta["columns"]
        if not isinstance(c, list) or not all(isinstance(x, str) for x in c):
            return "columns not a list of names"
        if header is not None and c != header:
            return "columns differ from the header"
    if "units" in meta:
        u = meta["units"]
        if not isinstance(u, dict) or not all(isinstance(v, str) for v in u.values()):
            return "units not names"
        if any(k in SI_UNITS and v != SI_UNITS[k] for k, v in u.items()):
            return "units not SI"
    return ""


def check_written_trace(path: Path) -> str | None:
    """A trace a command wrote must be valid for the model reader and for berth itself."""
    if not path.is_file():
        return f"{path.name} was not written"
    cols, header, why = model_trace(path.read_bytes())
    if cols is None:
        return f"wrote {path.name}, which is not a valid canonical trace: {why}"
    meta = path.with_name(path.stem + ".meta.json")
    if meta.is_file():
        why = model_meta(meta.read_bytes(), header, len(cols["t"]))
        if why:
            return f"wrote {meta.name}, which is not valid: {why}"
    return None


def check_json_stdout(out: str) -> str | None:
    try:
        json.loads(out, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
    except ValueError as exc:
        return f"--json printed invalid JSON: {exc}"
    return None


def check_trace_read(path: Path) -> str | None:
    """berth's reader must give what the model reader reads, bit for bit, or refuse."""
    from berthcli.errors import BerthError
    from berthcli.io.traces import meta_path, read_trace

    cols, header, why = model_trace(path.read_bytes())
    mp = meta_path(path)
    meta_why = ""
    if cols is not None and mp.is_file():
        meta_why = model_meta(mp.read_bytes(), header, len(cols["t"]))
    try:
        trace = read_trace(path)
    except BerthError:
        return None
    except Exception as exc:
        return f"TRACEBACK: read_trace raised {type(exc).__name__}: {_short(str(exc), 200)}"
    if cols is None:
        return f"read_trace accepted a malformed trace: {why}"
    if meta_why:
        return f"read_trace accepted a malformed meta sidecar: {meta_why}"
    for c in CANONICAL:
        if trace.data[c].tobytes() != cols[c].tobytes():
            i = int(np.argmax(trace.data[c] != cols[c]))
            return f"read_trace column {c} row {i + 2}: {trace.data[c][i]!r} != {cols[c][i]!r}"
    if not isinstance(trace.meta, dict):
        return f"read_trace gave a meta of type {type(trace.meta).__name__}"
    return None


# ============================================================================================
# text mutations (CSV-like files), tracking which lines still say what they said
# ============================================================================================
HOSTILE_CELLS = (
    "", " ", "nan", "NaN", "-nan", "inf", "-inf", "+inf", "Infinity", "1e400", "-1e400",
    "1e-400", "5e-324", "1.7976931348623157e308", "1_000", "1_0.5", "1,5", "0,001", "0x10",
    "1e", "e5", ".", "-", "+", "--1", "+-1", "1.0.0", "1e5e3", "١٢", "１", "1\u00a0", '"1.0"',
    "'1'", "True", "1 2", "\t1", "1;2", "9" * 400, "1d5", "1E+05", "+.5", "5.", "\x00",
    "\u2212" + "1",
)  # fmt: skip
_text = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=8)
_float_cell = st.floats(allow_nan=True, allow_infinity=True, width=64).map(repr)
_cell = st.one_of(st.sampled_from(HOSTILE_CELLS), _float_cell, _text)

ENCODINGS = ("utf-16", "utf-16-le", "utf-16-be", "utf-32", "latin-1", "utf-8-sig", "cp1252")


@dataclass
class TextFile:
    """A delimited text file as lines; ``origin[i]`` is the data row line i still states
    unchanged under its header (None: header, preamble, inserted or altered)."""

    lines: list[str]
    origin: list[int | None]
    delimiter: str
    header: int  # index of the header line
    units_rows: int = 0  # lines between the header and the data (a units row)
    flags: set[str] = field(default_factory=set)
    ending: str = "\n"
    encoding: str = "utf-8"
    bom: bool = False
    final_newline: bool = True
    byte_ops: list[tuple[int, int]] = field(default_factory=list)
    truncate: int | None = None

    def copy(self) -> TextFile:
        return TextFile(list(self.lines), list(self.origin), self.delimiter, self.header,
                        self.units_rows, set(self.flags), self.ending, self.encoding, self.bom,
                        self.final_newline, list(self.byte_ops), self.truncate)

    def encode(self) -> bytes:
        text = self.ending.join(self.lines) + (self.ending if self.final_newline else "")
        try:
            data = text.encode(self.encoding)
        except UnicodeEncodeError:
            data = text.encode(self.encoding, errors="replace")
            self.flags.add("unencodable")
        if self.bom:
            data = b"\xef\xbb\xbf" + data
        for pos, byte in self.byte_ops:
            if data:
                i = pos % len(data)
                data = data[:i] + bytes([byte]) + data[i + 1:]
        if self.truncate is not None:
            data = data[: self.truncate % (len(data) + 1)]
        return data


def _split(line: str, d: str) -> list[str]:
    return line.split() if d == "whitespace" else line.split(d)


def _join(cells: list[str], d: str) -> str:
    return (" " if d == "whitespace" else d).join(cells)


_line_op = st.one_of(
    st.tuples(st.just("cell"), st.integers(0, 10**6), st.integers(0, 60), _cell),
    st.tuples(st.just("chars"), st.integers(0, 10**6), st.integers(0, 10**4), _text),
    st.tuples(st.just("flip"), st.integers(0, 10**6), st.integers(0, 10**4),
              st.integers(0, 255)),
    st.tuples(st.just("delete_line"), st.integers(0, 10**6)),
    st.tuples(st.just("duplicate_line"), st.integers(0, 10**6)),
    st.tuples(st.just("blank_line"), st.integers(0, 10**6)),
    st.tuples(st.just("swap_lines"), st.integers(0, 10**6), st.integers(0, 10**6)),
    st.tuples(st.just("truncate_lines"), st.integers(0, 10**6), st.integers(0, 10**4)),
    st.tuples(st.just("extra_field_all"), st.sampled_from(("0", "", "1.5", "x", " "))),
    st.tuples(st.just("extra_field_one"), st.integers(0, 10**6), st.sampled_from(("0", "x"))),
    st.tuples(st.just("delete_column"), st.integers(0, 60)),
    st.tuples(st.just("delete_header_name"), st.integers(0, 60)),
    st.tuples(st.just("delete_data_cell_all"), st.integers(0, 60)),
    st.tuples(st.just("duplicate_column"), st.integers(0, 60)),
    st.tuples(st.just("rename_header"), st.integers(0, 60), st.integers(0, 60)),
    st.tuples(st.just("swap_columns"), st.integers(0, 60), st.integers(0, 60)),
    st.tuples(st.just("swap_header_names"), st.integers(0, 60), st.integers(0, 60)),
    st.tuples(st.just("decimal_comma"), st.one_of(st.none(), st.integers(0, 10**6))),
    st.tuples(st.just("underscore"), st.integers(0, 10**6), st.integers(0, 60)),
    st.tuples(st.just("spaces"), st.integers(0, 10**6)),
    st.tuples(st.just("quote"), st.integers(0, 10**6)),
    st.tuples(st.just("ending"), st.sampled_from(("\r\n", "\r"))),
    st.tuples(st.just("encoding"), st.sampled_from(ENCODINGS)),
    st.tuples(st.just("bom")),
    st.tuples(st.just("no_final_newline")),
    st.tuples(st.just("trailing_blank"), st.integers(1, 3)),
    st.tuples(st.just("byte"), st.integers(0, 10**7), st.integers(0, 255)),
    st.tuples(st.just("truncate"), st.integers(0, 10**7)),
    st.tuples(st.just("wide_row"), st.integers(0, 10**6), st.sampled_from((100, 5000))),
    st.tuples(st.just("underscore_all"), st.integers(0, 60)),
    st.tuples(st.just("comment_line"), st.integers(0, 10**6)),
)


def apply_text_ops(f: TextFile, ops: list[tuple]) -> TextFile:
    """Apply mutations; ``flags`` records the ones that make the file malformed."""
    f = f.copy()
    d = f.delimiter
    for op in ops:
        kind = op[0]
        n = len(f.lines)
        data = list(range(f.header + 1 + f.units_rows, n))
        if kind == "cell" and n:
            i = op[1] % n
            cells = _split(f.lines[i], d)
            if cells:
                j = op[2] % len(cells)
                cells[j] = op[3]
                f.lines[i] = _join(cells, d)
                f.origin[i] = None
                if i == f.header:
                    f.flags.add("header_changed")
        elif kind in ("chars", "flip") and n:
            i = op[1] % n
            line = f.lines[i]
            k = op[2] % (len(line) + 1)
            if kind == "chars":
                f.lines[i] = line[:k] + op[3] + line[k:]
            else:
                f.lines[i] = line[:k] + chr(op[3]) + line[k + 1:]
            f.origin[i] = None
            if i == f.header:
                f.flags.add("header_changed")
        elif kind == "delete_line" and n:
            i = op[1] % n
            del f.lines[i], f.origin[i]
            if i == f.header:
                f.flags.add("header_deleted")
                f.header = min(f.header, max(len(f.lines) - 1, 0))
            elif i < f.header:
                f.header -= 1
        elif kind == "duplicate_line" and n:
            i = op[1] % n
            f.lines.insert(i, f.lines[i])
            f.origin.insert(i, f.origin[i])
            if i <= f.header:
                f.header += 1 if i < f.header else 0
                if i == f.header:
                    f.flags.add("header_duplicated")
        elif kind in ("blank_line", "comment_line") and n:
            i = op[1] % (n + 1)
            f.lines.insert(i, "" if kind == "blank_line" else "# a comment")
            f.origin.insert(i, None)
            if i <= f.header:
                f.header += 1
            f.flags.add("blank_line" if kind == "blank_line" else "comment_line")
        elif kind == "swap_lines" and n:
            i, j = op[1] % n, op[2] % n
            f.lines[i], f.lines[j] = f.lines[j], f.lines[i]
            f.origin[i], f.origin[j] = f.origin[j], f.origin[i]
            if f.header in (i, j) and i != j:
                f.flags.add("header_moved")
                f.header = j if f.header == i else i
        elif kind == "truncate_lines" and n:
            i = op[1] % n
            k = op[2] % (len(f.lines[i]) + 1)
            if k < len(f.lines[i]):
                f.lines[i] = f.lines[i][:k]
                f.origin[i] = None
            del f.lines[i + 1:], f.origin[i + 1:]
            f.final_newline = False
            if i <= f.header:
                f.flags.add("header_cut")
        elif kind == "extra_field_all" and data:
            for i in data:
                f.lines[i] += (" " if d == "whitespace" else d) + op[1]
            if op[1].strip():
                f.flags.add("extra_field")
            else:
                f.flags.add("empty_extra_field")
        elif kind == "extra_field_one" and data:
            i = data[op[1] % len(data)]
            f.lines[i] += (" " if d == "whitespace" else d) + op[2]
            f.flags.add("extra_field")
            f.origin[i] = None
        elif kind in ("delete_column", "delete_header_name", "duplicate_column",
                      "delete_data_cell_all", "underscore_all") and n > f.header:
            head = _split(f.lines[f.header], d)
            if not head:
                continue
            j = op[1] % len(head)
            name = head[j]
            units = list(range(f.header + 1, min(f.header + 1 + f.units_rows, n)))
            targets = ([f.header] + units if kind not in ("delete_data_cell_all",
                                                          "underscore_all") else []) \
                + ([] if kind == "delete_header_name" else data)
            for i in targets:
                cells = _split(f.lines[i], d)
                if j < len(cells):
                    if kind == "duplicate_column":
                        cells.insert(j + 1, cells[j])
                    elif kind == "underscore_all":
                        cells[j] = _underscore(cells[j])
                    else:
                        del cells[j]
                    f.lines[i] = _join(cells, d)
            if kind == "delete_column":
                f.flags.add(f"missing:{name.strip()}")
            elif kind == "duplicate_column":
                f.flags.add(f"duplicated:{name.strip()}")
            elif kind == "underscore_all":
                f.flags.add("underscore")
                for i in data:
                    f.origin[i] = None
            else:
                f.flags.add("shifted")
        elif kind == "rename_header" and n > f.header:
            head = _split(f.lines[f.header], d)
            if len(head) > 1:
                j, k = op[1] % len(head), op[2] % len(head)
                if j != k and head[j] != head[k]:
                    f.flags.add(f"duplicated:{head[k].strip()}")
                    f.flags.add(f"missing:{head[j].strip()}")
                    head[j] = head[k]
                    f.lines[f.header] = _join(head, d)
        elif kind in ("swap_columns", "swap_header_names") and n > f.header:
            head = _split(f.lines[f.header], d)
            if len(head) > 1:
                j, k = op[1] % len(head), op[2] % len(head)
                units = list(range(f.header + 1, min(f.header + 1 + f.units_rows, n)))
                rows = [f.header] + (units + data if kind == "swap_columns" else [])
                for i in rows:
                    cells = _split(f.lines[i], d)
                    if j < len(cells) and k < len(cells):
                        cells[j], cells[k] = cells[k], cells[j]
                        f.lines[i] = _join(cells, d)
                if kind == "swap_header_names" and j != k:
                    f.flags.add("relabelled")
                    for i in data:
                        f.origin[i] = None
        elif kind == "decimal_comma" and data:
            rows = data if op[1] is None else [data[op[1] % len(data)]]
            for i in rows:
                if "." in f.lines[i]:
                    f.lines[i] = f.lines[i].replace(".", ",")
                    f.origin[i] = None
                    f.flags.add("decimal_comma")
        elif kind == "underscore" and data:
            i = data[op[1] % len(data)]
            cells = _split(f.lines[i], d)
            if cells:
                j = op[2] % len(cells)
                new = _underscore(cells[j])
                if new != cells[j]:
                    cells[j] = new
                    f.lines[i] = _join(cells, d)
                    f.origin[i] = None
                    f.flags.add("underscore")
        elif kind == "spaces" and data:
            i = data[op[1] % len(data)]
            if d != "whitespace":
                f.lines[i] = _join([f" {c} " for c in _split(f.lines[i], d)], d)
                f.flags.add("spaces")
        elif kind == "quote" and data:
            i = data[op[1] % len(data)]
            f.lines[i] = _join([f'"{c}"' for c in _split(f.lines[i], d)], d)
            f.flags.add("quoted")
        elif kind == "ending":
            f.ending = op[1]
            if op[1] == "\r":
                f.flags.add("cr_only")
        elif kind == "encoding":
            f.encoding = op[1]
            f.flags.add(f"encoding:{op[1]}")
        elif kind == "bom":
            f.bom = True
        elif kind == "no_final_newline":
            f.final_newline = False
        elif kind == "trailing_blank":
            f.lines.extend([""] * op[1])
            f.origin.extend([None] * op[1])
        elif kind == "byte":
            f.byte_ops.append((op[1], op[2]))
            f.flags.add("bytes")
        elif kind == "truncate":
            f.truncate = op[1]
            f.flags.add("bytes")
        elif kind == "wide_row" and data:
            i = data[op[1] % len(data)]
            f.lines[i] += ((" " if d == "whitespace" else d) + "0") * op[2]
            f.origin[i] = None
            f.flags.add("extra_field")
    return f


def _underscore(cell: str) -> str:
    m = re.search(r"[0-9][0-9]", cell)
    return cell if m is None else cell[: m.start() + 1] + "_" + cell[m.start() + 1:]


def text_file(data: bytes, delimiter: str, header: int, first_data: int) -> TextFile:
    lines = data.decode("utf-8").split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    origin = [None if i < first_data else i - first_data for i in range(len(lines))]
    return TextFile(lines, origin, delimiter, header, first_data - header - 1)


# ============================================================================================
# JSON (meta sidecar) mutations
# ============================================================================================
def _deep(depth: int, kind: str) -> str:
    return ("[" * depth + "]" * depth) if kind == "list" else ('{"a":' * depth + "1" + "}" * depth)


HOSTILE_JSON = (
    "null", "true", "0", "-1", "1.5", '"text"', '""', "[]", "{}", "[1]", "[1, 2]", "[0, 1, 2]",
    '[0, "x"]', "[true, false]", "NaN", "Infinity", "-Infinity", "1e400", "-1e400", "[NaN, 1]",
    "1" + "0" * 400, "1" + "0" * 5000, '{"a": NaN}', _deep(100, "list"), _deep(5000, "list"),
    _deep(70, "obj"), '"\\ud800"', '[1e400, 1]', '"µm"', '["t"]',
)  # fmt: skip
META_KEYS = ("generator", "engine", "engine_version", "window", "rows", "columns", "units",
             "notes", "source", "checks", "zz_new")  # fmt: skip

_meta_op = st.one_of(
    st.tuples(st.just("doc"), st.sampled_from(HOSTILE_JSON)),
    st.tuples(st.just("set"), st.sampled_from(META_KEYS), st.sampled_from(HOSTILE_JSON)),
    st.tuples(st.just("delete"), st.sampled_from(META_KEYS)),
    st.tuples(st.just("rows_off"), st.sampled_from((-1, 1, 10**20))),
    st.tuples(st.just("units"), st.sampled_from(("t", "chaser_x", "fn_sx", "zz")),
              st.sampled_from(("ms", "mm", "kN", "", "s", "m"))),
    st.tuples(st.just("columns_shuffle"), st.integers(0, 100)),
    st.tuples(st.just("encoding"), st.sampled_from(ENCODINGS)),
    st.tuples(st.just("byte"), st.integers(0, 10**6), st.integers(0, 255)),
    st.tuples(st.just("truncate"), st.integers(0, 10**6)),
    st.tuples(st.just("binary"), st.binary(min_size=1, max_size=64)),
)


def mutate_meta(text: str, ops: list[tuple], huge: bool = False) -> bytes:
    """Mutate a meta sidecar's text; the result is judged by :func:`model_meta`."""
    meta = json.loads(text)
    raw: str | None = None  # a replacement document, as text
    encoding = "utf-8"
    byte_ops: list[tuple] = []
    pieces: dict[str, str] = {}
    for op in ops:
        kind = op[0]
        if kind == "doc":
            raw = op[1]
        elif kind == "set" and isinstance(meta, dict):
            pieces[op[1]] = op[2]
        elif kind == "delete" and isinstance(meta, dict):
            meta.pop(op[1], None)
            pieces.pop(op[1], None)
        elif kind == "rows_off" and isinstance(meta, dict) and isinstance(meta.get("rows"), int):
            meta["rows"] += op[1]
        elif kind == "units" and isinstance(meta, dict):
            units = meta.get("units")
            if isinstance(units, dict):
                units[op[1]] = op[2]
        elif kind == "columns_shuffle" and isinstance(meta, dict):
            cols = meta.get("columns")
            if isinstance(cols, list) and len(cols) > 1:
                k = op[1] % len(cols)
                cols.insert(0, cols.pop(k))
        elif kind == "encoding":
            encoding = op[1]
        else:
            byte_ops.append(op)
    if raw is None:
        body = json.dumps(meta, indent=1, sort_keys=True)
        if pieces:  # splice raw JSON values (NaN, huge integers, deep nesting) in
            placeholders = {k: f"__FUZZ_{i}__" for i, k in enumerate(pieces)}
            obj = dict(meta) if isinstance(meta, dict) else {}
            obj.update({k: v for k, v in placeholders.items()})
            body = json.dumps(obj, indent=1, sort_keys=True)
            for k, ph in placeholders.items():
                body = body.replace(f'"{ph}"', pieces[k])
        raw = body
    if huge:
        raw = raw.rstrip().rstrip("}") + ', "zz_huge": "' + "x" * (20 << 20) + '"}'
    data = raw.encode(encoding, errors="replace")
    for op in byte_ops:
        if op[0] == "byte" and data:
            i = op[1] % len(data)
            data = data[:i] + bytes([op[2]]) + data[i + 1:]
        elif op[0] == "truncate":
            data = data[: op[1] % (len(data) + 1)]
        elif op[0] == "binary":
            data = op[1]
    return data


# ============================================================================================
# TOML mutations
# ============================================================================================
TOML_NUMBERS = (
    "nan", "+nan", "-nan", "inf", "+inf", "-inf", "1e400", "-1e400", "1" + "0" * 400,
    "-" + "9" * 400, "1" + "0" * 5000, str(2**1024), "99999999999999999999", "0", "-0.0", "-1",
    "-1e-300", "5e-324", "1e-320", "1.7976931348623157e308", "1e308", "1e-30", "1e30", "1_000",
    "0x7fffffffffffffff", "0o777", "0b101", "123456789012345678", "2147483648", "4294967296",
    "1e6", "1e-9", "0.5", "3",
)  # fmt: skip
TOML_OTHERS = (
    '"text"', '""', '"1e5"', "true", "false", "[]", "[1.0]", "[1.0, 2.0, 3.0, 4.0]",
    '[1.0, "a", 3.0]', "[nan, 1.0, 2.0]", "[inf, 1.0, 2.0]", "[[1.0, 2.0, 3.0]]", "{}",
    "{ a = 1 }", "1979-05-27", "1979-05-27T07:32:00Z", "07:32:00", '"../x"', '"/dev/null"',
    '"/nonexistent/f.toml"', '"."', '"bundled"', '"kernel"', '"extended"', '"hold"',
    "[1e400, 0.0, 0.0]", "[" + "1" + "0" * 400 + ", 0.0, 0.0]", '["a.toml"]',
)  # fmt: skip
# finite values of extreme size: valid to the readers, but stiff enough (arm c = 1e12, a mass of
# 1e-9 kg) to hang the solvers, issue 14 item 4: only the long run draws them
TOML_EXTREME = ("1e308", "1.7976931348623157e308", "1e30", "1e-30", "99999999999999999999",
                "5e-324", "1e-320", "1e-9", "-1e-300")
_SCALES = (0.0, -1.0, 1e-3, 0.5, 0.999999, 1.000001, 2.0, 1e3)
_SCALES_EXTREME = (1e-300, 1e-9, 1e9, 1e300)


def toml_ops(extreme: bool) -> st.SearchStrategy[tuple]:
    """One mutation of a TOML file: set a value to a literal, scale a number, delete a key, add
    an unknown key, nest deeply, or damage the text."""
    numbers = [x for x in TOML_NUMBERS if extreme or x not in TOML_EXTREME]
    literal = st.one_of(
        st.sampled_from(numbers), st.sampled_from(TOML_OTHERS),
        st.floats(allow_nan=False, allow_infinity=False,
                  **({} if extreme else {"min_value": -1e6, "max_value": 1e6})).map(repr),
        st.integers(-(2**70), 2**70).map(str) if extreme else st.integers(-10**6, 10**6).map(str),
    )
    scale = st.tuples(st.just("scale"), st.integers(0, 10**6),
                      st.sampled_from(_SCALES + (_SCALES_EXTREME if extreme else ())))
    return st.one_of(
        st.tuples(st.just("set"), st.integers(0, 10**6), literal),
        st.tuples(st.just("set"), st.integers(0, 10**6), literal),
        scale, scale, scale,
        st.tuples(st.just("delete"), st.integers(0, 10**6)),
        st.tuples(st.just("add_key"), st.integers(0, 10**6),
                  st.sampled_from(("zz_unknown", "K_t", "mass", "k", "name")),
                  st.sampled_from(("1.0", '"x"', "[1, 2]"))),
        st.tuples(st.just("deep"), st.sampled_from((50, 1000, 5000))),
        st.tuples(st.just("text"), st.lists(st.one_of(
            st.tuples(st.just("byte"), st.integers(0, 10**6), st.integers(0, 255)),
            st.tuples(st.just("truncate"), st.integers(0, 10**6)),
            st.tuples(st.just("delete_line"), st.integers(0, 10**4)),
            st.tuples(st.just("duplicate_line"), st.integers(0, 10**4)),
            st.tuples(st.just("insert_line"), st.integers(0, 10**4),
                      st.sampled_from(("[x]", "x = ", "= 1", "[[masses]]", "k = 1", "\x00",
                                       "\ufeff"))),
            st.tuples(st.just("encoding"), st.sampled_from(ENCODINGS)),
        ), min_size=1, max_size=3)),
    )


def _category(v: Any) -> str:
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, int | float):
        return "number"
    if isinstance(v, str):
        return "str"
    if isinstance(v, list):
        return "list"
    if isinstance(v, dict):
        return "table"
    return "datetime"


def _leaves(node: Any, path: tuple = ()) -> list[tuple]:
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append(path + (k,))
            if isinstance(v, dict | list):
                out.extend(_leaves(v, path + (k,)))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append(path + (i,))
            if isinstance(v, dict | list):
                out.extend(_leaves(v, path + (i,)))
    return out


def _tables(node: Any, path: tuple = ()) -> list[tuple]:
    out = [path]
    for k, v in node.items():
        if isinstance(v, dict):
            out.extend(_tables(v, path + (k,)))
    return out


def _get(node: Any, path: tuple) -> Any:
    for p in path:
        node = node[p]
    return node


@dataclass(frozen=True)
class TomlRules:
    """What a reader makes of a TOML file: which tables refuse unknown keys and wrong types,
    and which keys take more than one type or a list of any length."""

    strict: Callable[[tuple], bool]
    polymorphic: frozenset[str] = frozenset()
    varlen: frozenset[str] = frozenset()


def mutate_toml(text: str, ops: list[tuple], rules: TomlRules) -> tuple[bytes, str | None]:
    """(new bytes, why it must be refused or None)."""
    import tomli_w

    data = tomllib.loads(text)
    musts: dict[str, str] = {}  # sentinel -> why the value placed there is malformed
    originals: dict[Any, Any] = {}  # sentinel -> the bundled value it replaced
    literals: dict[str, str] = {}
    text_ops: list[tuple] = []
    valued = False
    for op in ops:
        kind = op[0]
        if kind == "text":
            text_ops.extend(op[1])
            continue
        valued = True
        leaves = _leaves(data)
        sentinel = f"__FUZZ_{len(literals)}__"
        if kind == "set" and leaves:
            path = leaves[op[1] % len(leaves)]
            parent = _get(data, path[:-1])
            old = parent[path[-1]]
            if isinstance(old, str):
                old = originals.get(old, old)  # a value set before: what the file had there
            originals[sentinel] = old
            literals[sentinel] = op[2]
            parent[path[-1]] = sentinel
            try:
                new = tomllib.loads("x = " + op[2])["x"]
            except (tomllib.TOMLDecodeError, RecursionError, ValueError):
                new = None
            why = _set_must_refuse(path, old, new, rules)
            if why:
                musts[sentinel] = why
        elif kind == "scale" and leaves:
            numeric = [p for p in leaves if _category(_get(data, p)) == "number"]
            if numeric:
                path = numeric[op[1] % len(numeric)]
                parent = _get(data, path[:-1])
                value = float(parent[path[-1]]) * op[2]
                if math.isfinite(value):
                    parent[path[-1]] = value
        elif kind == "delete" and leaves:
            path = leaves[op[1] % len(leaves)]
            parent = _get(data, path[:-1])
            if isinstance(parent, dict):
                del parent[path[-1]]
            else:
                parent.pop(path[-1])
        elif kind == "add_key":
            tables = _tables(data)
            path = tables[op[1] % len(tables)]
            table = _get(data, path)
            if op[2] not in table:
                literals[sentinel] = op[3]
                table[op[2]] = sentinel
                if rules.strict(path):
                    musts[sentinel] = f"unknown key {op[2]} in [{'.'.join(map(str, path))}]"
        elif kind == "deep":
            literals[sentinel] = "[" * op[1] + "]" * op[1]
            data["zz_deep"] = sentinel
            if rules.strict(()):
                musts[sentinel] = "unknown key zz_deep"
    must = None
    if valued:
        out = tomli_w.dumps(data)
        for sentinel, literal in literals.items():
            if f'"{sentinel}"' in out and sentinel in musts:
                must = must or musts[sentinel]  # still in the file (not deleted or replaced)
            out = out.replace(f'"{sentinel}"', literal)
    else:
        out = text
    blob = out.encode("utf-8")
    for op in text_ops:
        if op[0] == "byte" and blob:
            i = op[1] % len(blob)
            blob = blob[:i] + bytes([op[2]]) + blob[i + 1:]
        elif op[0] == "truncate":
            blob = blob[: op[1] % (len(blob) + 1)]
        elif op[0] in ("delete_line", "duplicate_line", "insert_line"):
            lines = blob.split(b"\n")
            i = op[1] % len(lines)
            if op[0] == "delete_line":
                del lines[i]
            elif op[0] == "duplicate_line":
                lines.insert(i, lines[i])
            else:
                lines.insert(i, op[2].encode())
            blob = b"\n".join(lines)
        elif op[0] == "encoding":
            try:
                blob = blob.decode("utf-8").encode(op[1])
            except (UnicodeDecodeError, UnicodeEncodeError):
                pass
    return blob, must


def _set_must_refuse(path: tuple, old: Any, new: Any, rules: TomlRules) -> str | None:
    """Why replacing ``old`` by ``new`` at ``path`` makes the file malformed, if it does."""
    key = next((p for p in reversed(path) if isinstance(p, str)), "")
    table = tuple(p for p in path[:-1] if isinstance(p, str)) if isinstance(path[-1], int) \
        else path[:-1]
    if not rules.strict(table) or key in rules.polymorphic:
        return None
    if new is None:
        return None  # not a TOML value on its own (then the whole file is not TOML)
    cat_old, cat_new = _category(old), _category(new)
    if cat_old != cat_new:
        return f"{key}: a {cat_new} where a {cat_old} belongs"
    if cat_new == "number":
        if isinstance(new, float) and not math.isfinite(new):
            return f"{key}: {new} is not finite"
        if isinstance(new, int) and abs(new) > (2**63 if isinstance(old, int) else FLOAT_MAX):
            return f"{key}: an integer of {len(str(abs(new)))} digits"
    if cat_new == "list":
        if key not in rules.varlen and len(new) != len(old):
            return f"{key}: a list of {len(new)} where {len(old)} belong"
        for x in new:
            if old and _category(x) != _category(old[0]):
                return f"{key}: an element of the wrong type"
            if isinstance(x, float) and not math.isfinite(x):
                return f"{key}: an element is not finite"
            if isinstance(x, int) and not isinstance(x, bool) and abs(x) > FLOAT_MAX:
                return f"{key}: an element beyond the float range"
    return None


# ============================================================================================
# bases: the bundled files, paths made absolute so a copy elsewhere still finds its files
# ============================================================================================
def _absolutise(path: Path, keys: tuple[str, ...]) -> str:
    """The TOML text of ``path`` with the relative paths of ``keys`` made absolute."""
    text = path.read_text(encoding="utf-8")
    data = tomllib.loads(text)

    def values(node: Any) -> list[str]:
        out = []
        for k, v in node.items():
            if isinstance(v, dict):
                out.extend(values(v))
            elif k in keys:
                out.extend([v] if isinstance(v, str) else [x for x in v if isinstance(x, str)])
        return out

    for rel in sorted(set(values(data)), key=len, reverse=True):
        if rel == "bundled" or Path(rel).is_absolute():
            continue
        text = text.replace(f'"{rel}"', json.dumps(str((path.parent / rel).resolve())))
    return text


_PATH_KEYS = ("trace", "params", "params_extended", "scenario", "history", "mjcf")


def _base_texts(names: tuple[str, ...]) -> dict[str, str]:
    return {n: _absolutise(CONFIGS / n, _PATH_KEYS) for n in names}


SCENARIOS = ("paper_1mms.toml", "paper_3mms.toml")
PARAMS = ("calibrated_1mms.toml", "calibrated_3mms.toml", "calibrated_extended_1mms.toml",
          "lpm_recovery_params.toml")  # fmt: skip
MISSIONS = ("mission_leo.toml", "mission_llo.toml")
TRACES = ("mb_1mms.csv", "mb_3mms.csv", "lpm_recovery.csv")
MAP_FILES = ("simscape_mm_kN_ms.toml", "adams_tab.toml", "matlab_struct.toml",
             "matlab_matrix.toml")  # fmt: skip

SCENARIO_RULES = TomlRules(strict=lambda path: True,
                           varlen=frozenset({"params_extended"}))
PARAM_RULES = TomlRules(strict=lambda path: bool(path) and path[0] in ("arm", "contact",
                                                                        "extended"))
MISSION_RULES = TomlRules(strict=lambda path: True,
                          polymorphic=frozenset({"leg_times", "hold_times"}),
                          varlen=frozenset({"waypoints", "leg_times", "hold_times"}))
MAP_RULES = TomlRules(strict=lambda path: True, polymorphic=frozenset(CANONICAL))


class _Lazy:
    """Base data, built on first use (the harness module imports quickly)."""

    def __init__(self) -> None:
        self._cache: dict[str, Any] = {}

    def get(self, key: str, make: Callable[[], Any]) -> Any:
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]


BASE = _Lazy()


def scenario_texts() -> dict[str, str]:
    return BASE.get("scenarios", lambda: _base_texts(SCENARIOS))


def param_texts() -> dict[str, str]:
    return BASE.get("params", lambda: _base_texts(PARAMS))


def mission_texts() -> dict[str, str]:
    return BASE.get("missions", lambda: _base_texts(MISSIONS))


def trace_bytes(name: str) -> tuple[bytes, bytes]:
    return BASE.get(f"trace:{name}", lambda: ((REFERENCE / name).read_bytes(),
                                             (REFERENCE / name.replace(".csv", ".meta.json"))
                                             .read_bytes()))


def si_reference() -> dict[str, np.ndarray]:
    """The bundled 1 mm/s trace's columns (read by the model reader), the SI truth of the
    generated import sources."""

    def make() -> dict[str, np.ndarray]:
        cols, _, why = model_trace(trace_bytes("mb_1mms.csv")[0])
        assert cols is not None, why
        return cols

    return BASE.get("si", make)


# -- import sources in each map's dialect ------------------------------------------------------
@dataclass(frozen=True)
class Source:
    """A generated source file for a shipped map: the text (or .mat dict) and its layout."""

    map_name: str
    kind: str  # "text" | "mat"
    name: str  # file name
    data: bytes = b""  # text sources
    delimiter: str = ","
    header: int = 0
    first_data: int = 1
    columns: dict[str, str] = field(default_factory=dict)  # canonical -> source name
    units: dict[str, str] = field(default_factory=dict)  # canonical -> unit symbol
    derived: tuple[str, ...] = ()
    mat: dict[str, Any] = field(default_factory=dict)


def _fmt(x: float, decimal: str) -> str:
    return f"{x:.17g}".replace(".", decimal)


def sources() -> dict[str, Source]:
    return BASE.get("sources", _make_sources)


def _make_sources() -> dict[str, Source]:
    from berthcli.io import units as units_mod
    from berthcli.io.importer import load_map

    si = si_reference()
    out = {}
    for map_name in MAP_FILES + ("(canonical)",):
        spec = None if map_name == "(canonical)" else load_map(MAPS / map_name)
        columns, unit_of = {}, {}
        for c in CANONICAL:
            cs = spec.columns[c] if spec else None
            unit = (cs.unit if cs and cs.unit else units_mod.lookup(SI_UNITS[c]))
            columns[c] = cs.source if cs else c
            unit_of[c] = unit
        derived = ("pen_rate_sx", "pen_rate_dx") if map_name.startswith("simscape") else ()
        values = {c: unit_of[c].from_si(si[c] - (spec.time_offset if spec and c == "t" else 0))
                  for c in CANONICAL if c not in derived}
        if spec is not None and spec.format == "mat":
            if spec.mat_matrix:
                names = [columns[c] for c in values]
                mat = {"data": np.column_stack(list(values.values())),
                       "names": np.array(names, dtype=object)}
            else:
                mat = {"sim": nest({columns[c]: v for c, v in values.items()})}
            out[map_name] = Source(map_name, "mat", "run.mat", columns=columns,
                                   units={c: u.symbol for c, u in unit_of.items()},
                                   derived=derived, mat=mat)
            continue
        if map_name.startswith("simscape"):
            delim, dec, pre = ";", ",", ["Simscape Multibody export;berthing_1mms",
                                         "logged signals;R2024b"]
            units_row = None
        elif map_name.startswith("adams"):
            delim, dec, pre = "\t", ".", ["Adams View 2023.1\tSpreadsheet export",
                                          "Model:\t.berthing", "Result set:\tLast_Run", ""]
            words = {"s": "sec", "mm/s": "mm/sec", "N": "newton"}
            units_row = [words.get(unit_of[c].symbol, unit_of[c].symbol) for c in values]
        else:
            delim, dec, pre, units_row = ",", ".", [], None
        lines = pre + [delim.join(columns[c] for c in values)]
        if units_row:
            lines.append(delim.join(units_row))
        n = len(si["t"])
        for i in range(n):
            lines.append(delim.join(_fmt(values[c][i], dec) for c in values))
        header = len(pre)
        first = header + 1 + (1 if units_row else 0)
        out[map_name] = Source(map_name, "text", "run.csv" if delim != "\t" else "run.tab",
                               ("\n".join(lines) + "\n").encode(), delim, header, first,
                               columns, {c: u.symbol for c, u in unit_of.items()}, derived)
    return out


def nest(flat: dict[str, np.ndarray]) -> dict:
    """{"a.b": x} -> {"a": {"b": x}} for scipy.io.savemat structs."""
    root: dict = {}
    for name, value in flat.items():
        node = root
        *parents, leaf = name.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return root


def _savemat(mat: dict[str, Any]) -> bytes:
    import scipy.io

    buf = io.BytesIO()
    scipy.io.savemat(buf, mat)
    return buf.getvalue()


# ============================================================================================
# oracles for successful commands
# ============================================================================================
def trace_oracle(path: str, out_json: bool = False, written: str | None = None,
                 params_out: str | None = None) -> Callable[[Path, str], str | None]:
    """After a successful command on trace ``path``: berth read it as the model reader does,
    its --json is valid, what it wrote is valid."""

    def check(tmp: Path, out: str) -> str | None:
        why = check_trace_read(tmp / path)
        if why is None and out_json:
            why = check_json_stdout(out)
        if why is None and written is not None:
            why = check_written_trace(tmp / written)
        if why is None and params_out is not None:
            why = check_params_file(tmp / params_out)
        return why

    return check


def output_oracle(out_json: bool = False, written: str | None = None,
                  folder: tuple[str, ...] = (), params_out: str | None = None
                  ) -> Callable[[Path, str], str | None]:
    def check(tmp: Path, out: str) -> str | None:
        if out_json and (why := check_json_stdout(out)):
            return why
        if written is not None and (why := check_written_trace(tmp / written)):
            return why
        for rel in folder:
            if not (tmp / rel).is_file():
                return f"{rel} was not written"
        if params_out is not None and (why := check_params_file(tmp / params_out)):
            return why
        return None

    return check


def check_params_file(path: Path) -> str | None:
    """A parameter file a command wrote must be one that berth reads back, all finite."""
    from berthcli.errors import BerthError
    from berthcli.io.param_files import load_params

    if not path.is_file():
        return None  # not asked to write (e.g. --out was refused by a later check)
    try:
        pf = load_params(path)
    except BerthError as exc:
        return f"wrote {path.name}, which berth then refuses: {exc}"
    law = pf.contact
    if law is not None and not all(math.isfinite(getattr(law, k)) for k in
                                   ("k_sx", "c_sx", "k_dx", "c_dx", "alpha")):
        return f"wrote {path.name} with a non-finite contact law"
    return None


def import_oracle(src: Source, tf: TextFile | None, written: str, must_values: bool
                  ) -> Callable[[Path, str], str | None]:
    """After a successful import: the trace is valid, and every sample whose source line was
    left alone carries that line's values (converted to SI)."""

    def check(tmp: Path, out: str) -> str | None:
        why = check_written_trace(tmp / written)
        if why or not must_values or tf is None:
            return why
        cols, _, _ = model_trace((tmp / written).read_bytes())
        assert cols is not None
        si = si_reference()
        kept = {o for o in tf.origin if o is not None}
        t_index = {float(t): i for i, t in enumerate(si["t"])}
        hits = 0
        for row in range(len(cols["t"])):
            i = _nearest(t_index, si["t"], float(cols["t"][row]))
            if i is None or i not in kept:
                continue
            hits += 1
            for c in CANONICAL:
                if c in src.derived:
                    continue
                a, b = float(cols[c][row]), float(si[c][i])
                if not math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-300):
                    return (f"imported row {row + 2} (t = {a!r}), column {c}: {a!r}, but the "
                            f"source line says {b!r}")
        kept_rows = sum(1 for o in tf.origin if o is not None)
        if kept_rows and hits == 0 and len(cols["t"]) >= kept_rows:
            return "no imported sample matches an unchanged source line"
        return None

    return check


def _nearest(index: dict[float, int], ts: np.ndarray, t: float) -> int | None:
    if t in index:
        return index[t]
    j = int(np.searchsorted(ts, t))
    for k in (j - 1, j):
        if 0 <= k < ts.size and math.isclose(float(ts[k]), t, rel_tol=1e-13):
            return k
    return None


# ============================================================================================
# the cases of each reader
# ============================================================================================
def _trace_command(which: int, trace: str) -> tuple[list[str], Callable | None]:
    commands = [
        (["fit-contact", trace, "--json"], trace_oracle(trace, out_json=True)),
        (["fit-contact", trace, "--fit-alpha", "--out", "fit.toml"],
         trace_oracle(trace, params_out="fit.toml")),
        (["simulate", "--trace", trace, "--out", "sim.csv", "--json"],
         trace_oracle(trace, out_json=True, written="sim.csv")),
        (["import", trace, "--out", "imported.csv"],
         trace_oracle(trace, written="imported.csv")),
        (["validate", trace, "--solvers", "kernel", "--repeats", "1", "--json"],
         trace_oracle(trace, out_json=True)),
    ]
    return commands[which % len(commands)]


@st.composite
def trace_cases(draw: st.DrawFn, long: bool = False) -> Case:
    """A bundled trace with its CSV mutated (its meta kept, dropped or mutated too)."""
    name = draw(st.sampled_from(TRACES))
    csv, meta = trace_bytes(name)
    ops = draw(st.lists(_line_op, min_size=1, max_size=4))
    tf = apply_text_ops(text_file(csv, ",", 0, 1), ops)
    files = {"t.csv": tf.encode()}
    meta_choice = draw(st.sampled_from(("keep", "keep", "drop", "mutate")))
    if meta_choice == "keep":
        files["t.meta.json"] = meta
    elif meta_choice == "mutate":
        files["t.meta.json"] = mutate_meta(meta.decode(), draw(st.lists(_meta_op, min_size=1,
                                                                        max_size=2)))
    argv, check = _trace_command(draw(st.integers(0, 99)), "t.csv")
    return Case("traces", argv, files, names=("t.csv", "t.meta.json"), check=check,
                label=f"{name} ops {ops} meta {meta_choice}")


@st.composite
def meta_cases(draw: st.DrawFn, long: bool = False) -> Case:
    """A bundled trace, its meta sidecar mutated."""
    name = draw(st.sampled_from(TRACES))
    csv, meta = trace_bytes(name)
    ops = draw(st.lists(_meta_op, min_size=1, max_size=3))
    huge = long and draw(st.integers(0, 99)) == 0
    files = {"t.csv": csv, "t.meta.json": mutate_meta(meta.decode(), ops, huge=huge)}
    argv, check = _trace_command(draw(st.integers(0, 99)), "t.csv")
    return Case("metas", argv, files, names=("t.meta.json", "t.csv"), check=check,
                label=f"{name} meta ops {[_short(str(o), 60) for o in ops]} huge={huge}")


def _toml_case(draw: st.DrawFn, texts: dict[str, str], rules: TomlRules, long: bool
               ) -> tuple[str, bytes, str | None, list]:
    """A bundled TOML file (one of ``texts``) and the mutations drawn for it."""
    name = draw(st.sampled_from(sorted(texts)))
    ops = draw(st.lists(toml_ops(long), min_size=1, max_size=3))
    blob, must = mutate_toml(texts[name], ops, rules)
    return name, blob, must, ops


@st.composite
def scenario_cases(draw: st.DrawFn, long: bool = False) -> Case:
    """A bundled scenario, mutated, read by simulate, fit-contact or validate."""
    name, blob, must, ops = _toml_case(draw, scenario_texts(), SCENARIO_RULES, long)
    trace = str(REFERENCE / ("mb_1mms.csv" if "1mms" in name else "mb_3mms.csv"))
    commands = [
        (["simulate", "--scenario", "s.toml", "--out", "sim.csv", "--json"],
         output_oracle(True, "sim.csv")),
        (["fit-contact", trace, "--scenario", "s.toml", "--json"], output_oracle(True)),
        (["validate", "--scenario", "s.toml", "--solvers", "kernel", "--repeats", "1",
          "--json"], output_oracle(True)),
        (["simulate", "--scenario", "s.toml", "--trace", trace, "--out", "sim.csv"],
         output_oracle(False, "sim.csv")),
    ]
    argv, check = commands[draw(st.integers(0, 99)) % len(commands)]
    return Case("scenario", argv, {"s.toml": blob}, names=_toml_names("s.toml", blob),
                must_refuse=must, check=check, label=f"{name} ops {_ops_label(ops)}")


@st.composite
def params_cases(draw: st.DrawFn, long: bool = False) -> Case:
    """A shipped parameter file, mutated, read by simulate or validate."""
    name, blob, must, ops = _toml_case(draw, param_texts(), PARAM_RULES, long)
    scenario = str(CONFIGS / ("paper_3mms.toml" if "3mms" in name else "paper_1mms.toml"))
    commands = [
        (["simulate", "--scenario", scenario, "--params", "p.toml", "--out", "sim.csv",
          "--json"], output_oracle(True, "sim.csv")),
        (["validate", "--scenario", scenario, "--params", "p.toml", "--solvers", "kernel",
          "--repeats", "1", "--json"], output_oracle(True)),
    ]
    argv, check = commands[draw(st.integers(0, 99)) % len(commands)]
    return Case("params", argv, {"p.toml": blob}, names=_toml_names("p.toml", blob),
                must_refuse=must, check=check, label=f"{name} ops {_ops_label(ops)}")


@st.composite
def mission_cases(draw: st.DrawFn, long: bool = False) -> Case:
    """A bundled mission, mutated, run by ``berth mission``."""
    name, blob, must, ops = _toml_case(draw, mission_texts(), MISSION_RULES, long)
    argv = ["mission", "--scenario", "m.toml", "--out", "mission_out"]
    from_files = ("timeline.csv", "events.json", "summary.json")
    return Case("mission", argv, {"m.toml": blob}, names=_toml_names("m.toml", blob),
                must_refuse=must,
                check=output_oracle(folder=tuple(f"mission_out/{f}" for f in from_files)),
                label=f"{name} ops {_ops_label(ops)}")


def _toml_names(file: str, blob: bytes) -> tuple[str, ...]:
    """An error about a TOML file names it, or a file it refers to."""
    names = [file]
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError:
        return tuple(names)
    names += re.findall(r'"(/[^"\n]+)"', text)
    return tuple(names)


def _ops_label(ops: list) -> str:
    return _short(str(ops), 300)


_mat_op = st.one_of(
    st.tuples(st.just("value"), st.integers(0, 10**6), st.sampled_from((
        "nan", "inf", "short", "long", "matrix", "string", "complex", "int", "bool", "empty",
        "scalar", "3d", "huge", "object", "int8", "uint64"))),
    st.tuples(st.just("drop"), st.integers(0, 10**6)),
    st.tuples(st.just("byte"), st.integers(0, 10**6), st.integers(0, 255)),
    st.tuples(st.just("truncate"), st.integers(0, 10**6)),
    st.tuples(st.just("rename"), st.integers(0, 10**6)),
)


def _mat_values(mat: dict[str, Any]) -> list[tuple[tuple, np.ndarray]]:
    out = []

    def walk(node: dict, path: tuple) -> None:
        for k, v in node.items():
            if isinstance(v, dict):
                walk(v, path + (k,))
            else:
                out.append((path + (k,), v))

    walk(mat, ())
    return out


def mutate_mat(mat: dict[str, Any], ops: list[tuple]) -> tuple[bytes, str | None, bool]:
    """(file bytes, why it must be refused, whether values stay checkable)."""
    import copy

    mat = copy.deepcopy(mat)
    must: str | None = None
    checkable = True
    byte_ops = []
    for op in ops:
        leaves = _mat_values(mat)
        if op[0] in ("byte", "truncate"):
            byte_ops.append(op)
            checkable = False
            continue
        path, value = leaves[op[1] % len(leaves)]
        parent = mat
        for p in path[:-1]:
            parent = parent[p]
        key = path[-1]
        if op[0] == "drop":
            del parent[key]
            checkable = False
            continue
        if op[0] == "rename":
            parent[key + "_x"] = parent.pop(key)
            checkable = False
            continue
        v = np.asarray(value)
        kind = op[2]
        if key == "names":
            if kind in ("string", "short", "empty", "int", "nan"):
                parent[key] = {"string": "names", "short": v[:-1], "empty": np.array([]),
                               "int": np.arange(v.size), "nan": np.full(v.size, np.nan)}[kind]
                must = must or f"names: {kind}"
            continue
        if v.ndim == 0 or v.size == 0 or v.dtype.kind not in "iuf":
            continue  # already a scalar, empty or not numbers: leave it
        n = v.shape[0]
        if kind == "nan" and v.dtype.kind == "f":
            v = v.copy()
            v.flat[v.size // 2] = np.nan
            must = must or "a NaN sample"
        elif kind == "inf" and v.dtype.kind == "f":
            v = v.copy()
            v.flat[0] = np.inf
            must = must or "an inf sample"
        elif kind == "short":  # of a matrix: every column shorter, still a valid table
            v = v[: n // 2]
            must = must or ("a column shorter than the others" if v.ndim == 1 else None)
        elif kind == "long":
            v = np.concatenate([v, v[-1:]])
            must = must or ("a column longer than the others" if v.ndim == 1 else None)
            checkable = checkable and v.ndim == 1
        elif kind == "matrix" and v.ndim == 1:
            v = np.column_stack([v, v])
            must = must or "a matrix where a vector belongs"
        elif kind == "string":
            v = "text"
            must = must or "text where numbers belong"
        elif kind == "complex":
            v = v.astype(np.complex128) + 1j
            must = must or "complex numbers"
        elif kind == "int":
            v = np.round(v).astype(np.int64)
            checkable = False
        elif kind == "bool":
            v = v > np.median(v)
            must = must or "booleans where numbers belong"
        elif kind == "empty":
            v = np.array([], dtype=np.float64)
            must = must or "an empty column"
        elif kind == "scalar":
            v = np.float64(v.flat[0])
            must = must or "a scalar where a column belongs"
        elif kind == "3d":
            v = v.reshape((1,) + v.shape + (1,))
            checkable = False
        elif kind == "huge":
            v = np.full(v.shape, 1e308)
            checkable = False
        elif kind == "object":
            v = np.array([{"a": 1}] * 3, dtype=object)
            must = must or "a cell array where numbers belong"
        elif kind in ("int8", "uint64"):
            v = np.clip(np.round(v), -100, 100).astype(kind)
            checkable = False
        parent[key] = v
    data = _savemat(mat)
    for op in byte_ops:
        if op[0] == "byte":
            i = op[1] % len(data)
            data = data[:i] + bytes([op[2]]) + data[i + 1:]
        else:
            data = data[: op[1] % (len(data) + 1)]
    return data, must, checkable


IMPORT_MUST_REFUSE = ("extra_field", "shifted", "underscore", "duplicated:", "missing:",
                      "header_cut")


@st.composite
def map_cases(draw: st.DrawFn, long: bool = False) -> Case:
    """A shipped map and a source in its dialect (or a canonical source without a map), one
    of the two mutated, imported."""
    srcs = sources()
    map_name = draw(st.sampled_from(sorted(srcs)))
    src = srcs[map_name]
    target = draw(st.sampled_from(("source", "source", "map")))
    files: dict[str, bytes] = {}
    argv = ["import", src.name, "--out", "out.csv"]
    must: str | None = None
    tf: TextFile | None = None
    values_checkable = True
    label = f"{map_name}, {target} mutated"
    if map_name != "(canonical)":
        map_text = (MAPS / map_name).read_text(encoding="utf-8")
        if target == "map":
            ops = draw(st.lists(toml_ops(long), min_size=1, max_size=2))
            blob, must = mutate_toml(map_text, ops, MAP_RULES)
            files["map.toml"] = blob
            values_checkable = False
            label += f": map ops {_ops_label(ops)}"
        else:
            files["map.toml"] = map_text.encode()
        argv += ["--map", "map.toml"]
    else:
        target = "source"
    window = draw(st.sampled_from((None, None, "auto", "6.98:6.99")))
    if window == "auto":
        argv.append("--auto-window")
    elif window:
        argv += ["--window", window]
    if src.kind == "mat":
        if target == "source":
            ops = draw(st.lists(_mat_op, min_size=1, max_size=2))
            blob, must, values_checkable = mutate_mat(src.mat, ops)
            label += f": mat ops {ops}"
        else:
            blob = _savemat(src.mat)
        files[src.name] = blob
    else:
        base = text_file(src.data, src.delimiter, src.header, src.first_data)
        if target == "source":
            ops = draw(st.lists(_line_op, min_size=1, max_size=4))
            tf = apply_text_ops(base, ops)
            label += f": source ops {ops}"
            mapped = set(src.columns.values())
            optional = {src.columns[c] for c in ("pen_rate_sx", "pen_rate_dx")}
            for flag in sorted(tf.flags):
                name = flag.split(":", 1)[1] if ":" in flag else ""
                if flag.startswith("missing:") and (name not in mapped or name in optional
                                                    or f"duplicated:{name}" in tf.flags):
                    continue
                if flag.startswith("duplicated:") and name not in mapped:
                    continue
                if flag == "decimal_comma" and src.delimiter == ";":
                    continue
                if flag.startswith(IMPORT_MUST_REFUSE) or flag == "decimal_comma":
                    must = must or f"the source has {flag}"
            if {"header_moved", "header_deleted", "header_duplicated"} & tf.flags:
                must = None  # the flags were set where the header was then; it moved
            if "extra_field" in tf.flags and "shifted" in tf.flags:
                must, values_checkable = None, False  # a cell less and one more: as wide as
                # the header, the columns after the gap shifted, which no reader can see
            if {"bytes", "relabelled", "unencodable"} & tf.flags:
                values_checkable = False
            if any(f.startswith("encoding:utf-16") or f.startswith("encoding:utf-32")
                   for f in tf.flags):
                values_checkable = False
        else:
            tf = base
        files[src.name] = tf.encode()
    check = import_oracle(src, tf, "out.csv", values_checkable and window is None)
    return Case("maps", argv, files, names=(src.name, "map.toml", "--window", "--auto-window"),
                must_refuse=must, check=check, label=label)


# -- command-line option values ----------------------------------------------------------------
FLOATS_HOSTILE = (
    "nan", "NaN", "inf", "-inf", "+inf", "infinity", "1e400", "-1e400", "1e6", "1e9", "1e308",
    "1e-320", "5e-324", "0", "-0", "-1", "1_000", "0x10", "١", "１", " 1", "1 ", "", " ", "1e",
    "e5", "--1", "1,5", "1.5.2", "true", "1" + "0" * 400, "-" + "9" * 400, "0.001", "7.0",
)  # fmt: skip
INTS_HOSTILE = (
    "0", "-1", "1", "2", "1_0", "1e3", "1.5", "2147483648", "4294967296",
    "9223372036854775808", "1" + "0" * 30, "1" + "0" * 5000, "0x10", "", "nan", " 3", "٣",
    "100000000",
)  # fmt: skip
CHOICES_HOSTILE = ("", "KERNEL", "kernel ", "ode45,", "rk4", "none", "all", "é", "paper",
                   "extended", "a,b", ",", "ode23t,kernel", "kernel,kernel", "positions",
                   "variance", "group", "hcw", "ya", "two-body", "moon", "earth", "lvlh", "hill",
                   "x" * 300)  # fmt: skip
WINDOWS_HOSTILE = ("6.98:6.99", "7:6.98", "nan:7", "6.98:inf", "6.98", "::", "", "a:b",
                   "1_0:20", "6.98:6.99:7", "-inf:inf", "6.975:7.0", "0:1e400", " 6.98:6.99")
LISTS_HOSTILE = ("-100,0,0,0,0,0", "1,2,3", "nan,0,0,0,0,0", "inf,0,0,0,0,0", "", ",,,,,",
                 "1_0,0,0,0,0,0", "0,600,1200", "0", "-1", "1e400", "0,nan", "1e9", "5,1,3",
                 ",".join(["1"] * 100000))  # fmt: skip


def _float_ok(text: str) -> bool:
    """A finite number, ASCII spaces and tabs around it allowed (docs/formats.md, "Numbers")."""
    text = text.strip(" \t")
    return bool(re.fullmatch(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", text)) \
        and math.isfinite(float(text))


def _int_ok(text: str) -> bool:
    return bool(re.fullmatch(r"[+-]?[0-9]+", text.strip(" \t")))


# (command, base argv, {option: kind}); the base runs quickly and succeeds
CLI_TEMPLATES: tuple[tuple[str, list[str], dict[str, str]], ...] = (
    ("fit-contact", ["fit-contact", "TRACE", "--json"],
     {"--alpha": "float", "--scenario": "path"}),
    ("simulate", ["simulate", "--out", "sim.csv", "--json"],
     {"--t-end": "float", "--solver": "choice", "--trace": "path", "--params": "path",
      "--scenario": "path"}),
    ("simulate-trace", ["simulate", "--trace", "TRACE", "--out", "sim.csv", "--json"],
     {"--t-end": "float", "--solver": "choice"}),
    ("calibrate", ["calibrate", "TRACE", "--particles", "4", "--iterations", "2", "--no-polish",
                   "--json"],
     {"--particles": "int", "--iterations": "int", "--ftol": "float", "--stall": "int",
      "--seed": "int", "--normalise": "choice", "--channels": "choice", "--restarts": "int",
      "--model": "choice", "--window": "window", "--params": "path"}),
    ("validate", ["validate", "TRACE", "--solvers", "kernel", "--repeats", "1", "--json"],
     {"--solvers": "choice", "--repeats": "int", "--window": "window", "--holdout": "path",
      "--params": "path"}),
    ("import", ["import", "TRACE", "--out", "imp.csv"],
     {"--window": "window", "--map": "path"}),
    ("orbit", ["orbit", "propagate", "--state", "-100,0,0,0,0,0", "--t", "0,600", "--a", "7000",
               "--json"],
     {"--a": "float", "--e": "float", "--theta0": "float", "--mu": "float", "--model": "choice",
      "--body": "choice", "--frame": "choice", "--state": "list", "--t": "list"}),
    ("reference", ["reference", "generate", "--out", "ref", "--duration", "0.001"],
     {"--duration": "float", "--dt": "float", "--sample": "float"}),
    ("mission", ["mission", "--out", "mis"], {"--scenario": "path"}),
)
PATHS_HOSTILE = ("", ".", "/", "/dev/null", "/nonexistent/x.csv", "folder", "t.toml", "TRACE",
                 "bad name.csv", "ü.csv", "x" * 300, "folder/../TRACE", "empty.csv",
                 "binary.bin", "t.meta.json")  # fmt: skip


@st.composite
def cli_cases(draw: st.DrawFn, long: bool = False) -> Case:
    """One command with one or two option values replaced by hostile ones."""
    name, base, options = draw(st.sampled_from(CLI_TEMPLATES))
    trace_csv, trace_meta = trace_bytes("mb_1mms.csv")
    argv = [a if a != "TRACE" else "t.csv" for a in base]
    chosen = draw(st.lists(st.sampled_from(sorted(options)), min_size=1, max_size=2,
                           unique=True))
    must: str | None = None
    names = []
    for option in chosen:
        kind = options[option]
        value = draw(st.sampled_from({
            "float": FLOATS_HOSTILE, "int": INTS_HOSTILE, "choice": CHOICES_HOSTILE,
            "window": WINDOWS_HOSTILE, "list": LISTS_HOSTILE, "path": PATHS_HOSTILE,
        }[kind]))
        if kind == "float" and draw(st.booleans()):
            value = repr(draw(st.floats(allow_nan=True, allow_infinity=True)))
        value = value.replace("TRACE", "t.csv")
        if option in argv:
            argv[argv.index(option) + 1] = value
        else:
            argv += [option, value]
        names += [option, value] if value else [option]
        if kind == "float" and not _float_ok(value):
            must = must or f"{option} {value!r} is not a finite number"
        if kind == "int" and not _int_ok(value):
            must = must or f"{option} {value!r} is not an integer"
    files = {"t.csv": trace_csv, "t.meta.json": trace_meta, "t.toml": b"[arm]\nk = 1\n",
             "empty.csv": b"", "binary.bin": bytes(range(256)), "folder/.keep": b""}
    written = "sim.csv" if "sim.csv" in argv else ("imp.csv" if "imp.csv" in argv else None)
    check = output_oracle(out_json="--json" in argv, written=written)
    return Case("cli", argv, files, names=tuple(names), must_refuse=must, check=check,
                label=f"{name} {chosen}")


READERS: dict[str, Callable[..., st.SearchStrategy[Case]]] = {
    "traces": trace_cases,
    "metas": meta_cases,
    "scenario": scenario_cases,
    "params": params_cases,
    "maps": map_cases,
    "mission": mission_cases,
    "cli": cli_cases,
}


def warm_up() -> None:
    """Load the compiled kernels in this process once, so forked cases do not each pay it."""
    from berthcli.cli import main

    tmp = Path(tempfile.mkdtemp(prefix="berth-fuzz-warm-"))
    old = sys.stderr
    try:
        sys.stderr = io.StringIO()
        try:
            main(["simulate", "--out", str(tmp / "w.csv")])
        except SystemExit:
            pass
    finally:
        sys.stderr = old
        shutil.rmtree(tmp, ignore_errors=True)
