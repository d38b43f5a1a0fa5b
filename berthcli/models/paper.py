"""The paper's 3-mass lumped parameter model, eq. (1)-(7), with Karnopp stick-slip friction.

State ``y`` (18 numbers, docs/models.md): displacements q1 (chaser), q2 (target), q3 (end-effector)
from their positions at first contact t0, then velocities u1, u2, u3; x y z each::

    y[0:3] q1   y[3:6] q2   y[6:9] q3   y[9:12] u1   y[12:15] u2   y[15:18] u3

Everything here is a compiled (numba) pure function over arrays, so the scipy solvers, the
project's implicit integrators and the batch kernel all share one definition of the model.

The clamps' normal forces depend on time only (the penetrations come from the trace, or are held
constant), so the model sees them through their sum N(t) = F_p,sx + F_p,dx, tabulated once per
run by :func:`berthcli.models.contact.normal_force_table` (exactly piecewise linear between the
table's breakpoints).

The tangential form (the end of this module) is what the compiled driver integrates: along x
eq. (7) has no friction (the clamps' normal forces cancel), so the chaser-ee pair is a linear
damped two-mass oscillator and the target drifts; x is solved in closed form, exactly, whatever
the arm's x damping (:mod:`berthcli.models.paper_x_axis`), and only the 12 tangential states
(y, z), which carry the stick-slip switches, are integrated numerically. This removes the
stiffest mode of the paper's Table 4 parameters (c_RX/m3 = 7e3 1/s, which bounds an explicit
method's step at ~0.3 ms).

Friction is piecewise smooth: each *mode* has a smooth right-hand side and the switches between
modes are events (docs/models.md):

- ``STICK``: ee and target tangential velocities equal (relative velocity exactly zero); the
  clamps carry the force that keeps it so, F_req = -(m2/(m2+m3)) F_arm,t (Karnopp).
- ``SLIP``: |v_t| > eps_v; kinetic friction -mu_d F_p v_t/|v_t| per clamp, eq. (4).
- ``BREAKAWAY``: leaving stick, |v_t| <= eps_v and |F_req| > mu_s N; the clamps slip in the
  direction of F_req with magnitude mu_d F_p each until |v_t| reaches eps_v.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from berthcli.models import JIT, friction
from berthcli.models.contact import (
    bisect_right,
    interp,
    table_clamps,
    table_end_forcing,
    table_forcing,
    table_plan_step,
    table_stage_forcing,
)
from berthcli.models.friction import band_mode, friction_force, outside_band, switch_functions
from berthcli.models.interface import (
    Compiled,
    copy_state,
    never,
    never_safe,
    no_closed_form,
    no_preparation,
    store_state,
)
from berthcli.models.paper_x_axis import x_axis_grid, x_relative_velocity
from berthcli.models.params import (
    BREAKAWAY,
    CDX,
    CSX,
    CX,
    CY,
    CZ,
    EPSV,
    KDX,
    KSX,
    KX,
    KY,
    KZ,
    M1,
    M2,
    M3,
    MUD,
    MUS,
    SLIP,
    STICK,
    XYZ,
)


# --------------------------------------------------------------------------------------------
# Eq. (7) on the 18-state
# --------------------------------------------------------------------------------------------
@njit(**JIT)
def rhs(y, p, mode, n_total, dy):
    """Eq. (7): dy/dt in ``mode`` with total normal force ``n_total``, written into ``dy``."""
    im1 = 1.0 / p[M1]
    im2 = 1.0 / p[M2]
    im3 = 1.0 / p[M3]
    for i in range(9):
        dy[i] = y[9 + i]
    # arm force on the end-effector, -F_R of eq. (1)
    fax = p[KX] * (y[0] - y[6]) + p[CX] * (y[9] - y[15])
    fay = p[KY] * (y[1] - y[7]) + p[CY] * (y[10] - y[16])
    faz = p[KZ] * (y[2] - y[8]) + p[CZ] * (y[11] - y[17])
    share = p[M2] / (p[M2] + p[M3])  # F_req = -share F_arm,t (Karnopp, docs/models.md)
    ffy, ffz = friction_force(
        mode, y[15] - y[12], y[16] - y[13], y[17] - y[14], -share * fay, -share * faz,
        p[MUD], n_total, p[XYZ] > 0.5,
    )  # fmt: skip
    dy[9] = -fax * im1
    dy[10] = -fay * im1
    dy[11] = -faz * im1
    dy[12] = 0.0  # the target's x velocity stays constant
    dy[13] = -ffy * im2
    dy[14] = -ffz * im2
    dy[15] = fax * im3
    dy[16] = (fay + ffy) * im3
    dy[17] = (faz + ffz) * im3

@njit(**JIT)
def jacobian(y, p, mode, n_total, jac):
    """d(rhs)/dy in ``mode`` (18 x 18), for the implicit solvers."""
    jac[:, :] = 0.0
    im = (1.0 / p[M1], 1.0 / p[M2], 1.0 / p[M3])
    for i in range(9):
        jac[i, 9 + i] = 1.0
    share = p[M2] / (p[M2] + p[M3])
    for a in range(3):
        k = p[KX + a]
        c = p[CX + a]
        # d(fa)/dy for fa = k (q1 - q3) + c (u1 - u3)
        da = np.zeros(18)
        da[a] = k
        da[6 + a] = -k
        da[9 + a] = c
        da[15 + a] = -c
        jac[9 + a, :] -= da * im[0]
        jac[15 + a, :] += da * im[2]
        if a == 0:
            continue
        if mode == STICK:
            jac[15 + a, :] -= share * da * im[2]
            jac[12 + a, :] += share * da * im[1]
    if mode == SLIP:
        v = np.array([y[15] - y[12], y[16] - y[13], y[17] - y[14]])
        use = (p[XYZ] > 0.5, True, True)
        s2 = 0.0
        for a in range(3):
            if use[a]:
                s2 += v[a] * v[a]
        if s2 > 0.0:
            s = math.sqrt(s2)
            g = p[MUD] * n_total / s
            for a in (1, 2):
                for b in range(3):
                    if not use[b]:
                        continue
                    # d(-g v_a)/d v_b = -g (delta_ab - v_a v_b / s^2)
                    d = -g * ((1.0 if a == b else 0.0) - v[a] * v[b] / s2)
                    jac[15 + a, 15 + b] += d * im[2]
                    jac[15 + a, 12 + b] -= d * im[2]
                    jac[12 + a, 15 + b] -= d * im[1]
                    jac[12 + a, 12 + b] += d * im[1]
    elif mode == BREAKAWAY:
        fay = p[KY] * (y[1] - y[7]) + p[CY] * (y[10] - y[16])
        faz = p[KZ] * (y[2] - y[8]) + p[CZ] * (y[11] - y[17])
        mag2 = fay * fay + faz * faz
        if mag2 > 0.0:
            mag = math.sqrt(mag2)
            g = p[MUD] * n_total / mag
            fa = (0.0, fay, faz)
            for a in (1, 2):
                for b in (1, 2):
                    # friction_a = -g fa_a;  d/d fa_b = -g (delta_ab - fa_a fa_b / |fa|^2)
                    d = -g * ((1.0 if a == b else 0.0) - fa[a] * fa[b] / mag2)
                    db = np.zeros(18)
                    db[b] = p[KX + b]
                    db[6 + b] = -p[KX + b]
                    db[9 + b] = p[CX + b]
                    db[15 + b] = -p[CX + b]
                    jac[15 + a, :] += d * db * im[2]
                    jac[12 + a, :] -= d * db * im[1]

@njit(**JIT)
def required_stick_force(y, p):
    """Karnopp: the tangential clamp force (y, z) on the ee that keeps ee and target together,
    F_req = -(m2/(m2+m3)) F_arm,t (docs/models.md)."""
    share = p[M2] / (p[M2] + p[M3])
    fay = p[KY] * (y[1] - y[7]) + p[CY] * (y[10] - y[16])
    faz = p[KZ] * (y[2] - y[8]) + p[CZ] * (y[11] - y[17])
    return -share * fay, -share * faz

@njit(**JIT)
def relative_velocity(y):
    """u3 - u2 (x y z): the end-effector's velocity relative to the target at the clamps."""
    return y[15] - y[12], y[16] - y[13], y[17] - y[14]

@njit(**JIT)
def switch_values(mode, y, p, n_total, v0x, v0y, v0z):
    """The two switch functions of ``mode`` on the 18-state (:func:`friction.switch_functions`);
    (v0x, v0y, v0z) is :func:`relative_velocity` at the start of the step."""
    fry, frz = required_stick_force(y, p)
    return switch_functions(
        mode, y[15] - y[12], y[16] - y[13], y[17] - y[14], fry, frz, p[MUS], p[EPSV],
        p[XYZ] > 0.5, n_total, v0x, v0y, v0z,
    )  # fmt: skip

@njit(**JIT)
def reset_impulse(vy, vz, p):
    """Velocity changes (du2y, du2z, du3y, du3z) of the stick reset: relative velocity to zero.

    An internal impulse between ee and target that conserves m2 u2 + m3 u3 (docs/models.md); its
    size is at most m2 m3/(m2+m3) eps_v.
    """
    m2 = p[M2]
    m3 = p[M3]
    f2 = m3 / (m2 + m3)
    f3 = -m2 / (m2 + m3)
    return f2 * vy, f2 * vz, f3 * vy, f3 * vz

@njit(**JIT)
def stick_reset(y, p):
    """Apply the stick reset to the 18-state in place."""
    d2y, d2z, d3y, d3z = reset_impulse(y[16] - y[13], y[17] - y[14], p)
    y[13] += d2y
    y[14] += d2z
    y[16] += d3y
    y[17] += d3z

@njit(**JIT)
def enter_band(y, p, n_total):
    """Reset the 18-state into the band, then stick, break away or (``xyz``) slip."""
    stick_reset(y, p)
    fry, frz = required_stick_force(y, p)
    return band_mode(y[15] - y[12], fry, frz, p[MUS], p[EPSV], p[XYZ] > 0.5, n_total)

@njit(**JIT)
def initial_mode(y, p, n_total):
    """Mode at the start of a run; ``y`` is reset in place when it starts inside the band."""
    if outside_band(y[15] - y[12], y[16] - y[13], y[17] - y[14], p[EPSV], p[XYZ] > 0.5):
        return SLIP
    return enter_band(y, p, n_total)

@njit(**JIT)
def next_mode(mode, y, p, n_total, v0x, v0y, v0z):
    """The mode after a switch of ``mode`` on the 18-state (reset in place where needed)."""
    g1, g2 = switch_values(mode, y, p, n_total, v0x, v0y, v0z)
    new, reset = friction.next_mode(mode, g1, g2)
    if reset:
        return enter_band(y, p, n_total)
    return new

def stiffest_rate(p: np.ndarray) -> tuple[str, float]:
    """The fastest rate (1/s) of the arm's modes, eq. (1): c/m and sqrt(k/m) per axis with the
    end-effector alone (slip) as the moving mass: what bounds an explicit method's step."""
    rates = []
    for a, axis in enumerate("XYZ"):
        rates.append((f"arm c_R{axis}/m3", p[CX + a] / p[M3]))
        rates.append((f"arm sqrt(k_R{axis}/m3)", math.sqrt(max(p[KX + a], 0.0) / p[M3])))
    return max(rates, key=lambda r: r[1])

def friction_step_rate(p: np.ndarray, n_max: float) -> tuple[float, float]:
    """How fast slip friction changes the ee-target relative velocity, mu_d N (1/m2 + 1/m3)
    (m/s per second), at the largest total normal force ``n_max``; and the stick band eps_v."""
    return p[MUD] * n_max * (1.0 / p[M2] + 1.0 / p[M3]), float(p[EPSV])


# --------------------------------------------------------------------------------------------
# The tangential form: y and z integrated, x in closed form
# --------------------------------------------------------------------------------------------
# Tangential subsystem: indices of (q1y q1z q2y q2z q3y q3z u1y u1z u2y u2z u3y u3z) in the
# 18-state of lpm.py
TANGENTIAL = np.array([1, 2, 4, 5, 7, 8, 10, 11, 13, 14, 16, 17])
NT = 12


@njit(**JIT)
def tangential_arm_force(yt, p):
    """Tangential arm force (y, z) on the end-effector, -F_R of eq. (1)."""
    return (
        p[KY] * (yt[0] - yt[4]) + p[CY] * (yt[6] - yt[10]),
        p[KZ] * (yt[1] - yt[5]) + p[CZ] * (yt[7] - yt[11]),
    )

@njit(**JIT)
def tangential_rhs(yt, p, mode, n_total, vx_rel, dy):
    """Eq. (7) for the y and z states (``TANGENTIAL`` layout); vx_rel enters only for "xyz"."""
    fay, faz = tangential_arm_force(yt, p)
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
def tangential_switch_pair(mode, yt, p, n_total, vx_rel, v0x, v0y, v0z):
    fay, faz = tangential_arm_force(yt, p)
    share = p[M2] / (p[M2] + p[M3])
    return switch_functions(
        mode, vx_rel, yt[10] - yt[8], yt[11] - yt[9], -share * fay, -share * faz, p[MUS],
        p[EPSV], p[XYZ] > 0.5, n_total, v0x, v0y, v0z,
    )  # fmt: skip

@njit(**JIT)
def tangential_switch(mode, yt, p, n_total, vx_rel, v0x, v0y, v0z):
    """The smaller switch function of ``mode``: a switch is due where it falls to <= 0."""
    g1, g2 = tangential_switch_pair(mode, yt, p, n_total, vx_rel, v0x, v0y, v0z)
    return min(g1, g2)

@njit(**JIT)
def tangential_enter_band(yt, p, n_total, vx_rel):
    d2y, d2z, d3y, d3z = reset_impulse(yt[10] - yt[8], yt[11] - yt[9], p)
    yt[8] += d2y
    yt[9] += d2z
    yt[10] += d3y
    yt[11] += d3z
    fay, faz = tangential_arm_force(yt, p)
    share = p[M2] / (p[M2] + p[M3])
    return band_mode(vx_rel, -share * fay, -share * faz, p[MUS], p[EPSV], p[XYZ] > 0.5, n_total)

@njit(**JIT)
def tangential_next_mode(mode, yt, p, n_total, vx_rel, v0x, v0y, v0z):
    g1, g2 = tangential_switch_pair(mode, yt, p, n_total, vx_rel, v0x, v0y, v0z)
    new, reset = friction.next_mode(mode, g1, g2)
    if reset:
        return tangential_enter_band(yt, p, n_total, vx_rel)
    return new

@njit(**JIT)
def store_tangential(yt, out, i_out):
    """Put the tangential states into row i_out of ``out`` (its x states come from x_axis_grid)."""
    for i in range(NT):
        out[i_out, TANGENTIAL[i]] = yt[i]

@njit(**JIT)
def store_tangential_dense(r, theta, out, i_out):
    """The dense output at theta, written straight into row i_out of ``out``."""
    t1 = 1.0 - theta
    for i in range(NT):
        out[i_out, TANGENTIAL[i]] = r[0, i] + theta * (
            r[1, i] + t1 * (r[2, i] + theta * (r[3, i] + t1 * r[4, i]))
        )


# --------------------------------------------------------------------------------------------
# The compiled interface (berthcli/models/interface.py): the kernel's tangential form, and the
# full 18-state for the integrators that take every state (the RK4 reference, scipy's)
# --------------------------------------------------------------------------------------------
N_AUX = 36  # the initial 18-state (the closed-form x axis starts from it), then a scratch state


@njit(**JIT)
def _vx(p, aux, tau):
    """u3x - u2x at t0 + tau from the closed-form x axis; 0 unless slip_axes is "xyz"."""
    return x_relative_velocity(p, aux[:18], tau, aux[18:]) if p[XYZ] > 0.5 else 0.0


@njit(**JIT)
def _prepare(p, y0, aux):
    for i in range(18):
        aux[i] = y0[i]


@njit(**JIT)
def _clamp_law(p):
    return p[KSX], p[CSX], p[KDX], p[CDX]


@njit(**JIT)
def _start(y0, y):
    for i in range(NT):
        y[i] = y0[TANGENTIAL[i]]


@njit(**JIT)
def _tolerances(p, atol):
    return np.full(NT, atol)


@njit(**JIT)
def _rhs(y, p, aux, mode, tau, ns, nd, dy):
    tangential_rhs(y, p, mode, ns, _vx(p, aux, tau), dy)
    return 0.0, 0.0, ns


@njit(**JIT)
def _velocity(y, p, aux, tau):
    return _vx(p, aux, tau), y[10] - y[8], y[11] - y[9]


@njit(**JIT)
def _switches(mode, y, p, aux, tau, ns, nd, v0x, v0y, v0z):
    return tangential_switch_pair(mode, y, p, ns, _vx(p, aux, tau), v0x, v0y, v0z)


@njit(**JIT)
def _switches_with(mode, y, p, aux, tau, ns, nd, fry, frz, n, v0x, v0y, v0z):
    return tangential_switch_pair(mode, y, p, ns, _vx(p, aux, tau), v0x, v0y, v0z)


@njit(**JIT)
def _initial_mode(y, p, aux, tau, ns, nd):
    vx = _vx(p, aux, tau)
    if outside_band(vx, y[10] - y[8], y[11] - y[9], p[EPSV], p[XYZ] > 0.5):
        return SLIP
    return tangential_enter_band(y, p, ns, vx)


@njit(**JIT)
def _enter_band(y, p, aux, tau, ns, nd):
    return tangential_enter_band(y, p, ns, _vx(p, aux, tau))


@njit(**JIT)
def slip_step_limit(yt, f, p):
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
def _plan_step(mode, t, h, rejected, j, n_t, t_end, min_h, y, f0, p):
    """N(t) enters only through slip friction: slip steps end on the breakpoints of N (the
    right-hand side is smooth within each step) and aim short of a zero of the relative
    velocity (:func:`slip_step_limit`); a stick step may span breakpoints, where the switch is
    probed (``probes``)."""
    n_brk = n_t.shape[0]
    j = bisect_right(n_t, t)
    while j < n_brk and n_t[j] - t <= 10.0 * min_h:
        j += 1
    if mode != STICK and j < n_brk and n_t[j] < t + h:
        h = n_t[j] - t
    if mode == SLIP:
        h = min(h, slip_step_limit(y, f0, p))
    if t + h > t_end:
        h = t_end - t
    return t + h, h, j


@njit(**JIT)
def _forcing(mode, t, h, j, n_t, n_s, n_d, f):
    """N at the step's start and its slope to the next breakpoint; N is held over a stick step
    (it enters stick only through the switch test, which reads the table itself)."""
    f[0] = interp(t, n_t, n_s)
    f[1] = 0.0
    if mode != STICK and j < n_t.shape[0]:
        f[1] = (n_s[j] - f[0]) / (n_t[j] - t)


@njit(**JIT)
def _stage_forcing(f, c, h):
    return f[0] + f[1] * c * h, 0.0


@njit(**JIT)
def _end_forcing(mode, f, h, t_step, n_t, n_s, n_d):
    if mode == STICK:
        return interp(t_step, n_t, n_s), 0.0
    return f[0] + f[1] * h, 0.0


@njit(**JIT)
def _probes(mode):
    return mode == STICK


@njit(**JIT)
def stick_is_safe(y, ynew, p, n_t, n_v, j, t, t_new):
    """True when the stick cannot break inside the step: |F_req| at both ends is below half of
    mu_s times the smallest N(t) over the step (F_req is linear in the state, which the step's
    error control keeps close to polynomial, so its excursion between the ends is far smaller
    than that margin). Only without "xyz", where the normal velocity can end the stick too."""
    if p[XYZ] > 0.5:
        return False
    n_min = min(interp(t, n_t, n_v), interp(t_new, n_t, n_v))
    while j < n_t.shape[0] and n_t[j] < t_new:
        n_min = min(n_min, n_v[j])
        j += 1
    cap = 0.5 * p[MUS] * n_min
    share = p[M2] / (p[M2] + p[M3])
    for yy in (y, ynew):
        fay, faz = tangential_arm_force(yy, p)
        if share * share * (fay * fay + faz * faz) > cap * cap:
            return False
    return True


@njit(**JIT)
def _finish(p, aux, t_out, out):
    x_axis_grid(p, aux[:18], t_out, out)


def _channels(p, y):
    return y


def _clamps(p, y, t, pen_t, pen_d, pen_r):
    return table_clamps(_clamp_law(p), t, pen_t, pen_d, pen_r)


# the full 18-state: every state integrated, the x axis too
@njit(**JIT)
def _full_tolerances(p, atol):
    return np.full(18, atol)


@njit(**JIT)
def _full_rhs(y, p, aux, mode, tau, ns, nd, dy):
    rhs(y, p, mode, ns, dy)
    return 0.0, 0.0, ns


@njit(**JIT)
def _full_velocity(y, p, aux, tau):
    return relative_velocity(y)


@njit(**JIT)
def _full_switches(mode, y, p, aux, tau, ns, nd, v0x, v0y, v0z):
    return switch_values(mode, y, p, ns, v0x, v0y, v0z)


@njit(**JIT)
def _full_switches_with(mode, y, p, aux, tau, ns, nd, fry, frz, n, v0x, v0y, v0z):
    return switch_values(mode, y, p, ns, v0x, v0y, v0z)


@njit(**JIT)
def _full_initial_mode(y, p, aux, tau, ns, nd):
    return initial_mode(y, p, ns)


@njit(**JIT)
def _full_enter_band(y, p, aux, tau, ns, nd):
    return enter_band(y, p, ns)


FULL = Compiled(
    name="paper", title="the paper model", summary="all 18 states integrated",
    n_state=18, n_out=18, n_aux=0, linear_stick=False, free_running=False,
    prepare=no_preparation, clamp_law=_clamp_law, start=copy_state,
    tolerances=_full_tolerances, rhs=_full_rhs, velocity=_full_velocity,
    switches=_full_switches, switches_with=_full_switches_with,
    initial_mode=_full_initial_mode, enter_band=_full_enter_band,
    plan_step=table_plan_step, forcing=table_forcing, stage_forcing=table_stage_forcing,
    end_forcing=table_end_forcing, probes=never, stick_safe=never_safe,
    store=store_state, finish=no_closed_form,
    stiffest_rate=stiffest_rate, friction_step_rate=friction_step_rate, channels=_channels,
    clamps=_clamps, jacobian=jacobian,
)
BUNDLE = Compiled(
    name="paper", title="the paper model", summary="x axis in closed form",
    n_state=NT, n_out=18, n_aux=N_AUX, linear_stick=False, free_running=False,
    prepare=_prepare, clamp_law=_clamp_law, start=_start, tolerances=_tolerances, rhs=_rhs,
    velocity=_velocity, switches=_switches, switches_with=_switches_with,
    initial_mode=_initial_mode, enter_band=_enter_band,
    plan_step=_plan_step, forcing=_forcing, stage_forcing=_stage_forcing,
    end_forcing=_end_forcing, probes=_probes, stick_safe=stick_is_safe,
    store=store_tangential, finish=_finish,
    stiffest_rate=stiffest_rate, friction_step_rate=friction_step_rate, channels=_channels,
    clamps=_clamps, full=FULL, jacobian=jacobian,
)
