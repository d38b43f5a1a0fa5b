"""The cooperative mission: two servicers, two approaches, two captures, cooperative berthing and
release (the paper's future work; docs/formats.md "Cooperative mission", docs/models.md "Assembly").

Each servicer flies its own approach and arm phase as the single mission's chaser does
(:mod:`berthcli.mission.timeline`): guided V-bar approach (HCW / Yamanaka-Ankersen per the
orbit), the switch where its stowed ee comes within eps of its grapple point (root finding), a
station-keeping hold and the quintic arm move to first contact. The approaches differ, so the
two captures happen at different instants, t_1 < t_2. The mission's phases, in time:

``approach``
    Both servicers in their own approach or arm phase, up to the first capture t_1.
``contact_first``
    [t_1, t_2]: the composed LPM (:func:`berthcli.models.assembly.compose`, the compiled bundle
    run by :func:`berthcli.integrate.driver.run`, as ``berth simulate`` runs a cooperative
    scenario) of the first servicer, its end-effector and the target; the second servicer
    finishes its arm phase meanwhile. Its grasp must be in stick before t_2.
``contact_both``
    [t_2, t_2 + [contact] duration]: the composed LPM of both servicers on the target, the first
    grasp carried in stick (its arm's and grasp's deformations kept), the second captured at
    t_2 with its arm and grasp at rest. Must end with both grasps stuck.
``berthing``, ``unberthing``, ``departure``
    :mod:`berthcli.mission.coop_berthing`.

Clamps. The composed LPM is trace-driven; here each grasp's clamp forces are its servicer's
preload F_pre **held** from its capture on (F_pre on each clamp, so N = 2 F_pre and X_n = 0;
zero before the capture): :func:`held_clamps`, the one function to swap for free-running jaws.
The clamps are held, not free-running; the grasp's normal relative motion is then not held by
any contact force (only its rotational spring-damper K_g, C_g acts), as in ``berth simulate`` on
a trace whose penetrations are constant.

Frames: the scenario's world axes are the mission's body axes; LVLH = R body
(:data:`.config.BODY_TO_LVLH`). States are (n, 30): r, v (LVLH) of servicer_<a>, servicer_<b>,
target, ee_<a>, ee_<b> (the composed LPM's body order). An ee's state is its grasp point's up
to its capture, then moved with the composed LPM's recorded point (the whole end-effector's
centre of mass, the arm's links included: :meth:`berthcli.models.assembly.Assembly.channels`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from berthcli.errors import BerthError, ComputationError
from berthcli.mission.config import BODY_TO_LVLH
from berthcli.mission.coop_config import CoopFlight, CoopMissionConfig
from berthcli.mission.dynamics import Hold, Quintic, bounded_move, move_duration
from berthcli.mission.guidance import hold_velocity, plan_approach
from berthcli.mission.orbits import Orbit
from berthcli.mission.records import BurnRecord, Segment
from berthcli.mission.relative_motion import Propagator
from berthcli.mission.timeline import MAX_MOVE_S, _crossing, _grid

Array = NDArray[np.float64]
R = BODY_TO_LVLH
N_BODIES = 5


@dataclass(frozen=True)
class CoopEvent:
    """A switch of one servicer's phase (``servicer``) or of the mission's (None)."""

    t: float
    servicer: str | None
    phase_from: str | None
    phase_to: str | None
    reason: str
    state: Array  # (30,)
    distance: tuple[float, float]  # each servicer's ee - grapple point distance, m
    momentum: Array  # (3,) N s, all five bodies


@dataclass
class CoopResult:
    config: CoopMissionConfig
    segments: list[Segment]
    events: list[CoopEvent]
    burns: list[BurnRecord]
    masses: tuple[float, ...]  # the five bodies'
    captures: dict[str, float]  # each servicer's capture instant
    order: tuple[str, str]  # the servicers by capture
    jit_s: float = 0.0
    warnings: list[str] = field(default_factory=list)
    slips: list[dict] = field(default_factory=list)
    neglected: dict[str, dict[str, float]] = field(default_factory=dict)

    def segment(self, phase: str) -> Segment:
        return next(s for s in self.segments if s.phase == phase)


def masses_of(cfg: CoopMissionConfig) -> tuple[float, ...]:
    """The five bodies' masses in the state's order (module docstring)."""
    m = cfg.model
    return (*(s.mass for s in m.servicers), m.target_mass, *(s.ee_mass for s in m.servicers))


def momentum(x: Array, masses: tuple[float, ...]) -> Array:
    """Total linear momentum (n, 3) of the five bodies, N s (LVLH)."""
    x = np.atleast_2d(x)
    return sum(m * x[:, 6 * i + 3:6 * i + 6] for i, m in enumerate(masses))


def distances(x: Array, cfg: CoopMissionConfig) -> Array:
    """(n, 2): each servicer's ee grasp point to its grapple point on the target."""
    x = np.atleast_2d(x)
    out = [np.linalg.norm(x[:, 18 + 6 * i:21 + 6 * i] - x[:, 12:15] - R @ f.grapple_point,
                          axis=1) for i, f in enumerate(cfg.flights)]
    return np.column_stack(out)


# --------------------------------------------------------------------------------------------
# one servicer's approach and arm phase
# --------------------------------------------------------------------------------------------
@dataclass
class Track:
    """One servicer's flight to first contact: the approach's samples up to the eps crossing
    ``t_s``, the station-keeping hold and the arm's quintic to ``t_cap``. :meth:`at` gives the
    servicer's and its ee's LVLH states (6 + 6) at any time in [0, t_cap]."""

    flight: CoopFlight
    prop: Propagator
    t_plan: Array
    x_plan: Array
    t_s: float
    hold: Hold
    move: Quintic
    s_l: Array  # stowed ee (grasp point) from the servicer, LVLH
    early: Quintic | None = None  # the arm's move before it was re-aimed (:func:`retarget`)

    @property
    def t_cap(self) -> float:
        return self.move.t1

    def at(self, t: float) -> tuple[Array, Array]:
        if t < self.t_s:
            k = max(int(np.searchsorted(self.t_plan, t, side="right")) - 1, 0)
            x = self.x_plan[k] if t == self.t_plan[k] else self.prop(
                self.x_plan[k], float(self.t_plan[k]), np.array([t]))[0]
            return x, np.concatenate([x[:3] + self.s_l, x[3:]])
        r1, v1, _ = (q[0] for q in self.hold(t))
        move = self.early if self.early is not None and t < self.move.t0 else self.move
        rho, rho_d, _ = (q[0] for q in move(t))
        return np.concatenate([r1, v1]), np.concatenate([r1 + rho, v1 + rho_d])

    def times(self, t_end: float, arm_dt: float) -> Array:
        """Its own output samples in [0, min(t_end, t_cap)]."""
        arm = _grid(self.t_s, self.t_cap, arm_dt, f"[servicers.{self.flight.name}.arm] "
                                                 "output_dt")
        ts = np.concatenate([self.t_plan, arm])
        return ts[ts <= t_end]


def fly(cfg: CoopMissionConfig, f: CoopFlight, orbit: Orbit, prop: Propagator,
        burns: list[BurnRecord], note: Callable[..., None]) -> Track:
    """Plan and fly one servicer's approach to the eps crossing and its arm phase (the single
    mission's :func:`berthcli.mission.timeline._approach` and ``_arm``, per servicer)."""
    ap, model, where = f.approach, cfg.orbit.model, f"{cfg.path}: [servicers.{f.name}"
    s_l, g_l = R @ np.asarray(f.ee_stowed), R @ np.asarray(f.grapple_point)
    x0 = np.concatenate([ap.start, hold_velocity(model, orbit, 0.0, ap.start)])
    try:
        plan = plan_approach(model, orbit, x0, ap.waypoints, t0=0.0, leg_times=ap.leg_times,
                             hold_times=ap.hold_times, corrections=ap.corrections,
                             frame="lvlh", truth=cfg.orbit.truth, sample_dt=ap.sample_dt)
    except BerthError as exc:
        raise BerthError(f"{where}.approach]: {exc}") from None
    eps = cfg.epsilon
    d_plan = np.linalg.norm(plan.states[:, :3] + s_l - g_l, axis=1)
    inside = np.nonzero(d_plan < eps)[0]
    if inside.size == 0:
        raise ComputationError(f"approach of {f.name}: the ee-grapple distance never fell below "
                               f"eps = {eps:g} m (closest {d_plan.min():.4g} m)")
    k = int(inside[0])
    ta, xa = float(plan.t[k - 1]), plan.states[k - 1]

    def gap(tt: float) -> float:
        return float(np.linalg.norm(prop(xa, ta, np.array([tt]))[0][:3] + s_l - g_l)) - eps

    t_s = ta if gap(ta) <= 0.0 else _crossing(gap, ta, float(plan.t[k]), f"approach of {f.name}",
                                              f"eps = {eps:g} m")
    chaser_s = prop(xa, ta, np.array([t_s]))[0] if t_s > ta else xa.copy()
    burns += [BurnRecord(b.t, f"approach_{f.name}", b.kind, np.asarray(b.dv_executed))
              for b in plan.burns if b.t <= t_s]
    hold = Hold(model, orbit, t_s, chaser_s[:3])
    dv_hold = hold(t_s)[1][0] - chaser_s[3:]
    burns.append(BurnRecord(t_s, f"arm_{f.name}", "hold", dv_hold))
    v_cap = R @ np.asarray(f.arm.capture_velocity)

    def goal(t1: float):
        r1, v1, a1 = (q[0] for q in hold(t1))
        return g_l - r1, -v1 + v_cap, -a1

    if not move_duration(float(np.linalg.norm(goal(t_s)[0] - s_l)), f.arm.max_speed,
                         f.arm.max_accel) <= MAX_MOVE_S:
        raise BerthError(f"{where}.arm] max_speed, max_accel: the move would take more than "
                         f"{MAX_MOVE_S:g} s")
    move = bounded_move(t_s, s_l, np.zeros(3), goal, f.arm.max_speed, f.arm.max_accel)
    track = Track(f, prop, np.append(plan.t[:k], t_s), np.vstack([plan.states[:k], chaser_s]),
                  t_s, hold, move, s_l)
    note(0.0, f.name, None, "approach", f"{f.name}: holding at {list(ap.start)} m (LVLH)")
    note(t_s, f.name, "approach", "arm", f"{f.name}: ee-grapple distance fell below eps = "
         f"{eps:g} m (root finding); brakes to hold station (|dv| = "
         f"{np.linalg.norm(dv_hold) * 1e3:.3g} mm/s), the arm deploys")
    return track


def _goal(tr: Track, target: Callable[[float], tuple[Array, Array, Array]]):
    """The arm's moving goal: the grapple point on a target moving as ``target(t)`` (r, v, a,
    LVLH), relative to the holding servicer, reached with the capture velocity."""
    f = tr.flight
    g_l, v_cap = R @ np.asarray(f.grapple_point), R @ np.asarray(f.arm.capture_velocity)

    def goal(t1: float):
        r1, v1, a1 = (q[0] for q in tr.hold(t1))
        rt, vt, at = target(t1)
        return rt + g_l - r1, vt - v1 + v_cap, at - a1

    return goal


def retarget(tr: Track, t1: float, target: Callable[[float], tuple[Array, Array, Array]]
             ) -> Track:
    """The second servicer's arm re-aimed at the first capture t1 onto the grapple point of the
    target as it moves once grasped (``target``): a new quintic from the arm's state at t1 (or
    from stowed at its eps switch, if later) arriving when the planned move did, lengthened by
    2 % steps only if the correction would break the arm's bounds."""
    f = tr.flight
    goal = _goal(tr, target)
    if tr.t_s >= t1:
        t0, start, early = tr.t_s, (tr.s_l, np.zeros(3), np.zeros(3)), None
    else:
        t0, start, early = t1, tuple(q[0] for q in tr.move(t1)), tr.move
    T = tr.move.t1 - t0
    while T <= MAX_MOVE_S:
        q = Quintic.fit(t0, T, *start, *goal(t0 + T))
        v_peak, a_peak = q.peaks()
        if v_peak <= f.arm.max_speed * (1 + 1e-9) and a_peak <= f.arm.max_accel * (1 + 1e-9):
            return replace(tr, move=q, early=early)
        T *= 1.02
    raise ComputationError(  # pragma: no cover - a correction of millimetres
        f"arm of {f.name}: no re-aimed move within its bounds in {MAX_MOVE_S:g} s")


def note_capture(tr: Track, note: Callable[..., None], aimed: str = "") -> None:
    f = tr.flight
    note(tr.t_cap, f.name, "arm", "contact", f"{f.name}: end-effector at the grapple point "
         f"(first contact, capture) after {tr.t_cap - tr.t_s:.4g} s of arm phase{aimed}")


# --------------------------------------------------------------------------------------------
# the clamps and the composed LPM
# --------------------------------------------------------------------------------------------
def held_clamps(law: tuple[float, float, float, float], preload: float, capture: float,
                t0: float, t1: float) -> tuple:
    """One grasp's clamp source on [t0, t1]: the preload held from ``capture`` on (F_pre on each
    clamp, X_n = 0, zero before), as the penetration table of eq. (2) the composed LPM reads
    (k_sx, c_sx, k_dx, c_dx, times, pen (n, 2), pen_rate (n, 2)). The one function to replace by
    free-running jaws."""
    k_sx, _, k_dx, _ = law
    held = [preload / k_sx, preload / k_dx]
    if capture <= t0:
        pen_t, pen = np.array([t0, max(t1, t0 + 1e-9)]), np.array([held, held])
    else:
        pen_t = np.array([t0, capture, capture, max(t1, capture + 1e-9)])
        pen = np.array([[0.0, 0.0], [0.0, 0.0], held, held])
    return (*law, pen_t, pen, np.zeros_like(pen))


def lpm_model(cfg: CoopMissionConfig, names: tuple[str, ...]):
    """The scenario's composed LPM of the servicers ``names`` (in the scenario's order)."""
    from berthcli.fit.coop import assembly_of

    m = cfg.model
    return assembly_of(replace(m, servicers=tuple(s for s in m.servicers if s.name in names)))


def run_lpm(cfg: CoopMissionConfig, names: tuple[str, ...], y0: Array, t: Array,
            captures: dict[str, float]) -> tuple[Array, dict, float, float]:
    """The composed LPM of ``names`` from y0 over t (compiled bundle), each grasp's clamps from
    :func:`held_clamps`: states, stats, wall time of the run, and of compiling it."""
    from berthcli.integrate import assembled, driver

    m = cfg.model
    a = lpm_model(cfg, names)
    clamps = [held_clamps(m.law, f.preload, captures[f.name], float(t[0]), float(t[-1]))
              for f in cfg.flights if f.name in names]
    bundle, p, pen_t, pen_d, pen_r = assembled.compiled_inputs(a, clamps, float(t[0]))
    start = time.perf_counter()
    driver.run(p, y0, t[:2], pen_t, pen_d, pen_r, model=bundle)  # compile (or load) first
    jit = time.perf_counter() - start
    start = time.perf_counter()
    y, stats = driver.run(p, y0, t, pen_t, pen_d, pen_r, rtol=m.rtol, atol=m.atol,
                          max_step=m.max_step, model=bundle)
    return y, stats, time.perf_counter() - start, jit


def grasp_watch(cfg: CoopMissionConfig, names: tuple[str, ...], y: Array,
                t: Array) -> dict[str, dict]:
    """Each grasp's tangential slip speed and friction force over a composed run: peak friction
    (N), its static capacity mu_s N, and the last instant it slipped (|v_t| > eps_v), from the
    reference form's friction (:meth:`berthcli.models.assembly.Assembly.friction`) with the
    modes read from the slip speeds."""
    from berthcli.models.params import SLIP, STICK

    a, m = lpm_model(cfg, names), cfg.model
    flights = [f for f in cfg.flights if f.name in names]
    out = {f.name: {"peak_friction_N": 0.0, "static_capacity_N": 2 * m.mu_s * f.preload,
                    "last_slip_t": None, "stuck_from_t": float(t[0]), "slip_end": 0.0}
           for f in flights}
    n = np.array([2 * f.preload for f in flights])
    for k in range(t.size):
        v = [a.contact_velocity(y[k], g) for g in range(len(flights))]
        speed = [float(np.hypot(vg[1], vg[2])) for vg in v]
        modes = np.array([STICK if s <= m.eps_v else SLIP for s in speed])
        fric = a.friction(y[k], modes, n, np.zeros(len(flights)), 0.0)[1]
        for g, f in enumerate(flights):
            w = out[f.name]
            w["peak_friction_N"] = max(w["peak_friction_N"], float(np.hypot(*fric[g])))
            w["slip_end"] = speed[g]
            if speed[g] > m.eps_v:
                w["last_slip_t"] = float(t[k])
                w["stuck_from_t"] = float(t[min(k + 1, t.size - 1)])
    return out


def to_lvlh(a, y: Array, anchor: Array, rec0: Array) -> Array:
    """LPM states (n, 12 B) -> LVLH (n, 6 B) of the bodies' recorded points (an end-effector's:
    the whole end-effector's centre of mass, :meth:`~berthcli.models.assembly.Assembly.channels`):
    anchor positions (B, 3) + R (d - rec0), R v."""
    nb = a.n_bodies
    rec = a.channels(y)
    x = np.empty((y.shape[0], 6 * nb))
    for b in range(nb):
        x[:, 6 * b:6 * b + 3] = anchor[b] + (rec[:, 3 * b:3 * b + 3] - rec0[b]) @ R.T
        x[:, 6 * b + 3:6 * b + 6] = rec[:, 3 * nb + 3 * b:3 * nb + 3 * b + 3] @ R.T
    return x


def velocities_for(a, y: Array, v_rec: Array, bodies: list[int]) -> None:
    """Set the velocities u of ``bodies`` (in place) so that their recorded points move at
    ``v_rec`` (B, 3; body axes) with the angular velocities of ``y``; the others' kept."""
    nb = a.n_bodies
    rec_u, rec_w = a.recorded[:, :3 * nb], a.recorded[:, 3 * nb:]
    u = np.linalg.solve(rec_u, v_rec.reshape(-1) - rec_w @ y[9 * nb:])
    for b in bodies:
        y[6 * nb + 3 * b:6 * nb + 3 * b + 3] = u[3 * b:3 * b + 3]


# --------------------------------------------------------------------------------------------
# the contact phases
# --------------------------------------------------------------------------------------------
@dataclass
class Grasped:
    """The end of ``contact_both``: time, LVLH state (30,), the composed LPM's state (60,)."""

    t: float
    x: Array
    y: Array


def body_indices(cfg: CoopMissionConfig, names: tuple[str, ...]) -> list[int]:
    """The global body index (module docstring) of each body of the composed LPM of ``names``:
    its servicers, the target, their end-effectors."""
    idx = [i for i, f in enumerate(cfg.flights) if f.name in names]
    return [*idx, 2, *(3 + i for i in idx)]


def kinematic_state(tracks: list[Track], t: float, lpm: Array | None = None,
           bodies: list[int] | None = None) -> Array:
    """The 30-state at t: each servicer and ee from its track, the target at rest at the LVLH
    origin, then the bodies of an LPM run (rows ``lpm`` (6 B,)) over them."""
    x = np.zeros(6 * N_BODIES)
    for i, tr in enumerate(tracks):
        if t <= tr.t_cap:
            s, e = tr.at(t)
            x[6 * i:6 * i + 6], x[18 + 6 * i:24 + 6 * i] = s, e
    if lpm is not None:
        for k, b in enumerate(bodies):
            x[6 * b:6 * b + 6] = lpm[6 * k:6 * k + 6]
    return x


def _window(t0: float, t_win: float, t1: float, dt: float, hold_dt: float, where: str) -> Array:
    """Output times: every ``dt`` over [t0, t_win], every ``hold_dt`` on to t1."""
    g = _grid(t0, min(t_win, t1), dt, f"{where} output_dt")
    if t1 > g[-1]:
        g = np.concatenate([g, _grid(float(g[-1]), t1, hold_dt, f"{where} hold_dt")[1:]])
    return g


def contact_phases(cfg: CoopMissionConfig, tracks: list[Track], segments: list[Segment],
                   note: Callable[..., None]) -> tuple[Grasped, float]:
    """``contact_first`` and ``contact_both`` (module docstring): the grasped state and the
    JIT time; what the grasps did (peak friction, slip speeds, when each stuck) in the phases'
    info."""
    first, second = sorted(tracks, key=lambda tr: tr.t_cap)
    t1, ct = first.t_cap, cfg.contact
    one = (first.flight.name,)
    bodies1 = body_indices(cfg, one)
    x1 = kinematic_state(tracks, t1)
    y0 = np.zeros(36)
    velocities_for(lpm_model(cfg, one), y0, np.array([R.T @ x1[6 * b + 3:6 * b + 6]
                                                       for b in bodies1]), [0, 1, 2])
    start = time.perf_counter()
    captures = {first.flight.name: t1, second.flight.name: np.inf}
    second, jit0 = _reaim(cfg, first, second, y0, x1, captures)
    tracks[tracks.index(next(tr for tr in tracks if tr.flight is second.flight))] = second
    t2 = second.t_cap
    if not t2 > t1:
        raise ComputationError(f"both servicers capture at t = {t1:.6g} s; the mission needs the "
                               "first grasp established before the second capture")
    captures[second.flight.name] = t2
    note_capture(first, note)
    note_capture(second, note, " (re-aimed at the first capture onto the grapple point of the "
                 "target as the first grasp moves it)")
    grid = _window(t1, t1 + ct.duration, t2, ct.output_dt, cfg.hold_dt, f"{cfg.path}: [contact]")
    if t1 < second.t_s < t2:  # the second servicer's eps switch, a row of the phase
        grid = np.unique(np.append(grid, second.t_s))
    y1, stats1, wall1, jit1 = run_lpm(cfg, one, y0, grid, captures)
    jit1 += jit0
    anchor1 = np.array([x1[6 * b:6 * b + 3] for b in bodies1])
    lv1 = to_lvlh(lpm_model(cfg, one), y1, anchor1, np.zeros((3, 3)))
    watch1 = grasp_watch(cfg, one, y1, grid)[first.flight.name]
    xs = np.array([kinematic_state(tracks, float(t), lv1[k], bodies1) for k, t in enumerate(grid)])
    segments.append(Segment("contact_first", grid, xs, time.perf_counter() - start - jit1, {
        "servicers": list(one), "clamps": "held", "kernel_wall_s": wall1, "stats": stats1,
        "grasps": {first.flight.name: watch1}}))
    note(t1, None, "approach", "contact_first", f"first capture ({first.flight.name}): the "
         f"composed LPM of {first.flight.name} on the target, clamps held at "
         f"{first.flight.preload:g} N each")
    if watch1["slip_end"] > cfg.model.eps_v:
        raise ComputationError(f"contact: grasp {first.flight.name} still slips (|v_t| = "
                               f"{watch1['slip_end']:.3g} m/s) when {second.flight.name} captures "
                               f"at t = {t2:.6g} s; the first grasp must be established first")
    grasped = _both(cfg, tracks, first, second, y1[-1], xs[-1], anchor1, captures, segments)
    note(t2, None, "contact_first", "contact_both", f"second capture ({second.flight.name}): "
         f"grasp {first.flight.name} in stick since t = {watch1['stuck_from_t']:.4f} s; the "
         "composed LPM of both servicers")
    note(grasped.t, None, "contact_both", "berthing", f"both grasps in stick after the "
         f"{ct.duration:g} s window (|v_t| = " + ", ".join(
             f"{k} {w['slip_end']:.1e}" for k, w in segments[-1].info["grasps"].items())
         + " m/s)")
    return grasped, jit1 + segments[-1].info.pop("jit_s")


def _reaim(cfg: CoopMissionConfig, first: Track, second: Track, y0: Array, x1: Array,
           captures: dict[str, float], horizon: float | None = None) -> tuple[Track, float]:
    """The second servicer's track re-aimed (:func:`retarget`) at the target as the first
    grasp moves it: the composed LPM of the first servicer run past the second's planned
    capture (to ``horizon``, default 5 s or 10 % of the wait past it), the target's motion
    interpolated (cubic Hermite on its positions and velocities). Returns the track and the
    JIT time."""
    from scipy.interpolate import CubicHermiteSpline

    t1, ct = first.t_cap, cfg.contact
    horizon = horizon or second.t_cap + max(5.0, 0.1 * (second.t_cap - t1))
    grid = _window(t1, t1 + ct.duration, horizon, ct.output_dt, cfg.hold_dt,
                   f"{cfg.path}: [contact]")
    y, _, _, jit = run_lpm(cfg, (first.flight.name,), y0, grid, captures)
    anchor = np.array([x1[6 * b:6 * b + 3] for b in body_indices(cfg, (first.flight.name,))])
    tgt = to_lvlh(lpm_model(cfg, (first.flight.name,)), y, anchor, np.zeros((3, 3)))[:, 6:12]
    spline = CubicHermiteSpline(grid, tgt[:, :3], tgt[:, 3:])
    vel, acc = spline.derivative(), spline.derivative(2)

    def target(t: float) -> tuple[Array, Array, Array]:
        if t <= t1:
            return x1[12:15], x1[15:18], np.zeros(3)
        return spline(t), vel(t), acc(t)

    out = retarget(second, t1, target)
    if not out.t_cap <= horizon:  # the target's motion is known up to the horizon only
        out, more = _reaim(cfg, first, second, y0, x1, captures, out.t_cap + 5.0)
        jit += more
    return out, jit


def _both(cfg: CoopMissionConfig, tracks: list[Track], first: Track, second: Track,
          y_first: Array, x2: Array, anchor1: Array, captures: dict[str, float],
          segments: list[Segment]) -> Grasped:
    """``contact_both``: the first grasp's bodies carried (displacements and rotations since
    t_1, so its arm and grasp keep their deformations), the second servicer and ee at t_2 with
    the target's rotation, its arm and grasp at rest."""
    names = tuple(f.name for f in cfg.flights)
    t2, ct = second.t_cap, cfg.contact
    bodies1, j = body_indices(cfg, (first.flight.name,)), 0 if second is tracks[0] else 1
    y0 = np.zeros(12 * N_BODIES)
    for k, b in enumerate(bodies1):  # q, th, u, w of the carried bodies
        for blk in range(4):
            y0[15 * blk + 3 * b:15 * blk + 3 * b + 3] = y_first[9 * blk + 3 * k:9 * blk + 3 * k + 3]
    th = y0[15 + 6:15 + 9].copy()  # the target's rotation
    sv = second.flight.lpm
    for b in (j, 3 + j):
        y0[15 + 3 * b:18 + 3 * b] = th
    y0[3 * (3 + j):3 * (3 + j) + 3] = np.cross(th, np.subtract(sv.b1, sv.a3))  # arm at rest
    a = lpm_model(cfg, names)
    velocities_for(a, y0, np.array([R.T @ x2[6 * b + 3:6 * b + 6] for b in range(N_BODIES)]),
                   [j, 3 + j])
    anchor = np.array([x2[6 * b:6 * b + 3] for b in range(N_BODIES)])
    q0 = a.channels(y0)[:15].reshape(5, 3).copy()
    for k, b in enumerate(bodies1):
        anchor[b], q0[b] = anchor1[k], 0.0
    start = time.perf_counter()
    grid = _grid(t2, t2 + ct.duration, ct.output_dt, f"{cfg.path}: [contact] output_dt")
    y2, stats, wall, jit = run_lpm(cfg, names, y0, grid, captures)
    xs = to_lvlh(a, y2, anchor, q0)
    xs[0] = x2  # the carried state itself (the same up to rounding)
    watch = grasp_watch(cfg, names, y2, grid)
    segments.append(Segment("contact_both", grid, xs, time.perf_counter() - start - jit, {
        "servicers": list(names), "clamps": "held", "kernel_wall_s": wall, "stats": stats,
        "grasps": watch, "jit_s": jit}))
    slipping = {k: w["slip_end"] for k, w in watch.items() if w["slip_end"] > cfg.model.eps_v}
    if slipping:
        k = next(iter(slipping))
        raise ComputationError(f"contact: grasp {k} still slips at the end of the "
                               f"{ct.duration:g} s window (|v_t| = {slipping[k]:.3g} m/s > "
                               f"eps_v); lengthen [contact] duration in {cfg.path}")
    return Grasped(float(grid[-1]), xs[-1], y2[-1])
