"""SIGINT and SIGTERM as exceptions, raised once, and held off while outputs are renamed.

:func:`install` (called first thing by the ``berth`` entry point, :mod:`berthcli.entry`) makes
SIGINT and SIGTERM raise :class:`Interrupted` (not KeyboardInterrupt, which click would turn into
a blank line and an Abort; a BaseException all the same, so only clean-up code sees it). The
first signal raises; later ones are only remembered, so the clean-up the first one started
(removing temporaries, closing a Dask cluster) is not cut short. :func:`held` defers a signal
that arrives inside it (the renames that put a set of outputs in place) to its end, so that a
set is never left half renamed. Nothing here is imported by library code unless outputs are written.
"""

from __future__ import annotations

import atexit
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

#: exit status and stderr line of each handled signal (128 + the signal number, as a shell)
EXIT = {signal.SIGINT: (130, "berth: interrupted"), signal.SIGTERM: (143, "berth: terminated")}


class Interrupted(BaseException):
    """SIGINT or SIGTERM (``signum``), raised like :class:`KeyboardInterrupt`: no ``except
    Exception`` swallows it."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


_state = {"installed": False, "raised": None, "pending": None, "held": 0, "lost": None,
          "interrupting": None}


def _exception(signum: int) -> BaseException:
    return Interrupted(signum)


def _handler(signum: int, frame) -> None:
    if _state["raised"] is not None:
        return  # a second signal while the first one's clean-up runs: let it finish
    if _state["held"]:
        _state["pending"] = _state["pending"] or signum
        return
    _state["raised"] = _state["interrupting"] = signum
    signal.setitimer(signal.ITIMER_REAL, 0)  # a lost one's return is this one
    raise _exception(signum)


def _unraisable(unraisable) -> None:
    """An interrupt raised inside a callback that Python cannot raise from (a weakref's, a
    ctypes one's such as llvmlite's object-cache notification) was printed as "Exception
    ignored in ..." with its traceback, and lost: raise it again from SIGALRM a moment later
    (raised now, it would be raised inside this hook; lost again, it comes back here)."""
    if isinstance(unraisable.exc_value, Interrupted):
        _state["lost"] = unraisable.exc_value.signum
        signal.setitimer(signal.ITIMER_REAL, 0.005)
        _state["raised"] = None
        return
    if _state["interrupting"] is not None:
        return  # a finalizer the interrupt cut short, failing again: a consequence, not news
    _previous_hook(unraisable)


def _alarm(signum: int, frame) -> None:
    lost, _state["lost"] = _state["lost"], None
    if lost is not None:
        _handler(lost, frame)


def _disarm() -> None:
    """At exit: no lost interrupt may come back while the interpreter shuts down."""
    signal.setitimer(signal.ITIMER_REAL, 0)
    signal.signal(signal.SIGALRM, signal.SIG_IGN)


_previous_hook = sys.unraisablehook


def install() -> None:
    """Handle SIGINT and SIGTERM as described above (main thread only). Their handlers go in
    last, so that a signal arriving meanwhile finds the rest in place; the caller must be ready
    for :class:`Interrupted` from the moment it calls this."""
    signal.signal(signal.SIGALRM, _alarm)
    sys.unraisablehook = _unraisable
    atexit.register(_disarm)
    _state["installed"] = True
    for signum in EXIT:
        signal.signal(signum, _handler)


def status(exc: BaseException) -> tuple[int, str]:
    """The exit status and stderr line for an interrupt (KeyboardInterrupt: SIGINT)."""
    return EXIT[exc.signum if isinstance(exc, Interrupted) else signal.SIGINT]


@contextmanager
def held() -> Iterator[None]:
    """Defer SIGINT and SIGTERM to the end of the block (then raised as usual). Without
    :func:`install` (berth used as a library, tests) the handlers are swapped in for the block
    when called from the main thread; elsewhere the block runs as it is."""
    swapped = {}
    if not _state["installed"] and threading.current_thread() is threading.main_thread():
        for signum in EXIT:
            swapped[signum] = signal.signal(signum, _handler)
    _state["held"] += 1
    try:
        yield
    finally:
        _state["held"] -= 1
        pending = _state["pending"] if not _state["held"] else None
        if pending is not None:
            _state["pending"] = None
        for signum, old in swapped.items():
            signal.signal(signum, old)
        if pending is not None:
            if _state["installed"]:
                _state["raised"] = _state["interrupting"] = pending
            raise _exception(pending)


def signalled() -> int | None:
    """The signal :func:`install`'s handler raised for, if it did."""
    return _state["raised"]


def reset() -> None:
    """Forget a signal already raised (for the next command in the same process: tests)."""
    _state.update(raised=None, pending=None, lost=None, interrupting=None)
