"""The clamps' normal contact force, eq. (2)/(10): F_p,j = max(0, k_j delta_j + c_j delta_dot_j).

With the penetrations taken from a trace (linear between its samples) or held, each clamp's
unclipped force is linear between samples; :func:`clamp_force_table` tabulates the exact
breakpoints of the clipped forces' sum N(t) and difference X_n(t), which the models and
integrators read by :func:`interp`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from berthcli.models import JIT
from berthcli.models.params import CDX, CSX, KDX, KSX


def clamp_forces_at(t, k, c, pen_t, pen, pen_rate) -> np.ndarray:
    """Normal force per clamp (len(t), 2) at times t, eq. (2): delta and delta_dot interpolated,
    then F_j = max(0, k_j delta_j + c_j delta_dot_j); k, c = (sx, dx)."""
    d = np.column_stack([np.interp(t, pen_t, pen[:, j]) for j in range(2)])
    r = np.column_stack([np.interp(t, pen_t, pen_rate[:, j]) for j in range(2)])
    return np.maximum(0.0, np.asarray(k) * d + np.asarray(c) * r)

@njit(**JIT)
def clamp_force_table(k_sx, c_sx, k_dx, c_dx, pen_t, pen, pen_rate):
    """Breakpoints (times, F_sx + F_dx, F_sx - F_dx) of the clamp forces of eq. (2).

    F_j(t) = max(0, k_j delta_j(t) + c_j delta_dot_j(t)) with delta and delta_dot linearly
    interpolated between samples: each clamp's unclipped force is linear in each interval, and
    the clip adds a breakpoint where a clamp's force crosses zero. Between consecutive
    breakpoints the sum N(t) and the difference X_n(t) are then exactly linear.
    """
    n = pen_t.shape[0]
    f = np.empty((n, 2))
    for i in range(n):
        f[i, 0] = k_sx * pen[i, 0] + c_sx * pen_rate[i, 0]
        f[i, 1] = k_dx * pen[i, 1] + c_dx * pen_rate[i, 1]
    times = np.empty(3 * n)
    total = np.empty(3 * n)
    diff = np.empty(3 * n)
    m = 0
    for i in range(n):
        if i > 0:
            # zero crossings of either clamp inside (t[i-1], t[i]), in time order
            ta = pen_t[i - 1]
            tb = pen_t[i]
            c0 = 2.0
            c1 = 2.0
            for j in range(2):
                fa = f[i - 1, j]
                fb = f[i, j]
                if (fa > 0.0 and fb < 0.0) or (fa < 0.0 and fb > 0.0):
                    w = fa / (fa - fb)
                    if j == 0:
                        c0 = w
                    else:
                        c1 = w
            for w in (min(c0, c1), max(c0, c1)):
                if w < 1.0:
                    fs = max(0.0, f[i - 1, 0] + w * (f[i, 0] - f[i - 1, 0]))
                    fd = max(0.0, f[i - 1, 1] + w * (f[i, 1] - f[i - 1, 1]))
                    times[m] = ta + w * (tb - ta)
                    total[m] = fs + fd
                    diff[m] = fs - fd
                    m += 1
        fs = max(0.0, f[i, 0])
        fd = max(0.0, f[i, 1])
        times[m] = pen_t[i]
        total[m] = fs + fd
        diff[m] = fs - fd
        m += 1
    return times[:m].copy(), total[:m].copy(), diff[:m].copy()

@njit(**JIT)
def normal_force_table(p, pen_t, pen, pen_rate):
    """Breakpoints (times, N) of N(t) = F_p,sx + F_p,dx for the paper model's parameters."""
    times, total, _ = clamp_force_table(p[KSX], p[CSX], p[KDX], p[CDX], pen_t, pen, pen_rate)
    return times, total

@njit(**JIT)
def bisect_right(a, x):
    """Number of entries of the sorted array ``a`` that are <= x."""
    lo = 0
    hi = a.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if x < a[mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo

@njit(**JIT)
def interp(t, xt, xv):
    """Linear interpolation in the table (xt, xv), held constant beyond its ends."""
    n = xt.shape[0]
    if t <= xt[0]:
        return xv[0]
    if t >= xt[n - 1]:
        return xv[n - 1]
    i = bisect_right(xt, t) - 1
    w = (t - xt[i]) / (xt[i + 1] - xt[i])
    return xv[i] + w * (xv[i + 1] - xv[i])

def hold_penetration(t0: float, t1: float, pen: tuple[float, float]):
    """Penetration table for the ``hold`` source: delta_j(t) = delta_j(t0), delta_dot_j = 0."""
    pen_t = np.array([t0, t1], dtype=np.float64)
    d = np.array([pen, pen], dtype=np.float64)
    return pen_t, d, np.zeros_like(d)


# --------------------------------------------------------------------------------------------
# The step policy of a model forced by the table: every step ends on a breakpoint
# --------------------------------------------------------------------------------------------
# X_n(t) and N(t) are piecewise linear between the table's breakpoints and enter every mode of
# the extended model, so its kernel steps end on the breakpoints (the sample times of a trace).
# A step that would end less than STRETCH (30 %) short of one is stretched to it: otherwise the
# controller's preferred step, just under the sample spacing, costs two steps per sample.
STRETCH = 1.3


@njit(**JIT)
def table_plan_step(mode, t, h, rejected, j, n_t, t_end, min_h, y, f0, p):
    """Where the step from ``t`` ends (the compiled interface's ``plan_step``): on the next
    breakpoint j of the table if it lies within the proposed step (stretched by STRETCH unless
    the last try was rejected), never past ``t_end``; returns (t_step, h, j)."""
    n_brk = n_t.shape[0]
    while j < n_brk and n_t[j] - t <= 10.0 * min_h:
        j += 1
    reach = h if rejected else STRETCH * h
    t_step = t + h
    if j < n_brk and n_t[j] < t + reach:
        t_step = n_t[j]
    if t_step > t_end:
        t_step = t_end
    return t_step, t_step - t, j


@njit(**JIT)
def table_forcing(mode, t, h, j, n_t, n_s, n_d, f):
    """N and X_n at both ends of a step inside the table interval before breakpoint ``j``
    (held beyond the table's ends), into f = (N start, N end, X_n start, X_n end)."""
    n_brk = n_t.shape[0]
    if j == 0 or j == n_brk:
        i = min(j, n_brk - 1)
        f[0] = f[1] = n_s[i]
        f[2] = f[3] = n_d[i]
    else:  # linear from breakpoint j - 1 to j
        w0 = (t - n_t[j - 1]) / (n_t[j] - n_t[j - 1])
        w1 = (t + h - n_t[j - 1]) / (n_t[j] - n_t[j - 1])
        f[0] = n_s[j - 1] + w0 * (n_s[j] - n_s[j - 1])
        f[2] = n_d[j - 1] + w0 * (n_d[j] - n_d[j - 1])
        f[1] = n_s[j - 1] + w1 * (n_s[j] - n_s[j - 1])
        f[3] = n_d[j - 1] + w1 * (n_d[j] - n_d[j - 1])


@njit(**JIT)
def table_stage_forcing(f, c, h):
    """(N, X_n) at the stage t + c h of a step planned by :func:`table_forcing`."""
    return f[0] + c * (f[1] - f[0]), f[2] + c * (f[3] - f[2])


@njit(**JIT)
def table_end_forcing(mode, f, h, t_step, n_t, n_s, n_d):
    """(N, X_n) at the step's end."""
    return f[1], f[3]



def table_clamps(law, t, pen_t, pen_d, pen_r) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normal force, penetration and its rate per clamp (n, 2) each at times ``t``: eq. (2)
    with ``law`` = (k_sx, c_sx, k_dx, c_dx) on the penetration table."""
    pen = np.column_stack([np.interp(t, pen_t, pen_d[:, j]) for j in range(2)])
    rate = np.column_stack([np.interp(t, pen_t, pen_r[:, j]) for j in range(2)])
    k_sx, c_sx, k_dx, c_dx = law
    return clamp_forces_at(t, (k_sx, k_dx), (c_sx, c_dx), pen_t, pen_d, pen_r), pen, rate
