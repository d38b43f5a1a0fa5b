"""ode23t (trapezoidal rule) and ode23tb (TR-BDF2), written in the project (DESIGN §7).

scipy has neither, and the paper timed both (Table 7). Both are one-step, A-stable, second-order
implicit methods with a simplified Newton iteration on the analytic Jacobian of the LPM
(:func:`berthcli.core.lpm.jacobian`), and both integrate the model mode by mode: the driver
:func:`integrate` checks the switch functions after every step, locates a switch on the step's
cubic Hermite interpolant (brentq) and restarts there, exactly as the compiled kernel does.

- ``ode23t``: y1 = y0 + h/2 (f0 + f1), the trapezoidal rule, with the error estimate of
  Shampine & Hosea's ode23t idea: the local error -h^3/12 y''' with y''' from the divided
  difference of f over this and the previous step, filtered through (I - h/2 J)^-1 so that stiff
  components do not inflate it.
- ``ode23tb``: TR-BDF2 (Hosea & Shampine 1996, Appl. Numer. Math. 20): a trapezoidal stage to
  t0 + gamma h, then BDF2 through t0, t0 + gamma h, t0 + h, gamma = 2 - sqrt 2, so both stages
  share the iteration matrix I - (gamma/2) h J. Local error C h^3 y''' with
  C = (-3 gamma^2 + 4 gamma - 2) / (12 (2 - gamma)), y''' from f at the three points.

A fixed step (``fixed_step``) switches the error control off, for convergence-order tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lu_factor, lu_solve
from scipy.optimize import brentq

from berthcli.core.lpm import (
    bisect_right,
    initial_mode,
    interp,
    jacobian,
    next_mode,
    normal_force_table,
    rhs,
    switch_values,
)
from berthcli.core.params import N_STATE, STICK

GAMMA = 2.0 - math.sqrt(2.0)
D = GAMMA / 2.0
C_TRBDF2 = (-3.0 * GAMMA**2 + 4.0 * GAMMA - 2.0) / (12.0 * (2.0 - GAMMA))
NEWTON_MAX = 8
MAX_SWITCHES = 100_000


@dataclass
class Counters:
    steps: int = 0
    rejected: int = 0
    rhs_evaluations: int = 0
    jacobians: int = 0
    switches: int = 0


class StepFailed(Exception):
    """The Newton iteration did not converge: the caller shrinks the step."""


class _Model:
    """The LPM in one mode, with counted evaluations and a cached iteration matrix."""

    def __init__(self, p: np.ndarray, n_t: np.ndarray, n_v: np.ndarray, counters: Counters):
        self.p = p
        self.n_t = n_t
        self.n_v = n_v
        self.counters = counters
        self.mode = STICK
        self._lu = None
        self._lu_key = None

    def f(self, t: float, y: np.ndarray) -> np.ndarray:
        dy = np.empty(N_STATE)
        rhs(y, self.p, self.mode, interp(t, self.n_t, self.n_v), dy)
        self.counters.rhs_evaluations += 1
        return dy

    def lu(self, t: float, y: np.ndarray, hd: float):
        """LU of I - hd J, reused while the mode and hd are unchanged (J is piecewise constant
        in stick, and slowly varying in slip)."""
        key = (self.mode, hd)
        if self._lu is None or self._lu_key != key:
            jac = np.empty((N_STATE, N_STATE))
            jacobian(y, self.p, self.mode, interp(t, self.n_t, self.n_v), jac)
            self.counters.jacobians += 1
            self._lu = lu_factor(np.eye(N_STATE) - hd * jac)
            self._lu_key = key
        return self._lu

    def invalidate(self) -> None:
        self._lu = None

    def newton(self, t: float, rhs_const: np.ndarray, guess: np.ndarray, hd: float, scale):
        """Solve z - hd f(t, z) = rhs_const by simplified Newton from ``guess``."""
        lu = self.lu(t, guess, hd)
        z = guess.copy()
        for _ in range(NEWTON_MAX):
            fz = self.f(t, z)
            residual = z - hd * fz - rhs_const
            dz = lu_solve(lu, -residual)
            z += dz
            if np.sqrt(np.mean((dz / scale) ** 2)) < 1e-3:
                return z, self.f(t, z)
        raise StepFailed


def _trapezoid(model: _Model, t, y, f, h, scale, f_prev, h_prev):
    """One ode23t step: (y1, f1, error norm)."""
    t1 = t + h
    z, f1 = model.newton(t1, y + 0.5 * h * f, y + h * f, 0.5 * h, scale)
    if f_prev is None:
        ydd = (f1 - f) / h  # no history: the estimate falls back to an O(h^2) term
        est = 0.5 * h * h * ydd / 3.0
    else:
        y3 = 2.0 * ((f1 - f) / h - (f - f_prev) / h_prev) / (h + h_prev)
        est = -(h**3) / 12.0 * y3
    est = lu_solve(model.lu(t1, z, 0.5 * h), est)
    return z, f1, float(np.sqrt(np.mean((est / scale) ** 2)))


def _trbdf2(model: _Model, t, y, f, h, scale, f_prev, h_prev):
    """One ode23tb step: (y1, f1, error norm)."""
    tg = t + GAMMA * h
    z, fz = model.newton(tg, y + D * h * f, y + GAMMA * h * f, D * h, scale)
    a = 1.0 / (GAMMA * (2.0 - GAMMA))
    b = (1.0 - GAMMA) ** 2 / (GAMMA * (2.0 - GAMMA))
    guess = y + h * f
    y1, f1 = model.newton(t + h, a * z - b * y, guess, D * h, scale)
    y3 = 2.0 * ((f1 - fz) / ((1.0 - GAMMA) * h) - (fz - f) / (GAMMA * h)) / h
    est = lu_solve(model.lu(t + h, y1, D * h), C_TRBDF2 * h**3 * y3)
    return y1, f1, float(np.sqrt(np.mean((est / scale) ** 2)))


METHODS = {"ode23t": _trapezoid, "ode23tb": _trbdf2}


def _hermite(t0, y0, f0, t1, y1, f1, t):
    """Cubic Hermite interpolant of a step at time t."""
    h = t1 - t0
    s = (t - t0) / h
    h00 = (1 + 2 * s) * (1 - s) ** 2
    h10 = s * (1 - s) ** 2
    h01 = s * s * (3 - 2 * s)
    h11 = s * s * (s - 1)
    return h00 * y0 + h10 * h * f0 + h01 * y1 + h11 * h * f1


def integrate(
    method: str,
    p: np.ndarray,
    y0: np.ndarray,
    t_out: np.ndarray,
    pen_t: np.ndarray,
    pen_d: np.ndarray,
    pen_r: np.ndarray,
    rtol: float = 1e-6,
    atol: float = 1e-10,
    max_step: float = np.inf,
    fixed_step: float | None = None,
) -> tuple[np.ndarray, Counters]:
    """Integrate eq. (7) with ``method`` ("ode23t" | "ode23tb"); states on ``t_out``."""
    from berthcli.errors import ComputationError

    step = METHODS[method]
    counters = Counters()
    n_t, n_v = normal_force_table(p, pen_t, pen_d, pen_r)
    model = _Model(p, n_t, n_v, counters)
    t_out = np.asarray(t_out, dtype=np.float64)
    out = np.empty((t_out.size, N_STATE))
    t = float(t_out[0])
    t_end = float(t_out[-1])
    y = np.array(y0, dtype=np.float64)
    model.mode = initial_mode(y, p, interp(t, n_t, n_v))
    out[0] = y
    i_out = 1
    f = model.f(t, y)
    f_prev = h_prev = None
    h = fixed_step or min(max_step, 1e-6)
    min_h = 1e-14 * max(1.0, abs(t_end))
    while t_end - t > 10 * min_h:
        # slip steps end on the breakpoints of N(t) (the force is piecewise linear)
        j = bisect_right(n_t, t)
        while j < n_t.size and n_t[j] - t <= 10 * min_h:
            j += 1
        if fixed_step is not None:
            h = min(fixed_step, t_end - t)
        if model.mode != STICK and j < n_t.size and n_t[j] < t + h:
            h = n_t[j] - t
        h = min(h, max_step, t_end - t)
        if h < min_h:
            raise ComputationError(f"{method}: step size underflow at t = {t:.9g} s")
        scale = atol + rtol * np.abs(y)
        try:
            y1, f1, err = step(model, t, y, f, h, scale, f_prev, h_prev)
        except StepFailed:
            counters.rejected += 1
            model.invalidate()
            h *= 0.25
            continue
        if fixed_step is None and not err <= 1.0:
            counters.rejected += 1
            h *= max(0.2, 0.9 * err ** (-1 / 3)) if np.isfinite(err) else 0.2
            continue
        counters.steps += 1
        t1 = t + h
        # switch detection on the step's Hermite interpolant
        v0y, v0z = y[16] - y[13], y[17] - y[14]
        mode = model.mode

        def g(tt, mode=mode, v0y=v0y, v0z=v0z, t=t, y=y, f=f, t1=t1, y1=y1, f1=f1):
            yy = _hermite(t, y, f, t1, y1, f1, tt)
            return min(switch_values(mode, yy, p, interp(tt, n_t, n_v), v0y, v0z))

        probes = [tb for tb in n_t[j:] if tb < t1] if mode == STICK else []
        t_hit = None
        lo = t
        for tb in [*probes, t1]:
            if g(tb) <= 0.0:
                t_hit = tb if g(lo) <= 0.0 else brentq(g, lo, tb, xtol=1e-13, rtol=1e-15)
                break
            lo = tb
        t_new = t1 if t_hit is None else t_hit
        y_new = y1 if t_hit is None else _hermite(t, y, f, t1, y1, f1, t_hit)
        while i_out < t_out.size and t_out[i_out] <= t_new:
            out[i_out] = _hermite(t, y, f, t1, y1, f1, t_out[i_out])
            i_out += 1
        if t_hit is None:
            f_prev, h_prev = f, h
            t, y, f = t1, y1, f1
            if fixed_step is None:
                h *= min(5.0, max(0.2, 0.9 * max(err, 1e-10) ** (-1 / 3)))
        else:
            counters.switches += 1
            if counters.switches > MAX_SWITCHES:
                raise ComputationError(f"{method}: more than {MAX_SWITCHES} stick-slip switches")
            y = y_new.copy()
            model.mode = next_mode(mode, y, p, interp(t_hit, n_t, n_v), v0y, v0z)
            model.invalidate()
            t = t_hit
            f = model.f(t, y)
            f_prev = h_prev = None
            if fixed_step is None:
                h = max(h * 0.1, 1e-9)
    while i_out < t_out.size:
        out[i_out] = y
        i_out += 1
    return out, counters

