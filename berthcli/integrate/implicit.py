"""ode23t (trapezoidal rule) and ode23tb (TR-BDF2), written in the project (docs/models.md).

scipy has neither, and the paper timed both (Table 7). Both are one-step, A-stable, second-order
implicit methods with a simplified Newton iteration on the analytic Jacobian of the LPM
(:func:`berthcli.models.paper.jacobian`). They are written as scipy ``OdeSolver`` classes, so the
one mode-by-mode driver :func:`berthcli.integrate.scipy_adapter.integrate_modes` runs them like
scipy's own solvers (switches located on the step's cubic Hermite interpolant); outside stick
their steps end on the breakpoints of the normal-force table (``STEPS_ON_BREAKS``), where the
right-hand side has a kink.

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

import numpy as np
from scipy.integrate import DenseOutput, OdeSolver
from scipy.linalg import lu_factor, lu_solve

GAMMA = 2.0 - math.sqrt(2.0)
D = GAMMA / 2.0
C_TRBDF2 = (-3.0 * GAMMA**2 + 4.0 * GAMMA - 2.0) / (12.0 * (2.0 - GAMMA))
NEWTON_MAX = 8


class StepFailed(Exception):
    """The Newton iteration did not converge: the step is retried shorter."""


class HermiteDense(DenseOutput):
    """Cubic Hermite interpolant of a step from its end values and slopes."""

    def __init__(self, t0, t1, y0, f0, y1, f1):
        super().__init__(t0, t1)
        self.y0, self.f0, self.y1, self.f1 = y0, f0, y1, f1

    def _call_impl(self, t):
        h = self.t - self.t_old
        s = (np.asarray(t) - self.t_old) / h
        h00 = (1 + 2 * s) * (1 - s) ** 2
        h10 = s * (1 - s) ** 2
        h01 = s * s * (3 - 2 * s)
        h11 = s * s * (s - 1)
        if np.ndim(t) == 0:
            return h00 * self.y0 + h10 * h * self.f0 + h01 * self.y1 + h11 * h * self.f1
        return (np.outer(self.y0, h00) + np.outer(h * self.f0, h10) + np.outer(self.y1, h01)
                + np.outer(h * self.f1, h11))


class _OneStepImplicit(OdeSolver):
    """What ode23t and ode23tb share: step control, the Newton iteration, the LU cache."""

    STEPS_ON_BREAKS = True

    def __init__(self, fun, t0, y0, t_bound, *, jac, max_step=np.inf, rtol=1e-6, atol=1e-10,
                 breaks=(), fixed_step=None, vectorized=False, **extraneous):
        super().__init__(fun, t0, y0, t_bound, vectorized)
        self.jac_fun = jac
        self.max_step = max_step
        self.rtol = rtol
        self.atol = atol
        self.breaks = np.asarray(breaks, dtype=np.float64)
        self.fixed_step = fixed_step
        self.h = fixed_step or min(max_step, 1e-6)
        self.f = self.fun(self.t, self.y)
        self.f_prev = self.h_prev = None
        self.y_old = self.f_old = None
        self.njev = 0
        self.nlu = 0
        self._lu = None
        self._lu_hd = None

    # -- the iteration ----------------------------------------------------------------------
    def lu(self, t: float, y: np.ndarray, hd: float):
        """LU of I - hd J, reused while hd is unchanged (J is constant in stick, and slowly
        varying in slip)."""
        if self._lu is None or self._lu_hd != hd:
            jac = self.jac_fun(t, y)
            self.njev += 1
            self._lu = lu_factor(np.eye(self.n) - hd * jac)
            self.nlu += 1
            self._lu_hd = hd
        return self._lu

    def newton(self, t: float, rhs_const: np.ndarray, guess: np.ndarray, hd: float, scale):
        """Solve z - hd f(t, z) = rhs_const by simplified Newton from ``guess``."""
        lu = self.lu(t, guess, hd)
        z = guess.copy()
        for _ in range(NEWTON_MAX):
            fz = self.fun(t, z)
            dz = lu_solve(lu, -(z - hd * fz - rhs_const))
            z += dz
            if np.sqrt(np.mean((dz / scale) ** 2)) < 1e-3:
                return z, self.fun(t, z)
        raise StepFailed

    def attempt(self, t, y, f, h, scale):  # pragma: no cover - defined by the methods
        raise NotImplementedError

    # -- OdeSolver --------------------------------------------------------------------------
    def _step_impl(self):
        t, y, f = self.t, self.y, self.f
        min_h = 1e-14 * max(1.0, abs(self.t_bound))
        while True:
            h = self.fixed_step if self.fixed_step is not None else self.h
            j = np.searchsorted(self.breaks, t + 10 * min_h, side="right")
            if j < self.breaks.size and self.breaks[j] < t + h:
                h = self.breaks[j] - t  # outside stick the force is linear up to the break
            h = min(h, self.max_step)
            if self.t_bound - (t + h) <= 10 * min_h:
                h = self.t_bound - t  # end on the bound, not a sliver short of it
            if h < min_h:
                return False, "step size underflow"
            scale = self.atol + self.rtol * np.abs(y)
            try:
                y1, f1, err = self.attempt(t, y, f, h, scale)
            except StepFailed:
                if self.fixed_step is not None:
                    return False, "the Newton iteration did not converge at the fixed step"
                self._lu = None
                self.h = h * 0.25
                continue
            if self.fixed_step is None and not err <= 1.0:
                self.h = h * (max(0.2, 0.9 * err ** (-1 / 3)) if np.isfinite(err) else 0.2)
                continue
            break
        self.y_old, self.f_old = y, f
        self.f_prev, self.h_prev = f, h
        self.t = self.t_bound if h == self.t_bound - t else t + h
        self.y, self.f = y1, f1
        if self.fixed_step is None:
            self.h = h * min(5.0, max(0.2, 0.9 * max(err, 1e-10) ** (-1 / 3)))
        return True, None

    def _dense_output_impl(self):
        return HermiteDense(self.t_old, self.t, self.y_old, self.f_old, self.y, self.f)


class Trapezoid(_OneStepImplicit):
    """ode23t: the trapezoidal rule with error control."""

    def attempt(self, t, y, f, h, scale):
        t1 = t + h
        z, f1 = self.newton(t1, y + 0.5 * h * f, y + h * f, 0.5 * h, scale)
        if self.f_prev is None or self.h_prev is None:
            est = 0.5 * h * h * ((f1 - f) / h) / 3.0  # no history: an O(h^2) estimate
        else:
            y3 = 2.0 * ((f1 - f) / h - (f - self.f_prev) / self.h_prev) / (h + self.h_prev)
            est = -(h**3) / 12.0 * y3
        est = lu_solve(self.lu(t1, z, 0.5 * h), est)
        return z, f1, float(np.sqrt(np.mean((est / scale) ** 2)))


class TRBDF2(_OneStepImplicit):
    """ode23tb: TR-BDF2 with error control."""

    def attempt(self, t, y, f, h, scale):
        z, fz = self.newton(t + GAMMA * h, y + D * h * f, y + GAMMA * h * f, D * h, scale)
        a = 1.0 / (GAMMA * (2.0 - GAMMA))
        b = (1.0 - GAMMA) ** 2 / (GAMMA * (2.0 - GAMMA))
        y1, f1 = self.newton(t + h, a * z - b * y, y + h * f, D * h, scale)
        y3 = 2.0 * ((f1 - fz) / ((1.0 - GAMMA) * h) - (fz - f) / (GAMMA * h)) / h
        est = lu_solve(self.lu(t + h, y1, D * h), C_TRBDF2 * h**3 * y3)
        return y1, f1, float(np.sqrt(np.mean((est / scale) ** 2)))


METHODS = {"ode23t": Trapezoid, "ode23tb": TRBDF2}
