"""Units accepted by ``berth import`` and their exact conversion to SI (docs/formats.md).

Everything inside berth is SI; conversion happens once, at import. Each unit is stored as an exact
:class:`~fractions.Fraction` of its SI unit so that ``mm`` -> ``m`` is a division by 1000 (one
correctly rounded operation) rather than a multiplication by the inexact float ``1e-3``: a value
written in mm from SI data and read back is then within about one ulp of the original.

Unit symbols are case-sensitive (``mN`` is a millinewton, ``MN`` would be a meganewton); the
spelled-out aliases some exporters write in their units rows (``newton``, ``sec``, ``millimeter``)
are matched without regard to case.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Any

# dimension -> SI unit
SI = {"time": "s", "length": "m", "velocity": "m/s", "force": "N"}


@dataclass(frozen=True)
class Unit:
    """A unit: its canonical symbol, the dimension it measures, and its size in SI units."""

    symbol: str
    dimension: str
    factor: Fraction

    def to_si(self, values: Any) -> Any:
        """``values`` (a float or numpy array) in this unit -> SI, in one rounding when possible."""
        f = self.factor
        if f == 1:
            return values * 1.0
        if f.denominator == 1:
            return values * float(f.numerator)
        if f.numerator == 1:
            return values / float(f.denominator)
        return values * (f.numerator / f.denominator)

    def from_si(self, values: Any) -> Any:
        """SI ``values`` -> this unit (the inverse of :meth:`to_si`, for writers and tests)."""
        return Unit(self.symbol, self.dimension, 1 / self.factor).to_si(values)


_SYMBOLS: dict[str, tuple[str, Fraction]] = {
    # time
    "s": ("time", Fraction(1)),
    "ms": ("time", Fraction(1, 1000)),
    "us": ("time", Fraction(1, 10**6)),
    # length
    "km": ("length", Fraction(1000)),
    "m": ("length", Fraction(1)),
    "cm": ("length", Fraction(1, 100)),
    "mm": ("length", Fraction(1, 1000)),
    "um": ("length", Fraction(1, 10**6)),
    # velocity
    "km/s": ("velocity", Fraction(1000)),
    "m/s": ("velocity", Fraction(1)),
    "cm/s": ("velocity", Fraction(1, 100)),
    "mm/s": ("velocity", Fraction(1, 1000)),
    "um/s": ("velocity", Fraction(1, 10**6)),
    "mm/ms": ("velocity", Fraction(1)),
    # force
    "kN": ("force", Fraction(1000)),
    "N": ("force", Fraction(1)),
    "mN": ("force", Fraction(1, 1000)),
}

# spelled-out or typographic variants -> symbol; matched case-sensitively first, then lower-cased
_ALIASES = {
    "µs": "us", "μs": "us", "µm": "um", "μm": "um", "µm/s": "um/s", "μm/s": "um/s",
    "sec": "s", "second": "s", "seconds": "s", "msec": "ms", "millisecond": "ms",
    "milliseconds": "ms",
    "meter": "m", "metre": "m", "meters": "m", "metres": "m",
    "millimeter": "mm", "millimetre": "mm", "millimeters": "mm", "millimetres": "mm",
    "micrometer": "um", "micrometre": "um", "micron": "um", "microns": "um",
    "kilometer": "km", "kilometre": "km",
    "m/sec": "m/s", "mm/sec": "mm/s", "km/sec": "km/s", "cm/sec": "cm/s", "um/sec": "um/s",
    "meter/sec": "m/s", "meter/second": "m/s", "mm/second": "mm/s",
    "newton": "N", "newtons": "N", "kilonewton": "kN", "kilonewtons": "kN",
    "millinewton": "mN", "millinewtons": "mN",
}  # fmt: skip
_ALIASES_LOWER = {k.lower(): v for k, v in _ALIASES.items()}


def lookup(text: str) -> Unit | None:
    """The unit called ``text`` (surrounding spaces and one pair of [] or () brackets ignored).

    Returns None for an unknown unit; the caller names the key or cell at fault.
    """
    s = text.strip()
    if len(s) >= 2 and (s[0], s[-1]) in (("[", "]"), ("(", ")")):
        s = s[1:-1].strip()
    symbol = s if s in _SYMBOLS else _ALIASES.get(s) or _ALIASES_LOWER.get(s.lower())
    if symbol is None:
        return None
    dimension, factor = _SYMBOLS[symbol]
    return Unit(symbol, dimension, factor)


def known(dimension: str | None = None) -> list[str]:
    """Unit symbols, optionally of one dimension, for error messages."""
    return [s for s, (d, _) in _SYMBOLS.items() if dimension is None or d == dimension]


def si_unit(dimension: str) -> Unit:
    """The SI unit of a dimension."""
    unit = lookup(SI[dimension])
    assert unit is not None
    return unit


def dimension_of(column: str, units: dict[str, str] | None = None) -> str:
    """Dimension of a canonical trace column (docs/formats.md table); ``units``: the columns'
    SI units (a layout's ``units``; default the three-body trace's)."""
    from berthcli.io.columns import UNITS

    for dimension, symbol in SI.items():
        if (UNITS if units is None else units)[column] == symbol:
            return dimension
    raise KeyError(column)


def check_dimension(unit_text: str, column: str, units: dict[str, str] | None = None) -> Unit:
    """Parse ``unit_text`` for canonical ``column``; ValueError with a readable reason if unfit."""
    unit = lookup(unit_text)
    dimension = dimension_of(column, units)
    if unit is None:
        raise ValueError(
            f"unknown unit {unit_text!r} (known {dimension} units: {', '.join(known(dimension))})"
        )
    if unit.dimension != dimension:
        raise ValueError(
            f"unit {unit_text!r} is a {unit.dimension} unit, but {column} is a {dimension} "
            f"(use one of {', '.join(known(dimension))})"
        )
    return unit


FIT_TOLERANCE = 0.3  # relative: a measured factor within this of a unit's size names it


def fitting_unit(dimension: str, si_factor: float, tolerance: float = FIT_TOLERANCE
                 ) -> str | None:
    """The known unit of ``dimension`` whose size is ``si_factor`` SI units within
    ``tolerance`` (relative), for messages that name the unit a measured factor points to.

    The default 30 % is unambiguous: the units of a dimension are at least 10x apart. km and
    km/s are never named: no berthing position, penetration or rate is of that size.
    """
    for symbol in known(dimension):
        if symbol.startswith("km"):
            continue
        unit = lookup(symbol)
        if unit is not None and abs(float(unit.factor) / si_factor - 1.0) <= tolerance:
            return symbol
    return None
