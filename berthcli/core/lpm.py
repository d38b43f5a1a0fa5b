"""The paper's 3-mass lumped parameter model, eq. (1)-(7), with Karnopp stick-slip friction.

State ``y`` (18 numbers, DESIGN §4): displacements q1 (chaser), q2 (target), q3 (end-effector)
from their positions at first contact t0, then velocities u1, u2, u3; x y z each::

    y[0:3] q1   y[3:6] q2   y[6:9] q3   y[9:12] u1   y[12:15] u2   y[15:18] u3

Everything here is a compiled (numba) pure function over arrays, so the scipy solvers, the
project's implicit integrators and the batch kernel all share one definition of the model.

Friction is piecewise smooth: each *mode* has a smooth right-hand side and the switches between
modes are events (DESIGN §7):

- ``STICK``: ee and target tangential velocities equal (relative velocity exactly zero); the
  clamps carry the force that keeps it so, F_req = -(m2/(m2+m3)) F_arm,t (Karnopp).
- ``SLIP``: |v_t| > eps_v; kinetic friction -mu_d F_p v_t/|v_t| per clamp, eq. (4).
- ``BREAKAWAY``: leaving stick, |v_t| <= eps_v and |F_req| > mu_s sum F_p; the clamps slip in the
  direction of F_req with magnitude mu_d F_p each until |v_t| reaches eps_v.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from berthcli.core.params import (  # noqa: F401  (re-exported layout)
    BODIES, AXES, BREAKAWAY, CDX, CSX, CX, CZ, EPSV, KDX, KSX, KX, M1, M2, M3, MODE_NAMES, MUD,
    MUS, N_PARAMS, N_STATE, SLIP, STICK, XYZ, LPMParams, arm_batch,
)


# --------------------------------------------------------------------------------------------
# Normal contact force, eq. (2)/(10): F_p,j = max(0, k_j delta_j + c_j delta_dot_j)
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def clamp_force_samples(p, pen, pen_rate):
    """Unclipped k_j delta_j + c_j delta_dot_j at the penetration samples, shape (n, 2)."""
    n = pen.shape[0]
    out = np.empty((n, 2))
    for i in range(n):
        out[i, 0] = p[KSX] * pen[i, 0] + p[CSX] * pen_rate[i, 0]
        out[i, 1] = p[KDX] * pen[i, 1] + p[CDX] * pen_rate[i, 1]
    return out


@njit(cache=True)
def segment_index(t, pen_t):
    """Index i with pen_t[i] <= t < pen_t[i+1], clamped to the table."""
    n = pen_t.shape[0]
    if t <= pen_t[0]:
        return 0
    if t >= pen_t[n - 1]:
        return n - 2
    return np.searchsorted(pen_t, t, side="right") - 1


@njit(cache=True)
def normal_forces(t, pen_t, fsamp):
    """Normal force per clamp at time t: linear interpolation of the samples, then clipped at 0.

    Interpolating k delta + c delta_dot is the same as interpolating delta and delta_dot (the
    combination is linear); clipping after interpolation is eq. (2) applied at t.
    """
    n = pen_t.shape[0]
    if n == 1:
        return max(0.0, fsamp[0, 0]), max(0.0, fsamp[0, 1])
    i = segment_index(t, pen_t)
    w = (t - pen_t[i]) / (pen_t[i + 1] - pen_t[i])
    w = min(1.0, max(0.0, w))
    f0 = fsamp[i, 0] + w * (fsamp[i + 1, 0] - fsamp[i, 0])
    f1 = fsamp[i, 1] + w * (fsamp[i + 1, 1] - fsamp[i, 1])
    return max(0.0, f0), max(0.0, f1)


# --------------------------------------------------------------------------------------------
# Arm and friction
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def arm_force_on_ee(y, p, axis):
    """-F_R,i of eq. (1): the arm spring-damper force on the end-effector along ``axis``."""
    return p[KX + axis] * (y[axis] - y[6 + axis]) + p[CX + axis] * (y[9 + axis] - y[15 + axis])


@njit(cache=True)
def slip_speed(y, p):
    """s = |v_rel| over the slip axes: (y, z), or (x, y, z) as eq. (6) is printed."""
    vy = y[16] - y[13]
    vz = y[17] - y[14]
    s2 = vy * vy + vz * vz
    if p[XYZ] > 0.5:
        vx = y[15] - y[12]
        s2 += vx * vx
    return np.sqrt(s2)


@njit(cache=True)
def required_stick_force(y, p):
    """Karnopp: the tangential clamp force (on the ee) that keeps ee and target together."""
    share = p[M2] / (p[M2] + p[M3])
    return -share * arm_force_on_ee(y, p, 1), -share * arm_force_on_ee(y, p, 2)


@njit(cache=True)
def friction_on_ee(y, p, mode, n_total):
    """Total clamp friction (y, z) on the end-effector in ``mode``, eq. (3)-(6)."""
    if mode == STICK:
        return required_stick_force(y, p)
    if mode == BREAKAWAY:
        fy, fz = required_stick_force(y, p)
        mag = np.sqrt(fy * fy + fz * fz)
        if mag == 0.0:
            return 0.0, 0.0
        scale = p[MUD] * n_total / mag
        return scale * fy, scale * fz
    s = slip_speed(y, p)
    if s == 0.0:
        return 0.0, 0.0
    scale = -p[MUD] * n_total / s
    return scale * (y[16] - y[13]), scale * (y[17] - y[14])


@njit(cache=True)
def rhs(t, y, p, mode, pen_t, fsamp, dy):
    """Eq. (7): dy/dt in ``mode`` at time t, written into ``dy``."""
    fsx, fdx = normal_forces(t, pen_t, fsamp)
    ffy, ffz = friction_on_ee(y, p, mode, fsx + fdx)
    for i in range(9):
        dy[i] = y[9 + i]
    for a in range(3):
        fa = arm_force_on_ee(y, p, a)
        dy[9 + a] = -fa / p[M1]
        dy[15 + a] = fa / p[M3]
        dy[12 + a] = 0.0
    dy[16] += ffy / p[M3]
    dy[17] += ffz / p[M3]
    dy[13] = -ffy / p[M2]
    dy[14] = -ffz / p[M2]


# --------------------------------------------------------------------------------------------
# Mode switches (DESIGN §7): event functions, the stick reset, and mode selection
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def stick_margin(t, y, p, pen_t, fsamp):
    """(mu_s sum F_p)^2 - |F_req|^2: positive while static friction can hold the stick."""
    fsx, fdx = normal_forces(t, pen_t, fsamp)
    cap = p[MUS] * (fsx + fdx)
    fy, fz = required_stick_force(y, p)
    return cap * cap - (fy * fy + fz * fz)


@njit(cache=True)
def band_margin(y, p):
    """s^2 - eps_v^2: positive outside the stick band."""
    s = slip_speed(y, p)
    return s * s - p[EPSV] * p[EPSV]


@njit(cache=True)
def normal_band_margin(y, p):
    """eps_v^2 - v_x^2 (only for slip_axes "xyz"): a stick ends when |v_rel,x| leaves the band."""
    vx = y[15] - y[12]
    return p[EPSV] * p[EPSV] - vx * vx


@njit(cache=True)
def stick_reset(y, p):
    """Set the tangential ee-target relative velocity to zero by an internal impulse.

    The impulse conserves m2 u2 + m3 u3 (DESIGN §4); its size is at most m2 m3/(m2+m3) eps_v.
    """
    m2 = p[M2]
    m3 = p[M3]
    for a in (1, 2):
        v = y[15 + a] - y[12 + a]
        y[15 + a] -= m2 / (m2 + m3) * v
        y[12 + a] += m3 / (m2 + m3) * v


@njit(cache=True)
def enter_band(t, y, p, pen_t, fsamp):
    """Mode after the relative velocity has come into the band: reset, then stick or break away.

    ``y`` is modified in place (the stick reset). Returns STICK, BREAKAWAY or SLIP (the last only
    with slip_axes "xyz" when the normal relative velocity alone keeps s above eps_v).
    """
    stick_reset(y, p)
    if band_margin(y, p) > 0.0:
        return SLIP
    if stick_margin(t, y, p, pen_t, fsamp) >= 0.0:
        return STICK
    return BREAKAWAY


@njit(cache=True)
def initial_mode(t, y, p, pen_t, fsamp):
    """Mode at the start of a run; ``y`` is reset in place when it starts inside the band."""
    if band_margin(y, p) > 0.0:
        return SLIP
    return enter_band(t, y, p, pen_t, fsamp)


def hold_penetration(t0: float, t1: float, pen: tuple[float, float]):
    """Penetration table for the ``hold`` source: delta_j(t) = delta_j(t0), delta_dot_j = 0."""
    pen_t = np.array([t0, t1], dtype=np.float64)
    d = np.array([pen, pen], dtype=np.float64)
    return pen_t, d, np.zeros_like(d)
