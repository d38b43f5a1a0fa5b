"""Fixed-step RK4 at a step far below the physics: the accuracy reference (docs/models.md).

It shares the model (right-hand side, modes, stick reset) with every solver but none of their
machinery: no error control, no dense output, no event location. Modes switch at step ends, so
switch times are resolved to one step (0.25 us by default).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from berthcli.models import JAWS, JIT, MODEL_IDS, N_STATE, PAPER
from berthcli.models import extended as ext
from berthcli.models import jaws as jm
from berthcli.models import paper as pm
from berthcli.models.contact import clamp_force_table, interp
from berthcli.models.params import CDX, CSX, EPSV, KDX, KSX


@njit(**JIT)
def _rhs(model, y, p, mode, ns, nd, dy):
    if model == PAPER:
        pm.rhs(y, p, mode, ns, dy)
    elif model == JAWS:
        jm.rhs(y, p, mode, dy)
    else:
        ext.rhs(y, p, mode, ns, nd, dy)


@njit(**JIT)
def _anchor(model, y, p):
    return pm.relative_velocity(y) if model == PAPER else ext.contact_velocity(y, p)


@njit(**JIT)
def rk4_fixed(model, p, y0, t_out, pen_t, pen_d, pen_r, h_max, out):
    """Classical RK4 at a step <= h_max that divides every output interval; returns switches.

    Mode switches are checked at every step end (band entry, a reversal of the relative
    velocity within the step, static friction exhausted), so the switch times are resolved to
    one step: at h_max = 0.25 us that is far below anything the output grid can see.
    """
    n = y0.shape[0]
    if model == PAPER:
        n_t, n_s, n_d = clamp_force_table(p[KSX], p[CSX], p[KDX], p[CDX], pen_t, pen_d, pen_r)
    else:
        n_t, n_s, n_d = clamp_force_table(p[ext.KSX], p[ext.CSX], p[ext.KDX], p[ext.CDX], pen_t,
                                          pen_d, pen_r)
    y = y0.copy()
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    ns0 = interp(t_out[0], n_t, n_s)
    if model == PAPER:
        mode = pm.initial_mode(y, p, ns0)
    elif model == JAWS:
        mode = jm.initial_mode(y, p)
    else:
        mode = ext.initial_mode(y, p, ns0, interp(t_out[0], n_t, n_d))
    out[0, :] = y
    switches = 0
    for k in range(t_out.shape[0] - 1):
        ta = t_out[k]
        tb = t_out[k + 1]
        m = int(math.ceil((tb - ta) / h_max - 1e-9))
        h = (tb - ta) / m
        for s in range(m):
            t = ta + s * h
            v0x, v0y, v0z = _anchor(model, y, p)
            ns_mid, nd_mid = interp(t + 0.5 * h, n_t, n_s), interp(t + 0.5 * h, n_t, n_d)
            _rhs(model, y, p, mode, interp(t, n_t, n_s), interp(t, n_t, n_d), k1)
            for i in range(n):
                tmp[i] = y[i] + 0.5 * h * k1[i]
            _rhs(model, tmp, p, mode, ns_mid, nd_mid, k2)
            for i in range(n):
                tmp[i] = y[i] + 0.5 * h * k2[i]
            _rhs(model, tmp, p, mode, ns_mid, nd_mid, k3)
            for i in range(n):
                tmp[i] = y[i] + h * k3[i]
            ns_end, nd_end = interp(t + h, n_t, n_s), interp(t + h, n_t, n_d)
            _rhs(model, tmp, p, mode, ns_end, nd_end, k4)
            for i in range(n):
                y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            if model == PAPER:
                g1, g2 = pm.switch_values(mode, y, p, ns_end, v0x, v0y, v0z)
                if min(g1, g2) <= 0.0:
                    mode = pm.next_mode(mode, y, p, ns_end, v0x, v0y, v0z)
                    switches += 1
            elif model == JAWS:
                g1, g2 = jm.switch_values(mode, y, p, v0x, v0y, v0z)
                if min(g1, g2) <= 0.0:
                    mode = jm.next_mode(mode, y, p, v0x, v0y, v0z)
                    switches += 1
            else:
                g1, g2 = ext.switch_values(mode, y, p, ns_end, nd_end, v0x, v0y, v0z)
                if min(g1, g2) <= 0.0:
                    mode = ext.next_mode(mode, y, p, ns_end, nd_end, v0x, v0y, v0z)
                    switches += 1
        out[k + 1, :] = y
    return switches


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


def check_resolution(p, n_max: float, h: float, model: str = "paper") -> None:
    """Refuse (ComputationError) a run whose step ``h`` cannot resolve the model's physics."""
    from berthcli.errors import ComputationError

    name, rate = {"paper": pm, "extended": ext, "jaws": jm}[model].stiffest_rate(p)
    dv = (pm if model == "paper" else ext).friction_step_rate(p, n_max) * h
    band = FRICTION_LIMIT * p[EPSV if model == "paper" else ext.EPSV]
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
    p, y0, t_out, pen_t, pen_d, pen_r, h_max: float = 2.5e-7, model: str = "paper"
) -> tuple[np.ndarray, int]:
    """States on ``t_out`` by fixed-step RK4 at a step of at most ``h_max`` seconds, and the
    number of stick-slip switches. Raises ComputationError where that step cannot resolve the
    physics (:func:`check_resolution`)."""
    t_out = np.ascontiguousarray(t_out, dtype=np.float64)
    p = np.ascontiguousarray(p, dtype=np.float64)
    pen = [np.ascontiguousarray(a, dtype=np.float64) for a in (pen_t, pen_d, pen_r)]
    ks = (KSX, CSX, KDX, CDX) if model == "paper" else (ext.KSX, ext.CSX, ext.KDX, ext.CDX)
    clamps = tuple(p[i] for i in ks)
    n_max = float(clamp_force_table(*clamps, *pen)[1].max())
    dt = float(np.min(np.diff(t_out))) if t_out.size > 1 else h_max
    check_resolution(p, n_max, min(h_max, dt), model)
    out = np.empty((t_out.size, N_STATE[MODEL_IDS[model]]))
    switches = rk4_fixed(MODEL_IDS[model], p, np.ascontiguousarray(y0, dtype=np.float64), t_out,
                         *pen, float(h_max), out)
    return out, int(switches)
