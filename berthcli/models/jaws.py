"""Free-running clamps: the jaws as hinged bodies, the normal forces from the model's own state.

Each jaw j in {sx, dx} is a body hinged on the end-effector, closed by a constant actuator
torque; nothing is read from a trace after its first sample (the ``"model"`` penetration
source). Built on the extended model (:mod:`berthcli.models.extended`; eq. (7) runs here as it
with zero offsets). A jaw of any layout (:class:`berthcli.models.gripper.Jaw`) enters through
its levers at the grasp pose; its coordinate is its pad's closing s_j along e_j (+x for sx, -x
for dx) from its equilibrium under the common preload F_pre. The pieces, each derived in
docs/models.md "Free-running clamps": the penetration and eq. (2)'s force
(:func:`penetrations`, :func:`clamp_forces`), the rolling pad's closing h(s) = s + curl s^2 / 2
(:func:`pad_closing`), the pads' friction at the contact point with its moment u_j . f_j about
each hinge, the grasp's couple within the pads' friction cone (:mod:`berthcli.models.grasp`),
the jaw equations (:func:`generalised_forces`). Lagrange's equations of the small-motion
kinetic energy with every force applied where it acts: momentum is conserved exactly.
End-effector and jaws share one constant 8 x 8 mass matrix, inverted once per run
(:func:`fill_derived`), which the stick force and the stick reset use, so stick holds the
contact point still while the jaws move.

State (43): the extended model's 36, then s_sx, s_dx, s_sx', s_dx', and the grasp's slip sigma
(x y z; constant 0 without the cone, :func:`grasp.has_cone`, and then outside the step
control); q3, u3 are the point that is the end-effector's centre of mass with the jaws at rest
(:func:`ee_com_shift`). ``LOCK`` (a test switch) holds the pads at their t0 penetrations: the
extended model with ``hold``. The layouts live in :mod:`berthcli.models.jaws_layout`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from berthcli.models import JIT, friction, grasp
from berthcli.models import extended as ext
from berthcli.models.contact import (
    table_end_forcing,
    table_forcing,
    table_plan_step,
    table_stage_forcing,
)
from berthcli.models.friction import band_mode, friction_force, outside_band, switch_functions
from berthcli.models.gripper import Jaw, bar_width
from berthcli.models.interface import (
    Compiled,
    copy_state,
    never,
    never_safe,
    no_closed_form,
    store_state,
)
from berthcli.models.jaws_layout import (
    AX,
    CH,
    CJ,
    CLAMPS,
    CONE,
    CURL,
    FPRE,
    FRIC,
    GAMMA,
    IC,
    IH,
    JAW,
    LEVER,
    LOCK,
    MASS,
    MINV,
    N_PARAMS,
    N_STATE,
    SD,
    SIGMA,
    TORSION,
    TURN,
    WIDTH,
    E,
    S,
)
from berthcli.models.params import SLIP, STICK


@njit(**JIT)
def fill_derived(p):
    """The extended model's derived entries and the jaws' inverse mass matrix."""
    ext.fill_derived(p)
    minv = np.linalg.inv(ee_mass_matrix(p, p[ext.M3]))
    for r in range(8):
        for c in range(8):
            p[MINV + 8 * r + c] = minv[r, c]


@njit(**JIT)
def stick_compliance(y, p):
    """W^-1 (its entries 00, 01, 11) with W the relative contact acceleration per unit friction
    (0, fy, fz) on the end-effector's pads (and its opposite on the target at r2), at the jaws'
    turn in ``y`` (their levers move with it, :func:`grasp.pad_lever`)."""
    w00, w10 = _unit_response(y, p, 1.0, 0.0)
    w01, w11 = _unit_response(y, p, 0.0, 1.0)
    det = w00 * w11 - w01 * w10
    return w11 / det, -w01 / det, w00 / det


@njit(**JIT)
def _unit_response(y, p, fy, fz):
    """The relative contact acceleration (y, z) of a friction force (0, fy, fz)."""
    acc = _ee_response(y, p, fy, fz)
    a3 = _contact_point_acc(acc, y, p)
    a2 = _target_contact_acc(p, 0.0, -fy, -fz)
    return a3[1] - a2[1], a3[2] - a2[2]


@njit(**JIT)
def ee_mass_matrix(p, mass3):
    """The end-effector's and its jaws' 8 x 8 mass matrix on (u3, w3, s_sx', s_dx'), with
    ``mass3`` the mass that translates with u3."""
    m = np.zeros((8, 8))
    for i in range(3):
        m[i, i] = mass3
        m[3 + i, 3 + i] = p[ext.I3 + i]
    for jj in range(2):
        j = JAW[jj]
        mass = p[j + MASS]
        gx, gy, gz = p[j + GAMMA], p[j + GAMMA + 1], p[j + GAMMA + 2]
        rx, ry, rz = ext._cross(p[j + CJ], p[j + CJ + 1], p[j + CJ + 2], gx, gy, gz)
        spin = p[j + IC] / p[j + LEVER]  # the jaw's own rotation phi' = s' / l about its axis
        # m (u3 + w3 x c) . gamma s' + w3 . I_c a s' / l: the kinetic energy's cross terms
        b = (mass * gx, mass * gy, mass * gz, mass * rx + spin * p[j + AX],
             mass * ry + spin * p[j + AX + 1], mass * rz + spin * p[j + AX + 2])
        for i in range(6):
            m[i, 6 + jj] = b[i]
            m[6 + jj, i] = b[i]
        m[6 + jj, 6 + jj] = p[j + IH] / (p[j + LEVER] * p[j + LEVER])
    return m


@njit(**JIT)
def _minv_row(p, r, g):
    """Row r of M^-1 g (``g`` an 8-tuple)."""
    acc = 0.0
    for c in range(8):
        acc += p[MINV + 8 * r + c] * g[c]
    return acc


@njit(**JIT)
def _minv_times(p, g):
    """The 8 accelerations (a3, al3, s_sx'', s_dx'') of generalised forces ``g``, a tuple (no
    array is allocated on this path: it runs several times per right-hand side)."""
    return (_minv_row(p, 0, g), _minv_row(p, 1, g), _minv_row(p, 2, g), _minv_row(p, 3, g),
            _minv_row(p, 4, g), _minv_row(p, 5, g), _minv_row(p, 6, g), _minv_row(p, 7, g))


@njit(**JIT)
def _ee_response(y, p, fy, fz):
    """Accelerations of the end-effector and jaws under a friction force (0, fy, fz) on its
    pads, shared equally: at the contact point r3, and u_j(s_j) . f / 2 on each jaw's hinge."""
    tx, ty, tz = ext._cross(p[ext.R3], p[ext.R3 + 1], p[ext.R3 + 2], 0.0, fy, fz)
    us, vs = grasp.pad_lever(p, 0, y[S])
    ud, vd = grasp.pad_lever(p, 1, y[S + 1])
    return _minv_times(p, (0.0, fy, fz, tx, ty, tz, 0.5 * (us * fy + vs * fz),
                           0.5 * (ud * fy + vd * fz)))


@njit(**JIT)
def _contact_point_acc(acc, y, p):
    """The pads' mean contact-point acceleration (linearised) from the 8 accelerations:
    a3 + al3 x r3 + sum_j u_j(s_j) s_j'' / 2 along y, z (the part linear in them; the levers'
    own rate is :func:`grasp.lever_bias`)."""
    ex, ey, ez = ext._cross(acc[3], acc[4], acc[5], p[ext.R3], p[ext.R3 + 1], p[ext.R3 + 2])
    oy, oz = acc[1] + ey, acc[2] + ez
    for jj in range(2):
        uy, uz = grasp.pad_lever(p, jj, y[S + jj])
        oy += 0.5 * uy * acc[6 + jj]
        oz += 0.5 * uz * acc[6 + jj]
    return acc[0] + ex, oy, oz


@njit(**JIT)
def contact_velocity(y, p):
    """Relative velocity of the contact points: the pads' mean, (u3 + w3 x r3 + sum_j u_j(s_j)
    s_j' / 2) - (u2 + w2 x r2)."""
    vx, vy, vz = ext.contact_velocity(y, p)
    for jj in range(2):
        uy, uz = grasp.pad_lever(p, jj, y[S + jj])
        vy += 0.5 * uy * y[SD + jj]
        vz += 0.5 * uz * y[SD + jj]
    return vx, vy, vz


@njit(**JIT)
def _target_contact_acc(p, fx, fy, fz):
    """The target's contact-point acceleration under a force at r2 (diagonal inertia)."""
    r2 = (p[ext.R2], p[ext.R2 + 1], p[ext.R2 + 2])
    tx, ty, tz = ext._cross(r2[0], r2[1], r2[2], fx, fy, fz)
    ax, ay, az = tx / p[ext.I2], ty / p[ext.I2 + 1], tz / p[ext.I2 + 2]
    ex, ey, ez = ext._cross(ax, ay, az, r2[0], r2[1], r2[2])
    return fx / p[ext.M2] + ex, fy / p[ext.M2] + ey, fz / p[ext.M2] + ez


@njit(**JIT)
def pad_closing(p, jj, s):
    """The pad's contact point along e_j, h(s) = s + curl s^2 / 2, and its rate per unit s',
    the lever ratio h'(s) = 1 + curl s (:attr:`berthcli.models.gripper.Jaw.curl`)."""
    curl = p[JAW[jj] + CURL]
    return s + 0.5 * curl * s * s, 1.0 + curl * s


@njit(**JIT)
def penetrations(y, p):
    """(delta_sx, delta_dx, delta_dot_sx, delta_dot_dx) from the state (eq. 2's arguments)."""
    e3x, _, _ = ext._cross_at(y, ext.TH3, p, ext.R3)
    e2x, _, _ = ext._cross_at(y, ext.TH2, p, ext.R2)
    w3x, _, _ = ext._cross_at(y, ext.W3, p, ext.R3)
    w2x, _, _ = ext._cross_at(y, ext.W2, p, ext.R2)
    rel = y[ext.Q3] + e3x - y[ext.Q2] - e2x
    rel_v = y[ext.U3] + w3x - y[ext.U2] - w2x
    sx, dx = JAW[0], JAW[1]
    closing_sx, ratio_sx = pad_closing(p, 0, y[S])
    closing_dx, ratio_dx = pad_closing(p, 1, y[S + 1])
    return (p[sx + FPRE] / p[ext.KSX] + closing_sx + p[sx + E] * rel,
            p[dx + FPRE] / p[ext.KDX] + closing_dx + p[dx + E] * rel,
            ratio_sx * y[SD] + p[sx + E] * rel_v, ratio_dx * y[SD + 1] + p[dx + E] * rel_v)


@njit(**JIT)
def clamp_forces(y, p):
    """(F_sx, F_dx): eq. (2) on the model's own penetrations; while ``LOCK``, the forces of the
    pads held where they start, F_pre + k s_j."""
    if p[LOCK] > 0.5:
        return (p[JAW[0] + FPRE] + p[ext.KSX] * y[S], p[JAW[1] + FPRE] + p[ext.KDX] * y[S + 1])
    d = penetrations(y, p)
    fs = max(0.0, p[ext.KSX] * d[0] + p[ext.CSX] * d[2])
    fd = max(0.0, p[ext.KDX] * d[1] + p[ext.CDX] * d[3])
    return fs, fd


@njit(**JIT)
def generalised_forces(y, p, fs, fd):
    """Every force but friction's on the generalised velocities, in the state's order (u1 u2
    u3 w1 w2 w3, then s_sx' s_dx': 20 numbers) at the clamp forces ``fs``, ``fd``: the arm
    at its action points, X_n = fs - fd on the target at r2 and on the end-effector at r3, the
    grasp's couple, each jaw's actuator, pad force, hinge damping and share of the couple."""
    n_total = fs + fd
    xn = fs - fd  # on the target +x at r2, on the end-effector -x at r3 (through the pads)
    fwx, fwy, fwz, trx, tr_y, trz = ext.arm_forces(y, p)
    a3 = (p[ext.A3], p[ext.A3 + 1], p[ext.A3 + 2])
    b1 = (p[ext.B1], p[ext.B1 + 1], p[ext.B1 + 2])
    r3 = (p[ext.R3], p[ext.R3 + 1], p[ext.R3 + 2])
    r2 = (p[ext.R2], p[ext.R2 + 1], p[ext.R2 + 2])
    ax, ay, az = ext._cross(a3[0], a3[1], a3[2], fwx, fwy, fwz)
    cx, cy, cz = ext._cross(r3[0], r3[1], r3[2], -xn, 0.0, 0.0)
    gx, gy, gz = grasp.grasp_torque(y, p, n_total)
    q_sx, q_dx = grasp.grasp_jaw_forces(y, p, gy, gz)
    bx, by, bz = ext._cross(b1[0], b1[1], b1[2], fwx, fwy, fwz)
    t2x, t2y, t2z = ext._cross(r2[0], r2[1], r2[2], xn, 0.0, 0.0)
    sx, dx = JAW[0], JAW[1]
    return (-fwx, -fwy, -fwz, xn, 0.0, 0.0, fwx - xn, fwy, fwz,
            -bx - trx, -by - tr_y, -bz - trz, t2x - gx, t2y - gy, t2z - gz,
            ax + trx + cx + gx, ay + tr_y + cy + gy, az + trz + cz + gz,
            p[sx + FPRE] - fs * pad_closing(p, 0, y[S])[1] + q_sx
            - p[sx + CH] / (p[sx + LEVER] * p[sx + LEVER]) * y[SD],
            p[dx + FPRE] - fd * pad_closing(p, 1, y[S + 1])[1] + q_dx
            - p[dx + CH] / (p[dx + LEVER] * p[dx + LEVER]) * y[SD + 1])


@njit(**JIT)
def accelerations(y, p, mode, dy):
    """dy[18:36] and dy[38:40] in ``mode``; returns (F_req y, F_req z, N)."""
    fs, fd = clamp_forces(y, p)
    n_total = fs + fd
    if p[LOCK] > 0.5:  # the jaws are rigid parts of the end-effector: the extended model
        fry, frz = ext.accelerations(y, p, mode, n_total, fs - fd, dy, 18)
        dy[SD] = 0.0
        dy[SD + 1] = 0.0
        return fry, frz, n_total
    q = generalised_forces(y, p, fs, fd)
    r2 = (p[ext.R2], p[ext.R2 + 1], p[ext.R2 + 2])
    acc = _minv_times(p, (q[6], q[7], q[8], q[15], q[16], q[17], q[18], q[19]))
    for i in range(3):  # chaser: the arm's reaction at b1
        dy[18 + i] = q[i] / p[ext.M1]
        dy[27 + i] = q[9 + i] / p[ext.I1 + i]
    # target: X_n at r2, before friction
    al2 = (q[12] / p[ext.I2], q[13] / p[ext.I2 + 1], q[14] / p[ext.I2 + 2])
    a2 = (q[3] / p[ext.M2], 0.0, 0.0)
    # friction at the contact point: the stick force from the free relative acceleration
    p3 = _contact_point_acc(acc, y, p)
    by, bz = grasp.lever_bias(p, y[SD], y[SD + 1])
    _, e2y, e2z = ext._cross(al2[0], al2[1], al2[2], r2[0], r2[1], r2[2])
    acy = p3[1] + by - (a2[1] + e2y)
    acz = p3[2] + bz - (a2[2] + e2z)
    w00, w01, w11 = stick_compliance(y, p)
    fry = -(w00 * acy + w01 * acz)
    frz = -(w01 * acy + w11 * acz)
    vcx, vcy, vcz = contact_velocity(y, p)
    ffy, ffz = friction_force(mode, vcx, vcy, vcz, fry, frz, p[ext.MUD], n_total,
                              p[ext.XYZ] > 0.5)
    fric = _ee_response(y, p, ffy, ffz)
    tfx, tfy, tfz = ext._cross(r2[0], r2[1], r2[2], 0.0, -ffy, -ffz)
    dy[21] = a2[0]
    dy[22] = -ffy / p[ext.M2]
    dy[23] = -ffz / p[ext.M2]
    dy[30] = al2[0] + tfx / p[ext.I2]
    dy[31] = al2[1] + tfy / p[ext.I2 + 1]
    dy[32] = al2[2] + tfz / p[ext.I2 + 2]
    for i in range(3):
        dy[24 + i] = acc[i] + fric[i]
        dy[33 + i] = acc[3 + i] + fric[3 + i]
    dy[SD] = acc[6] + fric[6]
    dy[SD + 1] = acc[7] + fric[7]
    return fry, frz, n_total


@njit(**JIT)
def rhs(y, p, mode, dy):
    """dy/dt of the free-running model in ``mode``; returns (F_req y, F_req z, N)."""
    for i in range(18):
        dy[i] = y[18 + i]
    dy[S] = y[SD]
    dy[S + 1] = y[SD + 1]
    fry, frz, n_total = accelerations(y, p, mode, dy)
    grasp.slip_rates(y, p, n_total, dy)
    return fry, frz, n_total


@njit(**JIT)
def switch_values_with(mode, y, p, fry, frz, n_total, v0x, v0y, v0z):
    """The two switch functions of ``mode`` with F_req and N already known."""
    vx, vy, vz = contact_velocity(y, p)
    return switch_functions(
        mode, vx, vy, vz, fry, frz, p[ext.MUS], p[ext.EPSV], p[ext.XYZ] > 0.5, n_total, v0x,
        v0y, v0z,
    )  # fmt: skip


@njit(**JIT)
def switch_values(mode, y, p, v0x, v0y, v0z):
    """The two switch functions of ``mode`` (:func:`friction.switch_functions`)."""
    scratch = np.empty(N_STATE)
    fry, frz, n_total = accelerations(y, p, STICK, scratch)
    return switch_values_with(mode, y, p, fry, frz, n_total, v0x, v0y, v0z)


@njit(**JIT)
def stick_reset(y, p):
    """Impulse -W^-1 v_c on the end-effector's pads (its jaws respond through the coupled mass
    matrix) and its opposite on the target at r2, in place."""
    _, vy, vz = contact_velocity(y, p)
    w00, w01, w11 = stick_compliance(y, p)
    py = -(w00 * vy + w01 * vz)
    pz = -(w01 * vy + w11 * vz)
    d = _ee_response(y, p, py, pz)
    for i in range(3):
        y[ext.U3 + i] += d[i]
        y[ext.W3 + i] += d[3 + i]
    y[SD] += d[6]
    y[SD + 1] += d[7]
    y[ext.U2 + 1] -= py / p[ext.M2]
    y[ext.U2 + 2] -= pz / p[ext.M2]
    tx, ty, tz = ext._cross(p[ext.R2], p[ext.R2 + 1], p[ext.R2 + 2], 0.0, -py, -pz)
    y[ext.W2] += tx / p[ext.I2]
    y[ext.W2 + 1] += ty / p[ext.I2 + 1]
    y[ext.W2 + 2] += tz / p[ext.I2 + 2]


@njit(**JIT)
def enter_band(y, p):
    """Reset into the band, then stick, break away or (``xyz``) slip."""
    if p[LOCK] > 0.5:
        fs, fd = clamp_forces(y, p)
        return ext.enter_band(y, p, fs + fd, fs - fd)
    stick_reset(y, p)
    scratch = np.empty(N_STATE)
    fry, frz, n_total = accelerations(y, p, STICK, scratch)
    vx, _, _ = contact_velocity(y, p)
    return band_mode(vx, fry, frz, p[ext.MUS], p[ext.EPSV], p[ext.XYZ] > 0.5, n_total)


@njit(**JIT)
def initial_mode(y, p):
    """Mode at the start of a run; ``y`` is reset in place when it starts inside the band."""
    vx, vy, vz = contact_velocity(y, p)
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


@njit(**JIT)
def absolute_tolerances(p, atol):
    """The extended model's per-state tolerances, atol (m, m/s) on the jaws' pads, the grasp
    twist's on its slip (inf: not watched, without a cone)."""
    tol = np.full(N_STATE, atol)
    inner = ext.absolute_tolerances(p, atol)
    for i in range(ext.N_STATE):
        tol[i] = inner[i]
    for a in range(3):
        tol[SIGMA + a] = inner[ext.TH3 + a] if grasp.has_cone(p) else np.inf
    return tol


def stiffest_rate(p: np.ndarray) -> tuple[str, float]:
    """The fastest rate (1/s) among the arm's modes and each jaw's pad mode, sqrt(k l^2 / I_h)
    (the pad's contact stiffness on the jaw's inertia about its hinge)."""
    return max([ext.stiffest_rate(p), *pad_modes(p)], key=lambda r: r[1])


def pad_modes(p: np.ndarray) -> list[tuple[str, float]]:
    """Each jaw's pad mode sqrt(k l^2 / I_h) (1/s), named: the pad's contact stiffness on the
    jaw's inertia about its hinge."""
    return [(f"the {clamp} jaw's pad mode sqrt(k l^2/I_h)",
             float(np.sqrt(k * p[j + LEVER] ** 2 / p[j + IH])))
            for clamp, j, k in zip(CLAMPS, JAW, (p[ext.KSX], p[ext.KDX]), strict=True)]


def com_weights(p: np.ndarray) -> np.ndarray:
    """G_j = m_j gamma_j / m3 (2 x 3): how far the whole end-effector's centre of mass moves
    per unit pad closing s_j."""
    return np.array([p[j + MASS] * p[j + GAMMA : j + GAMMA + 3] / p[ext.M3] for j in JAW])


def ee_com_shift(y: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shift of the whole end-effector's centre of mass (and its rate) from the moving jaws,
    sum_j G_j s_j (:func:`com_weights`, x y z), of a state or the rows of states ``y``."""
    shift = np.zeros(y.shape[:-1] + (3,))
    rate = np.zeros(y.shape[:-1] + (3,))
    for jj, g in enumerate(com_weights(p)):
        shift += y[..., S + jj, None] * g
        rate += y[..., SD + jj, None] * g
    return shift, rate


def start_state(p: np.ndarray, velocities: np.ndarray, spin: np.ndarray | None,
                offsets: np.ndarray, start_rates: tuple[float, float] | None,
                locked: bool = False) -> np.ndarray:
    """The state at t0 from the bodies' velocities (chaser, target, the recorded ee point), spins,
    the jaws' offsets s_j and the pads' normal rates (None: at rest on the bar); docs/models.md,
    "Initial state". Locked jaws are rigid parts of the end-effector: no rates, no correction."""
    state = np.zeros(N_STATE)
    state[S : S + 2] = offsets
    if spin is not None:
        state[27:36] = spin
    u = np.array(velocities, dtype=np.float64)
    rigid = p[ext.EE_RIGID] > 0.5
    if rigid:  # the trace records a point d rigid with the gripper: u3 = v - w3 x d
        u[6:9] -= np.cross(state[33:36], p[ext.EE_POINT : ext.EE_POINT + 3])
    if not locked:
        rates = start_rates or (0.0, 0.0)
        # s_j' = (rate_j - e_j (u3_x + c)) / h_j'(s_j); the ee's is u3 + sum_j G_j s_j'
        c = (np.cross(state[33:36], p[ext.R3 : ext.R3 + 3])[0] - u[3]
             - np.cross(state[30:33], p[ext.R2 : ext.R2 + 3])[0])
        closing = [p[JAW[jj] + E] for jj in range(2)]
        ratio = [pad_closing(p, jj, state[S + jj])[1] for jj in range(2)]
        weight = np.zeros((2, 3)) if rigid else com_weights(p)
        beta = sum(weight[jj][0] * closing[jj] / ratio[jj] for jj in range(2))
        u[6] = (u[6] - sum(weight[jj][0] * (rates[jj] - closing[jj] * c) / ratio[jj]
                           for jj in range(2))) / (1.0 - beta)
        for jj in range(2):
            state[SD + jj] = (rates[jj] - closing[jj] * (u[6] + c)) / ratio[jj]
            u[7:9] -= weight[jj][1:] * state[SD + jj]
        if not rigid:  # the whole centre of mass starts where the trace's does
            state[ext.Q3 : ext.Q3 + 3] = -ee_com_shift(state, p)[0]
    state[18:27] = u
    return state


def momentum(y: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total linear and angular momentum (as :func:`extended.momentum`) with the jaws' share:
    each jaw's centre of mass moves gamma_j s_j' relative to the end-effector."""
    lin, ang = ext.momentum(y[:, : ext.N_STATE], p)
    y = np.atleast_2d(y)
    centre3 = -p[ext.R3 : ext.R3 + 3]
    for jj in range(2):
        j = JAW[jj]
        v = np.outer(y[:, SD + jj], p[j + MASS] * p[j + GAMMA : j + GAMMA + 3])
        lin += v
        ang += np.cross(centre3 + p[j + CJ : j + CJ + 3], v)
        ang += np.outer(y[:, SD + jj] * p[j + IC] / p[j + LEVER], p[j + AX : j + AX + 3])
    return lin, ang


def jaws_vector(extended: np.ndarray, jaws: tuple[Jaw, Jaw], preload: tuple[float, float],
                locked: bool = False, point: bool = False, torsion: float = 0.0,
                cone: bool = True, turn: bool = False) -> np.ndarray:
    """This model's parameter vector: an extended-model vector, then each jaw's levers and
    preload F_pre (N). ``point``: the paper model's point jaws (no rotation, no friction
    moments). ``torsion``: the pads' torsional friction coefficient mu_t (m; 0: no limit);
    ``cone``: the grasp's couple in the pads' cone (else the torsion alone limited); ``turn``:
    the friction levers follow the jaws' turn (``[friction] levers = "turned"``), else they
    stay the grasp pose's."""
    v = np.zeros(N_PARAMS)
    v[: extended.size] = extended
    for start, jaw, force in zip(JAW, jaws, preload, strict=True):
        v[start + E] = jaw.closing
        v[start + LEVER] = jaw.lever
        v[start + CURL] = jaw.curl
        v[start + MASS] = jaw.mass
        v[start + GAMMA : start + GAMMA + 3] = jaw.gamma
        v[start + IC] = jaw.inertia
        v[start + IH] = jaw.hinge_inertia
        v[start + CH] = jaw.damping
        v[start + FPRE] = force
        if not point:
            v[start + CJ : start + CJ + 3] = jaw.com
            v[start + AX : start + AX + 3] = jaw.unit_axis
            v[start + FRIC : start + FRIC + 2] = jaw.friction
            if turn:
                v[start + TURN : start + TURN + 2] = jaw.turn
    if not point:
        v[WIDTH] = bar_width(jaws)
    v[TORSION] = torsion
    v[CONE] = 1.0 if cone else 0.0
    v[LOCK] = 1.0 if locked else 0.0
    fill_derived(v)
    return v


# --------------------------------------------------------------------------------------------
# The compiled interface (berthcli/models/interface.py): no forcing table, the clamps' own state
# --------------------------------------------------------------------------------------------
@njit(**JIT)
def _prepare(p, y0, aux):
    fill_derived(p)


@njit(**JIT)
def _rhs(y, p, aux, mode, tau, ns, nd, dy):
    return rhs(y, p, mode, dy)


@njit(**JIT)
def _velocity(y, p, aux, tau):
    return contact_velocity(y, p)


@njit(**JIT)
def _switches(mode, y, p, aux, tau, ns, nd, v0x, v0y, v0z):
    return switch_values(mode, y, p, v0x, v0y, v0z)


@njit(**JIT)
def _switches_with(mode, y, p, aux, tau, ns, nd, fry, frz, n, v0x, v0y, v0z):
    return switch_values_with(mode, y, p, fry, frz, n, v0x, v0y, v0z)


@njit(**JIT)
def _initial_mode(y, p, aux, tau, ns, nd):
    return initial_mode(y, p)


@njit(**JIT)
def _enter_band(y, p, aux, tau, ns, nd):
    return enter_band(y, p)


def channels(p, y):
    """The 18 trace channels; the end-effector's is the centre of mass of the whole of it, its
    jaws included (:func:`ee_com_shift`), or the point rigid with the gripper that the trace
    records (``ee_point``)."""
    out = ext.channels(p, y)
    if p[ext.EE_RIGID] < 0.5:
        shift, rate = ee_com_shift(y, p)
        out[..., 6:9] += shift
        out[..., 15:18] += rate
    return out


def clamp_channels(p, y, t, pen_t, pen_d, pen_r):
    """Each clamp's normal force, penetration and its rate from the jaws' own state."""
    p = np.ascontiguousarray(p)
    force = np.array([clamp_forces(row, p) for row in y])
    pen = np.array([penetrations(row, p) for row in y])
    return force, pen[:, :2], pen[:, 2:]


BUNDLE = Compiled(
    name="jaws", title="the free-running clamps (penetration = \"model\")",
    summary="the extended model with the jaws as hinged bodies, 43 states",
    n_state=N_STATE, n_out=N_STATE, n_aux=0, linear_stick=False, free_running=True,
    prepare=_prepare, clamp_law=ext.BUNDLE.clamp_law, start=copy_state,
    tolerances=absolute_tolerances, rhs=_rhs, velocity=_velocity,
    switches=_switches, switches_with=_switches_with,
    initial_mode=_initial_mode, enter_band=_enter_band,
    plan_step=table_plan_step, forcing=table_forcing, stage_forcing=table_stage_forcing,
    end_forcing=table_end_forcing, probes=never, stick_safe=never_safe,
    store=store_state, finish=no_closed_form,
    stiffest_rate=stiffest_rate, friction_step_rate=ext.friction_step_rate, channels=channels,
    clamps=clamp_channels,
)
