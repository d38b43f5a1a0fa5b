"""The one exception type for user errors (bad files, configs, options), and the checks that
turn an unreadable path or an overlong value into one line of such an error.

The CLI turns a :class:`BerthError` into one line on stderr and exit code 2; anything else is a
bug or a failed computation (exit code 1).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


class BerthError(Exception):
    """A user error: the message names the file, row, column, key or option at fault."""


class ComputationError(Exception):
    """A computation that could not proceed (e.g. a solver that failed); exit code 1."""


def show(value: Any, limit: int = 60) -> str:
    """``repr`` of a value for a one-line message, shortened when long (a 400-digit integer, a
    10 000-character cell)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**limit:
        return f"an integer of {len(str(abs(value)))} digits"
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + f"... ({len(text)} characters)"


def json_kind(value: Any) -> str:
    """The JSON kind of a value, as a message names it."""
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    kinds = {dict: "an object", list: "an array", str: "text", int: "a number",
             float: "a number"}  # fmt: skip
    return kinds.get(type(value), type(value).__name__)


def require_file(path: Path) -> None:
    """Refuse, in one line naming it, a path that is not an existing regular file (including a
    name the file system cannot hold, which ``Path.is_file`` raises on instead of answering)."""
    try:
        if path.is_file():
            return
        missing = not path.exists()
    except OSError as exc:
        raise BerthError(f"{path}: cannot read: {exc.strerror or exc}") from None
    raise BerthError(f"{path}: file not found" if missing else f"{path}: not a file")


def is_file(path: Path) -> bool:
    """``path.is_file()``, False for a name the file system cannot hold."""
    try:
        return path.is_file()
    except OSError:
        return False
