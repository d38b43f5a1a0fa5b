"""The links model: the free-running stand-in with the arm's links as bodies of their own.

The free-running stand-in (:mod:`berthcli.models.jaws`) lumps the arm's links into the
end-effector: they translate with it. In the multibody model they do not: with a six-hinge arm
the joint angles follow from the gripper's pose relative to the chaser, theta = J^-1 d, so each
link's centre of mass moves by S_b d (its shape, :func:`link_shapes`, from the hinges that
move it) on top of the chaser's rigid motion. The reported end-effector (the centre of
mass of the whole subtree, as the traces record it) then moves relative to the gripper, which
is what the lumped stand-in cannot show (docs/validation.md, the 1 mm/s grasp motion).

Here the end-effector's state q3, th3 is the gripper's: the point rigid with it that is the
whole end-effector's centre of mass at t0; what translates with u3 is the gripper's subtree
(mass m_R = m3 - sum m_b, first moment m_R c_R about that point). Each link's kinetic energy
1/2 m_b |u1 + w1 x (c_b - c1) + S_b,t d'|^2 + 1/2 w_b . I_b w_b (w_b = w1 + S_b,r d') couples
the chaser's and the gripper's velocities: one constant 20 x 20 mass matrix on (u1 u2 u3 w1 w2
w3 s_sx' s_dx'), inverted once per run. Every force is the stand-in's
(:func:`berthcli.models.jaws.generalised_forces`); friction acts through the contact's
Jacobian J_c (y, z of the pads' mean contact velocity), its stick force is -W^-1 J_c M^-1 Q with
W = J_c M^-1 J_c^T, the stick reset the impulse -W^-1 v_c. The kinetic energy is unchanged by a
common translation or rotation of all bodies, so total linear and angular momentum are exactly
conserved (:func:`momentum`). With massless links it is the stand-in.

State: the stand-in's 43. Parameter vector: the stand-in's, then m_R, m_R c_R (3), the links'
mass matrix over (u1, w1, u3, w3) (12 x 12), the whole end-effector's centre of mass over
(q1, th1, q3, th3) (3 x 12), and derived: the mass matrix and its inverse (20 x 20), K_f =
M^-1 J_c^T (20 x 2) and W = J_c K_f (2 x 2) at the grasp pose's friction levers; with their
turn (``[friction] levers = "turned"``) J_c's jaw columns follow the jaws, and
:func:`contact_map` brings both to the state.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from berthcli.models import JIT, friction, grasp, jaws
from berthcli.models import extended as ext
from berthcli.models.arm_matrix import cross_matrix, twists
from berthcli.models.friction import band_mode, friction_force, outside_band
from berthcli.models.params import SLIP, STICK, ArmLink, Geometry, layout_offsets

N_STATE = jaws.N_STATE
N_GEN = 20  # generalised velocities: y[18:36] and y[38:40]
_O = layout_offsets((("jaws", jaws.N_PARAMS), ("rigid_mass", 1), ("first", 3), ("links", 144),
                     ("com", 36), ("mass", 400), ("minv", 400), ("kf", 40), ("w0", 4)))
RIGID, FIRST, LINKS, COM, MASS, MINV, KF, W0, N_PARAMS = (
    _O[n] for n in ("rigid_mass", "first", "links", "com", "mass", "minv", "kf", "w0", "size"))
# (u1, w1, u3, w3) of the links' blocks as generalised-velocity indices; the velocities the
# links couple (with the jaws'), and the target's, which nothing couples
_Z = (0, 1, 2, 9, 10, 11, 6, 7, 8, 15, 16, 17)
_COUPLED = (*_Z, 18, 19)
_TARGET = (3, 4, 5, 12, 13, 14)


@njit(**JIT)
def _slot(i):
    """The state index of generalised velocity i."""
    return 18 + i if i < 18 else 20 + i


@njit(**JIT)
def fill_derived(p):
    """The stand-in's derived entries, then the 20 x 20 mass matrix, its inverse, K_f, W^-1."""
    jaws.fill_derived(p)
    m = np.zeros((N_GEN, N_GEN))
    for i in range(3):
        m[i, i] = p[ext.M1]
        m[3 + i, 3 + i] = p[ext.M2]
        m[9 + i, 9 + i] = p[ext.I1 + i]
        m[12 + i, 12 + i] = p[ext.I2 + i]
    ee = jaws.ee_mass_matrix(p, p[RIGID])
    idx = (6, 7, 8, 15, 16, 17, 18, 19)
    for r in range(8):
        for c in range(8):
            m[idx[r], idx[c]] += ee[r, c]
    # the gripper's first moment about q3's point: u3 . (w3 x m_R c_R) cross terms
    skew = np.zeros((3, 3))  # [m_R c_R]x
    skew[0, 1], skew[0, 2], skew[1, 2] = -p[FIRST + 2], p[FIRST + 1], -p[FIRST]
    skew[1, 0], skew[2, 0], skew[2, 1] = p[FIRST + 2], -p[FIRST + 1], p[FIRST]
    for i in range(3):
        for j in range(3):
            m[6 + i, 15 + j] -= skew[i, j]
            m[15 + j, 6 + i] -= skew[i, j]
    for r in range(12):
        for c in range(12):
            m[_Z[r], _Z[c]] += p[LINKS + 12 * r + c]
    minv = np.linalg.inv(m)
    jc = np.zeros((2, N_GEN))  # y, z of (u3 + w3 x r3 + sum_j u_j s_j' / 2) - (u2 + w2 x r2)
    r3 = (p[ext.R3], p[ext.R3 + 1], p[ext.R3 + 2])
    r2 = (p[ext.R2], p[ext.R2 + 1], p[ext.R2 + 2])
    jc[0, 7], jc[0, 4] = 1.0, -1.0
    jc[0, 15], jc[0, 17] = -r3[2], r3[0]
    jc[0, 12], jc[0, 14] = r2[2], -r2[0]
    jc[1, 8], jc[1, 5] = 1.0, -1.0
    jc[1, 15], jc[1, 16] = r3[1], -r3[0]
    jc[1, 12], jc[1, 13] = -r2[1], r2[0]
    for jj in range(2):
        j = jaws.JAW[jj]
        jc[0, 18 + jj] = 0.5 * p[j + jaws.FRIC]
        jc[1, 18 + jj] = 0.5 * p[j + jaws.FRIC + 1]
    kf = minv @ jc.T
    w = jc @ kf
    for r in range(N_GEN):
        for c in range(N_GEN):
            p[MASS + N_GEN * r + c] = m[r, c]
            p[MINV + N_GEN * r + c] = minv[r, c]
        p[KF + 2 * r] = kf[r, 0]
        p[KF + 2 * r + 1] = kf[r, 1]
    p[W0], p[W0 + 1], p[W0 + 2], p[W0 + 3] = w[0, 0], w[0, 1], w[1, 0], w[1, 1]


@njit(**JIT)
def contact_map(y, p, kf):
    """K_f = M^-1 J_c^T at the jaws' turn into ``kf`` (20 x 2), and W^-1 (a, b, d) with
    W = J_c K_f: J_c's jaw columns u_j(s_j) / 2 (:func:`grasp.pad_lever`) differ from the
    pose's by D (2 x 2), so K_f = K_f0 + M^-1 D^T and W = W0 + K_f0,jaw^T D^T + D K_f0,jaw
    + D M^-1_jaw D^T (M symmetric); the pose's levers (D = 0) give the stored maps exactly."""
    d = np.zeros((2, 2))  # the jaw columns' change from the pose's (rows y, z)
    for jj in range(2):
        j = jaws.JAW[jj]
        d[0, jj] = 0.5 * p[j + jaws.TURN] * y[jaws.S + jj]
        d[1, jj] = 0.5 * p[j + jaws.TURN + 1] * y[jaws.S + jj]
    for i in range(N_GEN):
        for r in range(2):
            kf[i, r] = p[KF + 2 * i + r] + (p[MINV + N_GEN * i + 18] * d[r, 0]
                                            + p[MINV + N_GEN * i + 19] * d[r, 1])
    w = np.zeros((2, 2))
    for r in range(2):
        for c in range(2):
            acc = 0.0
            for a in range(2):
                acc += p[KF + 2 * (18 + a) + r] * d[c, a] + d[r, a] * p[KF + 2 * (18 + a) + c]
                for b in range(2):
                    acc += d[r, a] * p[MINV + N_GEN * (18 + a) + 18 + b] * d[c, b]
            w[r, c] = p[W0 + 2 * r + c] + acc
    det = w[0, 0] * w[1, 1] - w[0, 1] * w[1, 0]
    return w[1, 1] / det, -w[0, 1] / det, w[0, 0] / det


@njit(**JIT)
def accelerations(y, p, mode, dy):
    """dy[18:36] and dy[38:40] in ``mode``: M^-1 (Q + J_c^T f); returns (F_req y, F_req z, N)."""
    fs, fd = jaws.clamp_forces(y, p)
    n_total = fs + fd
    q = jaws.generalised_forces(y, p, fs, fd)
    kf = np.empty((N_GEN, 2))
    wa, wb, wd = contact_map(y, p, kf)
    # the free relative acceleration of the contact, J_c M^-1 Q = K_f^T Q, and the levers' turn
    acy, acz = grasp.lever_bias(p, y[jaws.SD], y[jaws.SD + 1])
    for i in range(N_GEN):
        acy += kf[i, 0] * q[i]
        acz += kf[i, 1] * q[i]
    for i in _TARGET:  # the target's block of M is diagonal
        dy[_slot(i)] = p[MINV + (N_GEN + 1) * i] * q[i]
    for i in _COUPLED:
        acc = 0.0
        for k in _COUPLED:
            acc += p[MINV + N_GEN * i + k] * q[k]
        dy[_slot(i)] = acc
    fry = -(wa * acy + wb * acz)
    frz = -(wb * acy + wd * acz)
    vcx, vcy, vcz = jaws.contact_velocity(y, p)
    ffy, ffz = friction_force(mode, vcx, vcy, vcz, fry, frz, p[ext.MUD], n_total,
                              p[ext.XYZ] > 0.5)
    for i in range(N_GEN):
        dy[_slot(i)] += kf[i, 0] * ffy + kf[i, 1] * ffz
    return fry, frz, n_total


@njit(**JIT)
def rhs(y, p, mode, dy):
    """dy/dt of the links model in ``mode``; returns (F_req y, F_req z, N)."""
    for i in range(18):
        dy[i] = y[18 + i]
    dy[jaws.S] = y[jaws.SD]
    dy[jaws.S + 1] = y[jaws.SD + 1]
    fry, frz, n_total = accelerations(y, p, mode, dy)
    grasp.slip_rates(y, p, n_total, dy)
    return fry, frz, n_total


@njit(**JIT)
def switch_values(mode, y, p, v0x, v0y, v0z):
    """The two switch functions of ``mode`` (:func:`friction.switch_functions`)."""
    scratch = np.empty(N_STATE)
    fry, frz, n_total = accelerations(y, p, STICK, scratch)
    return jaws.switch_values_with(mode, y, p, fry, frz, n_total, v0x, v0y, v0z)


@njit(**JIT)
def stick_reset(y, p):
    """The impulse -W^-1 v_c at the contact, through the coupled mass matrix, in place."""
    _, vy, vz = jaws.contact_velocity(y, p)
    kf = np.empty((N_GEN, 2))
    wa, wb, wd = contact_map(y, p, kf)
    py = -(wa * vy + wb * vz)
    pz = -(wb * vy + wd * vz)
    for i in range(N_GEN):
        y[_slot(i)] += kf[i, 0] * py + kf[i, 1] * pz


@njit(**JIT)
def enter_band(y, p):
    """Reset into the band, then stick, break away or (``xyz``) slip."""
    stick_reset(y, p)
    scratch = np.empty(N_STATE)
    fry, frz, n_total = accelerations(y, p, STICK, scratch)
    vx, _, _ = jaws.contact_velocity(y, p)
    return band_mode(vx, fry, frz, p[ext.MUS], p[ext.EPSV], p[ext.XYZ] > 0.5, n_total)


@njit(**JIT)
def initial_mode(y, p):
    """Mode at the start of a run; ``y`` is reset in place when it starts inside the band."""
    vx, vy, vz = jaws.contact_velocity(y, p)
    if outside_band(vx, vy, vz, p[ext.EPSV], p[ext.XYZ] > 0.5):
        return SLIP
    return enter_band(y, p)


@njit(**JIT)
def next_mode(mode, y, p, v0x, v0y, v0z):
    """The mode after a switch of ``mode`` (reset in place where needed)."""
    g1, g2 = switch_values(mode, y, p, v0x, v0y, v0z)
    new, reset = friction.next_mode(mode, g1, g2)
    if reset:
        return enter_band(y, p)
    return new


# --------------------------------------------------------------------------------------------
# The links' blocks (numpy, once per parameter set)
# --------------------------------------------------------------------------------------------
def _deflection_map(a3: np.ndarray, b1: np.ndarray) -> np.ndarray:
    """D (6 x 12): the gripper's displacement at the arm point relative to the chaser's,
    d = (q3 + th3 x a3 - q1 - th1 x b1, th3 - th1), over (q1, th1, q3, th3)."""
    eye, zero = np.eye(3), np.zeros((3, 3))
    return np.block([[-eye, cross_matrix(b1), eye, -cross_matrix(a3)],
                     [zero, -eye, zero, eye]])


def link_shapes(hinges, links: tuple[ArmLink, ...], a3) -> list[np.ndarray]:
    """Each link's shape S_b = [J_b; R_b] J^-1 (6 x 6): its centre of mass's displacement and
    its rotation per unit displacement d of the gripper at the arm point ``a3`` (from the
    end-effector's centre of mass) relative to the chaser; J the six hinges' twists at a3, J_b
    those of the hinges that move the link at its centre of mass."""
    points = np.array([point for point, _ in hinges], dtype=np.float64)
    axes = np.array([axis for _, axis in hinges], dtype=np.float64)
    j_inv = np.linalg.inv(twists(points, axes, a3))
    return [twists(points, axes, link.com, link.moved_by) @ j_inv for link in links]


def link_blocks(hinges, links: tuple[ArmLink, ...], m3: float, a3, b1
                ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """m_R, m_R c_R (the gripper's first moment about the end-effector's centre of mass), the
    links' 12 x 12 mass matrix over (u1, w1, u3, w3) and the 3 x 12 map of the whole
    end-effector's centre of mass over (q1, th1, q3, th3) (its jaws' share aside)."""
    a3, b1 = np.asarray(a3, dtype=np.float64), np.asarray(b1, dtype=np.float64)
    d = _deflection_map(a3, b1)
    chaser_to_ee = b1 - a3  # c3 - c1: the arm's action points coincide at t0
    rigid = m3 - sum(link.mass for link in links)
    first = -sum((link.mass * np.asarray(link.com) for link in links), np.zeros(3))
    mass = np.zeros((12, 12))
    com = np.zeros((3, 12))
    com[:, 6:9] = rigid * np.eye(3)
    com[:, 9:12] = -cross_matrix(first)
    for link, shape in zip(links, link_shapes(hinges, links, a3), strict=True):
        carried = np.zeros((3, 12))  # the chaser's rigid motion of the link's centre of mass
        carried[:, :3] = np.eye(3)
        carried[:, 3:6] = -cross_matrix(np.asarray(link.com) + chaser_to_ee)
        g = carried + shape[:3] @ d
        h = shape[3:] @ d
        h[:, 3:6] += np.eye(3)
        mass += link.mass * g.T @ g + h.T @ np.diag(link.inertia) @ h
        com += link.mass * g
    return rigid, first, mass, com / m3


def arm_modes(geometry: Geometry) -> dict[str, list[float]]:
    """The six elastic modes (rad/s) of chaser, arm and gripper alone (no contact, jaws at
    rest): the arm's 6 x 6 stiffness at its action point on the bodies' mass matrix, with the
    links lumped into the end-effector (the stand-in) and as bodies (this model). Where they
    differ the links matter (docs/validation.md: the foreign arm's upper modes 25-32 %)."""
    from scipy.linalg import eigh

    a3, b1 = np.asarray(geometry.a3), np.asarray(geometry.b1)
    m1, _, m3 = geometry.masses
    d = _deflection_map(a3, b1)
    stiffness = d.T @ np.reshape(geometry.arm_stiffness, (6, 6)) @ d
    chaser = np.diag([m1] * 3 + list(geometry.inertia_chaser))
    lumped = np.zeros((12, 12))
    lumped[:6, :6] = chaser
    lumped[6:, 6:] = np.diag([m3] * 3 + list(geometry.inertia_ee))
    rigid, first, mass, _ = link_blocks(geometry.hinges, geometry.links, m3, a3, b1)
    bodies = mass + lumped
    bodies[6:9, 6:9] -= (m3 - rigid) * np.eye(3)
    bodies[6:9, 9:12] -= cross_matrix(first)
    bodies[9:12, 6:9] += cross_matrix(first)
    return {name: [float(w) for w in np.sqrt(np.abs(eigh(stiffness, m, eigvals_only=True)))[6:]]
            for name, m in (("lumped", lumped), ("links", bodies))}


def links_vector(stand_in: np.ndarray, hinges, links: tuple[ArmLink, ...]) -> np.ndarray:
    """The links model's parameter vector: a stand-in vector (:func:`jaws.jaws_vector`), then
    the links' blocks (:func:`link_blocks`) of the arm's six ``hinges`` at its action point."""
    if stand_in[jaws.LOCK] > 0.5:
        raise ValueError("the links model has no locked-jaws variant")
    v = np.zeros(N_PARAMS)
    v[: stand_in.size] = stand_in
    rigid, first, mass, com = link_blocks(hinges, links, stand_in[ext.M3],
                                          stand_in[ext.A3 : ext.A3 + 3],
                                          stand_in[ext.B1 : ext.B1 + 3])
    v[RIGID] = rigid
    v[FIRST : FIRST + 3] = first
    v[LINKS : LINKS + 144] = mass.ravel()
    v[COM : COM + 36] = com.ravel()
    fill_derived(v)
    return v


def _rigid_coordinates(y: np.ndarray) -> np.ndarray:
    """(q1, th1, q3, th3) of states (rows), or (u1, w1, u3, w3) from y[..., 18:]."""
    return np.concatenate([y[..., 0:3], y[..., 9:12], y[..., 6:9], y[..., 15:18]], axis=-1)


def channels(p: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The 18 trace channels; the end-effector's the centre of mass of the whole of it (links
    and jaws included), or the point rigid with the gripper the trace records (``ee_point``)."""
    out = ext.channels(p, y)
    if p[ext.EE_RIGID] < 0.5:
        com = p[COM : COM + 36].reshape(3, 12)
        shift, rate = jaws.ee_com_shift(y, p)
        out[..., 6:9] = _rigid_coordinates(y) @ com.T + shift
        out[..., 15:18] = _rigid_coordinates(y[..., 18:]) @ com.T + rate
    return out


def generalised_velocities(y: np.ndarray) -> np.ndarray:
    """(u1 u2 u3 w1 w2 w3 s_sx' s_dx') of states (rows)."""
    return np.concatenate([y[..., 18:36], y[..., jaws.SD : jaws.SD + 2]], axis=-1)


def momentum(y: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total linear and (linearised) angular momentum along a run (rows of ``y``): M v
    projected on a common translation of every body, and on a common rotation about the contact
    point (bodies at c1 = c3 + a3 - b1, c2 = -r2, c3 = -r3, as :func:`extended.momentum`)."""
    m = p[MASS : MASS + N_GEN * N_GEN].reshape(N_GEN, N_GEN)
    generalised = generalised_velocities(np.atleast_2d(y)) @ m
    c3 = -p[ext.R3 : ext.R3 + 3]
    centres = (c3 + p[ext.A3 : ext.A3 + 3] - p[ext.B1 : ext.B1 + 3], -p[ext.R2 : ext.R2 + 3], c3)
    lin = np.zeros((generalised.shape[0], 3))
    ang = np.zeros((generalised.shape[0], 3))
    for a in range(3):
        e = np.zeros(3)
        e[a] = 1.0
        move, turn = np.zeros(N_GEN), np.zeros(N_GEN)
        for b, c in enumerate(centres):
            move[3 * b : 3 * b + 3] = e
            turn[3 * b : 3 * b + 3] = np.cross(e, c)
            turn[9 + 3 * b : 12 + 3 * b] = e
        lin[:, a] = generalised @ move
        ang[:, a] = generalised @ turn
    return lin, ang


def start_state(p: np.ndarray, velocities: np.ndarray, spin: np.ndarray | None,
                offsets: np.ndarray, start_rates: tuple[float, float] | None,
                locked: bool = False) -> np.ndarray:
    """The initial state from the bodies' velocities at t0 (9: chaser, target, and the point
    the trace's ee channels record), their spins and the jaws' offsets s_j from equilibrium:
    the gripper's u3 solved so that the recorded point moves as given with the pads' normal
    rates ``start_rates`` (None: at rest relative to the bar), and q3 so that it starts at 0
    (:func:`jaws.start_state`'s signature; no locked variant)."""
    if locked:
        raise ValueError("the links model has no locked-jaws variant")
    state = np.zeros(N_STATE)
    state[jaws.S : jaws.S + 2] = offsets
    if spin is not None:
        state[27:36] = spin
    state[18:24] = velocities[:6]
    rates = start_rates or (0.0, 0.0)
    closing = np.array([p[j + jaws.E] for j in jaws.JAW])
    ratio = np.array([jaws.pad_closing(p, jj, offsets[jj])[1] for jj in range(2)])
    # s_j' = (rate_j - e_j (u3_x + c)) / h_j'(s_j), c the rest of the contact's x velocity
    c = (np.cross(state[33:36], p[ext.R3 : ext.R3 + 3])[0] - state[21]
         - np.cross(state[30:33], p[ext.R2 : ext.R2 + 3])[0])
    known = (np.asarray(rates) - closing * c) / ratio  # s_j' with u3_x = 0
    per_u3x = -closing / ratio
    if p[ext.EE_RIGID] > 0.5:  # the trace records a point d rigid with the gripper
        u3 = velocities[6:9] - np.cross(state[33:36], p[ext.EE_POINT : ext.EE_POINT + 3])
    else:  # the whole centre of mass: Gamma (u1, w1, u3, w3) + sum_j G_j s_j'
        com = p[COM : COM + 36].reshape(3, 12)
        weights = jaws.com_weights(p)
        given = _rigid_coordinates(state[18:])
        given[6:9] = 0.0
        lhs = com[:, 6:9] + np.outer(weights.T @ per_u3x, [1.0, 0.0, 0.0])
        u3 = np.linalg.solve(lhs, velocities[6:9] - com @ given - weights.T @ known)
    state[24:27] = u3
    state[jaws.SD : jaws.SD + 2] = known + per_u3x * u3[0]
    if p[ext.EE_RIGID] < 0.5:  # the whole centre of mass starts at 0
        shift, _ = jaws.ee_com_shift(state, p)
        state[6:9] = -np.linalg.solve(p[COM : COM + 36].reshape(3, 12)[:, 6:9], shift)
    return state


# --------------------------------------------------------------------------------------------
# The compiled interface (berthcli/models/interface.py)
# --------------------------------------------------------------------------------------------
@njit(**JIT)
def _prepare(p, y0, aux):
    fill_derived(p)


@njit(**JIT)
def _rhs(y, p, aux, mode, tau, ns, nd, dy):
    return rhs(y, p, mode, dy)


@njit(**JIT)
def _switches(mode, y, p, aux, tau, ns, nd, v0x, v0y, v0z):
    return switch_values(mode, y, p, v0x, v0y, v0z)


@njit(**JIT)
def _initial_mode(y, p, aux, tau, ns, nd):
    return initial_mode(y, p)


@njit(**JIT)
def _enter_band(y, p, aux, tau, ns, nd):
    return enter_band(y, p)


BUNDLE = jaws.BUNDLE._replace(
    name="links", title="the links model (free-running, [geometry] links = true)",
    summary="the free-running stand-in with the arm's links as bodies, 43 states",
    prepare=_prepare, rhs=_rhs, switches=_switches, initial_mode=_initial_mode,
    enter_band=_enter_band, channels=channels,
)
