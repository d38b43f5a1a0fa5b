"""Fixed-step RK4 at a step far below the physics: the accuracy reference (docs/models.md).

It shares the model (right-hand side, modes, stick reset) with every solver but none of their
machinery: no error control, no dense output, no event location. Modes switch at step ends, so
switch times are resolved to one step (0.25 us by default).
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from berthcli.integrate.closures import closure_njit
from berthcli.models import JIT, compiled
from berthcli.models.contact import clamp_force_table, interp
from berthcli.models.friction import next_mode
from berthcli.models.interface import Compiled


@cache
def reference(model: Compiled):
    """The compiled RK4 reference of ``model``'s every-state form (:attr:`Compiled.integrated`):
    ``rk4_fixed(p, y0, t_out, pen_t, pen_d, pen_r, h_max, out) -> switches``."""
    model = model.integrated
    n, n_aux = model.n_state, model.n_aux
    prepare, clamp_law, rhs, velocity = model.prepare, model.clamp_law, model.rhs, model.velocity
    switches, initial_mode, enter_band = model.switches, model.initial_mode, model.enter_band

    @closure_njit(**JIT)
    def rk4_fixed(p_in, y0, t_out, pen_t, pen_d, pen_r, h_max, out):
        """Classical RK4 at a step <= h_max that divides every output interval; returns the
        number of switches.

        Mode switches are checked at every step end (band entry, a reversal of the relative
        velocity within the step, static friction exhausted), so the switch times are resolved
        to one step: at h_max = 0.25 us that is far below anything the output grid can see.
        """
        p = p_in.copy()
        aux = np.zeros(n_aux)
        prepare(p, y0, aux)
        ksx, csx, kdx, cdx = clamp_law(p)
        n_t, n_s, n_d = clamp_force_table(ksx, csx, kdx, cdx, pen_t, pen_d, pen_r)
        t0 = t_out[0]
        y = y0.copy()
        k1 = np.empty(n)
        k2 = np.empty(n)
        k3 = np.empty(n)
        k4 = np.empty(n)
        tmp = np.empty(n)
        mode = initial_mode(y, p, aux, 0.0, interp(t0, n_t, n_s), interp(t0, n_t, n_d))
        out[0, :] = y
        count = 0
        for kk in range(t_out.shape[0] - 1):
            ta = t_out[kk]
            tb = t_out[kk + 1]
            m = int(math.ceil((tb - ta) / h_max - 1e-9))
            h = (tb - ta) / m
            for s in range(m):
                t = ta + s * h
                v0x, v0y, v0z = velocity(y, p, aux, t - t0)
                ns_mid, nd_mid = interp(t + 0.5 * h, n_t, n_s), interp(t + 0.5 * h, n_t, n_d)
                rhs(y, p, aux, mode, t - t0, interp(t, n_t, n_s), interp(t, n_t, n_d), k1)
                for i in range(n):
                    tmp[i] = y[i] + 0.5 * h * k1[i]
                rhs(tmp, p, aux, mode, t - t0 + 0.5 * h, ns_mid, nd_mid, k2)
                for i in range(n):
                    tmp[i] = y[i] + 0.5 * h * k2[i]
                rhs(tmp, p, aux, mode, t - t0 + 0.5 * h, ns_mid, nd_mid, k3)
                for i in range(n):
                    tmp[i] = y[i] + h * k3[i]
                ns_end, nd_end = interp(t + h, n_t, n_s), interp(t + h, n_t, n_d)
                rhs(tmp, p, aux, mode, t - t0 + h, ns_end, nd_end, k4)
                for i in range(n):
                    y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                g1, g2 = switches(mode, y, p, aux, t - t0 + h, ns_end, nd_end, v0x, v0y, v0z)
                if min(g1, g2) <= 0.0:
                    new, reset = next_mode(mode, g1, g2)
                    mode = enter_band(y, p, aux, t - t0 + h, ns_end, nd_end) if reset else new
                    count += 1
            out[kk + 1, :] = y
        return count

    return rk4_fixed


# The reference is only a reference where its fixed step resolves the physics (checked before
# every run, :func:`check_resolution`): the arm's fastest mode h * rate <= ARM_LIMIT (RK4's
# stability limit is 2.78 on the negative real axis; this keeps it accurate), and slip friction
# changes the relative velocity by at most FRICTION_LIMIT stick bands per step, so a crossing of
# zero inside one step (caught by the reversal test) stays small. Measured on the bundled cases
# at 0.25 us: 1.7e-6 m/s per step (paper model) and 1.9e-5 (extended) against a limit of 1e-4;
# contact k = 1e12 N/m gives 5e-2 m/s per step, and RK4 then returned ee_vz = -3.0e-3 m/s where
# the kernel, ode23t, ode15s and ode23s agree on 7.9e-4.
ARM_LIMIT = 0.5
FRICTION_LIMIT = 10.0  # stick bands eps_v per step


def check_resolution(p, n_max: float, h: float, model: str | Compiled = "paper") -> None:
    """Refuse (ComputationError) a run whose step ``h`` cannot resolve the model's physics."""
    from berthcli.errors import ComputationError

    model = compiled(model)
    name, rate = model.stiffest_rate(p)
    slope, eps_v = model.friction_step_rate(p, n_max)
    dv = slope * h
    band = FRICTION_LIMIT * eps_v
    if h * rate > ARM_LIMIT:
        raise ComputationError(
            f"rk4: its fixed step {h:g} s is too long for {name} = {rate:.3g} 1/s (h * rate = "
            f"{h * rate:.3g} > {ARM_LIMIT:g}): it is no accuracy reference here")
    if dv > band:
        raise ComputationError(
            f"rk4: at its fixed step {h:g} s slip friction (total normal force up to "
            f"{n_max:.3g} N) changes the relative velocity by {dv:.3g} m/s per step, more than "
            f"{FRICTION_LIMIT:g} stick bands ({band:g} m/s): it is no accuracy reference here")


def rk4_reference(
    p, y0, t_out, pen_t, pen_d, pen_r, h_max: float = 2.5e-7, model: str | Compiled = "paper"
) -> tuple[np.ndarray, int]:
    """States on ``t_out`` by fixed-step RK4 at a step of at most ``h_max`` seconds, and the
    number of stick-slip switches. Raises ComputationError where that step cannot resolve the
    physics (:func:`check_resolution`)."""
    model = compiled(model)
    t_out = np.ascontiguousarray(t_out, dtype=np.float64)
    p = np.ascontiguousarray(p, dtype=np.float64)
    pen = [np.ascontiguousarray(a, dtype=np.float64) for a in (pen_t, pen_d, pen_r)]
    n_max = float(clamp_force_table(*model.clamp_law(p), *pen)[1].max())
    dt = float(np.min(np.diff(t_out))) if t_out.size > 1 else h_max
    check_resolution(p, n_max, min(h_max, dt), model)
    full = model.integrated
    out = np.empty((t_out.size, full.n_out))
    switches = reference(model)(p, np.ascontiguousarray(y0, dtype=np.float64), t_out, *pen,
                                float(h_max), out)
    return out, int(switches)
