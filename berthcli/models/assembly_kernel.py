"""The composed LPM (:mod:`berthcli.models.assembly`) as a compiled bundle for the driver.

The same equations as the reference form, compiled: the composition is packed into the
parameter vector (:func:`assembly_pack.pack`: sizes, the inverse mass matrix, arms, grasps with
their contact Jacobians, each grasp's clamp-force table, eq. (2), on the trace's clock, and each
free-running grasp's jaws-model vector), so one bundle per (bodies, grasps, grasps with jaws)
size runs any composition of that size, and the PSO swarm's particles differ only in their
arms' and grasps' entries (:func:`assembly_pack.set_arm`, :func:`assembly_pack.set_grasp`).

How it fits the one-contact interface of :mod:`berthcli.models.interface`:

- ``mode`` is the grasps' modes coded as one, sum m_g 3^g (0: all stuck);
- each grasp's clamp forces N_g, X_g are read from its own table at ``tau`` (the driver's table
  is the union of the grasps' breakpoints with zero forces, so its steps end on every grasp's
  kinks and each grasp's forcing is linear within a step), or, free-running, are the jaws
  model's on the grasp's local state (:mod:`berthcli.models.assembly_jaws`); both are kept in
  ``aux`` by :func:`_applied`, which every path calls first at its state; ``ns``, ``nd`` are
  not used;
- ``velocity`` keeps every grasp's contact velocity at the step's start in ``aux`` (the reversal
  test) and returns the first grasp's;
- ``switches`` returns the smallest of every grasp's two switch functions twice, and the bundle's
  own ``next_mode`` decides, grasp by grasp, what the located switch was (reference form:
  :meth:`Assembly.next_modes`);
- the fixed-step scheme (:mod:`berthcli.integrate.fixed`) takes ``fixed_switch``: the reversal
  test of each grasp in slip against its own v0, and the switch at a substep's end per grasp.

``aux`` is the run's scratch: v0, the generalised forces, friction, F_req, the joint stick solve,
each grasp's N and X_n, the slip rates, a grasp's local state and each free-running grasp's
tangential Jacobian rows (and M^-1 J_t^T) at the state: its jaw columns turn with the jaws,
u_j(s_j) / 2 (:func:`assembly_pack.turn_rows`, refreshed by every path at its state), and its
stick solve adds the levers' bias u'_j s_j'^2 / 2; a trace-driven grasp's are the packed ones.
The state is the reference form's: [q, th, u, w] of the bodies, then the jaws' s, s', sigma;
v = [u, w, s'].
"""

from __future__ import annotations

import math
from functools import cache

from numba import njit

from berthcli.models import JIT, friction
from berthcli.models import assembly_pack as ap
from berthcli.models import jaws as jm
from berthcli.models.assembly import SIMULTANEOUS
from berthcli.models.assembly_jaws import jaw_terms
from berthcli.models.assembly_pack import (
    ARM_SIZE,
    G_AX,
    G_CAP,
    G_CG,
    G_EE,
    G_EPS,
    G_JAC,
    G_JAW,
    G_KG,
    G_MUD,
    G_MUS,
    G_NET,
    G_TG,
    G_XYZ,
    LOCAL,
    NA,
    NB,
    ND,
    NG,
    NJ,
    O_ARM,
    O_MINV,
    grasp_at,
    jaws_at,
    lever_bias,
    local_state,
    table_forces,
    tangent_rows,
    tolerances,
    turn_rows,
    velocity_index,
)
from berthcli.models.contact import (
    table_end_forcing,
    table_forcing,
    table_plan_step,
    table_stage_forcing,
)
from berthcli.models.interface import (
    Compiled,
    copy_state,
    never_safe,
    no_closed_form,
    store_state,
)
from berthcli.models.params import BREAKAWAY, SLIP, STICK


# --------------------------------------------------------------------------------------------
# compiled pieces
# --------------------------------------------------------------------------------------------
@njit(**JIT)
def _mode_of(mode, g):
    return (mode // 3**g) % 3


@njit(**JIT)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(**JIT)
def _arms(y, p, q, scratch):
    """q (ND) = the arms' wrenches at their points (Assembly.applied); ``scratch``: 18."""
    nb, na = int(p[NB]), int(p[NA])
    for i in range(int(p[ND])):
        q[i] = 0.0
    th, u, w = 3 * nb, 6 * nb, 9 * nb
    d, v, wr = scratch[0:6], scratch[6:12], scratch[12:18]
    for a in range(na):
        o = int(p[O_ARM]) + ARM_SIZE * a
        rt, tp = int(p[o]), int(p[o + 1])
        b0, b1, b2 = p[o + 2], p[o + 3], p[o + 4]
        a0, a1, a2 = p[o + 5], p[o + 6], p[o + 7]
        ta = _cross(y[th + 3 * tp], y[th + 3 * tp + 1], y[th + 3 * tp + 2], a0, a1, a2)
        tb = _cross(y[th + 3 * rt], y[th + 3 * rt + 1], y[th + 3 * rt + 2], b0, b1, b2)
        va = _cross(y[w + 3 * tp], y[w + 3 * tp + 1], y[w + 3 * tp + 2], a0, a1, a2)
        vb = _cross(y[w + 3 * rt], y[w + 3 * rt + 1], y[w + 3 * rt + 2], b0, b1, b2)
        for k in range(3):
            d[k] = y[3 * tp + k] + ta[k] - y[3 * rt + k] - tb[k]
            d[3 + k] = y[th + 3 * tp + k] - y[th + 3 * rt + k]
            v[k] = y[u + 3 * tp + k] + va[k] - y[u + 3 * rt + k] - vb[k]
            v[3 + k] = y[w + 3 * tp + k] - y[w + 3 * rt + k]
        for r in range(6):
            acc = 0.0
            for c in range(6):
                acc -= p[o + 8 + 6 * r + c] * d[c] + p[o + 44 + 6 * r + c] * v[c]
            wr[r] = acc
        mt = _cross(a0, a1, a2, wr[0], wr[1], wr[2])
        mr = _cross(b0, b1, b2, wr[0], wr[1], wr[2])
        for k in range(3):
            q[3 * tp + k] += wr[k]
            q[3 * rt + k] -= wr[k]
            q[th + 3 * tp + k] += mt[k] + wr[3 + k]
            q[th + 3 * rt + k] -= mr[k] + wr[3 + k]


@njit(**JIT)
def _applied(y, p, aux, tau, q):
    """q (ND): the arms, each grasp's rotational spring-damper (from its capture on) and X_n
    (Assembly.applied); a free-running grasp's X_n from its own clamp forces, the pads' couple
    and its jaws' equations. Each grasp's (N, X_n), the slip rates and the free-running
    grasps' tangential rows at y go to aux."""
    nb, ng = int(p[NB]), int(p[NG])
    half = 6 * nb
    turn_rows(y, p, _turned(p, aux))
    _arms(y, p, q, _scratch(p, aux)[1])
    clamps, slip, yl = _extra(p, aux)
    th, w = 3 * nb, 9 * nb
    for g in range(ng):
        o = grasp_at(p, g)
        e, tg = int(p[o + G_EE]), int(p[o + G_TG])
        ax = o + G_AX
        k = int(p[o + G_JAW])
        if k >= 0:
            pl = jaws_at(p, k)
            local_state(y, p, o, k, yl)
            fs, fd = jm.clamp_forces(yl, pl)
            clamps[2 * g], clamps[2 * g + 1] = fs + fd, fs - fd
            terms = jaw_terms(yl, pl, fs, fd, tau >= p[o + G_CAP])
            for i in range(3):
                c = (p[ax + i] * terms[0] + p[ax + 3 + i] * terms[1]
                     + p[ax + 6 + i] * terms[2])  # axes^T G: world axes
                q[th + 3 * e + i] += c
                q[th + 3 * tg + i] -= c
                slip[3 * k + i] = terms[5 + i]
            for c in range(half):
                q[c] -= (fs - fd) * p[o + G_JAC + c]
            q[half + 2 * k] += terms[3]
            q[half + 2 * k + 1] += terms[4]
            continue
        clamps[2 * g], xn = table_forces(p, g, tau)
        clamps[2 * g + 1] = xn
        for r in range(3 if tau >= p[o + G_CAP] else 0):  # the couple from the capture on
            rel = 0.0
            rate = 0.0
            for k in range(3):
                rel += p[ax + 3 * r + k] * (y[th + 3 * e + k] - y[th + 3 * tg + k])
                rate += p[ax + 3 * r + k] * (y[w + 3 * e + k] - y[w + 3 * tg + k])
            c = -p[o + G_KG + r] * rel - p[o + G_CG + r] * rate
            for k in range(3):
                q[th + 3 * e + k] += p[ax + 3 * r + k] * c
                q[th + 3 * tg + k] -= p[ax + 3 * r + k] * c
        if p[o + G_NET] > 0.5:
            for c in range(half):
                q[c] -= xn * p[o + G_JAC + c]


@njit(**JIT)
def _add_friction(p, aux, g, fy, fz, q):
    """q += J_t,g^T (fy, fz)."""
    t = tangent_rows(p, _turned(p, aux), g)
    for c in range(int(p[ND])):
        q[c] += t[c] * fy + t[int(p[ND]) + c] * fz


@njit(**JIT)
def _velocity(y, p, aux, g):
    """Grasp g's contact velocity at y (its tangential rows as :func:`turn_rows` left them)."""
    return ap.contact_velocity(y, p, _turned(p, aux), g)


@njit(**JIT)
def _solve_rows(y, p, aux, rows, n_rows, vec, weighted, out):
    """-W^-1 (J_t x + b) over the tangential rows of the grasps ``rows[:n_rows]`` (two each) at
    y, with W = J_t M^-1 J_t^T and x = M^-1 vec, b the jaws' lever bias (``weighted``: the
    forces that keep them stuck under the generalised forces vec) or x = vec, b = 0 (the
    impulse that stops them, vec the velocities); Gaussian elimination with partial pivoting
    into out[:2 n_rows]."""
    ng, nd = int(p[NG]), int(p[ND])
    m = 2 * n_rows
    w = aux[3 * ng + 2 * nd + 4 * ng:]
    b = w[4 * ng * ng:]
    block = _turned(p, aux)
    for i in range(m):
        ti = tangent_rows(p, block, int(rows[i // 2]))
        oi, ki = nd * (i % 2), 2 * nd + nd * (i % 2)
        src = ki if weighted else oi  # J_t M^-1 vec = (M^-1 J_t^T)^T vec, M symmetric
        acc = 0.0
        for c in range(nd):
            acc += ti[src + c] * vec[c]
        if weighted:
            bias = lever_bias(y, p, int(rows[i // 2]))[i % 2]
            if bias != 0.0:  # the levers turn ([friction] levers = "turned")
                acc += bias
        b[i] = -acc
        for j in range(m):
            tj = tangent_rows(p, block, int(rows[j // 2]))
            kj = 2 * nd + nd * (j % 2)
            acc = 0.0
            for c in range(nd):
                acc += ti[oi + c] * tj[kj + c]
            w[i * m + j] = acc
    for k in range(m):  # elimination with partial pivoting
        piv = k
        for i in range(k + 1, m):
            if abs(w[i * m + k]) > abs(w[piv * m + k]):
                piv = i
        if piv != k:
            for j in range(m):
                w[k * m + j], w[piv * m + j] = w[piv * m + j], w[k * m + j]
            b[k], b[piv] = b[piv], b[k]
        for i in range(k + 1, m):
            f = w[i * m + k] / w[k * m + k]
            for j in range(k, m):
                w[i * m + j] -= f * w[k * m + j]
            b[i] -= f * b[k]
    for i in range(m - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, m):
            acc -= w[i * m + j] * out[j]
        out[i] = acc / w[i * m + i]


# aux: v0 (3G) | Q (ND) | acceleration scratch (ND) | friction (2G) | F_req (2G) | W (4G^2) |
# its right-hand side (2G) | the rows' grasps (G) | the solve's result (2G) | the arms' (18) |
# each grasp's N, X_n (2G) | the slip rates (3J) | a local state | the free-running grasps'
# tangential rows at the state (4 ND each)
@njit(**JIT)
def _aux(p):
    nd, ng = int(p[ND]), int(p[NG])
    a_q = 3 * ng
    a_fr = a_q + 2 * nd
    return a_q, a_q + nd, a_fr, a_fr + 2 * ng, a_fr + 4 * ng + 4 * ng * ng + 2 * ng


@njit(**JIT)
def _scratch(p, aux):
    """The solve's result (2G) and the arms' scratch (18) after the rows' grasps."""
    ng = int(p[NG])
    a_out = _aux(p)[4] + ng
    return aux[a_out:a_out + 2 * ng], aux[a_out + 2 * ng:a_out + 2 * ng + 18]


@njit(**JIT)
def _extra(p, aux):
    """Each grasp's (N, X_n) (2G), the slip rates (3J) and the local state's scratch."""
    ng, nj = int(p[NG]), int(p[NJ])
    a = _aux(p)[4] + 3 * ng + 18
    return (aux[a:a + 2 * ng], aux[a + 2 * ng:a + 2 * ng + 3 * nj],
            aux[a + 2 * ng + 3 * nj:a + 2 * ng + 3 * nj + LOCAL])


@njit(**JIT)
def _turned(p, aux):
    """The free-running grasps' tangential rows at the state (:func:`turn_rows`)."""
    a = _aux(p)[4] + 5 * int(p[NG]) + 18 + 3 * int(p[NJ]) + LOCAL
    return aux[a:a + 4 * int(p[ND]) * int(p[NJ])]


@njit(**JIT)
def _friction(y, p, aux, mode, tau, q):
    """Friction into q (which holds the applied forces), each grasp's friction and F_req into
    aux (Assembly.friction: the stuck grasps' joint constraint force; F_req of the others
    with the stuck ones, under the other grasps' slip friction)."""
    ng, nd = int(p[NG]), int(p[ND])
    _, a_tmp, a_fr, a_req, a_rows = _aux(p)
    fr, req, rows, tmp = aux[a_fr:a_req], aux[a_req:a_req + 2 * ng], aux[a_rows:], aux[a_tmp:]
    out = _scratch(p, aux)[0]
    normal = _extra(p, aux)[0]
    n_stuck = 0
    for g in range(ng):
        fr[2 * g] = fr[2 * g + 1] = req[2 * g] = req[2 * g + 1] = 0.0
        if _mode_of(mode, g) == STICK:
            rows[n_stuck] = g
            n_stuck += 1
    for g in range(ng):
        if _mode_of(mode, g) == SLIP:
            o = grasp_at(p, g)
            vx, vy, vz = _velocity(y, p, aux, g)
            fr[2 * g], fr[2 * g + 1] = friction.friction_force(
                SLIP, vx, vy, vz, 0.0, 0.0, p[o + G_MUD], normal[2 * g], p[o + G_XYZ] > 0.5)
    for g in range(ng):
        if _mode_of(mode, g) != STICK:
            for c in range(nd):
                tmp[c] = q[c]
            for k in range(ng):
                if k != g and _mode_of(mode, k) == SLIP:
                    _add_friction(p, aux, k, fr[2 * k], fr[2 * k + 1], tmp)
            rows[n_stuck] = g
            _solve_rows(y, p, aux, rows, n_stuck + 1, tmp, True, out)
            req[2 * g], req[2 * g + 1] = out[2 * n_stuck], out[2 * n_stuck + 1]
    for g in range(ng):
        if _mode_of(mode, g) == BREAKAWAY:
            o = grasp_at(p, g)
            vx, vy, vz = _velocity(y, p, aux, g)
            fr[2 * g], fr[2 * g + 1] = friction.friction_force(
                BREAKAWAY, vx, vy, vz, req[2 * g], req[2 * g + 1], p[o + G_MUD],
                normal[2 * g], p[o + G_XYZ] > 0.5)
    for g in range(ng):
        if _mode_of(mode, g) != STICK:
            _add_friction(p, aux, g, fr[2 * g], fr[2 * g + 1], q)
    n_stuck = 0
    for g in range(ng):  # rows[] was overwritten by the F_req solves
        if _mode_of(mode, g) == STICK:
            rows[n_stuck] = g
            n_stuck += 1
    if n_stuck > 0:
        _solve_rows(y, p, aux, rows, n_stuck, q, True, out)
        for i in range(n_stuck):
            g = int(rows[i])
            fr[2 * g] = req[2 * g] = out[2 * i]
            fr[2 * g + 1] = req[2 * g + 1] = out[2 * i + 1]
            _add_friction(p, aux, g, out[2 * i], out[2 * i + 1], q)


@njit(**JIT)
def rhs(y, p, aux, mode, tau, ns, nd, dy):
    """dy/dt in the coded ``mode``; returns the first grasp's F_req and N (the interface's)."""
    half, n_dof, nj = 6 * int(p[NB]), int(p[ND]), int(p[NJ])
    a_q, _, _, a_req, _ = _aux(p)
    q = aux[a_q:a_q + n_dof]
    _applied(y, p, aux, tau, q)
    _friction(y, p, aux, mode, tau, q)
    om = int(p[O_MINV])
    for i in range(half):
        dy[i] = y[half + i]
    for i in range(2 * nj):  # the jaws' s' = their rates
        dy[2 * half + i] = y[2 * half + 2 * nj + i]
    for i in range(n_dof):
        acc = 0.0
        for c in range(n_dof):
            acc += p[om + n_dof * i + c] * q[c]
        dy[velocity_index(i, half, nj)] = acc
    normal, slip, _ = _extra(p, aux)
    for i in range(3 * nj):
        dy[2 * half + 4 * nj + i] = slip[i]
    return aux[a_req], aux[a_req + 1], normal[0]


@njit(**JIT)
def velocity(y, p, aux, tau):
    """Every grasp's contact velocity at the step's start into aux (the reversal test of each);
    the first grasp's returned."""
    turn_rows(y, p, _turned(p, aux))
    for g in range(int(p[NG])):
        aux[3 * g], aux[3 * g + 1], aux[3 * g + 2] = _velocity(y, p, aux, g)
    return aux[0], aux[1], aux[2]


@njit(**JIT)
def _grasp_switches(mode, y, p, aux, tau, g):
    """Grasp g's two switch functions (F_req and N in aux from the last solve at y)."""
    o = grasp_at(p, g)
    a_req = _aux(p)[3]
    vx, vy, vz = _velocity(y, p, aux, g)
    return friction.switch_functions(
        _mode_of(mode, g), vx, vy, vz, aux[a_req + 2 * g], aux[a_req + 2 * g + 1],
        p[o + G_MUS], p[o + G_EPS], p[o + G_XYZ] > 0.5, _extra(p, aux)[0][2 * g],
        aux[3 * g], aux[3 * g + 1], aux[3 * g + 2])


@njit(**JIT)
def switches(mode, y, p, aux, tau, ns, nd, v0x, v0y, v0z):
    """The smallest of every grasp's switch functions (twice: the interface's pair)."""
    a_q, a_tmp, _, _, _ = _aux(p)
    q = aux[a_q:a_tmp]
    _applied(y, p, aux, tau, q)
    _friction(y, p, aux, mode, tau, q)
    low = math.inf
    for g in range(int(p[NG])):
        g1, g2 = _grasp_switches(mode, y, p, aux, tau, g)
        low = min(low, g1, g2)
    return low, low


@njit(**JIT)
def switches_with(mode, y, p, aux, tau, ns, nd, fry, frz, n, v0x, v0y, v0z):
    return switches(mode, y, p, aux, tau, ns, nd, v0x, v0y, v0z)


@njit(**JIT)
def _stop(y, p, aux, entering, mode):
    """The joint impulse that stops the tangential contact velocity of the grasps ``entering``
    (a bit mask) and of those stuck in ``mode`` (Assembly.stick_reset); returns the mode with
    all of them stuck."""
    ng, half, n_dof, nj = int(p[NG]), 6 * int(p[NB]), int(p[ND]), int(p[NJ])
    rows = aux[_aux(p)[4]:]
    vel = aux[_aux(p)[1]:]  # the acceleration scratch holds v here
    n_rows = 0
    new = 0
    for g in range(ng):
        m = _mode_of(mode, g)
        if (entering >> g) & 1 or m == STICK:
            rows[n_rows] = g
            n_rows += 1
        else:
            new += m * 3**g
    for c in range(n_dof):
        vel[c] = y[velocity_index(c, half, nj)]
    out = _scratch(p, aux)[0]
    turn_rows(y, p, _turned(p, aux))
    _solve_rows(y, p, aux, rows, n_rows, vel, False, out)
    for i in range(n_rows):  # v += M^-1 J_t^T impulse
        t = tangent_rows(p, _turned(p, aux), int(rows[i]))
        for c in range(n_dof):
            y[velocity_index(c, half, nj)] += (t[2 * n_dof + c] * out[2 * i]
                                               + t[3 * n_dof + c] * out[2 * i + 1])
    return new


@njit(**JIT)
def _enter(y, p, aux, tau, entering, mode):
    """The mode after the grasps ``entering`` (bit mask) reach the band: reset jointly with the
    stuck ones, then each entering grasp's band mode by its F_req with them all stuck."""
    stuck = _stop(y, p, aux, entering, mode)  # every grasp not entering nor stuck keeps its mode
    a_q, a_tmp, _, a_req, _ = _aux(p)
    q = aux[a_q:a_tmp]
    _applied(y, p, aux, tau, q)
    _friction(y, p, aux, stuck, tau, q)
    new = stuck
    normal = _extra(p, aux)[0]
    for g in range(int(p[NG])):
        if (entering >> g) & 1:
            o = grasp_at(p, g)
            vx = _velocity(y, p, aux, g)[0]
            m = friction.band_mode(vx, aux[a_req + 2 * g], aux[a_req + 2 * g + 1],
                                   p[o + G_MUS], p[o + G_EPS], p[o + G_XYZ] > 0.5,
                                   normal[2 * g])
            new += m * 3**g
    return new


@njit(**JIT)
def initial_mode(y, p, aux, tau, ns, nd):
    """Slip outside the band, else the band's mode after the joint reset (y reset in place)."""
    entering = 0
    mode = 0
    turn_rows(y, p, _turned(p, aux))
    for g in range(int(p[NG])):
        o = grasp_at(p, g)
        vx, vy, vz = _velocity(y, p, aux, g)
        if friction.outside_band(vx, vy, vz, p[o + G_EPS], p[o + G_XYZ] > 0.5):
            mode += SLIP * 3**g
        else:
            entering |= 1 << g
    return _enter(y, p, aux, tau, entering, mode) if entering else mode


@njit(**JIT)
def enter_band(y, p, aux, tau, ns, nd):
    """Every grasp inside the band enters it (the interface's member; the kernel uses
    :func:`next_mode`)."""
    return initial_mode(y, p, aux, tau, ns, nd)


@njit(**JIT)
def _decide(mode, y, p, aux, tau, mask, within):
    """(the mode, whether a grasp switched): each grasp whose switch function is within
    ``within`` of zero (its g2 taken as -1 where ``mask`` has its bit) changes as
    friction.next_mode says, those entering the band together with the stuck ones (y reset
    in place); the others keep their mode. F_req and N in aux from the last solve at y."""
    new = 0
    entering = 0
    switched = False
    for g in range(int(p[NG])):
        m = _mode_of(mode, g)
        s1, s2 = _grasp_switches(mode, y, p, aux, tau, g)
        if (mask >> g) & 1:
            s2 = -1.0
        if min(s1, s2) <= within:
            switched = True
            m, reset = friction.next_mode(m, s1, s2)
            if reset:
                entering |= 1 << g
                m = STICK  # _enter decides
        new += m * 3**g
    return (_enter(y, p, aux, tau, entering, new) if entering else new), switched


@njit(**JIT)
def next_mode(mode, y, p, aux, tau, ns, nd, g1, g2):
    """The mode after a located switch (Assembly.next_modes): each grasp whose switch function
    is within SIMULTANEOUS of zero changes as friction.next_mode says, those entering the band
    together (y reset in place)."""
    a_q, a_tmp, _, _, _ = _aux(p)
    q = aux[a_q:a_tmp]
    _applied(y, p, aux, tau, q)
    _friction(y, p, aux, mode, tau, q)
    return _decide(mode, y, p, aux, tau, 0, SIMULTANEOUS)[0]


@njit(**JIT)
def fixed_crossed(tmp, p, aux, mode, tau, v0x, v0y, v0z, mask):
    """The fixed-step scheme's reversal test, grasp by grasp: ``mask`` with bit g set for each
    grasp g in SLIP whose contact velocity (y, z) at the stage state ``tmp`` points against
    its own v0 (in aux from :func:`velocity` at the substep's start)."""
    turn_rows(tmp, p, _turned(p, aux))
    for g in range(int(p[NG])):
        if _mode_of(mode, g) == SLIP:
            _, vy, vz = _velocity(tmp, p, aux, g)
            if vy * aux[3 * g + 1] + vz * aux[3 * g + 2] <= 0.0:
                mask |= 1 << g
    return mask


@njit(**JIT)
def fixed_decide(mode, y, p, aux, tau, fry, frz, n, v0x, v0y, v0z, mask):
    """The fixed-step scheme's switch at a substep's end (berthcli.integrate.fixed): every
    grasp's (g1, g2) at y, g2 = -1 for the grasps in ``mask``; each with min(g1, g2) <= 0
    changes (:func:`_decide`). F_req and N are those rhs left in aux at y (the substep's last
    evaluation), as ``switches_with`` takes them."""
    turn_rows(y, p, _turned(p, aux))
    return _decide(mode, y, p, aux, tau, mask, 0.0)


@njit(**JIT)
def no_clamps(p):
    return 0.0, 0.0, 0.0, 0.0


@njit(**JIT)
def prepare(p, y0, aux):
    for i in range(aux.shape[0]):
        aux[i] = 0.0


@njit(**JIT)
def probes(mode):
    return False  # the steps end on every grasp's breakpoints


def bundle(n_bodies: int, n_grasps: int, n_jawed: int = 0) -> Compiled:
    """The compiled interface of every composition of ``n_bodies`` bodies and ``n_grasps``
    grasps, ``n_jawed`` of them free-running (one driver is compiled per size)."""
    return _bundle(n_bodies, n_grasps, n_jawed)


@cache
def _bundle(n_bodies: int, n_grasps: int, n_jawed: int) -> Compiled:
    n = 12 * n_bodies + 7 * n_jawed
    jawed = f", {n_jawed} free-running" if n_jawed else ""
    return Compiled(
        name=f"assembly_{n_bodies}b{n_grasps}g{n_jawed}j" if n_jawed else
        f"assembly_{n_bodies}b{n_grasps}g", title="the assembled model",
        summary=f"{n_bodies} bodies, {n_grasps} grasps{jawed}, modes per grasp",
        n_state=n, n_out=n, n_aux=ap.aux_size(n_bodies, n_grasps, n_jawed),
        linear_stick=False, free_running=n_jawed == n_grasps > 0, prepare=prepare,
        clamp_law=no_clamps, start=copy_state, tolerances=tolerances, rhs=rhs,
        velocity=velocity, switches=switches, switches_with=switches_with,
        initial_mode=initial_mode, enter_band=enter_band,
        plan_step=table_plan_step, forcing=table_forcing, stage_forcing=table_stage_forcing,
        end_forcing=table_end_forcing, probes=probes, stick_safe=never_safe,
        store=store_state, finish=no_closed_form,
        stiffest_rate=ap.stiffest_rate, friction_step_rate=ap.friction_step_rate,
        channels=_no_channels, clamps=_no_channels, next_mode=next_mode,
        fixed_switch=(fixed_crossed, fixed_decide),
    )


def _no_channels(*args):
    raise NotImplementedError("the assembled model's channels are its layout's (api)")
