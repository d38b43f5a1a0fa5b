"""The hybrid mission timeline: one continuous simulation across all phases (paper Section 1).

The paper's framework (Section 1): orbital dynamics while the spacecraft are apart, a robotic
model once the relative distance falls below eps = 3.603 m, the lumped parameter model (LPM,
Sections 2-3) in contact, then berthing and unberthing. Phases, in order:

``approach``
    The chaser flies from a V-bar hold point (~100 m) through the hold points of
    :func:`berthcli.mission.guidance.plan_approach` (two-impulse transfers with re-targeting; HCW
    on a circular orbit, Yamanaka-Ankersen on an elliptical one; the true motion between burns from
    ``[orbit] truth``). The target sits at the LVLH origin (the frame is its orbit's). Ends when
    the ee-grapple distance falls below eps; the crossing is located by root finding (Brent) on
    the propagated trajectory between output samples, so the switch is at the crossing itself.
``arm``
    The grapple point is within the arm's reach: the chaser brakes to hold station (one
    impulse, :class:`.dynamics.Hold`) and the end-effector moves from its stowed position to the
    grapple point on a quintic bounded by ``[arm] max_speed`` and ``max_accel``, arriving with
    the grapple point's velocity relative to the chaser plus ``capture_velocity`` (the residual
    approach velocity of the ee relative to the target, paper Tables 1-3 order of magnitude).
``contact``
    First contact: the paper's LPM (eq. 7), or the extended one of the mission's parameter
    file (``params``, ``berth mission --params``: the free-running stand-in in the bundled
    missions), with the free-running clamps (the jaws as hinged
    bodies closed on the bar under the scenario's grasp preload, k hold: nothing is read from a
    trace; docs/models.md), run by the compiled kernel
    (:func:`berthcli.integrate.solvers.solve`) over
    ``[contact] duration`` (the paper's 25 ms window). Initial velocities are the three bodies'
    velocities at the end of the arm phase; displacements start at zero (docs/models.md). The phase
    must end with the clamps in stick (the grasp established).
``berthing``
    The arm draws the target to its berthed position: the paper LPM with a commanded arm
    set-point (:func:`.dynamics.integrate_forced`), the clamps held by the LPM's own stick-slip
    friction (any slip is recorded). After an extended contact phase the grasp is handed over
    in stick (:func:`_stuck`; the velocity change recorded). Both spacecraft are free-floating
    (thrusters off near contact).
``unberthing``
    The arm moves the target back out to the release position (the same model).
``departure``
    Release: the clamps open; the chaser (with its arm) and the target continue under the
    orbital model from their states at release, the arm retracts to stowed (reaction on the
    chaser included: the chaser-plus-arm centre of mass follows the orbital model), and after
    ``burn_delay`` a separation impulse ``dv`` backs the chaser away. The mission ends when the
    ee-grapple distance reaches ``safe_distance`` (located by root finding).

Distance. Throughout, "distance" is between the end-effector tip (the jaw line, the point the
LPM's ee mass stands for) and the target's grapple point: |r_ee - (r_target + R g)|, R the body
to LVLH rotation, g the grapple point on the target. Until the arm phase the tip is the
*stowed* tip, carried rigidly by the chaser: r_chaser + R s.

Continuity. Every switch carries the full state (positions and velocities of chaser, target and
ee) unchanged into the next phase; the events record it. Impulses (burns) are separate and
logged with their phase. The contact-side phases (contact, berthing, unberthing) treat the LVLH
frame as inertial over their few minutes; the linearised orbital accelerations they neglect are
evaluated along the trajectory and reported (:func:`.dynamics.relative_acceleration`).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from berthcli.errors import BerthError, ComputationError
from berthcli.io.config import display_path
from berthcli.mission.config import BODY_TO_LVLH, MAX_PHASE_SAMPLES, MissionConfig
from berthcli.mission.dynamics import (
    Hold,
    Quintic,
    SetPoint,
    bounded_move,
    integrate_forced,
    move_duration,
    relative_acceleration,
)
from berthcli.mission.guidance import hold_velocity, plan_approach
from berthcli.mission.orbits import Orbit
from berthcli.mission.records import (
    BurnRecord,
    Event,
    MissionResult,
    Segment,
    distances,
    momentum,
)
from berthcli.mission.relative_motion import (
    EccentricityWarning,
    Propagator,
    make_propagator,
    propagate_impulsive,
)
from berthcli.models.params import LPMParams

Array = NDArray[np.float64]

R = BODY_TO_LVLH


MAX_MOVE_S = 1e7  # s: an arm move slower than ~4 months is a typo in max_speed or max_accel


def _check_move(duration: float, cfg: MissionConfig, section: str) -> None:
    if not duration <= MAX_MOVE_S:
        raise BerthError(f"{cfg.path}: [{section}] max_speed, max_accel: the move would take "
                         f"{duration:.3g} s, more than {MAX_MOVE_S:g} s")


def _grid(t0: float, t1: float, dt: float, where: str) -> Array:
    """t0, t0 + dt, ..., and t1 (no sample closer than dt/1000 to t1); ``where`` names the
    setting at fault when that would be more than :data:`MAX_PHASE_SAMPLES` samples."""
    span = (t1 - t0) / dt
    if not span <= MAX_PHASE_SAMPLES:
        raise BerthError(f"{where}: {dt:g} s over {t1 - t0:.6g} s is {span:.3g} output samples; "
                         f"at most {MAX_PHASE_SAMPLES:,} per phase")
    n = int(math.floor(span))
    g = t0 + dt * np.arange(n + 1)
    g = g[g < t1 - 1e-3 * dt]
    return np.append(g, t1)


# --------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Dispersion:
    """Errors a Monte Carlo run injects (:mod:`berthcli.mission.montecarlo`): the chaser's
    initial velocity error (LVLH, m/s) and the burns' execution (``actuator(dv) -> executed``,
    :func:`berthcli.mission.guidance.plan_approach`)."""

    start_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    actuator: Callable[[Array], Array] | None = None


def run_mission(cfg: MissionConfig, log: Callable[[str], None] | None = None,
                dispersion: Dispersion | None = None) -> MissionResult:
    """Simulate the whole timeline of ``cfg``; see the module docstring for the phases.

    Raises :class:`ComputationError` when a phase cannot complete (no crossing of eps, the
    grasp not established in the contact window, the safe distance not reached in time).
    """
    say = log or (lambda _msg: None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", EccentricityWarning)
        result = _run(cfg, say, dispersion or Dispersion())
    seen: list[str] = []
    for w in caught:
        warned = issubclass(w.category, EccentricityWarning)
        if warned and str(w.message) not in seen:
            seen.append(str(w.message))
    result.warnings = seen
    return result


@dataclass
class _Timeline:
    """What the phases share: the mission, its LPM parameters, the orbit's propagator, the stowed
    tip and the grapple point (LVLH), and the records every phase appends to."""

    cfg: MissionConfig
    say: Callable[[str], None]
    params: LPMParams
    prop: Propagator
    s_l: Array
    g_l: Array
    events: list[Event] = field(default_factory=list)
    burns: list[BurnRecord] = field(default_factory=list)
    segments: list[Segment] = field(default_factory=list)
    jit_s: float = 0.0  # compiling or loading the kernels, excluded from the phases

    @property
    def masses(self) -> tuple[float, float, float]:
        return self.params.m_chaser, self.params.m_target, self.params.m_ee

    def switch(self, t: float, a: str | None, b: str | None, reason: str, x: Array) -> None:
        self.events.append(Event(float(t), a, b, reason, np.array(x, dtype=float),
                                 float(distances(x, self.cfg)[0]), momentum(x, self.masses)[0]))
        self.say(f"t = {t:12.4f} s  {a or 'start'} -> {b or 'end'}: {reason}")


def _run(cfg: MissionConfig, say: Callable[[str], None], dispersion: Dispersion) -> MissionResult:
    params = cfg.scenario.lpm_params()
    geo = cfg.geometry
    orbit = cfg.orbit.orbit()
    tl = _Timeline(cfg, say, params, make_propagator(cfg.orbit.truth, orbit, "lvlh"),
                   R @ np.asarray(geo.ee_stowed), R @ np.asarray(geo.grapple_point))
    tl.jit_s = _warm_up(params.as_array())
    t_s, chaser_s, x_app = _approach(tl, orbit, dispersion)
    t_cap, x_cap = _arm(tl, orbit, t_s, chaser_s, x_app)
    y_c, x_con, t_con, n_total, origin = _contact(tl, t_cap, x_cap)
    t_r, x_r = _berthing(tl, y_c, x_con, t_con, n_total, origin)
    _departure(tl, t_r, x_r)
    neglected = {s.phase: _neglected(cfg, orbit, s, tl.masses) for s in tl.segments
                 if s.phase in ("contact", "berthing", "unberthing")}
    return MissionResult(cfg, tl.segments, tl.events, tl.burns, tl.masses, tl.jit_s, [],
                         neglected)


def _approach(tl: _Timeline, orbit: Orbit, dispersion: Dispersion) -> tuple[float, Array, Array]:
    """The guided approach up to the instant the stowed tip comes within eps of the grapple
    point: that instant, the chaser's state then and the phase's states."""
    start = time.perf_counter()
    cfg, prop, s_l, g_l = tl.cfg, tl.prop, tl.s_l, tl.g_l
    ap = cfg.approach
    model, truth = cfg.orbit.model, cfg.orbit.truth
    x0 = np.concatenate([ap.start, hold_velocity(model, orbit, 0.0, ap.start)
                         + np.asarray(dispersion.start_velocity)])
    try:
        plan = plan_approach(
            model, orbit, x0, ap.waypoints, t0=0.0, leg_times=ap.leg_times,
            hold_times=ap.hold_times, corrections=ap.corrections, frame="lvlh", truth=truth,
            sample_dt=ap.sample_dt, actuator=dispersion.actuator,
        )  # fmt: skip
    except BerthError as exc:  # e.g. a leg too short for a transfer: name the file's section
        raise BerthError(f"{cfg.path}: [approach]: {exc}") from None
    eps = cfg.geometry.epsilon
    d_plan = np.linalg.norm(plan.states[:, :3] + s_l - g_l, axis=1)
    inside = np.nonzero(d_plan < eps)[0]
    if inside.size == 0:
        raise ComputationError(
            f"approach: the ee-grapple distance never fell below eps = {eps:g} m (closest "
            f"{d_plan.min():.4g} m); check [approach] waypoints"
        )
    k = int(inside[0])
    if k == 0:  # pragma: no cover - the config check refuses a start inside eps
        raise ComputationError("approach: the mission starts inside eps")
    ta, xa = float(plan.t[k - 1]), plan.states[k - 1]

    def gap(tt: float) -> float:
        r = prop(xa, ta, np.array([tt]))[0][:3]
        return float(np.linalg.norm(r + s_l - g_l)) - eps

    t_s = ta if gap(ta) <= 0.0 else _crossing(gap, ta, float(plan.t[k]), "approach",
                                              f"eps = {eps:g} m")
    chaser_s = prop(xa, ta, np.array([t_s]))[0] if t_s > ta else xa.copy()
    t_app = np.append(plan.t[:k], t_s)
    c_app = np.vstack([plan.states[:k], chaser_s])
    x_app = _assemble(c_app, np.zeros_like(c_app), _rigid_ee(c_app, s_l))
    for b in plan.burns:
        if b.t <= t_s:
            tl.burns.append(BurnRecord(b.t, "approach", b.kind, np.asarray(b.dv_executed)))
    tl.segments.append(Segment("approach", t_app, x_app, time.perf_counter() - start,
                               {"total_dv": float(sum(np.linalg.norm(b.dv) for b in tl.burns)),
                                "waypoints_planned": len(ap.waypoints)}))
    x_start = _assemble(x0, np.zeros(6), _rigid_ee(x0[None, :], s_l))[0]  # before any burn
    tl.switch(0.0, None, "approach", f"mission start: chaser holding at {list(ap.start)} m "
              f"(LVLH), ee-grapple distance {float(distances(x_start, cfg)[0]):.4g} m", x_start)
    return t_s, chaser_s, x_app


def _arm(tl: _Timeline, orbit: Orbit, t_s: float, chaser_s: Array,
         x_app: Array) -> tuple[float, Array]:
    """The chaser holds station while the arm brings the tip to the grapple point: the instant
    of first contact and the state then."""
    start = time.perf_counter()
    cfg, s_l, g_l = tl.cfg, tl.s_l, tl.g_l
    arm, eps = cfg.arm, cfg.geometry.epsilon
    hold = Hold(cfg.orbit.model, orbit, t_s, chaser_s[:3])
    dv_hold = hold(t_s)[1][0] - chaser_s[3:]
    tl.burns.append(BurnRecord(t_s, "arm", "hold", dv_hold))
    tl.switch(t_s, "approach", "arm",
              f"ee-grapple distance fell below eps = {eps:g} m (crossing located by root "
              f"finding: d - eps = {float(distances(x_app[-1], cfg)[0]) - eps:.1e} m); the "
              f"chaser brakes to hold station (|dv| = {np.linalg.norm(dv_hold) * 1e3:.3g} mm/s) "
              "and the arm deploys", x_app[-1])
    v_cap = R @ np.asarray(arm.capture_velocity)

    def arm_goal(t1: float):
        r1, v1, a1 = (q[0] for q in hold(t1))
        return g_l - r1, -v1 + v_cap, -a1  # grapple point fixed at the LVLH origin's g_l

    _check_move(move_duration(float(np.linalg.norm(arm_goal(t_s)[0] - s_l)), arm.max_speed,
                              arm.max_accel), cfg, "arm")
    move = bounded_move(t_s, s_l, np.zeros(3), arm_goal, arm.max_speed, arm.max_accel)
    t_arm = _grid(t_s, move.t1, arm.output_dt, f"{cfg.path}: [arm] output_dt")
    r1, v1, _ = hold(t_arm)
    rho, rho_d, _ = move(t_arm)
    chaser = np.hstack([r1, v1])
    x_arm = _assemble(chaser, np.zeros_like(chaser), np.hstack([r1 + rho, v1 + rho_d]))
    peak_v, peak_a = move.peaks()
    tl.segments.append(Segment("arm", t_arm, x_arm, time.perf_counter() - start, {
        "hold_dv": float(np.linalg.norm(dv_hold)), "move_s": move.duration,
        "path_m": float(np.linalg.norm(move(move.t1)[0][0] - s_l)),
        "peak_speed": peak_v, "peak_accel": peak_a,
    }))  # fmt: skip
    x_cap = x_arm[-1]
    v_rel = x_cap[15:18] - x_cap[9:12]
    tl.switch(move.t1, "arm", "contact",
              f"end-effector reached the grapple point (first contact), ee velocity relative "
              f"to the target {np.linalg.norm(v_rel) * 1e3:.3g} mm/s", x_cap)
    return move.t1, x_cap


def _contact(tl: _Timeline, t0: float, x_cap: Array) -> tuple[Array, Array, Array, float, Array]:
    """The LPM's contact window (free-running clamps): its LPM states, LVLH states and times,
    the clamps' total normal force at its end and the LVLH origin of the LPM's positions."""
    from berthcli.integrate.solvers import solve
    from berthcli.models.jaws import contact_velocity
    from berthcli.simulation import clamp_channels, free_running, trace_states

    start = time.perf_counter()
    cfg, params, sc = tl.cfg, tl.params, tl.cfg.scenario
    origin = np.concatenate([x_cap[0:3], x_cap[6:9], x_cap[12:15]])
    y0 = np.zeros(18)
    for i in range(3):
        y0[9 + 3 * i:12 + 3 * i] = R.T @ x_cap[6 * i + 3:6 * i + 6]
    ct = cfg.contact
    local = _grid(0.0, ct.duration, ct.output_dt, f"{cfg.path}: [contact] output_dt")
    preload = (sc.contact.k_sx * sc.contact.hold_sx, sc.contact.k_dx * sc.contact.hold_dx)
    arm = sc.extended.arm if cfg.contact_model == "extended" else None
    problem = free_running(sc, params, cfg.contact_model, arm, y0, local, preload)
    start += _warm_up_contact(tl, problem)
    res = solve(problem, "kernel", sc.solver.rtol, sc.solver.atol, sc.solver.max_step)
    y_c = trace_states(problem, res.y)
    x_con = _lpm_to_lvlh(y_c, origin)
    t_con = t0 + local
    t_con[-1] = t0 + ct.duration
    force = clamp_channels(problem, res.y)[0]
    n_total = float(force[-1].sum())  # at the phase's end
    _, vy, vz = contact_velocity(res.y[-1], problem.p)  # the pads' own, on the bar
    slip = math.hypot(vy, vz)
    tl.segments.append(Segment("contact", t_con, x_con, time.perf_counter() - start, {
        "solver": "kernel", "penetration": "model", "model": cfg.contact_model,
        "params": None if cfg.params is None else display_path(cfg.params),
        "kernel_wall_s": res.wall_s,
        "kernel_realtime_factor": ct.duration / res.wall_s if res.wall_s > 0 else math.inf,
        "stats": res.stats,
        "normal_force_N": n_total, "peak_clamp_force_N": float(force.max()),
        "tangential_slip_end": slip,
    }))  # fmt: skip
    if slip > params.eps_v:
        raise ComputationError(
            f"contact: the clamps still slip at the end of the {ct.duration:g} s window "
            f"(|v_t| = {slip:.3g} m/s > eps_v); lengthen [contact] duration in {cfg.path}"
        )
    tl.switch(t_con[-1], "contact", "berthing",
              f"contact window {ct.duration:g} s elapsed; clamps in stick (|v_t| = {slip:.1e} "
              f"m/s), grasp established", x_con[-1])
    return y_c, x_con, t_con, n_total, origin


def _berthing(tl: _Timeline, y_c: Array, x_con: Array, t_con: Array, n_total: float,
              origin: Array) -> tuple[float, Array]:
    """Berthing and unberthing: the arm's set point moved to each phase's grapple position and
    held for its dwell, the clamps' stick-slip integrated; the release instant and state."""
    cfg, params, g_l = tl.cfg, tl.params, tl.g_l
    p = params.as_array()
    settings = cfg.scenario.solver
    setpoint = SetPoint()
    y_prev, x_prev, t_prev = y_c[-1], x_con[-1], float(t_con[-1])
    handover = {}
    if cfg.contact_model == "extended":
        y_prev, change = _stuck(y_prev, params)
        handover = {"handover_velocity_change": change}
    for phase, mv, nxt in (("berthing", cfg.berthing, "unberthing"),
                           ("unberthing", cfg.unberthing, "departure")):
        start = time.perf_counter()
        grapple_rel = R.T @ (x_prev[6:9] + g_l - x_prev[0:3])  # body axes, from the chaser
        delta = np.asarray(mv.grapple) - grapple_rel
        s_now = setpoint(t_prev)[0]
        T = move_duration(float(np.linalg.norm(delta)), mv.max_speed, mv.max_accel)
        _check_move(T, cfg, phase)
        q = Quintic.fit(t_prev, T, s_now, np.zeros(3), np.zeros(3), s_now + delta,
                        np.zeros(3), np.zeros(3))
        setpoint = setpoint.extended(q)
        t_end = t_prev + T + mv.dwell
        grid = _grid(t_prev, t_end, mv.output_dt, f"{cfg.path}: [{phase}] output_dt")
        run = integrate_forced(p, y_prev, grid, n_total, setpoint, settings.rtol, settings.atol)
        x_f = _lpm_to_lvlh(run.y, origin)
        f_arm = _arm_force(run.y, p, setpoint, grid)
        share = params.m_target / (params.m_target + params.m_ee)
        demand = share * float(np.max(np.hypot(f_arm[:, 1], f_arm[:, 2])))
        tl.segments.append(Segment(phase, grid, x_f, time.perf_counter() - start, {
            "move_s": T, "dwell_s": mv.dwell, "setpoint_change": delta.tolist(),
            "mode_switches": [list(sw) for sw in run.switches], "stats": run.stats,
            "peak_arm_force_N": float(np.max(np.linalg.norm(f_arm, axis=1))),
            "peak_friction_demand_N": demand, "static_friction_capacity_N": params.mu_s * n_total,
            **(handover if phase == "berthing" else {}),
        }))  # fmt: skip
        y_prev, x_prev, t_prev = run.y[-1], x_f[-1], float(grid[-1])
        g_now = R.T @ (x_prev[6:9] + g_l - x_prev[0:3])
        if phase == "berthing":
            reason = (f"target berthed: grapple point at {np.round(g_now, 4).tolist()} m from "
                      f"the chaser (body axes) after a {T:.4g} s move and {mv.dwell:g} s dwell")
        else:
            reason = (f"target at the release position {np.round(g_now, 4).tolist()} m; "
                      "clamps open (release)")
        if run.switches:
            reason += f"; {len(run.switches)} stick-slip switches during the phase"
        tl.switch(t_prev, phase, nxt, reason, x_prev)
    return t_prev, x_prev


def _stuck(y: Array, params: LPMParams) -> tuple[Array, float]:
    """The extended contact phase's last state handed to the paper LPM: its grasp is in stick,
    but the bodies' centres of mass move apart as the ee turns, which the paper model (no
    rotations) would read as slip. The target's and ee's tangential (y, z) velocities become
    their momentum-weighted mean (momentum kept); returns the state and the largest change,
    m/s."""
    out = np.array(y, dtype=float)
    m2, m3 = params.m_target, params.m_ee
    mean = (m2 * out[13:15] + m3 * out[16:18]) / (m2 + m3)
    change = float(max(np.abs(out[13:15] - mean).max(), np.abs(out[16:18] - mean).max()))
    out[13:15] = mean
    out[16:18] = mean
    return out, change


def _departure(tl: _Timeline, t_r: float, x_r: Array) -> None:
    """The arm retracts and the chaser burns away, followed until the tip passes the safe
    distance (its crossing located by root finding)."""
    start = time.perf_counter()
    cfg, prop, s_l = tl.cfg, tl.prop, tl.s_l
    dep, arm = cfg.departure, cfg.arm
    m1, _, m3 = tl.masses
    mc = m1 + m3
    G0 = (m1 * x_r[0:6] + m3 * x_r[12:18]) / mc  # chaser + arm centre of mass
    rho0, rhod0 = x_r[12:15] - x_r[0:3], x_r[15:18] - x_r[3:6]
    retract = bounded_move(t_r, rho0, rhod0, lambda _t: (s_l, np.zeros(3), np.zeros(3)),
                           arm.max_speed, arm.max_accel)
    t_burn = t_r + dep.burn_delay
    grid = _grid(t_r, t_r + dep.max_time, dep.output_dt,
                 f"{cfg.path}: [departure] output_dt (over max_time)")
    grid = np.unique(np.append(grid, t_burn))

    def depart_states(tt: Array, Gs: Array, targets: Array) -> Array:
        rho, rhod, _ = retract(tt)
        ch = np.hstack([Gs[:, :3] - (m3 / mc) * rho, Gs[:, 3:] - (m3 / mc) * rhod])
        ee = np.hstack([Gs[:, :3] + (m1 / mc) * rho, Gs[:, 3:] + (m1 / mc) * rhod])
        return _assemble(ch, targets, ee)

    # propagate in chunks until the safe distance is passed (or max_time)
    G = propagate_impulsive(prop, G0, t_r, [(t_burn, dep.dv)], grid[:1])
    tgt = x_r[None, 6:12].copy()
    x_dep = depart_states(grid[:1], G, tgt)
    if t_burn > t_r:
        x_dep[0] = x_r  # the carried state itself (the formula gives it up to rounding)
    d_dep = distances(x_dep, cfg)
    chunk = 200
    while d_dep[-1] < dep.safe_distance and G.shape[0] < grid.size:
        i0 = G.shape[0]
        ts = grid[i0:i0 + chunk]
        burns_left = [(t_burn, dep.dv)] if t_burn > grid[i0 - 1] else []
        Gn = propagate_impulsive(prop, G[-1], float(grid[i0 - 1]), burns_left, ts)
        tn = prop(tgt[-1], float(grid[i0 - 1]), ts)
        G, tgt = np.vstack([G, Gn]), np.vstack([tgt, tn])
        xn = depart_states(ts, Gn, tn)
        x_dep = np.vstack([x_dep, xn])
        d_dep = np.append(d_dep, distances(xn, cfg))
    out = np.nonzero(d_dep >= dep.safe_distance)[0]
    if out.size == 0:
        raise ComputationError(
            f"departure: the ee-grapple distance reached only {d_dep.max():.4g} m in "
            f"{dep.max_time:g} s, not the safe distance {dep.safe_distance:g} m; increase "
            f"[departure] dv or max_time in {cfg.path}"
        )
    j = int(out[0])
    tb, Gb, xb = float(grid[j - 1]), G[j - 1], tgt[j - 1]

    def dep_at(tt: float) -> Array:
        if tt == tb:
            return x_dep[j - 1]
        return depart_states(np.array([tt]), prop(Gb, tb, np.array([tt])),
                             prop(xb, tb, np.array([tt])))[0]

    t_end = _crossing(lambda tt: float(distances(dep_at(tt), cfg)[0]) - dep.safe_distance,
                      tb, float(grid[j]), "departure", f"the safe distance {dep.safe_distance:g} m")
    t_dep = np.append(grid[:j], t_end)
    x_dep = np.vstack([x_dep[:j], dep_at(t_end)])
    tl.burns.append(BurnRecord(t_burn, "departure", "separation", np.asarray(dep.dv, dtype=float)))
    tl.segments.append(Segment("departure", t_dep, x_dep, time.perf_counter() - start, {
        "retract_s": retract.duration, "burn_t": t_burn,
    }))  # fmt: skip
    tl.switch(t_end, "departure", None,
              f"ee-grapple distance reached the safe distance {dep.safe_distance:g} m; mission "
              "complete", x_dep[-1])


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------
def _crossing(f: Callable[[float], float], a: float, b: float, phase: str, what: str) -> float:
    """The time in [a, b] where ``f`` crosses zero (brentq); a bracket without a sign change
    or a value that is not finite (rounding at absurd distances) is a failed phase."""
    from scipy.optimize import brentq

    try:
        return float(brentq(f, a, b, xtol=1e-9, rtol=1e-15, maxiter=200))
    except (ValueError, RuntimeError) as exc:
        raise ComputationError(f"{phase}: cannot locate the crossing of {what} between t = "
                               f"{a:.6g} and {b:.6g} s ({exc})") from None


def _warm_up(p: Array) -> float:
    """Compile (or load from numba's cache) the kernel and the LPM functions; seconds taken.

    Excluded from the phases' wall times, reported separately (benchmarks/README.md).
    """
    from berthcli.integrate.solvers import Problem, solve
    from berthcli.models.contact import hold_penetration
    from berthcli.models.paper import initial_mode, jacobian, next_mode, rhs, switch_values

    start = time.perf_counter()
    y = np.zeros(18)
    y[16] = 1e-3
    solve(Problem(p, y, np.array([0.0, 1e-4]), *hold_penetration(0.0, 1e-4, (1e-6, 1e-6))),
          "kernel")
    dy = np.empty(18)
    jac = np.empty((18, 18))
    rhs(y, p, 1, 100.0, dy)
    jacobian(y, p, 1, 100.0, jac)
    switch_values(1, y, p, 100.0, 0.0, 1e-3, 0.0)
    mode = initial_mode(y.copy(), p, 100.0)
    next_mode(mode, y.copy(), p, 100.0, 0.0, 1e-3, 0.0)
    return time.perf_counter() - start


def _warm_up_contact(tl: _Timeline, problem) -> float:
    """Compile (or load) the contact phase's free-running kernel and clamp functions, added to
    the timeline's JIT time and excluded from the phase's; seconds taken."""
    from berthcli.integrate.solvers import warm_up
    from berthcli.models.jaws import contact_velocity
    from berthcli.simulation import clamp_channels

    start = time.perf_counter()
    warm_up("kernel", problem)
    clamp_channels(problem, problem.y0[None, :])
    contact_velocity(problem.y0, problem.p)
    taken = time.perf_counter() - start
    tl.jit_s += taken
    return taken


def _assemble(chaser: Array, target: Array, ee: Array) -> Array:
    return np.hstack([np.atleast_2d(chaser), np.atleast_2d(target), np.atleast_2d(ee)])


def _rigid_ee(chaser: Array, offset: Array) -> Array:
    """The stowed ee tip carried rigidly by an LVLH-pointing chaser (same frame velocity)."""
    ee = np.array(chaser, dtype=float)
    ee[:, :3] += offset
    return ee


def _lpm_to_lvlh(y: Array, origin: Array) -> Array:
    """LPM states (n, 18) (body-axis displacements from t0, velocities) -> LVLH states."""
    x = np.empty((y.shape[0], 18))
    for i in range(3):
        x[:, 6 * i:6 * i + 3] = origin[3 * i:3 * i + 3] + y[:, 3 * i:3 * i + 3] @ R.T
        x[:, 6 * i + 3:6 * i + 6] = y[:, 9 + 3 * i:12 + 3 * i] @ R.T
    return x


def _arm_force(y: Array, p: Array, setpoint: SetPoint, t: Array) -> Array:
    """Arm force on the ee (n, 3), body axes: k (q1 - q3 + S) + c (u1 - u3 + S')."""
    from berthcli.models.params import CX, KX

    k = p[KX:KX + 3]
    c = p[CX:CX + 3]
    f = np.empty((y.shape[0], 3))
    for i, tt in enumerate(t):
        s, v, _ = setpoint(float(tt))
        f[i] = k * (y[i, 0:3] - y[i, 6:9] + s) + c * (y[i, 9:12] - y[i, 15:18] + v)
    return f


def _neglected(cfg: MissionConfig, orbit: Orbit, seg: Segment,
               masses: tuple[float, float, float]) -> dict[str, float]:
    """What the contact-side phase leaves out: the linearised orbital relative accelerations
    (HCW / Tschauner-Hempel) of its bodies along the computed trajectory.

    Split into the common mode (the acceleration of the three bodies' centre of mass, which
    would move the whole stack in the LVLH frame) and the differential part (each body's
    acceleration relative to that centre, which the arm and the grasp would have to resist).
    Reported: the largest value of each over the phase (m/s^2) and its time integral (m/s), a
    bound on the velocity error it causes.
    """
    model = "hcw" if cfg.orbit.model == "hcw" else "ya"
    acc = [relative_acceleration(model, orbit, seg.t, seg.x[:, 6 * i:6 * i + 6])
           for i in range(3)]
    com = sum(m * a for m, a in zip(masses, acc, strict=True)) / sum(masses)
    common = np.linalg.norm(com, axis=1)
    diff = np.max([np.linalg.norm(a - com, axis=1) for a in acc], axis=0)

    def integral(v: Array) -> float:
        return float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(seg.t))) if seg.t.size > 1 else 0.0

    return {"common_max_accel": float(common.max()), "common_dv": integral(common),
            "differential_max_accel": float(diff.max()), "differential_dv": integral(diff)}
