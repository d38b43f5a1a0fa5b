"""Numbers written as text (trace and import cells, campaign manifests, command-line options):
one strict grammar, applied the same way by every reader.

A number is what exporters and engineers write: an optional sign, ASCII digits with an optional
decimal point, an optional exponent (``-1.5``, ``.5``, ``3.``, ``1e-6``, ``2.5E+03``). ASCII
spaces and tabs around it are allowed (``1, 2`` and column-aligned exports), never inside it
(``1 000``, ``- 1``). Python's ``float()`` also takes ``1_000``, ``infinity``, other scripts'
digits (``١``) and any Unicode whitespace around them (a no-break space, a vertical tab), so
``float()`` alone would read text that no exporter meant as that number; berth refuses it
instead, so that what it reads is what the file says. Non-finite values are named as such (a
trace must be finite everywhere, an option too).
"""

from __future__ import annotations

import math
import re

from berthcli.errors import show

FLOAT = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
INT = re.compile(r"[+-]?[0-9]+")
NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)
MAX_INT_DIGITS = 18  # every integer option fits in 64 bits
SPACE = " \t"  # what may surround a number: ASCII space and tab, nothing else


def strip_cell(text: str) -> str:
    """A cell or option without the spaces and tabs allowed around its number."""
    return text.strip(SPACE)


def _odd_space(text: str) -> str | None:
    """The first whitespace character of ``text`` that is not a space or a tab, named."""
    import unicodedata

    for ch in text:
        if ch.isspace() and ch not in SPACE:
            name = unicodedata.name(ch, "a control character").lower()
            return f"U+{ord(ch):04X} ({name})"
    return None


def why_not_float(text: str) -> str | None:
    """Why ``text`` is not a finite number (None when it is one)."""
    bare = strip_cell(text)
    if FLOAT.fullmatch(bare):
        if math.isfinite(float(bare)):
            return None
        return f"{show(text)} is beyond the float range (not finite)"
    if NON_FINITE.fullmatch(bare):
        return f"{show(text)} is not finite"
    if not bare:
        return "an empty value is not a number"
    odd = _odd_space(bare)
    if odd is not None:
        return (f"{show(text)} is not a number (it holds {odd}: only spaces and tabs may "
                "surround a number)")
    if "_" in bare and FLOAT.fullmatch(bare.replace("_", "")):
        return f"{show(text)} is not a number (no '_' digit separators)"
    if FLOAT.fullmatch(bare.replace(" ", "").replace("\t", "")):
        return f"{show(text)} is not a number (a space inside it)"
    return f"{show(text)} is not a number"


def parse_float(text: str) -> float:
    """A finite float from strict text (spaces and tabs around it allowed); ValueError naming
    what is wrong otherwise."""
    why = why_not_float(text)
    if why is not None:
        raise ValueError(why)
    return float(strip_cell(text))


def parse_int(text: str, lo: int | None = None, hi: int | None = None) -> int:
    """An integer in [lo, hi] from strict text (ASCII digits, optional sign; spaces and tabs
    around it allowed)."""
    text = strip_cell(text)
    if not INT.fullmatch(text):
        raise ValueError(f"{show(text)} is not an integer")
    if len(text.lstrip("+-")) > MAX_INT_DIGITS:
        raise ValueError(f"{show(text)} is out of range")
    value = int(text)
    if lo is not None and value < lo:
        raise ValueError(f"must be >= {lo}, got {value}")
    if hi is not None and value > hi:
        raise ValueError(f"must be <= {hi}, got {value}")
    return value
