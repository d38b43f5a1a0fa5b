"""Cooperative berthing, unberthing and release of the cooperative mission (:mod:`.coop`).

Model choice: a reduced model with both grasps stuck. Once both grasps are in stick
(``contact_both`` ends so), the target and the two end-effectors move as one rigid stack, and
the mission's spacecraft hold their LVLH-pointing attitudes (:mod:`berthcli.mission.config`), so
the phase is translational: three bodies (servicer a, the stack, servicer b) with the composed
LPM's translational mass matrix restricted to them (the arms' links included), each arm the
translational block K_tt, C_tt of its 6 x 6 spring-damper (the composed LPM's, configs/coop.toml
with its calibrated values) pulling the stack towards its commanded set-point S_i(t):

    F_i = -K_tt,i (D_i - S_i) - C_tt,i (D_i' - S_i')   on the stack, -F_i on servicer i,

D_i the arm's deflection (its tip relative to its root: the composed LPM's at the hand-over plus
the stack's displacement relative to servicer i since). Every force is internal, so total
momentum is kept; the model is linear with a polynomial forcing and is solved exactly (the
matrix exponential of the system augmented with the set-points' polynomial basis, sample to
sample), which keeps this linear invariant to rounding. Both set-points follow quintics of
one duration (both arms draw the target together), ending where the grapple points are at the
commanded ``berthed`` (then ``release``) positions with the arms at rest.

Stick-slip is watched, not integrated: each grasp must carry F_g = (M u'')_ee - F_i onto its
end-effector (its row of the mass matrix times the accelerations); its tangential part is
checked against the static capacity mu_s N (N = 2 F_pre, the held clamps) at every output
sample, and any sample beyond it is recorded as a slip (the reduced model cannot follow one: a
recorded slip means the phase's result is not to be trusted).

The hand-over from the composed LPM: its velocities projected onto the stack's, weighted by the
mass matrix (:func:`handover`; total momentum kept, angular velocities set to zero; the largest
change of a recorded point's velocity recorded, as the single mission's extended hand-over
does), positions unchanged.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numpy.typing import NDArray

from berthcli.errors import ComputationError
from berthcli.mission.config import BODY_TO_LVLH
from berthcli.mission.coop import N_BODIES, CoopResult, Grasped, distances, lpm_model
from berthcli.mission.coop_config import CoopMissionConfig, MoveLimits
from berthcli.mission.dynamics import Quintic, bounded_move, move_duration
from berthcli.mission.records import BurnRecord, Segment
from berthcli.mission.relative_motion import Propagator, propagate_impulsive
from berthcli.mission.timeline import MAX_MOVE_S, _crossing, _grid

Array = NDArray[np.float64]
R = BODY_TO_LVLH
STACK_OF = (0, 2, 1, 1, 1)  # each body's reduced body: servicer a, servicer b, the stack


class Stack:
    """The reduced model (module docstring): state y = [Q_a, Q_s, Q_b, U_a, U_s, U_b] (body
    axes: the servicers' and the stack's displacements since the hand-over, their velocities).

    Linear with a polynomial forcing (the set-points are quintics), so it is solved exactly:
    y' = A y + sum_j beta_j p_j with p_j = tau^j / j! (p_j' = p_(j-1)), the augmented system's
    matrix exponential taking the state from sample to sample (:meth:`advance`)."""

    def __init__(self, cfg: CoopMissionConfig, d0: Array) -> None:
        m = cfg.model
        a = lpm_model(cfg, tuple(f.name for f in cfg.flights))
        self.K = [arm.K[:3, :3] for arm in a.arms]
        self.C = [arm.C[:3, :3] for arm in a.arms]
        self.axes = [np.array(s.axes) for s in m.servicers]
        self.capacity = np.array([2 * m.mu_s * f.preload for f in cfg.flights])
        self.d0 = np.asarray(d0, dtype=float)  # (2, 3) arm deflections at the hand-over
        self.moves: list[tuple[Quintic, Quintic]] = []
        # the bodies' translations u = T U: servicer a, servicer b, then target, ee a, ee b on
        # the stack; the composed LPM's translational mass matrix (the arms' links included)
        self.T = np.zeros((15, 9))
        for b, k in enumerate(STACK_OF):
            self.T[3 * b:3 * b + 3, 3 * k:3 * k + 3] = np.eye(3)
        self.M_uu = a.mass[:15, :15]
        self.mass = self.T.T @ self.M_uu @ self.T
        e = np.vstack([np.eye(3)] * 3)
        self.common = np.linalg.solve(e.T @ self.mass @ e, e.T @ self.mass)  # centre of mass
        eye, zero = np.eye(3), np.zeros((3, 3))
        signs = ((1.0, -1.0, 0.0), (0.0, -1.0, 1.0))  # on (servicer a, stack, servicer b)
        self.L = [np.hstack([*(c * self.K[i] for c in signs[i]),
                             *(c * self.C[i] for c in signs[i])]) for i in range(2)]
        # F_i on the stack, -F_i on servicer i; accelerations M^-1 of those
        self.P = np.linalg.solve(self.mass, np.block([[-eye, zero], [eye, eye], [zero, -eye]]))
        self.A = np.vstack([np.hstack([np.zeros((9, 9)), np.eye(9)]),
                            self.P @ np.vstack(self.L)])
        self._expm: dict[tuple, Array] = {}

    def setpoint(self, t: float) -> tuple[Array, Array]:
        s, v = np.zeros((2, 3)), np.zeros((2, 3))
        for pair in self.moves:
            if t < pair[0].t0:
                break
            for i, q in enumerate(pair):
                s[i], v[i] = q.at(t)[:2]
        return s, v

    def arm_forces(self, t: float, y: Array) -> Array:
        """(2, 3): each arm's force on the stack."""
        s, v = self.setpoint(t)
        out = np.empty((2, 3))
        for i, k in enumerate((0, 2)):
            d = self.d0[i] + y[3:6] - y[3 * k:3 * k + 3]
            dv = y[12:15] - y[9 + 3 * k:12 + 3 * k]
            out[i] = -self.K[i] @ (d - s[i]) - self.C[i] @ (dv - v[i])
        return out

    def rhs(self, t: float, y: Array) -> Array:
        """dy/dt from the forces (the equations :meth:`advance` solves in closed form)."""
        return np.concatenate([y[9:], self.P @ self.arm_forces(t, y).reshape(-1)])

    def deflection(self, t: float, y: Array) -> Array:
        """(2, 3) D_i - S_i: how far each arm is from its set-point."""
        s = self.setpoint(t)[0]
        return np.array([self.d0[i] + y[3:6] - y[3 * k:3 * k + 3] - s[i]
                         for i, k in enumerate((0, 2))])

    def grasp_demand(self, t: float, y: Array) -> Array:
        """(2, 2): each grasp's tangential force demand (its own tangents) and normal one."""
        f = self.arm_forces(t, y)
        inertial = self.M_uu @ (self.T @ (self.P @ f.reshape(-1)))  # M u'' of every body
        g = [self.axes[i] @ (inertial[9 + 3 * i:12 + 3 * i] - f[i]) for i in range(2)]
        return np.array([[np.hypot(gi[1], gi[2]), abs(gi[0])] for gi in g])

    def _beta(self, pair: tuple[Quintic, Quintic], moving: bool) -> Array:
        """(18, 6): the forcing's coefficients beta_j of p_j over a move (``moving``) or after
        it (the end set-point held)."""
        beta = np.zeros((18, 6))
        for j in range(6 if moving else 1):
            f = []
            for i, q in enumerate(pair):
                c = q.coeffs if moving else np.vstack([q(q.t1)[0], np.zeros((5, 3))])
                vel = (j + 1) * c[j + 1] if moving and j < 5 else np.zeros(3)
                f.append(self.K[i] @ c[j] + self.C[i] @ vel - (self.K[i] @ self.d0[i]
                                                             if j == 0 else 0.0))
            beta[9:, j] = math.factorial(j) * (self.P @ np.concatenate(f))
        return beta

    def advance(self, y: Array, t: float, t_to: float) -> Array:
        """The exact state at ``t_to`` from ``y`` at t (within the last move and after it)."""
        pair = self.moves[-1]
        knot = pair[0].t1
        if t < knot < t_to:
            return self.advance(self.advance(y, t, knot), knot, t_to)
        moving = t < knot
        tau = t - pair[0].t0 if moving else 0.0
        h = t_to - t
        key = (len(self.moves), moving, round(h, 12))
        if key not in self._expm:
            from scipy.linalg import expm

            M = np.zeros((24, 24))
            M[:18, :18] = self.A
            M[:18, 18:] = self._beta(pair, moving)
            M[np.arange(19, 24), np.arange(18, 23)] = 1.0  # p_j' = p_(j-1)
            self._expm[key] = expm(M * h)
        z = np.concatenate([y, [tau**j / math.factorial(j) for j in range(6)]])
        out = (self._expm[key] @ z)[:18]
        # the forces are internal: the centre of mass moves on at its velocity, exactly (a
        # uniform shift removes the exponential's rounding from both, relative motion untouched)
        v_err = self.common @ (out[9:] - y[9:])
        x_err = self.common @ (out[:9] - y[:9]) - h * (self.common @ y[9:])
        out[9:] -= np.tile(v_err, 3)
        out[:9] -= np.tile(x_err, 3)
        return out


def handover(cfg: CoopMissionConfig, g: Grasped) -> tuple[Stack, Array, dict]:
    """The composed LPM's grasped state as the reduced model's: the stack, its first state
    (zero displacements) and what the hand-over changed. The velocities are the mass-weighted
    projection of the composed LPM's onto the stack's (U = (T' M T)^-1 T' M v, angular
    velocities to zero): every generalised momentum the reduced model keeps is kept, the total
    linear momentum among them."""
    a = lpm_model(cfg, tuple(f.name for f in cfg.flights))
    d0 = [a.q(g.y, arm.tip) + np.cross(a.th(g.y, arm.tip), arm.tip_point)
          - a.q(g.y, arm.root) - np.cross(a.th(g.y, arm.root), arm.root_point) for arm in a.arms]
    stack = Stack(cfg, np.array(d0))
    v = g.y[30:]
    U = np.linalg.solve(stack.mass, stack.T.T @ (a.mass @ v)[:15])
    y = np.concatenate([np.zeros(9), U])
    before = a.channels(g.y)[15:]  # the recorded points' velocities, as the outputs show them
    after = a.recorded[:, :15] @ (stack.T @ U)
    return stack, y, {"handover_velocity_change": float(np.abs(after - before).max()),
                      "handover_angular_velocity": float(np.abs(v[15:]).max())}


def to_lvlh(cfg: CoopMissionConfig, stack: Stack, y: Array, x0: Array) -> Array:
    """Reduced states (n, 18) -> the 30-state: the recorded points (an end-effector's: its
    centre of mass, links included) moved from the hand-over state ``x0``, rotations held."""
    rec = lpm_model(cfg, tuple(f.name for f in cfg.flights)).recorded[:, :15] @ stack.T
    x = np.repeat(x0[None, :], y.shape[0], axis=0)
    d, v = y[:, :9] @ rec.T, y[:, 9:] @ rec.T
    for b in range(N_BODIES):
        x[:, 6 * b:6 * b + 3] = x0[6 * b:6 * b + 3] + d[:, 3 * b:3 * b + 3] @ R.T
        x[:, 6 * b + 3:6 * b + 6] = v[:, 3 * b:3 * b + 3] @ R.T
    return x


def grapple_from_servicers(cfg: CoopMissionConfig, x: Array) -> Array:
    """(2, 3): each grapple point from its servicer's centre, body axes."""
    return np.array([R.T @ (x[12:15] + R @ f.grapple_point - x[6 * i:6 * i + 3])
                     for i, f in enumerate(cfg.flights)])


def move_phase(cfg: CoopMissionConfig, stack: Stack, phase: str, lim: MoveLimits,
               goals: Array, t0: float, y0: Array, x_ref: Array,
               result: CoopResult) -> tuple[float, Array, Array]:
    """Both arms' set-points moved together so that the grapple points end at ``goals`` (2, 3)
    with the arms at rest, then ``dwell``: the phase's end time, reduced and 30-state."""
    start = time.perf_counter()
    x_now = to_lvlh(cfg, stack, y0[None, :], x_ref)[0]
    s_now = stack.setpoint(t0)[0]
    ends = stack.deflection(t0, y0) + s_now + goals - grapple_from_servicers(cfg, x_now)
    T = max(move_duration(float(np.linalg.norm(e - s)), lim.max_speed, lim.max_accel)
            for e, s in zip(ends, s_now, strict=True))
    if not T <= MAX_MOVE_S:
        raise ComputationError(f"{cfg.path}: [{phase}] max_speed, max_accel: the move would "
                               f"take {T:.3g} s")
    zero = np.zeros(3)
    stack.moves.append(tuple(Quintic.fit(t0, T, s, zero, zero, e, zero, zero)
                             for s, e in zip(s_now, ends, strict=True)))
    grid = _grid(t0, t0 + T + lim.dwell, lim.output_dt, f"{cfg.path}: [{phase}] output_dt")
    y = np.empty((grid.size, 18))
    y[0] = y0
    for k in range(1, grid.size):
        y[k] = stack.advance(y[k - 1], float(grid[k - 1]), float(grid[k]))
    stats = {"steps": grid.size - 1, "matrix_exponentials": len(stack._expm)}
    xs = to_lvlh(cfg, stack, y, x_ref)
    demand = np.array([stack.grasp_demand(float(t), yk) for t, yk in zip(grid, y, strict=True)])
    for i, f in enumerate(cfg.flights):
        over = np.nonzero(demand[:, i, 0] > stack.capacity[i])[0]
        if over.size:
            result.slips.append({"phase": phase, "grasp": f.name, "t": float(grid[over[0]]),
                                 "samples": int(over.size),
                                 "peak_demand_N": float(demand[over, i, 0].max()),
                                 "capacity_N": float(stack.capacity[i])})
    end = grapple_from_servicers(cfg, xs[-1])
    result.segments.append(Segment(phase, grid, xs, time.perf_counter() - start, {
        "model": "reduced: both grasps stuck, translational (docs/models.md)",
        "move_s": T, "dwell_s": lim.dwell, "setpoint_end": ends.tolist(), "stats": stats,
        "goal": goals.tolist(), "grapple_end": end.tolist(),
        "grapple_error_m": float(np.abs(end - goals).max()),
        "peak_tangential_demand_N": {f.name: float(demand[:, i, 0].max())
                                     for i, f in enumerate(cfg.flights)},
        "peak_normal_demand_N": {f.name: float(demand[:, i, 1].max())
                                 for i, f in enumerate(cfg.flights)},
        "static_capacity_N": {f.name: float(stack.capacity[i])
                              for i, f in enumerate(cfg.flights)},
    }))  # fmt: skip
    return float(grid[-1]), y[-1], xs[-1]


def departure(cfg: CoopMissionConfig, prop: Propagator, t_r: float, x_r: Array,
              result: CoopResult, note) -> None:
    """Release: the clamps open; each servicer-plus-arm centre of mass and the target follow the
    orbital model, each arm retracts to stowed, each servicer's separation burn after its
    delay; ends when both ee-grapple distances have reached the safe distance."""
    start = time.perf_counter()
    m = cfg.model
    grid = _grid(t_r, t_r + cfg.max_time, cfg.departure_dt, f"{cfg.path}: [departure] "
                 "output_dt (over max_time)")
    legs, burn_t = [], []
    for i, f in enumerate(cfg.flights):
        m1, m3 = m.servicers[i].mass, m.servicers[i].ee_mass
        s, e = x_r[6 * i:6 * i + 6], x_r[18 + 6 * i:24 + 6 * i]
        retract = bounded_move(t_r, e[:3] - s[:3], e[3:] - s[3:],
                               lambda _t, f=f: (R @ np.asarray(f.ee_stowed), np.zeros(3),
                                                np.zeros(3)), f.arm.max_speed, f.arm.max_accel)
        legs.append((m1, m3, (m1 * s + m3 * e) / (m1 + m3), retract, [(t_r + f.burn_delay,
                                                                          f.dv)]))
        burn_t.append(t_r + f.burn_delay)
        result.burns.append(BurnRecord(t_r + f.burn_delay, f"departure_{f.name}", "separation",
                                       np.asarray(f.dv, dtype=float)))
    grid = np.unique(np.concatenate([grid, burn_t]))

    def states(tt: Array) -> Array:
        x = np.zeros((tt.size, 6 * N_BODIES))
        x[:, 12:18] = prop(x_r[12:18], t_r, tt)
        for i, (m1, m3, g0, retract, burns) in enumerate(legs):
            g = propagate_impulsive(prop, g0, t_r, burns, tt)
            rho, rhod, _ = retract(tt)
            mc = m1 + m3
            x[:, 6 * i:6 * i + 6] = np.hstack([g[:, :3] - m3 / mc * rho, g[:, 3:] - m3 / mc * rhod])
            x[:, 18 + 6 * i:24 + 6 * i] = np.hstack([g[:, :3] + m1 / mc * rho,
                                                      g[:, 3:] + m1 / mc * rhod])
        return x

    xs = states(grid)
    xs[0] = x_r
    d = distances(xs, cfg)
    ends = []
    for i, f in enumerate(cfg.flights):
        out = np.nonzero(d[:, i] >= cfg.safe_distance)[0]
        if out.size == 0:
            raise ComputationError(f"departure: servicer {f.name}'s ee-grapple distance reached "
                                   f"only {d[:, i].max():.4g} m in {cfg.max_time:g} s, not the "
                                   f"safe distance {cfg.safe_distance:g} m; increase "
                                   f"[servicers.{f.name}.departure] dv or [departure] max_time")
        j = int(out[0])
        t_i = _crossing(lambda tt, i=i: float(distances(states(np.array([tt])), cfg)[0, i])
                        - cfg.safe_distance, float(grid[j - 1]), float(grid[j]),
                        f"departure of {f.name}", f"the safe distance {cfg.safe_distance:g} m")
        ends.append(t_i)
    t_end = max(ends)
    keep = grid < t_end
    t_dep, x_dep = np.append(grid[keep], t_end), np.vstack([xs[keep], states(np.array([t_end]))])
    result.segments.append(Segment("departure", t_dep, x_dep, time.perf_counter() - start, {
        "burn_t": {f.name: t for f, t in zip(cfg.flights, burn_t, strict=True)},
        "safe_distance_t": {f.name: t for f, t in zip(cfg.flights, ends, strict=True)}}))
    for f, t in sorted(zip(cfg.flights, ends, strict=True), key=lambda p: p[1]):
        x_t = x_dep[-1] if t == t_end else states(np.array([t]))[0]
        note(t, f.name, "departure", None, f"{f.name}: ee-grapple distance reached the safe "
             f"distance {cfg.safe_distance:g} m", x_t)
    note(t_end, None, "departure", None, "both servicers beyond the safe distance; mission "
         "complete")
