"""berth: calibrate and validate a real-time lumped parameter model (LPM) of spacecraft berthing.

Source: Ferrauto et al., "Modelling and real-time simulation of spacecraft berthing", IAC 2025.

Under an address-space or data limit (``ulimit -v``, ``ulimit -d``), importing the package sets
``OPENBLAS_NUM_THREADS`` and ``MKL_NUM_THREADS`` to 1 unless the environment sets them (before
numpy is loaded, when it is not yet): each OpenBLAS thread maps a 32 MiB buffer when the
library loads, and a buffer that cannot be mapped is retried for ever (``berth simulate`` under
``ulimit -v 450000`` hung in ``blas_thread_init``). berth's matrices are small, so one thread
costs nothing; without a limit the default is left alone, since the last bits of a least-squares
polish depend on the BLAS thread count (the shipped calibrations are remade byte for byte with
it). Campaign workers always get one thread (:mod:`berthcli.campaign.engine`).
"""


def _bound_blas_threads() -> None:
    """One BLAS thread under a memory limit (see the module docstring)."""
    import os

    try:
        import resource
    except ImportError:  # pragma: no cover - not a POSIX system
        return
    if any(resource.getrlimit(r)[0] != resource.RLIM_INFINITY
           for r in (resource.RLIMIT_AS, resource.RLIMIT_DATA)):
        for name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(name, "1")


_bound_blas_threads()

__version__ = "0.1.0"
