"""Typed, range-checked reading of TOML tables with one-line errors naming file and key.

Every config the project reads (scenarios, parameter files, import maps, missions) goes through
:class:`Table`, so a typo or an out-of-range value is reported the same way everywhere:
``configs/x.toml: [contact] k_sx: must be >= 0, got -3``.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from berthcli.errors import BerthError, require_file, show

_MISSING = object()
#: The value ``berth init`` writes for what it cannot know: refused, naming the key, until the
#: user puts a number there
PLACEHOLDER = "FILL IN"


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file, turning every failure into a :class:`BerthError` naming the file."""
    path = Path(path)
    require_file(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise BerthError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise BerthError(f"{path}: not valid TOML: arrays or tables nested too deeply") from None
    except ValueError:  # tomllib lets int() refuse a literal beyond Python's 4300 digits
        raise BerthError(f"{path}: not valid TOML: an integer of more than 4300 digits") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise BerthError(f"{path}: cannot read: {exc}") from None


class Table:
    """One TOML table being read; remembers which keys were used so leftovers can be refused."""

    def __init__(self, data: dict[str, Any], file: Path, section: str = "") -> None:
        self.data = data
        self.file = Path(file)
        self.section = section
        self._used: set[str] = set()

    # -- errors ---------------------------------------------------------------------------
    def where(self, key: str) -> str:
        prefix = f"[{self.section}] " if self.section else ""
        return f"{self.file}: {prefix}{key}"

    def fail(self, key: str, message: str) -> BerthError:
        return BerthError(f"{self.where(key)}: {message}")

    def unfilled(self, key: str, what: str) -> BerthError:
        """A placeholder of ``berth init`` left in the file."""
        return self.fail(key, f"not filled in yet: replace \"{PLACEHOLDER}\" by {what}")

    # -- access ---------------------------------------------------------------------------
    def has(self, key: str) -> bool:
        return key in self.data

    def _get(self, key: str, default: Any) -> Any:
        self._used.add(key)
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            raise self.fail(key, "required key is missing")
        return default

    def table(self, key: str, required: bool = True) -> Table:
        section = f"{self.section}.{key}" if self.section else key
        if required and key not in self.data:
            raise BerthError(f"{self.file}: [{section}]: required table is missing")
        value = self._get(key, {})
        if not isinstance(value, dict):
            raise self.fail(key, f"must be a table, got {show(value)}")
        return Table(value, self.file, section)

    def float(
        self,
        key: str,
        default: Any = _MISSING,
        *,
        gt: float | None = None,
        ge: float | None = None,
        le: float | None = None,
        lt: float | None = None,
    ) -> float:
        value = self._get(key, default)
        if value is None:
            return value
        return self._check_number(key, value, gt, ge, le, lt)

    def int(
        self, key: str, default: Any = _MISSING, *, ge: int | None = None, le: int | None = None
    ) -> int:
        value = self._get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"must be an integer, got {show(value)}")
        if ge is not None and value < ge:
            raise self.fail(key, f"must be >= {ge}, got {show(value)}")
        if le is not None and value > le:
            raise self.fail(key, f"must be <= {le}, got {show(value)}")
        return value

    def str(self, key: str, default: Any = _MISSING, *, choices: tuple[str, ...] = ()) -> str:
        value = self._get(key, default)
        if value is None:
            return value
        if not isinstance(value, str):
            raise self.fail(key, f"must be a string, got {show(value)}")
        if choices and value not in choices:
            raise self.fail(key, f"must be one of {', '.join(choices)}; got {show(value)}")
        return value

    def bool(self, key: str, default: Any = _MISSING) -> bool:
        value = self._get(key, default)
        if not isinstance(value, bool):
            raise self.fail(key, f"must be true or false, got {show(value)}")
        return value

    def vector(
        self,
        key: str,
        n: int,
        default: Any = _MISSING,
        *,
        gt: float | None = None,
        ge: float | None = None,
        le: float | None = None,
    ) -> tuple[float, ...]:
        value = self._get(key, default)
        if value == PLACEHOLDER:
            raise self.unfilled(key, f"a list of {n} numbers")
        if not isinstance(value, list) or len(value) != n:
            raise self.fail(key, f"must be a list of {n} numbers, got {show(value)}")
        return tuple(
            self._check_number(f"{key}[{i}]", v, gt, ge, le, None) for i, v in enumerate(value)
        )

    def matrix(self, key: str, rows: int, cols: int) -> tuple[tuple[float, ...], ...]:
        """A ``rows`` x ``cols`` matrix given row by row as nested lists of finite numbers."""
        value = self._get(key, _MISSING)
        if (not isinstance(value, list) or len(value) != rows
                or not all(isinstance(row, list) and len(row) == cols for row in value)):
            raise self.fail(key, f"must be a {rows} x {cols} matrix ({rows} lists of {cols} "
                                 f"numbers, row by row), got {show(value)}")
        return tuple(tuple(self._check_number(f"{key}[{i}][{j}]", v, None, None, None, None)
                           for j, v in enumerate(row)) for i, row in enumerate(value))

    def path(self, key: str, default: Any = _MISSING) -> Path | None:
        """A file path, resolved against the folder of the TOML file when relative."""
        value = self._get(key, default)
        if value is None:
            return None
        if not isinstance(value, str) or not value:
            raise self.fail(key, f"must be a path string, got {show(value)}")
        p = Path(value).expanduser()
        return p if p.is_absolute() else (self.file.parent / p).resolve()

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        return self._get(key, default)

    def done(self) -> None:
        """Refuse keys nobody asked for (usually typos)."""
        extra = sorted(set(self.data) - self._used)
        if extra:
            raise self.fail(extra[0], "unknown key")

    # -- helpers --------------------------------------------------------------------------
    def _check_number(self, key, value, gt, ge, le, lt) -> float:
        if value == PLACEHOLDER:
            raise self.unfilled(key, "a number")
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, f"must be a number, got {show(value)}")
        try:
            value = float(value)
        except OverflowError:
            raise self.fail(key, f"must be within the float range (about 1.8e308), got "
                                 f"{show(value, 20)}") from None
        if not math.isfinite(value):
            raise self.fail(key, f"must be finite, got {value}")
        if gt is not None and not value > gt:
            raise self.fail(key, f"must be > {gt:g}, got {value:g}")
        if ge is not None and not value >= ge:
            raise self.fail(key, f"must be >= {ge:g}, got {value:g}")
        if le is not None and not value <= le:
            raise self.fail(key, f"must be <= {le:g}, got {value:g}")
        if lt is not None and not value < lt:
            raise self.fail(key, f"must be < {lt:g}, got {value:g}")
        return value
