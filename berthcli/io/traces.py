"""Canonical traces (docs/formats.md): one CSV per run in SI units, a ``<name>.meta.json`` sidecar.

A :class:`Trace` holds the table and its metadata and hands the numerical core plain numpy
arrays: positions and velocities in the LPM's body order (chaser, target, ee; x y z each), and
the clamp channels (sx, dx).
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from berthcli.errors import BerthError, is_file, require_file
from berthcli.io.columns import (
    BODIES,
    COLUMNS,
    FORCE_COLUMNS,
    PEN_COLUMNS,
    PEN_RATE_COLUMNS,
    POSITION_COLUMNS,
    RATE_COLUMNS,
    UNITS,
    VELOCITY_COLUMNS,
)
from berthcli.io.sidecar import check_meta, json_kind, read_meta

FLOAT_FORMAT = "%.17g"  # lossless round trip, and byte-identical output for identical input


def meta_path(csv_path: Path) -> Path:
    """``run.csv`` -> ``run.meta.json``."""
    csv_path = Path(csv_path)
    return csv_path.with_name(csv_path.stem + ".meta.json")


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@dataclass
class Trace:
    """A canonical trace: ``data`` maps every column of :data:`COLUMNS` to a float array, and
    those of :data:`RATE_COLUMNS` it has."""

    data: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None

    first_row: int = 1  # row number of the first sample in error messages

    def __post_init__(self) -> None:
        self.data = {c: np.asarray(self.data[c], dtype=np.float64) for c in all_columns(self.data)}
        check_columns(self.data, str(self.path or "trace"), self.first_row)

    # -- arrays for the numerical core ---------------------------------------------------------
    @property
    def t(self) -> np.ndarray:
        return self.data["t"]

    def __len__(self) -> int:
        return self.t.size

    def columns(self, names: tuple[str, ...]) -> np.ndarray:
        return np.column_stack([self.data[c] for c in names])

    def positions(self) -> np.ndarray:
        """Absolute positions, shape (n, 9): chaser, target, ee; x y z each."""
        return self.columns(POSITION_COLUMNS)

    def velocities(self) -> np.ndarray:
        """Velocities, shape (n, 9), same order as :meth:`positions`."""
        return self.columns(VELOCITY_COLUMNS)

    def normal_forces(self) -> np.ndarray:
        """Normal force per clamp, shape (n, 2): sx, dx."""
        return self.columns(FORCE_COLUMNS)

    def penetrations(self) -> np.ndarray:
        return self.columns(PEN_COLUMNS)

    def penetration_rates(self) -> np.ndarray:
        return self.columns(PEN_RATE_COLUMNS)

    def angular_velocities(self) -> np.ndarray:
        """The bodies' angular velocities, shape (n, 9) (rad/s; zero for a body the trace
        has no rates of)."""
        return np.column_stack([self.data.get(c, np.zeros(len(self))) for c in RATE_COLUMNS])

    def state_matrix(self) -> np.ndarray:
        """Displacements from t0 and velocities, shape (n, 18): the LPM state along the trace."""
        pos = self.positions()
        return np.hstack([pos - pos[0], self.velocities()])

    @property
    def span(self) -> tuple[float, float]:
        return float(self.t[0]), float(self.t[-1])

    # -- windowing -------------------------------------------------------------------------
    def window(self, t0: float, t1: float, where: str = "--window") -> Trace:
        """The samples with t0 <= t <= t1 (a tolerance of 1e-6 of the smallest step is allowed)."""
        t = self.t
        step = float(np.min(np.diff(t))) if t.size > 1 else 0.0
        tol = 1e-6 * step
        lo, hi = self.span
        if t0 < lo - tol or t1 > hi + tol or not t0 < t1:
            raise BerthError(
                f"{self.path or 'trace'}: {where} {t0:g}:{t1:g} is outside the data "
                f"({lo:g} to {hi:g} s)"
            )
        keep = (t >= t0 - tol) & (t <= t1 + tol)
        if keep.sum() < 2:
            raise BerthError(
                f"{self.path or 'trace'}: {where} {t0:g}:{t1:g} holds fewer than 2 samples"
            )
        meta = dict(self.meta)
        meta["window"] = [float(t[keep][0]), float(t[keep][-1])]
        return Trace({c: v[keep] for c, v in self.data.items()}, meta, self.path)

    def first(self, span: float, where: str) -> Trace:
        """The samples of the first ``span`` seconds from t0. A span that ends within one
        sample spacing (the median step) past the last sample is the whole trace: a 0.5 s
        horizon on a trace sampled every 1e-4 s whose last sample is at 0.4999 s; beyond that,
        refused as :meth:`window` refuses."""
        t0, end = float(self.t[0]), float(self.t[0]) + span
        if self.t.size > 1 and self.t[-1] < end <= self.t[-1] + float(np.median(np.diff(self.t))):
            end = float(self.t[-1])
        return self.window(t0, end, where=where)

    # -- files -----------------------------------------------------------------------------
    def write(self, path: Path) -> None:
        """Write the CSV and its meta sidecar together, atomically: the sidecar records the
        CSV's sha256, so a reader never takes the CSV of one write with the sidecar of another
        (docs/formats.md). A device or FIFO gets the CSV only."""
        from berthcli.io.atomic import atomic_paths

        path = Path(path)
        with atomic_paths(path, meta_path(path), what="--out") as (tmp_csv, tmp_meta):
            write_csv(tmp_csv, self.data)
            meta = dict(self.meta)
            meta["units"] = {**meta.get("units", {}),
                             **{c: UNITS[c] for c in all_columns(self.data)}}
            meta["columns"] = list(all_columns(self.data))
            meta["rows"] = len(self)
            meta["csv_sha256"] = sha256_file(tmp_csv)
            tmp_meta.write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
        self.path = path


def all_columns(data: dict[str, Any]) -> tuple[str, ...]:
    """The canonical columns, then the optional ones ``data`` has, in their order."""
    return COLUMNS + tuple(c for c in RATE_COLUMNS if c in data)


def write_csv(path: Path, data: dict[str, np.ndarray]) -> None:
    """Canonical CSV: header row, comma separated, ``%.17g`` numbers, ``\\n`` line ends."""
    names = all_columns(data)
    table = np.column_stack([np.asarray(data[c], dtype=np.float64) for c in names])
    with Path(path).open("w", encoding="utf-8", newline="\n") as fh:
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, table, delimiter=",", fmt=FLOAT_FORMAT)


def check_columns(data: dict[str, np.ndarray], where: str, first_row: int = 1) -> None:
    """Refuse a table that is not a valid canonical trace, naming the column and row at fault.

    ``first_row`` is the row number reported for the first sample (2 for a file with a header).
    """
    n = data["t"].size
    if n < 2:
        raise BerthError(f"{where}: needs at least 2 samples, got {n}")
    for body in BODIES:
        rates = [c for c in RATE_COLUMNS if c.startswith(f"{body}_w")]
        have = [c for c in rates if c in data]
        if have and len(have) < 3:
            missing = next(c for c in rates if c not in data)
            raise BerthError(f"{where}: column {missing} is missing: a body's angular velocity "
                             f"needs all three of {', '.join(rates)}, or none")
    for c in all_columns(data):
        v = data[c]
        if v.shape != (n,):
            raise BerthError(f"{where}: column {c} has {v.size} values, expected {n}")
        bad = ~np.isfinite(v)
        if bad.any():
            i = int(np.argmax(bad))
            raise BerthError(f"{where}: row {i + first_row}, column {c}: {v[i]} is not finite")
    dt = np.diff(data["t"])
    if (dt <= 0).any():
        i = int(np.argmax(dt <= 0)) + 1
        kind = "duplicated" if dt[i - 1] == 0 else "not increasing"
        raise BerthError(
            f"{where}: row {i + first_row}, column t: time {data['t'][i]:.17g} is {kind}"
        )


# --------------------------------------------------------------------------------------------
# reading: one validated path for every canonical trace and its sidecar
# --------------------------------------------------------------------------------------------
MAX_HEADER_BYTES = 1 << 20  # a header row longer than this is not a trace's
_CELL_BYTES = b"0123456789+-.eE, \t\r\n"  # every byte of a plain numeric body
READ_CHUNK = 1 << 22  # bytes read at a time by the streaming passes (here and in import)


PAIR_ATTEMPTS = 40  # reads of a CSV and sidecar that changed or disagree, 0.05 s apart


class TornPair(BerthError):
    """A sidecar whose ``csv_sha256`` is not its CSV's: the two files of different writes."""


def read_trace(path: Path | str) -> Trace:
    """Read a canonical CSV and its sidecar as one pair (see :func:`read_trace_once`).

    The pair is read again when either file changed while it was read (a writer renamed a new
    version in) or when the sidecar's ``csv_sha256`` is not the CSV's (a writer between its two
    renames), up to :data:`PAIR_ATTEMPTS` times; a pair that still disagrees is refused in one
    line (a write interrupted between its renames, which the next berth write into that folder
    completes, or files from different runs)."""
    import time

    from berthcli.io.paths import find_input

    path = find_input(path)
    require_file(path)
    for attempt in range(PAIR_ATTEMPTS):
        before = _pair_state(path)
        try:
            trace = read_trace_once(path)
        except TornPair:
            if attempt + 1 == PAIR_ATTEMPTS:
                raise
        except BerthError:
            if _pair_state(path) == before:
                raise
        else:
            if _pair_state(path) == before:
                return trace
        time.sleep(0.05)
    raise BerthError(f"{path}: changed every time it was read ({PAIR_ATTEMPTS} reads); read it "
                     "once its writer is done")


def _pair_state(path: Path) -> tuple:
    """What identifies the versions of a CSV and its sidecar on disk now."""
    state = []
    for p in (path, meta_path(path)):
        try:
            st = os.stat(p)
            state.append((st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns))
        except OSError:
            state.append(None)
    return tuple(state)


def check_pair(meta: dict[str, Any], mp: Path, csv: Path) -> None:
    """Refuse a sidecar whose ``csv_sha256`` is not the sha256 of ``csv`` (:class:`TornPair`)."""
    recorded = meta.get("csv_sha256")
    if recorded is None:
        return
    if not isinstance(recorded, str):
        raise BerthError(f"{mp}: csv_sha256: must be text, got {json_kind(recorded)}")
    if sha256_file(csv) != recorded:
        raise TornPair(f"{mp}: csv_sha256 is not that of {csv}: the two files come from different "
                       f"writes (one interrupted between its renames, completed by the next berth "
                       f"write into {csv.parent}, or files from different runs); write them again")


def read_trace_once(path: Path | str) -> Trace:
    """Read a canonical CSV (and its meta sidecar when present).

    The format: UTF-8 text (a BOM allowed), lines ending in LF or CRLF; row 1 names the
    columns, each once, every canonical column present (the optional :data:`RATE_COLUMNS` are
    kept, other extra columns allowed and ignored once read); every later row has as many
    comma-separated fields as the header, each a finite number in the grammar of
    :mod:`berthcli.io.numtext` (spaces and tabs around it allowed, no other whitespace), no
    blank rows between them; t strictly increasing. The sidecar: see :func:`read_meta` and
    :func:`check_meta`.

    The body is parsed by numpy's typed reader when it holds only number characters (peak
    memory about 0.7x the file: the float table and its transpose); anything else is read row
    by row in a streaming pass that names the row and column of the first bad cell. A relative
    path not found from the current folder is looked for in the project's
    (:func:`berthcli.io.paths.find_input`), as scenarios and parameter files are.
    """
    from berthcli.io.paths import find_input

    path = find_input(path)
    require_file(path)
    try:
        names, offset = _read_header(path)
        table = _read_body(path, offset, names)
    except OSError as exc:
        raise BerthError(f"{path}: cannot read: {exc.strerror or exc}") from None
    rows = table.shape[0]
    columns = np.ascontiguousarray(table.T)  # each column contiguous, as the kernels expect
    del table
    data = {c: columns[names.index(c)] for c in COLUMNS + RATE_COLUMNS if c in names}
    meta: dict[str, Any] = {}
    mp = meta_path(path)
    if is_file(mp):
        meta = read_meta(mp)
        check_pair(meta, mp, path)
        check_meta(meta, mp, path, names, rows)
    return Trace(data, meta, path, first_row=2)


def _decode_line(path: Path, row: int, raw: bytes) -> str:
    """One line of a trace as text; refuses what is not UTF-8 text."""
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")) or (row == 1 and raw[1:2] == b"\x00"):
        raise BerthError(f"{path}: row {row}: UTF-16 text; a canonical trace is UTF-8 (ASCII)")
    if b"\x00" in raw:
        raise BerthError(f"{path}: row {row}: holds a NUL byte (a binary file, not a trace)")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise BerthError(f"{path}: row {row}: not UTF-8 text") from None


def _read_header(path: Path) -> tuple[list[str], int]:
    """The column names of row 1 and the byte offset of row 2."""
    with path.open("rb") as fh:
        raw = fh.readline(MAX_HEADER_BYTES + 1)
    if not raw.strip():
        raise BerthError(f"{path}: file is empty" if not raw else f"{path}: row 1 is blank "
                         "(the header names the columns)")
    if len(raw) > MAX_HEADER_BYTES:
        raise BerthError(f"{path}: row 1 is longer than {MAX_HEADER_BYTES >> 20} MiB: not a "
                         "trace header")
    offset = len(raw)
    text = _decode_line(path, 1, raw).removeprefix("\ufeff").rstrip("\n").removesuffix("\r")
    names = [n.strip(" \t") for n in text.split(",")]
    missing = [c for c in COLUMNS if c not in names]
    if missing:
        raise BerthError(f"{path}: column {missing[0]} is missing (not a canonical trace)")
    seen: dict[str, int] = {}
    for j, name in enumerate(names, start=1):
        if not name:
            raise BerthError(f"{path}: row 1, field {j}: empty column name")
        if name in seen:
            raise BerthError(f"{path}: row 1: column {name} appears twice in the header (fields "
                             f"{seen[name]} and {j}), so it is ambiguous")
        seen[name] = j
    return names, offset


def scan_rows(path: Path, offset: int, allowed: bytes) -> tuple[bool, int]:
    """One streaming pass over ``path`` from byte ``offset``: (every byte is in ``allowed``,
    with a CR only before an LF; the number of lines up to the last non-blank one)."""
    plain = True
    newlines = 0
    after_content = 0  # newlines after the last non-blank byte
    content = False
    with path.open("rb") as fh:
        fh.seek(offset)
        while chunk := fh.read(READ_CHUNK):
            if chunk.endswith(b"\r"):
                chunk += fh.read(1)
            if plain and (chunk.translate(None, allowed)
                          or chunk.count(b"\r") != chunk.count(b"\r\n")):
                plain = False
            n = chunk.count(b"\n")
            newlines += n
            stripped = chunk.rstrip(b" \t\r\n")
            if stripped:
                content = True
                after_content = chunk.count(b"\n", len(stripped))
            else:
                after_content += n
    return plain, (newlines - after_content + 1) if content else 0


def _read_body(path: Path, offset: int, names: list[str]) -> np.ndarray:
    """Rows 2.. as a float table (rows, columns), or a BerthError naming the first bad cell."""
    import io
    import warnings

    plain, rows = scan_rows(path, offset, _CELL_BYTES)
    if rows == 0:
        return np.empty((0, len(names)))
    check_room(path, rows, len(names))
    if plain:  # the fast typed parse; whatever it refuses or doubts is read row by row
        try:
            raw = path.open("rb")
            raw.seek(offset)
            with io.TextIOWrapper(raw, encoding="ascii", newline="") as text:
                with warnings.catch_warnings():
                    warnings.simplefilter("error")
                    table = np.loadtxt(text, delimiter=",", comments=None, dtype=np.float64,
                                       ndmin=2)
            if table.shape == (rows, len(names)):
                return table
        except (ValueError, UserWarning):
            pass
    return _read_rows(path, offset, names, rows)


def check_room(path: Path, rows: int, columns: int) -> None:
    """Refuse, before parsing, a table the address-space limit cannot hold: the float table and
    its contiguous columns (2 x rows x columns x 8 bytes), with room kept for the run."""
    from berthcli.memory import READ_RESERVE, require_headroom

    require_headroom(2.0 * rows * columns * 8, f"reading {path} ({rows:,} rows x {columns} "
                     "columns: the table and its columns)", reserve=READ_RESERVE)


def _read_rows(path: Path, offset: int, names: list[str], rows: int) -> np.ndarray:
    """The body parsed row by row (streaming); a BerthError names the first row and column
    at fault."""
    from berthcli.io.numtext import FLOAT, strip_cell, why_not_float

    table = np.empty((rows, len(names)))
    with path.open("rb") as fh:
        fh.seek(offset)
        for i, raw in enumerate(fh):
            row = i + 2
            if i == rows:
                break  # only blank lines follow
            line = _decode_line(path, row, raw).removesuffix("\n").removesuffix("\r")
            if not line.strip(" \t\r"):
                raise BerthError(f"{path}: row {row}: blank line between data rows")
            cells = line.split(",")
            if len(cells) != len(names):
                hint = ("an extra field, or a decimal comma?" if len(cells) > len(names)
                        else "a missing field?")
                raise BerthError(f"{path}: row {row}: {len(cells)} fields, but the header (row "
                                 f"1) names {len(names)} columns ({hint})")
            for j, cell in enumerate(cells):
                text = strip_cell(cell)
                if FLOAT.fullmatch(text):
                    table[i, j] = float(text)
                    continue
                why = why_not_float(text) if text else "an empty cell is not a number"
                raise BerthError(f"{path}: row {row}, column {names[j]}: {why}")
    return table
