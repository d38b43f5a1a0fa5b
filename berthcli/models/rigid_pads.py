"""Free-running clamps with rigid pads: the jaws' stiff pad mode taken to its rigid limit.

The jaws model (:mod:`berthcli.models.jaws`) presses each pad on the bar through eq. (2)'s
stiffness k (3e7 N/m in the bundled model); on the jaw's inertia about its hinge that is a mode
of sqrt(k l^2 / I_h) = 1.4e4 1/s, which holds an explicit step near 70 us, two orders below
anything the stand-in is judged on. Here the pads are rigid, the singular limit k -> inf of that
model: each pad's penetration is held where it starts, one linear constraint per jaw,

    g_j = h'_j(t0) y_j + e_j (q3x + (theta3 x r3)_x - q2x - (theta2 x r2)_x) = const,

with the jaw's state y_j = h(s_j) / h'_j(t0) in place of s_j, so that the pad's rolling closing h
(:func:`jaws.pad_closing`) enters exactly. The jaws keep their inertia (the same 8 x 8 mass
matrix, :func:`jaws.ee_mass_matrix`, with y_j' for s_j'): they follow the bar, and their mass
moves with it. Each pad's normal force is the constraint's multiplier, a function of the state.
The same 43 states as the jaws model: y_j is integrated and stays on the constraint (a linear
invariant, which every Runge-Kutta method keeps), and the accelerations of the coupled
generalised velocities z = (u3, w3, y', u2, w2) are

    a = P (Q + Gc^T f),   P = M^-1 - M^-1 G^T (G M^-1 G^T)^-1 G M^-1,

Q every force but the pads' normal forces, f the friction at the contact (Gc its velocity's y z
rows), all matrices constant (:func:`fill_derived`). Momentum is conserved exactly (every force
is internal). What it leaves out and the error it makes: docs/models.md, "Rigid pads".
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from berthcli.models import JIT, grasp
from berthcli.models import extended as ext
from berthcli.models import jaws as jm
from berthcli.models.friction import band_mode, friction_force, outside_band
from berthcli.models.jaws_layout import (
    CH,
    CURL,
    FPRE,
    FRIC,
    JAW,
    LEVER,
    N_STATE,
    SD,
    TURN,
    E,
    S,
)
from berthcli.models.params import SLIP, STICK, layout_offsets

NZ = 14  # the coupled generalised velocities z: u3 (3), w3 (3), y' (2), u2 (3), w2 (3)
Z_STATE = (ext.U3, ext.U3 + 1, ext.U3 + 2, ext.W3, ext.W3 + 1, ext.W3 + 2, SD, SD + 1,
           ext.U2, ext.U2 + 1, ext.U2 + 2, ext.W2, ext.W2 + 1, ext.W2 + 2)
# The parameter vector: the jaws model's, then the derived P (14 x 14), P Gc^T (14 x 2), the
# stick's W = (Gc P Gc^T)^-1 (2 x 2, symmetric: 3), R = (G M^-1 G^T)^-1 G M^-1 (2 x 14: the
# pads' normal forces R (Q + Gc^T f)), R Gc^T (2 x 2), and the preloads' sum N_pre = sum
# F_pre / h'_j (the normal force the grasp's cone is bounded by), the ratios h'_j at t0
_O = layout_offsets((("jaws", jm.N_PARAMS), ("proj", NZ * NZ), ("pg", 2 * NZ), ("w", 3),
                     ("r", 2 * NZ), ("rg", 4), ("n_pre", 1), ("h0", 2)))
PROJ, PG, W, R, RG, N_PRE, H0, N_PARAMS = (_O[n] for n in ("proj", "pg", "w", "r", "rg",
                                                           "n_pre", "h0", "size"))


def rigid_vector(jaws: np.ndarray) -> np.ndarray:
    """This model's parameter vector from a jaws model's (:func:`jaws.jaws_vector`); the derived
    entries are filled at the start of a run (:func:`fill_derived`, they need s_j(t0)). The
    friction levers are the grasp pose's (``[friction] levers = "pose"``: the constraints here
    are constant matrices; docs/models.md, "Rigid pads")."""
    if np.any(jaws[[j + TURN + k for j in JAW for k in range(2)]] != 0.0):
        raise ValueError("the rigid pads keep the grasp pose's friction levers (no turn)")
    v = np.zeros(N_PARAMS)
    v[: jm.N_PARAMS] = jaws
    return v


@njit(**JIT)
def _constraints(p, y0):
    """G (2 x 14), each pad's penetration's rate per z, and Gc (2 x 14), the y and z rows of
    the contact points' relative velocity per z (:func:`jaws.contact_velocity`)."""
    g = np.zeros((2, NZ))
    gc = np.zeros((2, NZ))
    r3x, r3y, r3z = p[ext.R3], p[ext.R3 + 1], p[ext.R3 + 2]
    r2x, r2y, r2z = p[ext.R2], p[ext.R2 + 1], p[ext.R2 + 2]
    for jj in range(2):
        e = p[JAW[jj] + E]
        g[jj, 0], g[jj, 4], g[jj, 5] = e, e * r3z, -e * r3y
        g[jj, 6 + jj] = jm.pad_closing(p, jj, y0[S + jj])[1]
        g[jj, 8], g[jj, 12], g[jj, 13] = -e, -e * r2z, e * r2y
        gc[0, 6 + jj] = 0.5 * p[JAW[jj] + FRIC]
        gc[1, 6 + jj] = 0.5 * p[JAW[jj] + FRIC + 1]
    # (w x r)_y = w_z r_x - w_x r_z, (w x r)_z = w_x r_y - w_y r_x
    gc[0, 1], gc[0, 3], gc[0, 5] = 1.0, -r3z, r3x
    gc[1, 2], gc[1, 3], gc[1, 4] = 1.0, r3y, -r3x
    gc[0, 9], gc[0, 11], gc[0, 13] = -1.0, r2z, -r2x
    gc[1, 10], gc[1, 11], gc[1, 12] = -1.0, -r2y, r2x
    return g, gc


@njit(**JIT)
def fill_derived(p, y0):
    """The jaws model's derived entries, then the constrained dynamics' constant matrices at
    the pads' start closings s_j(t0)."""
    jm.fill_derived(p)
    minv = np.zeros((NZ, NZ))
    minv[:8, :8] = np.linalg.inv(jm.ee_mass_matrix(p, p[ext.M3]))
    for i in range(3):
        minv[8 + i, 8 + i] = 1.0 / p[ext.M2]
        minv[11 + i, 11 + i] = 1.0 / p[ext.I2 + i]
    g, gc = _constraints(p, y0)
    mg = minv @ g.T
    r = np.linalg.solve(g @ mg, mg.T)
    proj = minv - mg @ r
    pg = proj @ gc.T
    w = np.linalg.inv(gc @ pg)
    rg = r @ gc.T
    p[PROJ : PROJ + NZ * NZ] = proj.ravel()
    p[PG : PG + 2 * NZ] = pg.ravel()
    p[W], p[W + 1], p[W + 2] = w[0, 0], w[0, 1], w[1, 1]
    p[R : R + 2 * NZ] = r.ravel()
    p[RG : RG + 4] = rg.ravel()
    p[N_PRE] = p[JAW[0] + FPRE] / g[0, 6] + p[JAW[1] + FPRE] / g[1, 7]
    p[H0], p[H0 + 1] = g[0, 6], g[1, 7]


@njit(**JIT)
def lever_ratio(p, jj, y):
    """h'_j(t0) / h'(s_j): what a force on jaw j's pad closing s_j is worth on its state
    y[S + j] = h(s_j) / h'_j(t0), in which the constraint is linear (h' = sqrt(1 + 2 curl h))."""
    h0 = p[H0 + jj]
    return h0 / math.sqrt(1.0 + 2.0 * p[JAW[jj] + CURL] * h0 * y[S + jj])


@njit(**JIT)
def applied_forces(y, p, n_grasp):
    """Every force but the pads' normal forces and friction: (chaser u1, w1: 6 numbers, then z:
    14), as :func:`jaws.generalised_forces` without the pads' share; the grasp's couple bounded
    by the normal force ``n_grasp``."""
    fwx, fwy, fwz, trx, tr_y, trz = ext.arm_forces(y, p)
    ax, ay, az = ext._cross(p[ext.A3], p[ext.A3 + 1], p[ext.A3 + 2], fwx, fwy, fwz)
    bx, by, bz = ext._cross(p[ext.B1], p[ext.B1 + 1], p[ext.B1 + 2], fwx, fwy, fwz)
    gx, gy, gz = grasp.grasp_torque(y, p, n_grasp)
    q_sx, q_dx = grasp.grasp_jaw_forces(y, p, gy, gz)
    sx, dx = JAW[0], JAW[1]
    k_sx, k_dx = lever_ratio(p, 0, y), lever_ratio(p, 1, y)
    return (-fwx, -fwy, -fwz, -bx - trx, -by - tr_y, -bz - trz,
            fwx, fwy, fwz, ax + trx + gx, ay + tr_y + gy, az + trz + gz,
            k_sx * (p[sx + FPRE] + q_sx
                    - k_sx * p[sx + CH] / (p[sx + LEVER] * p[sx + LEVER]) * y[SD]),
            k_dx * (p[dx + FPRE] + q_dx
                    - k_dx * p[dx + CH] / (p[dx + LEVER] * p[dx + LEVER]) * y[SD + 1]),
            0.0, 0.0, 0.0, -gx, -gy, -gz)


@njit(**JIT)
def _row(p, start, r, q):
    """Row r of the 14-column matrix at ``start`` times the z forces ``q[6:20]``."""
    acc = 0.0
    for c in range(NZ):
        acc += p[start + NZ * r + c] * q[6 + c]
    return acc


@njit(**JIT)
def solve(y, p, mode, dy):
    """dy[18:36] and dy[38:40] in ``mode``; returns (F_req y, F_req z, N, F_sx, F_dx): the stick
    force, the pads' total normal force (which bounds friction, eqs. 3-4) and each pad's.
    dy[0:20] holds the applied forces Q meanwhile (no array allocated: :func:`rhs` writes the
    positions' rates there after)."""
    q = applied_forces(y, p, p[N_PRE])
    for i in range(20):
        dy[i] = q[i]
    # the stick force from the free relative acceleration of the contact points: (P Gc^T)^T Q
    acy, acz = 0.0, 0.0
    for k in range(NZ):
        acy += p[PG + 2 * k] * dy[6 + k]
        acz += p[PG + 2 * k + 1] * dy[6 + k]
    fry = -(p[W] * acy + p[W + 1] * acz)
    frz = -(p[W + 1] * acy + p[W + 2] * acz)
    n_sx, n_dx = _row(p, R, 0, dy), _row(p, R, 1, dy)
    # the normal force with friction's share, N = N_0 + (R Gc^T f) summed over the pads: f is
    # F_req in stick, else N times its value at N = 1 (eq. 4's kinetic friction)
    gy_n, gz_n = p[RG] + p[RG + 2], p[RG + 1] + p[RG + 3]
    if mode == STICK:
        ffy, ffz = fry, frz
        n_total = n_sx + n_dx + gy_n * ffy + gz_n * ffz
    else:
        vcx, vcy, vcz = jm.contact_velocity(y, p)
        uy, uz = friction_force(mode, vcx, vcy, vcz, fry, frz, p[ext.MUD], 1.0,
                                p[ext.XYZ] > 0.5)
        n_total = (n_sx + n_dx) / (1.0 - gy_n * uy - gz_n * uz)
        ffy, ffz = n_total * uy, n_total * uz
    for k in range(NZ):  # Z_STATE lies outside dy[0:20]
        dy[Z_STATE[k]] = (_row(p, PROJ, k, dy) + p[PG + 2 * k] * ffy
                          + p[PG + 2 * k + 1] * ffz)
    for i in range(3):  # chaser: the arm's reaction at b1 (dy[18:21] held Q until here)
        dy[18 + i] = q[i] / p[ext.M1]
        dy[27 + i] = q[3 + i] / p[ext.I1 + i]
    f_sx = n_sx + p[RG] * ffy + p[RG + 1] * ffz
    f_dx = n_dx + p[RG + 2] * ffy + p[RG + 3] * ffz
    return fry, frz, n_total, f_sx, f_dx


@njit(**JIT)
def rhs(y, p, mode, dy):
    """dy/dt of the rigid-pad model in ``mode``; returns (F_req y, F_req z, N)."""
    fry, frz, n_total, _, _ = solve(y, p, mode, dy)
    for i in range(18):  # after solve, which used dy[0:20]
        dy[i] = y[18 + i]
    dy[S] = y[SD]
    dy[S + 1] = y[SD + 1]
    grasp.slip_rates(y, p, p[N_PRE], dy)
    return fry, frz, n_total


@njit(**JIT)
def switch_values(mode, y, p, v0x, v0y, v0z):
    """The two switch functions of ``mode`` (:func:`friction.switch_functions`)."""
    scratch = np.empty(N_STATE)
    fry, frz, n_total, _, _ = solve(y, p, STICK, scratch)
    return jm.switch_values_with(mode, y, p, fry, frz, n_total, v0x, v0y, v0z)


@njit(**JIT)
def stick_reset(y, p):
    """Impulse -W v_c at the contact (the end-effector's pads, the opposite on the target), on
    the constraint: z += P Gc^T (-W v_c), in place."""
    _, vy, vz = jm.contact_velocity(y, p)
    py = -(p[W] * vy + p[W + 1] * vz)
    pz = -(p[W + 1] * vy + p[W + 2] * vz)
    for k in range(NZ):
        y[Z_STATE[k]] += p[PG + 2 * k] * py + p[PG + 2 * k + 1] * pz


@njit(**JIT)
def enter_band(y, p):
    """Reset into the band, then stick, break away or (``xyz``) slip."""
    stick_reset(y, p)
    scratch = np.empty(N_STATE)
    fry, frz, n_total, _, _ = solve(y, p, STICK, scratch)
    vx, _, _ = jm.contact_velocity(y, p)
    return band_mode(vx, fry, frz, p[ext.MUS], p[ext.EPSV], p[ext.XYZ] > 0.5, n_total)


@njit(**JIT)
def initial_mode(y, p):
    """Mode at the start of a run; ``y`` is reset in place when it starts inside the band."""
    vx, vy, vz = jm.contact_velocity(y, p)
    if outside_band(vx, vy, vz, p[ext.EPSV], p[ext.XYZ] > 0.5):
        return SLIP
    return enter_band(y, p)


def stiffest_rate(p: np.ndarray) -> tuple[str, float]:
    """The fastest rate (1/s): the arm's modes (no pad mode: the pads are rigid)."""
    return ext.stiffest_rate(p)


SEPARATION = 3.0  # the pad mode over the grasp's y, z rates below which the limit is doubtful


def doubtful(p: np.ndarray) -> str | None:
    """Why the rigid limit may not hold for this vector, or None: the grasp's couple about y
    and z loads the jaws (:func:`grasp.grasp_jaw_forces`), and where its stiffness or damping
    on I3 comes within :data:`SEPARATION` of the pad mode the pads' compliance in series with it
    is part of the dynamics (docs/models.md, "Rigid pads": the foreign stand-in, 0.007)."""
    pad = min(rate for _, rate in jm.pad_modes(p))
    name, rate = max(ext.grasp_rates(p, "yz"), key=lambda r: r[1])
    if pad >= SEPARATION * rate:
        return None
    return (f"[contact] pads = \"rigid\": the grasp's {name} = {rate:.3g} 1/s is not well below "
            f"the pad mode {pad:.3g} 1/s (a factor {pad / rate:.2g} < {SEPARATION:g}): the "
            "pads' compliance matters here and the rigid limit may be off (docs/models.md, "
            "\"Rigid pads\"); pads = \"compliant\" is the reference")


def start_state(p: np.ndarray, velocities: np.ndarray, spin: np.ndarray | None,
                offsets: np.ndarray, start_rates: tuple[float, float] | None,
                locked: bool = False) -> np.ndarray:
    """The jaws model's state at t0 (:func:`jaws.start_state`), then the pads' normal rates
    taken up by the constraint's impulse, z <- P M z (a plastic impact: momentum kept, the pads
    at rest on the bar). This is the mean motion of the compliant pads, whose start rates ring
    in their stiff mode about it."""
    state = jm.start_state(p, velocities, spin, offsets, start_rates)
    for jj in range(2):  # the closings' state, h(s_j) / h'(s_j) at t0
        closing, ratio = jm.pad_closing(p, jj, state[S + jj])
        state[S + jj] = closing / ratio
    derived = p.copy()
    fill_derived(derived, state)
    mass = np.zeros((NZ, NZ))
    mass[:8, :8] = jm.ee_mass_matrix(derived, derived[ext.M3])
    mass[8:11, 8:11] = np.eye(3) * derived[ext.M2]
    mass[11:, 11:] = np.diag(derived[ext.I2 : ext.I2 + 3])
    proj = derived[PROJ : PROJ + NZ * NZ].reshape(NZ, NZ)
    z = list(Z_STATE)
    state[z] = proj @ mass @ state[z]
    return state


def pad_forces(p: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Each pad's normal force (F_sx, F_dx) along output rows ``y`` of a run (its first row
    at t0): the constraint's multipliers, with the friction of the mode each row is in (slip
    outside the band)."""
    p = np.array(p, dtype=np.float64)
    fill_derived(p, np.ascontiguousarray(y[0]))
    scratch = np.empty(N_STATE)
    out = np.empty((len(y), 2))
    for i, row in enumerate(y):
        row = np.ascontiguousarray(row)
        mode = SLIP if outside_band(*jm.contact_velocity(row, p), p[ext.EPSV],
                                    p[ext.XYZ] > 0.5) else STICK
        out[i] = solve(row, p, mode, scratch)[3:]
    return out


def clamp_channels(p, y, t, pen_t, pen_d, pen_r):
    """Each clamp's normal force (the constraint's multiplier), its penetration F / k (the pads'
    compliance the rigid limit neglects, quasi-static) and that penetration's rate."""
    force = pad_forces(p, y)
    pen = force / np.array([p[ext.KSX], p[ext.KDX]])
    rate = np.gradient(pen, t, axis=0) if len(t) > 1 else np.zeros_like(pen)
    return force, pen, rate


# --------------------------------------------------------------------------------------------
# The compiled interface (berthcli/models/interface.py), as the jaws model's
# --------------------------------------------------------------------------------------------
@njit(**JIT)
def _prepare(p, y0, aux):
    fill_derived(p, y0)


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


BUNDLE = jm.BUNDLE._replace(
    name="rigid_pads", title="the free-running clamps with rigid pads ([contact] pads = \"rigid\")",
    summary="the jaws model with its pads rigid (no pad mode), 43 states",
    prepare=_prepare, rhs=_rhs, switches=_switches, initial_mode=_initial_mode,
    enter_band=_enter_band, stiffest_rate=stiffest_rate, clamps=clamp_channels,
)
