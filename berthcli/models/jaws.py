"""Free-running clamps: the jaws as hinged bodies, the normal forces from the model's own state.

With ``penetration = "trace"`` the LPM replays the multibody run's penetrations; here (the
``"model"`` source) each jaw j in {sx, dx} is a body hinged on the end-effector, closed by a
constant actuator torque tau_j, and nothing is read from a trace after its first sample. Built on
the extended model (:mod:`berthcli.models.extended`, 36 states); the paper's eq. (7) runs here
too, as the extended model with zero offsets.

Jaw j (small rotation phi_j; its pad moves s_j = L phi_j along the closing direction e_j, +x for
sx and -x for dx, relative to the gripper, from its equilibrium under the preload; both jaws
have the same actuator, F_pre the same):

- penetration, eq. (2): delta_j = delta0_j + h_j(s_j) + e_j (p3 - p2)_x, with p3 = q3 + th3 x r3
  and p2 = q2 + th2 x r2 the contact points of the end-effector and the target; delta0_j =
  F_pre,j / k_j; F_j = max(0, k_j delta_j + c_j delta_dot_j), delta_dot_j = h_j'(s_j) s_j' + ...;
- the pad's closing h_j(s) = s + rho s^2 / (2 L^2) (to second order in the turn): a sphere pad of
  radius rho rolls on the bar face, so the normal force's lever about the hinge is
  L h_j'(s) = L + rho s / L. At constant torque a turn changes the pad's force by -F rho s / L^2:
  with the end-effector slid by dx along the bar the two pads differ by 2 F rho dx / L^2 (234 N/m
  in the bundled model), the net clamp force the multibody run shows and a point pad lacks;
- jaw equation: I_h / L^2 s_j'' + (m d / L) e_j . (a3 + al3 x c_j) + (I_c / L) a_j . al3
  = F_pre,j - F_j h_j'(s_j) - (c_h / L^2) s_j', with tau_j = L F_pre,j the actuator torque, m
  the jaw's mass, d the distance of its centre of mass from the hinge axis a_j, I_c its inertia
  about its centre of mass along a_j, I_h = I_c + m d^2, c_h the hinge damping and c_j its
  centre of mass from the end-effector's;
- the target receives X_n = F_sx - F_dx along +x at its grapple point, the end-effector -X_n at
  the contact line (the pads' reactions), and the jaws' inertial coupling terms (m d / L) e_j
  s_j'' along x and their moments.

These are Lagrange's equations of the small-motion kinetic energy, so total linear and angular
momentum are conserved exactly. The end-effector and its jaws share one constant 8 x 8 mass
matrix (a3, al3, s_sx'', s_dx''), inverted once per run (:func:`fill_derived`); the stick force,
the contact compliance W and the stick reset use it, so stick keeps the contact points exactly
together also while the jaws move.

State (40): the extended model's 36, then s_sx, s_dx, s_sx', s_dx'. Its q3, u3 are the point of
the end-effector that is its centre of mass with the jaws at rest; the centre of mass of the whole
14 kg (what a trace records) is q3 + sum_j (m d / L)_j e_j s_j / m3 along x
(:func:`ee_com_shift`).

``LOCK`` (a test switch): the pads are held at their t0 penetrations, the forces at F_pre: then
the model is exactly the extended model with the ``hold`` source, by construction.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from berthcli.models import JIT, friction
from berthcli.models import extended as ext
from berthcli.models.contact import (
    table_end_forcing,
    table_forcing,
    table_plan_step,
    table_stage_forcing,
)
from berthcli.models.friction import band_mode, friction_force, outside_band, switch_functions
from berthcli.models.interface import (
    Compiled,
    copy_state,
    never,
    never_safe,
    no_closed_form,
    store_state,
)
from berthcli.models.params import SLIP, STICK, Jaw, layout_offsets

CLAMPS = ("sx", "dx")
# The parameter vector: the extended model's, then per clamp (sx, dx) the jaw's closing
# direction along x (+1 or -1), lever L from hinge to pad, mass, distance d of its centre of
# mass from the hinge axis, inertia about its centre of mass along the hinge axis, hinge damping
# c_h, preload F_pre = tau / L, its centre of mass from the end-effector's (3), the hinge axis
# (3), the pad's radius; then the lock switch and the derived inverse mass matrix (8 x 8) and
# compliance (a, b, d)
JAW_FIELDS = (("closing", 1), ("lever", 1), ("mass", 1), ("com_distance", 1), ("inertia", 1),
              ("damping", 1), ("preload", 1), ("com", 3), ("axis", 3), ("pad_radius", 1))
_J = layout_offsets(JAW_FIELDS)
E, LEVER, MASS, DCOM, IC, CH, FPRE, CJ, AX, RPAD = (_J[n] for n, _ in JAW_FIELDS)
JAW_BLOCK = _J["size"]
_O = layout_offsets((("extended", ext.N_PARAMS), ("sx", JAW_BLOCK), ("dx", JAW_BLOCK),
                     ("lock", 1), ("minv", 64), ("wj", 3)))
JAW = (_O["sx"], _O["dx"])
LOCK, MINV, WJ, N_PARAMS = _O["lock"], _O["minv"], _O["wj"], _O["size"]

N_STATE = ext.N_STATE + 4
S, SD = ext.N_STATE, ext.N_STATE + 2  # s_sx, s_dx, then their rates


@njit(**JIT)
def fill_derived(p):
    """The extended model's derived entries, the jaws' inverse mass matrix and compliance."""
    ext.fill_derived(p)
    m = np.zeros((8, 8))
    for i in range(3):
        m[i, i] = p[ext.M3]
        m[3 + i, 3 + i] = p[ext.I3 + i]
    for jj in range(2):
        j = JAW[jj]
        lever = p[j + LEVER]
        g = coupling(p, jj)  # (m d / L) e_j, along x
        cy, cz = p[j + CJ + 1], p[j + CJ + 2]
        spin = p[j + IC] / lever  # the jaw's own rotation phi' = s' / L about its hinge axis
        # m (u3 + w3 x c) . (d / L) e s' + w3 . I_c a s' / L: the kinetic energy's cross terms
        b = (g, 0.0, 0.0, spin * p[j + AX], g * cz + spin * p[j + AX + 1],
             -g * cy + spin * p[j + AX + 2])
        for i in range(6):
            m[i, 6 + jj] = b[i]
            m[6 + jj, i] = b[i]
        hinge = p[j + IC] + p[j + MASS] * p[j + DCOM] ** 2  # about the hinge axis
        m[6 + jj, 6 + jj] = hinge / (lever * lever)
    minv = np.linalg.inv(m)
    for r in range(8):
        for c in range(8):
            p[MINV + 8 * r + c] = minv[r, c]
    # tangential compliance: relative contact acceleration per unit friction (0, fy, fz) on the
    # end-effector at r3 (and its opposite on the target at r2)
    w = np.zeros((2, 2))
    for col in range(2):
        f = np.zeros(3)
        f[1 + col] = 1.0
        acc = _ee_response(p, f[0], f[1], f[2])
        a3 = _contact_point_acc(acc, p)
        a2 = _target_contact_acc(p, -f[0], -f[1], -f[2])
        for row in range(2):
            w[row, col] = a3[1 + row] - a2[1 + row]
    det = w[0, 0] * w[1, 1] - w[0, 1] * w[1, 0]
    p[WJ], p[WJ + 1], p[WJ + 2] = w[1, 1] / det, -w[0, 1] / det, w[0, 0] / det


@njit(**JIT)
def coupling(p, jj):
    """(m d / L) e_j: the x momentum of jaw ``jj``'s centre of mass per unit pad rate s_j'."""
    j = JAW[jj]
    return p[j + MASS] * p[j + DCOM] / p[j + LEVER] * p[j + E]


@njit(**JIT)
def _minv_times(p, g):
    """The 8 accelerations (a3, al3, s_sx'', s_dx'') of generalised forces ``g``."""
    out = np.zeros(8)
    for r in range(8):
        acc = 0.0
        for c in range(8):
            acc += p[MINV + 8 * r + c] * g[c]
        out[r] = acc
    return out


@njit(**JIT)
def _ee_response(p, fx, fy, fz):
    """Accelerations of the end-effector and jaws under a force at the contact point r3."""
    tx, ty, tz = ext._cross(p[ext.R3], p[ext.R3 + 1], p[ext.R3 + 2], fx, fy, fz)
    g = np.zeros(8)
    g[0], g[1], g[2], g[3], g[4], g[5] = fx, fy, fz, tx, ty, tz
    return _minv_times(p, g)


@njit(**JIT)
def _contact_point_acc(acc, p):
    """a3 + al3 x r3 (linearised) from the 8 accelerations."""
    ex, ey, ez = ext._cross(acc[3], acc[4], acc[5], p[ext.R3], p[ext.R3 + 1], p[ext.R3 + 2])
    return np.array([acc[0] + ex, acc[1] + ey, acc[2] + ez])


@njit(**JIT)
def _target_contact_acc(p, fx, fy, fz):
    """The target's contact-point acceleration under a force at r2 (diagonal inertia)."""
    r2 = (p[ext.R2], p[ext.R2 + 1], p[ext.R2 + 2])
    tx, ty, tz = ext._cross(r2[0], r2[1], r2[2], fx, fy, fz)
    ax, ay, az = tx / p[ext.I2], ty / p[ext.I2 + 1], tz / p[ext.I2 + 2]
    ex, ey, ez = ext._cross(ax, ay, az, r2[0], r2[1], r2[2])
    return np.array([fx / p[ext.M2] + ex, fy / p[ext.M2] + ey, fz / p[ext.M2] + ez])


@njit(**JIT)
def pad_closing(p, jj, s):
    """The pad's contact point along e_j, s + rho s^2 / (2 L^2), and its rate per unit s', the
    lever ratio 1 + rho s / L^2: a sphere pad of radius rho rolls on the bar face as the jaw
    turns by s / L, so the normal force's lever about the hinge is L + rho s / L."""
    j = JAW[jj]
    curl = p[j + RPAD] / (p[j + LEVER] * p[j + LEVER])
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
    out = np.empty(4)
    for jj in range(2):
        j = JAW[jj]
        k = p[ext.KSX] if jj == 0 else p[ext.KDX]
        closing, ratio = pad_closing(p, jj, y[S + jj])
        out[jj] = p[j + FPRE] / k + closing + p[j + E] * rel
        out[2 + jj] = ratio * y[SD + jj] + p[j + E] * rel_v
    return out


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
def accelerations(y, p, mode, dy):
    """dy[18:36] and dy[38:40] in ``mode``; returns (F_req y, F_req z, N)."""
    fs, fd = clamp_forces(y, p)
    n_total = fs + fd
    if p[LOCK] > 0.5:  # the jaws are rigid parts of the end-effector: the extended model
        fry, frz = ext.accelerations(y, p, mode, n_total, fs - fd, dy, 18)
        dy[SD] = 0.0
        dy[SD + 1] = 0.0
        return fry, frz, n_total
    xn = fs - fd  # on the target +x at r2, on the end-effector -x at r3 (through the pads)
    fwx, fwy, fwz, trx, tr_y, trz = ext.arm_forces(y, p)
    a3 = (p[ext.A3], p[ext.A3 + 1], p[ext.A3 + 2])
    b1 = (p[ext.B1], p[ext.B1 + 1], p[ext.B1 + 2])
    r3 = (p[ext.R3], p[ext.R3 + 1], p[ext.R3 + 2])
    r2 = (p[ext.R2], p[ext.R2 + 1], p[ext.R2 + 2])
    ax, ay, az = ext._cross(a3[0], a3[1], a3[2], fwx, fwy, fwz)
    cx, cy, cz = ext._cross(r3[0], r3[1], r3[2], -xn, 0.0, 0.0)
    g = np.empty(8)
    g[0], g[1], g[2] = fwx - xn, fwy, fwz
    gx, gy, gz = ext.grasp_torque(y, p)
    g[3], g[4], g[5] = ax + trx + cx + gx, ay + tr_y + cy + gy, az + trz + cz + gz
    for jj in range(2):
        j = JAW[jj]
        force = fs if jj == 0 else fd
        ratio = pad_closing(p, jj, y[S + jj])[1]
        g[6 + jj] = (p[j + FPRE] - force * ratio
                     - p[j + CH] / (p[j + LEVER] * p[j + LEVER]) * y[SD + jj])
    acc = _minv_times(p, g)
    # chaser: the arm's reaction at b1
    bx, by, bz = ext._cross(b1[0], b1[1], b1[2], fwx, fwy, fwz)
    dy[18] = -fwx / p[ext.M1]
    dy[19] = -fwy / p[ext.M1]
    dy[20] = -fwz / p[ext.M1]
    dy[27] = (-bx - trx) / p[ext.I1]
    dy[28] = (-by - tr_y) / p[ext.I1 + 1]
    dy[29] = (-bz - trz) / p[ext.I1 + 2]
    # target: X_n at r2, before friction
    t2x, t2y, t2z = ext._cross(r2[0], r2[1], r2[2], xn, 0.0, 0.0)
    al2 = ((t2x - gx) / p[ext.I2], (t2y - gy) / p[ext.I2 + 1], (t2z - gz) / p[ext.I2 + 2])
    a2 = (xn / p[ext.M2], 0.0, 0.0)
    # friction at the contact point: the stick force from the free relative acceleration
    p3 = _contact_point_acc(acc, p)
    _, e2y, e2z = ext._cross(al2[0], al2[1], al2[2], r2[0], r2[1], r2[2])
    acy = p3[1] - (a2[1] + e2y)
    acz = p3[2] - (a2[2] + e2z)
    fry = -(p[WJ] * acy + p[WJ + 1] * acz)
    frz = -(p[WJ + 1] * acy + p[WJ + 2] * acz)
    vcx, vcy, vcz = ext.contact_velocity(y, p)
    ffy, ffz = friction_force(mode, vcx, vcy, vcz, fry, frz, p[ext.MUD], n_total,
                              p[ext.XYZ] > 0.5)
    fric = _ee_response(p, 0.0, ffy, ffz)
    for i in range(8):
        acc[i] += fric[i]
    tfx, tfy, tfz = ext._cross(r2[0], r2[1], r2[2], 0.0, -ffy, -ffz)
    dy[21] = a2[0]
    dy[22] = -ffy / p[ext.M2]
    dy[23] = -ffz / p[ext.M2]
    dy[30] = al2[0] + tfx / p[ext.I2]
    dy[31] = al2[1] + tfy / p[ext.I2 + 1]
    dy[32] = al2[2] + tfz / p[ext.I2 + 2]
    for i in range(3):
        dy[24 + i] = acc[i]
        dy[33 + i] = acc[3 + i]
    dy[SD] = acc[6]
    dy[SD + 1] = acc[7]
    return fry, frz, n_total


@njit(**JIT)
def rhs(y, p, mode, dy):
    """dy/dt of the free-running model in ``mode``; returns (F_req y, F_req z, N)."""
    for i in range(18):
        dy[i] = y[18 + i]
    dy[S] = y[SD]
    dy[S + 1] = y[SD + 1]
    return accelerations(y, p, mode, dy)


@njit(**JIT)
def switch_values_with(mode, y, p, fry, frz, n_total, v0x, v0y, v0z):
    """The two switch functions of ``mode`` with F_req and N already known."""
    vx, vy, vz = ext.contact_velocity(y, p)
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
    """Impulse -W^-1 v_c on the end-effector at r3 (its jaws respond through the coupled mass
    matrix) and its opposite on the target at r2, in place."""
    _, vy, vz = ext.contact_velocity(y, p)
    py = -(p[WJ] * vy + p[WJ + 1] * vz)
    pz = -(p[WJ + 1] * vy + p[WJ + 2] * vz)
    d = _ee_response(p, 0.0, py, pz)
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
    vx, _, _ = ext.contact_velocity(y, p)
    return band_mode(vx, fry, frz, p[ext.MUS], p[ext.EPSV], p[ext.XYZ] > 0.5, n_total)


@njit(**JIT)
def initial_mode(y, p):
    """Mode at the start of a run; ``y`` is reset in place when it starts inside the band."""
    vx, vy, vz = ext.contact_velocity(y, p)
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
    """The extended model's per-state tolerances, then atol (m, m/s) on the jaws' pads."""
    tol = np.full(N_STATE, atol)
    inner = ext.absolute_tolerances(p, atol)
    for i in range(ext.N_STATE):
        tol[i] = inner[i]
    return tol


def stiffest_rate(p: np.ndarray) -> tuple[str, float]:
    """The fastest rate (1/s) among the arm's modes and each jaw's pad mode, sqrt(k L^2 / I_h)
    (the pad's contact stiffness on the jaw's inertia about its hinge)."""
    rates = [ext.stiffest_rate(p)]
    for jj, clamp in enumerate(CLAMPS):
        j = JAW[jj]
        k = p[ext.KSX] if jj == 0 else p[ext.KDX]
        hinge = p[j + IC] + p[j + MASS] * p[j + DCOM] ** 2
        rates.append((f"the {clamp} jaw's pad mode sqrt(k L^2/I_h)",
                      float(np.sqrt(k * p[j + LEVER] ** 2 / hinge))))
    return max(rates, key=lambda r: r[1])


def ee_com_shift(y: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x shift of the whole end-effector's centre of mass (and its rate) from the moving jaws,
    sum_j (m d / L)_j e_j s_j / m3, per row of ``y``."""
    y = np.atleast_2d(y)
    shift = np.zeros(y.shape[0])
    rate = np.zeros(y.shape[0])
    for jj in range(2):
        g = coupling(p, jj) / p[ext.M3]
        shift += g * y[:, S + jj]
        rate += g * y[:, SD + jj]
    return shift, rate


def momentum(y: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total linear and angular momentum (as :func:`extended.momentum`) with the jaws' share:
    each jaw's centre of mass moves (d / L) e_j s_j' relative to the end-effector."""
    lin, ang = ext.momentum(y[:, : ext.N_STATE], p)
    y = np.atleast_2d(y)
    centre3 = -p[ext.R3 : ext.R3 + 3]
    for jj in range(2):
        j = JAW[jj]
        v = np.zeros((y.shape[0], 3))
        v[:, 0] = coupling(p, jj) * y[:, SD + jj]
        lin += v
        ang += np.cross(centre3 + p[j + CJ : j + CJ + 3], v)
        ang += np.outer(y[:, SD + jj] * p[j + IC] / p[j + LEVER], p[j + AX : j + AX + 3])
    return lin, ang


def jaws_vector(extended: np.ndarray, jaws: tuple[Jaw, Jaw], preload: tuple[float, float],
                locked: bool = False) -> np.ndarray:
    """The free-running model's parameter vector (:mod:`berthcli.models.jaws`): an extended-model
    vector, then each jaw and its preload F_pre (N, the actuator torque over the lever)."""
    v = np.zeros(N_PARAMS)
    v[: extended.size] = extended
    for start, jaw, force in zip(JAW, jaws, preload, strict=True):
        v[start + E] = jaw.closing
        v[start + LEVER] = jaw.lever
        v[start + MASS] = jaw.mass
        v[start + DCOM] = jaw.com_distance
        v[start + IC] = jaw.inertia
        v[start + CH] = jaw.damping
        v[start + FPRE] = force
        v[start + CJ : start + CJ + 3] = jaw.com
        v[start + AX : start + AX + 3] = jaw.axis
        v[start + RPAD] = jaw.pad_radius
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
    jaws included (:func:`ee_com_shift`)."""
    out = ext.channels(p, y)
    for jj in range(2):
        g = coupling(p, jj) / p[ext.M3]
        out[..., 6] += g * y[..., S + jj]
        out[..., 15] += g * y[..., SD + jj]
    return out


def clamp_channels(p, y, t, pen_t, pen_d, pen_r):
    """Each clamp's normal force, penetration and its rate from the jaws' own state."""
    p = np.ascontiguousarray(p)
    force = np.array([clamp_forces(row, p) for row in y])
    pen = np.array([penetrations(row, p) for row in y])
    return force, pen[:, :2], pen[:, 2:]


BUNDLE = Compiled(
    name="jaws", title="the free-running clamps (penetration = \"model\")",
    summary="the extended model with the jaws as hinged bodies, 40 states",
    n_state=N_STATE, n_out=N_STATE, n_aux=0, linear_stick=False, free_running=True,
    prepare=_prepare, clamp_law=ext.BUNDLE.clamp_law, start=copy_state,
    tolerances=absolute_tolerances, rhs=_rhs, velocity=ext.BUNDLE.velocity,
    switches=_switches, switches_with=_switches_with,
    initial_mode=_initial_mode, enter_band=_enter_band,
    plan_step=table_plan_step, forcing=table_forcing, stage_forcing=table_stage_forcing,
    end_forcing=table_end_forcing, probes=never, stick_safe=never_safe,
    store=store_state, finish=no_closed_form,
    stiffest_rate=stiffest_rate, friction_step_rate=ext.friction_step_rate, channels=channels,
    clamps=clamp_channels,
)
