"""Versions of what produced a number: Python and the packages berth's numerics run on.

A calibration is reproducible byte for byte only with the same versions (a floating-point
change in numpy, scipy or numba moves a PSO's path), so the parameter file records them.
"""

from __future__ import annotations

import platform

NUMERICS = ("numpy", "scipy", "numba", "pyswarms")  # what a calibration's numbers depend on


def versions(packages: tuple[str, ...] = NUMERICS) -> dict[str, str]:
    """{package: version} of ``packages`` (``"not installed"`` for a missing one) and Python."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in packages:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    out["python"] = platform.python_version()
    return out
