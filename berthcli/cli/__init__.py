"""The ``berth`` command line: options in, :mod:`berthcli.api` calls out, exit codes (docs/cli.md).

Nothing here computes anything. Heavy modules (numpy, scipy, numba, matplotlib) are imported
inside the commands so that ``berth --help`` stays instant.

Exit codes: 0 success; 2 bad input or usage (one line on stderr); 1 a computation that failed.
"""

from __future__ import annotations

from berthcli.cli.core import app, main

__all__ = ["app", "main"]
