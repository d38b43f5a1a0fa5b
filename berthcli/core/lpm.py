"""The paper's 3-mass lumped parameter model, eq. (1)-(7), with Karnopp stick-slip friction.

State ``y`` (18 numbers, DESIGN §4): displacements q1 (chaser), q2 (target), q3 (end-effector)
from their positions at first contact t0, then velocities u1, u2, u3; x y z each::

    y[0:3] q1   y[3:6] q2   y[6:9] q3   y[9:12] u1   y[12:15] u2   y[15:18] u3

Everything here is a compiled (numba) pure function over arrays, so the scipy solvers, the
project's implicit integrators and the batch kernel all share one definition of the model.

The clamps' normal forces depend on time only (the penetrations come from the trace, or are held
constant), so the model sees them through their sum N(t) = F_p,sx + F_p,dx, tabulated once per
run by :func:`normal_force_table` (exactly piecewise linear between the table's breakpoints).

Friction is piecewise smooth: each *mode* has a smooth right-hand side and the switches between
modes are events (DESIGN §7):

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

from berthcli.core import friction
from berthcli.core.friction import (
    JIT,
    band_mode,
    friction_force,
    outside_band,
    switch_functions,
)
from berthcli.core.params import (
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
# Normal contact force, eq. (2)/(10): F_p,j = max(0, k_j delta_j + c_j delta_dot_j)
# --------------------------------------------------------------------------------------------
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


# --------------------------------------------------------------------------------------------
# Friction and the right-hand side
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
    share = p[M2] / (p[M2] + p[M3])  # F_req = -share F_arm,t (Karnopp, DESIGN §4)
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


# --------------------------------------------------------------------------------------------
# Mode switches (DESIGN §7), through the shared friction law of core/friction.py
# --------------------------------------------------------------------------------------------
@njit(**JIT)
def required_stick_force(y, p):
    """Karnopp: the tangential clamp force (y, z) on the ee that keeps ee and target together,
    F_req = -(m2/(m2+m3)) F_arm,t (DESIGN §4)."""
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

    An internal impulse between ee and target that conserves m2 u2 + m3 u3 (DESIGN §4); its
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


def friction_step_rate(p: np.ndarray, n_max: float) -> float:
    """How fast slip friction changes the ee-target relative velocity, mu_d N (1/m2 + 1/m3)
    (m/s per second), at the largest total normal force ``n_max``."""
    return p[MUD] * n_max * (1.0 / p[M2] + 1.0 / p[M3])


def hold_penetration(t0: float, t1: float, pen: tuple[float, float]):
    """Penetration table for the ``hold`` source: delta_j(t) = delta_j(t0), delta_dot_j = 0."""
    pen_t = np.array([t0, t1], dtype=np.float64)
    d = np.array([pen, pen], dtype=np.float64)
    return pen_t, d, np.zeros_like(d)


class PaperModes:
    """Eq. (7) mode by mode, for :func:`berthcli.core.scipy_adapter.integrate_modes`: the
    compiled right-hand side, Jacobian and switch logic of this module as Python callables."""

    def __init__(self, p: np.ndarray, pen_t, pen_d, pen_r):
        self.p = np.ascontiguousarray(p, dtype=np.float64)
        self.n_t, self.n_v = normal_force_table(self.p, *(np.ascontiguousarray(a, np.float64)
                                                          for a in (pen_t, pen_d, pen_r)))
        self.breaks = self.n_t

    def n_total(self, t: float) -> float:
        return interp(t, self.n_t, self.n_v)

    def initial_mode(self, t, y) -> int:
        return int(initial_mode(y, self.p, self.n_total(t)))

    def rhs(self, t, y, mode) -> np.ndarray:
        dy = np.empty(18)
        rhs(y, self.p, mode, self.n_total(t), dy)
        return dy

    def jac(self, t, y, mode) -> np.ndarray:
        j = np.empty((18, 18))
        jacobian(y, self.p, mode, self.n_total(t), j)
        return j

    def anchor(self, t, y):
        return relative_velocity(y)

    def switch(self, t, y, mode, v0):
        return switch_values(mode, y, self.p, self.n_total(t), *v0)

    def next_mode(self, t, y, mode, v0) -> int:
        return int(next_mode(mode, y, self.p, self.n_total(t), *v0))

    def stiffest(self) -> str:
        name, rate = stiffest_rate(self.p)
        return f"{name} = {rate:.3g} 1/s"
