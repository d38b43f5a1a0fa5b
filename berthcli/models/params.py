"""The models' parameters: one declaration of each (name, unit, what it is), the parameter
object that tables, TOML files, reports and the calibration read (:class:`Parameter`,
:class:`ParameterSet`), and the compiled vector layouts generated from the declarations.
Importable without numba.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, replace

import numpy as np

from berthcli.models.gripper import Jaw

# --------------------------------------------------------------------------------------------
# Declarations: every parameter a user can set or calibrate, once
# --------------------------------------------------------------------------------------------
_AXES = ("X", "Y", "Z")
DECLARED: dict[str, tuple[str, str]] = {
    "m1": ("kg", "chaser mass"),
    "m2": ("kg", "target mass"),
    "m3": ("kg", "end-effector mass (arm, gripper and jaws)"),
    **{f"k_R{a}": ("N/m", f"arm stiffness {a.lower()}, eq. (1)") for a in _AXES},
    **{f"c_R{a}": ("N s/m", f"arm damping {a.lower()}, eq. (1)") for a in _AXES},
    "k_sx": ("N/m", "left clamp stiffness, eq. (2)"),
    "c_sx": ("N s/m", "left clamp damping, eq. (2)"),
    "k_dx": ("N/m", "right clamp stiffness, eq. (2)"),
    "c_dx": ("N s/m", "right clamp damping, eq. (2)"),
    "mu_s": ("", "static friction coefficient, eq. (3)"),
    "mu_d": ("", "dynamic friction coefficient, eq. (4)"),
    "eps_v": ("m/s", "stick band of the relative velocity"),
    **{f"{g},{a}": (unit, f"extended arm {what} {a} at its action point")
       for g, unit, what in (("K_t", "N/m", "translational stiffness"),
                             ("C_t", "N s/m", "translational damping"),
                             ("K_r", "N m/rad", "rotational stiffness"),
                             ("C_r", "N m s/rad", "rotational damping"))
       for a in "xyz"},
    **{f"{g},{d}": ("", f"scale of the multibody arm's 6 x 6 {what} on {d}")
       for g, what in (("K_scale", "stiffness"), ("C_scale", "damping"))
       for d in ("tx", "ty", "tz", "rx", "ry", "rz")},
    **{f"{g},{a}": (unit, f"grasp {what} {a} (end-effector relative to target)")
       for g, unit, what in (("K_g", "N m/rad", "rotational stiffness"),
                             ("C_g", "N m s/rad", "rotational damping"))
       for a in "xyz"},
}
# The paper model's arm in the paper's order (Section 4: Tables 4 and 6)
PAPER_ARM = ("k_RX", "c_RX", "k_RY", "c_RY", "k_RZ", "c_RZ")
EXTENDED_ARM = tuple(f"{g},{a}" for g in ("K_t", "C_t", "K_r", "C_r") for a in "xyz")
# The extended arm as the multibody arm's 6 x 6 matrices scaled per degree of freedom
# (translation then rotation), and the grasp's rotational spring-damper
ARM_DOFS = ("tx", "ty", "tz", "rx", "ry", "rz")
MATRIX_ARM = tuple(f"{g},{d}" for g in ("K_scale", "C_scale") for d in ARM_DOFS)
GRASP = tuple(f"{g},{a}" for g in ("K_g", "C_g") for a in "xyz")
# How the parameter files group them ([section] key = [members]): the file format; the
# [extended] section holds the diagonal arm or the matrix arm, and optionally the grasp
TOML_GROUPS: dict[str, dict[str, tuple[str, ...]]] = {
    "arm": {"k": ("k_RX", "k_RY", "k_RZ"), "c": ("c_RX", "c_RY", "c_RZ")},
    "extended": {g: tuple(f"{g},{a}" for a in "xyz") for g in ("K_t", "C_t", "K_r", "C_r")},
    "matrix": {g: tuple(f"{g},{d}" for d in ARM_DOFS) for g in ("K_scale", "C_scale")},
    "grasp": {g: tuple(f"{g},{a}" for a in "xyz") for g in ("K_g", "C_g")},
}


@dataclass(frozen=True)
class Parameter:
    """One model parameter, lmfit-like: its value, and for the calibration its bounds, whether
    it varies, and the coordinate the swarm moves in (value = scale * x, or 10**x for ``log``:
    ranges that span decades)."""

    name: str
    value: float
    lower: float = -math.inf
    upper: float = math.inf
    vary: bool = False
    log: bool = False
    scale: float = 1.0

    @property
    def unit(self) -> str:
        return DECLARED[self.name][0]

    @property
    def note(self) -> str:
        return DECLARED[self.name][1]

    def to_search(self, value: float | np.ndarray) -> float | np.ndarray:
        value = np.asarray(value, dtype=np.float64)
        return np.log10(value) if self.log else value / self.scale

    def from_search(self, x: float | np.ndarray) -> float | np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        return 10.0**x if self.log else self.scale * x


class ParameterSet(Mapping[str, Parameter]):
    """An ordered set of :class:`Parameter` by name: what a model runs with and what a
    calibration varies (``varying``), in declaration order."""

    def __init__(self, parameters: Iterable[Parameter]):
        self._by_name = {p.name: p for p in parameters}
        unknown = [n for n in self._by_name if n not in DECLARED]
        if unknown:
            raise KeyError(f"undeclared parameter {unknown[0]!r}")

    def __getitem__(self, name: str) -> Parameter:
        return self._by_name[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._by_name)

    def __len__(self) -> int:
        return len(self._by_name)

    def numbers(self) -> dict[str, float]:
        """The values by name."""
        return {n: p.value for n, p in self._by_name.items()}

    def varying(self) -> tuple[Parameter, ...]:
        return tuple(p for p in self._by_name.values() if p.vary)

    def with_values(self, values: Mapping[str, float]) -> ParameterSet:
        """A copy with new values for some parameters (their bounds and search kept)."""
        return ParameterSet(replace(p, value=float(values[n])) if n in values else p
                            for n, p in self._by_name.items())

    def group(self, section: str) -> dict[str, list[float]]:
        """A parameter-file section of :data:`TOML_GROUPS` with this set's values."""
        return {key: [self[m].value for m in members]
                for key, members in TOML_GROUPS[section].items()}


def parameter_set(values: Mapping[str, float],
                  bounds: Mapping[str, tuple[float, float]] | None = None,
                  vary: Iterable[str] = (), log: bool = False,
                  scale: float = 1.0) -> ParameterSet:
    """A :class:`ParameterSet` from values by name, with bounds and search for ``vary``."""
    varying = set(vary)
    bounds = bounds or {}
    return ParameterSet(
        Parameter(name, float(v), *bounds.get(name, (-math.inf, math.inf)), vary=name in varying,
                  log=log and name in varying, scale=scale)
        for name, v in values.items())


def layout_offsets(layout: tuple[tuple[str, int], ...]) -> dict[str, int]:
    """Start index of each (name, size) field of a compiled vector layout, and "size"."""
    offsets, i = {}, 0
    for name, size in layout:
        offsets[name] = i
        i += size
    return offsets | {"size": i}


# --------------------------------------------------------------------------------------------
# The compiled vector of eq. (7), generated from its declaration (one row per parameter set in
# a batch); slip_xyz is 1 for slip_axes = "xyz"
# --------------------------------------------------------------------------------------------
PAPER_LAYOUT = ("m1", "m2", "m3", "k_RX", "k_RY", "k_RZ", "c_RX", "c_RY", "c_RZ", "k_sx",
                "c_sx", "k_dx", "c_dx", "mu_s", "mu_d", "eps_v", "slip_xyz")
M1, M2, M3, KX, KY, KZ, CX, CY, CZ, KSX, CSX, KDX, CDX, MUS, MUD, EPSV, XYZ = (
    PAPER_LAYOUT.index(n) for n in PAPER_LAYOUT)
N_PARAMS = len(PAPER_LAYOUT)

STICK, SLIP, BREAKAWAY = 0, 1, 2
MODE_NAMES = ("stick", "slip", "breakaway")

N_STATE = 18
BODIES = ("chaser", "target", "ee")
AXES = ("x", "y", "z")


@dataclass(frozen=True)
class LPMParams:
    """All physical parameters of eq. (7): masses, arm, contact and friction (docs/models.md)."""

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

    def parameters(self) -> ParameterSet:
        """These values as a :class:`ParameterSet` (nothing varies)."""
        return ParameterSet(Parameter(n, v) for n, v in self.named().items())

    def named(self) -> dict[str, float]:
        """The values by declared name (the paper's symbols)."""
        return {"m1": self.m_chaser, "m2": self.m_target, "m3": self.m_ee,
                **{f"k_R{a}": k for a, k in zip(_AXES, self.k_arm, strict=True)},
                **{f"c_R{a}": c for a, c in zip(_AXES, self.c_arm, strict=True)},
                "k_sx": self.k_sx, "c_sx": self.c_sx, "k_dx": self.k_dx, "c_dx": self.c_dx,
                "mu_s": self.mu_s, "mu_d": self.mu_d, "eps_v": self.eps_v}

    def as_array(self) -> np.ndarray:
        """The parameter vector read by the compiled functions (:data:`PAPER_LAYOUT`)."""
        values = self.named() | {"slip_xyz": 1.0 if self.slip_axes == "xyz" else 0.0}
        return np.array([values[n] for n in PAPER_LAYOUT], dtype=np.float64)

    def with_arm(self, k: tuple[float, ...], c: tuple[float, ...]) -> LPMParams:
        return replace(self, k_arm=tuple(map(float, k)), c_arm=tuple(map(float, c)))


def arm_batch(base: LPMParams, arm: np.ndarray) -> np.ndarray:
    """Parameter matrix for a batch: ``arm`` rows are (kx, ky, kz, cx, cy, cz)."""
    arm = np.atleast_2d(np.asarray(arm, dtype=np.float64))
    batch = np.repeat(base.as_array()[None, :], arm.shape[0], axis=0)
    batch[:, KX : CZ + 1] = arm
    return batch


#: ``Geometry.arm_site`` (and ``[geometry] arm_site``) of an arm acting at its centre of
#: compliance, computed (berthcli/models/arm_matrix.py), not a site of the MJCF
CENTRE = "centre"


@dataclass(frozen=True)
class ArmLink:
    """One of the arm's links as the links model carries it (:mod:`berthcli.models.links`):
    its mass (kg), centre of mass (m, from the end-effector's), diagonal inertia about it
    (kg m^2), and ``moved_by``: how many of the arm's hinges, counted from the chaser, lie
    between the chaser and this link (the hinges that move it)."""

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float]
    moved_by: int


@dataclass(frozen=True)
class Geometry:
    """Inertias (kg m^2, diagonal) and offsets (m, world axes at t0) of docs/models.md."""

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
    # where the arm acts: the MJCF site, CENTRE (its centre of compliance, from the MJCF's
    # chain or the [extended] K0 given), or "" (the explicit offsets as given)
    arm_site: str = ""
    # the multibody arm's 6 x 6 stiffness and damping at the arm site (translation, rotation;
    # row-major), the prior of the matrix arm; from the MJCF's arm joints
    arm_stiffness: tuple[float, ...] | None = None
    arm_damping: tuple[float, ...] | None = None
    # the point the trace's ee channels record: None for the whole end-effector's centre of
    # mass (its jaws' motion included), or a point rigid with the gripper (m, from the
    # end-effector's centre of mass with the jaws at rest)
    ee_point: tuple[float, float, float] | None = None
    # the arm's links, carried as bodies of their own by the links model ([geometry] links =
    # true); empty: lumped into the end-effector (m3 is the whole end-effector's mass either way);
    # with them the arm's six hinges, chaser side first: (a point on the axis from the
    # end-effector's centre of mass, the unit axis), at the grasp pose
    links: tuple[ArmLink, ...] = ()
    hinges: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = ()

    @staticmethod
    def zero(masses: tuple[float, float, float]) -> Geometry:
        """Point bodies with unit inertias and no offsets: the extended model reduces to eq. (7)."""
        one = (1.0, 1.0, 1.0)
        zero = (0.0, 0.0, 0.0)
        return Geometry(masses, one, one, one, zero, zero, zero, zero, "zero offsets")


@dataclass(frozen=True)
class ExtendedArm:
    """The extended model's arm at its action point (docs/models.md): the diagonal
    spring-dampers K_t, C_t, K_r, C_r (x y z each), or, with ``K_scale``/``C_scale`` (6 each),
    the multibody arm's 6 x 6 matrices scaled per degree of freedom; and the grasp's rotational
    spring-damper K_g, C_g (zero: none)."""

    K_t: tuple[float, float, float]  # N/m, translational stiffness
    C_t: tuple[float, float, float]  # N s/m
    K_r: tuple[float, float, float]  # N m/rad, rotational stiffness
    C_r: tuple[float, float, float]  # N m s/rad
    K_scale: tuple[float, ...] | None = None  # the matrix arm (arm = "matrix"), tx ty tz rx ry rz
    C_scale: tuple[float, ...] | None = None
    K_g: tuple[float, float, float] = (0.0, 0.0, 0.0)  # N m/rad, grasp
    C_g: tuple[float, float, float] = (0.0, 0.0, 0.0)  # N m s/rad

    @property
    def matrix(self) -> bool:
        return self.K_scale is not None

    @property
    def grasp(self) -> bool:
        return any(self.K_g) or any(self.C_g)

    def sections(self) -> dict[str, list[float] | str]:
        """The [extended] keys of a parameter file: the arm it uses, the grasp if any."""
        groups = dict(TOML_GROUPS["matrix" if self.matrix else "extended"])
        if self.grasp:
            groups |= TOML_GROUPS["grasp"]
        values = self.named()
        return ({"arm": "matrix"} if self.matrix else {}) | {
            key: [values[m] for m in members] for key, members in groups.items()}

    def named(self) -> dict[str, float]:
        """The values by declared name, of the arm in use (and the grasp)."""
        groups = MATRIX_ARM if self.matrix else EXTENDED_ARM
        return {name: float(getattr(self, name.split(",")[0])[member_index(name)])
                for name in groups + GRASP}

    def with_named(self, values: Mapping[str, float]) -> ExtendedArm:
        """A copy with some parameters replaced by declared name (e.g. a calibration's)."""
        fields: dict[str, list[float]] = {}
        for name, value in values.items():
            group = name.split(",")[0]
            current = getattr(self, group)
            if current is None:  # a matrix parameter on a diagonal arm: start the matrix arm
                current = (1.0,) * len(ARM_DOFS)
            fields.setdefault(group, list(current))[member_index(name)] = float(value)
        return replace(self, **{g: tuple(v) for g, v in fields.items()})


def member_index(name: str) -> int:
    """Position of a parameter in its group ("K_t,y" -> 1, "K_scale,rx" -> 3)."""
    _, member = name.split(",")
    return ARM_DOFS.index(member) if member in ARM_DOFS else "xyz".index(member)
