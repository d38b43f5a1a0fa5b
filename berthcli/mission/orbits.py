"""The target's orbit, its central body and the rotating frames of the approach phase (paper
Section 1): pure numerics, no I/O, SI units (m, s, m/s, rad, m^3/s^2).

Frames
------
Both centred on the target and rotating with its orbit; positions *and* velocities are time
derivatives in the rotating frame.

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from berthcli.errors import BerthError

Array = NDArray[np.float64]

# --------------------------------------------------------------------------------------------
# Central bodies
# --------------------------------------------------------------------------------------------
MU_EARTH = 3.986004418e14  # m^3/s^2, IERS 2010 / WGS-84 GM
R_EARTH = 6.3781366e6  # m, IERS 2010 equatorial radius
MU_MOON = 4.9028000661e12  # m^3/s^2, JPL DE430 GM of the Moon
R_MOON = 1.7374e6  # m, IAU mean radius

FRAMES = ("hill", "lvlh")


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


def check_frame(frame: str) -> str:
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
    check_frame(from_frame)
    check_frame(to_frame)
    s = np.asarray(state, dtype=float)
    if from_frame == to_frame:
        return s.copy()
    return hill_to_lvlh(s) if to_frame == "lvlh" else lvlh_to_hill(s)


def stm_to_frame(phi_native: Array, native: str, frame: str) -> Array:
    """Re-express a 6x6 STM from its native frame in ``frame`` (T Phi T^-1, T orthogonal)."""
    if native == frame:
        return phi_native
    t = _T6 if frame == "lvlh" else _T6.T  # native -> frame
    return t @ phi_native @ t.T
