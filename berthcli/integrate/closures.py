"""numba's on-disk cache for the kernels a factory compiles per model (:func:`driver.kernel`,
:func:`fixed.scheme`, :func:`reference.reference`).

numba keys a cached closure on the pickled contents of its cells, and a cell holding a
compiled function pickles with that dispatcher's per-process uuid: the key never matched in a
new process, so every command compiled its driver afresh (~18 s) and appended another copy to
the cache. Here a cell is keyed by what it is: a compiled function by its module and qualified
name (and its own cells, for another closure of the factory), anything else by its repr. Names
suffice because the cache folder is keyed on the numerical sources (:mod:`berthcli.models`).
"""

from __future__ import annotations

import hashlib
from typing import Any

from numba import njit
from numba.core.caching import FunctionCache


def _describe(value: Any, seen: frozenset[int] = frozenset()) -> str:
    """A description of a closure cell that is the same in every process."""
    py_func = getattr(value, "py_func", None)
    if py_func is None:
        return repr(value)
    name = f"{py_func.__module__}.{py_func.__qualname__}"
    if id(py_func) in seen or not py_func.__closure__:
        return name
    inner = seen | {id(py_func)}
    return f"{name}({', '.join(_describe(c.cell_contents, inner) for c in py_func.__closure__)})"


class ClosureCache(FunctionCache):
    """numba's function cache with the closure's cells keyed by :func:`_describe`."""

    def _index_key(self, sig, codegen):
        cells = ", ".join(_describe(c.cell_contents) for c in self._py_func.__closure__ or ())
        code = hashlib.sha256(self._py_func.__code__.co_code).hexdigest()
        return (sig, codegen.magic_tuple(), (code, hashlib.sha256(cells.encode()).hexdigest()))


def closure_njit(**options: Any):
    """``numba.njit(**options)`` for a function defined inside a factory: with ``cache=True``
    its machine code is found again by the next process (:class:`ClosureCache`)."""
    cache = options.pop("cache", False)

    def wrap(fn):
        dispatcher = njit(**options)(fn)
        if cache:
            dispatcher._cache = ClosureCache(dispatcher.py_func)
        return dispatcher

    return wrap
