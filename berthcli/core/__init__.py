"""Pure numerics of berth: model right-hand sides, integrators, metrics and fits. No I/O.

Importing this package keys numba's cache of the compiled functions on the numerical sources.
numba keys a cached function on its own file only, so an edit to a callee in another file (the
friction law, say) would leave the kernel running stale machine code; here the cache folder is
``$BERTH_CACHE_DIR/numba/<sha256 of every .py file of this package>`` (default
``~/.cache/berth``), so any edit to the numerics selects a new, empty folder. This is done
through ``NUMBA_CACHE_DIR``, before numba is imported (or through ``numba.config`` if it
already is), so it overrides a ``NUMBA_CACHE_DIR`` of the environment.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path


def numerics_hash() -> str:
    """sha256 over the names and contents of the numerical sources (this package's .py files)."""
    h = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def numba_cache_dir() -> Path:
    base = os.environ.get("BERTH_CACHE_DIR") or Path(
        os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "berth"
    return Path(base) / "numba" / numerics_hash()[:16]


def _key_numba_cache() -> None:
    folder = str(numba_cache_dir())
    if "numba" in sys.modules:  # already configured from the environment: set it directly
        from numba.core import config

        config.CACHE_DIR = folder
    os.environ["NUMBA_CACHE_DIR"] = folder


_key_numba_cache()
