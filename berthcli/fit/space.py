"""The swarm's search space: which parameters vary, their bounds and scaling, and the entries
of the model's compiled vector they fill (paper Section 4; docs/models.md)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from berthcli.errors import BerthError
from berthcli.io.config import (
    CalibrationSettings,
    ExtendedSettings,
    Scenario,
)
from berthcli.models.params import (
    CX,
    CY,
    CZ,
    EXTENDED_ARM,
    GRASP,
    KX,
    KY,
    KZ,
    MATRIX_ARM,
    PAPER_ARM,
    ExtendedArm,
    Parameter,
    member_index,
)


@dataclass(frozen=True)
class Space:
    """A PSO search space: the varying :class:`~berthcli.models.params.Parameter` objects, in
    search order, and the entries of the model's compiled vector they fill."""

    model: str  # "paper" | "extended"
    parameters: tuple[Parameter, ...]
    columns: np.ndarray  # indices into the model's parameter vector
    arm: ExtendedArm | None = None  # the extended arm the varying parameters replace parts of

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def units(self) -> tuple[str, ...]:
        return tuple(p.unit for p in self.parameters)

    @property
    def lower(self) -> np.ndarray:
        """The bounds in search coordinates."""
        return np.array([p.to_search(p.lower) for p in self.parameters])

    @property
    def upper(self) -> np.ndarray:
        return np.array([p.to_search(p.upper) for p in self.parameters])

    def values(self, x: np.ndarray) -> np.ndarray:
        """Physical values of search coordinates ``x`` (one row per particle, or one vector)."""
        x = np.asarray(x, dtype=np.float64)
        return np.stack([p.from_search(x[..., i]) for i, p in enumerate(self.parameters)],
                        axis=-1)

    def coordinates(self, values: np.ndarray) -> np.ndarray:
        values = np.asarray(values, dtype=np.float64)
        return np.stack([p.to_search(values[..., i]) for i, p in enumerate(self.parameters)],
                        axis=-1)

    def value_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return (np.array([p.lower for p in self.parameters]),
                np.array([p.upper for p in self.parameters]))


def paper_space(settings: CalibrationSettings, free_running: bool = False) -> Space:
    """(k_RX, c_RX, k_RY, c_RY, k_RZ, c_RZ), the paper's order and scaling (Section 4); free
    running, the paper model runs as the extended one with zero offsets, its arm as K_t, C_t."""
    if free_running:
        from berthcli.models import extended as xm

        columns = [xm.KT, xm.CT, xm.KT + 1, xm.CT + 1, xm.KT + 2, xm.CT + 2]
    else:
        columns = [KX, CX, KY, CY, KZ, CZ]
    parameters = tuple(
        Parameter(name, settings.scale * lo, settings.scale * lo, settings.scale * hi, vary=True,
                  scale=settings.scale)
        for name, lo, hi in zip(PAPER_ARM, settings.lower, settings.upper, strict=True))
    return Space("paper", parameters, np.array(columns))


def extended_space(ext: ExtendedSettings) -> Space:
    """(K_t, C_t, K_r, C_r) x (x, y, z) at the arm's action point, or for the matrix arm the
    scales (K_scale, C_scale) x (tx ... rz) of the multibody arm's 6 x 6 matrices; then the
    grasp's (K_g, C_g) x (x, y, z) when the settings calibrate it. log10 search when the
    settings ask (the ranges span decades)."""
    from berthcli.models import extended as xm

    starts = {"K_t": xm.KT, "C_t": xm.CT, "K_r": xm.KR, "C_r": xm.CR, "K_scale": xm.KS,
              "C_scale": xm.CS, "K_g": xm.KG, "C_g": xm.CG}
    names = (MATRIX_ARM if ext.arm.matrix else EXTENDED_ARM) + (GRASP if ext.grasp else ())
    parameters, columns = [], []
    for name in names:
        group = name.split(",")[0]
        lo, hi = ext.bounds[group]
        parameters.append(Parameter(name, lo, lo, hi, vary=True, log=ext.log))
        columns.append(starts[group] + member_index(name))
    return Space("extended", tuple(parameters), np.array(columns), ext.arm)


def space_for(scenario: Scenario, model: str) -> Space:
    if model == "extended":
        if scenario.extended is None:
            raise BerthError(f"{scenario.path}: --model extended needs an [extended] section")
        return extended_space(scenario.extended)
    return paper_space(scenario.calibration, scenario.contact.penetration == "model")
