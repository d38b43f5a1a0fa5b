"""The paper model's x axis in closed form (eq. 7): the clamps' normal forces cancel along x,
so chaser and end-effector are a linear damped two-mass oscillator about their centre of mass
and the target drifts. Solved exactly, whatever the arm's x damping (its c_RX/m3 = 7e3 1/s,
Table 4, is the stiffest mode of the model), so the kernel integrates only y and z."""

from __future__ import annotations

import math

from numba import njit

from berthcli.models import JIT
from berthcli.models.params import CX, KX, M1, M3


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
def x_relative_velocity(p, y0, tau, xbuf):
    """u3x - u2x at t0 + tau (needed only for slip_axes "xyz")."""
    x_axis(p, y0, tau, xbuf)
    return xbuf[15] - xbuf[12]
