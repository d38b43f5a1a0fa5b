"""Physics only: the LPMs' right-hand sides, friction law, contact law and parameter layouts.

Every compiled function of berth (here and in :mod:`berthcli.integrate`) uses :data:`JIT`:
numba's on-disk cache and numpy's error model. Importing this package keys that cache on the
numerical sources: numba keys a cached function on its own file only, so an edit to a callee in
another file (the friction law, say) would leave the kernel running stale machine code; here the
cache folder is ``$BERTH_CACHE_DIR/numba/<sha256 of every .py file of models/ and
integrate/>`` (default ``~/.cache/berth``), so any edit to the numerics selects a new, empty
folder. This is done through ``NUMBA_CACHE_DIR`` before numba is imported (or through
``numba.config`` if it already is), so it overrides a ``NUMBA_CACHE_DIR`` of the environment.
The folders of other sources are removed once unused for 30 days (:func:`_remove_stale`).
"""

from __future__ import annotations

import hashlib
import os
import sys
import warnings
from pathlib import Path

JIT = {"cache": True, "error_model": "numpy"}
# The models by name, each a module ending with its compiled interface ``BUNDLE``
# (berthcli/models/interface.py): a new model is a new module and its line here. "jaws" is
# the free-running clamps (either LPM runs through it then, the paper's with zero offsets).
MODELS = {
    "paper": "berthcli.models.paper",
    "extended": "berthcli.models.extended",
    "jaws": "berthcli.models.jaws",
    "links": "berthcli.models.links",
    "rigid_pads": "berthcli.models.rigid_pads",
}
NUMERICS = ("models", "integrate")  # the packages whose sources the cache is keyed on


def compiled(model):
    """The compiled interface of a model given by name (or the interface itself)."""
    if not isinstance(model, str):
        return model
    import importlib

    return importlib.import_module(MODELS[model]).BUNDLE


def numerics_hash() -> str:
    """sha256 over the names and contents of the numerical sources."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for package in NUMERICS:
        for path in sorted((root / package).glob("*.py")):
            h.update(f"{package}/{path.name}".encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def numba_cache_dir() -> Path:
    base = os.environ.get("BERTH_CACHE_DIR") or Path(
        os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "berth"
    return Path(base) / "numba" / numerics_hash()[:16]


STALE_DAYS = 30  # a cache folder of other sources untouched this long is removed


def _remove_stale(folder: Path) -> None:
    """Remove the cache folders of other numerical sources (an earlier berth, an edit) that no
    run has used in :data:`STALE_DAYS` days; done only when ``folder`` is new, i.e. once per
    new source version. Every run touches its folder, so one another checkout uses is kept."""
    import re
    import shutil
    import time

    cutoff = time.time() - STALE_DAYS * 86400
    try:
        siblings = [p for p in folder.parent.iterdir()
                    if p != folder and p.is_dir() and re.fullmatch(r"[0-9a-f]{16}", p.name)]
    except OSError:
        return
    for old in siblings:
        try:
            unused = old.stat().st_mtime < cutoff
        except OSError:
            continue
        if unused:
            shutil.rmtree(old, ignore_errors=True)


def _key_numba_cache() -> None:
    path = numba_cache_dir()
    try:
        os.utime(path)  # used now (see _remove_stale)
    except FileNotFoundError:
        _remove_stale(path)
    except OSError:
        pass
    folder = str(path)
    if "numba" in sys.modules:  # already configured from the environment: set it directly
        from numba.core import config

        config.CACHE_DIR = folder
    os.environ["NUMBA_CACHE_DIR"] = folder


_key_numba_cache()

# numba's parallel layer takes a multiprocessing lock (a semaphore in /dev/shm) while it starts
# its threads, against a fork in the middle of that; when the semaphore cannot be made (a
# read-only /dev/shm, RLIMIT_FSIZE) it proceeds without and warns on stderr in eight lines.
# berth starts the layer once per process and forks nothing meanwhile: the warning says nothing.
warnings.filterwarnings("ignore", message="Could not obtain multiprocessing lock")
