"""Mission TOML: load and validate the hybrid timeline's settings (paper Section 1).

Every value is read through :class:`berthcli.io.tomlcheck.Table`, so a bad value is one line naming
the file and the key (``configs/mission_leo.toml: [geometry] epsilon: must be > 0, got -1``).
Relative paths (the LPM ``scenario``) resolve against the mission file's folder. SI units.

Frames and axes
---------------
Orbital quantities (``[approach]`` positions, ``[departure] dv``) are in the target's LVLH frame
(:mod:`berthcli.mission.orbits`: x = V-bar, y = -H, z = R-bar towards the centre). Contact-side
geometry (``[geometry]``, ``[arm] capture_velocity``, ``[berthing]``, ``[unberthing]``) is in the
LPM's body axes (docs/models.md: x the clamp normal, y, z tangential), with y the approach axis from
the chaser towards the target. Both spacecraft are assumed to hold an LVLH-pointing attitude,
so the two frames differ by the constant rotation :data:`BODY_TO_LVLH`: body y = LVLH x (the
chaser approaches along +V-bar from behind), body x = LVLH y, body z = -LVLH z (radial, up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from berthcli.errors import BerthError, is_file, show
from berthcli.io.config import Scenario, find_config, load_scenario
from berthcli.io.tomlcheck import Table, read_toml
from berthcli.mission.orbits import BODIES, FRAMES, MAX_SEMI_MAJOR_AXIS, Body, Orbit, get_body
from berthcli.mission.relative_motion import MODELS, two_body_span_problem

BODY_TO_LVLH = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
"""Rotation taking LPM body-axis components to LVLH components (a proper rotation, det = +1)."""

EPSILON_PAPER = 3.603  # m, the paper's switch distance (Section 1, from the authors' [13-15])
MAX_CORRECTIONS = 100  # re-targeting burns per approach leg
MAX_RANGE_FRACTION = 0.01  # of the periapsis radius: the farthest start or waypoint (HCW/YA)
MAX_PHASE_SAMPLES = 1_000_000  # output samples of one phase (a too fine output_dt is a typo)


@dataclass(frozen=True)
class OrbitSettings:
    """Target orbit and relative-motion models of the orbital phases."""

    body: Body
    a: float  # m
    e: float
    theta0: float  # rad, true anomaly at t = 0
    model: str  # guidance model: "hcw" | "ya"
    truth: str  # dynamics the spacecraft follow between burns: "hcw" | "ya" | "two-body"
    frame: str  # output frame: "lvlh" | "hill"

    def orbit(self) -> Orbit:
        return Orbit(self.a, self.e, self.theta0, self.body)


@dataclass(frozen=True)
class Geometry:
    """Where the ee tip and the grapple point sit (body axes) and the switch distance."""

    grapple_point: tuple[float, float, float]  # m, from the target's centre of mass
    ee_stowed: tuple[float, float, float]  # m, ee tip from the chaser's centre of mass, stowed
    epsilon: float  # m, ee-grapple distance of the switch to the arm phase


@dataclass(frozen=True)
class ApproachSettings:
    start: tuple[float, float, float]  # m, LVLH, chaser at t = 0 (a hold point)
    waypoints: tuple[tuple[float, float, float], ...]  # m, LVLH hold points
    leg_times: tuple[float, ...] | None  # s, one per waypoint (None: period / 8)
    hold_times: tuple[float, ...]  # s
    corrections: int
    sample_dt: float  # s, output step of the orbital trajectory


@dataclass(frozen=True)
class ArmSettings:
    max_speed: float  # m/s, ee speed relative to the chaser
    max_accel: float  # m/s^2
    capture_velocity: tuple[float, float, float]  # m/s, ee relative to the target at contact
    output_dt: float


@dataclass(frozen=True)
class ContactSettings:
    duration: float  # s, the LPM contact window
    output_dt: float


@dataclass(frozen=True)
class MoveSettings:
    """A set-point move of the loaded arm (berthing or unberthing)."""

    grapple: tuple[float, float, float]  # m, body axes: grapple point from the chaser at the end
    max_speed: float
    max_accel: float
    dwell: float  # s at the end position before the next phase
    output_dt: float


@dataclass(frozen=True)
class DepartureSettings:
    dv: tuple[float, float, float]  # m/s, LVLH, separation impulse on the chaser
    burn_delay: float  # s after release
    safe_distance: float  # m, ee-grapple distance that ends the mission
    max_time: float  # s after release
    output_dt: float


@dataclass(frozen=True)
class MonteCarloSettings:
    """Approach dispersions of ``berth mission --monte-carlo`` (1-sigma, independent, Gaussian).

    Defaults, chosen as a GNC engineer's first budget for a V-bar approach from a 100 m hold
    point with relative navigation: hold-point knowledge 1 m per axis and 1 mm/s per axis (LVLH),
    thruster execution 2 % in magnitude and 1 deg in pointing per burn, and the arm's capture
    tracking 0.5 mm/s per axis in the end-effector's velocity relative to the target (body axes).
    """

    position_sigma: float = 1.0  # m, per LVLH axis, of the chaser at t = 0
    velocity_sigma: float = 1.0e-3  # m/s, per LVLH axis, at t = 0
    burn_magnitude_sigma: float = 0.02  # relative, per burn
    burn_pointing_sigma: float = math.radians(1.0)  # rad, per burn
    capture_velocity_sigma: float = 5.0e-4  # m/s, per body axis, ee relative to the target


@dataclass(frozen=True)
class MissionConfig:
    path: Path
    name: str
    description: str
    scenario: Scenario
    orbit: OrbitSettings
    geometry: Geometry
    approach: ApproachSettings
    arm: ArmSettings
    contact: ContactSettings
    berthing: MoveSettings
    unberthing: MoveSettings
    departure: DepartureSettings
    monte_carlo: MonteCarloSettings = MonteCarloSettings()
    contact_model: str = "paper"  # the LPM of the contact phase: "paper" | "extended"
    params: Path | None = None  # the parameter file applied to the scenario, when one is

    def with_params(self, path: Path | str) -> MissionConfig:
        """This mission with a parameter file applied to its LPM scenario: the contact phase
        runs the file's model (its arm section decides: [arm] paper, [extended] extended) with
        free-running clamps; berthing and unberthing keep the paper LPM (the model with the
        arm's commanded set-point), its arm the file's [arm] when it has one."""
        from dataclasses import replace

        from berthcli.io.param_files import load_params, model_for

        pf = load_params(path)
        scenario = self.scenario.with_params(pf)
        model = model_for(pf, None, scenario)
        if model == "extended" and scenario.extended is None:
            raise BerthError(f"{pf.path}: an extended-model file, and the mission's scenario "
                             f"{self.scenario.path} has no [extended] section to apply it to")
        return replace(self, scenario=scenario, contact_model=model, params=pf.path)

    def stowed_distance(self, chaser_lvlh: Any) -> float:
        """ee-grapple distance with the chaser centre at ``chaser_lvlh`` and the target at the
        LVLH origin, arm stowed (the distance of the orbital phase, see :mod:`.timeline`)."""
        r = np.asarray(chaser_lvlh, dtype=float)
        g = np.asarray(self.geometry.grapple_point)
        s = np.asarray(self.geometry.ee_stowed)
        with np.errstate(over="ignore"):  # a geometry of 1e300 m: inf, refused by the caller
            return float(np.linalg.norm(r + BODY_TO_LVLH @ (s - g)))


# --------------------------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------------------------
def _vectors(t: Table, key: str) -> tuple[tuple[float, float, float], ...]:
    """A non-empty list of (x, y, z) lists, each number finite."""
    value = t.raw(key)
    if not isinstance(value, list) or not value:
        raise t.fail(key, f"must be a non-empty list of [x, y, z] positions, got {show(value)}")
    out = []
    for i, item in enumerate(value):
        name = f"{key}[{i}]"
        out.append(Table({name: item}, t.file, t.section).vector(name, 3))
    return tuple(out)


def _per_leg(t: Table, key: str, n: int, default: Any, positive: bool) -> tuple[float, ...] | None:
    """A number (the same for every leg) or a list of ``n`` numbers, > 0 or >= 0."""
    value = t.raw(key, default)
    if value is None:
        return None
    if not isinstance(value, list):
        one = Table({key: value}, t.file, t.section)
        v = one.float(key, gt=0.0) if positive else one.float(key, ge=0.0)
        return (v,) * n
    if len(value) != n:
        raise t.fail(key, f"must be a number or a list of {n} numbers (one per waypoint), "
                          f"got {len(value)}")
    out = []
    for i, v in enumerate(value):
        name = f"{key}[{i}]"
        one = Table({name: v}, t.file, t.section)
        out.append(one.float(name, gt=0.0) if positive else one.float(name, ge=0.0))
    return tuple(out)


def _check_samples(t: Table, span: float, dt: float, over: str, key: str = "output_dt") -> None:
    """Refuse a sample step giving more than :data:`MAX_PHASE_SAMPLES` samples over ``over``."""
    if not span / dt <= MAX_PHASE_SAMPLES:
        raise t.fail(key, f"{dt:g} s over {over} = {span:g} s is {span / dt:.3g} output "
                          f"samples; at most {MAX_PHASE_SAMPLES:,} per phase")


def _check_two_body(t: Table, orbit: OrbitSettings, span: float, over: str, key: str) -> None:
    """Refuse a phase the two-body truth could not propagate within its bound (the work grows
    with the orbits flown, :data:`berthcli.mission.relative_motion.MAX_TWO_BODY_ORBITS`)."""
    if orbit.truth == "two-body":
        why = two_body_span_problem(orbit.orbit(), span)
        if why is not None:
            raise t.fail(key, f"{over}: {why}")


def load_mission(path: Path | str) -> MissionConfig:
    """Read and validate a mission TOML (a relative path found as
    :func:`berthcli.io.config.find_config` says); the LPM scenario it names is loaded and
    checked too."""
    path = find_config(path)
    data = read_toml(path)
    if "scenario" not in data and {"masses", "window"} <= set(data):
        raise BerthError(f"{path}: this is a scenario file (the LPM case: [masses], [window]); "
                         "mission wants a mission file, e.g. configs/mission_leo.toml, whose "
                         "scenario key names the scenario")
    if data.get("model") == "cooperative":
        raise BerthError(f"{path}: a cooperative mission (model = \"cooperative\"): berth "
                         "mission runs it as one mission, without --monte-carlo or --params")
    root = Table(data, path)
    name = root.str("name", path.stem)
    description = root.str("description", "")
    scenario = _read_scenario(root)
    orbit = _read_orbit(root.table("orbit"))
    geometry = _read_geometry(root.table("geometry"))
    ap = root.table("approach")
    approach = _read_approach(ap, orbit)
    arm = _read_arm(root.table("arm"))
    contact = _read_contact(root.table("contact"))
    berthing = _read_move(root.table("berthing"), 0.5 * arm.max_speed, 0.5 * arm.max_accel)
    unberthing = _read_move(root.table("unberthing"), berthing.max_speed, berthing.max_accel)
    departure = _read_departure(root.table("departure"), orbit, geometry)
    mc = _read_monte_carlo(root)
    params = root.path("params") if root.has("params") else None
    if params is not None and not is_file(params):
        raise root.fail("params", f"file not found: {params}")
    root.done()
    cfg = MissionConfig(
        path=path, name=name, description=description, scenario=scenario, orbit=orbit,
        geometry=geometry, approach=approach, arm=arm, contact=contact, berthing=berthing,
        unberthing=unberthing, departure=departure, monte_carlo=mc,
    )  # fmt: skip
    _check_approach(cfg, ap)
    return cfg if params is None else cfg.with_params(params)


def _read_scenario(root: Table) -> Scenario:
    """The LPM scenario the mission's contact phase runs: the paper's model, a held grasp."""
    scenario_path = root.path("scenario")
    if not is_file(scenario_path):
        raise root.fail("scenario", f"file not found: {scenario_path}")
    scenario = load_scenario(scenario_path)
    if scenario.model != "paper":
        raise root.fail("scenario", f"{scenario_path}: the mission runs the paper's LPM "
                                    f"(model = \"paper\"), got {scenario.model!r}")
    if not (scenario.contact.hold_sx > 0 and scenario.contact.hold_dx > 0):
        raise root.fail("scenario", f"{scenario_path}: [contact] hold_sx and hold_dx must be > 0 "
                                    "(the grasp preload of the held penetration)")
    return scenario


def _read_orbit(o: Table) -> OrbitSettings:
    """``[orbit]``: the central body, the target's orbit and the relative-motion models."""
    body_name = o.str("body", choices=tuple(BODIES))
    mu = o.float("mu", None, gt=0.0)
    body = get_body(body_name, mu=mu)
    if o.has("a") == o.has("altitude"):
        raise o.fail("a", "give exactly one of a (semi-major axis, m) and altitude (m above the "
                          f"{body.name}'s radius)")
    a = (o.float("a", gt=0.0, le=MAX_SEMI_MAJOR_AXIS) if o.has("a")
         else body.radius + o.float("altitude", gt=0.0, le=MAX_SEMI_MAJOR_AXIS))
    e = o.float("e", 0.0, ge=0.0, lt=1.0)
    if not a * (1.0 - e) > body.radius:
        key = "a" if o.has("a") else "altitude"
        raise o.fail(key, f"periapsis a(1-e) = {a * (1 - e) / 1e3:g} km is not above the "
                          f"{body.name}'s radius {body.radius / 1e3:g} km")
    model = o.str("model", choices=("hcw", "ya"))
    orbit = OrbitSettings(
        body=body, a=a, e=e, theta0=o.float("theta0", 0.0), model=model,
        truth=o.str("truth", model, choices=MODELS),
        frame=o.str("frame", "lvlh", choices=FRAMES),
    )  # fmt: skip
    o.done()
    return orbit


def _read_geometry(g: Table) -> Geometry:
    """``[geometry]``: the grapple point, the stowed end-effector and the switch distance eps."""
    geometry = Geometry(
        grapple_point=g.vector("grapple_point", 3),
        ee_stowed=g.vector("ee_stowed", 3),
        epsilon=g.float("epsilon", EPSILON_PAPER, gt=0.0),
    )
    g.done()
    return geometry


def _read_approach(ap: Table, orbit: OrbitSettings) -> ApproachSettings:
    """``[approach]``: the start, the hold points and the legs between them."""
    start = ap.vector("start", 3)
    waypoints = _vectors(ap, "waypoints")
    approach = ApproachSettings(
        start=start,
        waypoints=waypoints,
        leg_times=_per_leg(ap, "leg_times", len(waypoints), None, positive=True),
        hold_times=_per_leg(ap, "hold_times", len(waypoints), 0.0, positive=False),
        corrections=ap.int("corrections", 3, ge=0, le=MAX_CORRECTIONS),
        sample_dt=ap.float("sample_dt", 5.0, gt=0.0),
    )
    legs = approach.leg_times or (orbit.orbit().period / 8,) * len(waypoints)
    _check_samples(ap, sum(legs) + sum(approach.hold_times), approach.sample_dt,
                   "the legs and holds", key="sample_dt")
    _check_two_body(ap, orbit, sum(legs) + sum(approach.hold_times), "the legs and holds",
                    "leg_times" if ap.has("leg_times") else "hold_times")
    ap.done()
    return approach


def _read_arm(arm_t: Table) -> ArmSettings:
    """``[arm]``: the arm phase's speed and acceleration limits and the capture velocity."""
    arm = ArmSettings(
        max_speed=arm_t.float("max_speed", gt=0.0),
        max_accel=arm_t.float("max_accel", gt=0.0),
        capture_velocity=arm_t.vector("capture_velocity", 3, [0.0, 0.0, 0.0]),
        output_dt=arm_t.float("output_dt", 1.0, gt=0.0),
    )
    if math.hypot(*arm.capture_velocity) > arm.max_speed:
        raise arm_t.fail("capture_velocity", f"its magnitude must not exceed max_speed = "
                                             f"{arm.max_speed:g} m/s")
    arm_t.done()
    return arm


def _read_contact(c: Table) -> ContactSettings:
    """``[contact]``: how long the LPM's contact phase runs and its output step."""
    contact = ContactSettings(duration=c.float("duration", 0.025, gt=0.0),
                              output_dt=c.float("output_dt", 1e-4, gt=0.0))
    if contact.output_dt > contact.duration:
        raise c.fail("output_dt", f"must not exceed duration = {contact.duration:g} s")
    _check_samples(c, contact.duration, contact.output_dt, "duration")
    c.done()
    return contact


def _read_move(t: Table, default_speed: float, default_accel: float) -> MoveSettings:
    """``[berthing]`` or ``[unberthing]``: the grapple position the arm's set point moves to,
    the move's limits (default: the ones given) and the dwell after it."""
    move = MoveSettings(
        grapple=t.vector("grapple", 3),
        max_speed=t.float("max_speed", default_speed, gt=0.0),
        max_accel=t.float("max_accel", default_accel, gt=0.0),
        dwell=t.float("dwell", 0.0, ge=0.0),
        output_dt=t.float("output_dt", 0.25, gt=0.0),
    )
    t.done()
    return move


def _read_departure(d: Table, orbit: OrbitSettings, geometry: Geometry) -> DepartureSettings:
    """``[departure]``: the separation burn and how far and long the chaser is followed."""
    departure = DepartureSettings(
        dv=d.vector("dv", 3),
        burn_delay=d.float("burn_delay", 0.0, ge=0.0),
        safe_distance=d.float("safe_distance", gt=0.0),
        max_time=d.float("max_time", None, gt=0.0) or orbit.orbit().period,
        output_dt=d.float("output_dt", 5.0, gt=0.0),
    )
    _check_samples(d, departure.max_time, departure.output_dt, "max_time")
    _check_two_body(d, orbit, departure.max_time, "max_time", "max_time")
    if not departure.burn_delay < departure.max_time:
        raise d.fail("burn_delay", f"must be less than max_time = {departure.max_time:g} s, got "
                                   f"{departure.burn_delay:g}")
    if not departure.safe_distance > geometry.epsilon:
        raise d.fail("safe_distance", f"must be greater than epsilon = {geometry.epsilon:g} m, "
                                      f"got {departure.safe_distance:g}")
    d.done()
    return departure


def _read_monte_carlo(root: Table) -> MonteCarloSettings:
    """``[monte_carlo]`` (optional): the dispersions of ``berth mission --monte-carlo``."""
    mc = MonteCarloSettings()
    if not root.has("monte_carlo"):
        return mc
    m = root.table("monte_carlo")
    mc = MonteCarloSettings(**{
        key: m.float(key, getattr(mc, key), ge=0.0)
        for key in ("position_sigma", "velocity_sigma", "burn_magnitude_sigma",
                    "capture_velocity_sigma")},
        burn_pointing_sigma=math.radians(m.float(
            "burn_pointing_sigma_deg", math.degrees(mc.burn_pointing_sigma), ge=0.0,
            le=90.0)))
    m.done()
    return mc


def _check_approach(cfg: MissionConfig, ap: Table) -> None:
    """The approach stays where the relative-motion models hold, starts outside eps and aims
    inside it."""
    o, eps = cfg.orbit, cfg.geometry.epsilon
    reach = MAX_RANGE_FRACTION * o.a * (1.0 - o.e)
    start, waypoints = cfg.approach.start, cfg.approach.waypoints
    for key, point in (("start", start), *((f"waypoints[{i}]", w) for i, w in
                                            enumerate(waypoints))):
        if not math.hypot(*point) <= reach:
            raise ap.fail(key, f"{show(list(point))} is {math.hypot(*point):.4g} m from the "
                               f"target; the approach stays within {reach:.4g} m "
                               f"({MAX_RANGE_FRACTION:g} of the periapsis radius: the guidance's "
                               "linearised relative motion holds for distances much smaller than "
                               "the orbit's)")
    d0 = cfg.stowed_distance(start)
    if not d0 > eps:
        raise ap.fail("start", f"the stowed ee is {d0:.4g} m from the grapple point, not beyond "
                               f"epsilon = {eps:g} m")
    d_last = cfg.stowed_distance(waypoints[-1])
    if not d_last < eps:
        raise ap.fail("waypoints", f"the last waypoint must bring the stowed ee within epsilon = "
                                   f"{eps:g} m of the grapple point (it leaves "
                                   f"{d_last:.4g} m), or the arm phase never starts")
