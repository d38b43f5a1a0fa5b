"""The composed LPM's packed parameter vector (:mod:`berthcli.models.assembly_kernel`).

Header (sizes and the start of each block), the inverse mass matrix over the generalised
velocities v = [u, w, s'] (6B + 2J, J the grasps with jaws), the arms, the grasps (with their
contact Jacobians and M^-1 J_t^T over v; a free-running grasp's with its levers at the
grasp pose, turned per state by :func:`turn_rows`), each grasp's clamp-force table (eq. (2),
on the trace's clock; a free-running grasp's a single unused row), and each free-running
grasp's jaws-model vector in its own frame (:func:`assembly_jaws.local_vector`). Also the step
policy's rate estimates (numpy), read from a packed vector.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from berthcli.models import JIT
from berthcli.models import extended as ext
from berthcli.models import grasp as gm
from berthcli.models import jaws as jm
from berthcli.models.assembly import Assembly

# Header: sizes (bodies, arms, grasps, grasps with jaws, generalised velocities), then the start
# of each block.
NB, NA, NG, NJ, ND, O_MINV, O_ARM, O_GRASP, O_TAB, O_JAW, HEADER = range(11)
ARM_SIZE = 8 + 72  # root, tip, root point, tip point, K (6 x 6), C (6 x 6)
# A grasp: ee, target, ee point, target point, K_g, C_g in its frame, axes (3 x 3), mu_s,
# mu_d, eps_v, xyz, net_normal, its table's (start, length), its capture (s after t0), its
# jaws' index (-1: trace-driven), then its Jacobian (3 x ND) and M^-1 J_t^T (2 x ND).
(G_EE, G_TG, G_RE, G_RT, G_KG, G_CG, G_AX, G_MUS, G_MUD, G_EPS, G_XYZ, G_NET, G_TAB, G_CAP,
 G_JAW, G_JAC) = (0, 1, 2, 5, 8, 11, 14, 23, 24, 25, 26, 27, 28, 30, 31, 32)
JAW_SIZE = jm.N_PARAMS  # a free-running grasp's jaws-model vector
LOCAL = jm.N_STATE  # its local state (aux scratch)


def grasp_size(n_dof: int) -> int:
    return G_JAC + 5 * n_dof


def aux_size(n_bodies: int, n_grasps: int, n_jawed: int = 0) -> int:
    """v0 (3G), Q (ND), the acceleration (ND), friction (2G), F_req (2G), W and its right-hand
    side (4G^2 + 2G), the rows' grasps (G), the solve's result (2G), an arm's deflection, rate
    and wrench (18), each grasp's N and X_n (2G), the slip rates (3J), a local state, each
    free-running grasp's tangential rows at the state (4 ND each, :func:`turn_rows`)."""
    nd = 6 * n_bodies + 2 * n_jawed
    return (3 * n_grasps + 2 * nd + 4 * n_grasps + 4 * n_grasps**2 + 3 * n_grasps
            + 2 * n_grasps + 18 + 2 * n_grasps + 3 * n_jawed + LOCAL + 4 * nd * n_jawed)


def pack(assembly: Assembly, tables: list[tuple[np.ndarray, np.ndarray, np.ndarray]]
         ) -> np.ndarray:
    """The parameter vector of ``assembly`` with each grasp's clamp-force table (times since t0,
    N, X_n; piecewise linear, contact.clamp_force_table; a free-running grasp's is not read)."""
    nb, na, ng = assembly.n_bodies, len(assembly.arms), len(assembly.grasps)
    nj, nd = assembly.n_jawed, assembly.n_dof
    gs = grasp_size(nd)
    o_minv = HEADER
    o_arm = o_minv + nd * nd
    o_grasp = o_arm + ARM_SIZE * na
    o_tab = o_grasp + gs * ng
    o_jaw = o_tab + sum(3 * len(t[0]) for t in tables)
    p = np.zeros(o_jaw + JAW_SIZE * nj)
    p[:HEADER] = nb, na, ng, nj, nd, o_minv, o_arm, o_grasp, o_tab, o_jaw
    p[o_minv : o_arm] = assembly.minv.ravel()
    for i, a in enumerate(assembly.arms):
        o = o_arm + ARM_SIZE * i
        p[o : o + 8] = a.root, a.tip, *a.root_point, *a.tip_point
        p[o + 8 : o + 44] = np.asarray(a.K, float).ravel()
        p[o + 44 : o + 80] = np.asarray(a.C, float).ravel()
    start = o_tab
    for i, (g, (tt, n_s, n_d)) in enumerate(zip(assembly.grasps, tables, strict=True)):
        o = o_grasp + gs * i
        p[o + G_EE], p[o + G_TG] = g.ee, g.target
        p[o + G_RE : o + G_RE + 3], p[o + G_RT : o + G_RT + 3] = g.ee_point, g.target_point
        p[o + G_KG : o + G_KG + 3], p[o + G_CG : o + G_CG + 3] = g.K_g, g.C_g
        p[o + G_AX : o + G_AX + 9] = np.asarray(g.axes, float).ravel()
        p[o + G_MUS : o + G_NET + 1] = g.mu_s, g.mu_d, g.eps_v, g.xyz, g.net_normal
        p[o + G_TAB], p[o + G_TAB + 1], p[o + G_CAP] = start, len(tt), g.capture
        k = assembly.jawed.index(i) if g.jaws is not None else -1
        p[o + G_JAW] = k
        if k >= 0:
            p[o_jaw + JAW_SIZE * k : o_jaw + JAW_SIZE * (k + 1)] = assembly._local[i]
        p[o + G_JAC : o + G_JAC + 3 * nd] = assembly._jac[i].ravel()
        p[o + G_JAC + 3 * nd : o + gs] = (assembly.minv @ assembly._jac[i][1:].T).T.ravel()
        for arr in (tt, n_s, n_d):
            p[start : start + len(tt)] = arr
            start += len(tt)
    return p


def set_arm(p: np.ndarray, arm: int, k: np.ndarray, c: np.ndarray) -> None:
    """Replace one arm's 6 x 6 stiffness and damping in a packed vector (in place)."""
    o = int(p[O_ARM]) + ARM_SIZE * arm
    p[o + 8 : o + 44] = np.asarray(k, float).ravel()
    p[o + 44 : o + 80] = np.asarray(c, float).ravel()


def set_grasp(p: np.ndarray, grasp: int, k_g: np.ndarray, c_g: np.ndarray) -> None:
    """Replace one grasp's rotational stiffness and damping in a packed vector (in place; a
    free-running grasp's jaws vector too, whose couple uses them)."""
    o = grasp_offset(p, grasp)
    p[o + G_KG : o + G_KG + 3], p[o + G_CG : o + G_CG + 3] = k_g, c_g
    k = int(p[o + G_JAW])
    if k >= 0:
        pl = jaws_of(p, k)
        pl[ext.KG : ext.KG + 3], pl[ext.CG : ext.CG + 3] = k_g, c_g


def grasp_offset(p: np.ndarray, grasp: int) -> int:
    return int(p[O_GRASP]) + grasp_size(int(p[ND])) * grasp


def jaws_of(p: np.ndarray, k: int) -> np.ndarray:
    """The k-th free-running grasp's jaws-model vector (a view into ``p``)."""
    o = int(p[O_JAW]) + JAW_SIZE * k
    return p[o : o + JAW_SIZE]


def _grasp_jacobian(p: np.ndarray, g: int) -> tuple[np.ndarray, np.ndarray]:
    """Grasp g's (3, ND) Jacobian and (2, ND) M^-1 J_t^T rows."""
    nd, o = int(p[ND]), grasp_offset(p, g) + G_JAC
    return p[o : o + 3 * nd].reshape(3, nd), p[o + 3 * nd : o + 5 * nd].reshape(2, nd)


def stiffest_rate(p: np.ndarray) -> tuple[str, float]:
    """The fastest rate (1/s) among each arm's on its tip body alone (C/m, sqrt(K/m) per degree
    of freedom, m the mass matrix's diagonal there, as the extended model's), each grasp's
    couple on its end-effector (C_g/I, sqrt(K_g/I), I the smallest there) and each jaw's pad
    mode sqrt(k l^2 / I_h) (:func:`jaws.pad_modes`): what bounds an explicit method's step."""
    p = np.asarray(p, dtype=np.float64)
    nb, nd = int(p[NB]), int(p[ND])
    diag = np.diag(np.linalg.inv(p[int(p[O_MINV]) : int(p[O_MINV]) + nd * nd].reshape(nd, nd)))
    rates = []
    for a in range(int(p[NA])):
        o = int(p[O_ARM]) + ARM_SIZE * a
        tip = int(p[o + 1])
        k, c = p[o + 8 : o + 44].reshape(6, 6), p[o + 44 : o + 80].reshape(6, 6)
        for r, dof in enumerate(("x", "y", "z", "rx", "ry", "rz")):
            m = diag[3 * tip + r] if r < 3 else diag[3 * (nb + tip) + r - 3]
            rates.append((f"arm {a}'s C_{dof}/m", c[r, r] / m))
            rates.append((f"arm {a}'s sqrt(K_{dof}/m)", np.sqrt(max(k[r, r], 0.0) / m)))
    for g in range(int(p[NG])):
        o = grasp_offset(p, g)
        e = int(p[o + G_EE])
        inertia = diag[3 * (nb + e) : 3 * (nb + e) + 3].min()
        for r, axis in enumerate("xyz"):
            rates.append((f"grasp {g}'s C_g,{axis}/I", p[o + G_CG + r] / inertia))
            rates.append((f"grasp {g}'s sqrt(K_g,{axis}/I)",
                          np.sqrt(max(p[o + G_KG + r], 0.0) / inertia)))
        if p[o + G_JAW] >= 0:
            rates += [(f"grasp {g}: {name}", rate)
                      for name, rate in jm.pad_modes(jaws_of(p, int(p[o + G_JAW])))]
    name, rate = max(rates, key=lambda r: r[1])
    return name, float(rate)


def friction_step_rate(p: np.ndarray, n_max: float) -> tuple[float, float]:
    """How fast slip friction changes a contact's relative tangential velocity, mu_d N |W| (m/s
    per second, |W| the largest eigenvalue of the grasp's compliance J_t M^-1 J_t^T) at the
    total normal force ``n_max``, the largest over the grasps; and the narrowest stick band."""
    p = np.asarray(p, dtype=np.float64)
    slope, band = 0.0, np.inf
    for g in range(int(p[NG])):
        o = grasp_offset(p, g)
        jac, mj = _grasp_jacobian(p, g)
        w = jac[1:] @ mj.T
        slope = max(slope, float(p[o + G_MUD] * n_max * np.linalg.eigvalsh(0.5 * (w + w.T))[-1]))
        band = min(band, float(p[o + G_EPS]))
    return slope, band


# compiled readers of a packed vector (the kernel's)
@njit(**JIT)
def grasp_at(p, g):
    return int(p[O_GRASP]) + (G_JAC + 5 * int(p[ND])) * g


@njit(**JIT)
def velocity_index(c, half, nj):
    """The state's index of generalised velocity c: u, w at half + c, s' after the jaws' s."""
    return half + c if c < half else half + c + 2 * nj


@njit(**JIT)
def table_forces(p, g, tau):
    """(N, X_n) of grasp g at tau from its clamp-force table, held beyond its ends."""
    o = grasp_at(p, g)
    s, m = int(p[o + G_TAB]), int(p[o + G_TAB + 1])
    if tau <= p[s]:
        return p[s + m], p[s + 2 * m]
    if tau >= p[s + m - 1]:
        return p[s + 2 * m - 1], p[s + 3 * m - 1]
    lo, hi = 0, m - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if p[s + mid] <= tau:
            lo = mid
        else:
            hi = mid
    w = (tau - p[s + lo]) / (p[s + hi] - p[s + lo])
    n = p[s + m + lo] + w * (p[s + m + hi] - p[s + m + lo])
    x = p[s + 2 * m + lo] + w * (p[s + 2 * m + hi] - p[s + 2 * m + lo])
    return n, x


@njit(**JIT)
def turn_rows(y, p, block):
    """Each free-running grasp's tangential Jacobian rows and M^-1 J_t^T at the state ``y``
    into ``block`` (4 ND each, as packed): the packed ones (levers at the grasp pose) with
    the jaw columns at the jaws' turn, u_j(s_j) / 2, and M^-1 J_t^T moved by M^-1's jaw
    columns times that change (:meth:`Assembly.jacobian`, :func:`grasp.pad_lever`)."""
    nb, nd, om = int(p[NB]), int(p[ND]), int(p[O_MINV])
    for g in range(int(p[NG])):
        o = grasp_at(p, g)
        k = int(p[o + G_JAW])
        if k < 0:
            continue
        b = 4 * nd * k
        for c in range(4 * nd):
            block[b + c] = p[o + G_JAC + nd + c]
        pl = jaws_at(p, k)
        for jj in range(2):
            col = 6 * nb + 2 * k + jj
            uy, uz = gm.pad_lever(pl, jj, y[12 * nb + 2 * k + jj])
            for r in range(2):
                new = 0.5 * (uy if r == 0 else uz)
                d = new - block[b + nd * r + col]
                if d != 0.0:  # the grasp pose's levers ([friction] levers = "pose"): as packed
                    block[b + nd * r + col] = new
                    for c in range(nd):
                        block[b + nd * (2 + r) + c] += p[om + nd * c + col] * d


@njit(**JIT)
def tangent_rows(p, block, g):
    """Grasp g's [J_t (2 ND), M^-1 J_t^T (2 ND)]: packed, or a free-running grasp's at the
    state (``block`` filled by :func:`turn_rows`)."""
    nd = int(p[ND])
    o = grasp_at(p, g)
    k = int(p[o + G_JAW])
    if k < 0:
        return p[o + G_JAC + nd : o + G_JAC + 5 * nd]
    return block[4 * nd * k : 4 * nd * (k + 1)]


@njit(**JIT)
def lever_bias(y, p, g):
    """Grasp g's tangential contact acceleration beyond J v', sum_j u'_j s_j'^2 / 2 (zero
    without jaws or turn; :func:`grasp.lever_bias`)."""
    k = int(p[grasp_at(p, g) + G_JAW])
    if k < 0:
        return 0.0, 0.0
    rates = 12 * int(p[NB]) + 2 * int(p[NJ]) + 2 * k
    return gm.lever_bias(jaws_at(p, k), y[rates], y[rates + 1])


@njit(**JIT)
def contact_velocity(y, p, block, g):
    """Grasp g's relative contact velocity (normal, tangents): J_g v at the state (``block``
    filled by :func:`turn_rows` at ``y``)."""
    half, nd, nj = 6 * int(p[NB]), int(p[ND]), int(p[NJ])
    o = grasp_at(p, g) + G_JAC
    t = tangent_rows(p, block, g)
    vn = vt = vb = 0.0
    for c in range(nd):
        v = y[velocity_index(c, half, nj)]
        vn += p[o + c] * v
        vt += t[c] * v
        vb += t[nd + c] * v
    return vn, vt, vb


@njit(**JIT)
def jaws_at(p, k):
    """The k-th free-running grasp's jaws-model vector (a view)."""
    o = int(p[O_JAW]) + JAW_SIZE * k
    return p[o : o + JAW_SIZE]


@njit(**JIT)
def local_state(y, p, o, k, yl):
    """Grasp (at offset o, jaws k)'s jaws-model state into yl (assembly_jaws.local_state): its
    ee and target turned to the grasp's frame, its jaws' 7 states; the chaser's slots stay 0."""
    nb, nj = int(p[NB]), int(p[NJ])
    e, tg = int(p[o + G_EE]), int(p[o + G_TG])
    ax = o + G_AX
    for blk in range(4):  # q, th, u, w
        base = 3 * nb * blk
        for r in range(3):
            ye = yt = 0.0
            for c in range(3):
                ye += p[ax + 3 * r + c] * y[base + 3 * e + c]
                yt += p[ax + 3 * r + c] * y[base + 3 * tg + c]
            yl[ext.Q3 + 9 * blk + r] = ye
            yl[ext.Q2 + 9 * blk + r] = yt
    n = 12 * nb
    for jj in range(2):
        yl[jm.S + jj] = y[n + 2 * k + jj]
        yl[jm.SD + jj] = y[n + 2 * nj + 2 * k + jj]
    for a in range(3):
        yl[jm.SIGMA + a] = y[n + 4 * nj + 3 * k + a]


@njit(**JIT)
def tolerances(p, atol):
    """atol (m, m/s) on translations, atol / L on a body's rotations, L its largest offset to
    a coupling's point (1 m without any), as the extended model's absolute_tolerances; atol on
    the jaws' s, s', and on a grasp's slip sigma its end-effector's rotations' (inf, not
    watched, without the pads' cone), as the jaws model's."""
    nb, na, ng, nj = int(p[NB]), int(p[NA]), int(p[NG]), int(p[NJ])
    length = np.zeros(nb)
    for a in range(na):
        o = int(p[O_ARM]) + ARM_SIZE * a
        for body, r in ((int(p[o]), o + 2), (int(p[o + 1]), o + 5)):
            length[body] = max(length[body], math.sqrt(p[r] ** 2 + p[r + 1] ** 2 + p[r + 2] ** 2))
    for g in range(ng):
        o = grasp_at(p, g)
        for body, r in ((int(p[o + G_EE]), o + G_RE), (int(p[o + G_TG]), o + G_RT)):
            length[body] = max(length[body], math.sqrt(p[r] ** 2 + p[r + 1] ** 2 + p[r + 2] ** 2))
    out = np.full(12 * nb + 7 * nj, atol)
    for b in range(nb):
        scale = length[b] if length[b] > 0.0 else 1.0
        for i in range(3):
            out[3 * nb + 3 * b + i] = atol / scale
            out[9 * nb + 3 * b + i] = atol / scale
    for g in range(ng):
        o = grasp_at(p, g)
        k = int(p[o + G_JAW])
        if k >= 0:
            cone = gm.has_cone(jaws_at(p, k))
            for i in range(3):
                out[12 * nb + 4 * nj + 3 * k + i] = (
                    out[3 * nb + 3 * int(p[o + G_EE]) + i] if cone else np.inf)
    return out
