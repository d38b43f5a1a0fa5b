"""berth: calibrate and validate a real-time lumped parameter model (LPM) of spacecraft berthing.

Source: Ferrauto et al., "Modelling and real-time simulation of spacecraft berthing", IAC 2025.

Importing the package sets ``OPENBLAS_NUM_THREADS`` and ``MKL_NUM_THREADS`` to 1 unless the
environment sets them (before numpy is loaded, when it is not yet): berth's linear algebra is
on matrices of at most a few thousand by 40, where BLAS threads gain nothing, and each OpenBLAS
thread maps a 32 MiB buffer when the library loads; under an address-space limit a buffer that
cannot be mapped is retried for ever (``berth simulate`` under ``ulimit -v 450000`` hung in
``blas_thread_init``). Campaign workers get the same (:mod:`berthcli.campaign.engine`).
"""

import os as _os

for _name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_name, "1")

__version__ = "0.1.0"
