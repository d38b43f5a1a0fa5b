"""Scenario TOML files: load, validate, resolve paths (docs/formats.md); the parameter files
they take are read by :mod:`berthcli.io.param_files`.

One scenario file feeds every command. Relative paths inside a file resolve against that file's
folder. Every error names the file and the key.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from berthcli.errors import BerthError
from berthcli.io.geometry_config import read_geometry_table
from berthcli.io.paths import bundled, bundled_name, find_input
from berthcli.io.tomlcheck import Table, read_toml
from berthcli.models import arm_matrix
from berthcli.models.params import CENTRE, EXTENDED, Arm, ExtendedArm, Geometry, LPMParams

if TYPE_CHECKING:
    from berthcli.io.model_spec import ReferenceSettings

SOLVER_NAMES = (
    "ode23", "ode45", "ode78", "ode113", "ode15s", "ode23s", "ode23t", "ode23tb", "kernel",
)  # fmt: skip
NORMALISE = ("none", "variance", "group")
CHANNELS = ("all", "positions")
# PSO limits: a swarm this big or this long is a typo, and numpy's seed is 32 bits
MAX_PARTICLES = 10_000
MAX_ITERATIONS = 1_000_000
MAX_SEED = 2**32 - 1
PENETRATIONS = ("trace", "hold", "model")  # clamp force sources (docs/models.md)
LEVERS = ("pose", "turned")  # the pads' friction levers ([friction] levers, docs/models.md)
PADS = ("compliant", "rigid")  # the free-running pads: eq. (2)'s, or their rigid limit
DEFAULT_SEED = 2025  # every seeded command's default: the swarm, the Monte Carlo draws


DEFAULT_SCENARIO = "configs/paper_1mms.toml"


def display_path(path: Path | str) -> str:
    """A path as written into metadata: a bundled file by its repository name
    (``configs/paper_1mms.toml``, wherever berth is installed), another relative to the current
    folder when it lies below it, so that files made in a checkout do not record the machine's
    absolute paths."""
    name = bundled_name(path)
    if name is not None:
        return name
    path = Path(path)
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


@dataclass(frozen=True)
class ContactLaw:
    """Clamp contact law, eqs. (2), (10)–(12), Table 5 (a parameter file's ``[contact]``)."""

    k_sx: float
    c_sx: float
    k_dx: float
    c_dx: float
    alpha: float


@dataclass(frozen=True)
class Contact(ContactLaw):
    """A scenario's ``[contact]``: the clamp contact law and the penetration source."""

    penetration: str = "trace"  # "trace" | "hold" | "model" (the free-running clamps)
    hold_sx: float = 0.0  # m, delta_sx(t0) for the hold source
    hold_dx: float = 0.0
    # free-running: "compliant", the pads pressed through eq. (2)'s stiffness (the jaws model);
    # "rigid", its rigid limit without the stiff pad mode (berthcli.models.rigid_pads)
    pads: str = "compliant"


@dataclass(frozen=True)
class Friction:
    mu_s: float
    mu_d: float
    eps_v: float
    slip_axes: str
    # m: the pads' torsional friction coefficient, the largest torque about the clamp normal per
    # unit normal force (MuJoCo's torsional friction); 0: the free-running grasp unlimited
    torsion: float = 0.0
    # with a torsion: "cone", the grasp's couple within the pads' friction cone, its slip kept;
    # "torsion", the torque about x alone limited, without memory (docs/models.md)
    grasp_limit: str = "cone"
    # the pads' friction levers: "pose", those of the grasp pose; "turned", they follow the
    # jaws' turn, u(s) = u + u' s (docs/models.md, "Friction at the pads")
    levers: str = "pose"


@dataclass(frozen=True)
class SolverSettings:
    name: str
    rtol: float
    atol: float
    max_step: float


@dataclass(frozen=True)
class CalibrationSettings:
    """PSO settings; defaults follow MATLAB's particleswarm as the paper used it (Section 4)."""

    scale: float
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    particles: int
    iterations: int
    c1: float
    c2: float
    inertia: float
    ftol: float
    stall: int
    seed: int
    normalise: str
    channels: str
    polish: bool


#: The largest arm parameter a calibration may search: beyond it the explicit kernel's step falls
#: below its work budget's 1e-8 s ("too stiff", measured from ~1e11 1/s), and from ~1e150 the
#: products of parameters overflow (scale = 1e300 ran into numpy overflow, 1e308 into pyswarms'
#: OverflowError); the bundled searches reach 2e5 (paper) and 1e8 (extended).
MAX_SEARCH_VALUE = 1e12
_TOO_STIFF = "no arm is that stiff, and the explicit kernel could not integrate it"
ARM_KINDS = ("diagonal", "matrix")
ACTION_POINTS = ("given", "centre")  # [extended] action_point, with K0 and C0
SYMMETRY = 1e-9  # relative: K0, C0 must be symmetric to this
DEFINITE = 1e-12  # relative to the largest eigenvalue: the smallest of K0 must exceed it


@dataclass(frozen=True)
class ExtendedSettings:
    """The extended model's arm (docs/models.md) and how to calibrate it."""

    arm: ExtendedArm
    net_normal: bool  # apply X_n = F_sx - F_dx (item 1 of docs/models.md)
    bounds: dict[str, tuple[float, float]]  # per group, physical units
    log: bool  # search log10 of the parameters (the ranges span decades)
    grasp: bool = False  # calibrate the grasp's rotational spring-damper K_g, C_g too


@dataclass(frozen=True)
class Scenario:
    """One berthing case: masses, window, initial state, parameters and run settings."""

    path: Path
    name: str
    description: str
    model: str
    masses: tuple[float, float, float]  # chaser, target, ee (kg)
    t0: float
    t1: float
    velocities: tuple[tuple[float, float, float], ...]  # chaser, target, ee at t0 (m/s)
    positions: tuple[tuple[float, float, float], ...]  # absolute positions at t0 (m)
    arm: Arm
    contact: Contact
    friction: Friction
    solver: SolverSettings
    calibration: CalibrationSettings
    trace: Path | None = None  # reference trace, when the scenario has one
    params: Path | None = None  # calibrated parameter file shipped for validate
    params_extended: tuple[Path, ...] = ()  # calibrated extended-model files, validated beside
    geometry: Geometry | None = None  # inertias and offsets of the extended model
    extended: ExtendedSettings | None = None
    reference: ReferenceSettings | None = None  # [reference]: the multibody model to generate with

    def lpm_params(self, arm: Arm | None = None, contact: Contact | None = None) -> LPMParams:
        """The physical parameter set of the model, with optional arm/contact overrides."""
        arm = arm or self.arm
        contact = contact or self.contact
        return LPMParams.of(
            m_chaser=self.masses[0],
            m_target=self.masses[1],
            m_ee=self.masses[2],
            k_arm=arm.k,
            c_arm=arm.c,
            k_sx=contact.k_sx,
            c_sx=contact.c_sx,
            k_dx=contact.k_dx,
            c_dx=contact.c_dx,
            mu_s=self.friction.mu_s,
            mu_d=self.friction.mu_d,
            eps_v=self.friction.eps_v,
            slip_axes=self.friction.slip_axes,
        )

    def with_params(self, params: ParamFile) -> Scenario:
        """This scenario with the arm, contact and extended sections of a parameter file."""
        contact = self.contact
        if params.contact is not None:
            contact = replace(
                self.contact,
                **{k: getattr(params.contact, k) for k in ("k_sx", "c_sx", "k_dx", "c_dx")},
                alpha=params.contact.alpha,
            )
        extended = self.extended
        if params.extended is not None and extended is not None:
            if params.extended.matrix and (self.geometry is None
                                           or self.geometry.arm_stiffness is None):
                raise BerthError(f"{params.path}: [extended] arm = \"matrix\" needs the "
                                 f"multibody arm's 6 x 6 stiffness, which {self.path} has not "
                                 "([geometry] mjcf with a six-hinge arm, or [extended] K0, C0)")
            extended = replace(extended, arm=params.extended)
        return replace(self, arm=params.arm or self.arm, contact=contact, extended=extended)


# --------------------------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------------------------
def read_arm(t: Table) -> Arm:
    return Arm.of(k=t.vector("k", 3, ge=0.0), c=t.vector("c", 3, ge=0.0))


def read_contact_law(t: Table) -> dict[str, float]:
    law = {key: t.float(key, ge=0.0) for key in ("k_sx", "c_sx", "k_dx", "c_dx")}
    law["alpha"] = t.float("alpha", ge=0.0)
    return law


def find_config(path: Path | str) -> Path:
    """A configuration file as given, or the project's of that relative name
    (:func:`berthcli.io.paths.find_input`, the resolver of every bundled input)."""
    return find_input(path)


def load_scenario(path: Path | str | None = None) -> Scenario:
    """Read and validate a scenario TOML (default: the bundled 1 mm/s case); a relative path
    is looked for as :func:`find_config` says."""
    path = find_config(path) if path is not None else bundled(DEFAULT_SCENARIO)
    root = Table(read_toml(path), path)
    name = root.str("name", path.stem)
    description = root.str("description", "")
    model = root.str("model", "paper", choices=("paper", "extended"))
    trace = root.path("trace", None)
    params = root.path("params", None)
    extended_files = root.raw("params_extended", [])
    if not isinstance(extended_files, list) or not all(isinstance(f, str) for f in extended_files):
        raise root.fail("params_extended", "must be a list of parameter file paths")
    params_extended = tuple((path.parent / f).resolve() for f in extended_files)

    m = root.table("masses")
    masses = (m.float("chaser", gt=0.0), m.float("target", gt=0.0), m.float("ee", gt=0.0))
    m.done()

    w = root.table("window")
    t0 = w.float("t0")
    t1 = w.float("t1")
    if not t0 < t1:
        raise w.fail("t1", f"must be greater than t0 = {t0:g}, got {t1:g}")
    w.done()

    ini = root.table("initial")
    velocities = tuple(ini.vector(f"{b}_v", 3) for b in ("chaser", "target", "ee"))
    positions = tuple(ini.vector(f"{b}_p", 3, [0.0, 0.0, 0.0]) for b in ("chaser", "target", "ee"))
    ini.done()

    a = root.table("arm")
    arm = read_arm(a)
    a.done()

    contact = _read_contact(root.table("contact"))

    friction = _read_friction(root.table("friction"))

    solver = _read_solver(root.table("solver", required=False))

    calibration = _read_calibration(root.table("calibration", required=False))

    geometry = read_geometry_table(root.table("geometry"), masses) if root.has("geometry") else None
    extended = None
    if root.has("extended"):
        extended, geometry = _read_extended(root.table("extended"), geometry)
    if model == "extended" and (geometry is None or extended is None):
        raise BerthError(f"{path}: model = \"extended\" needs [geometry] and [extended] sections")
    reference = None
    if root.has("reference"):
        from berthcli.io.model_spec import reference_from_table

        reference = reference_from_table(root.table("reference"))
    root.done()
    return Scenario(
        path=path,
        name=name,
        description=description,
        model=model,
        masses=masses,
        t0=t0,
        t1=t1,
        velocities=velocities,
        positions=positions,
        arm=arm,
        contact=contact,
        friction=friction,
        solver=solver,
        calibration=calibration,
        trace=trace,
        params=params,
        params_extended=params_extended,
        geometry=geometry,
        extended=extended,
        reference=reference,
    )


def _read_contact(c: Table) -> Contact:
    """``[contact]``: the clamp contact law (eq. 2) and where its penetrations come from."""
    law = read_contact_law(c)
    contact = Contact(
        **law,
        penetration=c.str("penetration", "trace", choices=PENETRATIONS),
        hold_sx=c.float("hold_sx", 0.0, ge=0.0),
        hold_dx=c.float("hold_dx", 0.0, ge=0.0),
        pads=c.str("pads", "compliant", choices=PADS),
    )
    c.done()
    return contact


def _read_friction(f: Table) -> Friction:
    """``[friction]``: the stick-slip law, eqs. (3)-(6), and the pads' torsional limit."""
    mu_s = f.float("mu_s", 0.5, ge=0.0)
    mu_d = f.float("mu_d", 0.3, ge=0.0)
    if mu_d > mu_s:
        raise f.fail("mu_d", f"must be <= mu_s = {mu_s:g}, got {mu_d:g}")
    friction = Friction(
        mu_s=mu_s,
        mu_d=mu_d,
        eps_v=f.float("eps_v", 1e-5, gt=0.0),
        slip_axes=f.str("slip_axes", "yz", choices=("yz", "xyz")),
        torsion=f.float("torsion", 0.0, ge=0.0),
        grasp_limit=f.str("grasp_limit", "cone", choices=("cone", "torsion")),
        levers=f.str("levers", "pose", choices=LEVERS),
    )
    f.done()
    return friction


def _read_solver(s: Table) -> SolverSettings:
    """``[solver]``: the integrator and its tolerances (docs/models.md)."""
    solver = SolverSettings(
        name=s.str("name", "kernel", choices=SOLVER_NAMES),
        rtol=s.float("rtol", 1e-6, gt=0.0, lt=1.0),
        atol=s.float("atol", 1e-10, gt=0.0),
        max_step=s.float("max_step", 1e-3, gt=0.0),
    )
    s.done()
    return solver


def _read_calibration(cal: Table) -> CalibrationSettings:
    """``[calibration]``: the swarm's search space and settings (paper Section 4)."""
    lower = cal.vector("lower", 6, [0.0] * 6, ge=0.0)
    upper = cal.vector("upper", 6, [2.0] * 6)
    for i, (lo, hi) in enumerate(zip(lower, upper, strict=True)):
        if not lo < hi:
            raise cal.fail(f"upper[{i}]", f"must be greater than lower[{i}] = {lo:g}, got {hi:g}")
    scale = cal.float("scale", 1e5, gt=0.0)
    top = scale * max(upper)
    if not top <= MAX_SEARCH_VALUE:
        raise cal.fail("scale" if cal.has("scale") else "upper",
                       f"the search reaches scale x upper = {top:.3g} (N/m, N s/m); at most "
                       f"{MAX_SEARCH_VALUE:g}: {_TOO_STIFF}")
    calibration = CalibrationSettings(
        scale=scale,
        lower=lower,
        upper=upper,
        particles=cal.int("particles", 60, ge=2, le=MAX_PARTICLES),
        iterations=cal.int("iterations", 1200, ge=1, le=MAX_ITERATIONS),
        c1=cal.float("c1", 1.49, ge=0.0),
        c2=cal.float("c2", 1.49, ge=0.0),
        inertia=cal.float("inertia", 0.7298, ge=0.0, le=1.1),
        ftol=cal.float("ftol", 1e-6, ge=0.0),
        stall=cal.int("stall", 20, ge=1, le=MAX_ITERATIONS),
        seed=cal.int("seed", DEFAULT_SEED, ge=0, le=MAX_SEED),
        normalise=cal.str("normalise", "variance", choices=NORMALISE),
        channels=cal.str("channels", "all", choices=CHANNELS),
        polish=cal.bool("polish", True),
    )
    cal.done()
    return calibration


def read_extended_arm(t: Table) -> ExtendedArm:
    """The arm of an [extended] section (:data:`berthcli.models.params.EXTENDED`): ``arm =
    "diagonal"`` (default: K_t, C_t, K_r, C_r, x y z, > 0) or ``"matrix"`` (K_scale, C_scale on
    tx ty tz rx ry rz, default 1: the multibody arm's own 6 x 6 matrices; K_t ... may stay as
    the diagonal's start, default 1), and the grasp K_g, C_g (>= 0, default 0: none)."""
    kind = t.str("arm", "diagonal", choices=ARM_KINDS)
    groups = {}
    for key, g in EXTENDED.items():
        n = len(g.members)
        if g.arm == "grasp":
            groups[key] = t.vector(key, n, [0.0] * n, ge=0.0)
        elif g.arm == kind == "diagonal":
            groups[key] = t.vector(key, n, gt=0.0)
        elif g.arm in (kind, "diagonal"):  # the matrix arm's scales, and its diagonal start
            groups[key] = t.vector(key, n, [1.0] * n, gt=0.0)
    return ExtendedArm.of(**groups)


def _read_matrix(t: Table, key: str, definite: bool) -> np.ndarray:
    """A 6 x 6 arm matrix of [extended] (translation then rotation): symmetric to
    :data:`SYMMETRY` relative, positive definite (``definite``: the smallest eigenvalue above
    :data:`DEFINITE` of the largest) or semi-definite (none below -DEFINITE of the largest)."""
    m = np.array(t.matrix(key, 6, 6))
    scale = np.abs(m).max()
    i, j = np.unravel_index(np.argmax(np.abs(m - m.T)), m.shape)
    if abs(m[i, j] - m[j, i]) > SYMMETRY * scale:
        raise t.fail(key, f"must be symmetric (to {SYMMETRY:g} relative): {key}[{i}][{j}] = "
                          f"{m[i, j]:.6g} but {key}[{j}][{i}] = {m[j, i]:.6g}")
    m = 0.5 * (m + m.T)
    eig = np.linalg.eigvalsh(m)
    if definite and not eig[0] > DEFINITE * max(eig[-1], 0.0):
        raise t.fail(key, f"must be positive definite: its smallest eigenvalue is {eig[0]:.6g} "
                          f"(largest {eig[-1]:.6g})")
    if not definite and eig[0] < -DEFINITE * max(eig[-1], 0.0):
        raise t.fail(key, f"must be positive semi-definite: it has the eigenvalue {eig[0]:.6g} "
                          f"(largest {eig[-1]:.6g})")
    return m


def _read_arm_prior(t: Table, geometry: Geometry | None) -> Geometry | None:
    """[extended] K0, C0 with explicit [geometry]: the arm's 6 x 6 stiffness and damping at the
    action point the user gives (a3 from the end-effector's centre of mass, b1 from the
    chaser's), the prior of ``arm = "matrix"``; ``action_point = "centre"`` (the default) moves
    that point by r to the stiffness's centre of compliance, a3 and b1 by the same r and both
    matrices by T(r) (berthcli/models/arm_matrix.py), so either arm acts there."""
    given = [k for k in ("K0", "C0") if t.has(k)]
    if not given:
        if t.has("action_point"):
            raise t.fail("action_point", "needs K0 and C0 (explicit [geometry]); with [geometry] "
                         'mjcf, arm_site chooses the point ("centre": the centre of compliance)')
        return geometry
    if geometry is None or geometry.arm_site:  # an MJCF's geometry names its arm site
        raise t.fail(given[0], "needs explicit [geometry] (a3 and b1 at the point the matrices "
                     "are given at); with [geometry] mjcf the arm's matrices come from the MJCF")
    k0 = _read_matrix(t, "K0", definite=True)
    c0 = _read_matrix(t, "C0", definite=False)
    centre = t.str("action_point", "centre", choices=ACTION_POINTS) == "centre"
    r = arm_matrix.compliance_centre(k0) if centre else np.zeros(3)

    def moved(v: tuple[float, ...]) -> tuple[float, float, float]:
        return tuple(float(x) for x in np.add(v, r))

    return replace(geometry, a3=moved(geometry.a3), b1=moved(geometry.b1),
                   arm_site=CENTRE if centre else "",
                   arm_stiffness=tuple(float(x) for x in arm_matrix.shift(k0, r).ravel()),
                   arm_damping=tuple(float(x) for x in arm_matrix.shift(c0, r).ravel()))


def _read_extended(t: Table, geometry: Geometry | None) -> tuple[ExtendedSettings,
                                                                 Geometry | None]:
    """[extended]: the model's arm, X_n switch, whether the grasp is calibrated, and
    ``[extended.bounds]`` per group the calibration varies; and the geometry, with the arm's
    matrices K0, C0 when given (:func:`_read_arm_prior`)."""
    arm = read_extended_arm(t)
    geometry = _read_arm_prior(t, geometry)
    if arm.matrix and (geometry is None or geometry.arm_stiffness is None):
        raise t.fail("arm", '"matrix" needs the multibody arm\'s 6 x 6 stiffness: [geometry] '
                     "mjcf with a six-hinge arm, or explicit [geometry] with [extended] K0, C0")
    net_normal = t.bool("net_normal", True)
    log = t.bool("log_search", True)
    grasp = t.bool("grasp", False)
    b = t.table("bounds")
    bounds = {}
    for g in arm.groups(grasp):
        lo, hi = b.vector(g, 2, gt=0.0)
        if not lo < hi:
            raise b.fail(g, f"lower bound {lo:g} must be below the upper bound {hi:g}")
        if not hi <= MAX_SEARCH_VALUE:
            raise b.fail(g, f"upper bound {hi:g} is beyond {MAX_SEARCH_VALUE:g}: {_TOO_STIFF}")
        bounds[g] = (lo, hi)
    for g in EXTENDED:  # a diagonal arm's bounds may stay beside a matrix arm's
        if b.has(g) and g not in bounds and EXTENDED[g].arm == "diagonal":
            b.vector(g, 2, gt=0.0)
    b.done()
    t.done()
    return ExtendedSettings(arm, net_normal, bounds, log, grasp), geometry


# --------------------------------------------------------------------------------------------
# parameter files (docs/cli.md)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ParamFile:
    """A parameter TOML: ``[arm]`` and/or ``[contact]``; other sections are kept untouched."""

    path: Path | None
    arm: Arm | None
    contact: ContactLaw | None
    extended: ExtendedArm | None = None
    other: dict[str, Any] = field(default_factory=dict)
