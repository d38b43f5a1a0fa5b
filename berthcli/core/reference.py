"""Fixed-step RK4 at a step far below the physics: the accuracy reference (DESIGN §7, §9).

It shares the model (right-hand side, modes, stick reset) with every solver but none of their
machinery: no error control, no dense output, no event location. Modes switch at step ends, so
switch times are resolved to one step (0.25 us by default).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from berthcli.core import extended as ext
from berthcli.core.lpm import (
    JIT,
    clamp_force_table,
    initial_mode,
    interp,
    next_mode,
    normal_force_table,
    relative_velocity,
    rhs,
    switch_values,
)
from berthcli.core.params import N_STATE


@njit(**JIT)
def rk4_fixed(p, y0, t_out, pen_t, pen_d, pen_r, h_max, out):
    """Classical RK4 at a step <= h_max that divides every output interval; returns switches.

    Mode switches are checked at every step end (band entry, a reversal of the relative
    velocity within the step, static friction exhausted), so the switch times are resolved to
    one step: at h_max = 0.25 us that is far below anything the output grid can see.
    """
    n = N_STATE
    n_t, n_v = normal_force_table(p, pen_t, pen_d, pen_r)
    y = y0.copy()
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    mode = initial_mode(y, p, interp(t_out[0], n_t, n_v))
    out[0, :] = y
    switches = 0
    for k in range(t_out.shape[0] - 1):
        ta = t_out[k]
        tb = t_out[k + 1]
        m = int(math.ceil((tb - ta) / h_max - 1e-9))
        h = (tb - ta) / m
        for s in range(m):
            t = ta + s * h
            v0x, v0y, v0z = relative_velocity(y)
            n_mid = interp(t + 0.5 * h, n_t, n_v)
            rhs(y, p, mode, interp(t, n_t, n_v), k1)
            for i in range(n):
                tmp[i] = y[i] + 0.5 * h * k1[i]
            rhs(tmp, p, mode, n_mid, k2)
            for i in range(n):
                tmp[i] = y[i] + 0.5 * h * k2[i]
            rhs(tmp, p, mode, n_mid, k3)
            for i in range(n):
                tmp[i] = y[i] + h * k3[i]
            n_end = interp(t + h, n_t, n_v)
            rhs(tmp, p, mode, n_end, k4)
            for i in range(n):
                y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            g1, g2 = switch_values(mode, y, p, n_end, v0x, v0y, v0z)
            if min(g1, g2) <= 0.0:
                mode = next_mode(mode, y, p, n_end, v0x, v0y, v0z)
                switches += 1
        out[k + 1, :] = y
    return switches


def rk4_reference(
    p, y0, t_out, pen_t, pen_d, pen_r, h_max: float = 2.5e-7, model: str = "paper"
) -> tuple[np.ndarray, int]:
    """States on ``t_out`` by fixed-step RK4 at a step of at most ``h_max`` seconds, and the
    number of stick-slip switches."""
    t_out = np.ascontiguousarray(t_out, dtype=np.float64)
    extended = model == "extended"
    out = np.empty((t_out.size, ext.N_STATE if extended else N_STATE))
    switches = (rk4_fixed_extended if extended else rk4_fixed)(
        np.ascontiguousarray(p, dtype=np.float64), np.ascontiguousarray(y0, dtype=np.float64),
        t_out, np.ascontiguousarray(pen_t, dtype=np.float64),
        np.ascontiguousarray(pen_d, dtype=np.float64),
        np.ascontiguousarray(pen_r, dtype=np.float64), float(h_max), out,
    )  # fmt: skip
    return out, int(switches)


@njit(**JIT)
def rk4_fixed_extended(p, y0, t_out, pen_t, pen_d, pen_r, h_max, out):
    """:func:`rk4_fixed` for the extended LPM (its right-hand side also takes X_n(t)).

    The loop is the same as the paper model's; numba cannot cache one loop over two models
    passed as functions, and this reference is small.
    """
    n = ext.N_STATE
    n_t, n_s, n_d = clamp_force_table(
        p[ext.KSX], p[ext.CSX], p[ext.KDX], p[ext.CDX], pen_t, pen_d, pen_r
    )
    y = y0.copy()
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    mode = ext.initial_mode(y, p, interp(t_out[0], n_t, n_s), interp(t_out[0], n_t, n_d))
    out[0, :] = y
    switches = 0
    for k in range(t_out.shape[0] - 1):
        ta = t_out[k]
        tb = t_out[k + 1]
        m = int(math.ceil((tb - ta) / h_max - 1e-9))
        h = (tb - ta) / m
        for s in range(m):
            t = ta + s * h
            v0x, v0y, v0z = ext.contact_velocity(y, p)
            ns_mid, nd_mid = interp(t + 0.5 * h, n_t, n_s), interp(t + 0.5 * h, n_t, n_d)
            ext.rhs(y, p, mode, interp(t, n_t, n_s), interp(t, n_t, n_d), k1)
            for i in range(n):
                tmp[i] = y[i] + 0.5 * h * k1[i]
            ext.rhs(tmp, p, mode, ns_mid, nd_mid, k2)
            for i in range(n):
                tmp[i] = y[i] + 0.5 * h * k2[i]
            ext.rhs(tmp, p, mode, ns_mid, nd_mid, k3)
            for i in range(n):
                tmp[i] = y[i] + h * k3[i]
            ns_end, nd_end = interp(t + h, n_t, n_s), interp(t + h, n_t, n_d)
            ext.rhs(tmp, p, mode, ns_end, nd_end, k4)
            for i in range(n):
                y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            g1, g2 = ext.switch_values(mode, y, p, ns_end, nd_end, v0x, v0y, v0z)
            if min(g1, g2) <= 0.0:
                mode = ext.next_mode(mode, y, p, ns_end, nd_end, v0x, v0y, v0z)
                switches += 1
        out[k + 1, :] = y
    return switches
