"""The one compiled switch/event driver: one run or a whole PSO swarm in one call, either model.

The model is chosen by an integer (:data:`PAPER`, :data:`EXTENDED`); everything that is not the
model's is shared: the step, its error control, the dense output, the events, the output grid,
the work budget. What differs is the model's physics and the step policy that suits it.

Method: Dormand-Prince 5(4) with local extrapolation, FSAL, step-size control on the embedded
error estimate (PI control, as in dopri5), and Hairer's 4th-order continuous extension (dense
output), :mod:`berthcli.integrate.rk`. Why:

- inside the calibration bounds the problem is at most mildly stiff (in slip the arm damper acts
  on the 14 kg end-effector alone, c/m3 <= 1.5e4 1/s; in stick on 514 kg), so an explicit
  method, whose stability limit the error control finds by itself, is cheaper per step than an
  implicit one;
- the model is piecewise smooth: each friction mode (stick, slip, breakaway) has a smooth
  right-hand side, so a high-order method takes long steps between the switches;
- the dense output gives the state anywhere inside a step at 4th order, which serves both the
  output grid (the reference trace's samples) and the location of the switches.

Events: after every accepted step the switch functions of the current mode are checked (see
below where), a switch inside a step is located on the dense output by Illinois regula falsi to
1e-13 s on the side where the function has crossed, the step is cut there, the stick reset is
applied where the band is entered, and integration restarts in the new mode. A reversal of the
relative velocity within a slip step counts as entering the band.

Work budget: after :data:`WORK_STEPS` steps the mean step since t0 must stay above
:data:`MIN_MEAN_STEP`, or the run is abandoned as too stiff, naming the stiffest mode (arm
damping 1e12 N s/m once ran for minutes at steps of 4e-11 s).

The models:

- ``PAPER`` (eq. 7), :mod:`berthcli.models.paper`: x in closed form, the 12 tangential states
  integrated. N(t) enters only through slip friction, so slip steps end on the normal-force
  table's breakpoints (the right-hand side is smooth within each step) and stick steps probe the
  switch at the breakpoints inside them, skipped while static friction is far from exhausted
  (:func:`_stick_is_safe`); slip steps aim short of a zero of the relative velocity
  (:func:`_slip_step_limit`).
- ``EXTENDED`` (rotations and the net clamp force), :mod:`berthcli.models.extended`: the full
  36-state. X_n(t) enters every mode and, like N(t), is piecewise linear between the samples, so
  every step ends on the next breakpoint; with samples every 1e-4 s this caps the step at 1e-4 s.
  A step that would end less than STRETCH (30 %) short of a breakpoint is stretched to it
  (otherwise the controller's preferred step, just under the sample spacing, costs two steps per
  sample: 391 steps became 309), and the absolute tolerance on a body's rotations is atol / L, L
  its lever to its action points (309 -> 285 steps, nearly all the 264 the breakpoints impose).
  Stick map: with the steps pinned to the samples, the cost is per step. In stick the
  right-hand side is linear in the state and X_n, so one step over a whole sample interval is a
  fixed linear map of (y, X_n at both ends), error estimate and end-of-step F_req included;
  :func:`_stick_map` builds it once per run by stepping the 38 unit vectors, and every later
  stick step over an interval of that length is one small matrix product instead of six
  right-hand sides (the shipped 1 mm/s run: 1666 -> 450 evaluations). It is the same step,
  accepted by the same error norm; a step whose error exceeds 1, whose end breaks the stick or
  whose interval has another length goes through the general path.
"""


from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from berthcli.integrate import rk
from berthcli.models import EXTENDED, JAWS, JIT, MODEL_IDS, N_STATE, PAPER
from berthcli.models import extended as ext
from berthcli.models import jaws as jm
from berthcli.models import paper as pm
from berthcli.models.contact import bisect_right, clamp_force_table, interp
from berthcli.models.friction import outside_band
from berthcli.models.params import CDX, CSX, EPSV, KDX, KSX, M2, M3, MUS, SLIP, STICK, XYZ

STAT_STEPS, STAT_REJECTED, STAT_RHS, STAT_EVENTS = range(4)
N_STATS = 4
MAX_EVENTS = 100_000
# Status of a run: finished, abandoned (step size underflow, too many switches), or too stiff
# for the explicit method (the work budget ran out).
OK, FAILED, TOO_STIFF = 0, -1, -2
# Work budget: after WORK_STEPS steps (accepted or rejected) the mean step since t0 must stay
# above MIN_MEAN_STEP. Real runs take a few hundred to a few thousand steps.
WORK_STEPS = 1_000_000
MIN_MEAN_STEP = 1e-8  # s
STRETCH = 1.3  # stretch a step by up to 30 % to end on the next breakpoint
# the stick map serves intervals of its own length to within this (relative): a uniform trace's
# sample spacing varies by ~1e-11 in floating point, whose effect on a step is far below atol
MAP_H_TOL = 1e-9


@njit(**JIT)
def over_budget(stats, elapsed):
    """True when the run has used up its work budget (see WORK_STEPS)."""
    return stats[STAT_STEPS] + stats[STAT_REJECTED] > WORK_STEPS + elapsed / MIN_MEAN_STEP


@njit(**JIT)
def _slip_step_limit(yt, f, p):
    """Longest slip step that ends before the relative velocity could reach zero.

    Slip friction flips direction where the tangential relative velocity passes through zero;
    aiming the step end at s = eps_v/2 (inside the band, short of zero) keeps the right-hand side
    smooth over a step that contains the band entry, so the switch is located on a smooth dense
    output instead of being approached by a cascade of rejected steps.
    """
    vy = yt[10] - yt[8]
    vz = yt[11] - yt[9]
    s = math.sqrt(vy * vy + vz * vz)
    ay = f[10] - f[8]
    az = f[11] - f[9]
    rate = (vy * ay + vz * az) / s if s > 0.0 else 0.0  # ds/dt
    if rate >= 0.0 or s <= p[EPSV]:
        return np.inf
    return (s - 0.5 * p[EPSV]) / -rate


@njit(**JIT)
def _stick_is_safe(y, ynew, p, n_t, n_v, j, t, t_new):
    """True when the stick cannot break inside the step: |F_req| at both ends is below half of
    mu_s times the smallest N(t) over the step (F_req is linear in the state, which the step's
    error control keeps close to polynomial, so its excursion between the ends is far smaller
    than that margin)."""
    n_min = min(interp(t, n_t, n_v), interp(t_new, n_t, n_v))
    while j < n_t.shape[0] and n_t[j] < t_new:
        n_min = min(n_min, n_v[j])
        j += 1
    cap = 0.5 * p[MUS] * n_min
    share = p[M2] / (p[M2] + p[M3])
    for yy in (y, ynew):
        fay, faz = pm.tangential_arm_force(yy, p)
        if share * share * (fay * fay + faz * faz) > cap * cap:
            return False
    return True


@njit(**JIT)
def _stick_map(p, h, k, ytmp, work, m):
    """The Dormand-Prince step of length ``h`` in STICK as the linear map it is there, into
    m (n + 2, 2 n + 2): row c is the step's response to the c-th entry of z = (y, X_n at the
    step start, X_n at its end); columns 0..n-1 the 5th-order solution, n..2n-1 the embedded
    error estimate, 2n and 2n + 1 F_req at the step's end (for the switch test). In stick the
    right-hand side is linear in y and X_n (the stick force F_req is) and N does not enter it;
    X_n is linear between breakpoints. Built by stepping each unit vector of z: n + 2 steps."""
    n = ext.N_STATE
    for col in range(n + 2):
        for i in range(n):
            work[i] = 0.0
        x0 = 1.0 if col == n else 0.0
        x1 = 1.0 if col == n + 1 else 0.0
        if col < n:
            work[col] = 1.0
        ext.rhs(work, p, STICK, 0.0, x0, k[0])
        for st in range(1, 6):
            c = rk.C[st]
            rk.stage_state(work, k, h, st, ytmp)
            ext.rhs(ytmp, p, STICK, 0.0, x0 + c * (x1 - x0), k[st])
        rk.solution(work, k, h, ytmp)
        for i in range(n):
            m[col, i] = ytmp[i]
        m[col, 2 * n], m[col, 2 * n + 1] = ext.rhs(ytmp, p, STICK, 0.0, x1, k[6])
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
def _rhs(model, y, p, mode, ns, nd, vx, dy):
    """The model's right-hand side (integrated states) into ``dy``; returns F_req (the switch
    test reuses it; zeros for the paper model) and the total normal force N: ``ns`` from the
    force table, or the free-running model's own."""
    if model == PAPER:
        pm.tangential_rhs(y, p, mode, ns, vx, dy)
        return 0.0, 0.0, ns
    if model == JAWS:
        return jm.rhs(y, p, mode, dy)
    fry, frz = ext.rhs(y, p, mode, ns, nd, dy)
    return fry, frz, ns


@njit(**JIT)
def _initial_step(model, y, f, p, mode, ns, nd, vx, rtol, atol, max_step, work, f1):
    """Hairer's starting step size: an explicit Euler probe of the second derivative."""
    h0 = rk.initial_probe(y, f, rtol, atol, max_step, work)
    _rhs(model, work, p, mode, ns, nd, vx, f1)
    return rk.initial_step(y, f, f1, h0, rtol, atol, max_step)


@njit(**JIT)
def _anchor(model, y, p, vx):
    """The relative velocity at the contact at the start of a step (the reversal test's
    reference)."""
    if model == PAPER:
        return vx, y[10] - y[8], y[11] - y[9]
    return ext.contact_velocity(y, p)


@njit(**JIT)
def _switch_at(model, mode, r, theta, t, h, t_start, p, y0, n_t, n_s, n_d, v0x, v0y, v0z, xyz,
               ya, xbuf):
    """The smaller switch function of ``mode`` at theta of the current step (dense output)."""
    rk.dense(r, theta, ya)
    tt = t + theta * h
    if model == PAPER:
        vx = pm.x_relative_velocity(p, y0, tt - t_start, xbuf) if xyz else 0.0
        return pm.tangential_switch(mode, ya, p, interp(tt, n_t, n_s), vx, v0x, v0y, v0z)
    if model == JAWS:
        g1, g2 = jm.switch_values(mode, ya, p, v0x, v0y, v0z)
    else:
        g1, g2 = ext.switch_values(mode, ya, p, interp(tt, n_t, n_s), interp(tt, n_t, n_d), v0x,
                                   v0y, v0z)
    return min(g1, g2)


@njit(**JIT)
def _store(model, y, out, i_out):
    if model == PAPER:
        pm.store_tangential(y, out, i_out)
    else:
        out[i_out, :] = y


@njit(**JIT)
def _store_dense(model, r, theta, out, i_out):
    if model == PAPER:
        pm.store_tangential_dense(r, theta, out, i_out)
    else:
        rk.dense_row(r, theta, out, i_out)


@njit(**JIT)
def simulate_one(model, p_in, y0, t_out, pen_t, pen_d, pen_r, rtol, atol, max_step, out, stats):
    """Integrate ``model`` from t_out[0] to t_out[-1]; write the full state (18 or 36 numbers)
    at every t_out into ``out``.

    ``p_in``: the model's parameter vector; ``y0``: its state at t_out[0]; ``pen_*``: the
    penetration table (times, delta (n, 2), delta_dot (n, 2)). ``stats`` receives steps,
    rejected steps, right-hand-side evaluations and switches. Returns ``OK``,
    ``FAILED`` (step size underflow, too many switches) or ``TOO_STIFF`` (the
    work budget ran out).
    """
    paper = model == PAPER
    p = p_in.copy()
    if paper:
        n = pm.NT
        ksx, csx, kdx, cdx, epsv, xyz = p[KSX], p[CSX], p[KDX], p[CDX], p[EPSV], p[XYZ] > 0.5
    else:
        if model == JAWS:
            jm.fill_derived(p)
        else:
            ext.fill_derived(p)
        n = jm.N_STATE if model == JAWS else ext.N_STATE
        ksx, csx, kdx, cdx = p[ext.KSX], p[ext.CSX], p[ext.KDX], p[ext.CDX]
        epsv, xyz = p[ext.EPSV], False  # the extended model's slip speed is its own business
    n_t, n_s, n_d = clamp_force_table(ksx, csx, kdx, cdx, pen_t, pen_d, pen_r)
    n_brk = n_t.shape[0]
    if paper:
        atol_v = np.full(n, atol)
    elif model == JAWS:
        atol_v = jm.absolute_tolerances(p, atol)
    else:
        atol_v = ext.absolute_tolerances(p, atol)
    k = np.empty((7, n))
    r = np.empty((5, n))
    y = np.empty(n)
    if paper:
        for i in range(n):
            y[i] = y0[pm.TANGENTIAL[i]]
    else:
        for i in range(n):
            y[i] = y0[i]
    ynew = np.empty(n)
    ytmp = np.empty(n)
    ya = np.empty(n)
    xbuf = y0.copy()
    vxs = np.zeros(6)
    bracket = np.zeros(5)
    m = np.empty((n + 2, 2 * n + 2)) if not paper else np.empty((1, 1))  # the stick map
    map_h = 0.0
    acc = np.empty(2 * n + 2)
    for i in range(N_STATS):
        stats[i] = 0
    t_start = t_out[0]
    t = t_start
    t_end = t_out[t_out.shape[0] - 1]
    ns0 = interp(t, n_t, n_s)
    nd0 = interp(t, n_t, n_d)
    vx = 0.0
    if paper:
        vx = pm.x_relative_velocity(p, y0, 0.0, xbuf) if xyz else 0.0
        if outside_band(vx, y[10] - y[8], y[11] - y[9], epsv, xyz):
            mode = SLIP
        else:
            mode = pm.tangential_enter_band(y, p, ns0, vx)
        pm.x_axis_grid(p, y0, t_out, out)
    elif model == JAWS:
        mode = jm.initial_mode(y, p)
    else:
        mode = ext.initial_mode(y, p, ns0, nd0)
    i_out = 0
    while i_out < t_out.shape[0] and t_out[i_out] <= t:
        _store(model, y, out, i_out)
        i_out += 1
    _rhs(model, y, p, mode, ns0, nd0, vx, k[0])
    h = _initial_step(model, y, k[0], p, mode, ns0, nd0, vx, rtol, atol_v, max_step, ytmp, k[1])
    stats[STAT_RHS] += 2
    v0x, v0y, v0z = _anchor(model, y, p, vx)
    min_h = 1e-14 * max(1.0, abs(t_end))
    err_old = 1e-4
    rejected = False
    k0_valid = True  # k[0] = f(t, y) (FSAL); a stick-map step leaves it stale
    j = bisect_right(n_t, t)  # the next breakpoint
    while t_end - t > 10.0 * min_h:
        # --- the step and its forcing ---------------------------------------------------------
        if paper:  # slip steps end on the breakpoints of N(t); N is constant over a stick step
            j = bisect_right(n_t, t)
            while j < n_brk and n_t[j] - t <= 10.0 * min_h:
                j += 1
            if mode != STICK and j < n_brk and n_t[j] < t + h:
                h = n_t[j] - t
            if mode == SLIP:
                h = min(h, _slip_step_limit(y, k[0], p))
            if t + h > t_end:
                h = t_end - t
            t_step = t + h
        else:  # every step ends on a breakpoint: X_n(t) enters every mode
            while j < n_brk and n_t[j] - t <= 10.0 * min_h:
                j += 1
            reach = h if rejected else STRETCH * h
            t_step = t + h
            if j < n_brk and n_t[j] < t + reach:
                t_step = n_t[j]
            if t_step > t_end:
                t_step = t_end
            h = t_step - t
        if h < min_h:
            return FAILED
        if over_budget(stats, t - t_start):
            return TOO_STIFF
        if paper:
            na = interp(t, n_t, n_s)
            nb = 0.0
            if mode != STICK and j < n_brk:
                nb = (n_s[j] - na) / (n_t[j] - t)
            ns0 = ns1 = nd0 = nd1 = 0.0
        else:
            na = nb = 0.0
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
        g1 = g2 = 1.0
        mapped = False  # the step was the stick map, with no switch inside
        if (model == EXTENDED and mode == STICK and 1 <= j < n_brk and t == n_t[j - 1]
                and t_step == n_t[j] and (i_out == t_out.shape[0] or t_out[i_out] >= t_step)):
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
                    g1, g2 = ext.switch_values_with(STICK, ynew, p, ns1, acc[2 * n],
                                                    acc[2 * n + 1], v0x, v0y, v0z)
                    mapped = min(g1, g2) > 0.0
        vx_end = 0.0
        if not mapped:
            # --- one Dormand-Prince step ---------------------------------------------------
            if not k0_valid:
                _rhs(model, y, p, mode, ns0, nd0, 0.0, k[0])
                stats[STAT_RHS] += 1
                k0_valid = True
            if xyz:  # u3x - u2x at the stage times, from the closed-form x axis
                for st in range(6):
                    vxs[st] = pm.x_relative_velocity(p, y0, t - t_start + rk.C[st] * h, xbuf)
            for st in range(1, 6):
                c = rk.C[st]
                rk.stage_state(y, k, h, st, ytmp)
                if paper:
                    _rhs(model, ytmp, p, mode, na + nb * c * h, 0.0, vxs[st], k[st])
                else:
                    _rhs(model, ytmp, p, mode, ns0 + c * (ns1 - ns0), nd0 + c * (nd1 - nd0),
                         0.0, k[st])
            rk.solution(y, k, h, ynew)
            vx_end = vxs[5]
            if paper:
                fry, frz, n_end = _rhs(model, ynew, p, mode, na + nb * h, 0.0, vx_end, k[6])
            else:
                fry, frz, n_end = _rhs(model, ynew, p, mode, ns1, nd1, 0.0, k[6])
            stats[STAT_RHS] += 6
            err = rk.error_norm(y, ynew, k, h, rtol, atol_v)
            if not err <= 1.0:  # also rejects NaN
                stats[STAT_REJECTED] += 1
                h *= rk.reject_factor(err)
                rejected = True
                continue
            if model == JAWS:
                g1, g2 = jm.switch_values_with(mode, ynew, p, fry, frz, n_end, v0x, v0y, v0z)
            elif not paper:
                g1, g2 = ext.switch_values_with(mode, ynew, p, ns1, fry, frz, v0x, v0y, v0z)
        stats[STAT_STEPS] += 1
        t_new = t_step  # the extended model's step ends exactly on its breakpoint
        dense_ready = False
        if paper:  # the paper kernel always prepares the dense output
            rk.dense_coefficients(y, ynew, k, h, r)
            dense_ready = True
        elif i_out < t_out.shape[0] and t_out[i_out] < t_new:
            rk.dense_coefficients(y, ynew, k, h, r)
            dense_ready = True
        # --- switch detection -----------------------------------------------------------------
        hit_lo = 0.0
        hit_hi = -1.0
        if paper:  # step end, and N(t) breakpoints inside a stick step
            if mode == STICK and not xyz and _stick_is_safe(y, ynew, p, n_t, n_s, j, t,
                                                               t_new):
                j = n_brk  # far from exhausting static friction: no need to probe inside
            if mode == STICK:
                prev = 0.0
                while j < n_brk and n_t[j] < t_new:
                    theta = (n_t[j] - t) / h
                    if _switch_at(model, mode, r, theta, t, h, t_start, p, y0, n_t, n_s, n_d,
                                  v0x, v0y, v0z, xyz, ya, xbuf) <= 0.0:
                        hit_lo = prev
                        hit_hi = theta
                        break
                    prev = theta
                    j += 1
                if hit_hi < 0.0:
                    if pm.tangential_switch(mode, ynew, p, interp(t_new, n_t, n_s), vx_end, v0x,
                                            v0y, v0z) <= 0.0:
                        hit_lo = prev
                        hit_hi = 1.0
            elif pm.tangential_switch(mode, ynew, p, na + nb * h, vx_end, v0x, v0y, v0z) <= 0.0:
                hit_hi = 1.0
        elif min(g1, g2) <= 0.0:  # in slip this includes a reversal within the step
            hit_hi = 1.0
        if hit_hi > 0.0:
            if not dense_ready:
                rk.dense_coefficients(y, ynew, k, h, r)
            # Illinois regula falsi on the dense output for the first crossing in the bracket
            bracket[0] = hit_lo
            bracket[1] = hit_hi
            bracket[2] = _switch_at(model, mode, r, hit_lo, t, h, t_start, p, y0, n_t, n_s, n_d,
                                    v0x, v0y, v0z, xyz, ya, xbuf)
            bracket[3] = _switch_at(model, mode, r, hit_hi, t, h, t_start, p, y0, n_t, n_s, n_d,
                                    v0x, v0y, v0z, xyz, ya, xbuf)
            bracket[4] = 0.0
            for _ in range(200):
                if rk.bracket_done(bracket, h):
                    break
                theta = rk.bracket_propose(bracket)
                g = _switch_at(model, mode, r, theta, t, h, t_start, p, y0, n_t, n_s, n_d, v0x,
                               v0y, v0z, xyz, ya, xbuf)
                rk.bracket_update(bracket, theta, g)
            hit_hi = bracket[1]
            t_new = t + hit_hi * h
            rk.dense(r, hit_hi, ynew)
        # --- output on the grid inside (t, t_new] ------------------------------------------------
        while i_out < t_out.shape[0] and t_out[i_out] <= t_new:
            if hit_hi < 0.0 and t_out[i_out] == t_new:
                _store(model, ynew, out, i_out)
            else:
                _store_dense(model, r, min((t_out[i_out] - t) / h, 1.0), out, i_out)
            i_out += 1
        # --- accept -----------------------------------------------------------------------------
        t = t_new
        for i in range(n):
            y[i] = ynew[i]
        if hit_hi > 0.0:
            stats[STAT_EVENTS] += 1
            if stats[STAT_EVENTS] > MAX_EVENTS:
                return FAILED
            ns = interp(t, n_t, n_s)
            if paper:
                vx = pm.x_relative_velocity(p, y0, t - t_start, xbuf) if xyz else 0.0
                mode = pm.tangential_next_mode(mode, y, p, ns, vx, v0x, v0y, v0z)
                nd = 0.0
            else:
                nd = interp(t, n_t, n_d)
                if model == JAWS:
                    mode = jm.next_mode(mode, y, p, v0x, v0y, v0z)
                else:
                    mode = ext.next_mode(mode, y, p, ns, nd, v0x, v0y, v0z)
            _rhs(model, y, p, mode, ns, nd, vx, k[0])
            h = _initial_step(model, y, k[0], p, mode, ns, nd, vx, rtol, atol_v, max_step, ytmp,
                              k[1])
            stats[STAT_RHS] += 2
        else:
            if not mapped:
                for i in range(n):
                    k[0, i] = k[6, i]
            h = min(h * rk.pi_factor(err, err_old, rejected), max_step)
            err_old = max(err, 1e-10)
            rejected = False
        if paper:
            v0x = pm.x_relative_velocity(p, y0, t - t_start, xbuf) if xyz else 0.0
            v0y = y[10] - y[8]
            v0z = y[11] - y[9]
        else:
            v0x, v0y, v0z = ext.contact_velocity(y, p)
    while i_out < t_out.shape[0]:
        _store(model, y, out, i_out)
        i_out += 1
    return OK


@njit(cache=True, parallel=True, error_model="numpy")
def simulate_batch(model, P, y0, t_out, pen_t, pen_d, pen_r, rtol, atol, max_step, out, stats,
                   status):
    """Integrate every parameter set (rows of ``P``) in one call, in parallel across cores."""
    for b in prange(P.shape[0]):
        status[b] = simulate_one(model, P[b], y0, t_out, pen_t, pen_d, pen_r, rtol, atol,
                                 max_step, out[b], stats[b])


def run(p, y0, t_out, pen_t, pen_d, pen_r, rtol=1e-6, atol=1e-10, max_step=np.inf,
        model: str = "paper"):
    """One simulation of ``model`` ("paper" or "extended"): returns (states (n, 18 or 36),
    stats dict). Raises ComputationError on failure."""
    from berthcli.errors import ComputationError

    t_out = np.ascontiguousarray(t_out, dtype=np.float64)
    out = np.empty((t_out.size, N_STATE[MODEL_IDS[model]]))
    stats = np.zeros(N_STATS, dtype=np.int64)
    status = simulate_one(
        MODEL_IDS[model], np.ascontiguousarray(p, dtype=np.float64),
        np.ascontiguousarray(y0, dtype=np.float64), t_out, *_pen(pen_t, pen_d, pen_r), rtol,
        atol, max_step, out, stats,
    )  # fmt: skip
    if status == TOO_STIFF:
        raise ComputationError(f"kernel: {too_stiff(p, model)}")
    if status != OK:
        raise ComputationError("kernel: step size underflow or too many stick-slip switches")
    return out, _stats_dict(stats)


def run_batch(P, y0, t_out, pen_t, pen_d, pen_r, rtol=1e-6, atol=1e-10, max_step=np.inf,
              model: str = "paper"):
    """A batch of simulations: (states (b, n, 18 or 36), stats (b, 4), status (b,) OK = 0)."""
    P = np.ascontiguousarray(np.atleast_2d(P), dtype=np.float64)
    t_out = np.ascontiguousarray(t_out, dtype=np.float64)
    out = np.empty((P.shape[0], t_out.size, N_STATE[MODEL_IDS[model]]))
    stats = np.zeros((P.shape[0], N_STATS), dtype=np.int64)
    status = np.zeros(P.shape[0], dtype=np.int64)
    simulate_batch(
        MODEL_IDS[model], P, np.ascontiguousarray(y0, dtype=np.float64), t_out,
        *_pen(pen_t, pen_d, pen_r), rtol, atol, max_step, out, stats, status,
    )  # fmt: skip
    return out, stats, status


def too_stiff(p, model: str = "paper") -> str:
    """Why a run was abandoned for its work budget, naming the stiffest mode."""
    module = {"extended": ext, "jaws": jm}.get(model, pm)
    name, rate = module.stiffest_rate(np.asarray(p, dtype=np.float64))
    return (f"too stiff for the explicit method: the mean step fell below {MIN_MEAN_STEP:g} s "
            f"after {WORK_STEPS} steps; the stiffest mode is {name} = {rate:.3g} 1/s (check the "
            "parameters, or try an implicit solver: ode15s, ode23t)")

def _pen(pen_t, pen_d, pen_r):
    return (
        np.ascontiguousarray(pen_t, dtype=np.float64),
        np.ascontiguousarray(pen_d, dtype=np.float64),
        np.ascontiguousarray(pen_r, dtype=np.float64),
    )

def _stats_dict(stats) -> dict[str, int]:
    return {
        "steps": int(stats[STAT_STEPS]),
        "rejected": int(stats[STAT_REJECTED]),
        "rhs_evaluations": int(stats[STAT_RHS]),
        "switches": int(stats[STAT_EVENTS]),
    }
