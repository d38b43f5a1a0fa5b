"""stdout as the CLI sees it: a write that fails (a closed pipe, a full disk, a closed stream)
becomes one :class:`StdoutError` naming stdout, not a stray ``OSError`` or a traceback."""

from __future__ import annotations

import errno
import sys
from typing import Any

_failed = {"stdout": False, "closed": False}


class StdoutError(Exception):
    """The result could not be written to stdout; exit code 1 (not the user's input: the
    stream the result goes to), and no output file is written or changed."""


def _why(exc: BaseException) -> str:
    if isinstance(exc, BrokenPipeError):
        return "Broken pipe (the reader closed it)"
    return getattr(exc, "strerror", None) or str(exc) or type(exc).__name__


class GuardedStdout:
    """A proxy of the real stdout (or of a closed one, None) whose faults are StdoutErrors."""

    def __init__(self, stream: Any) -> None:
        self._stream = stream

    def _fail(self, exc: BaseException) -> StdoutError:
        _failed["stdout"] = True
        return StdoutError(f"stdout: cannot write the result: {_why(exc)}")

    def write(self, text: str) -> int:
        if self._stream is None:
            raise self._fail(OSError(errno.EBADF, "it is closed"))
        try:
            return self._stream.write(text)
        except (OSError, ValueError) as exc:
            raise self._fail(exc) from None

    def flush(self) -> None:
        if self._stream is None:
            return
        try:
            self._stream.flush()
        except (OSError, ValueError) as exc:
            raise self._fail(exc) from None

    def isatty(self) -> bool:
        try:
            return self._stream is not None and self._stream.isatty()
        except (OSError, ValueError):
            return False

    def __getattr__(self, name: str) -> Any:
        if self._stream is None:
            raise AttributeError(name)
        return getattr(self._stream, name)


def guard() -> tuple[Any, GuardedStdout]:
    """Install the proxy on ``sys.stdout``; returns (the previous stream, the proxy)."""
    previous = sys.stdout
    proxy = GuardedStdout(previous)
    sys.stdout = proxy
    return previous, proxy


def mark_closed() -> None:
    """fd 1 was closed when berth started (now /dev/null): nothing may claim to reach it."""
    _failed["closed"] = True


def closed_at_start() -> bool:
    return _failed["closed"]


def stdout_failed() -> bool:
    """A write to stdout failed in this process."""
    return _failed["stdout"]
