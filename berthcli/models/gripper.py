"""A jaw of any layout (docs/models.md, "Jaws of any layout"): the data a user gives, and the
levers the free-running clamps (:mod:`berthcli.models.jaws`) use. Plain numpy, no numba.

Jaw j (sx, dx) at the grasp pose, every point in m from the end-effector's centre of mass (the
point ``[geometry] r3`` and ``a3`` are measured from), world axes: a point H on its hinge axis,
the unit axis a (a positive turn closes the jaw), the pad's centre P, the pad radius rho, its
centre of mass G, mass m, inertia I_c about G along a, hinge damping c_h. The bar face is normal
to x; e = +1 for sx (its pad closes along +x), -1 for dx. At a turn phi the pad's centre is
P(phi) = H + R(a, phi)(P - H), its contact point on the bar face C = P(phi) + e rho x, and a pad
force f at C has the moment a . ((C - H) x f) about the hinge (:func:`exact_closing`,
:func:`hinge_moment` keep these exact forms; the model uses their expansion):

- ``lever`` l = e (a x (P - H))_x: how far the contact point closes along x per radian; the
  model's jaw coordinate is the pad's closing s = l phi (to first order);
- ``curl`` = e (a_x (a . r) - r_x) / l^2, r = P - H: the closing's second-order term,
  h(s) = s + curl s^2 / 2 (a sphere pad whose centre sits rho behind the hinge's plane, as in the
  bundled gripper, rolls on the bar with curl = rho / l^2; a pad centre in that plane: 0);
- ``friction`` u = (a x (C - H))_{y,z} / l: the moment about the hinge of unit friction forces
  along y and z at the contact point, per unit s (for a hinge along z, -e r_x / l with r_x the
  contact point's offset from the hinge's plane: zero only when C lies in that plane);
- ``turn`` u' = (a x (a x r))_{y,z} / l^2: how u changes as the jaw turns, u(s) = u + u' s
  (the lever of a friction force grows as the pad swings across the bar's face; a hinge along z
  with the pad a lever l ahead: u' = -1 / l along y);
- ``gamma`` = a x (G - H) / l: the jaw's centre of mass's velocity relative to the gripper per
  unit pad rate s'.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

Vec3 = tuple[float, float, float]
E_X = np.array([1.0, 0.0, 0.0])


def _t(v: np.ndarray) -> Vec3:
    return tuple(float(x) for x in v)  # type: ignore[return-value]


def rotation(axis: np.ndarray, phi: float) -> np.ndarray:
    """R(a, phi), Rodrigues' formula (a a unit vector)."""
    a = np.asarray(axis, dtype=np.float64)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(phi) * k + (1.0 - np.cos(phi)) * (k @ k)


@dataclass(frozen=True)
class Jaw:
    """One jaw of the free-running clamps: a body hinged on the end-effector, its pad closing
    along ``closing`` x (+1 sx, -1 dx). Points in m from the end-effector's centre of mass at the
    grasp pose, world axes."""

    closing: float  # +1 or -1: the direction along x its pad closes
    hinge: Vec3  # a point on the hinge axis
    axis: Vec3  # the hinge axis (a positive turn about it closes the jaw)
    pad: Vec3  # the pad's centre
    pad_radius: float  # m, the sphere pad's radius (0: a point pad)
    com: Vec3  # its centre of mass
    mass: float  # kg
    inertia: float  # kg m^2, about its centre of mass along the hinge axis
    damping: float = 0.0  # N m s/rad, hinge damping

    @staticmethod
    def bundled(closing: float, lever: float, mass: float, com_distance: float, inertia: float,
                damping: float = 0.0, com: Vec3 = (0.0, 0.0, 0.0),
                pad_radius: float = 0.0) -> Jaw:
        """The bundled gripper's layout (berthing.xml) from the old ``[geometry.jaws]`` keys: a
        hinge along -e z, the lever along +y, the contact point in the hinge's plane (the pad's
        centre ``pad_radius`` behind it), the centre of mass ``com_distance`` along the lever."""
        g = np.asarray(com, dtype=np.float64)
        hinge = g - np.array([0.0, com_distance, 0.0])
        pad = hinge + np.array([-closing * pad_radius, lever, 0.0])
        return Jaw(closing, _t(hinge), (0.0, 0.0, -closing), _t(pad), pad_radius, _t(g), mass,
                   inertia, damping)

    @property
    def unit_axis(self) -> np.ndarray:
        a = np.asarray(self.axis, dtype=np.float64)
        return a / np.linalg.norm(a)

    @property
    def arm(self) -> np.ndarray:
        """r = P - H, the pad's centre from the hinge."""
        return np.subtract(self.pad, self.hinge)

    @property
    def contact(self) -> np.ndarray:
        """C = P + e rho x, the contact point on the bar face at the grasp pose."""
        return np.asarray(self.pad, dtype=np.float64) + self.closing * self.pad_radius * E_X

    @property
    def lever(self) -> float:
        """l = e (a x r)_x (m per rad): the contact point's closing along x per unit turn."""
        return float(self.closing * np.cross(self.unit_axis, self.arm)[0])

    @property
    def curl(self) -> float:
        """e (a_x (a . r) - r_x) / l^2 (1/m): the closing's second-order term in s = l phi."""
        a, r = self.unit_axis, self.arm
        return float(self.closing * (a[0] * (a @ r) - r[0])) / self.lever**2

    @property
    def friction(self) -> np.ndarray:
        """u = (a x (C - H))_{y,z} / l: the hinge moments of unit friction forces along y, z at
        the contact point, per unit pad closing s (and the contact point's tangential motion
        per unit s)."""
        return np.cross(self.unit_axis, self.contact - np.asarray(self.hinge))[1:] / self.lever

    @property
    def turn(self) -> np.ndarray:
        """u' = (a x (a x r))_{y,z} / l^2: the friction levers' change per unit s, u(s) = u + u' s
        (the derivative of :attr:`friction` at the turn phi = s / l)."""
        a = self.unit_axis
        return np.cross(a, np.cross(a, self.arm))[1:] / self.lever**2

    @property
    def gamma(self) -> np.ndarray:
        """a x (G - H) / l: the centre of mass's velocity relative to the gripper per unit s'."""
        return np.cross(self.unit_axis, np.subtract(self.com, self.hinge)) / self.lever

    @property
    def com_offset(self) -> float:
        """|a x (G - H)| (m): the centre of mass's distance from the hinge axis."""
        return float(np.linalg.norm(np.cross(self.unit_axis, np.subtract(self.com, self.hinge))))

    @property
    def hinge_inertia(self) -> float:
        """I_h = I_c + m |a x (G - H)|^2 (kg m^2), about the hinge axis."""
        return self.inertia + self.mass * self.com_offset**2

    @property
    def pad_mass(self) -> float:
        """The jaw's inertia about its hinge seen at the pad, I_h / l^2 (kg)."""
        return self.hinge_inertia / self.lever**2

    def mode_rate(self, k: float) -> float:
        """The pad mode's rate sqrt(k l^2 / I_h) (1/s) on a contact of stiffness ``k``."""
        return float(np.sqrt(k / self.pad_mass))

    def problem(self) -> str | None:
        """What the free-running clamps cannot represent about this jaw, in words (None: all
        is well)."""
        a = np.asarray(self.axis, dtype=np.float64)
        if not np.linalg.norm(a) > 0.0:
            return "its hinge axis is zero"
        reach = float(np.linalg.norm(self.arm)) + self.pad_radius
        if not reach > 0.0 or abs(self.lever) <= 1e-6 * reach:
            return ("turning it does not move its pad along x, the clamp normal (a hinge axis "
                    "along x, or the pad's centre on the hinge axis)")
        if self.lever < 0.0:
            return "a positive turn about its axis opens it: give the opposite axis"
        return None

    # -- the exact forms the model's expansion is held to (tests) -------------------------------
    def exact_closing(self, phi: float) -> float:
        """The contact point's closing along e x at a turn ``phi``: e (P(phi) - P)_x."""
        moved = rotation(self.unit_axis, phi) @ self.arm
        return float(self.closing * (moved - self.arm)[0])

    def hinge_moment(self, phi: float, force: np.ndarray) -> float:
        """a . ((C(phi) - H) x f): the moment about the hinge of a pad force ``f`` at the
        contact point, the jaw turned by ``phi``."""
        contact = rotation(self.unit_axis, phi) @ self.arm + self.closing * self.pad_radius * E_X
        return float(self.unit_axis @ np.cross(contact, np.asarray(force, dtype=np.float64)))


def bar_width(pair: tuple[Jaw, Jaw]) -> float:
    """The bar's width w between the two pads' contact points along x (sx, dx): the lever of
    the grasp's couple about y and z (docs/models.md, "Friction at the pads")."""
    return float(pair[1].contact[0] - pair[0].contact[0])
