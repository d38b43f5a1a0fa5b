"""An assembled LPM (:mod:`berthcli.models.assembly`) as a modal system for scipy's solvers.

Every grasp has its own friction mode; the system's mode is their code, sum m_g 3^g (so 0 is
every grasp stuck), and its switch function the smallest of every grasp's two, so that
:func:`berthcli.integrate.scipy_adapter.integrate_modes` locates the first switch of any grasp
on the step's dense output as it does for one. Each grasp's clamp forces come from its own
penetration table through eq. (2) (trace-driven, as the extended model's), or, for a grasp with
jaws, from the model's own state (free-running: its table is None).

This is the reference path of the composition: the right-hand side is numpy, so it runs at
Python speed; it is what the compiled bundle (:mod:`berthcli.models.assembly_kernel`, run by the
one driver through :func:`compiled_inputs`) is checked against.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from berthcli.integrate.scipy_adapter import integrate_modes
from berthcli.models import assembly_kernel, assembly_pack, contact
from berthcli.models.assembly import Assembly
from berthcli.models.params import STICK

N_MODES = 3  # STICK, SLIP, BREAKAWAY


def encode(modes: Sequence[int]) -> int:
    """The system's mode: sum m_g 3^g."""
    return int(sum(int(m) * N_MODES**g for g, m in enumerate(modes)))


def decode(code: int, n_grasps: int) -> np.ndarray:
    """Each grasp's mode from the system's."""
    return np.array([(code // N_MODES**g) % N_MODES for g in range(n_grasps)], dtype=int)


NO_TABLE = (np.zeros(1), np.zeros(1), np.zeros(1))  # a free-running grasp's: the model's own


def force_tables(clamps: Sequence[tuple | None]
                 ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Each grasp's (times, N, X_n) breakpoints of eq. (2) from its clamp law and penetrations
    (None, a grasp with jaws: :data:`NO_TABLE`, never read)."""
    return [NO_TABLE if c is None else
            contact.clamp_force_table(*c[:4], *(np.ascontiguousarray(a, np.float64)
                                                for a in c[4:])) for c in clamps]


class AssembledSystem:
    """:class:`~berthcli.integrate.scipy_adapter.ModalSystem` of an assembly, trace-driven:
    ``clamps[g]`` = (k_sx, c_sx, k_dx, c_dx, pen_t, pen (n, 2), pen_rate (n, 2)) of grasp g,
    None for a grasp with jaws (its clamp forces the model's own)."""

    def __init__(self, assembly: Assembly, clamps: Sequence[tuple | None]) -> None:
        if len(clamps) != len(assembly.grasps):
            raise ValueError(f"{len(clamps)} clamp tables for {len(assembly.grasps)} grasps")
        for g, c in zip(assembly.grasps, clamps, strict=True):
            if (c is None) != (g.jaws is not None):
                raise ValueError(f"grasp {g.name!r}: a table with jaws, or none without")
        self.assembly = assembly
        self.tables = force_tables(clamps)
        self.breaks = np.unique(np.concatenate(
            [t[0] for c, t in zip(clamps, self.tables, strict=True) if c is not None] + [[]]))
        self.n = len(assembly.grasps)
        self.t0 = 0.0

    def forcing(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Each grasp's clamp force sum N and difference X_n at t."""
        n_total = np.array([contact.interp(t, n_t, n_s) for n_t, n_s, _ in self.tables])
        n_diff = np.array([contact.interp(t, n_t, n_d) for n_t, _, n_d in self.tables])
        return n_total, n_diff

    def initial_mode(self, t: float, y: np.ndarray) -> int:
        self.t0 = t
        self.breaks = np.unique(np.concatenate(
            [self.breaks, [t + g.capture for g in self.assembly.grasps]]))
        return encode(self.assembly.initial_modes(y, *self.forcing(t), 0.0))

    def rhs(self, t: float, y: np.ndarray, mode: int) -> np.ndarray:
        return self.assembly.rhs(y, decode(mode, self.n), *self.forcing(t), t - self.t0)[0]

    def jac(self, t: float, y: np.ndarray, mode: int) -> np.ndarray:
        raise NotImplementedError("the assembled reference has no analytic Jacobian")

    def anchor(self, t: float, y: np.ndarray) -> np.ndarray:
        return np.array([self.assembly.contact_velocity(y, i) for i in range(self.n)])

    def switch(self, t: float, y: np.ndarray, mode: int, v0) -> tuple[float, float]:
        g = self.assembly.switch_values(decode(mode, self.n), y, *self.forcing(t), v0,
                                        t - self.t0)
        return float(g.min()), float(g.min())

    def probes(self, mode: int) -> bool:
        """A grasp is stuck: its static friction can run out at a kink of N inside a step."""
        return bool(np.any(decode(mode, self.n) == STICK))

    def next_mode(self, t: float, y: np.ndarray, mode: int, v0) -> int:
        return encode(self.assembly.next_modes(decode(mode, self.n), y, *self.forcing(t), v0,
                                               t - self.t0))

    def stiffest(self) -> str:
        return "the assembly (no rate estimate in the reference form)"


def simulate(assembly: Assembly, clamps: Sequence[tuple | None], y0: np.ndarray, t_out: np.ndarray,
             *, method: str = "DOP853", rtol: float = 1e-8, atol: float = 1e-12,
             max_step: float = np.inf):
    """Integrate an assembly over ``t_out`` with one of scipy's explicit solvers, switches
    located as events; returns the :class:`~berthcli.integrate.scipy_adapter.ModalRun`."""
    import scipy.integrate

    solver = getattr(scipy.integrate, method)
    return integrate_modes(solver, AssembledSystem(assembly, clamps), y0, t_out, rtol=rtol,
                           atol=atol, max_step=max_step, name=f"assembly/{method}")


def compiled_inputs(assembly: Assembly, clamps: Sequence[tuple | None], t0: float,
                    breaks: Sequence[float] = ()):
    """(bundle, parameter vector, pen_t, pen_d, pen_r) for the compiled driver
    (:func:`berthcli.integrate.driver.run`): each grasp's clamp-force table in the vector on
    the clock of t0 (None: a grasp with jaws), and as the driver's table the union of their
    breakpoints, the grasps' captures (a jaw's actuator steps there) and ``breaks`` at zero
    force, so that its steps end on every grasp's kinks. ``breaks``: more times where steps
    end (a free-running run's [t0, t1], as the jaws model's own table has them)."""
    tables = force_tables(clamps)
    p = assembly_pack.pack(assembly, [(n_t - t0, n_s, n_d) for n_t, n_s, n_d in tables])
    captures = [t0 + g.capture for g in assembly.grasps if g.capture > 0.0]
    traced = [t[0] for c, t in zip(clamps, tables, strict=True) if c is not None]
    pen_t = np.unique(np.concatenate(traced + [captures, np.asarray(breaks, float)]))
    if pen_t.size == 0:
        pen_t = np.array([t0])
    zeros = np.zeros((pen_t.size, 2))
    bundle = assembly_kernel.bundle(assembly.n_bodies, len(assembly.grasps), assembly.n_jawed)
    return bundle, p, pen_t, zeros, zeros
