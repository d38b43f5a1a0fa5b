"""Free-running grasps of the composed LPM (docs/models.md, "Assembly", "Free-running clamps").

A grasp that carries jaws (``GraspCoupling.jaws``: a jaws-model parameter vector,
:func:`berthcli.models.jaws.jaws_vector`, in the grasp's own frame, x along the clamp normal)
has its two jaw coordinates s_sx, s_dx as states of the assembly, and its clamp forces from the
model's own penetrations instead of a table. Every piece of the jaws' physics is the jaws
model's (:mod:`berthcli.models.jaws`, :mod:`berthcli.models.grasp`), called on a per-grasp
local state (:func:`local_state`: the grasp's ee and target turned to the grasp's frame, in the
jaws model's slots 3 and 2) and a per-grasp local vector (:func:`local_vector`). Here live only
the assembly's side of it: the coupling mass turned to world axes, the Jacobian's jaw columns
and the generalised forces on the jaws.

The capture: a jaw's actuator torque is zero before its grasp's ``capture`` instant and the
preload F_pre after (a step, as the cooperative MuJoCo reference closes its jaws,
:mod:`berthcli.multibody.coop`); the grasp's couple acts from the capture on, as a
trace-driven grasp's.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from berthcli.models import JIT
from berthcli.models import extended as ext
from berthcli.models import grasp as gm
from berthcli.models import jaws as jm
from berthcli.models.jaws_layout import CH, FPRE, JAW, LEVER, LOCK, SD, SIGMA, S

N_JAW_STATE = 7  # per grasp with jaws: s_sx s_dx, their rates, the slip sigma (x y z)


def local_vector(g) -> np.ndarray:
    """Grasp ``g``'s jaws-model vector with the grasp's own entries in its frame: the contact
    points r3 (ee) and r2 (target), K_g, C_g and mu_d (the cone's cap)."""
    axes = np.asarray(g.axes, dtype=float)
    if not np.allclose(axes @ axes.T, np.eye(3), atol=1e-12) or np.linalg.det(axes) < 0.0:
        raise ValueError(f"grasp {g.name!r}: its axes are not a right-handed orthonormal frame")
    pl = np.array(g.jaws, dtype=np.float64)
    if pl.size != jm.N_PARAMS:
        raise ValueError(f"grasp {g.name!r}: jaws has {pl.size} entries, not {jm.N_PARAMS}")
    if pl[LOCK] > 0.5:
        raise ValueError(f"grasp {g.name!r}: locked jaws are a trace-driven grasp (hold)")
    pl[ext.R3 : ext.R3 + 3] = axes @ np.asarray(g.ee_point, dtype=float)
    pl[ext.R2 : ext.R2 + 3] = axes @ np.asarray(g.target_point, dtype=float)
    pl[ext.KG : ext.KG + 3] = g.K_g
    pl[ext.CG : ext.CG + 3] = g.C_g
    pl[ext.MUD] = g.mu_d
    return pl


def local_state(g, q_ee, th_ee, u_ee, w_ee, q_tg, th_tg, u_tg, w_tg,
                jaw: np.ndarray) -> np.ndarray:
    """The jaws model's state (43) of grasp ``g``: its ee in the end-effector's slots, its
    target in the target's, both turned to the grasp's frame; ``jaw`` its 7 jaw states (s, s',
    sigma); the chaser's slots zero (no piece used here reads them)."""
    axes = np.asarray(g.axes, dtype=float)
    yl = np.zeros(jm.N_STATE)
    for slot, vec in ((ext.Q3, q_ee), (ext.TH3, th_ee), (ext.U3, u_ee), (ext.W3, w_ee),
                      (ext.Q2, q_tg), (ext.TH2, th_tg), (ext.U2, u_tg), (ext.W2, w_tg)):
        yl[slot : slot + 3] = axes @ vec
    yl[S : S + 2], yl[SD : SD + 2], yl[SIGMA : SIGMA + 3] = jaw[0:2], jaw[2:4], jaw[4:7]
    return yl


def coupling_mass(g, pl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(6, 2) the kinetic energy's cross terms of the ee's (u, w) (world axes) with the jaws'
    rates s', and (2, 2) the jaws' own (I_h / l^2 each): :func:`jaws.ee_mass_matrix`'s entries
    beyond the end-effector's, turned from the grasp's frame."""
    axes = np.asarray(g.axes, dtype=float)
    m = jm.ee_mass_matrix(pl, pl[ext.M3])
    cross = np.vstack([axes.T @ m[0:3, 6:8], axes.T @ m[3:6, 6:8]])
    return cross, m[6:8, 6:8].copy()


def com_shift(g, pl: np.ndarray) -> np.ndarray:
    """(3, 2): how far the whole end-effector's centre of mass moves per unit s_sx, s_dx (world
    axes), m_j gamma_j / m with m its whole mass (the jaws vector's m3; :func:`jaws.com_weights`
    turned from the grasp's frame)."""
    return np.asarray(g.axes, dtype=float).T @ jm.com_weights(pl).T


def friction_columns(pl: np.ndarray, s=(0.0, 0.0)) -> np.ndarray:
    """(2, 2): the tangential contact velocity per unit s_j' (rows the grasp's tangents,
    columns sx, dx) at the jaws' closing ``s``: the pads' mean, u_j(s_j) / 2 with the levers
    turned by the jaw, u + u' s (:func:`grasp.pad_lever`, :func:`jaws.contact_velocity`; at
    s = 0 the grasp pose's u_j / 2)."""
    levers = [gm.pad_lever(pl, jj, s[jj]) for jj in range(2)]
    return 0.5 * np.array(levers).T


def lever_bias(pl: np.ndarray, rates) -> np.ndarray:
    """(2,): the contact point's tangential acceleration from the levers' turn at the jaws'
    rates s' (the Jacobian's rate times v, :func:`grasp.lever_bias`)."""
    return np.array(gm.lever_bias(pl, rates[0], rates[1]))


def clamp_forces(yl: np.ndarray, pl: np.ndarray) -> tuple[float, float]:
    """(F_sx, F_dx): eq. (2) on the model's own penetrations (:func:`jaws.clamp_forces`)."""
    fs, fd = jm.clamp_forces(yl, pl)
    return float(fs), float(fd)


def jaw_forces(yl: np.ndarray, pl: np.ndarray, fs: float, fd: float, captured: bool
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(the couple on the ee in the grasp's frame (3), the generalised forces on s_sx, s_dx (2),
    the slip rates sigma' (3)) at clamp forces ``fs``, ``fd``: each jaw's actuator (F_pre once
    ``captured``, else 0), pad force F_j h'(s_j), hinge damping c_h s_j' / l^2 and its share of
    the couple (:func:`jaws.generalised_forces`' jaw rows, :func:`grasp.grasp_couple`)."""
    n_total = fs + fd
    couple, rates = np.zeros(3), np.zeros(3)
    share = (0.0, 0.0)
    if captured:
        full = gm.grasp_couple(yl, pl, n_total)
        couple[:] = full[:3]
        share = gm.grasp_jaw_forces(yl, pl, full[1], full[2])
        if gm.has_cone(pl):
            rates[:] = [gm.slip_rate(full[a], full[3 + a], pl[ext.CG + a]) for a in range(3)]
    else:
        rates[:] = gm.open_slip_rates(yl, pl)
    q = np.zeros(2)
    for jj, force in enumerate((fs, fd)):
        j = JAW[jj]
        actuator = pl[j + FPRE] if captured else 0.0
        q[jj] = (actuator - force * jm.pad_closing(pl, jj, yl[S + jj])[1] + share[jj]
                 - pl[j + CH] / (pl[j + LEVER] * pl[j + LEVER]) * yl[SD + jj])
    return couple, q, rates


@njit(**JIT)
def jaw_terms(yl, pl, fs, fd, captured):
    """:func:`jaw_forces` compiled, as a tuple: (G_x, G_y, G_z, Q_sx, Q_dx, sigma'_x, sigma'_y,
    sigma'_z) (:mod:`berthcli.models.assembly_kernel`)."""
    gx = gy = gz = share_sx = share_dx = rx = ry = rz = 0.0
    if captured:
        full = gm.grasp_couple(yl, pl, fs + fd)
        gx, gy, gz = full[0], full[1], full[2]
        share_sx, share_dx = gm.grasp_jaw_forces(yl, pl, gy, gz)
        if gm.has_cone(pl):
            rx = gm.slip_rate(full[0], full[3], pl[ext.CG])
            ry = gm.slip_rate(full[1], full[4], pl[ext.CG + 1])
            rz = gm.slip_rate(full[2], full[5], pl[ext.CG + 2])
    else:
        rx, ry, rz = gm.open_slip_rates(yl, pl)
    sx, dx = JAW[0], JAW[1]
    a_sx = pl[sx + FPRE] if captured else 0.0
    a_dx = pl[dx + FPRE] if captured else 0.0
    q_sx = (a_sx - fs * jm.pad_closing(pl, 0, yl[S])[1] + share_sx
            - pl[sx + CH] / (pl[sx + LEVER] * pl[sx + LEVER]) * yl[SD])
    q_dx = (a_dx - fd * jm.pad_closing(pl, 1, yl[S + 1])[1] + share_dx
            - pl[dx + CH] / (pl[dx + LEVER] * pl[dx + LEVER]) * yl[SD + 1])
    return gx, gy, gz, q_sx, q_dx, rx, ry, rz


def jaws_parameters(jaws: tuple, preload: float, law: tuple[float, float, float, float],
                    ee_mass: float, ee_inertia, torsion: float = 0.0,
                    turn: bool = False) -> np.ndarray:
    """A grasp's jaws-model vector (:func:`jaws.jaws_vector`) from its two jaws (gripper.Jaw
    in the grasp's frame, points from the end-effector's centre of mass), the actuators'
    preload F_pre (N per clamp) and the clamp law (k_sx, c_sx, k_dx, c_dx); the end-effector's
    mass and inertia only make the vector's own derived entries finite (the assembly takes
    the jaws' coupling terms alone, :func:`coupling_mass`), the grasp's points and couple are
    set by :func:`local_vector`; ``torsion`` > 0 (m, the pads' mu_t) puts the couple in the
    pads' friction cone, its slip sigma kept (docs/models.md, "Grasp"); ``turn``: the
    friction levers follow the jaws' turn (``[friction] levers``)."""
    inner = np.zeros(ext.N_PARAMS)
    inner[[ext.M1, ext.M2]] = 1.0
    inner[ext.M3] = ee_mass
    inner[ext.I1 : ext.I1 + 3] = inner[ext.I2 : ext.I2 + 3] = 1.0
    inner[ext.I3 : ext.I3 + 3] = ee_inertia
    inner[[ext.KSX, ext.CSX, ext.KDX, ext.CDX]] = law
    return jm.jaws_vector(inner, tuple(jaws), (preload, preload), torsion=torsion, turn=turn)


def start_state(a, velocities: np.ndarray, first: dict[int, tuple]) -> np.ndarray:
    """The state at t0 of an assembly ``a`` with free-running grasps: every recorded point at
    its t0 place (displacement 0) moving at ``velocities`` (3B), the bodies not turning, and
    each such grasp i's jaws at ``first[i]`` = (its pads' penetrations, their rates), a
    trace's first sample: delta_j = F_pre / k_j + h(s_j) + e_j d_n, delta_j' = h'(s_j) s_j' +
    e_j v_n (:func:`jaws.penetrations`; d_n, v_n the contact points' relative normal
    displacement and velocity). The jaws move the recorded ee point (:func:`com_shift`), so
    the bodies' places and velocities are solved with them: the velocities exactly (linear),
    the places by fixed point (their coupling is ~1e-3 per pass)."""
    nb, nj = a.n_bodies, a.n_jawed
    y = np.zeros(a.n_state)
    rec_q, rec_j = a.recorded[:, : 3 * nb], a.recorded_jaws
    s, ratio = np.zeros(2 * nj), np.ones(2 * nj)
    for _ in range(20):
        before = s.copy()
        for k, i in enumerate(a.jawed):
            pl, (pen, _) = a._local[i], first[i]
            d_n = a._jac[i][0, : 6 * nb] @ y[: 6 * nb]
            for jj, (j, stiff) in enumerate(zip(JAW, (pl[ext.KSX], pl[ext.KDX]), strict=True)):
                h = pen[jj] - pl[j + FPRE] / stiff - pl[j + jm.E] * d_n
                curl = pl[j + jm.CURL]
                s[2 * k + jj] = h if curl == 0.0 else (np.sqrt(1.0 + 2.0 * curl * h) - 1.0) / curl
                ratio[2 * k + jj] = jm.pad_closing(pl, jj, s[2 * k + jj])[1]
        y[: 3 * nb] = np.linalg.solve(rec_q, -rec_j @ s)
        if np.abs(s - before).max() <= 1e-15 * max(np.abs(s).max(), 1e-12):
            break
    # s' = c - D u (w = 0 at t0), and rec_q u + rec_j s' = velocities
    c, d = np.zeros(2 * nj), np.zeros((2 * nj, 3 * nb))
    for k, i in enumerate(a.jawed):
        pl, (_, rate) = a._local[i], first[i]
        for jj, j in enumerate(JAW):
            c[2 * k + jj] = rate[jj] / ratio[2 * k + jj]
            d[2 * k + jj] = pl[j + jm.E] * a._jac[i][0, : 3 * nb] / ratio[2 * k + jj]
    u = np.linalg.solve(rec_q - rec_j @ d, np.asarray(velocities, float) - rec_j @ c)
    y[6 * nb : 9 * nb] = u
    for k, i in enumerate(a.jawed):
        a.set_jaws(y, i, s[2 * k : 2 * k + 2], (c - d @ u)[2 * k : 2 * k + 2])
    return y
