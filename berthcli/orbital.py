"""Relative orbital motion for the approach phase of the mission timeline (paper Section 1).

Pure numerics, no I/O. SI units throughout (m, s, m/s, rad, m^3/s^2).

Models
------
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

Frames (both centred on the target, rotating with its orbit; positions *and* velocities are
time derivatives in the rotating frame)
-------------------------------------------------------------------------------------------------
``hill``
    x radial, outwards (R); y along-track, in the direction of motion; z along the orbit normal
    (angular momentum, H). Right-handed. The classical CW frame.
``lvlh``
    ESA / Fehse LVLH, the frame of the Yamanaka-Ankersen paper: x = V-bar (along-track,
    direction of motion), y = -H (opposite to the orbital angular momentum), z = R-bar (radial,
    *towards the centre* of the body). Right-handed.

The two share an origin and an angular velocity, so a constant rotation maps positions and
velocities alike: x_lvlh = y_hill, y_lvlh = -z_hill, z_lvlh = -x_hill.

Time
----
:class:`Orbit` fixes the target's true anomaly ``theta0`` at t = 0; every time argument below is
absolute time on that clock (seconds), so a state can be propagated from any t0 to any t.

Guidance
--------
:func:`plan_approach` brings the chaser from a hold point (~100 m) into the capture zone with a
closed-loop sequence of two-impulse transfers between V-bar hold points (see its docstring), and
:func:`step` / :func:`propagate_impulsive` propagate with impulses for the mission module.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from berthcli.errors import BerthError, ComputationError

Array = NDArray[np.float64]

# --------------------------------------------------------------------------------------------
# Central bodies
# --------------------------------------------------------------------------------------------
MU_EARTH = 3.986004418e14  # m^3/s^2, IERS 2010 / WGS-84 GM
R_EARTH = 6.3781366e6  # m, IERS 2010 equatorial radius
MU_MOON = 4.9028000661e12  # m^3/s^2, JPL DE430 GM of the Moon
R_MOON = 1.7374e6  # m, IAU mean radius

MODELS = ("hcw", "ya", "two-body")
FRAMES = ("hill", "lvlh")

HCW_MAX_ECCENTRICITY = 0.01
"""Above this eccentricity :func:`propagate` warns that HCW is the wrong model: its error grows
at first order in e (a few metres per orbit on a 100 m state at e = 0.1, see the tests)."""


@dataclass(frozen=True)
class Body:
    """A central body: gravitational parameter ``mu`` (m^3/s^2) and reference radius (m)."""

    name: str
    mu: float
    radius: float

    def with_mu(self, mu: float | None = None, radius: float | None = None) -> Body:
        """The same body with ``mu`` and/or ``radius`` overridden (e.g. from a mission config)."""
        return replace(
            self,
            mu=self.mu if mu is None else float(mu),
            radius=self.radius if radius is None else float(radius),
        )


EARTH = Body("earth", MU_EARTH, R_EARTH)
MOON = Body("moon", MU_MOON, R_MOON)
BODIES: dict[str, Body] = {"earth": EARTH, "moon": MOON}


def get_body(name: str, mu: float | None = None, radius: float | None = None) -> Body:
    """The named central body (``earth`` or ``moon``), with optional overrides of mu / radius."""
    try:
        base = BODIES[name.lower()]
    except KeyError:
        raise BerthError(
            f"unknown central body {name!r}; choose one of {', '.join(BODIES)}"
        ) from None
    body = base.with_mu(mu, radius)
    if not (math.isfinite(body.mu) and body.mu > 0):
        raise BerthError(f"{body.name}: mu must be a positive number, got {body.mu!r}")
    if not (math.isfinite(body.radius) and body.radius >= 0):
        raise BerthError(f"{body.name}: radius must be a non-negative number, got {body.radius!r}")
    return body


# --------------------------------------------------------------------------------------------
# Target orbit and Kepler's equation
# --------------------------------------------------------------------------------------------
MAX_SEMI_MAJOR_AXIS = 1e9  # m: beyond the Earth's sphere of influence (9.2e8 m)


@dataclass(frozen=True)
class Orbit:
    """The target's Keplerian orbit: semi-major axis ``a`` (m), eccentricity ``e`` (0 <= e < 1),
    true anomaly ``theta0`` (rad) at t = 0, around ``body``.

    Raises :class:`BerthError` when e is outside [0, 1) or the periapsis a(1 - e) lies inside the
    body (which also refuses a <= radius).
    """

    a: float
    e: float = 0.0
    theta0: float = 0.0
    body: Body = EARTH

    def __post_init__(self) -> None:
        for name in ("a", "e", "theta0"):
            if not math.isfinite(getattr(self, name)):
                raise BerthError(f"orbit: {name} must be finite, got {getattr(self, name)!r}")
        if not 0.0 <= self.e < 1.0:
            raise BerthError(f"orbit: eccentricity must satisfy 0 <= e < 1, got {self.e:g}")
        if not 0 < self.a <= MAX_SEMI_MAJOR_AXIS:
            raise BerthError(f"orbit: semi-major axis must be > 0 and <= {MAX_SEMI_MAJOR_AXIS:g} m,"
                             f" got {self.a:g} m")
        if self.a * (1.0 - self.e) <= self.body.radius:
            raise BerthError(
                f"orbit: periapsis a(1-e) = {self.a * (1 - self.e) / 1e3:g} km is not above the "
                f"{self.body.name}'s radius {self.body.radius / 1e3:g} km"
            )

    @property
    def mu(self) -> float:
        return self.body.mu

    @property
    def n(self) -> float:
        """Mean motion sqrt(mu/a^3), rad/s (the HCW n)."""
        return math.sqrt(self.body.mu / self.a**3)

    @property
    def period(self) -> float:
        """Orbital period 2 pi / n, s."""
        return 2.0 * math.pi / self.n

    @property
    def p(self) -> float:
        """Semi-latus rectum a (1 - e^2), m."""
        return self.a * (1.0 - self.e**2)

    @property
    def h(self) -> float:
        """Specific angular momentum sqrt(mu p), m^2/s."""
        return math.sqrt(self.body.mu * self.p)

    @property
    def k2(self) -> float:
        """YA k^2 = h / p^2 = sqrt(mu / p^3) (1/s), so that d theta/dt = k^2 rho^2."""
        return self.h / self.p**2

    def rho(self, theta: ArrayLike) -> Array:
        """rho = 1 + e cos(theta) = p / r (YA eq. for the scaled coordinates)."""
        return 1.0 + self.e * np.cos(theta)

    def radius_at(self, theta: ArrayLike) -> Array:
        """Orbit radius r = p / (1 + e cos theta), m."""
        return self.p / self.rho(theta)

    def theta(self, t: ArrayLike) -> Array:
        """True anomaly at time t (continuous, not wrapped), from Kepler's equation."""
        return true_anomaly(self, t)


def solve_kepler(mean_anomaly: ArrayLike, e: float, tol: float = 1e-14) -> Array:
    """Eccentric anomaly E with E - e sin E = M (Kepler's equation), by Newton's method.

    M is reduced to [-pi, pi] first; the returned E is in the same branch as M (E and M share
    the whole-revolution count), so E(t) is continuous and increasing. Starting guess
    E = M + e sin M (E = +-pi for e >= 0.8); Newton then converges for all 0 <= e < 1.
    """
    m = np.asarray(mean_anomaly, dtype=float)
    revs = np.round(m / (2.0 * np.pi))
    mw = m - 2.0 * np.pi * revs  # in [-pi, pi]
    # E = M + e sin M is a good start for moderate e; for high e start from pi (Vallado alg. 2)
    ecc = mw + e * np.sin(mw) if e < 0.8 else np.where(mw >= 0, np.pi, -np.pi) + 0.0 * mw
    for _ in range(60):
        step = (ecc - e * np.sin(ecc) - mw) / (1.0 - e * np.cos(ecc))
        ecc = ecc - step
        if np.all(np.abs(step) <= tol):
            break
    return ecc + 2.0 * np.pi * revs


def anomaly_true_to_mean(theta: ArrayLike, e: float) -> Array:
    """Mean anomaly M from true anomaly theta (same whole-revolution count)."""
    th = np.asarray(theta, dtype=float)
    revs = np.round(th / (2.0 * np.pi))
    tw = th - 2.0 * np.pi * revs
    ecc = 2.0 * np.arctan2(math.sqrt(1.0 - e) * np.sin(tw / 2), math.sqrt(1.0 + e) * np.cos(tw / 2))
    return ecc - e * np.sin(ecc) + 2.0 * np.pi * revs


def anomaly_eccentric_to_true(ecc: ArrayLike, e: float) -> Array:
    """True anomaly theta from eccentric anomaly E: tan(theta/2) = sqrt((1+e)/(1-e)) tan(E/2)."""
    E = np.asarray(ecc, dtype=float)
    revs = np.round(E / (2.0 * np.pi))
    ew = E - 2.0 * np.pi * revs
    th = 2.0 * np.arctan2(math.sqrt(1.0 + e) * np.sin(ew / 2), math.sqrt(1.0 - e) * np.cos(ew / 2))
    return th + 2.0 * np.pi * revs


def true_anomaly(orbit: Orbit, t: ArrayLike) -> Array:
    """The target's true anomaly at time t: M(t) = M(theta0) + n t, Kepler (Newton), then theta."""
    m = anomaly_true_to_mean(orbit.theta0, orbit.e) + orbit.n * np.asarray(t, dtype=float)
    return anomaly_eccentric_to_true(solve_kepler(m, orbit.e), orbit.e)


# --------------------------------------------------------------------------------------------
# Frames
# --------------------------------------------------------------------------------------------
HILL_TO_LVLH = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]])
"""Rotation taking Hill components to LVLH components: x_l = y_h, y_l = -z_h, z_l = -x_h."""

_T6 = np.kron(np.eye(2), HILL_TO_LVLH)  # the same rotation on [r, v]


def _check_frame(frame: str) -> str:
    if frame not in FRAMES:
        raise BerthError(f"unknown frame {frame!r}; choose one of {', '.join(FRAMES)}")
    return frame


def hill_to_lvlh(state: ArrayLike) -> Array:
    """Hill [x, y, z, vx, vy, vz] (R, along-track, H) -> LVLH (V-bar, -H, R-bar); shape (..., 6).

    The frames rotate together, so velocities use the same constant rotation as positions.
    """
    return np.asarray(state, dtype=float) @ _T6.T


def lvlh_to_hill(state: ArrayLike) -> Array:
    """LVLH [x, y, z, vx, vy, vz] (V-bar, -H, R-bar) -> Hill (R, along-track, H); shape (..., 6)."""
    return np.asarray(state, dtype=float) @ _T6


def convert_frame(state: ArrayLike, from_frame: str, to_frame: str) -> Array:
    """A relative state (..., 6) from one frame (``hill`` | ``lvlh``) into the other."""
    _check_frame(from_frame)
    _check_frame(to_frame)
    s = np.asarray(state, dtype=float)
    if from_frame == to_frame:
        return s.copy()
    return hill_to_lvlh(s) if to_frame == "lvlh" else lvlh_to_hill(s)


def _stm_to_frame(phi_native: Array, native: str, frame: str) -> Array:
    """Re-express a 6x6 STM from its native frame in ``frame`` (T Phi T^-1, T orthogonal)."""
    if native == frame:
        return phi_native
    t = _T6 if frame == "lvlh" else _T6.T  # native -> frame
    return t @ phi_native @ t.T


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


def _check_model(model: str) -> str:
    if model not in MODELS:
        raise BerthError(f"unknown model {model!r}; choose one of {', '.join(MODELS)}")
    return model


def _warn_hcw(model: str, orbit: Orbit, stacklevel: int = 3) -> None:
    if model == "hcw" and orbit.e > HCW_MAX_ECCENTRICITY:
        warnings.warn(hcw_eccentricity_message(orbit.e), EccentricityWarning,
                      stacklevel=stacklevel)


def _linear_stm(model: str, orbit: Orbit, t: float, t0: float, frame: str) -> Array:
    if model == "hcw":
        return _stm_to_frame(hcw_stm(orbit.n, t - t0), "hill", frame)
    return _stm_to_frame(ya_stm(orbit, t, t0), "lvlh", frame)


def stm(model: str, orbit: Orbit, t: float, t0: float = 0.0, frame: str = "lvlh") -> Array:
    """6x6 STM of a linear model (``hcw`` | ``ya``) from t0 to t, expressed in ``frame``.

    HCW uses the mean motion n = sqrt(mu/a^3); warns (:class:`EccentricityWarning`) for e > 0.01.
    """
    _check_model(model)
    _check_frame(frame)
    if model == "two-body":
        raise BerthError("model 'two-body' is nonlinear and has no state transition matrix")
    _warn_hcw(model, orbit)
    return _linear_stm(model, orbit, float(t), float(t0), frame)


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
    _check_model(model)
    _check_frame(frame)
    x0 = _state6(state0)
    ts = np.atleast_1d(np.asarray(times, dtype=float))
    if model == "two-body":
        return propagate_two_body(orbit, x0, ts, t0=t0, frame=frame)
    _warn_hcw(model, orbit)
    return np.array([_linear_stm(model, orbit, float(t), float(t0), frame) @ x0 for t in ts])


def _state6(state: ArrayLike) -> Array:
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
    s = convert_frame(_state6(state), frame, "hill")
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

    x0 = _state6(state0)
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
    _check_model(model)
    _check_frame(frame)
    if model == "two-body":
        return lambda x, t_from, ts: propagate_two_body(orbit, x, ts, t0=t_from, frame=frame)

    def linear(x: Array, t_from: float, ts: Array) -> Array:
        return np.array([_linear_stm(model, orbit, float(t), t_from, frame) @ x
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
    x = _state6(state).copy()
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
    x, t = _state6(state0).copy(), float(t0)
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
    x = _state6(state)
    phi = _linear_stm(model, orbit, float(t_arrive), float(t), frame)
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
    _check_frame(frame)
    if model not in ("hcw", "ya"):
        raise BerthError(f"guidance model must be 'hcw' or 'ya', got {model!r}")
    _warn_hcw(model, orbit)
    wps = np.asarray(waypoints, dtype=float)
    if wps.ndim != 2 or wps.shape[1] != 3 or wps.shape[0] == 0 or not np.all(np.isfinite(wps)):
        raise BerthError("waypoints: expected a non-empty list of finite (x, y, z) positions")
    n_legs = wps.shape[0]
    legs = _per_leg(leg_times, n_legs, orbit.period / 8.0, "leg_times", positive=True)
    holds = _per_leg(hold_times, n_legs, 0.0, "hold_times", positive=False)
    if corrections < 0:
        raise BerthError(f"corrections must be >= 0, got {corrections}")
    if not sample_dt > 0:
        raise BerthError(f"sample_dt must be > 0, got {sample_dt}")
    prop = make_propagator(truth, orbit, frame) if isinstance(truth, str) else truth
    act = actuator or (lambda dv: dv)
    nav = navigation or (lambda x, _t: x)

    x = _state6(state0).copy()
    t = float(t0)
    ts: list[float] = [t]
    xs: list[Array] = [x.copy()]
    burns: list[Burn] = []
    arrivals: list[tuple[float, Array]] = []

    def coast(to: float) -> None:
        nonlocal x, t
        if to <= t:
            return
        grid = np.arange(t + sample_dt, to, sample_dt)
        grid = np.append(grid[grid < to - 1e-9 * sample_dt], to)
        states = prop(x, t, grid)
        ts.extend(grid.tolist())
        xs.extend(states)
        x, t = states[-1].copy(), float(to)

    def burn(dv: Array, waypoint: int, kind: str) -> None:
        nonlocal x
        executed = np.asarray(act(np.asarray(dv, dtype=float)), dtype=float).reshape(3)
        x = x.copy()
        x[3:] += executed
        burns.append(Burn(t, np.asarray(dv, dtype=float), executed, waypoint, kind))
        xs[-1] = x.copy()  # the sample at this time is the post-burn state

    speed = miss = math.nan
    for i in range(n_legs):
        t_dep = t
        t_arr = t_dep + legs[i]
        for j in range(corrections + 1):
            coast(t_dep + j * legs[i] / (corrections + 1))
            measured = nav(x.copy(), t)
            burn(transfer_dv(model, orbit, measured, t, wps[i], t_arr, frame), i,
                 "transfer" if j == 0 else "correction")
        coast(t_arr)
        arrivals.append((t, x.copy()))
        measured = nav(x.copy(), t)
        burn(hold_velocity(model, orbit, t, measured[:3], frame) - measured[3:], i, "arrival")
        if i == n_legs - 1:
            miss = float(np.linalg.norm(x[:3] - wps[i]))
            speed = float(np.linalg.norm(x[3:]))
        else:
            coast(t + holds[i])
    if holds[-1] > 0:
        coast(t + holds[-1])
    total = float(sum(np.linalg.norm(b.dv_executed) for b in burns))
    return Approach(
        t=np.asarray(ts), states=np.asarray(xs), burns=tuple(burns), arrivals=tuple(arrivals),
        frame=frame, miss=miss, speed=speed,
        captured=bool(miss <= capture_radius and speed < capture_speed), total_dv=total,
        capture_radius=capture_radius, capture_speed=capture_speed, waypoints=wps,
    )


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
