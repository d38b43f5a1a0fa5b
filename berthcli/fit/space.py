"""The swarm's search space: which parameters vary, their bounds and scaling, and the entries
of the model's compiled vector they fill (paper Section 4; docs/models.md)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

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
    EXTENDED,
    KX,
    KY,
    KZ,
    PAPER_ARM,
    ExtendedArm,
    Parameter,
)


@dataclass(frozen=True)
class Space:
    """A PSO search space: the varying :class:`~berthcli.models.params.Parameter` objects, in
    search order, and the entries of the model's compiled vector they fill."""

    model: str  # "paper" | "extended"
    parameters: tuple[Parameter, ...]
    columns: np.ndarray  # indices into the model's parameter vector
    arm: ExtendedArm | None = None  # the extended arm the varying parameters replace parts of
    fixed: tuple[Parameter, ...] = ()  # held at their values (--fix): written, not searched
    fixed_columns: tuple[int, ...] = ()
    rebounded: tuple[str, ...] = ()  # names whose bounds --bounds set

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

    def with_fixed(self, base: np.ndarray) -> np.ndarray:
        """The model's parameter vector with the fixed parameters' values in place."""
        out = np.array(base, dtype=np.float64)
        for column, p in zip(self.fixed_columns, self.fixed, strict=True):
            out[column] = p.value
        return out

    def restricted(self, current: Mapping[str, float], fix: Mapping[str, float | None],
                   bounds: Mapping[str, tuple[float, float]]) -> Space:
        """This space with ``fix`` held (a name to its value, None: its ``current`` value, the
        scenario's or parameter file's) and ``bounds`` (name to (lower, upper), physical units)
        in place of the settings' (as the Parameter Estimator's free/fixed and bounds)."""
        for option, names in (("--fix", fix), ("--bounds", bounds)):
            unknown = [n for n in names if n not in self.names]
            if unknown:
                raise BerthError(f"{option}: {unknown[0]!r} is not a parameter of the "
                                 f"{self.model} model's search; its parameters are "
                                 f"{', '.join(self.names)}")
        both = [n for n in bounds if n in fix]
        if both:
            raise BerthError(f"--bounds {both[0]}: the parameter is fixed by --fix")
        kept, columns, held, held_columns = [], [], [], []
        for p, column in zip(self.parameters, self.columns, strict=True):
            if p.name in fix:
                value = current[p.name] if fix[p.name] is None else fix[p.name]
                if not (math.isfinite(value) and value >= 0.0):
                    raise BerthError(f"--fix {p.name}: must be a finite value >= 0 "
                                     f"({p.unit}), got {value:g}")
                held.append(replace(p, value=float(value), vary=False))
                held_columns.append(int(column))
                continue
            if p.name in bounds:
                lo, hi = bounds[p.name]
                if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
                    raise BerthError(f"--bounds {p.name}: must be LO:HI with 0 <= LO < HI, "
                                     f"finite ({p.unit}), got {lo:g}:{hi:g}")
                if p.log and lo <= 0.0:
                    raise BerthError(f"--bounds {p.name}: the search is logarithmic "
                                     "([extended] log_search), so LO must be > 0")
                p = replace(p, lower=float(lo), upper=float(hi))
            kept.append(p)
            columns.append(int(column))
        if not kept:
            raise BerthError("--fix: every parameter of the search is fixed; leave one free")
        return replace(self, parameters=tuple(kept), columns=np.array(columns),
                       fixed=self.fixed + tuple(held),
                       fixed_columns=self.fixed_columns + tuple(held_columns),
                       rebounded=self.rebounded + tuple(n for n in bounds))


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

    parameters, columns = [], []
    for group in ext.arm.groups(ext.grasp):
        lo, hi = ext.bounds[group]
        for i, name in enumerate(EXTENDED[group].members):
            parameters.append(Parameter(name, lo, lo, hi, vary=True, log=ext.log))
            columns.append(xm.OFFSETS[group] + i)  # the layout's field of the group's name
    return Space("extended", tuple(parameters), np.array(columns), ext.arm)


def space_for(scenario: Scenario, model: str) -> Space:
    if model == "extended":
        if scenario.extended is None:
            raise BerthError(f"{scenario.path}: --model extended needs an [extended] section")
        return extended_space(scenario.extended)
    return paper_space(scenario.calibration, scenario.contact.penetration == "model")
