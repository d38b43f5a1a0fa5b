"""Where an input file named on the command line is: one resolver for every bundled input.

A relative path that does not exist from the current folder but does from the project's folder
is the project's: ``--scenario configs/paper_3mms.toml``, ``--params
configs/calibrated_1mms.toml``, ``--map configs/maps/adams_tab.toml`` and a TRACE
``reference_data/mb_1mms.csv`` work from any folder, as the default scenario does; a file of
that name in the current folder wins.
"""

from __future__ import annotations

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


def find_input(path: Path | str) -> Path:
    """``path`` as given when it exists (or is absolute), else the project's file of that
    relative name when there is one, else ``path`` (whose reader then says it is missing)."""
    path = Path(path)
    try:
        if path.is_absolute() or path.exists():
            return path
        shipped = REPO_ROOT / path
        return shipped if shipped.is_file() else path
    except OSError:  # a name the file system cannot hold: the reader says so
        return path
