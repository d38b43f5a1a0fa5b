"""The ``berth`` command line: options in, :mod:`berthcli.api` calls out, exit codes (docs/cli.md).

Nothing here computes anything. Heavy modules (numpy, scipy, numba, matplotlib) are imported
inside the commands so that ``berth --help`` stays instant.

Exit codes: 0 success; 2 bad input or usage (one line on stderr); 1 a computation that failed.

:mod:`berthcli.cli.core` holds the app, its root options, the shared option types and parsers,
the output helpers and :func:`main`. Each other module holds related commands and registers them
on the app when imported: ``traces`` (import, fit-contact), ``model`` (inspect, init),
``calibrate`` (calibrate, identify),
``run`` (simulate, realtime, export fmu), ``orbit``, ``reference``, ``campaign``, ``mission``
and ``validate``. They are imported here in the order of ``berth --help``: typer lists the
commands in the order they were registered, the commands (``berth NAME``) first, then the
groups (``berth NAME SUB``).
"""

from __future__ import annotations

from berthcli.cli.core import app, main

# in the order of berth --help, not sorted
# isort: off
from berthcli.cli import (  # noqa: F401 - each registers its commands on the app
    traces,
    model,
    calibrate,
    run,
    orbit,
    reference,
    campaign,
    mission,
    validate,
)
# isort: on

__all__ = ["app", "main"]
