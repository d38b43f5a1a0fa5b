"""The ``<name>.meta.json`` sidecar of a canonical trace (docs/formats.md): read it within bounds
(size, depth, strict JSON numbers) and check the records berth reads against their CSV."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from berthcli.errors import BerthError, json_kind
from berthcli.io.layout import THREE_BODY, Layout

META_MAX_BYTES = 16 << 20  # a sidecar holds provenance, not data
META_MAX_DEPTH = 64  # nesting levels of a sidecar

def read_meta(path: Path) -> dict[str, Any]:
    """Read a ``.meta.json`` sidecar: a UTF-8 JSON object of at most 16 MiB, nested at most 64
    deep, every number finite (:func:`read_json_object`); the keys berth reads are typed
    (``generator``, ``engine``, ``engine_version``: text; ``window``: two numbers or null;
    ``layout``: berthcli/io/layout.py's rules; the records ``derived``, ``mapping``,
    ``campaign``: the shape berth writes, for the layout's columns)."""
    path = Path(path)
    meta = read_json_object(path, "a meta sidecar")
    layout = Layout.from_meta(meta, str(path))
    for key in ("generator", "engine", "engine_version"):
        if key in meta and not isinstance(meta[key], str):
            raise BerthError(f"{path}: {key}: must be text, got {json_kind(meta[key])}")
    window = meta.get("window")
    if window is not None and not (
        isinstance(window, list) and len(window) == 2
        and all(isinstance(x, int | float) and not isinstance(x, bool) for x in window)
    ):
        raise BerthError(f"{path}: window: must be [t0, t1] in s or null, got "
                         f"{json_kind(window)}")
    for key, fields in _TYPED_RECORDS.items():
        if key in meta:
            _check_record(path, key, meta[key], fields, layout)
    return meta


_TEXT, _INT, _NUMBER, _OBJECT = "text", "an integer", "a number", "an object"
# the records of a sidecar that berth reads, and the type of each field it reads (a field
# may be absent; null means absent); "*" types every entry of an object by the inner dict
_TYPED_RECORDS: dict[str, Any] = {
    "derived": {"*": {"from": _TEXT, "window_samples": _INT, "polyorder": _INT,
                      "r2_estimate": _NUMBER}},
    "mapping": {"*": {"unit": _TEXT, "unit_from": _TEXT}},
    "campaign": {"case": _TEXT, "factors": _OBJECT},
}


def _is(value: Any, kind: str) -> bool:
    if kind == _TEXT:
        return isinstance(value, str)
    if kind == _OBJECT:
        return isinstance(value, dict)
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    return kind == _NUMBER or isinstance(value, int)


def _check_record(path: Path, key: str, record: Any, fields: dict[str, Any],
                  layout: Layout) -> None:
    """Refuse a sidecar record of another shape than berth writes (an array for an object, a
    number for text), naming the key: what reads it would fail on it."""
    if record is None:
        return
    if not isinstance(record, dict):
        raise BerthError(f"{path}: {key}: must be an object, got {json_kind(record)}")
    if "*" in fields:
        allowed = layout.pen_rate_columns if key == "derived" else layout.columns
        for name, entry in record.items():
            if name not in allowed:
                raise BerthError(f"{path}: {key}: {name!r} is not one of "
                                 f"{', '.join(allowed)}")
            _check_record(path, f"{key}.{name}", entry, fields["*"], layout)
        return
    for name, kind in fields.items():
        value = record.get(name)
        if value is not None and not _is(value, kind):
            raise BerthError(f"{path}: {key}.{name}: must be {kind}, got {json_kind(value)}")


def read_json_object(path: Path, what: str, max_bytes: int = META_MAX_BYTES) -> dict[str, Any]:
    """A JSON object that berth wrote and a user may have edited (``what``: "a meta sidecar",
    "a campaign record"): UTF-8, at most ``max_bytes``, nested at most 64 deep, every number
    finite and every integer within the float range; one BerthError line otherwise."""
    try:
        size = path.stat().st_size
        if size > max_bytes:
            raise BerthError(f"{path}: {size / 2**20:.0f} MiB; {what} holds at most "
                             f"{max_bytes >> 20} MiB")
        raw = path.read_bytes()
    except OSError as exc:
        raise BerthError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")) or raw[1:2] == b"\x00":
        raise BerthError(f"{path}: UTF-16 or UTF-32 text; {what} is UTF-8 JSON")
    try:
        text = raw.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as exc:
        raise BerthError(f"{path}: not UTF-8 text (byte {exc.start + 1}); {what} is UTF-8 "
                         "JSON") from None
    try:
        obj = json.loads(text, parse_constant=_json_constant, parse_float=_json_float,
                         parse_int=_json_int)
    except _MetaValueError as exc:
        raise BerthError(f"{path}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise BerthError(f"{path}: not valid JSON: {exc}") from None
    except RecursionError:
        raise BerthError(f"{path}: nested more than {META_MAX_DEPTH} levels deep") from None
    if not isinstance(obj, dict):
        raise BerthError(f"{path}: {what} is a JSON object, got {json_kind(obj)}")
    depth = _depth(obj)
    if depth > META_MAX_DEPTH:
        raise BerthError(f"{path}: nested {depth} levels deep (at most {META_MAX_DEPTH})")
    return obj


def check_meta(meta: dict[str, Any], mp: Path, csv: Path, names: list[str], rows: int,
               layout: Layout = THREE_BODY) -> None:
    """Refuse a sidecar that contradicts its CSV: ``rows``, ``columns`` and ``units`` (SI for
    the columns of ``layout``) must say what the CSV holds (a sidecar left from another
    version of the file, or a trace cut short)."""
    si = layout.units
    if "rows" in meta:
        r = meta["rows"]
        if isinstance(r, bool) or not isinstance(r, int):
            raise BerthError(f"{mp}: rows: must be an integer, got {json_kind(r)}")
        if r != rows:
            raise BerthError(f"{mp}: rows: says {r}, but {csv} has {rows} data rows (cut short, "
                             "or the sidecar of another version of the file?)")
    if "columns" in meta:
        c = meta["columns"]
        if not isinstance(c, list) or not all(isinstance(x, str) for x in c):
            raise BerthError(f"{mp}: columns: must be a list of column names")
        if c != names:
            raise BerthError(f"{mp}: columns: lists {len(c)} columns that are not the "
                             f"{len(names)} of the header of {csv} in order (the sidecar of "
                             "another version of the file?)")
    if "units" in meta:
        u = meta["units"]
        if not isinstance(u, dict) or not all(isinstance(v, str) for v in u.values()):
            raise BerthError(f"{mp}: units: must map column names to unit names")
        for c, unit in u.items():
            if c in si and unit != si[c]:
                raise BerthError(f"{mp}: units: {c} is in {unit!r}, but a canonical trace is SI "
                                 f"({si[c]!r}); bring other units in with berth import")


class _MetaValueError(ValueError):
    pass


def _json_constant(name: str) -> Any:
    raise _MetaValueError(f"{name} is not a finite number (JSON has none)")


def _json_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _MetaValueError(f"{text[:40]} is beyond the float range")
    return value


def _json_int(text: str) -> int:
    if len(text) > 310:  # beyond any float: no sidecar value needs it
        raise _MetaValueError(f"an integer of {len(text.lstrip('-'))} digits")
    return int(text)


def _depth(obj: Any) -> int:
    """Nesting depth of a JSON value, without recursion."""
    depth, stack = 0, [(obj, 1)]
    while stack:
        node, d = stack.pop()
        depth = max(depth, d)
        if isinstance(node, dict):
            stack.extend((v, d + 1) for v in node.values())
        elif isinstance(node, list):
            stack.extend((v, d + 1) for v in node)
    return depth
