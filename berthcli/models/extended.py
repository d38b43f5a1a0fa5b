"""Extended LPM (docs/models.md): end-effector and target rotation and the net clamp force.

The paper's eq. (7) treats the end-effector and the target as points and lets the two clamps'
normal forces cancel. Three pieces of physics that it leaves out close most of the gap to a
multibody model (docs/models.md):

1. **Net clamp force along x**: X_n = F_p,sx - F_p,dx acts on the target along +x at the grapple
   point and on the end-effector along -x at the contact line (no new parameter).
2. **End-effector rotation**: a rigid body of inertia I3 whose centre of mass sits behind the
   contact line (offset r3 from the COM to the contact point, a3 from the COM to the wrist). The
   arm acts at the wrist: a translational spring-damper K_t, C_t on the wrist displacement
   relative to the chaser's attachment point, and a rotational one K_r, C_r on the relative
   rotation.
3. **Target rotation**: the grapple point sits r2 from the target's COM, so the target's inertia
   I2 enters the tangential dynamics at the contact.

Every force is an action-reaction pair at one point (the arm's at the wrist, which coincides with
the chaser's attachment point b1 at t0; the clamps' at the contact point), and the chaser's small
rotation (inertia I1) takes the arm's reaction moment, so total linear and angular momentum are
conserved exactly by the linearised (small-angle) equations.

Friction acts at the contact point: the tangential relative velocity is that of the contact
points, (u3 + w3 x r3) - (u2 + w2 x r2); the force that keeps it stuck is F_req = -W^-1 a_free
with W the effective compliance of the contact (tangential block of
(1/m3 + 1/m2) E - [r3]x I3^-1 [r3]x - [r2]x I2^-1 [r2]x); the stick reset applies the impulse
-W^-1 v_c to both bodies, translation and rotation. Modes and switches are those of
:mod:`berthcli.models.friction`.

State ``y`` (36): q1 q2 q3 (displacements of chaser, target, ee COMs), th1 th2 th3 (small
rotations), u1 u2 u3, w1 w2 w3; x y z each. With zero offsets and X_n off it is the paper model.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from berthcli.models import JIT, friction
from berthcli.models.contact import (
    table_clamps,
    table_end_forcing,
    table_forcing,
    table_plan_step,
    table_stage_forcing,
)
from berthcli.models.friction import (
    band_mode,
    friction_force,
    outside_band,
    switch_functions,
)
from berthcli.models.interface import (
    Compiled,
    copy_state,
    never,
    never_safe,
    no_closed_form,
    store_state,
)
from berthcli.models.params import (
    EXTENDED,
    SLIP,
    STICK,
    ExtendedArm,
    Geometry,
    LPMParams,
    layout_offsets,
)

# Parameter vector layout, generated from its declaration: masses, diagonal inertias, offsets
# (b1 chaser COM -> arm point, a3 ee COM -> arm point, r3 ee COM -> contact, r2 target COM ->
# contact), the arm at its action point (x y z each), contact, friction, the X_n switch; then
# derived entries (the inverse tangential contact compliance (a, b, d); 1/m1 1/m2 1/m3, 1/I1,
# 1/I2, 1/I3); then the arm as a full 6 x 6 spring-damper (arm6 = 1) instead of the diagonal
# K_t C_t K_r C_r: a prior K0, C0 (translation then rotation, symmetric, row-major, e.g. the
# multibody arm's J^-T K_q J^-1 at the action point) scaled per degree of freedom,
# K = D_K K0 D_K with D_K = diag(sqrt(K_scale)), the same for C; the scaled matrices derived;
# then the grasp's rotational spring-damper K_g, C_g (x y z); last the point the trace's ee
# channels record: ee_rigid = 1 for a point rigid with the gripper at ee_point from the ee COM,
# 0 for the ee's centre of mass.
LAYOUT = (
    ("m1", 1), ("m2", 1), ("m3", 1), ("I1", 3), ("I2", 3), ("I3", 3), ("b1", 3), ("a3", 3),
    ("r3", 3), ("r2", 3), ("K_t", 3), ("C_t", 3), ("K_r", 3), ("C_r", 3), ("k_sx", 1),
    ("c_sx", 1), ("k_dx", 1), ("c_dx", 1), ("mu_s", 1), ("mu_d", 1), ("eps_v", 1),
    ("slip_xyz", 1), ("net_normal", 1), ("winv", 3), ("inv", 12), ("arm6", 1), ("K0", 36),
    ("C0", 36), ("K_scale", 6), ("C_scale", 6), ("KM", 36), ("CM", 36), ("K_g", 3), ("C_g", 3),
    ("ee_rigid", 1), ("ee_point", 3),
)  # fmt: skip
_O = OFFSETS = layout_offsets(LAYOUT)  # each field's start by name (and "size")
M1, M2, M3 = _O["m1"], _O["m2"], _O["m3"]
I1, I2, I3 = _O["I1"], _O["I2"], _O["I3"]
B1, A3, R3, R2 = _O["b1"], _O["a3"], _O["r3"], _O["r2"]
KT, CT, KR, CR = _O["K_t"], _O["C_t"], _O["K_r"], _O["C_r"]
KSX, CSX, KDX, CDX = _O["k_sx"], _O["c_sx"], _O["k_dx"], _O["c_dx"]
MUS, MUD, EPSV, XYZ, NETX = _O["mu_s"], _O["mu_d"], _O["eps_v"], _O["slip_xyz"], _O["net_normal"]
WINV, INV = _O["winv"], _O["inv"]
ARM6, K0, C0, KS, CS, KM, CM = (_O[n] for n in ("arm6", "K0", "C0", "K_scale", "C_scale", "KM",
                                                "CM"))
KG, CG = _O["K_g"], _O["C_g"]  # the grasp's rotational stiffness and damping (see grasp_torque)
EE_RIGID, EE_POINT = _O["ee_rigid"], _O["ee_point"]
N_PARAMS = _O["size"]

N_STATE = 36
Q1, Q2, Q3, TH1, TH2, TH3, U1, U2, U3, W1, W2, W3 = (3 * i for i in range(12))
# the 18 channels a trace holds (positions then velocities of chaser, target, ee)
CHANNELS = np.array([*range(0, 9), *range(18, 27)])
ARM_NAMES = ("K_t", "C_t", "K_r", "C_r")


@njit(**JIT)
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(**JIT)
def _cross_at(y, i, p, j):
    """y[i:i+3] x p[j:j+3]."""
    return _cross(y[i], y[i + 1], y[i + 2], p[j], p[j + 1], p[j + 2])


@njit(**JIT)
def fill_derived(p):
    """Store the derived entries of a parameter vector (the contact compliance inverse, the
    scaled arm matrices)."""
    if p[ARM6] > 0.5:
        for r in range(6):
            for c in range(6):
                scale_k = np.sqrt(p[KS + r] * p[KS + c])
                scale_c = np.sqrt(p[CS + r] * p[CS + c])
                p[KM + 6 * r + c] = scale_k * p[K0 + 6 * r + c]
                p[CM + 6 * r + c] = scale_c * p[C0 + 6 * r + c]
    p[WINV], p[WINV + 1], p[WINV + 2] = _compliance_inverse(p)
    for i in range(3):
        p[INV + i] = 1.0 / p[M1 + i]
        p[INV + 3 + i] = 1.0 / p[I1 + i]
        p[INV + 6 + i] = 1.0 / p[I2 + i]
        p[INV + 9 + i] = 1.0 / p[I3 + i]


@njit(**JIT)
def absolute_tolerances(p, atol):
    """Absolute tolerance per state: ``atol`` (m, m/s) on translations, atol / L on a body's
    rotations (rad, rad/s), L its largest offset to an action point (chaser |b1|, target |r2|,
    ee max(|a3|, |r3|); 1 m without offsets), so that a rotation within its tolerance moves
    every action point by at most atol, as a translation does."""
    tol = np.full(N_STATE, atol)
    lengths = (_norm(p, B1), _norm(p, R2), max(_norm(p, A3), _norm(p, R3)))
    for b in range(3):
        length = lengths[b] if lengths[b] > 0.0 else 1.0
        for i in range(3):
            tol[TH1 + 3 * b + i] = atol / length
            tol[W1 + 3 * b + i] = atol / length
    return tol


@njit(**JIT)
def _norm(p, i):
    return np.sqrt(p[i] ** 2 + p[i + 1] ** 2 + p[i + 2] ** 2)


@njit(**JIT)
def contact_compliance(p):
    """(a, b, d) of [[a, b], [b, d]], the inverse of the tangential block of W (precomputed)."""
    return p[WINV], p[WINV + 1], p[WINV + 2]


@njit(**JIT)
def _compliance_inverse(p):
    """Inverse of the tangential (y, z) block of the contact compliance W."""
    w = np.zeros((3, 3))
    inv_m = 1.0 / p[M3] + 1.0 / p[M2]
    for i in range(3):
        w[i, i] = inv_m
    for r0, i0 in ((R3, I3), (R2, I2)):
        # -[r]x I^-1 [r]x, I diagonal
        r = (p[r0], p[r0 + 1], p[r0 + 2])
        for col in range(3):
            e = [0.0, 0.0, 0.0]
            e[col] = 1.0
            tx, ty, tz = _cross(r[0], r[1], r[2], e[0], e[1], e[2])  # r x e
            tx /= p[i0]
            ty /= p[i0 + 1]
            tz /= p[i0 + 2]
            cx, cy, cz = _cross(tx, ty, tz, r[0], r[1], r[2])  # (I^-1 (r x e)) x r
            w[0, col] += cx
            w[1, col] += cy
            w[2, col] += cz
    det = w[1, 1] * w[2, 2] - w[1, 2] * w[2, 1]
    return w[2, 2] / det, -w[1, 2] / det, w[1, 1] / det


@njit(**JIT)
def _arm_row(p, r, d, v):
    """Row r of -(K d + C v), the 6 x 6 arm's wrench (no array allocated: a hot path)."""
    acc = 0.0
    for c in range(6):
        acc -= p[KM + 6 * r + c] * d[c] + p[CM + 6 * r + c] * v[c]
    return acc


@njit(**JIT)
def arm_forces(y, p):
    """The arm's force (x y z) and torque on the end-effector at its action point: translational
    spring-damper K_t, C_t on the displacement of the ee point q3 + th3 x a3 relative to the
    chaser point q1 + th1 x b1, rotational K_r, C_r on th3 - th1."""
    b1x, b1y, b1z = p[B1], p[B1 + 1], p[B1 + 2]
    a3x, a3y, a3z = p[A3], p[A3 + 1], p[A3 + 2]
    t3x, t3y, t3z = _cross(y[TH3], y[TH3 + 1], y[TH3 + 2], a3x, a3y, a3z)
    t1x, t1y, t1z = _cross(y[TH1], y[TH1 + 1], y[TH1 + 2], b1x, b1y, b1z)
    v3x, v3y, v3z = _cross(y[W3], y[W3 + 1], y[W3 + 2], a3x, a3y, a3z)
    v1x, v1y, v1z = _cross(y[W1], y[W1 + 1], y[W1 + 2], b1x, b1y, b1z)
    if p[ARM6] > 0.5:  # the full 6 x 6 spring-damper
        d = (y[Q3] + t3x - y[Q1] - t1x, y[Q3 + 1] + t3y - y[Q1 + 1] - t1y,
             y[Q3 + 2] + t3z - y[Q1 + 2] - t1z, y[TH3] - y[TH1], y[TH3 + 1] - y[TH1 + 1],
             y[TH3 + 2] - y[TH1 + 2])
        v = (y[U3] + v3x - y[U1] - v1x, y[U3 + 1] + v3y - y[U1 + 1] - v1y,
             y[U3 + 2] + v3z - y[U1 + 2] - v1z, y[W3] - y[W1], y[W3 + 1] - y[W1 + 1],
             y[W3 + 2] - y[W1 + 2])
        return (_arm_row(p, 0, d, v), _arm_row(p, 1, d, v), _arm_row(p, 2, d, v),
                _arm_row(p, 3, d, v), _arm_row(p, 4, d, v), _arm_row(p, 5, d, v))
    fwx = -p[KT] * (y[Q3] + t3x - y[Q1] - t1x) - p[CT] * (y[U3] + v3x - y[U1] - v1x)
    fwy = (-p[KT + 1] * (y[Q3 + 1] + t3y - y[Q1 + 1] - t1y)
           - p[CT + 1] * (y[U3 + 1] + v3y - y[U1 + 1] - v1y))
    fwz = (-p[KT + 2] * (y[Q3 + 2] + t3z - y[Q1 + 2] - t1z)
           - p[CT + 2] * (y[U3 + 2] + v3z - y[U1 + 2] - v1z))
    trx = -p[KR] * (y[TH3] - y[TH1]) - p[CR] * (y[W3] - y[W1])
    tr_y = -p[KR + 1] * (y[TH3 + 1] - y[TH1 + 1]) - p[CR + 1] * (y[W3 + 1] - y[W1 + 1])
    trz = -p[KR + 2] * (y[TH3 + 2] - y[TH1 + 2]) - p[CR + 2] * (y[W3 + 2] - y[W1 + 2])
    return fwx, fwy, fwz, trx, tr_y, trz


@njit(**JIT)
def grasp_torque(y, p):
    """The clamp pair's resistance to relative rotation of end-effector and target, as a
    rotational spring-damper on th3 - th2 (torque on the end-effector; its opposite on the
    target): what the two pads' friction couple (about y and z) and their torsional friction
    (about x, the clamp normal) give while they stick, which a single contact point lacks.
    Zero with K_g = C_g = 0."""
    gx = -p[KG] * (y[TH3] - y[TH2]) - p[CG] * (y[W3] - y[W2])
    gy = -p[KG + 1] * (y[TH3 + 1] - y[TH2 + 1]) - p[CG + 1] * (y[W3 + 1] - y[W2 + 1])
    gz = -p[KG + 2] * (y[TH3 + 2] - y[TH2 + 2]) - p[CG + 2] * (y[W3 + 2] - y[W2 + 2])
    return gx, gy, gz


@njit(**JIT)
def accelerations(y, p, mode, n_total, n_diff, acc, o):
    """Body accelerations in ``mode`` into acc[o:o+18] (a1 a2 a3 al1 al2 al3: the order of the
    state's u1 u2 u3 w1 w2 w3, so o = 18 writes them straight into dy); returns F_req.

    One flat function of scalars: this is the inner loop of the kernel.
    """
    b1x, b1y, b1z = p[B1], p[B1 + 1], p[B1 + 2]
    a3x, a3y, a3z = p[A3], p[A3 + 1], p[A3 + 2]
    r3x, r3y, r3z = p[R3], p[R3 + 1], p[R3 + 2]
    r2x, r2y, r2z = p[R2], p[R2 + 1], p[R2 + 2]
    fwx, fwy, fwz, trx, tr_y, trz = arm_forces(y, p)
    t1x, t1y, t1z = _cross(y[TH1], y[TH1 + 1], y[TH1 + 2], b1x, b1y, b1z)
    v3x, v3y, v3z = _cross(y[W3], y[W3 + 1], y[W3 + 2], a3x, a3y, a3z)
    xn = n_diff * p[NETX]  # NETX is 1 or 0; on the target +x at r2, on the ee -x at r3
    # free accelerations (no friction)
    ax, ay, az = _cross(a3x, a3y, a3z, fwx, fwy, fwz)  # a3 x Fw
    bx, by, bz = _cross(b1x, b1y, b1z, fwx, fwy, fwz)  # b1 x Fw
    cx3, cy3, cz3 = _cross(r3x, r3y, r3z, -xn, 0.0, 0.0)
    cx2, cy2, cz2 = _cross(r2x, r2y, r2z, xn, 0.0, 0.0)
    im1, im2, im3 = p[INV], p[INV + 1], p[INV + 2]
    al1x = (-bx - trx) * p[INV + 3]
    al1y = (-by - tr_y) * p[INV + 4]
    al1z = (-bz - trz) * p[INV + 5]
    gx, gy, gz = grasp_torque(y, p)
    al3x = (ax + trx + cx3 + gx) * p[INV + 9]
    al3y = (ay + tr_y + cy3 + gy) * p[INV + 10]
    al3z = (az + trz + cz3 + gz) * p[INV + 11]
    al2x = (cx2 - gx) * p[INV + 6]
    al2y = (cy2 - gy) * p[INV + 7]
    al2z = (cz2 - gz) * p[INV + 8]
    a3ax = (fwx - xn) * im3
    a3ay = fwy * im3
    a3az = fwz * im3
    a2ax = xn * im2
    # contact: relative velocity and friction-free relative acceleration of the contact points
    e3x, e3y, e3z = _cross(y[W3], y[W3 + 1], y[W3 + 2], r3x, r3y, r3z)
    e2x, e2y, e2z = _cross(y[W2], y[W2 + 1], y[W2 + 2], r2x, r2y, r2z)
    vcx = y[U3] + e3x - y[U2] - e2x
    vcy = y[U3 + 1] + e3y - y[U2 + 1] - e2y
    vcz = y[U3 + 2] + e3z - y[U2 + 2] - e2z
    _, g3y, g3z = _cross(al3x, al3y, al3z, r3x, r3y, r3z)
    _, g2y, g2z = _cross(al2x, al2y, al2z, r2x, r2y, r2z)
    acy = a3ay + g3y - g2y  # the target's free y, z accelerations are zero
    acz = a3az + g3z - g2z
    fry = -(p[WINV] * acy + p[WINV + 1] * acz)
    frz = -(p[WINV + 1] * acy + p[WINV + 2] * acz)
    ffy, ffz = friction_force(mode, vcx, vcy, vcz, fry, frz, p[MUD], n_total, p[XYZ] > 0.5)
    # friction (0, ffy, ffz) on the ee at r3, the opposite on the target at r2
    t3fx, t3fy, t3fz = _cross(r3x, r3y, r3z, 0.0, ffy, ffz)
    t2fx, t2fy, t2fz = _cross(r2x, r2y, r2z, 0.0, -ffy, -ffz)
    acc[o] = -fwx * im1
    acc[o + 1] = -fwy * im1
    acc[o + 2] = -fwz * im1
    acc[o + 3] = a2ax
    acc[o + 4] = -ffy * im2
    acc[o + 5] = -ffz * im2
    acc[o + 6] = a3ax
    acc[o + 7] = a3ay + ffy * im3
    acc[o + 8] = a3az + ffz * im3
    acc[o + 9] = al1x
    acc[o + 10] = al1y
    acc[o + 11] = al1z
    acc[o + 12] = al2x + t2fx * p[INV + 6]
    acc[o + 13] = al2y + t2fy * p[INV + 7]
    acc[o + 14] = al2z + t2fz * p[INV + 8]
    acc[o + 15] = al3x + t3fx * p[INV + 9]
    acc[o + 16] = al3y + t3fy * p[INV + 10]
    acc[o + 17] = al3z + t3fz * p[INV + 11]
    return fry, frz


@njit(**JIT)
def contact_velocity(y, p):
    """Relative velocity of the contact points, (u3 + w3 x r3) - (u2 + w2 x r2)."""
    e3x, e3y, e3z = _cross_at(y, W3, p, R3)
    e2x, e2y, e2z = _cross_at(y, W2, p, R2)
    return (y[U3] + e3x - y[U2] - e2x, y[U3 + 1] + e3y - y[U2 + 1] - e2y,
            y[U3 + 2] + e3z - y[U2 + 2] - e2z)


@njit(**JIT)
def stick_force(y, p, n_diff):
    """F_req (y, z): the clamp friction on the ee that keeps the contact points together."""
    scratch = np.empty(18)
    return accelerations(y, p, STICK, 0.0, n_diff, scratch, 0)


@njit(**JIT)
def rhs(y, p, mode, n_total, n_diff, dy):
    """dy/dt of the extended LPM in ``mode``, with clamp force sum N and difference X_n.

    Returns F_req at (y, t), which the kernel reuses for the switch test at the step end.
    """
    fry, frz = accelerations(y, p, mode, n_total, n_diff, dy, 18)
    for i in range(18):
        dy[i] = y[18 + i]
    return fry, frz


@njit(**JIT)
def switch_values(mode, y, p, n_total, n_diff, v0x, v0y, v0z):
    """The two switch functions of ``mode`` (:func:`friction.switch_functions`); (v0x, v0y, v0z)
    is :func:`contact_velocity` at the start of the step."""
    fry, frz = stick_force(y, p, n_diff)
    return switch_values_with(mode, y, p, n_total, fry, frz, v0x, v0y, v0z)


@njit(**JIT)
def switch_values_with(mode, y, p, n_total, fry, frz, v0x, v0y, v0z):
    """:func:`switch_values` with F_req already known (from the right-hand side at y)."""
    vx, vy, vz = contact_velocity(y, p)
    return switch_functions(
        mode, vx, vy, vz, fry, frz, p[MUS], p[EPSV], p[XYZ] > 0.5, n_total, v0x, v0y, v0z
    )


@njit(**JIT)
def _apply_contact_impulse(y, p, py, pz):
    """Velocity changes of the impulse (0, py, pz) on the ee at r3 and its opposite on the
    target at r2."""
    y[U3 + 1] += py / p[M3]
    y[U3 + 2] += pz / p[M3]
    y[U2 + 1] -= py / p[M2]
    y[U2 + 2] -= pz / p[M2]
    tx, ty, tz = _cross(p[R3], p[R3 + 1], p[R3 + 2], 0.0, py, pz)
    y[W3] += tx / p[I3]
    y[W3 + 1] += ty / p[I3 + 1]
    y[W3 + 2] += tz / p[I3 + 2]
    tx, ty, tz = _cross(p[R2], p[R2 + 1], p[R2 + 2], 0.0, -py, -pz)
    y[W2] += tx / p[I2]
    y[W2 + 1] += ty / p[I2 + 1]
    y[W2 + 2] += tz / p[I2 + 2]


@njit(**JIT)
def stick_reset(y, p):
    """Impulse -W^-1 v_c on the ee at r3 (and its opposite on the target at r2), in place."""
    _, vy, vz = contact_velocity(y, p)
    wa, wb, wd = contact_compliance(p)
    py = -(wa * vy + wb * vz)
    pz = -(wb * vy + wd * vz)
    _apply_contact_impulse(y, p, py, pz)


@njit(**JIT)
def enter_band(y, p, n_total, n_diff):
    """Reset into the band, then stick, break away or (``xyz``) slip."""
    stick_reset(y, p)
    fry, frz = stick_force(y, p, n_diff)
    vx, _, _ = contact_velocity(y, p)
    return band_mode(vx, fry, frz, p[MUS], p[EPSV], p[XYZ] > 0.5, n_total)


@njit(**JIT)
def initial_mode(y, p, n_total, n_diff):
    """Mode at the start of a run; ``y`` is reset in place when it starts inside the band."""
    vx, vy, vz = contact_velocity(y, p)
    if outside_band(vx, vy, vz, p[EPSV], p[XYZ] > 0.5):
        return SLIP
    return enter_band(y, p, n_total, n_diff)


@njit(**JIT)
def next_mode(mode, y, p, n_total, n_diff, v0x, v0y, v0z):
    """The mode after a switch of ``mode`` (reset in place where needed)."""
    g1, g2 = switch_values(mode, y, p, n_total, n_diff, v0x, v0y, v0z)
    new, reset = friction.next_mode(mode, g1, g2)
    if reset:
        return enter_band(y, p, n_total, n_diff)
    return new


def stiffest_rate(p: np.ndarray) -> tuple[str, float]:
    """The fastest rate (1/s) of the arm's and the grasp's modes on the end-effector alone:
    C_t/m3, sqrt(K_t/m3), C_r/I3, sqrt(K_r/I3), C_g/I3, sqrt(K_g/I3) per axis (what bounds an
    explicit method's step)."""
    rates = []
    for a, axis in enumerate("xyz"):
        rates.append((f"C_t,{axis}/m3", p[CT + a] / p[M3]))
        rates.append((f"sqrt(K_t,{axis}/m3)", np.sqrt(max(p[KT + a], 0.0) / p[M3])))
        rates.append((f"C_r,{axis}/I3", p[CR + a] / p[I3 + a]))
        rates.append((f"sqrt(K_r,{axis}/I3)", np.sqrt(max(p[KR + a], 0.0) / p[I3 + a])))
        rates += grasp_rates(p, axis)
    name, rate = max(rates, key=lambda r: r[1])
    return name, float(rate)


def grasp_rates(p: np.ndarray, axes: str) -> list[tuple[str, float]]:
    """The grasp's rates on the end-effector about each of ``axes``: C_g/I3, sqrt(K_g/I3)."""
    rates = []
    for axis in axes:
        a = "xyz".index(axis)
        rates.append((f"C_g,{axis}/I3", p[CG + a] / p[I3 + a]))
        rates.append((f"sqrt(K_g,{axis}/I3)", np.sqrt(max(p[KG + a], 0.0) / p[I3 + a])))
    return rates


def friction_step_rate(p: np.ndarray, n_max: float) -> tuple[float, float]:
    """How fast slip friction changes the contact points' relative velocity, mu_d N W (m/s per
    second) at the largest total normal force ``n_max``, W bounded by
    1/m2 + 1/m3 + |r2|^2/min I2 + |r3|^2/min I3; and the stick band eps_v."""
    w = (1.0 / p[M2] + 1.0 / p[M3] + _norm(p, R2) ** 2 / p[I2:I2 + 3].min()
         + _norm(p, R3) ** 2 / p[I3:I3 + 3].min())
    return float(p[MUD] * n_max * w), float(p[EPSV])


def momentum(y: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total linear and (linearised) angular momentum along a run, rows of ``y``.

    Angular momentum about the contact point, with the bodies at their t0 positions as the
    small-displacement equations have them: L = sum_i m_i c_i x u_i + I_i w_i, where
    c2 = -r2, c3 = -r3 and c1 = c3 + a3 - b1 (the arm's and the clamps' action-reaction points
    coincide at t0). Both are conserved exactly by the model.
    """
    y = np.atleast_2d(y)
    c3 = -p[R3 : R3 + 3]
    centres = (c3 + p[A3 : A3 + 3] - p[B1 : B1 + 3], -p[R2 : R2 + 3], c3)
    lin = np.zeros((y.shape[0], 3))
    ang = np.zeros((y.shape[0], 3))
    for b, (u, w, m, inertia) in enumerate(((U1, W1, M1, I1), (U2, W2, M2, I2),
                                            (U3, W3, M3, I3))):
        vel = y[:, u : u + 3]
        lin += p[m] * vel
        ang += p[m] * np.cross(centres[b], vel) + p[inertia : inertia + 3] * y[:, w : w + 3]
    return lin, ang


def extended_vector(
    p: LPMParams, geometry: Geometry, arm: ExtendedArm, net_normal: bool = True
) -> np.ndarray:
    """The extended model's parameter vector (:data:`LAYOUT`): the masses, contact and friction
    of ``p`` and the arm's groups by their declared names, the geometry's inertias and
    offsets."""
    v = np.zeros(N_PARAMS)
    named = p.named()
    for name, size in LAYOUT:  # declared parameters and the arm's groups, by name
        if name in named:
            v[OFFSETS[name]] = named[name]
        elif name in EXTENDED and EXTENDED[name].members[0] in arm:
            v[OFFSETS[name] : OFFSETS[name] + size] = arm.vector(name)
    for start, values in (
        (I1, geometry.inertia_chaser), (I2, geometry.inertia_target),
        (I3, geometry.inertia_ee), (B1, geometry.b1), (A3, geometry.a3),
        (R3, geometry.r3), (R2, geometry.r2),
    ):  # fmt: skip
        v[start : start + 3] = values
    v[XYZ] = 1.0 if p.slip_axes == "xyz" else 0.0
    v[NETX] = 1.0 if net_normal else 0.0
    if arm.matrix:
        if geometry.arm_stiffness is None or geometry.arm_damping is None:
            raise ValueError("the matrix arm needs the multibody arm's 6 x 6 stiffness and "
                             "damping ([geometry] mjcf with a six-hinge arm)")
        v[ARM6] = 1.0
        v[K0 : K0 + 36], v[C0 : C0 + 36] = geometry.arm_stiffness, geometry.arm_damping
    if geometry.ee_point is not None:
        v[EE_RIGID] = 1.0
        v[EE_POINT : EE_POINT + 3] = geometry.ee_point
    fill_derived(v)
    return v


# --------------------------------------------------------------------------------------------
# The compiled interface (berthcli/models/interface.py)
# --------------------------------------------------------------------------------------------
@njit(**JIT)
def _prepare(p, y0, aux):
    fill_derived(p)


@njit(**JIT)
def _clamp_law(p):
    return p[KSX], p[CSX], p[KDX], p[CDX]


@njit(**JIT)
def _rhs(y, p, aux, mode, tau, ns, nd, dy):
    fry, frz = rhs(y, p, mode, ns, nd, dy)
    return fry, frz, ns


@njit(**JIT)
def _velocity(y, p, aux, tau):
    return contact_velocity(y, p)


@njit(**JIT)
def _switches(mode, y, p, aux, tau, ns, nd, v0x, v0y, v0z):
    return switch_values(mode, y, p, ns, nd, v0x, v0y, v0z)


@njit(**JIT)
def _switches_with(mode, y, p, aux, tau, ns, nd, fry, frz, n, v0x, v0y, v0z):
    return switch_values_with(mode, y, p, ns, fry, frz, v0x, v0y, v0z)


@njit(**JIT)
def _initial_mode(y, p, aux, tau, ns, nd):
    return initial_mode(y, p, ns, nd)


@njit(**JIT)
def _enter_band(y, p, aux, tau, ns, nd):
    return enter_band(y, p, ns, nd)


def channels(p, y):
    """The 18 trace channels: the bodies' displacements and velocities, not their rotations;
    the end-effector's at the point the trace records (its centre of mass, or ``ee_point``)."""
    out = y[..., CHANNELS]
    if p[EE_RIGID] > 0.5:
        d = p[EE_POINT : EE_POINT + 3]
        out[..., 6:9] += np.cross(y[..., TH3 : TH3 + 3], d)
        out[..., 15:18] += np.cross(y[..., W3 : W3 + 3], d)
    return out


def _clamps(p, y, t, pen_t, pen_d, pen_r):
    return table_clamps(_clamp_law(p), t, pen_t, pen_d, pen_r)


BUNDLE = Compiled(
    name="extended", title="the extended model",
    summary="full 36-state, stick steps as a linear map",
    n_state=N_STATE, n_out=N_STATE, n_aux=0, linear_stick=True, free_running=False,
    prepare=_prepare, clamp_law=_clamp_law, start=copy_state, tolerances=absolute_tolerances,
    rhs=_rhs, velocity=_velocity, switches=_switches, switches_with=_switches_with,
    initial_mode=_initial_mode, enter_band=_enter_band,
    plan_step=table_plan_step, forcing=table_forcing, stage_forcing=table_stage_forcing,
    end_forcing=table_end_forcing, probes=never, stick_safe=never_safe,
    store=store_state, finish=no_closed_form,
    stiffest_rate=stiffest_rate, friction_step_rate=friction_step_rate, channels=channels,
    clamps=_clamps,
)
