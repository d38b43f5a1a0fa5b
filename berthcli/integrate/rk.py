"""Dormand-Prince 5(4) building blocks for the compiled kernels (no model inside).

(Bogacki-Shampine 3(2) was tried for the extended model, whose steps the force table caps at
1e-4 s: at rtol 1e-6 it needed 2.6 times the steps of DP5 and ran 1.5 times slower.)

The coefficients (Dormand & Prince 1980; Hairer, Norsett & Wanner, Table II.5.2), the error norm,
Hairer's 4th-order continuous extension (dopri5 CONTD5), a PI step-size controller, and an
Illinois regula-falsi root finder driven step by step by the caller (who evaluates the model's
switch function), so that each kernel owns only its model and its event logic.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from berthcli.models import JIT

C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
])  # fmt: skip
B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
E = np.array([71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])
D = np.array([
    -12715105075 / 11282082432, 0.0, 87487479700 / 32700410799,
    -10690763975 / 1880347072, 701980252875 / 199316789632, -1453857185 / 822651844,
    69997945 / 29380423,
])  # fmt: skip
PI_BETA = 0.04  # Hairer's dopri5 default
EVENT_TOL = 1e-13  # s, width of the bracket a switch is located to


@njit(**JIT)
def stage_state(y, k, h, s, out):
    """out = y + h sum_j A[s, j] k[j]: the state at stage s (1..5), unrolled per stage."""
    n = y.shape[0]
    if s == 1:
        for i in range(n):
            out[i] = y[i] + h * A[1, 0] * k[0, i]
    elif s == 2:
        for i in range(n):
            out[i] = y[i] + h * (A[2, 0] * k[0, i] + A[2, 1] * k[1, i])
    elif s == 3:
        for i in range(n):
            out[i] = y[i] + h * (A[3, 0] * k[0, i] + A[3, 1] * k[1, i] + A[3, 2] * k[2, i])
    elif s == 4:
        for i in range(n):
            out[i] = y[i] + h * (A[4, 0] * k[0, i] + A[4, 1] * k[1, i] + A[4, 2] * k[2, i]
                                 + A[4, 3] * k[3, i])
    else:
        for i in range(n):
            out[i] = y[i] + h * (A[5, 0] * k[0, i] + A[5, 1] * k[1, i] + A[5, 2] * k[2, i]
                                 + A[5, 3] * k[3, i] + A[5, 4] * k[4, i])


@njit(**JIT)
def solution(y, k, h, out):
    """The 5th-order solution at the step end (from stages k[0..5])."""
    for i in range(y.shape[0]):
        out[i] = y[i] + h * (B[0] * k[0, i] + B[2] * k[2, i] + B[3] * k[3, i] + B[4] * k[4, i]
                             + B[5] * k[5, i])


@njit(**JIT)
def error_estimate(k, h, out):
    """The embedded error estimate of the step, per state (uses k[6], FSAL)."""
    for i in range(out.shape[0]):
        out[i] = h * (E[0] * k[0, i] + E[2] * k[2, i] + E[3] * k[3, i] + E[4] * k[4, i]
                      + E[5] * k[5, i] + E[6] * k[6, i])


@njit(**JIT)
def _watched(atol):
    """How many states the step control watches: those with a finite tolerance."""
    n = 0
    for i in range(atol.shape[0]):
        if atol[i] < math.inf:
            n += 1
    return n


@njit(**JIT)
def error_norm(y, ynew, k, h, rtol, atol):
    """RMS of the embedded error estimate over atol + rtol max(|y|, |ynew|) (uses k[6], FSAL);
    ``atol`` holds one absolute tolerance per state, inf for a state the step control does not
    watch (one a model carries only for some parameters: it counts in no mean)."""
    err = 0.0
    for i in range(y.shape[0]):
        e = h * (E[0] * k[0, i] + E[2] * k[2, i] + E[3] * k[3, i] + E[4] * k[4, i]
                 + E[5] * k[5, i] + E[6] * k[6, i])
        sc = atol[i] + rtol * max(abs(y[i]), abs(ynew[i]))
        err += (e / sc) ** 2
    return math.sqrt(err / _watched(atol))


@njit(**JIT)
def dense_coefficients(y, ynew, k, h, r):
    """Hairer's CONTD5 coefficients r (5, n) of the accepted step."""
    for i in range(y.shape[0]):
        dy = ynew[i] - y[i]
        bspl = h * k[0, i] - dy
        r[0, i] = y[i]
        r[1, i] = dy
        r[2, i] = bspl
        r[3, i] = dy - h * k[6, i] - bspl
        r[4, i] = h * (D[0] * k[0, i] + D[2] * k[2, i] + D[3] * k[3, i] + D[4] * k[4, i]
                       + D[5] * k[5, i] + D[6] * k[6, i])


@njit(**JIT)
def dense(r, theta, out):
    """State at theta in [0, 1] of the last step."""
    t1 = 1.0 - theta
    for i in range(out.shape[0]):
        out[i] = r[0, i] + theta * (r[1, i] + t1 * (r[2, i] + theta * (r[3, i] + t1 * r[4, i])))


@njit(**JIT)
def dense_row(r, theta, out, row):
    """:func:`dense` written straight into row ``row`` of a 2-D ``out``."""
    t1 = 1.0 - theta
    for i in range(out.shape[1]):
        out[row, i] = r[0, i] + theta * (r[1, i] + t1 * (r[2, i] + theta * (r[3, i]
                                                                            + t1 * r[4, i])))


@njit(**JIT)
def _rms(v, y, rtol, atol):
    """RMS of v in units of the error scale atol + rtol |y| (Hairer's norm) over the watched
    states (:func:`error_norm`)."""
    total = 0.0
    for i in range(y.shape[0]):
        total += (v[i] / (atol[i] + rtol * abs(y[i]))) ** 2
    return math.sqrt(total / _watched(atol))


@njit(**JIT)
def initial_probe(y, f, rtol, atol, max_step, work):
    """First half of Hairer's starting step: h0 from |y| and |f|, and the Euler probe
    work = y + h0 f at which the caller evaluates f1 = f(t + h0, work)."""
    d0 = _rms(y, y, rtol, atol)
    d1 = _rms(f, y, rtol, atol)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, max_step)
    for i in range(y.shape[0]):
        work[i] = y[i] + h0 * f[i]
    return h0


@njit(**JIT)
def initial_step(y, f, f1, h0, rtol, atol, max_step):
    """Second half: the step from the probe's estimate of the second derivative (order 5)."""
    d1 = _rms(f, y, rtol, atol)
    d2 = _rms(f1 - f, y, rtol, atol) / h0
    if max(d1, d2) <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** 0.2
    return min(100.0 * h0, h1, max_step)


@njit(**JIT)
def pi_factor(err, err_old, rejected):
    """Step-size factor after an accepted step (Gustafsson's PI control, as in dopri5):
    0.9 err^(-0.2 + 0.75 beta) err_old^beta, as one exp of logs."""
    err = max(err, 1e-10)
    fac = 0.9 * math.exp((-0.2 + 0.75 * PI_BETA) * math.log(err) + PI_BETA * math.log(err_old))
    fac = min(5.0, max(0.1, fac))
    return min(fac, 1.0) if rejected else fac


@njit(**JIT)
def reject_factor(err):
    """Step-size factor after a rejected step (NaN errors shrink by 5)."""
    return max(0.2, 0.9 * err**-0.2) if np.isfinite(err) else 0.2


# --------------------------------------------------------------------------------------------
# Illinois regula falsi on a bracket [lo, hi] of theta, g(lo) > 0 >= g(hi), driven by the caller
# bracket = [lo, hi, g_lo, g_hi, side]
# --------------------------------------------------------------------------------------------
@njit(**JIT)
def bracket_done(bracket, h):
    return (bracket[1] - bracket[0]) * h <= EVENT_TOL


@njit(**JIT)
def bracket_propose(bracket):
    """Next theta to evaluate: the Illinois secant point, kept 1 % inside the bracket."""
    lo, hi, g_lo, g_hi = bracket[0], bracket[1], bracket[2], bracket[3]
    width = hi - lo
    if g_lo > 0.0 and g_hi < 0.0:
        theta = lo + width * g_lo / (g_lo - g_hi)
        return min(max(theta, lo + 0.01 * width), hi - 0.01 * width)
    return 0.5 * (lo + hi)


@njit(**JIT)
def bracket_update(bracket, theta, g):
    """Shrink the bracket with g(theta); halve the stale end's value (Illinois)."""
    if g <= 0.0:
        bracket[1] = theta
        bracket[3] = g
        if bracket[4] == -1.0:
            bracket[2] *= 0.5
        bracket[4] = -1.0
    else:
        bracket[0] = theta
        bracket[2] = g
        if bracket[4] == 1.0:
            bracket[3] *= 0.5
        bracket[4] = 1.0
