"""The models' parameters: one declaration of each (name, unit, what it is), the parameter
object that tables, TOML files, reports and the calibration read (:class:`Parameter`,
:class:`ParameterSet`), and the compiled vector layouts generated from the declarations.
Importable without numba.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from berthcli.models.gripper import Jaw

# --------------------------------------------------------------------------------------------
# Declarations: every parameter a user can set or calibrate, once
# --------------------------------------------------------------------------------------------
_AXES = ("X", "Y", "Z")
# the extended arm's degrees of freedom at its action point, translation then rotation
ARM_DOFS = ("tx", "ty", "tz", "rx", "ry", "rz")
_NOTES = {"diagonal": "extended arm {what} {m} at its action point",
          "matrix": "scale of the multibody arm's 6 x 6 {what} on {m}",
          "grasp": "grasp {what} {m} (end-effector relative to target)"}


@dataclass(frozen=True)
class Group:
    """One vector key of ``[extended]`` (``K_t = [x, y, z]``), a group of declared parameters,
    and the field of the extended model's compiled vector of the same name. ``arm``: the arm
    that uses it (docs/models.md): "diagonal" (spring-dampers at the action point; read with
    every arm, required by the diagonal one, the matrix arm's start otherwise), "matrix" (the
    multibody arm's 6 x 6 scaled per degree of freedom) or "grasp" (either arm's; 0: none).
    ``search``: the range ``berth init`` proposes for ``[extended.bounds]``."""

    key: str
    arm: str
    unit: str
    what: str
    search: tuple[float, float]

    @property
    def members(self) -> tuple[str, ...]:
        return tuple(f"{self.key},{m}" for m in (ARM_DOFS if self.arm == "matrix" else "xyz"))

    def note(self, member: str) -> str:
        return _NOTES[self.arm].format(what=self.what, m=member.split(",")[1])


#: The extended model's parameters, by group: a new one is declared here, added to the model's
#: layout and right-hand side (berthcli/models/extended.py) and to its reference model; the
#: parameter files, the calibration's search, ``berth init`` and the FMU follow from this.
EXTENDED: dict[str, Group] = {g.key: g for g in (
    Group("K_t", "diagonal", "N/m", "translational stiffness", (1.0e3, 1.0e7)),
    Group("C_t", "diagonal", "N s/m", "translational damping", (1.0e0, 2.0e4)),
    Group("K_r", "diagonal", "N m/rad", "rotational stiffness", (1.0e0, 1.0e5)),
    Group("C_r", "diagonal", "N m s/rad", "rotational damping", (1.0e-3, 1.0e3)),
    Group("K_scale", "matrix", "", "stiffness", (1.0e-3, 1.0e3)),
    Group("C_scale", "matrix", "", "damping", (1.0e-3, 1.0e3)),
    Group("K_g", "grasp", "N m/rad", "rotational stiffness", (1.0e-3, 1.0e8)),
    Group("C_g", "grasp", "N m s/rad", "rotational damping", (1.0e-3, 1.0e5)),
)}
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
    **{m: (g.unit, g.note(m)) for g in EXTENDED.values() for m in g.members},
}
# The paper model's arm in the paper's order (Section 4: Tables 4 and 6)
PAPER_ARM = ("k_RX", "c_RX", "k_RY", "c_RY", "k_RZ", "c_RZ")
# How the parameter files group them ([section] key = [members]): the file format; the
# [extended] section's groups are EXTENDED's
TOML_GROUPS: dict[str, dict[str, tuple[str, ...]]] = {
    "arm": {"k": ("k_RX", "k_RY", "k_RZ"), "c": ("c_RX", "c_RY", "c_RZ")},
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
        return self._like(replace(p, value=float(values[n])) if n in values else p
                          for n, p in self._by_name.items())

    def _like(self, parameters: Iterable[Parameter]) -> ParameterSet:
        """A set of this kind with other parameters (what :meth:`with_values` returns)."""
        return type(self)(parameters)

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


#: eq. (7)'s parameters by declared name, as :class:`LPMParams` carries them
LPM_NAMES = ("m1", "m2", "m3", "k_RX", "k_RY", "k_RZ", "c_RX", "c_RY", "c_RZ", "k_sx", "c_sx",
             "k_dx", "c_dx", "mu_s", "mu_d", "eps_v")


def _value(name: str) -> property:
    return property(lambda self: self[name].value, doc=f"The value of {name!r}.")


class LPMParams(ParameterSet):
    """All physical parameters of eq. (7) (docs/models.md), a :class:`ParameterSet` of
    :data:`LPM_NAMES`: masses, arm, contact and friction; and ``slip_axes``, the friction's
    mode ("yz", or "xyz" as eq. (6) is printed), which is not a number."""

    def __init__(self, parameters: Iterable[Parameter], slip_axes: str = "yz"):
        super().__init__(parameters)
        missing = [n for n in LPM_NAMES if n not in self]
        if missing:
            raise KeyError(f"eq. (7) needs {missing[0]!r}")
        self.slip_axes = slip_axes

    @classmethod
    def of(cls, m_chaser: float, m_target: float, m_ee: float, k_arm: Iterable[float],
           c_arm: Iterable[float], k_sx: float, c_sx: float, k_dx: float, c_dx: float,
           mu_s: float = 0.5, mu_d: float = 0.3, eps_v: float = 1e-5,
           slip_axes: str = "yz") -> LPMParams:
        """From the values in the paper's terms (the arm x y z, eq. (1); the clamps, eq. (2))."""
        values = (m_chaser, m_target, m_ee, *k_arm, *c_arm, k_sx, c_sx, k_dx, c_dx, mu_s, mu_d,
                  eps_v)
        return cls((Parameter(n, float(v)) for n, v in zip(LPM_NAMES, values, strict=True)),
                   slip_axes)

    m_chaser, m_target, m_ee = _value("m1"), _value("m2"), _value("m3")
    k_sx, c_sx, k_dx, c_dx = _value("k_sx"), _value("c_sx"), _value("k_dx"), _value("c_dx")
    mu_s, mu_d, eps_v = _value("mu_s"), _value("mu_d"), _value("eps_v")

    @property
    def k_arm(self) -> tuple[float, float, float]:
        return tuple(self[f"k_R{a}"].value for a in _AXES)

    @property
    def c_arm(self) -> tuple[float, float, float]:
        return tuple(self[f"c_R{a}"].value for a in _AXES)

    def _like(self, parameters: Iterable[Parameter]) -> LPMParams:
        return LPMParams(parameters, self.slip_axes)

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, LPMParams) and other.slip_axes == self.slip_axes
                and super().__eq__(other))

    def parameters(self) -> ParameterSet:
        """These values as a plain :class:`ParameterSet` (nothing varies)."""
        return ParameterSet(self.values())

    def named(self) -> dict[str, float]:
        """The values by declared name (the paper's symbols)."""
        return self.numbers()

    def as_array(self) -> np.ndarray:
        """The parameter vector read by the compiled functions (:data:`PAPER_LAYOUT`)."""
        values = self.named() | {"slip_xyz": 1.0 if self.slip_axes == "xyz" else 0.0}
        return np.array([values[n] for n in PAPER_LAYOUT], dtype=np.float64)

    def changed(self, **values: Any) -> LPMParams:
        """A copy with some values replaced, in the terms of :meth:`of` (``mu_s=0.0``,
        ``k_arm=(kx, ky, kz)``, ``slip_axes="xyz"``)."""
        now = {"m_chaser": self.m_chaser, "m_target": self.m_target, "m_ee": self.m_ee,
               "k_arm": self.k_arm, "c_arm": self.c_arm, "k_sx": self.k_sx, "c_sx": self.c_sx,
               "k_dx": self.k_dx, "c_dx": self.c_dx, "mu_s": self.mu_s, "mu_d": self.mu_d,
               "eps_v": self.eps_v, "slip_axes": self.slip_axes}
        return LPMParams.of(**(now | values))

    def with_arm(self, k: Iterable[float], c: Iterable[float]) -> LPMParams:
        return self.changed(k_arm=tuple(k), c_arm=tuple(c))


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


class Arm(ParameterSet):
    """The paper model's arm, eq. (1) (Table 4 / Table 6): a :class:`ParameterSet` of
    :data:`PAPER_ARM`, in the paper's order."""

    @classmethod
    def of(cls, k: Iterable[float], c: Iterable[float]) -> Arm:
        """From the stiffnesses and dampings x y z (``[arm] k``, ``c``)."""
        k, c = tuple(k), tuple(c)
        values = {f"{g}_R{a}": v[i] for g, v in (("k", k), ("c", c)) for i, a in enumerate(_AXES)}
        return cls(Parameter(n, float(values[n])) for n in PAPER_ARM)

    @property
    def k(self) -> tuple[float, float, float]:
        return tuple(self[f"k_R{a}"].value for a in _AXES)

    @property
    def c(self) -> tuple[float, float, float]:
        return tuple(self[f"c_R{a}"].value for a in _AXES)


class ExtendedArm(ParameterSet):
    """The extended model's arm and grasp (docs/models.md): a :class:`ParameterSet` of the
    :data:`EXTENDED` groups, the diagonal arm's always (the matrix arm's start), the matrix
    arm's scales when it is one, and the grasp's (zero: none)."""

    @classmethod
    def of(cls, **groups: Iterable[float]) -> ExtendedArm:
        """From vectors by group key (``K_t=(kx, ky, kz)``, ...); a grasp left out is none."""
        unknown = set(groups) - set(EXTENDED)
        if unknown:
            raise KeyError(f"undeclared group {sorted(unknown)[0]!r}")
        groups = {k: (0.0,) * len(g.members) for k, g in EXTENDED.items() if g.arm == "grasp"
                  } | groups  # a grasp left out: none
        return cls(Parameter(m, float(v)) for key in EXTENDED if key in groups
                   for m, v in zip(EXTENDED[key].members, groups[key], strict=True))

    def with_groups(self, **groups: Iterable[float]) -> ExtendedArm:
        """A copy with some groups' vectors replaced or added (``K_scale=...``: the matrix arm)."""
        present = {k: self.vector(k) for k, g in EXTENDED.items() if g.members[0] in self}
        return ExtendedArm.of(**(present | groups))

    def vector(self, key: str) -> tuple[float, ...]:
        """A group's values (``"K_t"`` -> (x, y, z))."""
        return tuple(self[m].value for m in EXTENDED[key].members)

    @property
    def matrix(self) -> bool:
        return all(m in self for m in _members("matrix"))

    @property
    def grasp(self) -> bool:
        return any(self[m].value for m in _members("grasp"))

    def groups(self, grasp: bool = True) -> tuple[str, ...]:
        """The keys of the groups it runs with: its arm's, and the grasp's (``grasp``)."""
        arm = "matrix" if self.matrix else "diagonal"
        return tuple(k for k, g in EXTENDED.items()
                     if g.arm == arm or (grasp and g.arm == "grasp"))

    def sections(self) -> dict[str, list[float] | str]:
        """The [extended] keys of a parameter file: the arm it uses, the grasp if any."""
        return ({"arm": "matrix"} if self.matrix else {}) | {
            key: list(self.vector(key)) for key in self.groups(self.grasp)}

    def named(self, grasp: bool = True) -> dict[str, float]:
        """The values by declared name, of the arm in use and the grasp (``grasp``)."""
        return {m: self[m].value for key in self.groups(grasp) for m in EXTENDED[key].members}


def _members(arm: str) -> tuple[str, ...]:
    """The declared names of one arm's :data:`EXTENDED` groups."""
    return tuple(m for g in EXTENDED.values() if g.arm == arm for m in g.members)
