"""The compiled LPM integrator (DESIGN §7, §9): one run or a whole PSO swarm in one call.

Structure. Along x eq. (7) has no friction (the clamps' normal forces cancel), so the chaser-ee
pair is a linear damped two-mass oscillator and the target drifts: the kernel evaluates x in
closed form (:func:`x_axis`), exactly, whatever the arm's x damping. Only the 12 tangential
states (y, z), which carry the stick-slip switches, are integrated numerically. This removes the
stiffest mode of the paper's Table 4 parameters (c_RX/m3 = 7e3 1/s, which bounds an explicit
method's step at ~0.3 ms) from the numerical problem.

Method for (y, z): Dormand-Prince 5(4) with local extrapolation, FSAL, step-size control on the
embedded error estimate, and Hairer's 4th-order continuous extension (dense output). Why:

- the tangential problem is at most mildly stiff inside the calibration bounds (in slip the arm
  damper acts on the 14 kg end-effector alone, c/m3 <= 1.5e4 1/s; in stick on 514 kg), so an
  explicit method, whose stability limit the error control finds by itself, is cheaper per step
  than an implicit one;
- the model is piecewise smooth: each friction mode (``STICK``, ``SLIP``, ``BREAKAWAY`` of
  :mod:`berthcli.core.lpm`) has a smooth right-hand side, so a high-order method takes long steps
  between the switches;
- the dense output gives the state anywhere inside a step at 4th order, which serves both the
  output grid (the reference trace's samples) and the location of the switches.

Events (DESIGN §7 "Stick-slip needs care"): after every accepted step the switch functions of
the current mode are checked at the step end and, in stick, at every breakpoint of the normal
force table inside the step (N(t) is piecewise linear). A switch inside a step is located on the
dense output by Illinois regula falsi to 1e-13 s, the step is cut there, the stick reset is
applied where the band is entered, and integration restarts in the new mode. Slip steps end on
the table's breakpoints, so the right-hand side is smooth within each step. A reversal of the
relative velocity within a slip step counts as entering the band.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from berthcli.core import friction, rk
from berthcli.core.friction import (
    JIT,
    band_mode,
    friction_force,
    outside_band,
    switch_functions,
)
from berthcli.core.lpm import bisect_right, interp, normal_force_table, reset_impulse
from berthcli.core.params import (
    CX,
    CY,
    CZ,
    EPSV,
    KX,
    KY,
    KZ,
    M1,
    M2,
    M3,
    MUD,
    MUS,
    N_STATE,
    SLIP,
    STICK,
    XYZ,
)  # fmt: skip

STAT_STEPS, STAT_REJECTED, STAT_RHS, STAT_EVENTS = range(4)
N_STATS = 4
MAX_EVENTS = 100_000
# Status of a run: finished, abandoned (step size underflow, too many switches), or too stiff
# for the explicit method (the work budget below ran out).
OK, FAILED, TOO_STIFF = 0, -1, -2
# Work budget: after WORK_STEPS steps (accepted or rejected) the mean step since t0 must stay
# above MIN_MEAN_STEP, or the run is abandoned as too stiff (arm damping 1e12 N s/m once ran for
# minutes at steps of 4e-11 s). Real runs take a few hundred to a few thousand steps.
WORK_STEPS = 1_000_000
MIN_MEAN_STEP = 1e-8  # s


@njit(**JIT)
def over_budget(stats, elapsed):
    """True when the run has used up its work budget (see WORK_STEPS)."""
    return stats[STAT_STEPS] + stats[STAT_REJECTED] > WORK_STEPS + elapsed / MIN_MEAN_STEP


# Tangential subsystem: indices of (q1y q1z q2y q2z q3y q3z u1y u1z u2y u2z u3y u3z) in the
# 18-state of lpm.py
TANGENTIAL = np.array([1, 2, 4, 5, 7, 8, 10, 11, 13, 14, 16, 17])
NT = 12


@njit(**JIT)
def _arm_t(yt, p):
    """Tangential arm force (y, z) on the end-effector, -F_R of eq. (1)."""
    return (
        p[KY] * (yt[0] - yt[4]) + p[CY] * (yt[6] - yt[10]),
        p[KZ] * (yt[1] - yt[5]) + p[CZ] * (yt[7] - yt[11]),
    )


@njit(**JIT)
def rhs_tangential(yt, p, mode, n_total, vx_rel, dy):
    """Eq. (7) for the y and z states (``TANGENTIAL`` layout); vx_rel enters only for "xyz"."""
    fay, faz = _arm_t(yt, p)
    share = p[M2] / (p[M2] + p[M3])
    ffy, ffz = friction_force(
        mode, vx_rel, yt[10] - yt[8], yt[11] - yt[9], -share * fay, -share * faz, p[MUD],
        n_total, p[XYZ] > 0.5,
    )  # fmt: skip
    for i in range(6):
        dy[i] = yt[6 + i]
    im1 = 1.0 / p[M1]
    im3 = 1.0 / p[M3]
    dy[6] = -fay * im1
    dy[7] = -faz * im1
    dy[8] = -ffy / p[M2]
    dy[9] = -ffz / p[M2]
    dy[10] = (fay + ffy) * im3
    dy[11] = (faz + ffz) * im3


@njit(**JIT)
def _switch_pair(mode, yt, p, n_total, vx_rel, v0x, v0y, v0z):
    fay, faz = _arm_t(yt, p)
    share = p[M2] / (p[M2] + p[M3])
    return switch_functions(
        mode, vx_rel, yt[10] - yt[8], yt[11] - yt[9], -share * fay, -share * faz, p[MUS],
        p[EPSV], p[XYZ] > 0.5, n_total, v0x, v0y, v0z,
    )  # fmt: skip


@njit(**JIT)
def _switch(mode, yt, p, n_total, vx_rel, v0x, v0y, v0z):
    """The smaller switch function of ``mode``: a switch is due where it falls to <= 0."""
    g1, g2 = _switch_pair(mode, yt, p, n_total, vx_rel, v0x, v0y, v0z)
    return min(g1, g2)


@njit(**JIT)
def _enter_band(yt, p, n_total, vx_rel):
    d2y, d2z, d3y, d3z = reset_impulse(yt[10] - yt[8], yt[11] - yt[9], p)
    yt[8] += d2y
    yt[9] += d2z
    yt[10] += d3y
    yt[11] += d3z
    fay, faz = _arm_t(yt, p)
    share = p[M2] / (p[M2] + p[M3])
    return band_mode(vx_rel, -share * fay, -share * faz, p[MUS], p[EPSV], p[XYZ] > 0.5, n_total)


@njit(**JIT)
def _next_mode(mode, yt, p, n_total, vx_rel, v0x, v0y, v0z):
    g1, g2 = _switch_pair(mode, yt, p, n_total, vx_rel, v0x, v0y, v0z)
    new, reset = friction.next_mode(mode, g1, g2)
    if reset:
        return _enter_band(yt, p, n_total, vx_rel)
    return new


# --------------------------------------------------------------------------------------------
# x axis in closed form
# --------------------------------------------------------------------------------------------
@njit(**JIT)
def expm2(a, b, tau):
    """exp(A tau) for A = [[0, 1], [-a, -b]], a, b >= 0: the oscillator r'' + b r' + a r = 0.

    Overdamped: the two exponentials, the slow root taken as a/l2 to avoid cancellation;
    underdamped: cos/sin; near critical damping: cosh/sinh, which stay accurate there.
    """
    s = -0.5 * b
    d2 = s * s - a
    if d2 > 0.0:
        d = math.sqrt(d2)
        if d * tau > 1.0:
            l2 = s - d
            l1 = a / l2
            e1 = math.exp(l1 * tau)
            e2 = math.exp(l2 * tau)
            inv = 1.0 / (l1 - l2)
            return (
                (-l2 * e1 + l1 * e2) * inv,
                (e1 - e2) * inv,
                -a * (e1 - e2) * inv,
                ((-b - l2) * e1 - (-b - l1) * e2) * inv,
            )
        ch = math.cosh(d * tau)
        sh = math.sinh(d * tau) / d
    elif d2 < 0.0:
        w = math.sqrt(-d2)
        ch = math.cos(w * tau)
        sh = math.sin(w * tau) / w
    else:
        ch = 1.0
        sh = tau
    es = math.exp(s * tau)
    return es * (ch - s * sh), es * sh, -a * es * sh, es * (ch + (-b - s) * sh)


@njit(**JIT)
def x_axis(p, y0, tau, y):
    """Write the x states (q1x q2x q3x u1x u2x u3x) at t0 + tau into the 18-state ``y``.

    m1 q1'' = -k (q1 - q3) - c (u1 - u3) = -m3 q3'', target x free (eq. 7): the centre of mass
    of chaser and ee moves uniformly; r = q1 - q3 obeys r'' + (c/mu) r' + (k/mu) r = 0 with
    mu = m1 m3/(m1 + m3).
    """
    m1 = p[M1]
    m3 = p[M3]
    m = m1 + m3
    mu = m1 * m3 / m
    r0 = y0[0] - y0[6]
    w0 = y0[9] - y0[15]
    x_com = (m1 * y0[0] + m3 * y0[6]) / m
    v_com = (m1 * y0[9] + m3 * y0[15]) / m
    e11, e12, e21, e22 = expm2(p[KX] / mu, p[CX] / mu, tau)
    r = e11 * r0 + e12 * w0
    w = e21 * r0 + e22 * w0
    xc = x_com + v_com * tau
    y[0] = xc + m3 / m * r
    y[6] = xc - m1 / m * r
    y[9] = v_com + m3 / m * w
    y[15] = v_com - m1 / m * w
    y[3] = y0[3] + y0[12] * tau
    y[12] = y0[12]


@njit(**JIT)
def x_axis_grid(p, y0, t_out, out):
    """The x states at every output time, by the exact one-interval propagator exp(A dt)
    (computed once for a uniform grid)."""
    m1 = p[M1]
    m3 = p[M3]
    m = m1 + m3
    mu = m1 * m3 / m
    a = p[KX] / mu
    b = p[CX] / mu
    r = y0[0] - y0[6]
    w = y0[9] - y0[15]
    x_com = (m1 * y0[0] + m3 * y0[6]) / m
    v_com = (m1 * y0[9] + m3 * y0[15]) / m
    f1 = m1 / m
    f3 = m3 / m
    dt_cached = -1.0
    e11 = e12 = e21 = e22 = 0.0
    for j in (0, 3, 6, 9, 12, 15):
        out[0, j] = y0[j]  # the initial state exactly, not re-assembled from r and the COM
    for i in range(1, t_out.shape[0]):
        tau = t_out[i] - t_out[0]
        dt = t_out[i] - t_out[i - 1]
        if abs(dt - dt_cached) > 1e-12 * dt:
            e11, e12, e21, e22 = expm2(a, b, dt)
            dt_cached = dt
        r, w = e11 * r + e12 * w, e21 * r + e22 * w
        xc = x_com + v_com * tau
        out[i, 0] = xc + f3 * r
        out[i, 6] = xc - f1 * r
        out[i, 9] = v_com + f3 * w
        out[i, 15] = v_com - f1 * w
        out[i, 3] = y0[3] + y0[12] * tau
        out[i, 12] = y0[12]


@njit(**JIT)
def _vx_rel(p, y0, tau, xbuf):
    """u3x - u2x at t0 + tau (needed only for slip_axes "xyz")."""
    x_axis(p, y0, tau, xbuf)
    return xbuf[15] - xbuf[12]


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
def _switch_at(mode, r, theta, t, h, t_start, p, y0, n_t, n_v, v0x, v0y, v0z, xyz, ya, xbuf):
    """The switch function at theta of the current step, on the dense output."""
    rk.dense(r, theta, ya)
    tt = t + theta * h
    vx = _vx_rel(p, y0, tt - t_start, xbuf) if xyz else 0.0
    return _switch(mode, ya, p, interp(tt, n_t, n_v), vx, v0x, v0y, v0z)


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
        fay, faz = _arm_t(yy, p)
        if share * share * (fay * fay + faz * faz) > cap * cap:
            return False
    return True


@njit(**JIT)
def _initial_step(y, f, p, mode, n_total, vx_rel, rtol, atol, max_step, work, f1):
    """Hairer's starting step size: an explicit Euler probe of the second derivative."""
    h0 = rk.initial_probe(y, f, rtol, atol, max_step, work)
    rhs_tangential(work, p, mode, n_total, vx_rel, f1)
    return rk.initial_step(y, f, f1, h0, rtol, atol, max_step)


@njit(**JIT)
def simulate_one(p, y0, t_out, pen_t, pen_d, pen_r, rtol, atol, max_step, out, stats):
    """Integrate eq. (7) from t_out[0] to t_out[-1]; write the state at every t_out into ``out``.

    ``p``: parameter vector (``params`` layout); ``y0``: 18-state at t_out[0]; ``pen_*``: the
    penetration table (times, delta (n, 2), delta_dot (n, 2)). ``stats`` receives steps, rejected
    steps, right-hand-side evaluations and switches. Returns OK (0), FAILED (step size
    underflow or too many switches) or TOO_STIFF (the work budget ran out).
    """
    n = NT
    n_t, n_v = normal_force_table(p, pen_t, pen_d, pen_r)
    n_brk = n_t.shape[0]
    atol_v = np.full(n, atol)
    k = np.empty((7, n))
    r = np.empty((5, n))
    y = np.empty(n)
    for i in range(n):
        y[i] = y0[TANGENTIAL[i]]
    ynew = np.empty(n)
    ytmp = np.empty(n)
    ya = np.empty(n)
    xbuf = y0.copy()
    xyz = p[XYZ] > 0.5  # the x relative velocity enters the slip speed
    vxs = np.zeros(6)
    bracket = np.zeros(5)
    for i in range(N_STATS):
        stats[i] = 0
    t_start = t_out[0]
    t = t_start
    t_end = t_out[t_out.shape[0] - 1]
    # initial mode; a start inside the band is reset onto the stick
    n0 = interp(t, n_t, n_v)
    vx = _vx_rel(p, y0, 0.0, xbuf) if xyz else 0.0
    if outside_band(vx, y[10] - y[8], y[11] - y[9], p[EPSV], xyz):
        mode = SLIP
    else:
        mode = _enter_band(y, p, n0, vx)
    x_axis_grid(p, y0, t_out, out)
    i_out = 0
    while i_out < t_out.shape[0] and t_out[i_out] <= t:
        _store(y, out, i_out)
        i_out += 1
    rhs_tangential(y, p, mode, n0, vx, k[0])
    h = _initial_step(y, k[0], p, mode, n0, vx, rtol, atol_v, max_step, ytmp, k[1])
    stats[STAT_RHS] += 2
    v0x, v0y, v0z = vx, y[10] - y[8], y[11] - y[9]
    min_h = 1e-14 * max(1.0, abs(t_end))
    err_old = 1e-4
    rejected = False
    while t_end - t > 10.0 * min_h:
        # N(t) = na + nb (t' - t) on this step; slip steps end on breakpoints of the table
        j = bisect_right(n_t, t)
        while j < n_brk and n_t[j] - t <= 10.0 * min_h:
            j += 1
        if mode != STICK and j < n_brk and n_t[j] < t + h:
            h = n_t[j] - t
        if mode == SLIP:
            h = min(h, _slip_step_limit(y, k[0], p))
        if t + h > t_end:
            h = t_end - t
        if h < min_h:
            return FAILED
        if over_budget(stats, t - t_start):
            return TOO_STIFF
        na = interp(t, n_t, n_v)
        nb = 0.0
        if mode != STICK and j < n_brk:
            nb = (n_v[j] - na) / (n_t[j] - t)
        tau = t - t_start
        # --- one Dormand-Prince step -------------------------------------------------------
        if xyz:  # u3x - u2x at the stage times, from the closed-form x axis
            for st in range(6):
                vxs[st] = _vx_rel(p, y0, tau + rk.C[st] * h, xbuf)
        for st in range(1, 6):
            rk.stage_state(y, k, h, st, ytmp)
            rhs_tangential(ytmp, p, mode, na + nb * rk.C[st] * h, vxs[st], k[st])
        rk.solution(y, k, h, ynew)
        vx_end = vxs[5]
        rhs_tangential(ynew, p, mode, na + nb * h, vx_end, k[6])
        stats[STAT_RHS] += 6
        err = rk.error_norm(y, ynew, k, h, rtol, atol_v)
        if not err <= 1.0:  # also rejects NaN
            stats[STAT_REJECTED] += 1
            h *= rk.reject_factor(err)
            rejected = True
            continue
        stats[STAT_STEPS] += 1
        rk.dense_coefficients(y, ynew, k, h, r)
        # --- switch detection: step end, and N(t) breakpoints inside a stick step -----------
        t_new = t + h
        hit_lo = 0.0
        hit_hi = -1.0
        if mode == STICK and not xyz and _stick_is_safe(y, ynew, p, n_t, n_v, j, t, t_new):
            j = n_brk  # far from exhausting static friction: no need to probe inside the step
        if mode == STICK:
            prev = 0.0
            while j < n_brk and n_t[j] < t_new:
                theta = (n_t[j] - t) / h
                if _switch_at(mode, r, theta, t, h, t_start, p, y0, n_t, n_v, v0x, v0y, v0z, xyz,
                              ya, xbuf) <= 0.0:
                    hit_lo = prev
                    hit_hi = theta
                    break
                prev = theta
                j += 1
            if hit_hi < 0.0:
                if _switch(mode, ynew, p, interp(t_new, n_t, n_v), vx_end, v0x, v0y, v0z) <= 0.0:
                    hit_lo = prev
                    hit_hi = 1.0
        elif _switch(mode, ynew, p, na + nb * h, vx_end, v0x, v0y, v0z) <= 0.0:
            hit_hi = 1.0
        if hit_hi > 0.0:
            # Illinois regula falsi on the dense output for the first crossing in the bracket
            bracket[0] = hit_lo
            bracket[1] = hit_hi
            bracket[2] = _switch_at(mode, r, hit_lo, t, h, t_start, p, y0, n_t, n_v, v0x, v0y, v0z,
                                    xyz, ya, xbuf)
            bracket[3] = _switch_at(mode, r, hit_hi, t, h, t_start, p, y0, n_t, n_v, v0x, v0y, v0z,
                                    xyz, ya, xbuf)
            bracket[4] = 0.0
            for _ in range(200):
                if rk.bracket_done(bracket, h):
                    break
                theta = rk.bracket_propose(bracket)
                g = _switch_at(mode, r, theta, t, h, t_start, p, y0, n_t, n_v, v0x, v0y, v0z, xyz,
                               ya, xbuf)
                rk.bracket_update(bracket, theta, g)
            hit_hi = bracket[1]
            t_new = t + hit_hi * h
            rk.dense(r, hit_hi, ynew)
        # --- output on the grid inside (t, t_new] --------------------------------------------
        while i_out < t_out.shape[0] and t_out[i_out] <= t_new:
            if hit_hi < 0.0 and t_out[i_out] == t_new:
                _store(ynew, out, i_out)
            else:
                _store_dense(r, min((t_out[i_out] - t) / h, 1.0), out, i_out)
            i_out += 1
        # --- accept -------------------------------------------------------------------------
        t = t_new
        for i in range(n):
            y[i] = ynew[i]
        if hit_hi > 0.0:
            stats[STAT_EVENTS] += 1
            if stats[STAT_EVENTS] > MAX_EVENTS:
                return FAILED
            n_now = interp(t, n_t, n_v)
            vx = _vx_rel(p, y0, t - t_start, xbuf) if xyz else 0.0
            mode = _next_mode(mode, y, p, n_now, vx, v0x, v0y, v0z)
            rhs_tangential(y, p, mode, n_now, vx, k[0])
            h = _initial_step(y, k[0], p, mode, n_now, vx, rtol, atol_v, max_step, ytmp, k[1])
            stats[STAT_RHS] += 2
        else:
            for i in range(n):
                k[0, i] = k[6, i]
            h = min(h * rk.pi_factor(err, err_old, rejected), max_step)
            err_old = max(err, 1e-10)
            rejected = False
        v0x = _vx_rel(p, y0, t - t_start, xbuf) if xyz else 0.0
        v0y = y[10] - y[8]
        v0z = y[11] - y[9]
    while i_out < t_out.shape[0]:
        _store(y, out, i_out)
        i_out += 1
    return 0


@njit(**JIT)
def _store(yt, out, i_out):
    """Put the tangential states into row i_out of ``out`` (its x states come from x_axis_grid)."""
    for i in range(NT):
        out[i_out, TANGENTIAL[i]] = yt[i]


@njit(**JIT)
def _store_dense(r, theta, out, i_out):
    """The dense output at theta, written straight into row i_out of ``out``."""
    t1 = 1.0 - theta
    for i in range(NT):
        out[i_out, TANGENTIAL[i]] = r[0, i] + theta * (
            r[1, i] + t1 * (r[2, i] + theta * (r[3, i] + t1 * r[4, i]))
        )


@njit(cache=True, parallel=True, error_model="numpy")
def simulate_batch(P, y0, t_out, pen_t, pen_d, pen_r, rtol, atol, max_step, out, stats, status):
    """Integrate every parameter set (rows of ``P``) in one call, in parallel across cores."""
    for b in prange(P.shape[0]):
        status[b] = simulate_one(
            P[b], y0, t_out, pen_t, pen_d, pen_r, rtol, atol, max_step, out[b], stats[b]
        )


def run(p, y0, t_out, pen_t, pen_d, pen_r, rtol=1e-6, atol=1e-10, max_step=np.inf,
        model: str = "paper"):
    """One simulation: returns (states (n, n_state), stats dict). Raises ComputationError on
    failure. ``model``: "paper" (this module) or "extended" (:mod:`kernel_extended`)."""
    from berthcli.errors import ComputationError

    one, _, n_state = _kernels(model)
    t_out = np.ascontiguousarray(t_out, dtype=np.float64)
    out = np.empty((t_out.size, n_state))
    stats = np.zeros(N_STATS, dtype=np.int64)
    status = one(
        np.ascontiguousarray(p, dtype=np.float64), np.ascontiguousarray(y0, dtype=np.float64),
        t_out, *_pen(pen_t, pen_d, pen_r), rtol, atol, max_step, out, stats,
    )  # fmt: skip
    if status == TOO_STIFF:
        raise ComputationError(f"kernel: {too_stiff(p, model)}")
    if status != OK:
        raise ComputationError("kernel: step size underflow or too many stick-slip switches")
    return out, _stats_dict(stats)


def run_batch(P, y0, t_out, pen_t, pen_d, pen_r, rtol=1e-6, atol=1e-10, max_step=np.inf,
              model: str = "paper"):
    """A batch of simulations: (states (b, n, n_state), stats (b, 4), status (b,) 0 = ok)."""
    _, batch, n_state = _kernels(model)
    P = np.ascontiguousarray(np.atleast_2d(P), dtype=np.float64)
    t_out = np.ascontiguousarray(t_out, dtype=np.float64)
    out = np.empty((P.shape[0], t_out.size, n_state))
    stats = np.zeros((P.shape[0], N_STATS), dtype=np.int64)
    status = np.zeros(P.shape[0], dtype=np.int64)
    batch(
        P, np.ascontiguousarray(y0, dtype=np.float64), t_out, *_pen(pen_t, pen_d, pen_r),
        rtol, atol, max_step, out, stats, status,
    )  # fmt: skip
    return out, stats, status


def too_stiff(p, model: str = "paper") -> str:
    """Why a run was abandoned for its work budget, naming the stiffest mode."""
    if model == "extended":
        from berthcli.core.extended import stiffest_rate
    else:
        from berthcli.core.lpm import stiffest_rate
    name, rate = stiffest_rate(np.asarray(p, dtype=np.float64))
    return (f"too stiff for the explicit method: the mean step fell below {MIN_MEAN_STEP:g} s "
            f"after {WORK_STEPS} steps; the stiffest mode is {name} = {rate:.3g} 1/s (check the "
            "parameters, or try an implicit solver: ode15s, ode23t)")


def _kernels(model: str):
    if model == "extended":
        from berthcli.core import kernel_extended as ke

        return ke.simulate_one, ke.simulate_batch, ke.N_STATE
    return simulate_one, simulate_batch, N_STATE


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
