"""Numerics of the mission phases that :mod:`berthcli.mission.orbits` and the LPM core do not cover.

Pure functions and small value classes over arrays; no I/O. SI units.

- :class:`Quintic`: the arm's smooth, velocity- and acceleration-bounded moves (arm phase,
  berthing and unberthing set-points, retraction after release). A quintic in time per axis
  matches position, velocity and acceleration at both ends, so the ee starts from rest and
  arrives with the velocity it must have (the target's relative motion plus a small capture
  velocity), and a set-point starts and ends with zero velocity and acceleration (no jerk
  impulse on the grasp).
- :class:`Hold`: the chaser's station keeping during the arm phase.
- :class:`SetPoint` and :func:`integrate_forced`: the paper's LPM (eq. 7) driven by a
  commanded arm set-point, for berthing and unberthing (the paper's model has no actuator).
- :func:`relative_acceleration`: the linearised orbital relative acceleration (HCW /
  Tschauner-Hempel), used to bound what the contact-side phases neglect.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from berthcli.errors import ComputationError
from berthcli.mission.orbits import HILL_TO_LVLH, Orbit, lvlh_to_hill

Array = NDArray[np.float64]

QUINTIC_PEAK_SPEED = 15.0 / 8.0  # max of 30 s^2 (1 - s)^2: peak speed = 1.875 D / T
QUINTIC_PEAK_ACCEL = 10.0 / math.sqrt(3.0)  # max of |60 s - 180 s^2 + 120 s^3| = 5.7735 D / T^2


# --------------------------------------------------------------------------------------------
# Quintic moves
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Quintic:
    """p(t) = sum_k c_k (t - t0)^k, k = 0..5, per axis, on [t0, t0 + T].

    Built by :meth:`fit` from position, velocity and acceleration at both ends. Outside the
    interval the end values are held with the end velocity extrapolated linearly (for the
    rest-to-rest set-points this is simply the end position).
    """

    t0: float
    duration: float
    coeffs: Array  # (6, 3)

    @classmethod
    def fit(cls, t0: float, duration: float, p0: ArrayLike, v0: ArrayLike, a0: ArrayLike,
            p1: ArrayLike, v1: ArrayLike, a1: ArrayLike) -> Quintic:
        """The unique quintic with the given end values (T = ``duration`` > 0, or a step)."""
        p0, v0, a0, p1, v1, a1 = (np.asarray(x, dtype=float).reshape(3)
                                  for x in (p0, v0, a0, p1, v1, a1))
        c = np.zeros((6, 3))
        c[0] = p0
        if duration <= 0.0:
            c[0] = p1
            return cls(float(t0), 0.0, c)
        T = float(duration)
        c[1] = v0
        c[2] = 0.5 * a0
        h = p1 - p0 - v0 * T - 0.5 * a0 * T**2
        dv = v1 - v0 - a0 * T
        da = a1 - a0
        c[3] = (10.0 * h - 4.0 * dv * T + 0.5 * da * T**2) / T**3
        c[4] = (-15.0 * h + 7.0 * dv * T - da * T**2) / T**4
        c[5] = (6.0 * h - 3.0 * dv * T + 0.5 * da * T**2) / T**5
        return cls(float(t0), T, c)

    @property
    def t1(self) -> float:
        return self.t0 + self.duration

    def __call__(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """Position, velocity, acceleration (n, 3) at times t."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        tau = np.clip(tt - self.t0, 0.0, self.duration)
        c = self.coeffs
        pos = np.zeros((tau.size, 3))
        vel = np.zeros((tau.size, 3))
        acc = np.zeros((tau.size, 3))
        for k in range(5, -1, -1):  # Horner
            pos = pos * tau[:, None] + c[k]
        for k in range(5, 0, -1):
            vel = vel * tau[:, None] + k * c[k]
        for k in range(5, 1, -1):
            acc = acc * tau[:, None] + k * (k - 1) * c[k]
        late = tt > self.t1
        if np.any(late):  # beyond the end: constant velocity, no acceleration
            pos[late] += vel[late] * (tt[late] - self.t1)[:, None]
            acc[late] = 0.0
        return pos, vel, acc

    def at(self, t: float) -> tuple[Array, Array, Array]:
        """Position, velocity, acceleration (3,) at one time (the fast path of the ODE rhs)."""
        tau = min(max(t - self.t0, 0.0), self.duration)
        c = self.coeffs
        p = c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))))
        v = c[1] + tau * (2 * c[2] + tau * (3 * c[3] + tau * (4 * c[4] + tau * 5 * c[5])))
        a = 2 * c[2] + tau * (6 * c[3] + tau * (12 * c[4] + tau * 20 * c[5]))
        if t > self.t1:
            return p + v * (t - self.t1), v, np.zeros(3)
        return p, v, a

    def peaks(self, samples: int = 2001) -> tuple[float, float]:
        """Peak speed |p'| and peak acceleration |p''| over the move (dense sampling)."""
        if self.duration == 0.0:
            return 0.0, 0.0
        _, v, a = self(np.linspace(self.t0, self.t1, samples))
        return float(np.linalg.norm(v, axis=1).max()), float(np.linalg.norm(a, axis=1).max())


def move_duration(distance: float, max_speed: float, max_accel: float) -> float:
    """Shortest rest-to-rest quintic time over ``distance`` within both bounds (s)."""
    if distance <= 0.0:
        return 0.0
    return max(QUINTIC_PEAK_SPEED * distance / max_speed,
               math.sqrt(QUINTIC_PEAK_ACCEL * distance / max_accel))


def bounded_move(t0, p0, v0, end, max_speed: float, max_accel: float,
                 a0=(0.0, 0.0, 0.0)) -> Quintic:
    """The quickest quintic from (p0, v0, a0) at t0 to ``end(t1) -> (p1, v1, a1)`` within bounds.

    ``end`` may depend on the arrival time (a moving goal). Starts from the rest-to-rest duration
    of :func:`move_duration` and lengthens it by 2 % until the sampled peak speed and acceleration
    respect the bounds (the end velocity changes the peaks a little).
    """
    p0 = np.asarray(p0, dtype=float)
    p1, _, _ = end(t0)
    T = max(move_duration(float(np.linalg.norm(np.asarray(p1) - p0)), max_speed, max_accel),
            1e-3)
    for _ in range(200):
        p1, v1, a1 = end(t0 + T)
        q = Quintic.fit(t0, T, p0, v0, a0, p1, v1, a1)
        vmax, amax = q.peaks()
        if vmax <= max_speed * (1 + 1e-9) and amax <= max_accel * (1 + 1e-9):
            return q
        T *= 1.02
    raise ComputationError(  # pragma: no cover - only for end velocities beyond max_speed
        f"no arm move within {max_speed:g} m/s and {max_accel:g} m/s^2 reaches the goal"
    )


# --------------------------------------------------------------------------------------------
# Station keeping of the chaser in the arm phase
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Hold:
    """The chaser holding station at the point where the arm phase began.

    ``ya``: the scaled position rho(theta) r is frozen (r~' = 0), i.e. r(t) = C / rho(theta(t))
    with C = rho(theta_s) r_s. On V-bar this is the exact natural hold point of the
    Tschauner-Hempel equations (:func:`berthcli.mission.guidance.hold_velocity`, whose velocity
    k^2 e sin(theta) rho r it reproduces); elsewhere it is forced motion whose small
    station-keeping thrust is taken as ideal. ``hcw`` (or e = 0): a fixed point of the frame.
    """

    model: str
    orbit: Orbit
    t_s: float
    r_s: Array

    def _scaled(self) -> bool:
        return self.model != "hcw" and self.orbit.e > 0.0

    def __call__(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """Position, velocity, acceleration (n, 3) of the chaser (LVLH) at times t."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        r_s = np.asarray(self.r_s, dtype=float).reshape(3)
        if not self._scaled():
            zero = np.zeros((tt.size, 3))
            return np.repeat(r_s[None, :], tt.size, axis=0), zero, zero.copy()
        o = self.orbit
        th_s = float(o.theta(self.t_s))
        C = float(o.rho(th_s)) * r_s
        th = np.asarray(o.theta(tt), dtype=float).reshape(-1)
        rho = 1.0 + o.e * np.cos(th)
        r = C[None, :] / rho[:, None]
        v = (o.k2 * o.e * np.sin(th))[:, None] * C[None, :]
        a = (o.k2**2 * o.e * np.cos(th) * rho**2)[:, None] * C[None, :]
        return r, v, a


# --------------------------------------------------------------------------------------------
# The LPM driven by an arm set-point (berthing, unberthing)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SetPoint:
    """Commanded ee displacement relative to the chaser, S(t) (body axes, m), since first contact.

    A sequence of rest-to-rest quintic moves; S is constant between and after them. With S the
    arm force of eq. (1) becomes  F_R = -k (q1 - q3 + S) - c (u1 - u3 + S'),  i.e. the brief's
    F = -k (q1 - q3 - d) - c (u1 - u3 - d') with d = -S.
    """

    moves: tuple[Quintic, ...] = field(default_factory=tuple)

    def __call__(self, t: float) -> tuple[Array, Array, Array]:
        s = np.zeros(3)
        v = np.zeros(3)
        a = np.zeros(3)
        for m in self.moves:
            if t < m.t0:
                break
            s, v, a = m.at(t)
        return s, v, a

    def knots(self) -> list[float]:
        return sorted({k for m in self.moves for k in (m.t0, m.t1)})

    def extended(self, move: Quintic) -> SetPoint:
        return SetPoint((*self.moves, move))


def _shift(y: Array, s: Array, v: Array, sign: float) -> Array:
    """Shifted state: q2, q3 -= S and u2, u3 -= S' (sign = -1); sign = +1 undoes it."""
    out = np.array(y[:18], dtype=np.float64)
    out[3:6] += sign * s
    out[6:9] += sign * s
    out[12:15] += sign * v
    out[15:18] += sign * v
    return out


@dataclass
class ForcedRun:
    y: Array  # (n, 18) LPM states (original coordinates) at the output times
    switches: list[tuple[float, str, str]]  # (t, mode before, mode after)
    stats: dict[str, int]


def integrate_forced(
    p: Array,
    y0: ArrayLike,
    t_out: ArrayLike,
    n_total: float,
    setpoint: SetPoint,
    rtol: float = 1e-8,
    atol: float = 1e-12,
    method: str = "LSODA",
) -> ForcedRun:
    """The paper's LPM with the held normal force ``n_total`` and the arm set-point S(t).

    Model: eq. (7) of the paper with the arm force F_R = -k (q1 - q3 + S) - c (u1 - u3 + S') and
    the Karnopp stick-slip friction of docs/models.md. It is integrated exactly by a change of
    variables that lets the core's own compiled functions do all the work: with
    q2' = q2 - S, q3' = q3 - S (and u' likewise), the arm force is the core's eq. (1) on the
    shifted state, the ee-target relative motion (which drives friction and the mode logic) is
    unchanged, and the only new term is -S'' added to the target's and ee's accelerations. So
    :func:`berthcli.models.paper.rhs`, ``jacobian``, ``switch_values`` and ``next_mode`` (including
    the stick reset, which conserves m2 u2 + m3 u3) apply unchanged, and total momentum
    m1 u1 + m2 u2 + m3 u3 is conserved: the set-point is an internal actuator.

    The set-point rate that shifts the velocities back is integrated alongside as three more
    states w' = S'' (w = S' up to the integration error), so that the momentum, a linear
    invariant of the augmented system, is kept by the linear multistep method to rounding
    instead of to the tolerance of its quadrature of S''.

    Each friction mode is integrated smoothly by scipy (``LSODA`` by default: the arm's x
    damper on the 14 kg end-effector, c_RX/m3 = 7e3 1/s for Table 4, is stiff, the rest is not)
    through the same mode-by-mode driver as ``berth simulate``
    (:func:`berthcli.integrate.scipy_adapter.integrate_modes`), restarting at each switch and at
    every knot of the set-point (where S''' jumps).
    ``y0`` is stored unchanged as the first output (a stick reset at the start, if any, is
    applied just after it). Returns the states on ``t_out`` and the mode switches.
    """
    import scipy.integrate

    from berthcli.integrate.scipy_adapter import integrate_modes
    from berthcli.models.params import MODE_NAMES

    t_out = np.asarray(t_out, dtype=float)
    out = np.empty((t_out.size, 18))
    out[0] = np.asarray(y0, dtype=float)
    s, v, _ = setpoint(float(t_out[0]))
    system = _ForcedModes(p, n_total, setpoint)
    solver_class = getattr(scipy.integrate, method)
    run = integrate_modes(solver_class, system, np.append(_shift(out[0], s, v, -1.0), v), t_out,
                          rtol=rtol, atol=atol, jacobian=True, restarts=setpoint.knots(),
                          name=f"berthing {method}")
    for i in range(1, t_out.size):
        s = setpoint(float(t_out[i]))[0]
        out[i] = _shift(run.y[i], s, run.y[i, 18:21], +1.0)
    switches = [(t, MODE_NAMES[a], MODE_NAMES[b]) for t, a, b in run.switches]
    return ForcedRun(out, switches, run.stats)


class _ForcedModes:
    """The shifted, augmented system of :func:`integrate_forced` (21 states: the 18 of eq. (7)
    in shifted coordinates, then w = S'), for the mode-by-mode driver."""

    breaks = np.empty(0)  # N is held constant

    def __init__(self, p: Array, n_total: float, setpoint: SetPoint):
        self.p = p
        self.n_total = n_total
        self.setpoint = setpoint

    def initial_mode(self, t, y) -> int:
        from berthcli.models.paper import initial_mode

        return int(initial_mode(y, self.p, self.n_total))  # reads and resets y[0:18] only

    def rhs(self, t, y, mode) -> Array:
        from berthcli.models.paper import rhs

        dy = np.empty(18)  # contiguous buffers: the signatures the core compiled
        rhs(np.ascontiguousarray(y[:18]), self.p, mode, self.n_total, dy)
        acc = self.setpoint(t)[2]
        dy[12:15] -= acc
        dy[15:18] -= acc
        return np.concatenate([dy, acc])

    def jac(self, t, y, mode) -> Array:
        from berthcli.models.paper import jacobian

        j18 = np.empty((18, 18))
        jacobian(np.ascontiguousarray(y[:18]), self.p, mode, self.n_total, j18)
        j = np.zeros((21, 21))
        j[:18, :18] = j18
        return j

    def anchor(self, t, y):
        from berthcli.models.paper import relative_velocity

        return relative_velocity(y)

    def switch(self, t, y, mode, v0):
        from berthcli.models.paper import switch_values

        return switch_values(mode, y, self.p, self.n_total, *v0)

    def next_mode(self, t, y, mode, v0) -> int:
        from berthcli.models.paper import next_mode

        return int(next_mode(mode, y, self.p, self.n_total, *v0))

    def probes(self, mode: int) -> bool:
        from berthcli.models.params import STICK

        return mode == STICK

    def stiffest(self) -> str:
        from berthcli.models.paper import stiffest_rate

        name, rate = stiffest_rate(self.p)
        return f"{name} = {rate:.3g} 1/s"


# --------------------------------------------------------------------------------------------
# Linearised orbital relative acceleration (what the contact-side phases neglect)
# --------------------------------------------------------------------------------------------
def relative_acceleration(model: str, orbit: Orbit, t: ArrayLike,
                          states: ArrayLike) -> Array:
    """Relative acceleration (n, 3), LVLH, of linearised relative motion at states (n, 6) (LVLH).

    Hill axes (x radial, y along-track, z normal), theta' = w, theta'' = w', m = mu/r^3 of the
    target orbit (Tschauner-Hempel, the equations the YA matrix solves)::

        x'' = 2 w y' + w' y + w^2 x + 2 m x
        y'' = -2 w x' - w' x + w^2 y - m y
        z'' = -m z

    ``hcw``: w = n, w' = 0, m = n^2 (x'' = 3 n^2 x + 2 n y', y'' = -2 n x', z'' = -n^2 z).
    """
    ts = np.atleast_1d(np.asarray(t, dtype=float))
    x = lvlh_to_hill(np.atleast_2d(np.asarray(states, dtype=float)))
    if model == "hcw":
        w = np.full(ts.shape, orbit.n)
        wd = np.zeros(ts.shape)
        m = np.full(ts.shape, orbit.n**2)
    else:
        th = np.asarray(orbit.theta(ts), dtype=float).reshape(ts.shape)
        r = orbit.radius_at(th)
        w = orbit.h / r**2
        rdot = orbit.mu / orbit.h * orbit.e * np.sin(th)
        wd = -2.0 * orbit.h * rdot / r**3
        m = orbit.mu / r**3
    a = np.empty((x.shape[0], 3))
    a[:, 0] = 2 * w * x[:, 4] + wd * x[:, 1] + w**2 * x[:, 0] + 2 * m * x[:, 0]
    a[:, 1] = -2 * w * x[:, 3] - wd * x[:, 0] + w**2 * x[:, 1] - m * x[:, 1]
    a[:, 2] = -m * x[:, 2]
    return a @ HILL_TO_LVLH.T
