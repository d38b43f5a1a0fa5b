"""The cooperative mission TOML (``model = "cooperative"``; docs/formats.md, "Cooperative
mission"): two servicers, each with its own approach, arm phase and separation burn, on the one
target of a cooperative LPM scenario (configs/coop.toml, docs/models.md "Assembly").

Read as the single mission's file is (:mod:`berthcli.mission.config`, whose section readers
``[orbit]``, ``[approach]``, ``[arm]``, ``[contact]`` it reuses), so a bad value is one line
naming the file, the table and the key. Each servicer's grapple point is its grasp point on the
target in the scenario (``r2``: the target's -y and +y bars of berthcli/multibody/coop.xml); the
scenario's world axes are the mission's body axes (:data:`.config.BODY_TO_LVLH`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from berthcli.errors import BerthError, is_file, show
from berthcli.io.config import find_config
from berthcli.io.coop_model import CoopModel, CoopServicer, is_cooperative_model, load_coop_model
from berthcli.io.tomlcheck import Table, read_toml
from berthcli.mission.config import (
    BODY_TO_LVLH,
    EPSILON_PAPER,
    MAX_RANGE_FRACTION,
    ApproachSettings,
    ArmSettings,
    ContactSettings,
    OrbitSettings,
    _check_samples,
    _check_two_body,
    _read_approach,
    _read_arm,
    _read_contact,
    _read_orbit,
)

KIND = "cooperative"  # the mission file's top-level model


@dataclass(frozen=True)
class CoopFlight:
    """One servicer's own part of the mission: its approach, arm phase, grasp preload, berthed
    and release poses and separation burn (body axes unless said LVLH)."""

    name: str  # the servicer's name in the scenario ([servicers.<name>])
    lpm: CoopServicer  # its lumped numbers
    ee_stowed: tuple[float, float, float]  # m, the ee's grasp point from the servicer, stowed
    preload: float  # N per clamp, held from the servicer's capture
    berthed: tuple[float, float, float]  # m, grapple point from the servicer when berthed
    release: tuple[float, float, float]  # m, the same at release
    approach: ApproachSettings
    arm: ArmSettings
    dv: tuple[float, float, float]  # m/s, LVLH, separation impulse
    burn_delay: float  # s after release

    @property
    def grapple_point(self) -> tuple[float, ...]:
        """The grapple point on the target (from its centre of mass): the scenario's r2."""
        return self.lpm.r2

    def stowed_distance(self, servicer_lvlh) -> float:
        """Stowed ee - grapple point distance, the servicer at ``servicer_lvlh``, target at 0."""
        r = np.asarray(servicer_lvlh, dtype=float)
        s, g = np.asarray(self.ee_stowed), np.asarray(self.grapple_point)
        with np.errstate(over="ignore"):
            return float(np.linalg.norm(r + BODY_TO_LVLH @ (s - g)))


@dataclass(frozen=True)
class MoveLimits:
    """A loaded move of both arms together (berthing or unberthing)."""

    max_speed: float  # m/s, each arm's set-point
    max_accel: float  # m/s^2
    dwell: float  # s at the end before the next phase
    output_dt: float


@dataclass(frozen=True)
class CoopMissionConfig:
    path: Path
    name: str
    description: str
    model: CoopModel  # the cooperative LPM scenario
    orbit: OrbitSettings
    epsilon: float
    contact: ContactSettings
    hold_dt: float  # s, output step between the first grasp's window and the second capture
    flights: tuple[CoopFlight, ...]  # in the scenario's servicer order
    berthing: MoveLimits
    unberthing: MoveLimits
    safe_distance: float
    max_time: float
    departure_dt: float


def is_cooperative_mission(path: Path | str) -> bool:
    """Whether a mission TOML is a cooperative one (``model = "cooperative"``)."""
    return read_toml(find_config(path)).get("model") == KIND


def load_coop_mission(path: Path | str) -> CoopMissionConfig:
    """Read and validate a cooperative mission TOML and the cooperative scenario it names."""
    path = find_config(path)
    root = Table(read_toml(path), path)
    name, description = root.str("name", path.stem), root.str("description", "")
    root.str("model", choices=(KIND,))
    scenario = root.path("scenario")
    if not is_file(scenario):
        raise root.fail("scenario", f"file not found: {scenario}")
    if not is_cooperative_model(scenario):
        raise root.fail("scenario", f"{scenario}: the cooperative mission runs a cooperative "
                                    "LPM scenario (model = \"cooperative\", configs/coop.toml)")
    model = load_coop_model(scenario)
    orbit = _read_orbit(root.table("orbit"))
    g = root.table("geometry")
    epsilon = g.float("epsilon", EPSILON_PAPER, gt=0.0)
    g.done()
    c = root.table("contact")
    hold_dt = c.float("hold_dt", 0.01, gt=0.0)
    contact = _read_contact(c)
    s = root.table("servicers")
    known = [sv.name for sv in model.servicers]
    if sorted(s.data) != sorted(known) or len(known) != 2:
        raise s.fail("", f"must name the scenario's two servicers ({', '.join(known)}) as "
                         f"[servicers.<name>], got {show(sorted(s.data))}")
    flights = tuple(_read_flight(s.table(sv.name), sv, orbit, epsilon) for sv in model.servicers)
    s.done()
    berthing = _read_limits(root.table("berthing"), 0.03, 0.002)
    unberthing = _read_limits(root.table("unberthing"), berthing.max_speed, berthing.max_accel)
    d = root.table("departure")
    safe = d.float("safe_distance", gt=epsilon)
    max_time = d.float("max_time", None, gt=0.0) or orbit.orbit().period
    dep_dt = d.float("output_dt", 5.0, gt=0.0)
    _check_samples(d, max_time, dep_dt, "max_time")
    _check_two_body(d, orbit, max_time, "max_time", "max_time")
    for f in flights:
        if not f.burn_delay < max_time:
            raise BerthError(f"{path}: [servicers.{f.name}.departure] burn_delay: must be less "
                             f"than [departure] max_time = {max_time:g} s, got {f.burn_delay:g}")
    d.done()
    root.done()
    return CoopMissionConfig(path, name, description, model, orbit, epsilon, contact, hold_dt,
                             flights, berthing, unberthing, safe, max_time, dep_dt)


def _read_flight(t: Table, sv: CoopServicer, orbit: OrbitSettings, eps: float) -> CoopFlight:
    """``[servicers.<name>]`` with its ``approach``, ``arm`` and ``departure`` tables."""
    ap = t.table("approach")
    approach = _read_approach(ap, orbit)
    arm = _read_arm(t.table("arm"))
    d = t.table("departure")
    flight = CoopFlight(
        name=sv.name, lpm=sv, ee_stowed=t.vector("ee_stowed", 3),
        preload=t.float("preload", gt=0.0), berthed=t.vector("berthed", 3),
        release=t.vector("release", 3), approach=approach, arm=arm, dv=d.vector("dv", 3),
        burn_delay=d.float("burn_delay", 0.0, ge=0.0),
    )  # fmt: skip
    d.done()
    t.done()
    _check_reach(flight, ap, orbit, eps)
    return flight


def _check_reach(f: CoopFlight, ap: Table, orbit: OrbitSettings, eps: float) -> None:
    """The approach stays where the linear relative motion holds, starts outside eps and aims
    inside it (as the single mission's)."""
    reach = MAX_RANGE_FRACTION * orbit.a * (1.0 - orbit.e)
    points = (("start", f.approach.start),
              *((f"waypoints[{i}]", w) for i, w in enumerate(f.approach.waypoints)))
    for key, point in points:
        if not math.hypot(*point) <= reach:
            raise ap.fail(key, f"{show(list(point))} is {math.hypot(*point):.4g} m from the "
                               f"target; the approach stays within {reach:.4g} m "
                               f"({MAX_RANGE_FRACTION:g} of the periapsis radius)")
    if not f.stowed_distance(f.approach.start) > eps:
        raise ap.fail("start", f"the stowed ee is {f.stowed_distance(f.approach.start):.4g} m "
                               f"from the grapple point, not beyond epsilon = {eps:g} m")
    d_last = f.stowed_distance(f.approach.waypoints[-1])
    if not d_last < eps:
        raise ap.fail("waypoints", f"the last waypoint must bring the stowed ee within epsilon = "
                                   f"{eps:g} m of the grapple point (it leaves {d_last:.4g} m), "
                                   "or the arm phase never starts")


def _read_limits(t: Table, speed: float, accel: float) -> MoveLimits:
    """``[berthing]`` or ``[unberthing]``: both arms' set-point limits, dwell, output step."""
    limits = MoveLimits(max_speed=t.float("max_speed", speed, gt=0.0),
                        max_accel=t.float("max_accel", accel, gt=0.0),
                        dwell=t.float("dwell", 0.0, ge=0.0),
                        output_dt=t.float("output_dt", 0.25, gt=0.0))
    t.done()
    return limits
