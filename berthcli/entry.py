"""The ``berth`` executable: signal handling first, then :func:`berthcli.cli.main`.

This module imports nothing heavy, so that SIGINT and SIGTERM are handled within milliseconds of
the interpreter starting (before typer, numpy and the rest load): from then on Ctrl-C is
``berth: interrupted`` and exit 130, SIGTERM ``berth: terminated`` and exit 143, never a
traceback or a death by the raw signal. A signal in the interpreter's own start-up, before any
berth code runs, ends the process as it ends any program. Once the exit status is known, both
signals are ignored, so that the interpreter's teardown cannot be cut short either.

Closed standard streams (``1>&-``) are reopened on /dev/null first, so that no file berth opens
later gets descriptor 1 and receives what was meant for stdout; the CLI then refuses to print a
result on a closed stdout (:mod:`berthcli.cli`).
"""

from __future__ import annotations

import os
import signal
import sys

from berthcli import interrupts


def _reopen_closed_streams() -> None:
    """fd 0, 1 or 2 closed at start: put /dev/null there and mark the stream closed."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            null = os.open(os.devnull, os.O_RDWR)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)
            if fd == 1:
                from berthcli import cli_streams

                cli_streams.mark_closed()
                sys.stdout = None  # the CLI's guard says "stdout: closed" when a result is due
            elif fd == 2:
                sys.stderr = open(os.devnull, "w")  # noqa: SIM115 - nowhere to report to


def _silence_stdout() -> None:
    """After a failed write to stdout (a closed pipe): the interpreter's final flush of what is
    still buffered would fail again and print a traceback; send it to /dev/null instead."""
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.close(null)
    except OSError:
        pass


def _ignore_signals() -> None:
    """From here on only the exit status is decided: ignore SIGINT and SIGTERM (an ignored
    signal stays ignored through the interpreter's teardown, which resets handled ones to the
    default, so that a signal reaching one of numpy's threads then would kill the process)."""
    for signum in interrupts.EXIT:
        signal.signal(signum, signal.SIG_IGN)


def run() -> None:
    """Entry point of the ``berth`` script and ``python -m berthcli``."""
    code: int = 1
    try:
        try:
            interrupts.install()  # a signal may arrive from here on: inside the try
            _reopen_closed_streams()
            from berthcli.cli import main

            main()
        finally:
            _ignore_signals()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except (KeyboardInterrupt, interrupts.Interrupted) as exc:
        _ignore_signals()
        code, line = interrupts.status(exc)
        try:
            print(line, file=sys.stderr)
        except (OSError, ValueError, AttributeError):
            pass
    from berthcli import cli_streams

    if cli_streams.stdout_failed():
        _silence_stdout()
    sys.exit(code)
