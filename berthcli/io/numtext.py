"""Numbers written as text (trace and import cells, command-line options): one strict grammar.

A number is what exporters and engineers write: an optional sign, ASCII digits with an optional
decimal point, an optional exponent (``-1.5``, ``.5``, ``3.``, ``1e-6``, ``2.5E+03``). Python's
``float()`` also takes ``1_000``, ``infinity``, other scripts' digits (``١``) and surrounding
whitespace, so ``float()`` alone would read text that no exporter meant as that number; berth
refuses it instead, so that what it reads is what the file says. Non-finite values are named
as such (a trace must be finite everywhere, an option too).
"""

from __future__ import annotations

import math
import re

from berthcli.errors import show

FLOAT = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
INT = re.compile(r"[+-]?[0-9]+")
NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)
MAX_INT_DIGITS = 18  # every integer option fits in 64 bits


def why_not_float(text: str) -> str | None:
    """Why ``text`` is not a finite number (None when it is one)."""
    if FLOAT.fullmatch(text):
        if math.isfinite(float(text)):
            return None
        return f"{show(text)} is beyond the float range (not finite)"
    if NON_FINITE.fullmatch(text.strip()):
        return f"{show(text)} is not finite"
    if not text.strip():
        return "an empty value is not a number"
    if "_" in text and FLOAT.fullmatch(text.replace("_", "")):
        return f"{show(text)} is not a number (no '_' digit separators)"
    if text != text.strip() and FLOAT.fullmatch(text.strip()):
        return f"{show(text)} is not a number (spaces around it)"
    return f"{show(text)} is not a number"


def parse_float(text: str) -> float:
    """A finite float from strict text; ValueError naming what is wrong otherwise."""
    why = why_not_float(text)
    if why is not None:
        raise ValueError(why)
    return float(text)


def parse_int(text: str, lo: int | None = None, hi: int | None = None) -> int:
    """An integer in [lo, hi] from strict text (ASCII digits, optional sign)."""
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
