"""Closed-loop approach guidance for the mission timeline (paper Section 1). Pure numerics, no
I/O, SI units; frames as :mod:`berthcli.mission.orbits`.

:func:`plan_approach` brings the chaser from a hold point (~100 m) into the capture zone with a
closed-loop sequence of two-impulse transfers between V-bar hold points (see its docstring).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from berthcli.errors import BerthError
from berthcli.mission.orbits import Array, Orbit, check_frame, true_anomaly
from berthcli.mission.relative_motion import (
    Burn,
    Propagator,
    linear_stm,
    make_propagator,
    state6,
    warn_hcw,
)

# --------------------------------------------------------------------------------------------
# Closed-loop approach guidance
# --------------------------------------------------------------------------------------------
DEFAULT_HOLD_LVLH = (-100.0, 0.0, 0.0)
"""Default start: a V-bar hold point 100 m behind the target (LVLH x < 0)."""
DEFAULT_WAYPOINTS_LVLH = ((-50.0, 0.0, 0.0), (-20.0, 0.0, 0.0), (-8.0, 0.0, 0.0), (-3.0, 0.0, 0.0))
"""Default V-bar hold points (LVLH); the last, 3 m behind the target, is inside the paper's
arm-phase switch distance eps = 3.603 m."""
CAPTURE_RADIUS = 0.5  # m, around the final waypoint
CAPTURE_SPEED = 0.01  # m/s, relative speed after the final burn


def hold_velocity(model: str, orbit: Orbit, t: float, position: ArrayLike,
                  frame: str = "lvlh") -> Array:
    """Velocity that makes a V-bar point a natural hold point of the linear model at time t.

    HCW (circular): zero. YA: the scaled state r~ = rho r frozen (r~' = 0); on V-bar (y = z = 0)
    that is an exact solution of the Tschauner-Hempel equations (x~'' = 2 z~' = 0, z~'' = 0),
    along which the chaser breathes as x = x~ / rho(theta). From S^-1: v = k^2 e sin(theta) rho r,
    parallel to r, hence the same formula in either frame.
    """
    r = np.asarray(position, dtype=float).reshape(3)
    if model == "hcw" or orbit.e == 0.0:
        return np.zeros(3)
    th = float(true_anomaly(orbit, t))
    return orbit.k2 * orbit.e * math.sin(th) * float(orbit.rho(th)) * r


@dataclass(frozen=True)
class Approach:
    """Result of :func:`plan_approach` (all vectors in ``frame``).

    ``t``, ``states``: the true trajectory, strictly increasing times, states just after any
    burn at that time. ``burns``: every impulse. ``arrivals``: (t, true state before the arrival
    burn) at each waypoint. ``miss``: distance from the final waypoint at the final arrival (m);
    ``speed``: relative speed just after the final burn (m/s); ``captured``: both within the
    capture zone; ``total_dv``: sum of executed |dv| (m/s).
    """

    t: Array
    states: Array
    burns: tuple[Burn, ...]
    arrivals: tuple[tuple[float, Array], ...]
    frame: str
    miss: float
    speed: float
    captured: bool
    total_dv: float
    capture_radius: float = CAPTURE_RADIUS
    capture_speed: float = CAPTURE_SPEED
    waypoints: Array = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def t_end(self) -> float:
        return float(self.t[-1])

    @property
    def final_state(self) -> Array:
        return self.states[-1]


def transfer_dv(model: str, orbit: Orbit, state: ArrayLike, t: float, target: ArrayLike,
                t_arrive: float, frame: str = "lvlh") -> Array:
    """First impulse of the two-impulse transfer reaching position ``target`` at ``t_arrive``.

    With Phi(t_arrive, t) = [[Prr, Prv], [Pvr, Pvv]] of the linear model:
    r(t_arrive) = Prr r + Prv (v + dv) = target  =>  dv = Prv^-1 (target - Prr r) - v.
    Prv is singular at whole periods (and, in-plane, where 8 - 8 cos(nT) = 3 nT sin(nT) for
    HCW); keep transfer times well inside the first period.
    """
    x = state6(state)
    phi = linear_stm(model, orbit, float(t_arrive), float(t), frame)
    rhs = np.asarray(target, dtype=float).reshape(3) - phi[:3, :3] @ x[:3]
    try:
        v_needed = np.linalg.solve(phi[:3, 3:], rhs)
    except np.linalg.LinAlgError:
        raise BerthError(
            f"transfer time {t_arrive - t:g} s makes the two-impulse transfer singular"
        ) from None
    return v_needed - x[3:]


def plan_approach(
    model: str,
    orbit: Orbit,
    state0: ArrayLike,
    waypoints: ArrayLike = DEFAULT_WAYPOINTS_LVLH,
    *,
    t0: float = 0.0,
    leg_times: float | Sequence[float] | None = None,
    hold_times: float | Sequence[float] = 0.0,
    corrections: int = 3,
    frame: str = "lvlh",
    truth: str | Propagator = "two-body",
    actuator: Callable[[Array], Array] | None = None,
    navigation: Callable[[Array, float], Array] | None = None,
    sample_dt: float = 10.0,
    capture_radius: float = CAPTURE_RADIUS,
    capture_speed: float = CAPTURE_SPEED,
) -> Approach:
    """Closed-loop V-bar approach: two-impulse transfers between hold points, re-targeted.

    The law (a "CW/YA targeting with re-targeting" scheme, as on ATV-style V-bar approaches):

    1. The chaser starts at ``state0`` (e.g. holding 100 m behind the target on V-bar) at t0.
       Leg i flies to ``waypoints[i]`` in ``leg_times[i]`` seconds (default: period / 8 each).
    2. At the start of the leg and at ``corrections`` equally spaced instants inside it, the
       guidance takes the *measured* state (``navigation(true_state, t)``, default exact), and
       computes with the linear ``model`` (``hcw`` or ``ya``) the impulse that reaches the
       waypoint at the fixed arrival time (:func:`transfer_dv`). The first is the transfer burn,
       the others are corrections that remove what the linear model, the burn execution
       (``actuator(dv) -> executed dv``, default perfect) and navigation got wrong.
    3. At the arrival time the arrival burn sets the velocity to the hold velocity of the
       waypoint (:func:`hold_velocity`: zero for HCW; YA's scaled-state equilibrium, which keeps
       a V-bar point on V-bar on an elliptical orbit). The chaser then holds for
       ``hold_times[i]`` seconds (natural motion, no burns) before the next leg.
    4. After the last waypoint the approach has ended; it is *captured* when the true position is
       within ``capture_radius`` (default 0.5 m) of the last waypoint and the true relative
       speed after the final burn is below ``capture_speed`` (default 1 cm/s).

    The true motion between burns comes from ``truth``: ``two-body`` (default, the nonlinear
    reference, so the plan is tested against real dynamics), ``hcw``/``ya``, or any
    :data:`Propagator`. The trajectory is sampled every ``sample_dt`` seconds and at every burn.

    Returns an :class:`Approach`. Raises :class:`BerthError` on bad arguments.
    """
    wps = _check_plan(model, orbit, waypoints, frame, corrections, sample_dt)
    n_legs = wps.shape[0]
    legs = _per_leg(leg_times, n_legs, orbit.period / 8.0, "leg_times", positive=True)
    holds = _per_leg(hold_times, n_legs, 0.0, "hold_times", positive=False)
    prop = make_propagator(truth, orbit, frame) if isinstance(truth, str) else truth
    nav = navigation or (lambda x, _t: x)
    fl = _Flight(prop, actuator or (lambda dv: dv), sample_dt, state6(state0).copy(), float(t0))
    arrivals: list[tuple[float, Array]] = []
    speed = miss = math.nan
    for i in range(n_legs):
        t_dep = fl.t
        t_arr = t_dep + legs[i]
        for j in range(corrections + 1):
            fl.coast(t_dep + j * legs[i] / (corrections + 1))
            measured = nav(fl.x.copy(), fl.t)
            fl.burn(transfer_dv(model, orbit, measured, fl.t, wps[i], t_arr, frame), i,
                    "transfer" if j == 0 else "correction")
        fl.coast(t_arr)
        arrivals.append((fl.t, fl.x.copy()))
        measured = nav(fl.x.copy(), fl.t)
        fl.burn(hold_velocity(model, orbit, fl.t, measured[:3], frame) - measured[3:], i,
                "arrival")
        if i == n_legs - 1:
            miss = float(np.linalg.norm(fl.x[:3] - wps[i]))
            speed = float(np.linalg.norm(fl.x[3:]))
        else:
            fl.coast(fl.t + holds[i])
    if holds[-1] > 0:
        fl.coast(fl.t + holds[-1])
    total = float(sum(np.linalg.norm(b.dv_executed) for b in fl.burns))
    return Approach(
        t=np.asarray(fl.ts), states=np.asarray(fl.xs), burns=tuple(fl.burns),
        arrivals=tuple(arrivals), frame=frame, miss=miss, speed=speed,
        captured=bool(miss <= capture_radius and speed < capture_speed), total_dv=total,
        capture_radius=capture_radius, capture_speed=capture_speed, waypoints=wps,
    )


def _check_plan(model: str, orbit: Orbit, waypoints: ArrayLike, frame: str, corrections: int,
                sample_dt: float) -> Array:
    """The waypoints as an (n, 3) array, after refusing what :func:`plan_approach` cannot fly."""
    check_frame(frame)
    if model not in ("hcw", "ya"):
        raise BerthError(f"guidance model must be 'hcw' or 'ya', got {model!r}")
    warn_hcw(model, orbit, stacklevel=4)
    wps = np.asarray(waypoints, dtype=float)
    if wps.ndim != 2 or wps.shape[1] != 3 or wps.shape[0] == 0 or not np.all(np.isfinite(wps)):
        raise BerthError("waypoints: expected a non-empty list of finite (x, y, z) positions")
    if corrections < 0:
        raise BerthError(f"corrections must be >= 0, got {corrections}")
    if not sample_dt > 0:
        raise BerthError(f"sample_dt must be > 0, got {sample_dt}")
    return wps


@dataclass
class _Flight:
    """The chaser's true trajectory as the guidance flies it: coasts on the truth, sampled every
    ``sample_dt`` and at every burn, and executed burns (the sample at a burn is post-burn)."""

    prop: Propagator
    act: Callable[[Array], Array]
    sample_dt: float
    x: Array
    t: float
    ts: list[float] = field(default_factory=list)
    xs: list[Array] = field(default_factory=list)
    burns: list[Burn] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.ts.append(self.t)
        self.xs.append(self.x.copy())

    def coast(self, to: float) -> None:
        if to <= self.t:
            return
        grid = np.arange(self.t + self.sample_dt, to, self.sample_dt)
        grid = np.append(grid[grid < to - 1e-9 * self.sample_dt], to)
        states = self.prop(self.x, self.t, grid)
        self.ts.extend(grid.tolist())
        self.xs.extend(states)
        self.x, self.t = states[-1].copy(), float(to)

    def burn(self, dv: Array, waypoint: int, kind: str) -> None:
        executed = np.asarray(self.act(np.asarray(dv, dtype=float)), dtype=float).reshape(3)
        self.x = self.x.copy()
        self.x[3:] += executed
        self.burns.append(Burn(self.t, np.asarray(dv, dtype=float), executed, waypoint, kind))
        self.xs[-1] = self.x.copy()


def _per_leg(value, n: int, default: float, name: str, positive: bool) -> list[float]:
    if value is None:
        vals = [default] * n
    elif np.ndim(value) == 0:
        vals = [float(value)] * n
    else:
        vals = [float(v) for v in value]
        if len(vals) != n:
            raise BerthError(f"{name}: expected {n} values (one per waypoint), got {len(vals)}")
    for v in vals:
        if not math.isfinite(v) or (v <= 0 if positive else v < 0):
            raise BerthError(f"{name}: must be {'> 0' if positive else '>= 0'} s, got {v:g}")
    return vals
