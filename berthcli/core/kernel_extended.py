"""The compiled integrator of the extended LPM (DESIGN §14): one run or a swarm in one call.

Same method and event handling as :mod:`berthcli.core.kernel` (Dormand-Prince 5(4) with dense
output, PI step control, the stick-slip switches located on the dense output by Illinois regula
falsi, the stick reset at band entry), on the full 36-state: here x is coupled to the rotations
and to the net clamp force, so it has no closed form.

Step control: the net clamp force X_n(t) enters every mode and, like N(t), is piecewise linear
between the penetration samples. Every step therefore ends on the next breakpoint of the force
table, so that the right-hand side is smooth within each step and the embedded error estimate
measures the method's error, not a kink of the forcing; with samples every 1e-4 s this caps the
step at 1e-4 s. Within that cap the error control sets the step, with two refinements measured
on the bundled traces: a step that would end less than STRETCH (30 %) short of a breakpoint is
stretched to it (otherwise the controller's preferred step, just under the sample spacing, costs
two steps per sample: 391 steps became 309), and the absolute tolerance on a body's rotations is
atol / L, L its lever to its action points (:func:`extended.absolute_tolerances`; 309 -> 285
steps, nearly all the 264 the breakpoints impose).

Stick map: with the steps pinned to the samples, the cost is per step. In stick the right-hand
side is linear in the state and X_n, so one Dormand-Prince step over a whole sample interval is
a fixed linear map of (y, X_n at both ends), error estimate and end-of-step F_req included.
:func:`_stick_map` builds it once per run by stepping the 38 unit vectors; every later stick
step over an interval of that length is then one small matrix product instead of six
right-hand sides (the shipped 1 mm/s run: 1666 -> 450 evaluations). It is the same
step, accepted by the same error norm; a step whose error exceeds 1, whose end breaks the stick
or whose interval has another length goes through the general path, which retries, locates the
switch or steps it as before.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from berthcli.core import rk
from berthcli.core.extended import (
    CDX,
    CSX,
    KDX,
    KSX,
    N_STATE,
    absolute_tolerances,
    contact_velocity,
    fill_derived,
    initial_mode,
    next_mode,
    rhs,
    switch_values,
    switch_values_with,
)
from berthcli.core.friction import JIT
from berthcli.core.kernel import (
    FAILED,
    MAX_EVENTS,
    N_STATS,
    STAT_EVENTS,
    STAT_REJECTED,
    STAT_RHS,
    STAT_STEPS,
    TOO_STIFF,
    over_budget,
)
from berthcli.core.lpm import bisect_right, clamp_force_table, interp
from berthcli.core.params import STICK

STRETCH = 1.3  # stretch a step by up to 30 % to end on the next breakpoint
# the stick map serves intervals of its own length to within this (relative): a uniform trace's
# sample spacing varies by ~1e-11 in floating point, whose effect on a step is far below atol
MAP_H_TOL = 1e-9


@njit(**JIT)
def _switch_at(mode, r, theta, t, h, p, n_t, n_s, n_d, v0x, v0y, v0z, ya):
    rk.dense(r, theta, ya)
    tt = t + theta * h
    g1, g2 = switch_values(mode, ya, p, interp(tt, n_t, n_s), interp(tt, n_t, n_d), v0x, v0y, v0z)
    return min(g1, g2)


@njit(**JIT)
def _initial_step(y, f, p, mode, ns, nd, rtol, atol, max_step, work, f1):
    """Hairer's starting step size (see :func:`rk.initial_probe`)."""
    h0 = rk.initial_probe(y, f, rtol, atol, max_step, work)
    rhs(work, p, mode, ns, nd, f1)
    return rk.initial_step(y, f, f1, h0, rtol, atol, max_step)


@njit(**JIT)
def _stick_map(p, h, k, ytmp, work, m):
    """The Dormand-Prince step of length ``h`` in STICK as the linear map it is there, into
    m (n + 2, 2 n + 2): row c is the step's response to the c-th entry of z = (y, X_n at the
    step start, X_n at its end); columns 0..n-1 the 5th-order solution, n..2n-1 the embedded
    error estimate, 2n and 2n + 1 F_req at the step's end (for the switch test). In stick the
    right-hand side is linear in y and X_n (the stick force F_req is) and N does not enter it;
    X_n is linear between breakpoints. Built by stepping each unit vector of z: n + 2 steps."""
    n = N_STATE
    for col in range(n + 2):
        for i in range(n):
            work[i] = 0.0
        x0 = 1.0 if col == n else 0.0
        x1 = 1.0 if col == n + 1 else 0.0
        if col < n:
            work[col] = 1.0
        rhs(work, p, STICK, 0.0, x0, k[0])
        for st in range(1, 6):
            c = rk.C[st]
            rk.stage_state(work, k, h, st, ytmp)
            rhs(ytmp, p, STICK, 0.0, x0 + c * (x1 - x0), k[st])
        rk.solution(work, k, h, ytmp)
        for i in range(n):
            m[col, i] = ytmp[i]
        m[col, 2 * n], m[col, 2 * n + 1] = rhs(ytmp, p, STICK, 0.0, x1, k[6])
        rk.error_estimate(k, h, ytmp)
        for i in range(n):
            m[col, n + i] = ytmp[i]


@njit(fastmath=True, **JIT)
def _apply_map(m, y, x0, x1, acc):
    """acc = m^T (y, x0, x1), row by row so that the inner loop vectorises (fastmath: the
    sums may be reassociated, which only reorders roundings)."""
    n = y.shape[0]
    for i in range(m.shape[1]):
        acc[i] = m[n, i] * x0 + m[n + 1, i] * x1
    for c in range(n):
        yc = y[c]
        for i in range(m.shape[1]):
            acc[i] += m[c, i] * yc


@njit(**JIT)
def _take_map_step(y, acc, rtol, atol, ynew):
    """ynew from :func:`_apply_map`'s result; returns the error norm of :func:`rk.error_norm`."""
    n = y.shape[0]
    err = 0.0
    for i in range(n):
        ynew[i] = acc[i]
        err += (acc[n + i] / (atol[i] + rtol * max(abs(y[i]), abs(acc[i])))) ** 2
    return math.sqrt(err / n)


@njit(**JIT)
def simulate_one(p_in, y0, t_out, pen_t, pen_d, pen_r, rtol, atol, max_step, out, stats):
    """Integrate the extended LPM; write the 36-state at every t_out into ``out`` (n, 36).

    Returns OK (0), FAILED (step size underflow or too many switches) or TOO_STIFF (the work
    budget of :data:`berthcli.core.kernel.WORK_STEPS` ran out).
    """
    n = N_STATE
    p = p_in.copy()
    fill_derived(p)
    n_t, n_s, n_d = clamp_force_table(p[KSX], p[CSX], p[KDX], p[CDX], pen_t, pen_d, pen_r)
    n_brk = n_t.shape[0]
    atol_v = absolute_tolerances(p, atol)
    k = np.empty((7, n))
    r = np.empty((5, n))
    y = y0.copy()
    ynew = np.empty(n)
    ytmp = np.empty(n)
    ya = np.empty(n)
    bracket = np.zeros(5)
    for i in range(N_STATS):
        stats[i] = 0
    t = t_out[0]
    t_end = t_out[t_out.shape[0] - 1]
    mode = initial_mode(y, p, interp(t, n_t, n_s), interp(t, n_t, n_d))
    out[0, :] = y
    i_out = 1
    rhs(y, p, mode, interp(t, n_t, n_s), interp(t, n_t, n_d), k[0])
    h = _initial_step(y, k[0], p, mode, interp(t, n_t, n_s), interp(t, n_t, n_d), rtol, atol_v,
                      max_step, ytmp, k[1])
    stats[STAT_RHS] += 2
    v0x, v0y, v0z = contact_velocity(y, p)
    min_h = 1e-14 * max(1.0, abs(t_end))
    err_old = 1e-4
    rejected = False
    k0_valid = True  # k[0] = f(t, y) (FSAL); a stick-map step leaves it stale
    m = np.empty((n + 2, 2 * n + 2))  # the stick map (_stick_map), built at its first use
    map_h = 0.0
    acc = np.empty(2 * n + 2)
    j = bisect_right(n_t, t)  # the next breakpoint; t only increases
    while t_end - t > 10.0 * min_h:
        while j < n_brk and n_t[j] - t <= 10.0 * min_h:
            j += 1
        reach = h if rejected else STRETCH * h  # stretch to the breakpoint, unless retrying
        t_step = t + h
        if j < n_brk and n_t[j] < t + reach:
            t_step = n_t[j]  # N(t) and X_n(t) are linear up to the next breakpoint
        if t_step > t_end:
            t_step = t_end
        h = t_step - t  # the step ends exactly on a breakpoint (an output time) when it reaches one
        if h < min_h:
            return FAILED
        if over_budget(stats, t - t_out[0]):
            return TOO_STIFF
        if j == 0 or j == n_brk:  # before or after the table: held
            i = min(j, n_brk - 1)
            ns0 = ns1 = n_s[i]
            nd0 = nd1 = n_d[i]
        else:  # linear from breakpoint j - 1 to j
            w0 = (t - n_t[j - 1]) / (n_t[j] - n_t[j - 1])
            w1 = (t + h - n_t[j - 1]) / (n_t[j] - n_t[j - 1])
            ns0 = n_s[j - 1] + w0 * (n_s[j] - n_s[j - 1])
            nd0 = n_d[j - 1] + w0 * (n_d[j] - n_d[j - 1])
            ns1 = n_s[j - 1] + w1 * (n_s[j] - n_s[j - 1])
            nd1 = n_d[j - 1] + w1 * (n_d[j] - n_d[j - 1])
        mapped = False  # the step was taken by the stick map, with no switch inside
        if (mode == STICK and 1 <= j < n_brk and t == n_t[j - 1] and t_step == n_t[j]
                and (i_out == t_out.shape[0] or t_out[i_out] >= t_step)):
            # a whole breakpoint interval in stick: the step is the precomputed linear map
            if map_h == 0.0:
                _stick_map(p, h, k, ytmp, ya, m)
                map_h = h
                k0_valid = False
                stats[STAT_RHS] += 7 * (n + 2)
            if abs(h - map_h) <= MAP_H_TOL * map_h:
                _apply_map(m, y, nd0, nd1, acc)
                err = _take_map_step(y, acc, rtol, atol_v, ynew)
                k0_valid = False
                if err <= 1.0:
                    g1, g2 = switch_values_with(STICK, ynew, p, ns1, acc[2 * n], acc[2 * n + 1],
                                                v0x, v0y, v0z)
                    mapped = min(g1, g2) > 0.0
            # otherwise (error too large, a switch inside, another interval length) the
            # step is taken, rejected or its switch located by the general path below
        if not mapped:
            if not k0_valid:
                rhs(y, p, mode, ns0, nd0, k[0])
                stats[STAT_RHS] += 1
                k0_valid = True
            for st in range(1, 6):
                c = rk.C[st]
                rk.stage_state(y, k, h, st, ytmp)
                rhs(ytmp, p, mode, ns0 + c * (ns1 - ns0), nd0 + c * (nd1 - nd0), k[st])
            rk.solution(y, k, h, ynew)
            fry, frz = rhs(ynew, p, mode, ns1, nd1, k[6])
            stats[STAT_RHS] += 6
            err = rk.error_norm(y, ynew, k, h, rtol, atol_v)
            if not err <= 1.0:
                stats[STAT_REJECTED] += 1
                h *= rk.reject_factor(err)
                rejected = True
                continue
            g1, g2 = switch_values_with(mode, ynew, p, ns1, fry, frz, v0x, v0y, v0z)
        stats[STAT_STEPS] += 1
        t_new = t_step
        # the dense output is needed only for an event or an output time inside the step
        dense_ready = False
        if i_out < t_out.shape[0] and t_out[i_out] < t_new:
            rk.dense_coefficients(y, ynew, k, h, r)
            dense_ready = True
        hit_hi = -1.0
        if min(g1, g2) <= 0.0:  # in slip this includes a reversal within the step
            hit_hi = 1.0
        if hit_hi > 0.0:
            if not dense_ready:
                rk.dense_coefficients(y, ynew, k, h, r)
            bracket[0] = 0.0
            bracket[1] = 1.0
            bracket[2] = _switch_at(mode, r, 0.0, t, h, p, n_t, n_s, n_d, v0x, v0y, v0z, ya)
            bracket[3] = _switch_at(mode, r, 1.0, t, h, p, n_t, n_s, n_d, v0x, v0y, v0z, ya)
            bracket[4] = 0.0
            for _ in range(200):
                if rk.bracket_done(bracket, h):
                    break
                theta = rk.bracket_propose(bracket)
                g = _switch_at(mode, r, theta, t, h, p, n_t, n_s, n_d, v0x, v0y, v0z, ya)
                rk.bracket_update(bracket, theta, g)
            hit_hi = bracket[1]
            t_new = t + hit_hi * h
            rk.dense(r, hit_hi, ynew)
        while i_out < t_out.shape[0] and t_out[i_out] <= t_new:
            if hit_hi < 0.0 and t_out[i_out] == t_new:
                out[i_out, :] = ynew
            else:
                rk.dense_row(r, min((t_out[i_out] - t) / h, 1.0), out, i_out)
            i_out += 1
        t = t_new
        for i in range(n):
            y[i] = ynew[i]
        if hit_hi > 0.0:
            stats[STAT_EVENTS] += 1
            if stats[STAT_EVENTS] > MAX_EVENTS:
                return FAILED
            ns = interp(t, n_t, n_s)
            nd = interp(t, n_t, n_d)
            mode = next_mode(mode, y, p, ns, nd, v0x, v0y, v0z)
            rhs(y, p, mode, ns, nd, k[0])
            h = _initial_step(y, k[0], p, mode, ns, nd, rtol, atol_v, max_step, ytmp, k[1])
            stats[STAT_RHS] += 2
        else:
            if not mapped:
                for i in range(n):
                    k[0, i] = k[6, i]
            h = min(h * rk.pi_factor(err, err_old, rejected), max_step)
            err_old = max(err, 1e-10)
            rejected = False
        v0x, v0y, v0z = contact_velocity(y, p)
    while i_out < t_out.shape[0]:
        out[i_out, :] = y
        i_out += 1
    return 0


@njit(cache=True, parallel=True, error_model="numpy")
def simulate_batch(P, y0, t_out, pen_t, pen_d, pen_r, rtol, atol, max_step, out, stats, status):
    """Integrate every parameter set (rows of ``P``) in one call, in parallel across cores."""
    for b in prange(P.shape[0]):
        status[b] = simulate_one(
            P[b], y0, t_out, pen_t, pen_d, pen_r, rtol, atol, max_step, out[b], stats[b]
        )

