"""Relative orbital motion of the chaser about the target (paper Section 1): the linear models
and their nonlinear reference, with and without impulses. Pure numerics, no I/O, SI units;
frames and the clock as :mod:`berthcli.mission.orbits`.

``hcw``
    Hill-Clohessy-Wiltshire closed-form solution for a *circular* target orbit of mean motion n
    (Clohessy & Wiltshire, J. Aerospace Sci. 27(9), 1960; Fehse, *Automated Rendezvous and
    Docking of Spacecraft*, CUP 2003, ch. 3). Used on an elliptical orbit it is wrong at
    first order in e; :func:`propagate` warns (:class:`EccentricityWarning`) for e > 0.01.
``ya``
    Yamanaka-Ankersen state transition matrix (Yamanaka & Ankersen, "New state transition matrix
    for relative motion on an arbitrary elliptical orbit", JGCD 25(1), 2002, pp. 60-66), the
    closed-form solution of the Tschauner-Hempel equations, for any 0 <= e < 1. At e = 0 it is
    identical to HCW.
``two-body``
    Nonlinear reference: both spacecraft integrated in the inertial frame under point-mass
    gravity (scipy ``solve_ivp``, DOP853), the relative state then expressed in the rotating
    frame of the target. Used by the tests to bound the linearisation error of the two models
    above (it is second order in range/radius) and available to users as ground truth.

:func:`step` and :func:`propagate_impulsive` propagate with impulses, for the guidance
(:mod:`berthcli.mission.guidance`) and the mission timeline.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from berthcli.errors import BerthError, ComputationError
from berthcli.mission.orbits import (
    Array,
    Orbit,
    check_frame,
    convert_frame,
    stm_to_frame,
    true_anomaly,
)

MODELS = ("hcw", "ya", "two-body")

HCW_MAX_ECCENTRICITY = 0.01
"""Above this eccentricity :func:`propagate` warns that HCW is the wrong model: its error grows
at first order in e (a few metres per orbit on a 100 m state at e = 0.1, see the tests)."""


# --------------------------------------------------------------------------------------------
# Hill-Clohessy-Wiltshire
# --------------------------------------------------------------------------------------------
def hcw_stm(n: float, dt: float) -> Array:
    """HCW state transition matrix Phi(dt) in the Hill frame, x(t0 + dt) = Phi x(t0).

    Solution of  x'' - 2n y' - 3n^2 x = 0,  y'' + 2n x' = 0,  z'' + n^2 z = 0  (Hill axes, circular
    target orbit of mean motion n; Clohessy & Wiltshire 1960, Fehse 2003 ch. 3 in LVLH axes,
    Vallado, *Fundamentals of Astrodynamics*, ch. 6 in these). With s = sin(n dt), c = cos(n dt)::

        x  = (4 - 3c) x0 + s/n vx0 + 2(1 - c)/n vy0
        y  = 6(s - n dt) x0 + y0 - 2(1 - c)/n vx0 + (4s - 3 n dt)/n vy0
        z  = c z0 + s/n vz0
        vx = 3n s x0 + c vx0 + 2s vy0
        vy = -6n(1 - c) x0 - 2s vx0 + (4c - 3) vy0
        vz = -n s z0 + c vz0

    The in-plane drift is -(6 n x0 + 3 vy0) per unit time in y, so vy0 = -2 n x0 is the
    drift-free (closed, periodic) condition.
    """
    nt = n * dt
    s, c = math.sin(nt), math.cos(nt)
    return np.array(
        [
            [4 - 3 * c, 0, 0, s / n, 2 * (1 - c) / n, 0],
            [6 * (s - nt), 1, 0, -2 * (1 - c) / n, (4 * s - 3 * nt) / n, 0],
            [0, 0, c, 0, 0, s / n],
            [3 * n * s, 0, 0, c, 2 * s, 0],
            [-6 * n * (1 - c), 0, 0, -2 * s, 4 * c - 3, 0],
            [0, 0, -n * s, 0, 0, c],
        ],
        dtype=float,
    )


# --------------------------------------------------------------------------------------------
# Yamanaka-Ankersen
# --------------------------------------------------------------------------------------------
# Scaled coordinates (Yamanaka & Ankersen 2002): with rho = 1 + e cos(theta), the true anomaly
# as the independent variable (' = d/dtheta) and  d theta/dt = k^2 rho^2,  k^2 = h/p^2,
#     r~ = rho r,     r~' = -e sin(theta) r + v / (k^2 rho)
# turn the linearised relative motion about an elliptical orbit (Tschauner-Hempel, LVLH axes)
# into   x~'' = 2 z~',   z~'' = 3 z~/rho - 2 x~',   y~'' = -y~.
_IN_PLANE = (0, 2, 3, 5)  # x~, z~, x~', z~'  in the 6-vector [x~, y~, z~, x~', y~', z~']
_OUT_OF_PLANE = (1, 4)  # y~, y~'


def ya_scale_matrix(orbit: Orbit, theta: float) -> Array:
    """S(theta): [r~, r~'] = S [r, v] (LVLH), r~ = rho r, r~' = -e sin(theta) r + v/(k^2 rho)."""
    e, rho, k2 = orbit.e, float(orbit.rho(theta)), orbit.k2
    i3 = np.eye(3)
    return np.block([[rho * i3, 0 * i3], [-e * math.sin(theta) * i3, i3 / (k2 * rho)]])


def ya_unscale_matrix(orbit: Orbit, theta: float) -> Array:
    """6x6 S(theta)^-1: r = r~/rho, v = k^2 (rho r~' + e sin(theta) r~)."""
    e, rho, k2 = orbit.e, float(orbit.rho(theta)), orbit.k2
    i3 = np.eye(3)
    return np.block([[i3 / rho, 0 * i3], [k2 * e * math.sin(theta) * i3, k2 * rho * i3]])


def to_ya_scaled(state_lvlh: ArrayLike, orbit: Orbit, theta: float) -> Array:
    """LVLH [r, v] -> YA scaled [r~, r~'] at true anomaly theta."""
    return ya_scale_matrix(orbit, theta) @ np.asarray(state_lvlh, dtype=float)


def from_ya_scaled(scaled: ArrayLike, orbit: Orbit, theta: float) -> Array:
    """YA scaled [r~, r~'] -> LVLH [r, v] at true anomaly theta."""
    return ya_unscale_matrix(orbit, theta) @ np.asarray(scaled, dtype=float)


def ya_fundamental(e: float, theta: float, J: float) -> Array:
    """In-plane fundamental matrix Phi(theta) of the Tschauner-Hempel equations (YA 2002).

    Columns are independent solutions for [x~, z~, x~', z~'] (LVLH, scaled), with
    s = rho sin(theta), c = rho cos(theta), s' = cos(theta) + e cos(2 theta),
    c' = -(sin(theta) + e sin(2 theta)) and J = k^2 (t - t0), the integral of d theta / rho^2.
    """
    rho = 1.0 + e * math.cos(theta)
    s, c = rho * math.sin(theta), rho * math.cos(theta)
    sp = math.cos(theta) + e * math.cos(2 * theta)
    cp = -(math.sin(theta) + e * math.sin(2 * theta))
    return np.array(
        [
            [1.0, -c * (1 + 1 / rho), s * (1 + 1 / rho), 3 * rho**2 * J],
            [0.0, s, c, 2 - 3 * e * s * J],
            [0.0, 2 * s, 2 * c - e, 3 * (1 - 2 * e * s * J)],
            [0.0, sp, cp, -3 * e * (sp * J + s / rho**2)],
        ]
    )


def ya_fundamental_inverse(e: float, theta: float) -> Array:
    """Closed-form inverse of :func:`ya_fundamental` at J = 0 (the initial point), as in YA 2002.

    Written out rather than inverted numerically: det = 1 - e^2 never vanishes for e < 1.
    """
    rho = 1.0 + e * math.cos(theta)
    s, c = rho * math.sin(theta), rho * math.cos(theta)
    return np.array(
        [
            [1 - e**2, 3 * e * s / rho * (1 + 1 / rho), -e * s * (1 + 1 / rho), 2 - e * c],
            [0.0, -3 * s / rho * (1 + e**2 / rho), s * (1 + 1 / rho), c - 2 * e],
            [0.0, -3 * (c / rho + e), c * (1 + 1 / rho) + e, -s],
            [0.0, 3 * rho + e**2 - 1, -(rho**2), e * s],
        ]
    ) / (1 - e**2)


def ya_scaled_stm(e: float, theta0: float, theta: float, J: float) -> Array:
    """6x6 transition of the scaled state [x~, y~, z~, x~', y~', z~'] from theta0 to theta.

    In-plane: Phi(theta, J) Phi^-1(theta0) (YA 2002); out-of-plane: the harmonic solution
    y~ = cos(dtheta) y~0 + sin(dtheta) y~0' of y~'' = -y~ (YA 2002, written in scaled form).
    """
    out = np.zeros((6, 6))
    ip = np.ix_(_IN_PLANE, _IN_PLANE)
    out[ip] = ya_fundamental(e, theta, J) @ ya_fundamental_inverse(e, theta0)
    d = theta - theta0
    cd, sd = math.cos(d), math.sin(d)
    out[np.ix_(_OUT_OF_PLANE, _OUT_OF_PLANE)] = [[cd, sd], [-sd, cd]]
    return out


def ya_stm(orbit: Orbit, t: float, t0: float = 0.0) -> Array:
    """Yamanaka-Ankersen STM in LVLH: [r, v](t) = Phi(t, t0) [r, v](t0), for any 0 <= e < 1.

    Phi = S(theta)^-1  Phi~(theta, theta0)  S(theta0), with theta(t) from Kepler's equation and
    J = k^2 (t - t0) (Yamanaka & Ankersen 2002).
    """
    th0, th = (float(v) for v in true_anomaly(orbit, [t0, t]))
    J = orbit.k2 * (t - t0)
    phi = ya_scaled_stm(orbit.e, th0, th, J)
    return ya_unscale_matrix(orbit, th) @ phi @ ya_scale_matrix(orbit, th0)


# --------------------------------------------------------------------------------------------
# One interface for the linear models
# --------------------------------------------------------------------------------------------
class EccentricityWarning(UserWarning):
    """HCW was chosen for an orbit whose eccentricity makes it inaccurate."""


def hcw_eccentricity_message(e: float) -> str:
    return (
        f"HCW assumes a circular target orbit but e = {e:g} > {HCW_MAX_ECCENTRICITY:g}: its "
        f"error grows at first order in e (use model 'ya')"
    )


def check_model(model: str) -> str:
    if model not in MODELS:
        raise BerthError(f"unknown model {model!r}; choose one of {', '.join(MODELS)}")
    return model


def warn_hcw(model: str, orbit: Orbit, stacklevel: int = 3) -> None:
    if model == "hcw" and orbit.e > HCW_MAX_ECCENTRICITY:
        warnings.warn(hcw_eccentricity_message(orbit.e), EccentricityWarning,
                      stacklevel=stacklevel)


def linear_stm(model: str, orbit: Orbit, t: float, t0: float, frame: str) -> Array:
    if model == "hcw":
        return stm_to_frame(hcw_stm(orbit.n, t - t0), "hill", frame)
    return stm_to_frame(ya_stm(orbit, t, t0), "lvlh", frame)


def stm(model: str, orbit: Orbit, t: float, t0: float = 0.0, frame: str = "lvlh") -> Array:
    """6x6 STM of a linear model (``hcw`` | ``ya``) from t0 to t, expressed in ``frame``.

    HCW uses the mean motion n = sqrt(mu/a^3); warns (:class:`EccentricityWarning`) for e > 0.01.
    """
    check_model(model)
    check_frame(frame)
    if model == "two-body":
        raise BerthError("model 'two-body' is nonlinear and has no state transition matrix")
    warn_hcw(model, orbit)
    return linear_stm(model, orbit, float(t), float(t0), frame)


def propagate(
    model: str,
    orbit: Orbit,
    state0: ArrayLike,
    times: ArrayLike,
    t0: float = 0.0,
    frame: str = "lvlh",
) -> Array:
    """Relative states (len(times), 6) at ``times`` from ``state0`` at t0, in ``frame``.

    ``model`` is ``hcw``, ``ya`` (closed form) or ``two-body`` (:func:`propagate_two_body`).
    Warns with :class:`EccentricityWarning` when HCW is used for e > 0.01.
    """
    check_model(model)
    check_frame(frame)
    x0 = state6(state0)
    ts = np.atleast_1d(np.asarray(times, dtype=float))
    if model == "two-body":
        return propagate_two_body(orbit, x0, ts, t0=t0, frame=frame)
    warn_hcw(model, orbit)
    return np.array([linear_stm(model, orbit, float(t), float(t0), frame) @ x0 for t in ts])


def state6(state: ArrayLike) -> Array:
    s = np.asarray(state, dtype=float).reshape(-1)
    if s.shape != (6,) or not np.all(np.isfinite(s)):
        raise BerthError(f"a relative state is 6 finite numbers x,y,z,vx,vy,vz; got {state!r}")
    return s


# --------------------------------------------------------------------------------------------
# Nonlinear two-body reference
# --------------------------------------------------------------------------------------------
def target_inertial(orbit: Orbit, t: ArrayLike) -> tuple[Array, Array]:
    """Target position and velocity (..., 3) at time t in the perifocal inertial frame.

    Periapsis along +X, orbit in the X-Y plane, angular momentum along +Z:
    r = r(theta) (cos theta, sin theta, 0), v = sqrt(mu/p) (-sin theta, e + cos theta, 0).
    """
    th = true_anomaly(orbit, t)
    r = orbit.radius_at(th)
    vc = math.sqrt(orbit.mu / orbit.p)
    z = np.zeros_like(th)
    pos = np.stack([r * np.cos(th), r * np.sin(th), z], axis=-1)
    vel = np.stack([-vc * np.sin(th), vc * (orbit.e + np.cos(th)), z], axis=-1)
    return pos, vel


def hill_basis(r: ArrayLike, v: ArrayLike) -> tuple[Array, Array]:
    """Rotation R (columns: R, along-track, H unit vectors in inertial components) and the
    frame's angular velocity omega (inertial components, = h/r^2 along H) for a target state."""
    r = np.asarray(r, dtype=float)
    v = np.asarray(v, dtype=float)
    hvec = np.cross(r, v)
    rn = np.linalg.norm(r)
    ur = r / rn
    uh = hvec / np.linalg.norm(hvec)
    ut = np.cross(uh, ur)
    return np.column_stack([ur, ut, uh]), hvec / rn**2


def relative_to_inertial(
    r_t: ArrayLike, v_t: ArrayLike, state: ArrayLike, frame: str = "lvlh"
) -> tuple[Array, Array]:
    """Chaser inertial position and velocity from the target's and a rotating-frame state.

    r_c = r_t + R rho,  v_c = v_t + R rho_dot + omega x (R rho)  (transport theorem).
    """
    s = convert_frame(state6(state), frame, "hill")
    R, omega = hill_basis(r_t, v_t)
    d = R @ s[:3]
    return np.asarray(r_t) + d, np.asarray(v_t) + R @ s[3:] + np.cross(omega, d)


def inertial_to_relative(
    r_t: ArrayLike, v_t: ArrayLike, r_c: ArrayLike, v_c: ArrayLike, frame: str = "lvlh"
) -> Array:
    """Rotating-frame relative state of the chaser (inverse of :func:`relative_to_inertial`)."""
    R, omega = hill_basis(r_t, v_t)
    d = np.asarray(r_c, dtype=float) - np.asarray(r_t, dtype=float)
    dv = np.asarray(v_c, dtype=float) - np.asarray(v_t, dtype=float) - np.cross(omega, d)
    return convert_frame(np.concatenate([R.T @ d, R.T @ dv]), "hill", frame)


def _two_body_rhs(mu: float):
    def rhs(_t, y):
        # target r, v and the chaser's inertial offset d, d_dot from it (Encke form: the two
        # inertial accelerations are differenced analytically so that metre-level offsets keep
        # full precision next to a 7000 km radius)
        r, d = y[0:3], y[6:9]
        rc = r + d
        a_t = -mu * r / np.dot(r, r) ** 1.5
        a_c = -mu * rc / np.dot(rc, rc) ** 1.5
        return np.concatenate([y[3:6], a_t, y[9:12], a_c - a_t])

    return rhs


#: The two-body reference integrates every orbit (DOP853 at rtol 1e-12: about 3 ms of wall per
#: orbit, measured), so its span is bounded as the solvers' work is: at most this many of the
#: target's periods from t0 (a LEO week is ~110; 1000 take a few seconds).
MAX_TWO_BODY_ORBITS = 1000


def two_body_span_problem(orbit: Orbit, span: float) -> str | None:
    """Why the two-body reference refuses to propagate ``span`` seconds from t0 (None: it
    does not)."""
    orbits = abs(span) / orbit.period
    if not orbits <= MAX_TWO_BODY_ORBITS:
        return (f"t = {span:g} s is {orbits:.3g} orbits of the target from t0 (period "
                f"{orbit.period:.6g} s); the two-body reference propagates at most "
                f"{MAX_TWO_BODY_ORBITS} orbits ({MAX_TWO_BODY_ORBITS * orbit.period:.6g} s)")
    return None


def propagate_two_body(
    orbit: Orbit,
    state0: ArrayLike,
    times: ArrayLike,
    t0: float = 0.0,
    frame: str = "lvlh",
    rtol: float = 1e-12,
    atol_m: float = 1e-9,
) -> Array:
    """Nonlinear reference: relative states (len(times), 6) in ``frame`` at ``times``.

    Both spacecraft move under point-mass gravity of ``orbit.body`` in the inertial frame: the
    target from its Keplerian state at t0, the chaser from that plus ``state0`` (transport
    theorem). The chaser is integrated as its inertial offset from the target (exact, the same
    two-body problem; see :func:`_two_body_rhs`). At every output time the offset is expressed
    in the rotating frame built from the *integrated* target state. scipy DOP853 with
    ``rtol`` and an absolute tolerance of ``atol_m`` metres on the offset, so the integration
    error (measured <= 7e-8 m on ~100 m over one orbit) is far below the linearisation errors
    it measures.
    Times may lie on either side of t0, at most :data:`MAX_TWO_BODY_ORBITS` periods from it.
    """
    from scipy.integrate import solve_ivp

    x0 = state6(state0)
    ts = np.atleast_1d(np.asarray(times, dtype=float))
    span = float((ts - t0)[np.argmax(np.abs(ts - t0))]) if ts.size else 0.0
    why = two_body_span_problem(orbit, span)
    if why is not None:
        raise BerthError(f"two-body: {why}")
    r_t, v_t = target_inertial(orbit, t0)
    r_c, v_c = relative_to_inertial(r_t, v_t, x0, frame)
    y0 = np.concatenate([r_t, v_t, r_c - r_t, v_c - v_t])
    atol = np.concatenate([
        np.full(3, atol_m * 1e3), np.full(3, atol_m * 1e3 * orbit.n),
        np.full(3, atol_m), np.full(3, atol_m * orbit.n),
    ])  # fmt: skip
    rhs = _two_body_rhs(orbit.mu)
    out = np.empty((ts.size, 6))
    for sign in (1.0, -1.0):
        idx = np.nonzero((ts - t0) * sign > 0)[0]
        if idx.size == 0:
            continue
        order = idx[np.argsort(sign * ts[idx])]
        t_end = ts[order[-1]]
        sol = solve_ivp(rhs, (t0, t_end), y0, method="DOP853", t_eval=ts[order],
                        rtol=rtol, atol=atol)
        if not sol.success:  # pragma: no cover - DOP853 on two-body does not fail
            raise ComputationError(f"two-body propagation failed: {sol.message}")
        for j, k in enumerate(order):
            y = sol.y[:, j]
            out[k] = inertial_to_relative(y[0:3], y[3:6], y[0:3] + y[6:9], y[3:6] + y[9:12],
                                          frame)
    for k in np.nonzero(ts == t0)[0]:
        out[k] = convert_frame(x0, frame, frame)
    return out


# --------------------------------------------------------------------------------------------
# Propagation with impulses (used by the guidance and the mission module)
# --------------------------------------------------------------------------------------------
Propagator = Callable[[Array, float, Array], Array]
"""(state at t_from, t_from, times) -> states (len(times), 6), all in one frame."""


def make_propagator(model: str, orbit: Orbit, frame: str = "lvlh") -> Propagator:
    """A :data:`Propagator` for ``model`` (``hcw`` | ``ya`` | ``two-body``) in ``frame``.

    Does not warn for HCW on an eccentric orbit (the caller decides; :func:`propagate` warns).
    """
    check_model(model)
    check_frame(frame)
    if model == "two-body":
        return lambda x, t_from, ts: propagate_two_body(orbit, x, ts, t0=t_from, frame=frame)

    def linear(x: Array, t_from: float, ts: Array) -> Array:
        return np.array([linear_stm(model, orbit, float(t), t_from, frame) @ x
                         for t in np.atleast_1d(ts)])

    return linear


def step(
    model: str,
    orbit: Orbit,
    state: ArrayLike,
    t: float,
    dt: float,
    dv: ArrayLike | None = None,
    frame: str = "lvlh",
) -> Array:
    """Apply the impulse ``dv`` (m/s, in ``frame``) at time t, then propagate by dt.

    The impulse changes the velocity instantaneously (impulsive-burn model); returns the state
    at t + dt. With model ``hcw`` on an eccentric orbit it warns like :func:`propagate`.
    """
    x = state6(state).copy()
    if dv is not None:
        x[3:] += np.asarray(dv, dtype=float).reshape(3)
    return propagate(model, orbit, x, [t + dt], t0=t, frame=frame)[0]


@dataclass(frozen=True)
class Burn:
    """An impulsive burn: time (s), commanded and executed velocity change (m/s, plan frame),
    the waypoint index it targets and its kind (``transfer``, ``correction`` or ``arrival``)."""

    t: float
    dv: Array
    dv_executed: Array
    waypoint: int
    kind: str


def propagate_impulsive(
    propagator: Propagator,
    state0: ArrayLike,
    t0: float,
    burns: Sequence[tuple[float, ArrayLike]] | Sequence[Burn],
    times: ArrayLike,
) -> Array:
    """States at ``times`` (sorted, >= t0) with impulses applied at their times.

    ``burns`` holds (t, dv) pairs or :class:`Burn` objects (their executed dv is applied). A
    sample time equal to a burn time gets the state *after* the burn. ``propagator`` comes from
    :func:`make_propagator`.
    """
    events = sorted(
        (((b.t, b.dv_executed) if isinstance(b, Burn) else (float(b[0]), b[1])) for b in burns),
        key=lambda event: event[0],
    )
    ts = np.asarray(times, dtype=float)
    if ts.size and (np.any(np.diff(ts) < 0) or ts[0] < t0):
        raise BerthError("propagate_impulsive: times must be sorted and >= t0")
    x, t = state6(state0).copy(), float(t0)
    out = np.empty((ts.size, 6))
    i = 0
    for tb, dv in [*events, (math.inf, None)]:
        j = i
        while j < ts.size and ts[j] < tb:
            j += 1
        if j > i:
            out[i:j] = propagator(x, t, ts[i:j])
            i = j
        if dv is None:
            break
        if tb > t:
            x = propagator(x, t, np.array([tb]))[0]
            t = tb
        x = x.copy()
        x[3:] += np.asarray(dv, dtype=float).reshape(3)
    return out
