"""Parameters and layouts of the paper's LPM (DESIGN §4), importable without numba."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

# Parameter vector layout (one row per parameter set in a batch).
M1, M2, M3, KX, KY, KZ, CX, CY, CZ, KSX, CSX, KDX, CDX, MUS, MUD, EPSV, XYZ = range(17)
N_PARAMS = 17

STICK, SLIP, BREAKAWAY = 0, 1, 2
MODE_NAMES = ("stick", "slip", "breakaway")

N_STATE = 18
BODIES = ("chaser", "target", "ee")
AXES = ("x", "y", "z")


@dataclass(frozen=True)
class LPMParams:
    """All physical parameters of eq. (7): masses, arm, contact and friction (DESIGN §4)."""

    m_chaser: float
    m_target: float
    m_ee: float
    k_arm: tuple[float, float, float]  # N/m, x y z, eq. (1)
    c_arm: tuple[float, float, float]  # N s/m
    k_sx: float  # N/m, eq. (2), left clamp
    c_sx: float  # N s/m
    k_dx: float  # right clamp
    c_dx: float
    mu_s: float = 0.5  # static friction, eq. (3)
    mu_d: float = 0.3  # dynamic friction, eq. (4)
    eps_v: float = 1e-5  # m/s, stick band
    slip_axes: str = "yz"  # "yz", or "xyz" as eq. (6) is printed

    def as_array(self) -> np.ndarray:
        """The parameter vector read by the compiled functions (layout: M1 ... XYZ)."""
        return np.array(
            [
                self.m_chaser, self.m_target, self.m_ee,
                *self.k_arm, *self.c_arm,
                self.k_sx, self.c_sx, self.k_dx, self.c_dx,
                self.mu_s, self.mu_d, self.eps_v,
                1.0 if self.slip_axes == "xyz" else 0.0,
            ],
            dtype=np.float64,
        )  # fmt: skip

    def with_arm(self, k: tuple[float, ...], c: tuple[float, ...]) -> LPMParams:
        return replace(self, k_arm=tuple(map(float, k)), c_arm=tuple(map(float, c)))


def arm_batch(base: LPMParams, arm: np.ndarray) -> np.ndarray:
    """Parameter matrix for a batch: ``arm`` rows are (kx, ky, kz, cx, cy, cz)."""
    arm = np.atleast_2d(np.asarray(arm, dtype=np.float64))
    batch = np.repeat(base.as_array()[None, :], arm.shape[0], axis=0)
    batch[:, KX : CZ + 1] = arm
    return batch


@dataclass(frozen=True)
class Jaw:
    """One jaw of the free-running clamps (:mod:`berthcli.models.jaws`): a body hinged on the
    end-effector, closing its pad along ``closing`` (+1: +x, -1: -x)."""

    closing: float  # +1 or -1: the direction along x its pad closes
    lever: float  # m, hinge axis to the pad's contact point
    mass: float  # kg
    com_distance: float  # m, its centre of mass from the hinge axis, along the lever
    inertia: float  # kg m^2, about its centre of mass along the hinge axis
    damping: float  # N m s/rad, hinge damping
    com: tuple[float, float, float]  # m, its centre of mass from the end-effector's
    axis: tuple[float, float, float]  # unit hinge axis

    @property
    def pad_mass(self) -> float:
        """The jaw's inertia about its hinge seen at the pad, (I_c + m d^2) / L^2 (kg)."""
        return (self.inertia + self.mass * self.com_distance**2) / self.lever**2


@dataclass(frozen=True)
class Geometry:
    """Inertias (kg m^2, diagonal) and offsets (m, world axes at t0) of DESIGN §14."""

    masses: tuple[float, float, float]  # chaser, target, ee
    inertia_chaser: tuple[float, float, float]
    inertia_target: tuple[float, float, float]
    inertia_ee: tuple[float, float, float]
    b1: tuple[float, float, float]  # chaser COM -> the arm's action point (the wrist, §14)
    a3: tuple[float, float, float]  # ee COM -> the arm's action point
    r3: tuple[float, float, float]  # ee COM -> contact point
    r2: tuple[float, float, float]  # target COM -> contact point
    source: str = ""
    jaws: tuple[Jaw, Jaw] | None = None  # sx, dx: for the free-running clamps

    @staticmethod
    def zero(masses: tuple[float, float, float]) -> Geometry:
        """Point bodies with unit inertias and no offsets: the extended model reduces to eq. (7)."""
        one = (1.0, 1.0, 1.0)
        zero = (0.0, 0.0, 0.0)
        return Geometry(masses, one, one, one, zero, zero, zero, zero, "zero offsets")


@dataclass(frozen=True)
class ExtendedArm:
    """The extended model's 12 arm parameters at the wrist (DESIGN §14), x y z each."""

    K_t: tuple[float, float, float]  # N/m, translational stiffness
    C_t: tuple[float, float, float]  # N s/m
    K_r: tuple[float, float, float]  # N m/rad, rotational stiffness
    C_r: tuple[float, float, float]  # N m s/rad

    def as_array(self) -> np.ndarray:
        return np.array([*self.K_t, *self.C_t, *self.K_r, *self.C_r], dtype=np.float64)

    @staticmethod
    def from_array(v) -> ExtendedArm:
        v = [float(x) for x in v]
        return ExtendedArm(tuple(v[0:3]), tuple(v[3:6]), tuple(v[6:9]), tuple(v[9:12]))


def jaws_vector(extended: np.ndarray, jaws: tuple[Jaw, Jaw], preload: tuple[float, float],
                locked: bool = False) -> np.ndarray:
    """The free-running model's parameter vector (:mod:`berthcli.models.jaws`): an extended-model
    vector, then each jaw and its preload F_pre (N, the actuator torque over the lever)."""
    from berthcli.models import jaws as jm

    v = np.zeros(jm.N_PARAMS)
    v[: extended.size] = extended
    for start, jaw, force in zip(jm.JAW, jaws, preload, strict=True):
        v[start + jm.E] = jaw.closing
        v[start + jm.LEVER] = jaw.lever
        v[start + jm.MASS] = jaw.mass
        v[start + jm.DCOM] = jaw.com_distance
        v[start + jm.IC] = jaw.inertia
        v[start + jm.CH] = jaw.damping
        v[start + jm.FPRE] = force
        v[start + jm.CJ : start + jm.CJ + 3] = jaw.com
        v[start + jm.AX : start + jm.AX + 3] = jaw.axis
    v[jm.LOCK] = 1.0 if locked else 0.0
    jm.fill_derived(v)
    return v


def extended_vector(
    p: LPMParams, geometry: Geometry, arm: ExtendedArm, net_normal: bool = True
) -> np.ndarray:
    """The extended model's parameter vector (layout of :mod:`berthcli.models.extended`)."""
    from berthcli.models import extended as ext

    v = np.zeros(ext.N_PARAMS)
    v[[ext.M1, ext.M2, ext.M3]] = (p.m_chaser, p.m_target, p.m_ee)
    for start, values in (
        (ext.I1, geometry.inertia_chaser), (ext.I2, geometry.inertia_target),
        (ext.I3, geometry.inertia_ee), (ext.B1, geometry.b1), (ext.A3, geometry.a3),
        (ext.R3, geometry.r3), (ext.R2, geometry.r2), (ext.KT, arm.K_t), (ext.CT, arm.C_t),
        (ext.KR, arm.K_r), (ext.CR, arm.C_r),
    ):  # fmt: skip
        v[start : start + 3] = values
    v[[ext.KSX, ext.CSX, ext.KDX, ext.CDX]] = (p.k_sx, p.c_sx, p.k_dx, p.c_dx)
    v[[ext.MUS, ext.MUD, ext.EPSV]] = (p.mu_s, p.mu_d, p.eps_v)
    v[ext.XYZ] = 1.0 if p.slip_axes == "xyz" else 0.0
    v[ext.NETX] = 1.0 if net_normal else 0.0
    ext.fill_derived(v)
    return v
