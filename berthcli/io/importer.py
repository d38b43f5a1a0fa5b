"""``berth import``: bring a multibody export onto the canonical SI trace (docs/formats.md).

Sources
    * text tables (CSV with any delimiter, decimal comma, a preamble before the header row,
      Adams-style tab exports with a units row under the column names);
    * MATLAB ``.mat`` files (v4 to v7; read with :func:`scipy.io.loadmat`): a struct of vectors
      (nested structs are reached with dotted names, ``sim.chaser.x``), top-level vectors, or a
      matrix whose columns are named by a names list (a cell array of strings).

Mapping file (``--map``, TOML, ``configs/maps/*.toml``; every key optional)::

    format = "auto"            # "csv" (any text table) | "mat" | "auto" (.mat extension / header)
    exporter = "..."           # free text, copied into the meta sidecar
    notes = "..."              # free text, copied into the meta sidecar
    time_offset = 0.0          # s, added to t after unit conversion

    [csv]
    delimiter = ";"            # one character, "\\t", or "whitespace" (runs of spaces/tabs)
    decimal = ","              # "." or ","
    header_row = 3             # 1-BASED line number of the column-name row (as an editor shows
                               # it, and as berth's error messages count rows)
    units_row = 4              # 1-based line number of a units row
    comment = "#"              # lines starting with this are skipped

    [mat]
    variable = "sim"           # struct (dotted path) the column names are relative to
    matrix = "data"            # a samples x channels matrix ...
    names = "names"            # ... and the cell array naming its columns

    [units]                    # default unit per dimension for the columns below
    time = "ms"
    length = "mm"
    velocity = "mm/s"
    force = "kN"

    [columns]                  # canonical column -> source column (and unit)
    t = "Time"
    chaser_x = { column = "Chaser X", unit = "mm" }

    [auto_window]              # for --auto-window; give at most one of the two
    force_floor = 5.0          # N, absolute
    relative_floor = 0.01      # fraction of the larger peak normal force (the default)

    [derive]                   # Savitzky-Golay differentiation of a missing pen_rate_*
    window = 11                # samples, odd; default: chosen from the data
    polyorder = 3              # default: chosen from the data

Rules
    * A canonical column not listed in ``[columns]`` is looked up under its own canonical name.
      ``pen_rate_sx`` / ``pen_rate_dx`` not listed and not in the source are derived from
      ``pen_*`` by Savitzky-Golay differentiation (scipy ``savgol_filter``, ``deriv=1``,
      ``mode="interp"``, ``delta`` = the time step), which needs a uniform time step: a step that
      differs from the median step by more than 0.1 % is refused (we do not resample: the trace
      stays the exporter's samples). The window and order are chosen from the data, per column:
      the pair of least estimated mean-square error of the derivative, estimated from the
      spectrum of ``pen_*`` and its white-noise floor (berthcli/fit/derivative.py). A fixed window
      is wrong for some data: the bundled MuJoCo traces carry a 2.5 kHz contact oscillation at
      4 samples a period, which the former fixed 11 samples / order 3 averaged away (R² of the
      derived rates against MuJoCo's own: -0.23 / -0.17 on mb_1mms, -0.22 / -0.17 on mb_3mms,
      the same on the 0.5 s traces); the chosen 7/5 or 9/7 give 0.983 to 0.995. The map's
      ``[derive]`` window and/or polyorder, when given, are used as given. The meta sidecar
      records, per derived column, the window, the order, who chose them, the measured noise of
      ``pen_*`` (m), the estimated rms error and rms of the rate (m/s) and its estimated R²
      against the true rate; an estimated R² below 0.9 (an rms error of a third of the rate's
      spread, which would bias a least-squares damping by about 10 %) is a warning naming these
      figures, as are a trace too short to measure its noise (< 16 samples) and a penetration
      that varies no more than its noise.
    * Units: a column's own ``unit`` wins, then ``[units]``, then the source's units row, then SI.
      A units row that contradicts the map is an error, as is a unit of the wrong dimension.
      Without ``--map`` the source must use the canonical names in SI units.
    * Text dialect: what the map does not say is detected. The header is the first line holding
      every mapped column name (tab, semicolon, comma, then whitespace are tried); the line after
      it is a units row when each mapped column's cell there is a known unit (``mm``, ``[mm]``,
      ``(mm)``, ``newton``, ...); the decimal mark is a comma when the delimiter is not a comma and
      a data cell holds a comma. Blank lines are skipped; extra source columns are ignored.
    * Error messages name the file and ``row R, column C``: for text sources R is the 1-based
      line number in the file, for ``.mat`` sources the 1-based sample number.
    * ``--auto-window`` starts at the first sample where either normal force exceeds the floor
      (default 1 % of the larger peak normal force) and keeps the rest of the trace. Windows are
      applied to the converted, offset time, after derivation and the checks below (so the
      derivative is computed with the samples on both sides of the window edge).

Physics checks (on the whole converted source; a unit slip leaves every number finite)
    * Each rate against the slope of its position: the nine body velocities and, when the source
      has them, ``pen_rate_*`` against ``pen_*``. Each position is fitted as a + ρ ∫rate dt by
      least squares (berthcli/fit/consistency.py); F = 1/ρ is how many times the rate is the slope.
      A pair is judged when the fit explains at least 90 % of the position's variance over at
      least 10 samples (a body at rest or a column rounded to a few digits does not resolve its
      motion and says nothing).
      F off by 3× or more (either way) is refused, exit 2, in one line naming the factor and the
      unit that would fit. When the pairs off share one factor F (within 30 %), the three
      explanations are the time unit, the positions' (and penetrations') unit or the rates'
      unit, and the map's declared units choose: the time only when positions and rates
      already share their length unit ("chaser_vx is 1000× the slope of chaser_x, and so is
      every rate (11 pairs, pooled 1000×): is t in ms? (t read as s, ...)"), else the group
      whose change by F brings the declared length units of positions, penetrations and rates
      closest together ("... are the positions (chaser_x to ee_z) in mm? (read as m, map
      [units] length; the rates as mm/s)"), both groups when the two do equally well. Body
      pairs off while the penetration pairs fit (or the reverse) rule the time out and point
      at the group that is off. Otherwise the first pair off names its two columns. F off by
      1.5× to 3×
      is a warning (no unit slip is that small: the units berth knows are 10× or more apart;
      a column mapped to the wrong signal could be). Measured on honest data, the four bundled
      traces as they are, written with 6 significant digits in mm / mm/s / kN / ms, or with
      seeded white noise of 1 % of each channel's spread: F within 0.12 % of 1 for the
      positions, 0.83 to 1.02 for the penetrations (the trapezoid rule on the 2.5 kHz
      oscillation); a 6-digit target_y or ee_y does not resolve its motion and is not judged.
    * The contact window: the normal forces above the ``[auto_window]`` floor for less than
      1 ms (and at least 3 samples) is a warning naming the time unit that would make it
      milliseconds (t in s read as ms, with velocities read in mm/ms, passes the rate check
      but turns the bundled 25 ms contact into 25 µs). A long contact is not judged: a 25 ms
      contact read as 25 s is still a physical berthing hold.
    * With ``--scenario`` (masses) and ``--params`` (a [contact] law), the balances of
      berthcli/io/physics.py, which every command runs where a trace meets a scenario: the total
      momentum under the scenario's masses (a drift over 10 % refused, over 1 % warned), the
      target's x momentum against the impulse of fn_sx − fn_dx (3× off refused naming the force
      unit that would fit, 1.5× warned), each clamp's force against k·δ + c·δ̇ (refused off by
      more than 3 standard errors and 1.5×, naming the penetration unit that would fit). A
      force or penetration unit slip leaves every rate check above intact; without a scenario
      the import says that it did not check them. ``meta["import_checks"]`` lists what ran.

Warnings are returned in the trace's ``meta["warnings"]`` (also written to the sidecar); the
command prints them as ``berth: warning: ...``.
"""

from __future__ import annotations

import csv
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from berthcli import __version__
from berthcli.errors import BerthError, is_file, require_file, show
from berthcli.io import units as units_mod
from berthcli.io.physics import Expected, check_balances
from berthcli.io.tomlcheck import Table, read_toml
from berthcli.io.traces import (
    COLUMNS,
    FORCE_COLUMNS,
    PEN_COLUMNS,
    PEN_RATE_COLUMNS,
    POSITION_COLUMNS,
    READ_CHUNK,
    UNITS,
    VELOCITY_COLUMNS,
    Trace,
    check_room,
    meta_path,
    read_meta,
    scan_rows,
    sha256_file,
)
from berthcli.io.units import Unit

if TYPE_CHECKING:
    from berthcli.fit.consistency import RateCheck
    from berthcli.fit.derivative import Smoothness

IMPORTER = "berth import"
WHITESPACE = "whitespace"
DELIMITER_GUESSES = ("\t", ";", ",", WHITESPACE)
HEADER_SEARCH_LINES = 1000  # a header is looked for in this many lines when not given
UNIFORM_STEP_TOL = 1e-3  # relative deviation from the median step still called uniform
DEFAULT_RELATIVE_FLOOR = 0.01
REFUSE_FACTOR = 3.0  # a rate this many times off the slope of its position: a unit slip, refused
WARN_FACTOR = 1.5  # off by this much (but less than REFUSE_FACTOR): warned
MIN_CONTACT_S = 1e-3  # a contact window shorter than this is warned about
RATE_PAIRS = tuple(zip(POSITION_COLUMNS + PEN_COLUMNS, VELOCITY_COLUMNS + PEN_RATE_COLUMNS,
                       strict=True))
_FORBIDDEN_DELIMITERS = set("0123456789.+-eE\"'\n\r")


# --------------------------------------------------------------------------------------------
# the mapping file
# --------------------------------------------------------------------------------------------
@dataclass
class ColumnSpec:
    """Where one canonical column comes from."""

    canonical: str
    source: str
    unit: Unit | None  # the map's unit (own or [units] default); None: units row, else SI
    unit_key: str | None  # the map key that gave the unit, for messages
    optional: bool = False  # an unlisted pen_rate: used when present, derived otherwise
    listed: bool = False  # named in the map's [columns]


@dataclass
class ImportMap:
    """A parsed mapping file (or the implicit canonical one used without ``--map``)."""

    path: Path | None
    columns: dict[str, ColumnSpec]
    format: str = "auto"
    delimiter: str | None = None
    decimal: str | None = None
    header_row: int | None = None
    units_row: int | None = None
    comment: str | None = None
    mat_variable: str | None = None
    mat_matrix: str | None = None
    mat_names: str | None = None
    time_offset: float = 0.0
    force_floor: float | None = None
    relative_floor: float = DEFAULT_RELATIVE_FLOOR
    sg_window: int | None = None  # [derive] window; None: chosen from the data
    sg_polyorder: int | None = None  # [derive] polyorder; None: chosen from the data
    exporter: str | None = None
    notes: str | None = None

    def mapped_by(self, canonical: str) -> str:
        """A phrase saying why ``canonical`` was looked for under its source name."""
        if self.path is None:
            return "without --map the source must use the canonical column names"
        if self.columns[canonical].listed:
            return f"mapped by {self.path}: [columns] {canonical}"
        return f"{canonical} is not in [columns] of {self.path}, so its own name is looked for"


def canonical_map() -> ImportMap:
    """The implicit map without ``--map``: canonical names, SI units (a canonical re-import)."""
    cols = {}
    for c in COLUMNS:
        unit = units_mod.lookup(UNITS[c])
        cols[c] = ColumnSpec(c, c, unit, None, optional=c in PEN_RATE_COLUMNS)
    return ImportMap(None, cols)


def _optional_int(table: Table, key: str, ge: int) -> int | None:
    return table.int(key, ge=ge) if table.has(key) else None


def load_map(path: Path | str) -> ImportMap:
    """Read and check a mapping TOML; every error names the file and the key at fault."""
    path = Path(path)
    root = Table(read_toml(path), path)
    spec = ImportMap(path, {})
    spec.format = root.str("format", "auto", choices=("auto", "csv", "mat"))
    spec.exporter = root.str("exporter", None)
    spec.notes = root.str("notes", None)
    spec.time_offset = root.float("time_offset", 0.0)

    t = root.table("csv", required=False)
    spec.delimiter = t.str("delimiter", None)
    if spec.delimiter is not None and spec.delimiter != WHITESPACE:
        if len(spec.delimiter) != 1 or spec.delimiter in _FORBIDDEN_DELIMITERS:
            raise t.fail(
                "delimiter",
                f'must be one character (not a digit, sign, point, quote or "e"), "\\t" or '
                f'"{WHITESPACE}"; got {spec.delimiter!r}',
            )
    spec.decimal = t.str("decimal", None, choices=(".", ","))
    if spec.decimal is not None and spec.decimal == spec.delimiter:
        raise t.fail("decimal", f"must differ from the delimiter {spec.delimiter!r}")
    spec.header_row = _optional_int(t, "header_row", 1)
    spec.units_row = _optional_int(t, "units_row", 1)
    if spec.units_row is not None and spec.units_row == spec.header_row:
        raise t.fail("units_row", "must differ from header_row")
    spec.comment = t.str("comment", None)
    if spec.comment is not None and not spec.comment.strip():
        raise t.fail("comment", "must be a non-blank string")
    t.done()

    t = root.table("mat", required=False)
    spec.mat_variable = t.str("variable", None)
    spec.mat_matrix = t.str("matrix", None)
    spec.mat_names = t.str("names", None)
    if (spec.mat_matrix is None) != (spec.mat_names is None):
        raise t.fail("matrix" if spec.mat_matrix is None else "names",
                     "matrix and names go together: give both or neither")
    t.done()

    defaults: dict[str, tuple[Unit, str]] = {}
    t = root.table("units", required=False)
    for dimension in units_mod.SI:
        text = t.str(dimension, None)
        if text is None:
            continue
        unit = units_mod.lookup(text)
        if unit is None:
            raise t.fail(dimension, f"unknown unit {text!r} (known {dimension} units: "
                                    f"{', '.join(units_mod.known(dimension))})")
        if unit.dimension != dimension:
            raise t.fail(dimension, f"{text!r} is a {unit.dimension} unit, not a {dimension} unit")
        defaults[dimension] = (unit, f"[units] {dimension}")
    t.done()

    cols = root.table("columns", required=False)
    for c in COLUMNS:
        dimension = units_mod.dimension_of(c)
        unit, unit_key = defaults.get(dimension, (None, None))
        if not cols.has(c):
            spec.columns[c] = ColumnSpec(c, c, unit, unit_key, optional=c in PEN_RATE_COLUMNS)
            continue
        value = cols.raw(c)
        if isinstance(value, str):
            source = value
        elif isinstance(value, dict):
            sub = cols.table(c)
            source = sub.str("column")
            text = sub.str("unit", None)
            sub.done()
            if text is not None:
                try:
                    unit = units_mod.check_dimension(text, c)
                except ValueError as exc:
                    raise sub.fail("unit", str(exc)) from None
                unit_key = f"[columns.{c}] unit"
        else:
            raise cols.fail(c, f'must be a source column name or {{ column = "...", unit = "..." }}'
                               f", got {show(value)}")
        if not source.strip():
            raise cols.fail(c, "the source column name is empty")
        spec.columns[c] = ColumnSpec(c, source.strip(), unit, unit_key, listed=True)
    cols.done()

    t = root.table("auto_window", required=False)
    spec.force_floor = t.float("force_floor", None, ge=0.0)
    relative = t.float("relative_floor", None, gt=0.0, lt=1.0)
    if spec.force_floor is not None and relative is not None:
        raise t.fail("relative_floor", "give force_floor or relative_floor, not both")
    spec.relative_floor = DEFAULT_RELATIVE_FLOOR if relative is None else relative
    t.done()

    # the differentiator's own range (berthcli.fit.derivative): windows up to 101 samples and
    # orders up to 7; order 248 over 249 samples was a scipy ValueError (NaN coefficients)
    from berthcli.fit.derivative import MAX_ORDER, MAX_WINDOW

    t = root.table("derive", required=False)
    spec.sg_window = t.int("window", ge=3, le=MAX_WINDOW) if t.has("window") else None
    if spec.sg_window is not None and spec.sg_window % 2 == 0:
        raise t.fail("window", f"must be odd, got {spec.sg_window}")
    spec.sg_polyorder = t.int("polyorder", ge=1, le=MAX_ORDER) if t.has("polyorder") else None
    if spec.sg_window is not None and spec.sg_polyorder is not None:
        if spec.sg_polyorder >= spec.sg_window:
            raise t.fail("polyorder", f"must be less than window ({spec.sg_window})")
    t.done()

    root.done()
    return spec


# --------------------------------------------------------------------------------------------
# reading a source into raw columns (source units)
# --------------------------------------------------------------------------------------------
@dataclass
class Raw:
    """Columns read from a source, still in source units, with row numbers for messages."""

    values: dict[str, np.ndarray]  # canonical -> values as written in the source
    names: dict[str, str]  # canonical -> source column name
    rows: np.ndarray  # row number of each sample, for messages
    file_units: dict[str, tuple[str, int]] = field(default_factory=dict)  # canonical -> (text, row)
    info: dict[str, Any] = field(default_factory=dict)  # format details, for the meta


def _col(name: str, canonical: str) -> str:
    return f"column {name!r}" + ("" if name == canonical else f" ({canonical})")


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


_SPACE_RUN = re.compile(r"[ \t]+")


def _split_plain(line: str, delimiter: str) -> list[str]:
    """A data line's fields; ``whitespace`` splits on runs of spaces and tabs only (the space a
    number may have around it, :mod:`berthcli.io.numtext`), so that another space character
    stays in its cell and is refused there instead of moving the fields after it."""
    if delimiter == WHITESPACE:
        bare = line.strip(" \t")
        return _SPACE_RUN.split(bare) if bare else []
    return line.split(delimiter)


def _split_header(line: str, delimiter: str) -> list[str]:
    """Header fields: quoted names are unquoted, surrounding spaces dropped."""
    if delimiter == WHITESPACE:
        return [f.strip('"') for f in line.split()]
    try:
        fields = next(csv.reader([line], delimiter=delimiter), [])
    except csv.Error:
        fields = line.split(delimiter)
    return [f.strip() for f in fields]


def _is_number(text: str) -> bool:
    """A cell that reads as a number (either decimal mark), for telling a units row apart."""
    from berthcli.io.numtext import FLOAT, NON_FINITE, strip_cell

    bare = strip_cell(strip_cell(text).strip('"')).replace(",", ".")
    return bool(FLOAT.fullmatch(bare) or NON_FINITE.fullmatch(bare))


HEAD_LINES = HEADER_SEARCH_LINES + 102  # lines read to find the header, units row, decimal mark
_TERMINATOR = re.compile(rb"\r\n|\r|\n")


@dataclass(frozen=True)
class _Scan:
    """What one streaming pass over a text source finds."""

    nul_line: int | None  # 1-based line of the first NUL byte
    utf8: bool
    lines: int  # lines as an editor counts them (LF, CRLF or CR ends), + 1 after the last end
    quoted: bool  # a '"' anywhere


def _line_ends(chunk: bytes) -> int:
    return chunk.count(b"\n") + chunk.count(b"\r") - chunk.count(b"\r\n")


def _scan_text(src: Path) -> _Scan:
    """NUL bytes, encoding, line count and quotes of a text source, without holding it."""
    import codecs

    decoder = codecs.getincrementaldecoder("utf-8")()
    utf8, quoted, nul_line, ends, newlines = True, False, None, 0, 0
    with src.open("rb") as fh:
        while chunk := fh.read(READ_CHUNK):
            if chunk.endswith(b"\r"):
                chunk += fh.read(1)
            if nul_line is None and b"\x00" in chunk:
                nul_line = newlines + chunk[: chunk.index(b"\x00")].count(b"\n") + 1
            newlines += chunk.count(b"\n")
            ends += _line_ends(chunk)
            quoted = quoted or b'"' in chunk
            if utf8 and not chunk.isascii():
                try:
                    decoder.decode(chunk)
                except UnicodeDecodeError:
                    utf8 = False
        if utf8:
            try:
                decoder.decode(b"", final=True)
            except UnicodeDecodeError:
                utf8 = False
    return _Scan(nul_line, utf8, ends + 1, quoted)


def _read_head(src: Path, n_lines: int) -> tuple[bytes, bool]:
    """The bytes of the first ``n_lines`` lines (with their ends), and whether that is all."""
    buf = bytearray()
    ends = 0
    with src.open("rb") as fh:
        while ends < n_lines:
            chunk = fh.read(1 << 20)
            if not chunk:
                return bytes(buf), True
            if chunk.endswith(b"\r"):
                chunk += fh.read(1)
            buf += chunk
            ends += _line_ends(chunk)
        rest = fh.read(1)
    cut = 0
    for k, m in enumerate(_TERMINATOR.finditer(buf)):
        cut = m.end()
        if k + 1 == n_lines:
            break
    return bytes(buf[:cut]), cut == len(buf) and not rest


def _read_text(src: Path, spec: ImportMap) -> Raw:
    """Parse a delimited text table (CSV, semicolon/decimal comma, Adams tab export).

    The header, units row and decimal mark are found in the first lines; the data rows are then
    parsed by numpy's typed reader when they hold nothing but numbers (memory about the size
    of the table of floats), else row by row in one streaming pass that names the first bad
    cell. Both read the same values: the strict number grammar of :mod:`berthcli.io.numtext`.
    """
    scan = _scan_text(src)
    if scan.nul_line is not None:
        raise BerthError(f"{src}: row {scan.nul_line}: holds a NUL byte (a binary file, not a "
                         "text table)")
    encoding = "utf-8" if scan.utf8 else "latin-1"
    n_head = max(HEAD_LINES, (spec.header_row or 0) + 102, (spec.units_row or 0) + 102)
    head, whole = _read_head(src, n_head)
    text = head.decode("utf-8-sig" if scan.utf8 else "latin-1")
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if not whole:
        lines.pop()  # the empty text after the last line end read
    offsets = [0] + [m.end() for m in _TERMINATOR.finditer(head)]
    comment = spec.comment

    def skip(line: str) -> bool:
        s = line.strip(" \t\r")  # blank: spaces and tabs only (berthcli.io.numtext)
        return not s or (comment is not None and s.startswith(comment))

    if whole and all(skip(line) for line in lines):
        raise BerthError(f"{src}: file is empty")

    wanted = [c for c, s in spec.columns.items() if not s.optional]
    sources = [spec.columns[c].source for c in wanted]

    # -- header row and delimiter ----------------------------------------------------------
    if spec.header_row is not None:
        if spec.header_row > scan.lines:
            raise BerthError(f"{src}: row {spec.header_row}: past the end of the file "
                             f"({scan.lines} lines; header_row in {spec.path})")
        candidates = [spec.header_row - 1]
    else:
        candidates = [i for i in range(min(len(lines), HEADER_SEARCH_LINES)) if not skip(lines[i])]
    delimiters = (spec.delimiter,) if spec.delimiter else DELIMITER_GUESSES
    best: tuple[int, int, str, list[str]] | None = None
    for i in candidates:
        for d in delimiters:
            fields = _split_header(lines[i], d)
            present = set(fields)
            score = sum(s in present for s in sources)
            if best is None or score > best[0]:
                best = (score, i, d, fields)
            if score == len(sources):
                break
        if best is not None and best[0] == len(sources):
            break
    if best is None or (best[0] == 0 and spec.header_row is None):
        shown = ", ".join(repr(s) for s in sources[:3])
        raise BerthError(
            f"{src}: no header line names the columns {shown}, ... in the first "
            f"{min(len(lines), HEADER_SEARCH_LINES)} lines ({spec.mapped_by(wanted[0])})"
        )
    score, h, delimiter, header = best
    if score < len(sources):
        c = next(c for c, s in zip(wanted, sources, strict=True) if s not in set(header))
        raise BerthError(f"{src}: row {h + 1}, {_col(spec.columns[c].source, c)}: "
                         f"not in the header ({spec.mapped_by(c)})")
    index = {}
    for j, name in enumerate(header):
        index.setdefault(name, j)
    for c, s in zip(wanted, sources, strict=True):
        if header.count(s) > 1:
            raise BerthError(f"{src}: row {h + 1}, {_col(s, c)}: appears {header.count(s)} times "
                             "in the header, so the mapping is ambiguous")
    names = {c: s.source for c, s in spec.columns.items() if s.source in index}

    # -- units row ---------------------------------------------------------------------------
    units_row: int | None = None
    units_fields: list[str] = []
    if spec.units_row is not None:
        if spec.units_row > scan.lines:
            raise BerthError(f"{src}: row {spec.units_row}: past the end of the file "
                             f"({scan.lines} lines; units_row in {spec.path})")
        units_row = spec.units_row - 1
        between = [j for j in range(h + 1, units_row) if not skip(lines[j])]
        if between:
            raise BerthError(f"{spec.path}: [csv] units_row: row {spec.units_row} of {src} is "
                             f"not right under the header (row {h + 1}); row {between[0] + 1} "
                             "would be skipped")
        units_fields = _split_plain(lines[units_row], delimiter)
    else:
        nxt = next((j for j in range(h + 1, len(lines)) if not skip(lines[j])), None)
        if nxt is not None:
            fields = _split_plain(lines[nxt], delimiter)
            cells = [fields[index[s]].strip().strip('"') if index[s] < len(fields) else ""
                     for s in names.values()]
            if (not any(_is_number(f) for f in fields if f.strip())
                    and any(cells)
                    and all(not x or units_mod.lookup(x) is not None for x in cells)):
                units_row, units_fields = nxt, fields
    file_units: dict[str, tuple[str, int]] = {}
    if units_row is not None:
        for c, s in names.items():
            j = index[s]
            cell = units_fields[j].strip().strip('"') if j < len(units_fields) else ""
            if cell:
                file_units[c] = (cell, units_row + 1)

    # -- data rows ---------------------------------------------------------------------------
    start = max(h, units_row if units_row is not None else h) + 1
    decimal = spec.decimal
    if decimal is None:
        decimal = "."
        if delimiter != ",":
            sample = [_split_plain(x, delimiter) for x in lines[start:] if not skip(x)][:100]
            if any(index[s] < len(r) and "," in r[index[s]] for r in sample
                   for s in names.values()):
                decimal = ","
    layout = _Layout(src, delimiter, decimal, scan.quoted, header, h, names, index,
                     trailing_ok=not header or header[-1] != "", skip=skip)
    if start >= len(lines) and whole:
        raise BerthError(f"{src}: row {h + 1}: no data rows after the header")
    offset = offsets[start] if start < len(offsets) else len(head)
    check_room(src, max(scan.lines - start, 0), len(header))  # before numpy allocates it
    fast = None if comment is not None or scan.quoted else _read_plain(layout, offset, start)
    values, line_numbers = fast if fast is not None else _read_rows(
        layout, offset, start, encoding, scan.lines - start)

    info = {
        "format": "csv",
        "encoding": encoding,
        "delimiter": delimiter,
        "decimal": decimal,
        "header_row": h + 1,
        "units_row": None if units_row is None else units_row + 1,
        "first_data_row": int(line_numbers[0]),
        "last_data_row": int(line_numbers[-1]),
    }
    return Raw(values, names, line_numbers, file_units, info)


@dataclass(frozen=True)
class _Layout:
    """Where the data of a text source are: dialect, header and the mapped columns."""

    src: Path
    delimiter: str
    decimal: str
    quoted: bool
    header: list[str]
    header_index: int  # 0-based line of the header
    names: dict[str, str]  # canonical -> source column
    index: dict[str, int]  # source column -> field
    trailing_ok: bool  # a trailing empty field is a trailing delimiter
    skip: Callable[[str], bool]  # whether a line is blank or a comment


def _read_plain(lay: _Layout, offset: int, start: int) -> tuple[dict, np.ndarray] | None:
    """The fast path: the data rows by numpy's typed reader, or None when they hold anything
    but numbers, blank lines or comments, or a row of another width (the row-by-row reader
    then says which)."""
    import io
    import warnings

    d = lay.delimiter
    allowed = b"0123456789+-eE \t\n" + (b"." if lay.decimal == "." else b",")
    if d != WHITESPACE:
        allowed += d.encode("latin-1")
    plain, rows = scan_rows(lay.src, offset, allowed)
    if not plain or rows == 0:
        return None  # a CR, a letter, a quote...: the row-by-row reader decides
    try:
        raw = lay.src.open("rb")
        raw.seek(offset)
        with io.TextIOWrapper(raw, encoding="ascii", newline="") as fh:
            text: Any = fh
            if lay.decimal == ",":  # no point in the rows (checked above): commas become points
                text = (line.replace(",", ".") for line in fh)
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                table = np.loadtxt(text, delimiter=None if d == WHITESPACE else d,
                                   comments=None, dtype=np.float64, ndmin=2)
    except (ValueError, UserWarning):
        return None
    if table.shape != (rows, len(lay.header)):
        return None
    columns = np.ascontiguousarray(table.T)
    del table
    values = {c: columns[lay.index[s]] for c, s in lay.names.items()}
    return values, np.arange(start + 1, start + 1 + rows, dtype=np.int64)


def _read_rows(
    lay: _Layout, offset: int, start: int, encoding: str, max_rows: int
) -> tuple[dict, np.ndarray]:
    """The data rows one by one (streaming): every row as wide as the header, every mapped
    cell a number; a BerthError names the first row and column at fault."""
    import io

    src, d, ncols, h = lay.src, lay.delimiter, len(lay.header), lay.header_index
    cols = {c: lay.index[s] for c, s in lay.names.items()}
    values = {c: np.empty(max(max_rows, 0)) for c in cols}
    line_numbers = np.empty(max(max_rows, 0), dtype=np.int64)
    n = 0
    raw = src.open("rb")
    raw.seek(offset)
    with io.TextIOWrapper(raw, encoding=encoding, newline=None) as fh:
        for j, line in enumerate(fh, start=start + 1):
            line = line.removesuffix("\n")
            if lay.skip(line):
                continue
            r = _split_plain(line, d)
            k = len(r)
            if not (k == ncols or (k == ncols + 1 and lay.trailing_ok and not r[-1].strip())):
                if k < ncols:
                    raise BerthError(f"{src}: row {j}, {_col(lay.header[k], lay.header[k])}: "
                                     f"missing (the row has {k} fields, the header on row "
                                     f"{h + 1} has {ncols})")
                raise BerthError(f"{src}: row {j}, column {ncols + 1}: extra field (the row has "
                                 f"{k} fields, the header on row {h + 1} has {ncols})")
            for c, i in cols.items():
                values[c][n] = _parse_cell(r[i], lay, j, c, first=n == 0)
            line_numbers[n] = j
            n += 1
    if n == 0:
        raise BerthError(f"{src}: row {h + 1}: no data rows after the header")
    return {c: v[:n] for c, v in values.items()}, line_numbers[:n]


def _parse_cell(cell: str, lay: _Layout, row: int, canonical: str, first: bool) -> float:
    """One text cell -> float, correctly rounded; nan and inf are read (and refused later as
    not finite); anything outside :mod:`berthcli.io.numtext`'s grammar is refused here."""
    from berthcli.io.numtext import FLOAT, NON_FINITE, strip_cell, why_not_float

    work = strip_cell(cell)
    if lay.quoted:
        work = strip_cell(work.strip('"'))
    name = lay.names[canonical]
    if lay.decimal == ",":
        if "." in work:
            raise BerthError(f"{lay.src}: row {row}, {_col(name, canonical)}: {cell!r} has a "
                             "decimal point, but the decimal mark is ','")
        work = work.replace(",", ".")
    if FLOAT.fullmatch(work) or NON_FINITE.fullmatch(work):
        return float(work)
    what = "an empty cell" if not strip_cell(cell) else repr(cell)
    hint = ""
    if "_" in work and FLOAT.fullmatch(work.replace("_", "")):
        hint = " (no '_' digit separators)"
    elif work.strip() != work or " " in work or "\t" in work:  # other space, or one inside
        hint = (why_not_float(work) or "").removeprefix(f"{work!r} is not a number")
    elif first and units_mod.lookup(cell.strip().strip('"')) is not None:
        hint = " (if this row holds units, set [csv] units_row in the map)"
    raise BerthError(f"{lay.src}: row {row}, {_col(name, canonical)}: {what} is not a "
                     f"number{hint}")


def _is_name_list(value: Any) -> bool:
    if isinstance(value, list | tuple):
        return bool(value) and all(isinstance(v, str) for v in value)
    if isinstance(value, np.ndarray) and value.ndim == 1 and value.size:
        return value.dtype.kind == "U" or (
            value.dtype == object and all(isinstance(v, str) for v in value)
        )
    return False


def _is_numeric(value: Any) -> bool:
    arr = np.asarray(value) if not isinstance(value, dict | list | str) else None
    return arr is not None and arr.dtype.kind in "iuf" and arr.size > 0


def _flatten(node: dict[str, Any], prefix: str, out: dict[str, Any]) -> None:
    for key, value in node.items():
        name = f"{prefix}.{key}" if prefix else key
        if isinstance(value, dict):
            _flatten(value, name, out)
        else:
            out[name] = value


def _read_mat(src: Path, spec: ImportMap) -> Raw:
    """Read a MATLAB .mat file: struct of vectors, top-level vectors, or matrix + names."""
    import scipy.io

    try:
        loaded = scipy.io.loadmat(str(src), simplify_cells=True)
    except NotImplementedError as exc:  # v7.3 = HDF5
        raise BerthError(f"{src}: not a readable MATLAB .mat file ({_one_line(exc)}); save it "
                         "with save(..., '-v7')") from None
    except Exception as exc:  # any failure of the third-party parser = an unreadable file
        raise BerthError(f"{src}: not a readable MATLAB .mat file ({_one_line(exc)})") from None
    root: Any = {k: v for k, v in loaded.items() if not k.startswith("__")}
    if spec.mat_variable:
        for part in spec.mat_variable.split("."):
            if not isinstance(root, dict) or part not in root:
                have = ", ".join(sorted(root)) if isinstance(root, dict) else "none"
                raise BerthError(f"{spec.path}: [mat] variable: {spec.mat_variable!r} is not a "
                                 f"struct in {src} (variables there: {have})")
            root = root[part]
        if not isinstance(root, dict):
            raise BerthError(f"{spec.path}: [mat] variable: {spec.mat_variable!r} in {src} is "
                             "not a struct")
    flat: dict[str, Any] = {}
    _flatten(root, "", flat)
    if not spec.mat_variable and len(root) == 1:
        (only,) = root.values()
        if isinstance(only, dict):  # a lone struct: its fields may be named without the prefix
            inner: dict[str, Any] = {}
            _flatten(only, "", inner)
            for k, v in inner.items():
                flat.setdefault(k, v)

    info: dict[str, Any] = {"format": "mat", "variable": spec.mat_variable}
    if spec.mat_matrix is not None:
        assert spec.mat_names is not None
        for key, name in (("matrix", spec.mat_matrix), ("names", spec.mat_names)):
            if name not in flat:
                raise BerthError(f"{spec.path}: [mat] {key}: {name!r} is not in {src}")
        pairs = [(spec.mat_matrix, spec.mat_names)]
    else:
        matrices = [k for k, v in flat.items() if _is_numeric(v) and np.ndim(v) == 2]
        lists = [k for k, v in flat.items() if _is_name_list(v)]
        pairs = [(m, n) for m in matrices for n in lists if len(flat[n]) in np.shape(flat[m])]
        if len(pairs) != 1:
            pairs = []
    for mname, nname in pairs:
        matrix, labels = flat[mname], flat[nname]
        if not _is_numeric(matrix) or np.ndim(matrix) != 2:
            raise BerthError(f"{src}: {mname!r} is not a numeric matrix ([mat] matrix)")
        if not _is_name_list(labels):
            raise BerthError(f"{src}: {nname!r} is not a list of names ([mat] names)")
        labels = [str(x).strip() for x in labels]
        matrix = np.asarray(matrix, dtype=np.float64)
        if matrix.shape[1] != len(labels):
            if matrix.shape[0] != len(labels):
                raise BerthError(f"{src}: matrix {mname!r} is {matrix.shape[0]} x "
                                 f"{matrix.shape[1]}, but {nname!r} has {len(labels)} names")
            matrix = matrix.T
        for j, label in enumerate(labels):
            flat.setdefault(label, matrix[:, j])
        info |= {"matrix": mname, "names": nname}

    values: dict[str, np.ndarray] = {}
    names: dict[str, str] = {}
    for c, s in spec.columns.items():
        if s.source not in flat:
            if s.optional:
                continue
            have = sorted(k for k, v in flat.items() if _is_numeric(v))
            shown = ", ".join(have[:8]) + (", ..." if len(have) > 8 else "")
            raise BerthError(f"{src}: {_col(s.source, c)}: not in the file "
                             f"({spec.mapped_by(c)}; numeric variables: {shown or 'none'})")
        value = flat[s.source]
        if not _is_numeric(value) or np.ndim(value) > 1:
            kind = (f"a {'x'.join(map(str, np.shape(value)))} matrix" if _is_numeric(value)
                    else f"not numeric ({type(value).__name__})")
            raise BerthError(f"{src}: {_col(s.source, c)}: is {kind}, not a vector of samples")
        values[c] = np.atleast_1d(np.asarray(value, dtype=np.float64))
        names[c] = s.source
    n = values["t"].size
    for c, v in values.items():
        if v.size != n:
            raise BerthError(f"{src}: {_col(names[c], c)}: has {v.size} samples, but "
                             f"{_col(names['t'], 't')} has {n}")
    return Raw(values, names, np.arange(1, n + 1), {}, info)


# --------------------------------------------------------------------------------------------
# the import
# --------------------------------------------------------------------------------------------
def _resolve_unit(src: Path, spec: ImportMap, raw: Raw, c: str) -> tuple[Unit, str]:
    """The unit of canonical column ``c`` and where it came from (map, units row, SI)."""
    colspec = spec.columns[c]
    unit, origin = colspec.unit, (
        f"map {colspec.unit_key}" if colspec.unit_key else "canonical SI (no --map)"
    )
    if c in raw.file_units:
        text, row = raw.file_units[c]
        where = f"{src}: row {row}, {_col(raw.names[c], c)}"
        found = units_mod.lookup(text)
        if found is None:
            if unit is None:
                raise BerthError(f"{where}: unknown unit {text!r} in the units row (known "
                                 f"units: {', '.join(units_mod.known(units_mod.dimension_of(c)))})")
        elif found.dimension != units_mod.dimension_of(c):
            raise BerthError(f"{where}: the units row says {text!r}, a {found.dimension} unit, "
                             f"but {c} is a {units_mod.dimension_of(c)}")
        elif unit is None:
            unit, origin = found, f"units row {row}"
        elif unit.factor != found.factor:
            said = (f"{spec.path}: {colspec.unit_key} says {unit.symbol!r}" if spec.path
                    else f"without --map the source must be in SI ({unit.symbol!r})")
            raise BerthError(f"{where}: the units row says {text!r}, but {said}")
    if unit is None:
        unit, origin = units_mod.si_unit(units_mod.dimension_of(c)), "SI (not stated)"
    return unit, origin


def _derive_rates(
    src: Path, spec: ImportMap, raw: Raw, data: dict[str, np.ndarray], missing: list[str]
) -> tuple[dict[str, Any], list[str]]:
    """Savitzky-Golay derivative of pen_* for each missing pen_rate_* (needs a uniform step):
    the window and order of least estimated error (berthcli/fit/derivative.py) unless the map's
    [derive] fixes them. Returns the meta record per column and the warnings."""
    from berthcli.fit import derivative

    t = data["t"]
    n = t.size
    steps = np.diff(t)
    median = float(np.median(steps))
    off = np.abs(steps - median) > UNIFORM_STEP_TOL * median
    if off.any():
        i = int(np.argmax(off)) + 1
        raise BerthError(
            f"{src}: row {raw.rows[i]}, {_col(raw.names['t'], 't')}: the time step "
            f"{steps[i - 1]:.6g} s differs from the median step {median:.6g} s by more than "
            f"{UNIFORM_STEP_TOL:.1%}; {missing[0]} is not in the source and its Savitzky-Golay "
            "derivative needs a uniform step (map a penetration-rate column or export at a fixed "
            "step)"
        )
    if n < 3:
        raise BerthError(f"{src}: {missing[0]} cannot be derived from {n} samples (needs >= 3)")
    delta = (float(t[-1]) - float(t[0])) / (n - 1)
    fixed = [k for k, v in (("window", spec.sg_window), ("polyorder", spec.sg_polyorder))
             if v is not None]
    if len(fixed) == 2:
        chosen_by = f"{spec.path}: [derive]"
    else:
        chosen_by = ("the data: least estimated mean-square error of the derivative"
                     + (f" ({fixed[0]} from {spec.path}: [derive])" if fixed else ""))
    derived: dict[str, Any] = {}
    warnings: list[str] = []
    for c in missing:
        pen = c.replace("pen_rate_", "pen_")
        fit = derivative.estimate(data[pen], spec.sg_window, spec.sg_polyorder, dt=delta)
        data[c] = derivative.derivative(data[pen], delta, fit.window, fit.polyorder)
        derived[c] = {
            "method": "savitzky-golay",
            "function": "scipy.signal.savgol_filter(deriv=1, mode='interp')",
            "from": pen,
            "window_samples": fit.window,
            "polyorder": fit.polyorder,
            "delta_s": delta,
            "chosen_by": chosen_by,
            "candidates": fit.candidates,
            "noise_m": fit.noise,
            "rate_rms_m_s": fit.rate_rms,
            "rms_error_m_s": fit.rms_error,
            "r2_estimate": fit.r2,
        }
        warning = _rate_warning(c, pen, fit, n)
        if warning is not None:
            if fixed:
                free = derivative.estimate(data[pen], dt=delta)
                if free.r2 is not None and (fit.r2 is None or free.r2 > fit.r2):
                    warning += (f" (left to the data, window {free.window} and order "
                                f"{free.polyorder} would give an estimated R² of {free.r2:.3f})")
            warnings.append(warning)
    return derived, warnings


def _rate_warning(c: str, pen: str, fit: Smoothness, n: int) -> str | None:
    """The warning for a derived rate too rough to trust, with the measured figures."""
    from berthcli.fit.derivative import TRUSTED_R2

    how = f"Savitzky-Golay, window {fit.window}, order {fit.polyorder}"
    advice = "map a measured penetration-rate column if the source has one"
    if fit.noise is None:
        return (f"{c} is derived from {pen} over only {n} samples ({how}): too few to measure "
                f"its noise, so its accuracy is unknown; {advice}")
    if fit.r2 is None:
        return (f"{c} is derived from {pen} ({how}), but {pen} varies no more than its sample "
                f"noise ({fit.noise:.2g} m rms): the derived rate is its mean slope plus noise; "
                f"{advice}")
    if fit.r2 < TRUSTED_R2:
        return (f"{c} is derived from {pen} ({how}) with an estimated R² of {fit.r2:.2f} against "
                f"the true rate (below {TRUSTED_R2:g}): an rms error of "
                f"{fit.rms_error:.2g} m/s on a rate of {fit.rate_rms:.2g} m/s rms, from a sample "
                f"noise of {fit.noise:.2g} m in {pen}; {advice}")
    return None


def _read_as(mapping: dict[str, Any], c: str) -> str:
    return f"{c} read as {mapping[c]['unit']}, {mapping[c]['unit_from']}"


def _unit_scaled(mapping: dict[str, Any], c: str, by: float) -> str | None:
    """The known unit by × the size of the one column c was read in (None: no unit fits)."""
    unit = units_mod.lookup(mapping[c]["unit"])
    assert unit is not None
    return units_mod.fitting_unit(unit.dimension, float(unit.factor) * by)


def _length_size(symbol: str) -> float | None:
    """The length unit of a position's unit, or of a rate's numerator (mm/s -> mm), in m."""
    unit = units_mod.lookup(symbol.split("/")[0])
    return float(unit.factor) if unit is not None and unit.dimension == "length" else None


def _spread(units: dict[str, str]) -> float:
    """How far apart the declared length units are: the largest over the smallest (1: they
    agree), over positions, penetrations and the numerators of their rates."""
    sizes = [s for s in map(_length_size, units.values()) if s]
    return max(sizes) / min(sizes) if sizes else 1.0


def column_span(columns: list[str]) -> str:
    """Columns in canonical order, a run of three or more as 'first to last' (chaser_x to
    ee_z)."""
    index = sorted(COLUMNS.index(c) for c in columns)
    runs: list[list[int]] = []
    for i in index:
        if runs and i == runs[-1][-1] + 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    return ", ".join(f"{COLUMNS[r[0]]} to {COLUMNS[r[-1]]}" if len(r) >= 3
                     else ", ".join(COLUMNS[i] for i in r) for r in runs)


def _group_name(columns: list[str]) -> str:
    body = any(c in POSITION_COLUMNS + VELOCITY_COLUMNS for c in columns)
    pen = any(c in PEN_COLUMNS + PEN_RATE_COLUMNS for c in columns)
    rates = columns[0] in VELOCITY_COLUMNS + PEN_RATE_COLUMNS
    if rates:
        return "rates and penetration rates" if body and pen else "rates" if body else \
            "penetration rates"
    return "positions and penetrations" if body and pen else "positions" if body else \
        "penetrations"


def _read_group(mapping: dict[str, Any], columns: list[str]) -> str:
    """'read as m, map [units] length' for a group of columns (each distinct origin once)."""
    seen = dict.fromkeys(f"{mapping[c]['unit']}, {mapping[c]['unit_from']}" for c in columns)
    return "; ".join(seen)


def _common_slip(src: Path, judged: list[RateCheck], bad: list[RateCheck],
                 mapping: dict[str, Any]) -> str | None:
    """The message for pairs that share one factor F, naming the group whose declared unit is
    out of line with the others: the time when positions and rates already share their length
    unit (m and m/s), else the positions' or the rates' unit whose change by F brings the
    declared length units of positions, penetrations and rates closest together (both, when
    the two changes do equally well). Body pairs off while the penetration pairs fit (or the
    reverse) point at the group that is off. None when no single group explains the pairs."""
    from berthcli.fit.consistency import pooled_factor, times

    fine = [c for c in judged if c not in bad]
    pooled = pooled_factor(bad)
    if len(bad) < 2 or not np.isfinite(pooled):
        return None
    if any(max(c.factor / pooled, pooled / c.factor) > 1.0 + units_mod.FIT_TOLERANCE
           for c in bad):
        return None
    bad_pen = [c for c in bad if c.position in PEN_COLUMNS]
    fine_pen = [c for c in fine if c.position in PEN_COLUMNS]
    first = bad[0]
    head = f"{src}: {first.rate} is {times(first.factor)} the slope of {first.position}"
    counted = f"{len(bad)} pairs, pooled {times(pooled)}"
    if not fine:
        scope = f", and so is every rate ({counted})"
    elif not bad_pen and len(fine_pen) == len(fine):
        scope = f", and so is every body's rate ({counted}), but not the penetrations' rates"
    elif len(bad_pen) == len(bad) and not fine_pen:
        scope = f", and so is the other penetration's ({counted}), but no body's rate"
    else:
        return None
    positions, rates = [c.position for c in bad], [c.rate for c in bad]
    agree = all(_length_size(mapping[c.position]["unit"]) == _length_size(mapping[c.rate]["unit"])
                for c in judged)
    time_fits = _unit_scaled(mapping, "t", 1.0 / pooled) if not fine else None
    if time_fits and agree:
        return f"{head}{scope}: is t in {time_fits}? ({_read_as(mapping, 't')})"
    declared = {c: mapping[c]["unit"] for c in POSITION_COLUMNS + PEN_COLUMNS + VELOCITY_COLUMNS
                + PEN_RATE_COLUMNS if c in mapping and "unit" in mapping[c]}
    options = []
    for group, other, by in ((positions, rates, pooled), (rates, positions, 1.0 / pooled)):
        fits = {c: _unit_scaled(mapping, c, by) for c in group}
        if all(fits.values()):
            spread = _spread(declared | fits)
            options.append((spread, group, other, "/".join(dict.fromkeys(fits.values()))))
    if not options:
        if time_fits:
            return f"{head}{scope}: is t in {time_fits}? ({_read_as(mapping, 't')})"
        return None
    best = min(o[0] for o in options)
    chosen = [o for o in options if o[0] <= best * (1.0 + 1e-9)]
    if len(chosen) == 1:
        _, group, other, unit = chosen[0]
        others = "/".join(dict.fromkeys(mapping[c]["unit"] for c in other))
        return (f"{head}{scope}: are the {_group_name(group)} ({column_span(group)}) in {unit}? "
                f"(read as {_read_group(mapping, group)}; the {_group_name(other)} as "
                f"{others})")
    asks = " or ".join(f"the {_group_name(g)} ({column_span(g)}) in {u}" for _, g, _, u in chosen)
    reads = "; ".join(f"{_group_name(g)} read as {_read_group(mapping, g)}"
                      for _, g, _, _ in chosen)
    return f"{head}{scope}: are {asks}? ({reads})"


def _check_rates(src: Path, data: dict[str, np.ndarray], mapping: dict[str, Any]
                 ) -> tuple[list[str], int]:
    """Refuse a rate that is a unit slip off the slope of its position; warn at a smaller factor.
    Returns the warnings and how many pairs were judged.

    Every pair (position, rate) the source holds is fitted (berthcli/fit/consistency.py). When
    the pairs off share one factor, the group whose declared unit is out of line is named
    (:func:`_common_slip`); otherwise the first pair off names its two columns.
    """
    from berthcli.fit.consistency import rate_check, times

    t = data["t"]
    checks = [rate_check(t, data[p], data[v], (p, v)) for p, v in RATE_PAIRS if v in data]
    judged = [c for c in checks if c.judged]

    def off(c: RateCheck, by: float) -> bool:
        return max(c.factor, 1.0 / c.factor) >= by

    bad = [c for c in judged if off(c, REFUSE_FACTOR)]
    if bad:
        common = _common_slip(src, judged, bad, mapping)
        if common is not None:
            raise BerthError(common)
        first = bad[0]
        head = f"{src}: {first.rate} is {times(first.factor)} the slope of {first.position}"
        fitting = ((first.rate, _unit_scaled(mapping, first.rate, 1.0 / first.factor)),
                   (first.position, _unit_scaled(mapping, first.position, first.factor)))
        guesses = [f"{col} in {fits}" for col, fits in fitting if fits]
        wrong = "is a column mapped to the wrong signal?"
        guess = f"is {' or '.join(guesses)}?" if guesses else wrong
        raise BerthError(f"{head}: {guess} ({_read_as(mapping, first.rate)}; "
                         f"{_read_as(mapping, first.position)})")
    return [
        f"{c.rate} is {times(c.factor)} the slope of {c.position} (the fit explains "
        f"{c.r2:.1%} of {c.position}): too far off for noise, too close for a unit slip; is a "
        "column mapped to the wrong signal?"
        for c in judged if off(c, WARN_FACTOR)
    ], len(judged)


def _duration(seconds: float) -> str:
    for unit, size in (("s", 1.0), ("ms", 1e-3), ("µs", 1e-6)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds * 1e9:.3g} ns"


def _check_contact(spec: ImportMap, data: dict[str, np.ndarray], mapping: dict[str, Any]
                   ) -> list[str]:
    """Warn when the contact (a normal force above the --auto-window floor) lasts less than
    MIN_CONTACT_S: a time unit read 1000× too small shows so even where no rate can be judged."""
    from berthcli.fit.consistency import contact_span

    forces = np.column_stack([data[c] for c in FORCE_COLUMNS])
    peak = float(forces.max())
    floor = spec.force_floor if spec.force_floor is not None else spec.relative_floor * peak
    span = contact_span(data["t"], forces, floor) if peak > 0.0 else None
    if span is None or span[1] < 3 or span[0] >= MIN_CONTACT_S:
        return []
    length, count = span
    hint = ""
    for factor in (1e3, 1e6):
        fits = _unit_scaled(mapping, "t", factor)
        if length * factor >= MIN_CONTACT_S and fits:
            hint = (f"; is t in {fits}? ({_read_as(mapping, 't')}; {factor:g}× longer would be "
                    f"{_duration(length * factor)})")
            break
    return [f"the normal forces are above the floor ({floor:.3g} N) for only {_duration(length)} "
            f"({count} samples), but a berthing contact lasts milliseconds or more (the paper's "
            f"window: 25 ms){hint}"]


def _auto_window(src: Path, spec: ImportMap, data: dict[str, np.ndarray]) -> tuple[float, dict]:
    """Start time of --auto-window: the first sample where either normal force exceeds the floor."""
    forces = np.column_stack([data[c] for c in FORCE_COLUMNS])
    peak = float(forces.max())
    if spec.force_floor is not None:
        floor, rule = spec.force_floor, f"force_floor = {spec.force_floor:g} N from {spec.path}"
    else:
        floor = spec.relative_floor * peak
        rule = f"{100 * spec.relative_floor:g} % of the larger peak normal force, {peak:.6g} N"
    above = (forces > floor).any(axis=1)
    if not above.any():
        raise BerthError(f"{src}: --auto-window: no sample where fn_sx or fn_dx exceeds the floor "
                         f"{floor:.6g} N ({rule})")
    i = int(np.argmax(above))
    which = [c for c, a in zip(FORCE_COLUMNS, forces[i] > floor, strict=True) if a]
    t0 = float(data["t"][i])
    info = {"floor_N": floor, "rule": rule, "start_s": t0, "first_column": which[0]}
    return t0, info


def import_trace(
    source: Path | str,
    map_file: Path | str | None = None,
    *,
    window: tuple[float, float] | None = None,
    auto_window: bool = False,
    expected: Expected | None = None,
) -> Trace:
    """Read ``source`` through ``map_file`` (or as a canonical SI table) into a canonical Trace.

    ``window`` crops to T0 <= t <= T1 (seconds, after the time offset); ``auto_window`` starts at
    the first sample where a normal force exceeds the floor. ``expected`` (the masses of
    ``--scenario``, the contact law of ``--params``) adds the momentum, force-balance and
    contact-law checks of berthcli/io/physics.py. Raises :class:`BerthError` with a one-line
    message naming the file and the row/column or key for any bad input; nothing is written
    here (the caller writes the trace, atomically). ``meta["import_checks"]`` says what was
    checked.
    """
    from berthcli.io.paths import find_input

    src = find_input(source)
    if window is not None and auto_window:
        raise BerthError("--window and --auto-window: give one or the other")
    spec = load_map(find_input(map_file)) if map_file is not None else canonical_map()
    require_file(src)
    try:
        with src.open("rb") as fh:
            first = fh.read(64)
            blank = not first.strip()
            while blank and (chunk := fh.read(1 << 20)):
                blank = not chunk.strip()
        fmt = spec.format
        if fmt == "auto":
            is_mat = src.suffix.lower() == ".mat" or first.startswith(b"MATLAB 5.0 MAT-file")
            fmt = "mat" if is_mat else "csv"
        if blank:
            raise BerthError(f"{src}: file is empty")
        raw = _read_mat(src, spec) if fmt == "mat" else _read_text(src, spec)
    except OSError as exc:
        raise BerthError(f"{src}: cannot read: {exc.strerror or _one_line(exc)}") from None
    n = raw.rows.size
    if n < 2:
        raise BerthError(f"{src}: needs at least 2 samples, got {n}")

    # -- units, offset, checks ---------------------------------------------------------------
    data: dict[str, np.ndarray] = {}
    mapping: dict[str, Any] = {}
    source_units: dict[str, str] = {}
    for c in COLUMNS:
        if c not in raw.names:
            continue
        unit, origin = _resolve_unit(src, spec, raw, c)
        with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported just below
            values = unit.to_si(raw.values[c])
            if c == "t" and spec.time_offset:
                values = values + spec.time_offset
        bad = ~np.isfinite(values)
        if bad.any():
            i = int(np.argmax(bad))
            v = raw.values[c][i]
            why = "is not finite" if not np.isfinite(v) else f"{unit.symbol} overflows in SI"
            raise BerthError(f"{src}: row {raw.rows[i]}, {_col(raw.names[c], c)}: {v} {why}")
        data[c] = values
        mapping[c] = {"column": raw.names[c], "unit": unit.symbol, "unit_from": origin}
        source_units[c] = unit.symbol
    t = data["t"]
    steps = np.diff(t)
    if (steps <= 0).any():
        i = int(np.argmax(steps <= 0)) + 1
        traw, u = raw.values["t"], source_units["t"]
        kind = "is duplicated" if steps[i - 1] == 0 else "is not increasing"
        raise BerthError(f"{src}: row {raw.rows[i]}, {_col(raw.names['t'], 't')}: time "
                         f"{traw[i]:.17g} {u} {kind} (row {raw.rows[i - 1]}: {traw[i - 1]:.17g} "
                         f"{u})")

    notes = [spec.notes] if spec.notes else []
    warnings, judged = _check_rates(src, data, mapping)
    missing = [c for c in PEN_RATE_COLUMNS if c not in data]
    derived, derive_warnings = _derive_rates(src, spec, raw, data, missing) if missing else ({}, [])
    warnings += derive_warnings + _check_contact(spec, data, mapping)
    checks = [f"rates against positions ({judged} pairs judged)", "contact duration"]
    if expected is not None:
        read_in = {c: (m["unit"], m["unit_from"]) for c, m in mapping.items() if "unit" in m}
        read_in |= {c: ("m/s", "derived at import") for c in derived}
        balance_warnings, balances = check_balances(str(src), data, expected, read_in)
        warnings += balance_warnings
        checks += balances
    for c, d in derived.items():
        mapping[c] = {"derived_from": d["from"], "method": d["method"]}
        r2 = "not measurable" if d["r2_estimate"] is None else f"{d['r2_estimate']:.3f}"
        notes.append(f"{c} derived from {d['from']} by Savitzky-Golay differentiation "
                     f"(window {d['window_samples']} samples, polyorder {d['polyorder']}, chosen "
                     f"by {d['chosen_by']}; estimated R² against the true rate {r2})")
    if raw.file_units:
        against = "the map" if spec.path is not None else "SI (no --map)"
        notes.append(f"units row on row {raw.info['units_row']} of the source read and checked "
                     f"against {against}")

    meta: dict[str, Any] = {
        "importer": IMPORTER,
        "berth_version": __version__,
        "source": str(src),
        "source_sha256": sha256_file(src),
        "source_format": raw.info,
        "map": None if spec.path is None else str(spec.path),
        "map_sha256": None if spec.path is None else sha256_file(spec.path),
        "exporter": spec.exporter,
        "mapping": mapping,
        "units": dict(UNITS),
        "source_units": source_units,
        "time_offset_s": spec.time_offset,
        "derived": derived,
        "import_checks": checks,
        "window": None,
        "window_from": None,
        "notes": notes,
        "warnings": warnings,
    }
    if fmt == "csv":
        upstream = meta_path(src)
        if is_file(upstream) and upstream != src:
            try:
                meta["source_meta"] = read_meta(upstream)
            except BerthError as exc:
                notes.append(f"not carried over: {exc}")

    trace = Trace(data, meta, src)
    if window is not None:
        meta["window_from"] = "--window"
        trace = trace.window(window[0], window[1], where="--window")
    elif auto_window:
        t0, info = _auto_window(src, spec, data)
        meta["window_from"] = "--auto-window"
        meta["auto_window"] = info
        notes.append(f"--auto-window: starts at t = {t0:.9g} s, the first sample where "
                     f"{info['first_column']} exceeds {info['floor_N']:.6g} N ({info['rule']})")
        trace = trace.window(t0, float(t[-1]), where="--auto-window")
    return trace
