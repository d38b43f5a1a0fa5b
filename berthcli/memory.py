"""Memory: a command refused up front under an address-space limit below what it needs, and a
failed allocation turned into one line naming the limit (exit code 1, docs/cli.md)."""

from __future__ import annotations

from berthcli.errors import ComputationError

MiB = 1 << 20
#: Address space (bytes) a command needs at least, measured on the bundled inputs with the JIT
#: cache (ulimit -v at which it still succeeds) and when compiling the kernels afresh (VmPeak),
#: then about 1.4x for other machines' libraries and thread counts. Below it the failure would
#: come from a native library (LLVM aborting, OpenBLAS retrying for ever, a segfault), which
#: no Python handler sees, so the command is refused up front instead.
#: - light: numpy and scipy only (import, fit-contact, orbit propagate, inspect, init; succeed
#:   from 265 MiB);
#: - kernels: numba's kernels and their JIT (simulate 454 MiB, calibrate 472 MiB with the
#:   cache; compiling the kernels afresh peaks at 678 MiB);
#: - reports: the kernels, every solver and matplotlib (validate 564 MiB with the cache).
FLOORS = {"light": 384 * MiB, "kernels": 1024 * MiB, "reports": 1280 * MiB}
#: The floor of each command, checked before its options are parsed (some options' limits live
#: in modules that load numpy or numba); a group's is its lightest subcommand's, each
#: subcommand's own is checked again by its api function.
COMMAND_FLOORS = {
    "import": "light", "fit-contact": "light", "inspect": "light", "init": "light",
    "orbit": "light", "calibrate": "kernels",
    "identify": "kernels", "simulate": "kernels", "realtime": "kernels", "export": "kernels",
    "reference": "kernels", "campaign": "kernels", "validate": "reports", "mission": "reports",
}  # fmt: skip
#: Address space kept free when a trace is read (the kernels, their JIT and the run's arrays
#: come after it).
READ_RESERVE = 512 * MiB


def address_space_limit() -> int | None:
    """The soft RLIMIT_AS (``ulimit -v``) in bytes, None when unlimited or unknown."""
    try:
        import resource
    except ImportError:  # pragma: no cover - not a POSIX system
        return None
    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    return None if soft == resource.RLIM_INFINITY or soft < 0 else int(soft)


def address_space_used() -> int | None:
    """This process's mapped address space in bytes (Linux ``/proc/self/statm``), else None."""
    import os

    try:
        with open("/proc/self/statm", "rb") as fh:
            pages = int(fh.read().split()[0])
    except (OSError, ValueError, IndexError):
        return None
    return pages * os.sysconf("SC_PAGE_SIZE")


def size_text(nbytes: float) -> str:
    """A size for a message: ``1.5 GiB``, ``439 MiB``, ``98 KiB``."""
    if nbytes >= 1 << 30:
        return f"{nbytes / (1 << 30):.3g} GiB"
    return f"{nbytes / MiB:.0f} MiB" if nbytes >= MiB else f"{nbytes / 1024:.0f} KiB"


def limit_text() -> str:
    """What bounds the memory, for a message: the address-space limit, else none."""
    limit = address_space_limit()
    if limit is None:
        return "no address-space limit: the machine's memory is exhausted"
    return f"address-space limit {size_text(limit)}, ulimit -v"


def out_of_memory(exc: BaseException, doing: str) -> ComputationError | None:
    """The one-line error for an allocation that failed while ``doing`` (a MemoryError, or a
    native library or file mapping refused for lack of memory: ENOMEM, "failed to map
    segment"), naming the limit; None for any other exception. ``main()`` may map what no
    command caught with it: ``out_of_memory(exc, "running berth")``."""
    import errno

    text = str(exc)
    failed = isinstance(exc, MemoryError) or (
        isinstance(exc, OSError) and exc.errno == errno.ENOMEM) or (
        isinstance(exc, ImportError | OSError)
        and any(s in text for s in ("failed to map segment", "annot allocate memory")))
    if not failed and isinstance(exc, ImportError | OSError) and "shared object" in text:
        if address_space_limit() is not None:  # dlopen's mmap failed (llvmlite says no more)
            return ComputationError(f"out of memory while {doing}: a shared library could not "
                                    f"be loaded under the {limit_text()}")
    if not failed:
        return None
    return ComputationError(f"out of memory while {doing} ({limit_text()})")


class memory_guard:
    """``with memory_guard("simulating"):`` turns a failed allocation inside (see
    :func:`out_of_memory`) into a :class:`ComputationError`; anything else passes through."""

    def __init__(self, doing: str) -> None:
        self.doing = doing

    def __enter__(self) -> memory_guard:
        return self

    def __exit__(self, kind, exc, tb) -> bool:
        if exc is not None and isinstance(exc, MemoryError | OSError | ImportError):
            error = out_of_memory(exc, self.doing)
            if error is not None:
                raise error from None
        return False


def require_address_space(kind: str, doing: str) -> None:
    """Refuse, as out of memory, to start work of ``kind`` (a key of :data:`FLOORS`) under an
    address-space limit below its floor: what would fail there fails in native code."""
    limit = address_space_limit()
    if limit is not None and limit < FLOORS[kind]:
        raise ComputationError(
            f"out of memory while {doing}: the address-space limit is {size_text(limit)} "
            f"(ulimit -v); this needs at least {size_text(FLOORS[kind])} ({_NEEDS[kind]})")


_NEEDS = {"light": "numpy and scipy", "kernels": "numpy, scipy and numba's compiled kernels",
          "reports": "the compiled kernels, every solver and matplotlib"}


def require_command_floor(command: str | None, args: list[str]) -> None:
    """:func:`require_address_space` for a command of :data:`COMMAND_FLOORS` about to parse its
    options (``args``; nothing for ``--help``)."""
    kind = COMMAND_FLOORS.get(command or "")
    if kind is not None and not {"--help", "-h"} & set(args):
        require_address_space(kind, f"starting berth {command}")


def require_headroom(nbytes: float, doing: str, reserve: int = 0) -> None:
    """Refuse, as out of memory, an allocation of ``nbytes`` that the address-space limit
    cannot hold beside what is mapped already and ``reserve`` bytes for what follows."""
    limit, used = address_space_limit(), address_space_used()
    if limit is None or used is None:
        return
    free = limit - used - reserve
    if nbytes > free:
        raise ComputationError(
            f"out of memory while {doing}: it needs {size_text(nbytes)}, and the "
            f"address-space limit {size_text(limit)} (ulimit -v) leaves "
            f"{size_text(max(free, 0))} beside the {size_text(used)} in use"
            + (f" and {size_text(reserve)} kept for the run" if reserve else ""))
