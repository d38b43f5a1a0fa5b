"""How well a model run reproduces its reference (paper Section 4): R² of positions, velocities
and clamp forces body by body and axis by axis, the net clamp force, the deformation channels'
R² and NRMSE, over the paper's 25 ms window and longer horizons."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from berthcli.errors import BerthError
from berthcli.fit.metrics import DEFORMATION_NAMES, deformation_scores, mean_defined, r2
from berthcli.io.traces import Trace


@dataclass(frozen=True)
class Scores:
    """R² of one model run against one reference trace (paper Section 4).

    ``positions`` and ``velocities`` hold 9 values each (chaser, target, ee; x y z), ``forces``
    2 (sx, dx); NaN where the reference channel has no variance (R² undefined).
    """

    trace: Path | None
    t0: float
    t1: float
    samples: int
    positions: np.ndarray
    velocities: np.ndarray
    forces: np.ndarray
    x_n: float  # R² of the net clamp force X_n = F_sx - F_dx (meaningful free-running)
    deformation: dict[str, np.ndarray]  # r2, nrmse, range (m), scored: 6 each (fit.metrics)

    @property
    def mean_displacement(self) -> float | None:
        """The paper's mean r of displacements (Table 7): mean over the defined positions."""
        return mean_defined(self.positions)

    @property
    def mean_velocity(self) -> float | None:
        return mean_defined(self.velocities)

    @property
    def worst_deformation(self) -> tuple[float | None, str]:
        """The largest NRMSE of a scored deformation channel, and its name."""
        nrmse = np.where(self.deformation["scored"], self.deformation["nrmse"], np.nan)
        if np.all(np.isnan(nrmse)):
            return None, ""
        i = int(np.nanargmax(nrmse))
        return float(nrmse[i]), DEFORMATION_NAMES[i]


def score(reference: Trace, model: Trace) -> Scores:
    """R² per body x axis (positions, velocities) and per clamp (normal force), on the
    reference's time grid.

    Positions are compared as displacements from t0. Both traces start from the reference's
    absolute positions at t0, so this is the R² of the absolute positions the paper plots, without
    the rounding of a 2.9 m offset on a micrometre signal.
    """
    if model.t.shape != reference.t.shape or not np.allclose(model.t, reference.t, rtol=0,
                                                             atol=1e-12):
        raise BerthError(f"{reference.path}: the model run is not on the reference's time grid")
    ref, lpm = reference.state_matrix(), model.state_matrix()
    states = r2(ref, lpm)
    t0, t1 = reference.span
    f_ref, f_lpm = reference.normal_forces(), model.normal_forces()
    return Scores(
        trace=reference.path,
        t0=t0,
        t1=t1,
        samples=len(reference),
        positions=states[:9],
        velocities=states[9:],
        forces=r2(f_ref, f_lpm),
        x_n=float(r2(f_ref[:, 0] - f_ref[:, 1], f_lpm[:, 0] - f_lpm[:, 1])),
        deformation=deformation_scores(ref, lpm),
    )


SHORT = 0.025  # s: the paper's window (Section 4.1)
HORIZONS = (SHORT, 0.1, 0.5)  # s: the paper's window, an intermediate, the long traces


def horizon_scores(reference: Trace, model: Trace,
                   horizons: tuple[float, ...] = HORIZONS) -> dict[float, Scores]:
    """:func:`score` over each horizon from t0 the reference covers (to half a sample)."""
    t = reference.t
    step = float(np.min(np.diff(t)))
    out = {}
    for h in horizons:
        end = t[0] + h
        if end > t[-1] + 0.5 * step:
            continue
        n = int(np.searchsorted(t, end + 0.5 * step))
        out[h] = score(reference.window(t[0], t[n - 1]), model.window(t[0], t[n - 1]))
    return out


def long_trace(trace: Trace, horizons: tuple[float, ...] = HORIZONS) -> Trace | None:
    """The trace itself when it covers the longest horizon, else its ``<stem>_long.csv``
    sibling (the bundled traces' naming), else None."""
    if trace.t[-1] - trace.t[0] >= max(horizons) - 1e-9:
        return trace
    if trace.path is None:
        return None
    sibling = Path(trace.path).with_name(Path(trace.path).stem + "_long.csv")
    if not sibling.is_file():
        return None
    from berthcli.io.traces import read_trace

    return read_trace(sibling)
