"""Cooperative scenario TOML (docs/formats.md, "berth reference generate"; the paper's future work):
two servicers, each with its arm and grasp, on one target.

A cooperative scenario is what ``berth reference generate`` runs on
``berthcli/multibody/coop.xml``. It is told from an ordinary scenario by its ``[servicers]``
table. Every bad value is one :class:`~berthcli.errors.BerthError` line naming the file, the
table and the key (:class:`~berthcli.io.tomlcheck.Table`), as every config of the project.

Pure data: importing this module does not import MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from berthcli.io.config import find_config, read_contact_law
from berthcli.io.tomlcheck import Table, read_toml

#: the servicers of the cooperative scene, in the trace's layout order (coop.xml: a_*, b_*)
SERVICERS = ("a", "b")
#: s after t0: a capture must fall inside the 0.5 s long trace
MAX_CAPTURE = 0.5
MAX_SPEED = 0.05  # m/s: an approach faster than 5 cm/s is a typo (the cases are ~1 mm/s)


@dataclass(frozen=True)
class Servicer:
    """One servicer of a cooperative scenario: its body mass, the velocities imposed at t0 and
    when its jaws close (``capture``, s after t0) with what preload (N per clamp)."""

    name: str
    mass: float  # kg, the servicer body (the arm is part of its ee)
    velocity: tuple[float, float, float]  # m/s, the servicer's centre of mass at t0
    ee_velocity: tuple[float, float, float]  # m/s, its arm subtree's centre of mass at t0
    capture: float  # s after t0: zero jaw torque before, the preload torque from it on
    preload: float  # N per clamp


@dataclass(frozen=True)
class CoopScenario:
    """A validated cooperative scenario (all SI)."""

    path: Path
    name: str
    description: str
    t0: float
    t1: float
    target_mass: float
    target_velocity: tuple[float, float, float]
    servicers: tuple[Servicer, ...]  # in SERVICERS order
    k: tuple[float, float]  # N/m per clamp (sx, dx), every grasp
    c: tuple[float, float]  # N s/m per clamp (sx, dx)
    mu: float  # the one Coulomb coefficient MuJoCo has: [friction] mu_d
    eps_v: float  # m/s, the stick threshold of the slip summaries
    stem: str


def is_cooperative(path: Path | str) -> bool:
    """Whether a scenario TOML is a cooperative one (it has a ``[servicers]`` table)."""
    return "servicers" in read_toml(find_config(path))


def load_coop_scenario(path: Path | str) -> CoopScenario:
    """Read and validate a cooperative scenario; unknown keys and tables are refused."""
    path = find_config(path)
    root = Table(read_toml(path), path)
    name = root.str("name", path.stem)
    description = root.str("description", "")
    t0, t1 = read_window(root)
    t = root.table("target")
    target_mass = t.float("mass", gt=0.0)
    target_velocity = t.vector("velocity", 3, ge=-MAX_SPEED, le=MAX_SPEED)
    t.done()
    s = root.table("servicers")
    unknown = sorted(set(s.data) - set(SERVICERS))
    if unknown:
        raise s.fail(unknown[0], f"unknown servicer: the cooperative scene has "
                                 f"{', '.join(SERVICERS)}")
    servicers = tuple(_servicer(s.table(n), n) for n in SERVICERS)
    s.done()
    if not any(sv.capture == 0.0 for sv in servicers):
        raise s.fail("a.capture", "at least one servicer must capture at t0 (capture = 0): "
                                  "the trace starts at the first instant of contact")
    c = root.table("contact")
    law = read_contact_law(c)
    for key in ("k_sx", "k_dx"):  # the preload's jaw angle is asin(P / (k L))
        if not law[key] > 0:
            raise c.fail(key, f"must be > 0 for a cooperative reference, got {law[key]:g}")
    c.done()
    f = root.table("friction")
    mu = f.float("mu_d", 0.3, gt=0.0, le=2.0)
    eps_v = f.float("eps_v", 1e-5, gt=0.0)
    f.done()
    r = root.table("reference")
    stem = r.str("stem", name)
    if not stem or any(ch in stem for ch in "/\\") or stem.startswith("."):
        raise r.fail("stem", f"must be a plain file name stem, got {stem!r}")
    r.done()
    root.done()
    return CoopScenario(
        path=path, name=name, description=description, t0=t0, t1=t1,
        target_mass=target_mass, target_velocity=target_velocity, servicers=servicers,
        k=(law["k_sx"], law["k_dx"]), c=(law["c_sx"], law["c_dx"]), mu=mu, eps_v=eps_v,
        stem=stem,
    )


def read_window(root: Table) -> tuple[float, float]:
    """``[window] t0, t1`` (s, t1 > t0), as every cooperative scenario has it."""
    w = root.table("window")
    t0, t1 = w.float("t0"), w.float("t1")
    if not t0 < t1:
        raise w.fail("t1", f"must be greater than t0 = {t0:g}, got {t1:g}")
    w.done()
    return t0, t1


def _servicer(t: Table, name: str) -> Servicer:
    """``[servicers.<name>]``: mass, velocity, ee_velocity, capture, preload."""
    servicer = Servicer(
        name=name,
        mass=t.float("mass", gt=0.0),
        velocity=t.vector("velocity", 3, ge=-MAX_SPEED, le=MAX_SPEED),
        ee_velocity=t.vector("ee_velocity", 3, ge=-MAX_SPEED, le=MAX_SPEED),
        capture=t.float("capture", 0.0, ge=0.0, lt=MAX_CAPTURE),
        preload=t.float("preload", 150.0, gt=0.0, le=1000.0),
    )
    t.done()
    return servicer

