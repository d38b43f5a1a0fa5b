"""The mapping file of ``berth import`` (``--map``, docs/formats.md "Import maps"): which source
column and unit each canonical column comes from, the text dialect, the .mat layout, the
auto-window floor and the differentiator's window."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from berthcli.errors import BerthError, show
from berthcli.io import units as units_mod
from berthcli.io.layout import THREE_BODY, Layout, parse
from berthcli.io.tomlcheck import Table, read_toml
from berthcli.io.units import Unit

if TYPE_CHECKING:
    pass

WHITESPACE = "whitespace"
DEFAULT_RELATIVE_FLOOR = 0.01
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
    layout: Layout = field(default=THREE_BODY)  # [layout]; absent: the three-body one

    def mapped_by(self, canonical: str) -> str:
        """A phrase saying why ``canonical`` was looked for under its source name."""
        if self.path is None:
            return "without --map the source must use the canonical column names"
        if self.columns[canonical].listed:
            return f"mapped by {self.path}: [columns] {canonical}"
        return f"{canonical} is not in [columns] of {self.path}, so its own name is looked for"


def canonical_map(layout: Layout = THREE_BODY) -> ImportMap:
    """The implicit map without ``--map``: canonical names of ``layout``, SI units (a canonical
    re-import)."""
    cols = {}
    for c in layout.columns:
        unit = units_mod.lookup(layout.units[c])
        cols[c] = ColumnSpec(c, c, unit, None, optional=c in layout.pen_rate_columns)
    return ImportMap(None, cols, layout=layout)


def _optional_int(table: Table, key: str, ge: int) -> int | None:
    return table.int(key, ge=ge) if table.has(key) else None


def _read_units(t: Table) -> dict[str, tuple[Unit, str]]:
    """``[units]``: the default unit of each dimension given, with the key that gave it."""
    defaults: dict[str, tuple[Unit, str]] = {}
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
    return defaults


def _read_layout(root: Table) -> Layout:
    """``[layout]``: the bodies, arms and grasps the map's columns are of (docs/formats.md,
    "Traces of N bodies and G grasps"); absent, the three-body layout."""
    if not root.has("layout"):
        return THREE_BODY
    value = root.raw("layout")
    if not isinstance(value, dict):
        raise root.fail("layout", f"must be a table, got {show(value)}")

    def fail(key: str, message: str) -> BerthError:
        return BerthError(f"{root.file}: [layout]{' ' + key if key else ''}: {message}")

    return parse(value, fail)


def _read_columns(cols: Table, defaults: dict[str, tuple[Unit, str]],
                  layout: Layout = THREE_BODY) -> dict[str, ColumnSpec]:
    """``[columns]``: each canonical column's source name and unit (its own, else the
    dimension's default); an unlisted column is looked for under its canonical name."""
    columns: dict[str, ColumnSpec] = {}
    si = layout.units
    for c in layout.columns:
        dimension = units_mod.dimension_of(c, si)
        unit, unit_key = defaults.get(dimension, (None, None))
        if not cols.has(c):
            columns[c] = ColumnSpec(c, c, unit, unit_key,
                                    optional=c in layout.pen_rate_columns)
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
                    unit = units_mod.check_dimension(text, c, si)
                except ValueError as exc:
                    raise sub.fail("unit", str(exc)) from None
                unit_key = f"[columns.{c}] unit"
        else:
            raise cols.fail(c, f'must be a source column name or {{ column = "...", unit = "..." }}'
                               f", got {show(value)}")
        if not source.strip():
            raise cols.fail(c, "the source column name is empty")
        columns[c] = ColumnSpec(c, source.strip(), unit, unit_key, listed=True)
    cols.done()
    return columns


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

    defaults = _read_units(root.table("units", required=False))
    spec.layout = _read_layout(root)
    spec.columns = _read_columns(root.table("columns", required=False), defaults, spec.layout)

    t = root.table("auto_window", required=False)
    spec.force_floor = t.float("force_floor", None, ge=0.0)
    relative = t.float("relative_floor", None, gt=0.0, lt=1.0)
    if spec.force_floor is not None and relative is not None:
        raise t.fail("relative_floor", "give force_floor or relative_floor, not both")
    spec.relative_floor = DEFAULT_RELATIVE_FLOOR if relative is None else relative
    t.done()

    # the differentiator's own range (berthcli.signals.derivative): windows up to 101 samples and
    # orders up to 7; order 248 over 249 samples was a scipy ValueError (NaN coefficients)
    from berthcli.signals.derivative import MAX_ORDER, MAX_WINDOW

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
