"""The cooperative LPM scenario (``model = "cooperative"``; docs/formats.md, "Cooperative LPM
scenario"): servicers on one target, each with its arm and grasp, as the composed LPM of
docs/models.md ("Assembly") runs them.

The numbers are the lumped model's, stated per servicer as a user without the multibody model
would type them (``configs/coop.toml`` holds the cooperative scene's, computed from ``coop.xml``
by :mod:`berthcli.multibody.coop_lumped`): masses and inertias, the arm's action point and the
grasp point from the centres of mass, the grasp's frame, the multibody arm's 6 x 6 stiffness and
damping K0, C0 at the action point; and what the calibration varies, per arm the scales of
K = D_K K0 D_K and C = D_C C0 D_C (D = diag(sqrt(scale))) and per grasp its rotational
spring-damper K_g, C_g. A parameter file (``params``) gives calibrated values of those. A
servicer that states its arm's ``hinges`` and ``links`` has the links as bodies of their own
(docs/models.md, "Links model"); without them they are lumped into its end-effector. A servicer
that states its ``jaws`` (two rows, sx and dx, in its grasp's frame) and ``preload`` can run
free-running (``[contact] penetration = "model"``: the jaws as hinged bodies, docs/models.md
"Assembly"); the default ``"trace"`` takes each grasp's clamp forces from its penetrations.

Every bad value is one :class:`~berthcli.errors.BerthError` line naming file, table and key.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from berthcli.errors import BerthError
from berthcli.io.config import LEVERS, find_config, read_contact_law
from berthcli.io.coop_config import read_window
from berthcli.io.tomlcheck import Table, read_toml

KIND = "cooperative"  # the scenario's top-level model
SCALES = ("K_scale", "C_scale")
GRASP_GROUPS = ("K_g", "C_g")
GROUPS = SCALES + GRASP_GROUPS  # what a parameter file gives per servicer, 6 numbers each
PENETRATIONS = ("trace", "model")  # each grasp's clamp forces: its trace's, or its jaws' own
JAW_KEYS = 17  # closing, hinge (3), axis (3), pad (3), pad radius, com (3), mass, inertia, damping
# searched in log space; the upper ends keep every mode's rate within ~1e5 1/s (the rotational
# damping on the 0.03 kg m^2 gripper: C0's 60 N m s x 10 and C_g = 1e3 N m s give 2e4, 3e4 1/s)
DEFAULT_BOUNDS = {"K_scale": (0.05, 20.0), "C_scale": (0.01, 10.0), "K_g": (1.0, 1e6),
                  "C_g": (0.01, 1e3)}


@dataclass(frozen=True)
class CoopServicer:
    """One servicer: its body, its lumped end-effector, the arm and the grasp (SI, world axes at
    t0, offsets from the centres of mass)."""

    name: str  # the servicer's and its arm's name in the trace's layout: servicer_<name>
    grasp: str  # its grasp's name in the layout (ee_<name> holds target)
    mass: float
    inertia: tuple[float, ...]
    ee_mass: float
    ee_inertia: tuple[float, ...]
    b1: tuple[float, ...]  # the arm's action point from the servicer's COM
    a3: tuple[float, ...]  # the same point from the ee's COM
    r3: tuple[float, ...]  # the grasp point from the ee's COM
    r2: tuple[float, ...]  # the grasp point from the target's COM
    axes: tuple[tuple[float, ...], ...]  # rows: clamp normal (sx side to dx side), tangents
    K0: tuple[tuple[float, ...], ...]
    C0: tuple[tuple[float, ...], ...]
    values: dict[str, tuple[float, ...]]  # K_scale, C_scale, K_g, C_g (6, 6, 3, 3)
    links: tuple | None = None  # (hinges, ArmLinks) from the ee's COM, or None: lumped
    jaws: tuple | None = None  # (sx, dx) gripper.Jaw in the grasp's frame from the ee's COM
    preload: float | None = None  # N per clamp: the jaws' actuator from the grasp's capture on


@dataclass(frozen=True)
class CoopModel:
    """A validated cooperative LPM scenario."""

    path: Path
    name: str
    description: str
    trace: Path | None
    params: Path | None
    t0: float
    t1: float
    target_mass: float
    target_inertia: tuple[float, ...]
    servicers: tuple[CoopServicer, ...]
    law: tuple[float, float, float, float]  # k_sx, c_sx, k_dx, c_dx of every clamp
    alpha: float  # s, c/k of eq. (11), the contact fit's
    mu_s: float
    mu_d: float
    eps_v: float
    xyz: bool
    rtol: float
    atol: float
    max_step: float
    particles: int
    iterations: int
    seed: int
    bounds: dict[str, tuple[float, float]]
    penetration: str = "trace"  # PENETRATIONS
    # m: the pads' torsional friction coefficient (MuJoCo's friction[2]); > 0: a free-running
    # grasp's couple within the pads' cone, its slip kept (docs/models.md, "Grasp")
    torsion: float = 0.0
    levers: str = "pose"  # LEVERS: the pads' friction levers of the grasp pose, or "turned"

    def free_running(self) -> CoopModel:
        """The scenario with ``penetration = "model"``, refused (one line) when a servicer
        states no ``jaws`` or ``preload``."""
        for s in self.servicers:
            for key in ("jaws", "preload"):
                if getattr(s, key) is None:
                    raise BerthError(f"{self.path}: [servicers.{s.name}] {key}: missing; "
                                     "penetration = \"model\" (free-running grasps) needs "
                                     "every servicer's jaws and preload")
        return replace(self, penetration="model")

    def with_values(self, values: dict[str, dict[str, tuple[float, ...]]]) -> CoopModel:
        """The scenario with some servicers' parameter groups replaced."""
        servicers = tuple(replace(s, values={**s.values, **values.get(s.name, {})})
                          for s in self.servicers)
        return replace(self, servicers=servicers)


def is_cooperative_model(path: Path | str) -> bool:
    """Whether a scenario TOML is a cooperative LPM scenario (``model = "cooperative"``)."""
    return read_toml(find_config(path)).get("model") == KIND


def load_coop_model(path: Path | str, with_params: bool = True) -> CoopModel:
    """Read and validate a cooperative LPM scenario, and its parameter file if it names one
    (``with_params`` False: the scenario's own values, where a calibration starts)."""
    path = find_config(path)
    root = Table(read_toml(path), path)
    name = root.str("name", path.stem)
    description = root.str("description", "")
    root.str("model", choices=(KIND,))
    trace, params = root.path("trace", None), root.path("params", None)
    t0, t1 = read_window(root)
    t = root.table("target")
    target_mass, target_inertia = t.float("mass", gt=0.0), t.vector("inertia", 3, gt=0.0)
    t.done()
    s = root.table("servicers")
    if not s.data:
        raise s.fail("", "needs at least one servicer")
    servicers = tuple(_servicer(s.table(n), n) for n in s.data)
    s.done()
    grasps = [sv.grasp for sv in servicers]
    if len(set(grasps)) != len(grasps):
        raise s.fail(f"{servicers[-1].name}.grasp", f"grasp {grasps[-1]!r} is held by two "
                                                    "servicers")
    c = root.table("contact")
    law = read_contact_law(c)
    penetration = c.str("penetration", "trace", choices=PENETRATIONS)
    c.done()
    f = root.table("friction")
    mu_s, mu_d = f.float("mu_s", gt=0.0, le=2.0), f.float("mu_d", gt=0.0, le=2.0)
    eps_v = f.float("eps_v", gt=0.0)
    xyz = f.str("slip_axes", "yz", choices=("yz", "xyz")) == "xyz"
    torsion = f.float("torsion", 0.0, ge=0.0)
    levers = f.str("levers", "pose", choices=LEVERS)
    f.done()
    sv = root.table("solver", required=False)
    rtol, atol = sv.float("rtol", 1e-6, gt=0.0, lt=1.0), sv.float("atol", 1e-10, gt=0.0)
    max_step = sv.float("max_step", 2.5e-3, gt=0.0)
    sv.done()
    cal = root.table("calibration", required=False)
    particles = cal.int("particles", 60, ge=2)
    iterations = cal.int("iterations", 150, ge=1)
    seed = cal.int("seed", 2025, ge=0)
    bounds = {}
    for group, (lo, hi) in DEFAULT_BOUNDS.items():
        pair = cal.vector(group, 2, [lo, hi], gt=0.0)
        if not pair[0] < pair[1]:
            raise cal.fail(group, f"the lower bound must be below the upper, got {list(pair)}")
        bounds[group] = pair
    cal.done()
    root.done()
    model = CoopModel(path, name, description, trace, params, t0, t1, target_mass,
                      target_inertia, servicers,
                      (law["k_sx"], law["c_sx"], law["k_dx"], law["c_dx"]), law["alpha"],
                      mu_s, mu_d, eps_v,
                      xyz, rtol, atol, max_step, particles, iterations, seed, bounds, penetration,
                      torsion, levers)
    if penetration == "model":
        model.free_running()  # every servicer has its jaws
    return model.with_values(load_coop_params(params, model)) if params and with_params else model


def _servicer(t: Table, name: str) -> CoopServicer:
    """``[servicers.<name>]``."""
    axes = t.matrix("axes", 3, 3)
    a = np.array(axes)
    if not np.allclose(a @ a.T, np.eye(3), atol=1e-9) or np.linalg.det(a) < 0:
        raise t.fail("axes", "must be a rotation: orthonormal rows, right-handed")
    k0, c0 = t.matrix("K0", 6, 6), t.matrix("C0", 6, 6)
    values = {g: t.vector(g, 6 if g in SCALES else 3, [1.0] * 6 if g in SCALES else [0.0] * 3,
                          ge=0.0) for g in GROUPS}
    out = CoopServicer(
        name=name, grasp=t.str("grasp", name), mass=t.float("mass", gt=0.0),
        inertia=t.vector("inertia", 3, gt=0.0), ee_mass=t.float("ee_mass", gt=0.0),
        ee_inertia=t.vector("ee_inertia", 3, gt=0.0), b1=t.vector("b1", 3),
        a3=t.vector("a3", 3), r3=t.vector("r3", 3), r2=t.vector("r2", 3), axes=axes, K0=k0,
        C0=c0, values=values, links=_links(t) if t.has("hinges") or t.has("links") else None,
        jaws=_jaws(t) if t.has("jaws") else None,
        preload=t.float("preload", gt=0.0) if t.has("preload") else None)
    t.done()
    if out.links is not None and sum(k.mass for k in out.links[1]) >= out.ee_mass:
        raise t.fail("links", f"their mass must be below ee_mass {out.ee_mass:g} kg (the "
                              "gripper's is the rest)")
    return out


def _links(t: Table) -> tuple:
    """``hinges`` (6 rows: point, unit axis) and ``links`` (rows: mass, centre of mass, inertia
    diagonal, the number of hinges from the servicer's side that move it)."""
    from berthcli.models.arm_matrix import singular_hinges
    from berthcli.models.params import ArmLink

    hinges = np.array(t.matrix("hinges", 6, 6))
    norms = np.linalg.norm(hinges[:, 3:], axis=1)
    if not np.allclose(norms, 1.0, atol=1e-9):
        raise t.fail("hinges", f"each row's axis (its last 3 numbers) must be a unit vector, "
                               f"got lengths {np.round(norms, 6).tolist()}")
    problem = singular_hinges(hinges[:, :3], hinges[:, 3:])
    if problem is not None:
        raise t.fail("hinges", problem)
    raw = t.raw("links")
    rows = t.matrix("links", len(raw) if isinstance(raw, list) and raw else 1, 8)
    links = []
    for i, (mass, cx, cy, cz, ix, iy, iz, moved) in enumerate(rows):
        if not (mass > 0.0 and min(ix, iy, iz) >= 0.0 and moved == int(moved)
                and 0 <= moved <= 6):
            raise t.fail(f"links[{i}]", "needs mass > 0, inertias >= 0 and a whole number of "
                                        f"hinges 0..6, got {list(rows[i])}")
        links.append(ArmLink(mass, (cx, cy, cz), (ix, iy, iz), int(moved)))
    return tuple((tuple(h[:3]), tuple(h[3:])) for h in hinges), tuple(links)


def _jaws(t: Table) -> tuple:
    """``jaws``: two rows (sx, dx) of :data:`JAW_KEYS` numbers, each a jaw the free-running
    clamps can represent (gripper.Jaw.problem)."""
    from berthcli.models.gripper import Jaw

    out = []
    for i, r in enumerate(t.matrix("jaws", 2, JAW_KEYS)):
        jaw = Jaw(r[0], tuple(r[1:4]), tuple(r[4:7]), tuple(r[7:10]), r[10], tuple(r[11:14]),
                  r[14], r[15], r[16])
        want = 1.0 if i == 0 else -1.0
        problem = (f"its closing must be {want:+g} (row {i}: sx, then dx)" if r[0] != want
                   else "its mass, inertia, pad radius and damping must be >= 0, the mass > 0"
                   if not (r[14] > 0.0 and min(r[10], r[15], r[16]) >= 0.0) else jaw.problem())
        if problem is not None:
            raise t.fail(f"jaws[{i}]", problem)
        out.append(jaw)
    return tuple(out)


def load_coop_params(path: Path | str, model: CoopModel) -> dict[str, dict[str, tuple]]:
    """A cooperative parameter file: ``[servicers.<name>]`` with any of K_scale, C_scale (6
    each), K_g, C_g (3 each), and a ``[calibration]`` record (read by the report, not here)."""
    path = find_config(path)
    root = Table(read_toml(path), path)
    s = root.table("servicers")
    known = {sv.name for sv in model.servicers}
    out = {}
    for name in s.data:
        if name not in known:
            raise s.fail(name, f"no such servicer in {model.path.name} "
                               f"({', '.join(sorted(known))})")
        t = s.table(name)
        out[name] = {g: t.vector(g, 6 if g in SCALES else 3, ge=0.0) for g in GROUPS
                     if t.has(g)}
        t.done()
    s.done()
    root.raw("calibration", None)
    root.done()
    return out
