"""Canonical traces (docs/formats.md): one CSV per run in SI units, a ``<name>.meta.json`` sidecar.

A :class:`Trace` holds the table and its metadata and hands the numerical core plain numpy
arrays: positions and velocities in the layout's body order (chaser, target, ee; x y z each, for
the three-body layout), and the clamp channels (sx, dx) of each grasp (berthcli/io/layout.py).
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from berthcli.errors import BerthError, is_file, json_kind, require_file
from berthcli.io.layout import THREE_BODY, Grasp, Layout
from berthcli.io.sidecar import check_meta, read_meta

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
    """A canonical trace: ``data`` maps every column of its layout (``layout.columns``) to a
    float array, and those of ``layout.rate_columns`` it has. ``layout`` None: the meta's
    ``layout`` key (absent: three-body); given, it is written into the meta."""

    data: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None

    first_row: int = 1  # row number of the first sample in error messages
    layout: Layout = None  # type: ignore[assignment]  # None: from the meta

    def __post_init__(self) -> None:
        if self.layout is None:
            self.layout = Layout.from_meta(self.meta, str(meta_path(self.path)) if self.path
                                           else "meta")
        else:
            self.meta = with_layout(self.meta, self.layout)
        where = str(self.path or "trace")
        require_columns(self.data, self.layout, where, self.path)
        self.data = {c: np.asarray(self.data[c], dtype=np.float64)
                     for c in all_columns(self.data, self.layout)}
        check_columns(self.data, where, self.first_row, self.layout)

    # -- arrays for the numerical core ---------------------------------------------------------
    @property
    def t(self) -> np.ndarray:
        return self.data["t"]

    def __len__(self) -> int:
        return self.t.size

    def columns(self, names: tuple[str, ...]) -> np.ndarray:
        return np.column_stack([self.data[c] for c in names])

    def positions(self) -> np.ndarray:
        """Absolute positions, shape (n, 3 x bodies): chaser, target, ee (the layout's bodies
        in order); x y z each."""
        return self.columns(self.layout.position_columns)

    def velocities(self) -> np.ndarray:
        """Velocities, shape (n, 3 x bodies), same order as :meth:`positions`."""
        return self.columns(self.layout.velocity_columns)

    def body_positions(self, body: str) -> np.ndarray:
        """One body's absolute position, shape (n, 3): x y z."""
        return self.columns(tuple(f"{self._body(body)}_{a}" for a in "xyz"))

    def body_velocities(self, body: str) -> np.ndarray:
        """One body's velocity, shape (n, 3): vx vy vz."""
        return self.columns(tuple(f"{self._body(body)}_v{a}" for a in "xyz"))

    def _body(self, body: str) -> str:
        if body not in self.layout.bodies:
            raise BerthError(f"{self.path or 'trace'}: no body {body!r} in its layout (bodies "
                             f"{', '.join(self.layout.bodies)})")
        return body

    def grasp_channels(self, grasp: Grasp | str) -> dict[str, np.ndarray]:
        """One grasp's channels: ``{"fn", "pen", "pen_rate"}``, each shape (n, 2): sx, dx."""
        return {k: self.columns(c) for k, c in self.layout.grasp_columns(grasp).items()}

    def _clamps(self, kind: str) -> np.ndarray:
        """A channel of the layout's one grasp; a trace of several grasps names the grasp."""
        grasps = self.layout.grasps
        if len(grasps) != 1:
            raise BerthError(f"{self.path or 'trace'}: {self.layout.describe()}: the clamp "
                             "channels are per grasp (grasp_channels)")
        return self.columns(self.layout.grasp_columns(grasps[0])[kind])

    def normal_forces(self) -> np.ndarray:
        """Normal force per clamp, shape (n, 2): sx, dx."""
        return self._clamps("fn")

    def penetrations(self) -> np.ndarray:
        return self._clamps("pen")

    def penetration_rates(self) -> np.ndarray:
        return self._clamps("pen_rate")

    def angular_velocities(self) -> np.ndarray:
        """The bodies' angular velocities, shape (n, 3 x bodies) (rad/s; zero for a body the
        trace has no rates of)."""
        return np.column_stack([self.data.get(c, np.zeros(len(self)))
                                for c in self.layout.rate_columns])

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
        return Trace({c: v[keep] for c, v in self.data.items()}, meta, self.path,
                     layout=self.layout)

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
        (docs/formats.md). A device or FIFO gets the CSV only. The sidecar of an N-body trace
        holds its ``layout``; a three-body trace's has none (its bytes are as before)."""
        from berthcli.io.atomic import atomic_paths

        path = Path(path)
        names = all_columns(self.data, self.layout)
        units = self.layout.units
        with atomic_paths(path, meta_path(path), what="--out") as (tmp_csv, tmp_meta):
            write_csv(tmp_csv, self.data, self.layout)
            meta = with_layout(self.meta, self.layout)
            meta["units"] = {**meta.get("units", {}), **{c: units[c] for c in names}}
            meta["columns"] = list(names)
            meta["rows"] = len(self)
            meta["csv_sha256"] = sha256_file(tmp_csv)
            tmp_meta.write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
        self.path = path


def with_layout(meta: dict[str, Any], layout: Layout) -> dict[str, Any]:
    """A copy of ``meta`` whose ``layout`` key says ``layout`` (none for the three-body one)."""
    meta = {k: v for k, v in meta.items() if k != "layout"}
    if not layout.is_three_body:
        meta["layout"] = layout.to_meta()
    return meta


def all_columns(data: dict[str, Any], layout: Layout = THREE_BODY) -> tuple[str, ...]:
    """The layout's columns, then the optional ones ``data`` has, in their order."""
    return layout.columns + tuple(c for c in layout.rate_columns if c in data)


def write_csv(path: Path, data: dict[str, np.ndarray], layout: Layout = THREE_BODY) -> None:
    """Canonical CSV: header row, comma separated, ``%.17g`` numbers, ``\\n`` line ends."""
    names = all_columns(data, layout)
    table = np.column_stack([np.asarray(data[c], dtype=np.float64) for c in names])
    with Path(path).open("w", encoding="utf-8", newline="\n") as fh:
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, table, delimiter=",", fmt=FLOAT_FORMAT)


def require_columns(names: Any, layout: Layout, where: str, csv: Path | None) -> None:
    """Refuse a table without every column of its layout, naming the first missing one."""
    missing = [c for c in layout.columns if c not in names]
    if not missing:
        return
    if layout.is_three_body:
        raise BerthError(f"{where}: column {missing[0]} is missing (not a canonical trace)")
    of = f"in {meta_path(csv)}" if csv is not None else "of the trace"
    raise BerthError(f"{where}: column {missing[0]} is missing (not a canonical trace of the "
                     f"layout {of}: {layout.describe()})")


def check_columns(data: dict[str, np.ndarray], where: str, first_row: int = 1,
                  layout: Layout = THREE_BODY) -> None:
    """Refuse a table that is not a valid canonical trace of ``layout``, naming the column and
    row at fault.

    ``first_row`` is the row number reported for the first sample (2 for a file with a header).
    """
    require_columns(data, layout, where, None)
    n = data["t"].size
    if n < 2:
        raise BerthError(f"{where}: needs at least 2 samples, got {n}")
    for body in layout.bodies:
        rates = list(layout.body_rate_columns(body))
        have = [c for c in rates if c in data]
        if have and len(have) < 3:
            missing = next(c for c in rates if c not in data)
            raise BerthError(f"{where}: column {missing} is missing: a body's angular velocity "
                             f"needs all three of {', '.join(rates)}, or none")
    for c in all_columns(data, layout):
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
    columns, each once, every column of the sidecar's layout present (the optional rate
    columns are kept, other extra columns allowed and ignored once read); every later row has
    as many comma-separated fields as the header, each a finite number in the grammar of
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
    meta: dict[str, Any] = {}
    mp = meta_path(path)
    try:
        names, offset = _read_header(path)
        if is_file(mp):  # before the columns are checked: its layout says which are needed
            meta = read_meta(mp)
        layout = Layout.from_meta(meta, str(mp))
        _check_header(path, names, layout)
        table = _read_body(path, offset, names)
    except OSError as exc:
        raise BerthError(f"{path}: cannot read: {exc.strerror or exc}") from None
    rows = table.shape[0]
    columns = np.ascontiguousarray(table.T)  # each column contiguous, as the kernels expect
    del table
    data = {c: columns[names.index(c)] for c in layout.columns + layout.rate_columns
            if c in names}
    if meta:
        check_pair(meta, mp, path)
        check_meta(meta, mp, path, names, rows, layout)
    return Trace(data, meta, path, first_row=2, layout=layout)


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
    return [n.strip(" \t") for n in text.split(",")], offset


def _check_header(path: Path, names: list[str], layout: Layout) -> None:
    """Every column of the layout named, each name once and not empty."""
    require_columns(names, layout, str(path), path)
    seen: dict[str, int] = {}
    for j, name in enumerate(names, start=1):
        if not name:
            raise BerthError(f"{path}: row 1, field {j}: empty column name")
        if name in seen:
            raise BerthError(f"{path}: row 1: column {name} appears twice in the header (fields "
                             f"{seen[name]} and {j}), so it is ambiguous")
        seen[name] = j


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
