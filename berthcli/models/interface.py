"""The compiled interface of a model: what every integrator needs of an LPM, one bundle per model.

A model module (:mod:`berthcli.models.paper`, :mod:`~berthcli.models.extended`,
:mod:`~berthcli.models.jaws`) ends with its :class:`Compiled` bundle; the integrators
(:mod:`berthcli.integrate`) are compiled once per bundle from these functions (as scipy's
``RungeKutta`` takes its tables), so none of them branches on which model it runs and a new model
is one new module. Every function of the bundle has the signature given here, whatever the model:

- ``y``: the integrated state (``n_state`` numbers); ``p``: the parameter vector (the model's
  layout, its derived entries filled by ``prepare``); ``aux``: ``n_aux`` numbers ``prepare``
  fills for the model's closed forms (the paper model's x axis); ``mode``: the friction mode
  (:mod:`berthcli.models.friction`); ``tau``: time since t0; ``ns``, ``nd``: the clamp forces'
  sum N and difference X_n from the trace's penetrations (piecewise linear, table ``n_t, n_s,
  n_d``), which a free-running model ignores; ``v0x, v0y, v0z``: the contact's relative
  velocity at the start of the step (the reversal test of slip).

Functions (compiled with numba):

- ``prepare(p, y0, aux)``: the derived entries of ``p`` (in place) and ``aux``;
- ``clamp_law(p) -> (k_sx, c_sx, k_dx, c_dx)``: eq. (2)'s constants, for the force table;
- ``start(y0, y)``: the integrated state from the full initial state;
- ``tolerances(p, atol) -> array``: the absolute tolerance of each integrated state;
- ``rhs(y, p, aux, mode, tau, ns, nd, dy) -> (F_req y, F_req z, N)``: dy/dt into ``dy``, and
  what the switch test at the same state reuses;
- ``velocity(y, p, aux, tau) -> (vx, vy, vz)``: the contact points' relative velocity;
- ``switches(mode, y, p, aux, tau, ns, nd, v0x, v0y, v0z) -> (g1, g2)``: the mode's two switch
  functions (a switch is due where one falls to <= 0);
- ``switches_with(mode, y, p, aux, tau, ns, nd, fry, frz, n, v0x, v0y, v0z) -> (g1, g2)``: the
  same with ``rhs``'s results at ``y``;
- ``initial_mode(y, p, aux, tau, ns, nd) -> mode`` and ``enter_band(...) -> mode``: the mode at
  t0, and after the stick reset (both reset ``y`` in place when it is inside the band);
- the step policy: ``plan_step(mode, t, h, rejected, j, n_t, t_end, min_h, y, f0, p) -> (t_step,
  h, j)`` (where a step of the adaptive kernel ends, j the next breakpoint of the force table),
  ``forcing(mode, t, h, j, n_t, n_s, n_d, f)`` (the forcing over that step into ``f``, 4
  numbers), ``stage_forcing(f, c, h) -> (ns, nd)`` at the stage ``t + c h``,
  ``end_forcing(mode, f, h, t_step, n_t, n_s, n_d) -> (ns, nd)`` at the step's end,
  ``probes(mode) -> bool`` (a switch can happen at a breakpoint inside a step, which the kernel
  then checks), ``stick_safe(y, ynew, p, n_t, n_s, j, t, t_new) -> bool`` (no need to);
- the output: ``store(y, out, i)`` (row i of the ``n_out``-wide output from the integrated
  state) and ``finish(p, aux, t_out, out)`` (what the closed forms add to every row).

Constants: ``name`` (berthcli.models.MODELS), ``title`` and ``summary`` (for messages and
tables), ``n_state``, ``n_out``, ``n_aux``; ``linear_stick`` (True when the right-hand side in
STICK is linear in the state and X_n, so that a stick step over a whole table interval is one
precomputed linear map, :mod:`berthcli.integrate.driver`); ``free_running`` (the clamp forces
are the model's own state: no table, and the fixed-step scheme of a rig applies).

Python functions beside (numpy, not compiled): ``stiffest_rate(p) -> (name, 1/s)``,
``friction_step_rate(p, n_max) -> (m/s per s, eps_v)`` (how fast slip friction moves the
relative velocity, and the stick band: the RK4 reference's resolution check); ``channels(p, y)``
(the canonical trace's 18 channels, displacements and velocities of chaser, target and
end-effector, from output rows) and ``clamps(p, y, t, pen_t, pen_d, pen_r)`` (each clamp's normal
force, penetration and its rate along a run) and ``full``: the
bundle an integrator that needs every state integrated uses (the paper model's 18 states with x
integrated, for the RK4 reference and scipy's solvers; the bundle itself for the others), and
``jacobian`` (``(y, p, mode, ns, jac)``, or None) for the implicit solvers. Optional:
``next_mode`` (the mode after a located switch) and ``fixed_switch`` (the fixed-step scheme's
reversal test and switch), for a model of several contacts.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

from numba import njit

from berthcli.models import JIT


class Compiled(NamedTuple):
    """One model's compiled interface (see the module docstring for each member)."""

    name: str
    title: str  # for messages: "the extended model"
    summary: str  # how the kernel runs it, for tables: "x axis in closed form"
    n_state: int
    n_out: int
    n_aux: int
    linear_stick: bool
    free_running: bool
    prepare: Any
    clamp_law: Any
    start: Any
    tolerances: Any
    rhs: Any
    velocity: Any
    switches: Any
    switches_with: Any
    initial_mode: Any
    enter_band: Any
    plan_step: Any
    forcing: Any
    stage_forcing: Any
    end_forcing: Any
    probes: Any
    stick_safe: Any
    store: Any
    finish: Any
    stiffest_rate: Callable
    friction_step_rate: Callable
    channels: Callable  # (p, y) -> the 18 trace channels of the output rows (leading axes kept)
    clamps: Callable  # (p, y, t, pen_t, pen_d, pen_r) -> normal force, penetration, rate (n, 2)
    full: Compiled | None = None  # None: the bundle itself
    jacobian: Any = None
    # (mode, y, p, aux, tau, ns, nd, g1, g2) -> the mode after a located switch, y reset in
    # place; None: friction.next_mode on the one contact's (g1, g2), then enter_band on a reset.
    # A model of several grasps (assembly_kernel) decides grasp by grasp.
    next_mode: Any = None
    # The fixed-step scheme's switch (berthcli.integrate.fixed), a pair of compiled functions;
    # None: the one contact's (fixed.one_contact). ``crossed(tmp, p, aux, mode, tau, v0x, v0y,
    # v0z, mask) -> mask``: the bit of each contact in SLIP whose velocity (y, z) at the stage
    # state ``tmp`` points against its v0 set; ``decide(mode, y, p, aux, tau, fry, frz, n,
    # v0x, v0y, v0z, mask) -> (mode, switched)``: the mode at a substep's end, the crossed
    # contacts' g2 taken as -1, y reset in place. A model of several grasps decides per grasp.
    fixed_switch: Any = None

    @property
    def integrated(self) -> Compiled:
        """The bundle with every state integrated (:attr:`full`, else this one)."""
        return self.full if self.full is not None else self


# --------------------------------------------------------------------------------------------
# The members a model without closed forms or table policy of its own takes as they are
# --------------------------------------------------------------------------------------------
@njit(**JIT)
def copy_state(y0, y):
    """The integrated state is the whole state."""
    for i in range(y.shape[0]):
        y[i] = y0[i]


@njit(**JIT)
def store_state(y, out, i):
    """Row i of the output is the whole state."""
    out[i, :] = y


@njit(**JIT)
def no_preparation(p, y0, aux):
    """No derived entries, no closed form."""


@njit(**JIT)
def no_closed_form(p, aux, t_out, out):
    """Nothing to add to the output: every state is integrated."""


@njit(**JIT)
def never(mode):
    """No switch at a breakpoint inside a step (this policy's steps end on them)."""
    return False


@njit(**JIT)
def never_safe(y, ynew, p, n_t, n_s, j, t, t_new):
    return False
