"""Fixed-step integration of the free-running LPM (docs/models.md): what a HIL rig runs.

A rig advances the model in communication steps of a fixed length (1 ms at 1 kHz) and needs a
bounded cost per step. Each communication step is ``substeps`` classical RK4 substeps on the
free-running model (:mod:`berthcli.models.jaws`, both LPMs; :func:`scheme` compiles it for a
model's compiled interface), in the friction mode that holds at
the substep's start. The stiff mode is the jaws' pad mode, sqrt(k L^2 / I_h) = 1.4e4 1/s with the
bundled jaws: explicit RK4 is stable while h * rate < 2.8 on the imaginary axis, so one substep
must stay below ~2e-4 s; the default (10 substeps of 0.1 ms at 1 ms) keeps h * rate = 1.4 and
measures within 1e-6 m of the adaptive kernel over 0.5 s (benchmarks/README.md).

Stick-slip switches: detected at the end of each substep from the switch functions of
:mod:`berthcli.models.friction` (band entry, a reversal of the slip velocity within the
substep, static friction exhausted), and the mode change (with its stick reset) applied there,
so a switch time is resolved to one substep. No bisection: it would make the cost depend on
the switches, and the detection at the substep end errs by less than the friction's velocity
change over one substep times that substep (~3e-8 m here). The cost is fixed: 4 right-hand
sides per substep (the last stage's is the next substep's first, FSAL-like, and gives F_req
and N for the switch test), plus at most 2 at a substep that switches (the stick reset and the
new mode's first stage).

Time and several contacts: every function gets tau, its stage's time since t0 (stages at
tau, tau + h/2, tau + h/2, tau + h; the switch test at tau + h), and :func:`Scheme.advance` the
time since t0 of its step's start; the bundled one-contact models ignore it. The switch goes
through the model's ``fixed_switch`` (:func:`one_contact` by default): a composition of grasps
(:mod:`berthcli.models.assembly_kernel`) tests each grasp's reversal against its own v0 and
switches grasp by grasp, those entering the band jointly. A grasp's capture (its actuators'
step) needs nothing of its own: it lands inside a substep, resolved to it as a switch is.

The same scheme, statement for statement, is the C model of the FMU (berthcli/fmu/src).
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
from numba import njit

from berthcli.integrate.closures import closure_njit
from berthcli.models import JIT, compiled
from berthcli.models.friction import next_mode
from berthcli.models.interface import Compiled
from berthcli.models.params import SLIP

DEFAULT_STEP = 1e-3  # s, the communication step (1 kHz)
DEFAULT_SUBSTEPS = 10  # RK4 substeps per communication step (benchmarks/README.md)
MAX_SUBSTEPS = 10_000
# Work budget, as the adaptive solvers' (driver.WORK_STEPS, scipy_adapter.WORK_STEPS): a
# communication step below MIN_STEP is no rig's (1 MHz), and a run takes at most WORK_SUBSTEPS
# RK4 substeps over its span (about 1 us each: ~100 s of wall; the default 1 ms / 10 over
# 0.5 s is 5000). Without them --step 1e-300 overflowed the step count and integrated nothing,
# and --step 1e-12 ran for days.
MIN_STEP = 1e-6  # s
WORK_SUBSTEPS = 100_000_000
# an output time within this fraction of a substep of a substep's end takes that state itself
ALIGN = 1e-6


@njit(**JIT)
def steps_of(span, step):
    """(number of communication steps, length of the last one) that cover ``span``: whole
    steps, and a shorter last one for a remainder above 1e-9 of a step."""
    whole = int(math.floor(span / step + 1e-9))
    rest = span - whole * step
    if whole == 0 or rest > 1e-9 * step:
        return whole + 1, rest if whole > 0 else span
    return whole, step


@njit(**JIT)
def _hermite(ya, fa, yb, fb, h, theta, out, i_out):
    """Cubic Hermite interpolation at theta of the substep from (ya, fa) to (yb, fb)."""
    t2 = theta * theta
    t3 = t2 * theta
    h00 = 2.0 * t3 - 3.0 * t2 + 1.0
    h10 = t3 - 2.0 * t2 + theta
    h01 = -2.0 * t3 + 3.0 * t2
    h11 = t3 - t2
    for i in range(ya.shape[0]):
        out[i_out, i] = h00 * ya[i] + h10 * h * fa[i] + h01 * yb[i] + h11 * h * fb[i]


class Scheme:
    """The fixed-step scheme compiled for one free-running model: :meth:`start`,
    :meth:`advance` (one communication step, what a rig calls), :meth:`run_fixed`."""

    def __init__(self, model: Compiled):
        self.model = model
        (self.start, self.advance, self.run_fixed) = _compile(model)

    def prepared(self, p, y0) -> tuple[np.ndarray, np.ndarray]:
        """A copy of ``p`` with its derived entries, and the model's closed-form data."""
        p = np.array(p, dtype=np.float64)
        aux = np.zeros(self.model.n_aux)
        self.model.prepare(p, np.ascontiguousarray(y0, dtype=np.float64), aux)
        return p, aux


@cache
def scheme(model: str | Compiled = "jaws") -> Scheme:
    """The fixed-step scheme of a free-running model (default: the jaws)."""
    return Scheme(compiled(model))


def _compile(model: Compiled):
    """The model's (start, advance, run_fixed), compiled as closures over its functions."""
    rk4_update, switch, start, advance = _substeps(model)
    return start, advance, _grid_run(model, rk4_update, switch, start)


def one_contact(model: Compiled):
    """The fixed-step switch of a model of one contact (:attr:`Compiled.fixed_switch`'s
    default): its reversal test on the one contact velocity, and friction.next_mode on its
    (g1, g2) with the stick reset of ``enter_band``."""
    velocity, switches_with, enter_band = model.velocity, model.switches_with, model.enter_band

    @closure_njit(**JIT)
    def crossed(tmp, p, aux, mode, tau, v0x, v0y, v0z, mask):
        """``mask`` with bit 0 set when the slip velocity (y, z) at ``tmp`` points against v0."""
        if mode == SLIP:
            _, vy, vz = velocity(tmp, p, aux, tau)
            if vy * v0y + vz * v0z <= 0.0:
                return mask | 1
        return mask

    @closure_njit(**JIT)
    def decide(mode, y, p, aux, tau, fry, frz, n_total, v0x, v0y, v0z, mask):
        """(the mode after the substep's end, whether its switch test fired); y reset in place
        where the band is entered."""
        g1, g2 = switches_with(mode, y, p, aux, tau, 0.0, 0.0, fry, frz, n_total, v0x, v0y, v0z)
        if mask:
            g2 = -1.0  # a reversal within the substep: the slip's band entry
        if min(g1, g2) > 0.0:
            return mode, False
        new, reset = next_mode(mode, g1, g2)
        if reset:
            new = enter_band(y, p, aux, tau, 0.0, 0.0)
        return new, True

    return crossed, decide


def _substeps(model: Compiled):
    """One RK4 substep with the switch test at its end, a communication step of substeps,
    and the mode at t0. ``tau`` is each stage's time since t0 (the actuators' steps at the
    grasps' captures read it: such a step lands inside a substep, resolved to one substep as
    a switch is)."""
    n = model.n_state
    rhs, velocity, initial_mode = model.rhs, model.velocity, model.initial_mode
    crossed, decide = model.fixed_switch or one_contact(model)

    @closure_njit(**JIT)
    def rk4_update(y, p, aux, mode, tau, h, k1, work, v0x, v0y, v0z):
        """The RK4 update of one substep of ``h`` from ``tau`` in ``mode`` (``y`` in place;
        ``k1`` = f(y) on entry, f(y_end) in ``mode`` on exit; ``work`` (4, n) scratch; v0 the
        contact velocity at the start). Returns F_req (y, z) and N at the end, from that last
        evaluation, for the switch test, and the mask of the contacts in slip whose velocity
        at a stage state was already reversed: such a substep crossed the band, and its end is
        a band entry even if the stages' flipped friction left the end velocity on the
        starting side (without this test the substep steps over the band and chatters in slip
        instead of sticking)."""
        k2, k3, k4, tmp = work[0], work[1], work[2], work[3]
        mask = 0
        half = tau + 0.5 * h
        for i in range(n):
            tmp[i] = y[i] + 0.5 * h * k1[i]
        mask = crossed(tmp, p, aux, mode, half, v0x, v0y, v0z, mask)
        rhs(tmp, p, aux, mode, half, 0.0, 0.0, k2)
        for i in range(n):
            tmp[i] = y[i] + 0.5 * h * k2[i]
        mask = crossed(tmp, p, aux, mode, half, v0x, v0y, v0z, mask)
        rhs(tmp, p, aux, mode, half, 0.0, 0.0, k3)
        for i in range(n):
            tmp[i] = y[i] + h * k3[i]
        mask = crossed(tmp, p, aux, mode, tau + h, v0x, v0y, v0z, mask)
        rhs(tmp, p, aux, mode, tau + h, 0.0, 0.0, k4)
        for i in range(n):
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        fry, frz, n_total = rhs(y, p, aux, mode, tau + h, 0.0, 0.0, k1)
        return fry, frz, n_total, mask

    @closure_njit(**JIT)
    def switch(y, p, aux, mode, tau, fry, frz, n_total, v0x, v0y, v0z, mask, k1):
        """The switch test at a substep's end, ``tau`` (v0: the contact velocity at its
        start; ``mask`` from :func:`rk4_update`); on a switch the new mode (``y`` reset in
        place where the band is entered, ``k1`` recomputed)."""
        new, switched = decide(mode, y, p, aux, tau, fry, frz, n_total, v0x, v0y, v0z, mask)
        if switched:
            rhs(y, p, aux, new, tau, 0.0, 0.0, k1)
        return new

    @closure_njit(**JIT)
    def substep(y, p, aux, mode, tau, h, k1, work):
        """One substep from ``tau``: the RK4 update, then the switch test at its end; returns
        the mode."""
        v0x, v0y, v0z = velocity(y, p, aux, tau)
        fry, frz, n_total, mask = rk4_update(y, p, aux, mode, tau, h, k1, work, v0x, v0y, v0z)
        return switch(y, p, aux, mode, tau + h, fry, frz, n_total, v0x, v0y, v0z, mask, k1)

    @closure_njit(**JIT)
    def advance(y, k1, p, aux, mode, tau, step, substeps, work):
        """One communication step of ``step`` seconds from ``tau`` (its start's time since
        t0): ``substeps`` RK4 substeps, the j-th from tau + j h (``y`` and ``k1`` = f(y) in
        place; ``work`` is (4, n) scratch). Returns the mode at its end."""
        h = step / substeps
        for j in range(substeps):
            mode = substep(y, p, aux, mode, tau + j * h, h, k1, work)
        return mode

    @closure_njit(**JIT)
    def start(y, p, aux, k1):
        """The mode at t0 (``y`` reset in place if it starts inside the stick band) and
        k1 = f(y)."""
        mode = initial_mode(y, p, aux, 0.0, 0.0, 0.0)
        rhs(y, p, aux, mode, 0.0, 0.0, 0.0, k1)
        return mode

    return rk4_update, switch, start, advance


def _grid_run(model: Compiled, rk4_update, switch, start):
    """run_fixed: communication steps over an output grid, as a rig steps the model."""
    n = model.n_state
    velocity = model.velocity

    @closure_njit(**JIT)
    def run_fixed(p, aux, y0, t_out, step, substeps, out):
        """States at every t_out (rows of ``out``) from communication steps of ``step`` from
        t_out[0] (:func:`steps_of`: the last one shortened to end on t_out[-1]), ``substeps``
        each, every whole step exactly :func:`advance`'s (the same tau: k step + j h since
        t0); returns the number of mode changes.

        An output time on a substep's end (to ALIGN of a substep) gets that state, after any
        switch applied there (what a rig reads at a communication point); one inside a substep
        the cubic Hermite interpolant of the substep's ends and their derivatives in its mode.
        """
        y = y0.copy()
        k1 = np.empty(n)
        work = np.empty((4, n))
        ya = np.empty(n)
        fa = np.empty(n)
        yb = np.empty(n)
        fb = np.empty(n)
        mode = start(y, p, aux, k1)
        t0 = t_out[0]
        t_end = t_out[t_out.shape[0] - 1]
        out[0, :] = y
        i_out = 1
        n_steps, last = steps_of(t_end - t0, step)
        switches = 0
        for kk in range(n_steps):
            ta = t0 + kk * step
            tb = t_end if kk == n_steps - 1 else t0 + (kk + 1) * step
            h = (last if kk == n_steps - 1 else step) / substeps  # advance()'s substep, exactly
            tau_a = kk * step  # advance()'s tau
            for j in range(substeps):
                t_lo = ta + j * h
                t_hi = tb if j == substeps - 1 else ta + (j + 1) * h
                tau = tau_a + j * h
                for i in range(n):
                    ya[i] = y[i]
                    fa[i] = k1[i]
                v0x, v0y, v0z = velocity(y, p, aux, tau)
                fry, frz, n_total, mask = rk4_update(y, p, aux, mode, tau, h, k1, work, v0x,
                                                     v0y, v0z)
                for i in range(n):
                    yb[i] = y[i]
                    fb[i] = k1[i]
                new = switch(y, p, aux, mode, tau + h, fry, frz, n_total, v0x, v0y, v0z, mask,
                             k1)
                while i_out < t_out.shape[0] and t_out[i_out] <= t_hi + ALIGN * h:
                    theta = (t_out[i_out] - t_lo) / h
                    if theta >= 1.0 - ALIGN:
                        out[i_out, :] = y
                    else:
                        _hermite(ya, fa, yb, fb, h, theta, out, i_out)
                    i_out += 1
                if new != mode:
                    switches += 1
                mode = new
        while i_out < t_out.shape[0]:
            out[i_out, :] = y
            i_out += 1
        return switches

    return run_fixed


def unstable_substep(model: str | Compiled, p: np.ndarray, step: float, substeps: int) -> str:
    """Why a fixed-step run diverged: the substep times the model's fastest rate against RK4's
    stability limit (~2.8), naming the rate (``stiffest_rate`` of the model)."""
    name, rate = compiled(model).stiffest_rate(np.asarray(p, dtype=np.float64))
    h = step / substeps
    return (f"the substep {h:g} s times the fastest rate, {name} = {rate:.3g} 1/s, is "
            f"{h * rate:.3g} (RK4 is stable below about 2.8): more --substeps")


def check_settings(step: float, substeps: int, span: float | None = None,
                   what: str = "the run") -> None:
    """Refuse a communication step or substep count that is no fixed-step scheme, or (with the
    ``span`` in s that it is to cover) one beyond the work budget (:data:`WORK_SUBSTEPS`)."""
    from berthcli.errors import BerthError

    if not (math.isfinite(step) and step > 0.0):
        raise BerthError(f"--step: must be a finite time > 0 s, got {step:g}")
    if not step >= MIN_STEP:
        raise BerthError(f"--step: {step:g} s is below the floor of {MIN_STEP:g} s (a "
                         "communication step of 1 MHz)")
    if not 1 <= substeps <= MAX_SUBSTEPS:
        raise BerthError(f"--substeps: must be 1 to {MAX_SUBSTEPS}, got {substeps}")
    if span is not None:
        work = math.ceil(span / step * (1.0 - 1e-9)) * substeps
        if work > WORK_SUBSTEPS:
            raise BerthError(
                f"--step {step:g} with --substeps {substeps}: {work:.3g} RK4 substeps over "
                f"{what} ({span:g} s); the work budget is {WORK_SUBSTEPS:.0e} substeps (a "
                "longer step, fewer substeps or a shorter run)")


def run(p, y0, t_out, step: float = DEFAULT_STEP, substeps: int = DEFAULT_SUBSTEPS,
        model: str | Compiled = "jaws") -> tuple[np.ndarray, dict[str, float | int]]:
    """A free-running model on ``t_out`` by the fixed-step scheme: (states (n, n_out), stats)."""
    check_settings(step, substeps, float(t_out[-1] - t_out[0]))
    fs = scheme(model)
    t_out = np.ascontiguousarray(t_out, dtype=np.float64)
    out = np.empty((t_out.size, fs.model.n_out))
    p, aux = fs.prepared(p, y0)
    switches = fs.run_fixed(p, aux, np.ascontiguousarray(y0, dtype=np.float64), t_out,
                            float(step), int(substeps), out)
    n_steps = steps_of(float(t_out[-1] - t_out[0]), float(step))[0]
    return out, {"step_s": float(step), "substeps": int(substeps), "steps": int(n_steps),
                 "switches": int(switches)}
