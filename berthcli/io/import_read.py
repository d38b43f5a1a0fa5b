"""Reading a source of ``berth import`` into raw columns, still in source units: text tables of
any dialect (the header, units row and decimal mark detected when the map does not say) and
MATLAB .mat files (docs/formats.md "Import maps")."""

from __future__ import annotations

import csv
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from berthcli.errors import BerthError
from berthcli.io import units as units_mod
from berthcli.io.traces import (
    READ_CHUNK,
    check_room,
    scan_rows,
)

if TYPE_CHECKING:
    pass

from berthcli.io.import_map import WHITESPACE, ImportMap

DELIMITER_GUESSES = ("\t", ";", ",", WHITESPACE)
HEADER_SEARCH_LINES = 1000  # a header is looked for in this many lines when not given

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


def col_label(name: str, canonical: str) -> str:
    """How a message names a source column: its name, and the canonical one it feeds."""
    return f"column {name!r}" + ("" if name == canonical else f" ({canonical})")


def one_line(exc: BaseException) -> str:
    """An exception's text on one line (a reader's error inside a message of ours)."""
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


def read_text(src: Path, spec: ImportMap) -> Raw:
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

    h, delimiter, header, index, names = _find_header(src, spec, lines, skip, scan.lines)
    units_row, file_units = _find_units_row(src, spec, lines, skip, scan.lines, h, delimiter,
                                            index, names)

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


def _find_header(src: Path, spec: ImportMap, lines: list[str], skip: Callable[[str], bool],
                 n_lines: int) -> tuple[int, str, list[str], dict[str, int], dict[str, str]]:
    """The header row (0-based) and the delimiter: the map's, else the first line and delimiter
    that name every mapped column; with the header's fields, each name's first field and the
    source name of each canonical column found."""
    wanted = [c for c, s in spec.columns.items() if not s.optional]
    sources = [spec.columns[c].source for c in wanted]

    if spec.header_row is not None:
        if spec.header_row > n_lines:
            raise BerthError(f"{src}: row {spec.header_row}: past the end of the file "
                             f"({n_lines} lines; header_row in {spec.path})")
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
        raise BerthError(f"{src}: row {h + 1}, {col_label(spec.columns[c].source, c)}: "
                         f"not in the header ({spec.mapped_by(c)})")
    index = {}
    for j, name in enumerate(header):
        index.setdefault(name, j)
    for c, s in zip(wanted, sources, strict=True):
        if header.count(s) > 1:
            raise BerthError(f"{src}: row {h + 1}, {col_label(s, c)}: appears "
                             f"{header.count(s)} times in the header, so the mapping is "
                             "ambiguous")
    names = {c: s.source for c, s in spec.columns.items() if s.source in index}
    return h, delimiter, header, index, names


def _find_units_row(src: Path, spec: ImportMap, lines: list[str], skip: Callable[[str], bool],
                    n_lines: int, h: int, delimiter: str, index: dict[str, int],
                    names: dict[str, str]) -> tuple[int | None, dict[str, tuple[str, int]]]:
    """The units row (0-based; the map's, else the next line when every mapped cell there is a
    known unit) and each column's unit text with its 1-based row."""
    units_row: int | None = None
    units_fields: list[str] = []
    if spec.units_row is not None:
        if spec.units_row > n_lines:
            raise BerthError(f"{src}: row {spec.units_row}: past the end of the file "
                             f"({n_lines} lines; units_row in {spec.path})")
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
    return units_row, file_units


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
                    raise BerthError(f"{src}: row {j}, {col_label(lay.header[k], lay.header[k])}: "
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
            raise BerthError(f"{lay.src}: row {row}, {col_label(name, canonical)}: {cell!r} has a "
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
    raise BerthError(f"{lay.src}: row {row}, {col_label(name, canonical)}: {what} is not a "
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


def read_mat(src: Path, spec: ImportMap) -> Raw:
    """Read a MATLAB .mat file: struct of vectors, top-level vectors, or matrix + names."""
    import scipy.io

    try:
        loaded = scipy.io.loadmat(str(src), simplify_cells=True)
    except NotImplementedError as exc:  # v7.3 = HDF5
        raise BerthError(f"{src}: not a readable MATLAB .mat file ({one_line(exc)}); save it "
                         "with save(..., '-v7')") from None
    except Exception as exc:  # any failure of the third-party parser = an unreadable file
        raise BerthError(f"{src}: not a readable MATLAB .mat file ({one_line(exc)})") from None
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
            raise BerthError(f"{src}: {col_label(s.source, c)}: not in the file "
                             f"({spec.mapped_by(c)}; numeric variables: {shown or 'none'})")
        value = flat[s.source]
        if not _is_numeric(value) or np.ndim(value) > 1:
            kind = (f"a {'x'.join(map(str, np.shape(value)))} matrix" if _is_numeric(value)
                    else f"not numeric ({type(value).__name__})")
            raise BerthError(f"{src}: {col_label(s.source, c)}: is {kind}, not a vector of "
                             "samples")
        values[c] = np.atleast_1d(np.asarray(value, dtype=np.float64))
        names[c] = s.source
    n = values["t"].size
    for c, v in values.items():
        if v.size != n:
            raise BerthError(f"{src}: {col_label(names[c], c)}: has {v.size} samples, but "
                             f"{col_label(names['t'], 't')} has {n}")
    return Raw(values, names, np.arange(1, n + 1), {}, info)
