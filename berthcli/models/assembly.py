"""An LPM composed of bodies and couplings (docs/models.md, "Assembly"), in plain numpy.

Rigid bodies (6 degrees of freedom, small rotations, diagonal inertia) are joined by couplings:
an **arm** (a 6 x 6 spring-damper between a point of its root body and a point of its tip body)
and a **grasp** (at a contact point between an end-effector and a target: the clamps' net normal
force X_n, the grasp's rotational spring-damper K_g, C_g and Karnopp stick-slip friction,
eq. (3)-(6)). The state, the inverse mass matrix, the contact Jacobians and the stick solve are
assembled from the couplings, and every grasp has its own friction mode, so two servicers on
one target are one composition as the bundled chaser, arm, grasp and target are another.

This is the reference form, written to be read and checked against (momentum, the extended
model), not to be fast: with one chaser, one arm, one grasp and one target it is the extended
LPM of :mod:`berthcli.models.extended` (:func:`from_extended`), whose compiled kernel tests hold
to it.

State: q (3 per body, the centres of mass' displacements), th (small rotations), u (velocities),
w (angular velocities), each block in body order: y = [q_1..q_B, th_1..th_B, u_1..u_B,
w_1..w_B]; with bodies (chaser, target, ee) the extended model's layout.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from berthcli.models import assembly_jaws as aj
from berthcli.models import friction
from berthcli.models.params import BREAKAWAY, SLIP, STICK

# A grasp whose switch function (dimensionless) is within this of zero where another grasp's
# switch is located switches with it, reset jointly (docs/models.md, "Assembly").
SIMULTANEOUS = 1e-6


def _skew(r: np.ndarray) -> np.ndarray:
    """[r]x, the matrix of r x ."""
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


@dataclass(frozen=True)
class Body:
    """A rigid body: mass (kg), principal inertia (kg m^2, world axes at t0) and the position
    of its centre of mass at t0 (m; only the angular momentum needs it)."""

    name: str
    mass: float
    inertia: np.ndarray
    centre: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class ArmCoupling:
    """A 6 x 6 spring-damper from ``root_point`` of body ``root`` to ``tip_point`` of body
    ``tip`` (offsets from the centres of mass, m): wrench on the tip -(K [d; dth] + C [d'; dth'])
    with d the tip point's displacement relative to the root point and dth the relative
    rotation (translation first, then rotation); a diagonal arm has diagonal K and C."""

    name: str
    root: int
    root_point: np.ndarray
    tip: int
    tip_point: np.ndarray
    K: np.ndarray
    C: np.ndarray


@dataclass(frozen=True)
class GraspCoupling:
    """A grasp of end-effector ``ee`` on ``target`` at one contact point (``ee_point`` and
    ``target_point`` from their centres of mass). ``axes``: rows the clamp normal (x of
    docs/models.md, from the sx clamp towards the dx clamp's side) and the two tangents, in
    world axes; the friction law and the grasp's rotational spring-damper (K_g, C_g about those
    axes) act in that frame."""

    name: str
    ee: int
    ee_point: np.ndarray
    target: int
    target_point: np.ndarray
    mu_s: float
    mu_d: float
    eps_v: float
    xyz: bool = False  # the slip speed over the normal too (eq. 6 as printed)
    net_normal: bool = True  # X_n = F_sx - F_dx acts (the extended model's term 1)
    K_g: np.ndarray = field(default_factory=lambda: np.zeros(3))
    C_g: np.ndarray = field(default_factory=lambda: np.zeros(3))
    axes: np.ndarray = field(default_factory=lambda: np.eye(3))
    capture: float = 0.0  # s after t0: the couple (and a jaw's actuator) acts from then on
    # free-running: a jaws-model vector in this frame (jaws.jaws_vector; assembly_jaws.py), its
    # clamp forces from the jaws' own state; None: trace-driven (N, X_n from a table)
    jaws: np.ndarray | None = None


class Assembly:
    """Bodies joined by arms and grasps: the assembled equations of motion.

    ``extra_mass`` (6B x 6B over (u, w)) is added to the bodies' block-diagonal mass matrix:
    the kinetic energy of what the couplings carry (an arm's links, :func:`link_mass`).
    ``recorded`` (3B x 6B over (q, th), the same map over (u, w)) gives the points a trace
    records, one per body (default: the bodies' reference points, q itself). A grasp with
    ``jaws`` adds its jaws' 7 states after the bodies' blocks (:mod:`assembly_jaws`): y = [q, th,
    u, w, s (2 per such grasp), s', sigma (3 each)], the generalised velocities v = [u, w, s'];
    without any, the layout is the bodies' alone."""

    def __init__(self, bodies: list[Body], arms: list[ArmCoupling],
                 grasps: list[GraspCoupling], extra_mass: np.ndarray | None = None,
                 recorded: np.ndarray | None = None) -> None:
        self.bodies, self.arms, self.grasps = list(bodies), list(arms), list(grasps)
        n = len(self.bodies)
        self.jawed = [i for i, g in enumerate(self.grasps) if g.jaws is not None]
        self._jaw_of = {i: k for k, i in enumerate(self.jawed)}
        nj = self.n_jawed = len(self.jawed)
        self.n_bodies, self.n_dof = n, 6 * n + 2 * nj
        self.n_state = 12 * n + aj.N_JAW_STATE * nj
        self._local = {i: aj.local_vector(self.grasps[i]) for i in self.jawed}
        self.mass = np.zeros((self.n_dof, self.n_dof))
        self.mass[: 6 * n, : 6 * n] = np.diag(np.concatenate(
            [np.repeat([b.mass for b in self.bodies], 3),
             np.concatenate([np.asarray(b.inertia, float) for b in self.bodies])]))
        if extra_mass is not None:
            self.mass[: 6 * n, : 6 * n] += extra_mass
        for k, i in enumerate(self.jawed):  # the jaws' coupling with their end-effector
            e = self.grasps[i].ee
            cols = [*range(3 * e, 3 * e + 3), *range(3 * (n + e), 3 * (n + e) + 3)]
            cross, own = aj.coupling_mass(self.grasps[i], self._local[i])
            jc = slice(6 * n + 2 * k, 6 * n + 2 * k + 2)
            self.mass[cols, jc], self.mass[jc, cols], self.mass[jc, jc] = cross, cross.T, own
        self.minv = np.linalg.inv(self.mass)
        self.recorded = (np.hstack([np.eye(3 * n), np.zeros((3 * n, 3 * n))])
                         if recorded is None else np.asarray(recorded, dtype=float))
        self._jac = [self._contact_jacobian(i) for i in range(len(self.grasps))]
        self.recorded_jaws = np.zeros((3 * n, 2 * nj))  # the recorded points' share of s
        for k, i in enumerate(self.jawed):
            e = self.grasps[i].ee
            self.recorded_jaws[3 * e : 3 * e + 3, 2 * k : 2 * k + 2] = aj.com_shift(
                self.grasps[i], self._local[i])

    # -- the state's blocks ----------------------------------------------------------------
    def q(self, y: np.ndarray, b: int) -> np.ndarray:
        return y[3 * b : 3 * b + 3]

    def th(self, y: np.ndarray, b: int) -> np.ndarray:
        k = 3 * (self.n_bodies + b)
        return y[k : k + 3]

    def u(self, y: np.ndarray, b: int) -> np.ndarray:
        k = 3 * (2 * self.n_bodies + b)
        return y[k : k + 3]

    def w(self, y: np.ndarray, b: int) -> np.ndarray:
        k = 3 * (3 * self.n_bodies + b)
        return y[k : k + 3]

    def velocities(self, y: np.ndarray) -> np.ndarray:
        """The generalised velocities v = [u, w, s'] (6B + 2J)."""
        n, nj = 12 * self.n_bodies, self.n_jawed
        return np.concatenate([y[n // 2 : n], y[n + 2 * nj : n + 4 * nj]])

    def _set_velocities(self, y: np.ndarray, v: np.ndarray) -> None:
        n, nj = 12 * self.n_bodies, self.n_jawed
        y[n // 2 : n], y[n + 2 * nj : n + 4 * nj] = v[: n // 2], v[n // 2 :]

    def jaw_state(self, y: np.ndarray, i: int) -> np.ndarray:
        """Grasp i's jaw states (s_sx, s_dx, s_sx', s_dx', sigma x y z), a copy."""
        n, nj, k = 12 * self.n_bodies, self.n_jawed, self._jaw_of[i]
        return np.concatenate([y[n + 2 * k : n + 2 * k + 2],
                               y[n + 2 * nj + 2 * k : n + 2 * nj + 2 * k + 2],
                               y[n + 4 * nj + 3 * k : n + 4 * nj + 3 * k + 3]])

    def set_jaws(self, y: np.ndarray, i: int, s: np.ndarray, rates: np.ndarray) -> None:
        """Put grasp i's jaws at s (s_sx, s_dx) with rates s' into ``y`` (in place)."""
        n, nj, k = 12 * self.n_bodies, self.n_jawed, self._jaw_of[i]
        y[n + 2 * k : n + 2 * k + 2] = s
        y[n + 2 * nj + 2 * k : n + 2 * nj + 2 * k + 2] = rates

    def jaw_channels(self, states: np.ndarray, i: int
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Grasp i's clamp forces, penetrations and their rates (n, 2 each) along ``states``
        (rows), from its jaws' own state (:func:`jaws.clamp_forces`, :func:`jaws.penetrations`)."""
        from berthcli.models import jaws as jm

        local = [self.local_state(y, i) for y in states]
        force = np.array([aj.clamp_forces(yl, self._local[i]) for yl in local])
        pen = np.array([jm.penetrations(yl, self._local[i]) for yl in local])
        return force, pen[:, :2], pen[:, 2:]

    def local_state(self, y: np.ndarray, i: int) -> np.ndarray:
        """Grasp i's state as the jaws model's (:func:`assembly_jaws.local_state`)."""
        g = self.grasps[i]
        return aj.local_state(g, *(blk(y, b) for b in (g.ee, g.target)
                                   for blk in (self.q, self.th, self.u, self.w)),
                              self.jaw_state(y, i))

    def jaw_clamps(self, y: np.ndarray, i: int) -> tuple[float, float]:
        """(F_sx, F_dx) of grasp i with jaws: eq. (2) on its own penetrations."""
        return aj.clamp_forces(self.local_state(y, i), self._local[i])

    def normal_forces(self, y: np.ndarray, n_total: np.ndarray, n_diff: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
        """Each grasp's N and X_n: a table's (the arguments) or, with jaws, the model's own."""
        n_total, n_diff = np.array(n_total, dtype=float), np.array(n_diff, dtype=float)
        for i in self.jawed:
            fs, fd = self.jaw_clamps(y, i)
            n_total[i], n_diff[i] = fs + fd, fs - fd
        return n_total, n_diff

    def _point_rows(self, b: int, r: np.ndarray) -> np.ndarray:
        """(3, 6B + 2J): the velocity u_b + w_b x r of a point r of body b as rows over v."""
        rows = np.zeros((3, self.n_dof))
        rows[:, 3 * b : 3 * b + 3] = np.eye(3)
        k = 3 * (self.n_bodies + b)
        rows[:, k : k + 3] = -_skew(r)  # w x r = -[r]x w
        return rows

    def _contact_jacobian(self, i: int) -> np.ndarray:
        """(3, 6B + 2J): the contact points' relative velocity (ee minus target) in the grasp's
        frame (normal, tangent, tangent); with jaws, the pads' mean moves u_j s_j' / 2 more
        along the tangents (the levers at the grasp pose, s = 0: :meth:`jacobian` turns them)."""
        g = self.grasps[i]
        rel = self._point_rows(g.ee, g.ee_point) - self._point_rows(g.target, g.target_point)
        jac = np.asarray(g.axes, dtype=float) @ rel
        if g.jaws is not None:
            jc = 6 * self.n_bodies + 2 * self._jaw_of[i]
            jac[1:, jc : jc + 2] = aj.friction_columns(self._local[i])
        return jac

    def jacobian(self, y: np.ndarray, i: int) -> np.ndarray:
        """Grasp i's contact Jacobian at the state ``y``: with jaws, its jaw columns at their
        turn, u_j(s_j) / 2 (:func:`assembly_jaws.friction_columns`); else the constant one."""
        if self.grasps[i].jaws is None:
            return self._jac[i]
        jac, jc = self._jac[i].copy(), 6 * self.n_bodies + 2 * self._jaw_of[i]
        jac[1:, jc : jc + 2] = aj.friction_columns(self._local[i], self.jaw_state(y, i)[:2])
        return jac

    def _bias(self, y: np.ndarray, i: int) -> np.ndarray:
        """(2,): grasp i's tangential contact acceleration beyond J v', its Jacobian's rate
        times v (:func:`assembly_jaws.lever_bias`; zero without jaws)."""
        if self.grasps[i].jaws is None:
            return np.zeros(2)
        return aj.lever_bias(self._local[i], self.jaw_state(y, i)[2:4])

    def contact_velocity(self, y: np.ndarray, i: int) -> np.ndarray:
        """Grasp i's relative contact velocity (normal, tangents)."""
        return self.jacobian(y, i) @ self.velocities(y)

    # -- forces ----------------------------------------------------------------------------
    def arm_wrench(self, y: np.ndarray, a: ArmCoupling) -> tuple[np.ndarray, np.ndarray]:
        """Force and torque of the arm on its tip at the tip point."""
        d = (self.q(y, a.tip) + np.cross(self.th(y, a.tip), a.tip_point)
             - self.q(y, a.root) - np.cross(self.th(y, a.root), a.root_point))
        v = (self.u(y, a.tip) + np.cross(self.w(y, a.tip), a.tip_point)
             - self.u(y, a.root) - np.cross(self.w(y, a.root), a.root_point))
        dth = self.th(y, a.tip) - self.th(y, a.root)
        dw = self.w(y, a.tip) - self.w(y, a.root)
        wrench = -(a.K @ np.concatenate([d, dth]) + a.C @ np.concatenate([v, dw]))
        return wrench[:3], wrench[3:]

    def grasp_couple(self, y: np.ndarray, g: GraspCoupling) -> np.ndarray:
        """The grasp's rotational spring-damper on the ee (world axes; its opposite on the
        target): -K_g (th_ee - th_target) - C_g (w_ee - w_target) in the grasp's frame."""
        rel = g.axes @ (self.th(y, g.ee) - self.th(y, g.target))
        rate = g.axes @ (self.w(y, g.ee) - self.w(y, g.target))
        return g.axes.T @ (-g.K_g * rel - g.C_g * rate)

    def applied(self, y: np.ndarray, n_diff: np.ndarray, tau: float = 0.0) -> np.ndarray:
        """The generalised forces (6B: forces, then torques about each centre of mass) of
        every coupling but friction at tau after t0: the arms, each grasp's X_n = n_diff (on
        the target along its normal, the opposite on the ee) and, from its capture on, its
        rotational spring-damper (a grasp whose jaws have not closed holds no couple). A grasp
        with jaws: X_n from its own clamp forces, the pads' couple, and its jaws' equations
        (:func:`assembly_jaws.jaw_forces`) on their coordinates."""
        nb = self.n_bodies
        f = np.zeros(self.n_dof)

        def push(b: int, force: np.ndarray, torque: np.ndarray) -> None:
            f[3 * b : 3 * b + 3] += force
            f[3 * (nb + b) : 3 * (nb + b) + 3] += torque

        for a in self.arms:
            force, torque = self.arm_wrench(y, a)
            push(a.tip, force, np.cross(a.tip_point, force) + torque)
            push(a.root, -force, np.cross(a.root_point, -force) - torque)
        for i, g in enumerate(self.grasps):
            if g.jaws is not None:
                yl = self.local_state(y, i)
                fs, fd = aj.clamp_forces(yl, self._local[i])
                couple, q_jaws, _ = aj.jaw_forces(yl, self._local[i], fs, fd, tau >= g.capture)
                couple = np.asarray(g.axes, dtype=float).T @ couple
                push(g.ee, np.zeros(3), couple)
                push(g.target, np.zeros(3), -couple)
                f -= (fs - fd) * self._jac[i][0]
                jc = 6 * nb + 2 * self._jaw_of[i]
                f[jc : jc + 2] += q_jaws
                continue
            if tau >= g.capture:
                couple = self.grasp_couple(y, g)
                push(g.ee, np.zeros(3), couple)
                push(g.target, np.zeros(3), -couple)
            if g.net_normal:
                f -= n_diff[i] * self._jac[i][0]
        return f

    def slip_rates(self, y: np.ndarray, tau: float = 0.0) -> np.ndarray:
        """sigma' (3 per grasp with jaws): the slip the pads' cone lets through (grasp.py)."""
        out = np.zeros(3 * self.n_jawed)
        for k, i in enumerate(self.jawed):
            yl = self.local_state(y, i)
            fs, fd = aj.clamp_forces(yl, self._local[i])
            out[3 * k : 3 * k + 3] = aj.jaw_forces(yl, self._local[i], fs, fd,
                                                   tau >= self.grasps[i].capture)[2]
        return out

    def _required(self, y: np.ndarray, jac: list[np.ndarray], stuck: list[int],
                  forces: np.ndarray) -> np.ndarray:
        """The tangential forces (len(stuck), 2) on the ee of the grasps ``stuck`` that keep
        their contact points together under ``forces`` at ``y``: -W^-1 (J_t M^-1 Q + b) with
        the joint compliance W = J_t M^-1 J_t^T over them (``jac``: every grasp's Jacobian at
        y) and b the Jacobians' rate times v."""
        rows = np.vstack([jac[i][1:] for i in stuck])
        bias = np.concatenate([self._bias(y, i) for i in stuck])
        return -np.linalg.solve(rows @ self.minv @ rows.T,
                                rows @ self.minv @ forces + bias).reshape(-1, 2)

    def friction(self, y: np.ndarray, modes: np.ndarray, n_total: np.ndarray,
                 n_diff: np.ndarray, tau: float = 0.0
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(generalised forces with friction, friction (G, 2) and F_req (G, 2)) in ``modes``.

        Stuck grasps carry the joint constraint force. F_req of a grasp that is not stuck is the
        force that would keep it stuck together with the stuck ones, under the others' slip
        friction (a breakaway grasp's friction, which is along its own F_req, is left out of
        the others': with one grasp, F_req = -W^-1 a_free as in the extended model)."""
        n_total, n_diff = self.normal_forces(y, n_total, n_diff)
        q = self.applied(y, n_diff, tau)
        g_all = range(len(self.grasps))
        fric = np.zeros((len(self.grasps), 2))
        req = np.zeros((len(self.grasps), 2))
        stuck = [i for i in g_all if modes[i] == STICK]
        jac = [self.jacobian(y, i) for i in g_all]
        v = [jac[i] @ self.velocities(y) for i in g_all]

        def law(i: int) -> np.ndarray:
            g = self.grasps[i]
            return np.array(friction.friction_force(modes[i], *v[i], *req[i], g.mu_d,
                                                    n_total[i], g.xyz))

        for i in g_all:
            if modes[i] == SLIP:
                fric[i] = law(i)
        for i in g_all:
            if modes[i] != STICK:
                others = q + sum((jac[k][1:].T @ fric[k] for k in g_all
                                  if k != i and modes[k] == SLIP), np.zeros_like(q))
                req[i] = self._required(y, jac, stuck + [i], others)[-1]
        for i in g_all:
            if modes[i] == BREAKAWAY:
                fric[i] = law(i)
        q = q + sum((jac[i][1:].T @ fric[i] for i in g_all if modes[i] != STICK),
                    np.zeros_like(q))
        if stuck:
            req[stuck] = fric[stuck] = self._required(y, jac, stuck, q)
            q = q + sum(jac[i][1:].T @ fric[i] for i in stuck)
        return q, fric, req

    def rhs(self, y: np.ndarray, modes: np.ndarray, n_total: np.ndarray,
            n_diff: np.ndarray, tau: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """dy/dt in ``modes`` (one friction mode per grasp) with each grasp's clamp force sum N
        and difference X_n; and F_req (G, 2), what the switch test reuses."""
        q, _, req = self.friction(y, modes, n_total, n_diff, tau)
        n, nj = 12 * self.n_bodies, self.n_jawed
        acc = self.minv @ q
        dy = np.empty(self.n_state)
        dy[: n // 2], dy[n // 2 : n] = y[n // 2 : n], acc[: n // 2]
        dy[n : n + 2 * nj], dy[n + 2 * nj : n + 4 * nj] = y[n + 2 * nj : n + 4 * nj], acc[n // 2 :]
        dy[n + 4 * nj :] = self.slip_rates(y, tau)
        return dy, req

    # -- switches and resets ---------------------------------------------------------------
    def switch_values(self, modes: np.ndarray, y: np.ndarray, n_total: np.ndarray,
                      n_diff: np.ndarray, v0: np.ndarray, tau: float = 0.0) -> np.ndarray:
        """(G, 2): each grasp's two switch functions in its mode (friction.switch_functions);
        ``v0`` (G, 3) its contact velocity at the start of the step."""
        _, req = self.rhs(y, modes, n_total, n_diff, tau)
        n_total, n_diff = self.normal_forces(y, n_total, n_diff)
        out = np.zeros((len(self.grasps), 2))
        for i, g in enumerate(self.grasps):
            out[i] = friction.switch_functions(modes[i], *self.contact_velocity(y, i), *req[i],
                                               g.mu_s, g.eps_v, g.xyz, n_total[i], *v0[i])
        return out

    def stick_reset(self, y: np.ndarray, grasps: list[int]) -> np.ndarray:
        """y after the impulse that brings the tangential contact velocity of ``grasps`` (the
        ones entering the band and those already stuck) to zero jointly, momentum conserved."""
        rows = np.vstack([self.jacobian(y, i)[1:] for i in grasps])
        v = self.velocities(y)
        impulse = -np.linalg.solve(rows @ self.minv @ rows.T, rows @ v)
        out = y.copy()
        self._set_velocities(out, v + self.minv @ (rows.T @ impulse))
        return out

    def enter_band(self, y: np.ndarray, modes: np.ndarray, entering: list[int],
                   n_total: np.ndarray, n_diff: np.ndarray, tau: float = 0.0) -> np.ndarray:
        """The modes after the grasps ``entering`` reach the stick band (``y`` reset in place,
        jointly with the grasps already stuck, so they stay stuck): each entering grasp
        sticks, breaks away or (xyz) slips by its F_req with them all stuck
        (friction.band_mode)."""
        stuck = sorted(set(entering) | {i for i, m in enumerate(modes) if m == STICK})
        y[:] = self.stick_reset(y, stuck)
        new = np.array(modes)
        new[stuck] = STICK
        _, _, req = self.friction(y, new, n_total, n_diff, tau)
        n_total, n_diff = self.normal_forces(y, n_total, n_diff)  # after the reset
        for i in entering:
            g = self.grasps[i]
            new[i] = friction.band_mode(self.contact_velocity(y, i)[0], *req[i], g.mu_s,
                                        g.eps_v, g.xyz, n_total[i])
        return new

    def initial_modes(self, y: np.ndarray, n_total: np.ndarray, n_diff: np.ndarray,
                      tau: float = 0.0) -> np.ndarray:
        """The modes at t0: slip outside the band, else the band's mode after the reset (``y``
        reset in place)."""
        modes = np.full(len(self.grasps), SLIP)
        inside = [i for i, g in enumerate(self.grasps)
                  if not friction.outside_band(*self.contact_velocity(y, i), g.eps_v, g.xyz)]
        return self.enter_band(y, modes, inside, n_total, n_diff, tau) if inside else modes

    def next_modes(self, modes: np.ndarray, y: np.ndarray, n_total: np.ndarray,
                   n_diff: np.ndarray, v0: np.ndarray, tau: float = 0.0) -> np.ndarray:
        """The modes after a located switch: every grasp whose switch function has fallen to
        <= 0 (to within :data:`SIMULTANEOUS`: grasps that reach it together switch together,
        as a mirror-symmetric case has them) changes as friction.next_mode says; those that
        enter the band are reset together (:meth:`enter_band`). ``y`` is reset in place."""
        g = self.switch_values(modes, y, n_total, n_diff, v0, tau)
        new = np.array(modes)
        entering = []
        for i in range(len(self.grasps)):
            if min(g[i]) <= SIMULTANEOUS:
                mode, reset = friction.next_mode(modes[i], *g[i])
                if reset:
                    entering.append(i)
                else:
                    new[i] = mode
        return self.enter_band(y, new, entering, n_total, n_diff, tau) if entering else new

    def momentum(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Total linear and (linearised, bodies at their t0 centres) angular momentum: the
        generalised momentum M v projected on a common translation and a common rotation."""
        nb = self.n_bodies
        generalised = self.mass @ self.velocities(y)
        lin, ang = np.zeros(3), np.zeros(3)
        for a in range(3):
            e = np.eye(3)[a]
            move, turn = np.zeros(self.n_dof), np.zeros(self.n_dof)  # the jaws' s' held
            for b, body in enumerate(self.bodies):
                move[3 * b : 3 * b + 3] = e
                turn[3 * b : 3 * b + 3] = np.cross(e, body.centre)
                turn[3 * (nb + b) : 3 * (nb + b) + 3] = e
            lin[a], ang[a] = generalised @ move, generalised @ turn
        return lin, ang

    def channels(self, states: np.ndarray) -> np.ndarray:
        """(..., 6B): the recorded points' displacements, then their velocities; an ee with
        jaws is recorded at the whole end-effector's centre of mass, which they move
        (:func:`assembly_jaws.com_shift`)."""
        half, nj = 6 * self.n_bodies, self.n_jawed
        jaws, rates = states[..., 2 * half : 2 * half + 2 * nj], states[..., 2 * half + 2 * nj :
                                                                       2 * half + 4 * nj]
        return np.concatenate([states[..., :half] @ self.recorded.T + jaws @ self.recorded_jaws.T,
                               states[..., half : 2 * half] @ self.recorded.T
                               + rates @ self.recorded_jaws.T], axis=-1)


@dataclass(frozen=True)
class Servicer:
    """One servicer holding the shared target: its body, its lumped end-effector, the arm
    between them and the grasp on the target (offsets from the centres of mass, world axes at
    t0: the arm's action point b1 from the servicer's, a3 from the ee's; the grasp point r3 from
    the ee's, r2 from the target's). ``name`` "" is the one servicer of the extended model, its
    bodies named chaser and ee."""

    name: str
    mass: float
    inertia: np.ndarray
    ee_mass: float
    ee_inertia: np.ndarray
    b1: np.ndarray
    a3: np.ndarray
    r3: np.ndarray
    r2: np.ndarray
    K: np.ndarray
    C: np.ndarray
    grasp: GraspCoupling  # its friction, K_g, C_g, axes, capture (bodies and points: compose)
    links: tuple | None = None  # (hinges, ArmLinks) from the ee's centre of mass: links as bodies


def compose(servicers: list[Servicer], target_mass: float,
            target_inertia: np.ndarray) -> Assembly:
    """Servicers on one target: bodies [servicer_<name>..., target, ee_<name>...] (with one
    servicer: the extended model's chaser, target, ee), one arm and one grasp each, the target's
    centre of mass at the origin and each servicer placed so that its couplings' points
    coincide at t0. A servicer with ``links`` has its arm's links as bodies
    (:func:`link_mass`): its ee is then the gripper, recorded at the whole end-effector's
    centre of mass."""
    n = len(servicers)
    nb = 2 * n + 1
    chasers, ees, arms, grasps = [], [], [], []
    extra, recorded = np.zeros((6 * nb, 6 * nb)), np.hstack([np.eye(3 * nb),
                                                              np.zeros((3 * nb, 3 * nb))])
    for i, s in enumerate(servicers):  # servicer i, target n, its ee n + 1 + i
        c_ee = np.asarray(s.r2, float) - np.asarray(s.r3, float)
        ee_mass = s.ee_mass
        if s.links is not None:
            ee_mass, blocks, com = link_mass(s)
            cols = _columns(nb, i, n + 1 + i)
            extra[np.ix_(cols, cols)] += blocks
            e = n + 1 + i
            recorded[3 * e : 3 * e + 3] = 0.0
            recorded[3 * e : 3 * e + 3, cols] = com
        chasers.append(Body(f"servicer_{s.name}" if s.name else "chaser", s.mass,
                            np.asarray(s.inertia, float), c_ee + s.a3 - s.b1))
        ees.append(Body(f"ee_{s.name}" if s.name else "ee", ee_mass,
                        np.asarray(s.ee_inertia, float), c_ee))
        arms.append(ArmCoupling(s.name, i, np.asarray(s.b1, float), n + 1 + i,
                                np.asarray(s.a3, float), s.K, s.C))
        grasps.append(replace(s.grasp, ee=n + 1 + i, ee_point=np.asarray(s.r3, float),
                              target=n, target_point=np.asarray(s.r2, float)))
    target = Body("target", target_mass, np.asarray(target_inertia, float))
    links = any(s.links is not None for s in servicers)
    return Assembly(chasers + [target] + ees, arms, grasps, extra if links else None,
                    recorded if links else None)


def _columns(nb: int, root: int, tip: int) -> list[int]:
    """The (u, w) indices of (u_root, w_root, u_tip, w_tip), or of (q, th) likewise."""
    return [k for b in (root, nb + root, tip, nb + tip) for k in range(3 * b, 3 * b + 3)]


def link_mass(s: Servicer) -> tuple[float, np.ndarray, np.ndarray]:
    """(the gripper's mass m_R, the 12 x 12 mass matrix over (u1, w1, u3, w3) beyond the
    bodies' own: the links' and the gripper's first moment about the whole end-effector's
    centre of mass, the 3 x 12 map of that centre of mass over (q1, th1, q3, th3)), from the
    arm's hinges and links (docs/models.md, "Links model", :func:`links.link_blocks`)."""
    from berthcli.models.arm_matrix import cross_matrix
    from berthcli.models.links import link_blocks

    hinges, links = s.links
    rigid, first, blocks, com = link_blocks(hinges, links, s.ee_mass, s.a3, s.b1)
    blocks = blocks.copy()
    blocks[6:9, 9:12] -= cross_matrix(first)  # the kinetic energy's u3 . (w3 x m_R c_R)
    blocks[9:12, 6:9] += cross_matrix(first)
    return rigid, blocks, com


def servicer_of_extended(p: np.ndarray, name: str = "",
                         axes: np.ndarray | None = None) -> Servicer:
    """The servicer of an extended parameter vector (:mod:`berthcli.models.extended`): its
    masses, inertias, offsets, arm (diagonal or matrix) and grasp, in the frame ``axes``
    (default: world axes)."""
    from berthcli.models import extended as ext

    def vec(i: int) -> np.ndarray:
        return np.array(p[i : i + 3], dtype=float)

    if p[ext.ARM6] > 0.5:
        k = np.array(p[ext.KM : ext.KM + 36]).reshape(6, 6)
        c = np.array(p[ext.CM : ext.CM + 36]).reshape(6, 6)
    else:
        k = np.diag(np.concatenate([vec(ext.KT), vec(ext.KR)]))
        c = np.diag(np.concatenate([vec(ext.CT), vec(ext.CR)]))
    grasp = GraspCoupling(name, -1, np.zeros(3), -1, np.zeros(3), float(p[ext.MUS]),
                          float(p[ext.MUD]), float(p[ext.EPSV]), bool(p[ext.XYZ] > 0.5),
                          bool(p[ext.NETX] > 0.5), vec(ext.KG), vec(ext.CG),
                          np.eye(3) if axes is None else np.asarray(axes, dtype=float))
    return Servicer(name, float(p[ext.M1]), vec(ext.I1), float(p[ext.M3]), vec(ext.I3),
                    vec(ext.B1), vec(ext.A3), vec(ext.R3), vec(ext.R2), k, c, grasp)


def from_jaws(p: np.ndarray) -> Assembly:
    """The free-running model's parameter vector (:mod:`berthcli.models.jaws`) as a
    composition: :func:`from_extended`'s, its one grasp carrying the jaws (its X_n always acts,
    as the pads' forces do); the state is the jaws model's 43."""
    from berthcli.models import extended as ext

    s = servicer_of_extended(p)
    s = replace(s, grasp=replace(s.grasp, net_normal=True, jaws=np.array(p, dtype=float)))
    return compose([s], float(p[ext.M2]), np.array(p[ext.I2 : ext.I2 + 3], dtype=float))


def from_extended(p: np.ndarray) -> Assembly:
    """The extended LPM's parameter vector as a composition: chaser, target and end-effector
    (in that order, the extended model's state), the arm from b1 on the chaser to a3 on the
    end-effector, the grasp at r3 on the end-effector and r2 on the target."""
    from berthcli.models import extended as ext

    return compose([servicer_of_extended(p)], float(p[ext.M2]),
                   np.array(p[ext.I2 : ext.I2 + 3], dtype=float))
