"""Where an input file named on the command line is: one resolver for every bundled input.

The bundled data, the repository's top-level ``configs/`` and ``reference_data/``, are package
data: pyproject.toml maps them onto the packages ``berthcli._bundled.configs`` and
``berthcli._bundled.reference_data``, so a wheel installs them under ``berthcli/_bundled/`` and
an editable install's finder points those names at the checkout's folders. Either way they are
read through :mod:`importlib.resources`, and the two folders stay siblings, so the relative
references inside the scenario files (``trace = "../reference_data/mb_1mms.csv"``) hold.

A relative path that does not exist from the current folder but names a bundled file is the
bundled one: ``--scenario configs/paper_3mms.toml``, ``--params configs/calibrated_1mms.toml``,
``--map configs/maps/adams_tab.toml`` and a TRACE ``reference_data/mb_1mms.csv`` work from any
folder, as the default scenario does; a file of that name in the current folder wins. A bundled
file is recorded (:func:`bundled_name`) by that same name, wherever the package is installed.
"""

from __future__ import annotations

import functools
from pathlib import Path, PurePosixPath

# the bundled folders, as the repository and the recorded paths name them, and their packages
BUNDLED_PACKAGES = {
    "configs": "berthcli._bundled.configs",
    "reference_data": "berthcli._bundled.reference_data",
}


@functools.cache
def bundled_root() -> Path:
    """The folder that holds the bundled ``configs/`` and ``reference_data/`` side by side:
    the checkout (editable install) or ``berthcli/_bundled`` (a wheel's install). A loader
    that does not serve real files (a zip) gets both copied to a temporary folder once, so
    that the scenario files' relative references still hold."""
    from importlib.resources import files

    folders = {name: files(package) for name, package in BUNDLED_PACKAGES.items()}
    if all(isinstance(f, Path) for f in folders.values()):
        parents = {Path(f).resolve().parent for f in folders.values()}
        if len(parents) == 1:
            return parents.pop()
    return _extracted(folders)


def _extracted(folders) -> Path:
    """The bundled folders copied out of a loader that holds them elsewhere than in files."""
    import atexit
    import shutil
    import tempfile

    root = Path(tempfile.mkdtemp(prefix="berth-bundled-"))
    atexit.register(shutil.rmtree, root, ignore_errors=True)
    stack = [(folder, root / name) for name, folder in folders.items()]
    while stack:
        source, target = stack.pop()
        target.mkdir(parents=True, exist_ok=True)
        for entry in source.iterdir():
            if entry.is_dir():
                stack.append((entry, target / entry.name))
            elif not entry.name.endswith((".py", ".pyc")):
                (target / entry.name).write_bytes(entry.read_bytes())
    return root


def _bundled_parts(relative: Path | str) -> tuple[str, ...] | None:
    """The parts of a relative path that names a bundled file (``configs/...`` or
    ``reference_data/...``, no ``..``), else None."""
    path = Path(relative)
    parts = path.parts
    if (path.is_absolute() or len(parts) < 2 or parts[0] not in BUNDLED_PACKAGES
            or ".." in parts):
        return None
    return parts


def bundled(relative: Path | str) -> Path:
    """The real path of a file shipped with berth, named as in the repository:
    ``bundled("configs/paper_1mms.toml")``, ``bundled("reference_data/mb_1mms.csv")``."""
    parts = _bundled_parts(relative)
    if parts is None:
        raise ValueError(f"{relative}: not a bundled file (configs/... or reference_data/...)")
    return bundled_root().joinpath(*parts)


def bundled_name(path: Path | str) -> str | None:
    """``configs/paper_1mms.toml`` for a bundled file, wherever berth is installed (the name
    :func:`bundled` and :func:`find_input` take back); None for any other file."""
    try:
        resolved = Path(path).resolve()
        root = bundled_root()
    except (OSError, RuntimeError):
        return None
    for name in BUNDLED_PACKAGES:
        try:
            inner = resolved.relative_to(root / name)
        except ValueError:
            continue
        return str(PurePosixPath(name, *inner.parts))
    return None


def find_input(path: Path | str) -> Path:
    """``path`` as given when it exists (or is absolute), else the bundled file of that
    relative name when there is one, else ``path`` (whose reader then says it is missing)."""
    path = Path(path)
    try:
        if path.is_absolute() or path.exists():
            return path
        if _bundled_parts(path) is None:
            return path
        shipped = bundled(path)
        return shipped if shipped.is_file() else path
    except OSError:  # a name the file system cannot hold: the reader says so
        return path
