"""Mode-by-mode integration with located stick-slip switches, for step-by-step ODE solvers.

One driver for every solver that is not compiled: scipy's RK23, RK45, DOP853, LSODA, BDF and
Radau, and the project's ode23t and ode23tb (:mod:`berthcli.integrate.implicit`, written as scipy
``OdeSolver`` classes). ``berth simulate``, ``berth validate`` and the mission's berthing phase
all integrate through :func:`integrate_modes`, with the same event logic as the compiled kernel
(:mod:`berthcli.integrate.driver`):

- each friction mode has a smooth right-hand side; a solver object integrates one mode;
- after every accepted step the mode's two switch functions are checked at the step end and, in
  stick, at every breakpoint of the normal-force table inside the step (N(t) is piecewise
  linear, so static friction can be exhausted between two step ends);
- a switch is located on the step's dense output by Illinois regula falsi to 1e-13 s, on the
  side where the function has crossed (g <= 0), so that the next mode's mirrored function starts
  at g >= 0 and its own switch is never missed (a root taken just short of the crossing left the
  next mode's function at -1e-14, and the run stuck in breakaway friction);
- the reversal test of slip compares with the relative velocity at the start of each step, as
  the kernel does.

The model is a :class:`ModalSystem`: the right-hand side, Jacobian and switch logic of one LPM in
a given mode (:class:`Modes`, a model's compiled interface; the mission's forced variant).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from berthcli.integrate import rk
from berthcli.models import contact, friction
from berthcli.models.interface import Compiled
from berthcli.models.params import STICK

MAX_SWITCHES = 100_000
EVENT_TOL = rk.EVENT_TOL  # s
# Work budget, as the compiled driver's (integrate/driver.py) but for steps taken in Python: after
# WORK_STEPS steps the mean step since t0 must stay above MIN_MEAN_STEP.
WORK_STEPS = 100_000
MIN_MEAN_STEP = 1e-6  # s


class ModalSystem(Protocol):
    """An LPM with friction modes, as :func:`integrate_modes` needs it."""

    breaks: np.ndarray  # times where the forcing is kinked (the normal-force table)

    def initial_mode(self, t: float, y: np.ndarray) -> int: ...  # may reset y in place

    def rhs(self, t: float, y: np.ndarray, mode: int) -> np.ndarray: ...

    def jac(self, t: float, y: np.ndarray, mode: int) -> np.ndarray: ...

    def anchor(self, t: float, y: np.ndarray) -> tuple[float, float, float]: ...

    def switch(self, t: float, y: np.ndarray, mode: int, v0) -> tuple[float, float]: ...

    def next_mode(self, t: float, y: np.ndarray, mode: int, v0) -> int: ...  # resets y in place

    def stiffest(self) -> str: ...  # "name = rate 1/s" of the fastest mode, for messages

    # whether a switch can fall between two step ends at the breaks: static friction running
    # out at a kink of N (a one-contact model: in stick; an assembly: any grasp stuck)
    def probes(self, mode: int) -> bool: ...


@dataclass
class ModalRun:
    """States on the output grid, the switches (t, mode before, mode after) and counters."""

    y: np.ndarray
    switches: list[tuple[float, int, int]] = field(default_factory=list)
    stats: dict[str, int] = field(default_factory=dict)


def integrate_modes(
    solver_class,
    system: ModalSystem,
    y0: np.ndarray,
    t_out: np.ndarray,
    *,
    rtol: float,
    atol: float,
    max_step: float = np.inf,
    jacobian: bool = False,
    restarts: Sequence[float] = (),
    name: str = "",
    **options,
) -> ModalRun:
    """Integrate ``system`` from t_out[0] to t_out[-1], one ``solver_class`` object per mode.

    ``jacobian``: pass the system's analytic Jacobian to the solver. ``restarts``: times at
    which integration restarts whatever the mode (kinks of a forcing that the system does not
    list in ``breaks``). Solvers with ``STEPS_ON_BREAKS`` end their steps on ``breaks`` outside
    stick. Row 0 of the result is the state after :meth:`ModalSystem.initial_mode`.
    """
    from berthcli.errors import ComputationError

    name = name or solver_class.__name__
    t_out = np.asarray(t_out, dtype=np.float64)
    y = np.array(y0, dtype=np.float64)
    t = float(t_out[0])
    t_end = float(t_out[-1])
    mode = system.initial_mode(t, y)
    run = ModalRun(np.empty((t_out.size, y.size)),
                   stats={"rhs_evaluations": 0, "jacobians": 0, "switches": 0, "segments": 0,
                          "steps": 0})
    out = run.y
    out[0] = y
    i_out = 1
    breaks = np.asarray(system.breaks, dtype=np.float64)
    for bound in [r for r in sorted(restarts) if t < r < t_end] + [t_end]:
        while t < bound:
            seg = dict(options)
            if jacobian:
                seg["jac"] = lambda tt, yy, mode=mode: system.jac(tt, yy, mode)
            if getattr(solver_class, "STEPS_ON_BREAKS", False) and mode != STICK:
                seg["breaks"] = breaks
            solver = solver_class(lambda tt, yy, mode=mode: system.rhs(tt, yy, mode), t, y,
                                  bound, rtol=rtol, atol=atol, max_step=max_step, **seg)
            run.stats["segments"] += 1
            v0 = system.anchor(t, y)
            while True:
                message = solver.step()
                if solver.status == "failed":
                    raise ComputationError(f"{name}: {message} (t = {solver.t:.9g} s)")
                run.stats["steps"] += 1
                t_old, t_new = solver.t_old, solver.t
                if run.stats["steps"] > WORK_STEPS + (t_new - t_out[0]) / MIN_MEAN_STEP:
                    raise ComputationError(
                        f"{name}: too stiff: the mean step fell below {MIN_MEAN_STEP:g} s after "
                        f"{WORK_STEPS} steps (at t = {t_new:.9g} s); the stiffest mode is "
                        f"{system.stiffest()} (check the parameters)")
                hit = _first_switch(system, solver, mode, v0, breaks, t_old, t_new)
                t_stop = t_new if hit is None else hit
                dense = None
                while i_out < t_out.size and t_out[i_out] <= t_stop:
                    if hit is None and t_out[i_out] == t_new:
                        out[i_out] = solver.y
                    else:
                        dense = dense or solver.dense_output()
                        out[i_out] = dense(t_out[i_out])
                    i_out += 1
                if hit is not None:
                    y = np.array((dense or solver.dense_output())(hit), dtype=np.float64)
                    t = hit
                    new = system.next_mode(t, y, mode, v0)
                    run.switches.append((t, mode, new))
                    mode = new
                    if len(run.switches) > MAX_SWITCHES:
                        raise ComputationError(
                            f"{name}: more than {MAX_SWITCHES} stick-slip switches")
                    break
                v0 = system.anchor(t_new, solver.y)
                if solver.status == "finished":
                    t, y = bound, np.array(solver.y, dtype=np.float64)
                    break
            run.stats["rhs_evaluations"] += int(solver.nfev)
            run.stats["jacobians"] += int(getattr(solver, "njev", 0))
    out[i_out:] = y
    run.stats["switches"] = len(run.switches)
    return run


def _first_switch(system, solver, mode, v0, breaks, t_old, t_new) -> float | None:
    """Time of the first switch inside the step (t_old, t_new], on the crossed side; or None."""

    def g(tt: float, yy=None) -> float:
        if yy is None:
            yy = dense(tt)
        return min(system.switch(tt, yy, mode, v0))

    dense = None
    lo = t_old
    hi = None
    if system.probes(mode):
        inside = breaks[(breaks > t_old) & (breaks < t_new)]
        if inside.size:
            dense = solver.dense_output()
            for tb in inside:
                if g(tb) <= 0.0:
                    hi = tb
                    break
                lo = tb
    if hi is None:
        if g(t_new, solver.y) > 0.0:
            return None
        hi = t_new
    dense = dense or solver.dense_output()
    h = t_new - t_old
    # Illinois regula falsi in theta = (t - t_old) / h, as the driver (integrate/rk.py)
    bracket = np.array([(lo - t_old) / h, (hi - t_old) / h, g(lo), g(hi), 0.0])
    for _ in range(200):
        if rk.bracket_done(bracket, h):
            break
        theta = rk.bracket_propose(bracket)
        rk.bracket_update(bracket, theta, g(t_old + theta * h))
    return t_old + bracket[1] * h


class Modes:
    """A model's every-state form (:attr:`Compiled.integrated`) mode by mode, for
    :func:`integrate_modes`: its compiled right-hand side, Jacobian and switch logic as Python
    callables."""

    def __init__(self, model: Compiled, p: np.ndarray, y0: np.ndarray, pen_t, pen_d, pen_r):
        self.model = model.integrated
        self.p = np.array(p, dtype=np.float64)
        self.aux = np.zeros(self.model.n_aux)
        self.model.prepare(self.p, np.ascontiguousarray(y0, dtype=np.float64), self.aux)
        self.n_t, self.n_s, self.n_d = contact.clamp_force_table(
            *self.model.clamp_law(self.p),
            *(np.ascontiguousarray(a, np.float64) for a in (pen_t, pen_d, pen_r)))
        self.breaks = self.n_t
        self.t0 = 0.0

    def start(self, y0: np.ndarray) -> np.ndarray:
        """The integrated state from the full initial state."""
        y = np.empty(self.model.n_state)
        self.model.start(np.ascontiguousarray(y0, dtype=np.float64), y)
        return y

    def forcing(self, t: float) -> tuple[float, float]:
        return (contact.interp(t, self.n_t, self.n_s), contact.interp(t, self.n_t, self.n_d))

    def initial_mode(self, t, y) -> int:
        self.t0 = t
        return int(self.model.initial_mode(y, self.p, self.aux, 0.0, *self.forcing(t)))

    def rhs(self, t, y, mode) -> np.ndarray:
        dy = np.empty(self.model.n_state)
        self.model.rhs(y, self.p, self.aux, mode, t - self.t0, *self.forcing(t), dy)
        return dy

    def jac(self, t, y, mode) -> np.ndarray:
        j = np.empty((self.model.n_state, self.model.n_state))
        self.model.jacobian(y, self.p, mode, self.forcing(t)[0], j)
        return j

    def anchor(self, t, y):
        return self.model.velocity(y, self.p, self.aux, t - self.t0)

    def switch(self, t, y, mode, v0):
        return self.model.switches(mode, y, self.p, self.aux, t - self.t0, *self.forcing(t), *v0)

    def next_mode(self, t, y, mode, v0) -> int:
        g1, g2 = self.switch(t, y, mode, v0)
        new, reset = friction.next_mode(mode, g1, g2)
        if reset:
            new = self.model.enter_band(y, self.p, self.aux, t - self.t0, *self.forcing(t))
        return int(new)

    def probes(self, mode: int) -> bool:
        return mode == STICK

    def stiffest(self) -> str:
        name, rate = self.model.stiffest_rate(self.p)
        return f"{name} = {rate:.3g} 1/s"
