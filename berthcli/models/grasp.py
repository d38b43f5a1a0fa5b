"""The grasp of the free-running clamps: the pads' couple on the bar within their friction cone,
the slip the cone lets through, and the jaws' share of the grasp's rotation.

Two pads a width w apart, each pressed by about N/2, carry a couple G on the bar: about the
clamp normal x by their torsional friction (mu_t N/2 each at most), about y and z by equal and
opposite tangential forces G/w (mu N/2 each at most). One elliptic cone per pad, as MuJoCo's
``condim = 4`` with ``cone = "elliptic"``, (f_t / mu)^2 + (tau / mu_t)^2 <= N_j^2, bounds the three
components jointly: |G / cap| <= 1 with cap = (mu_t N, mu N w / 2, mu N w / 2). The grasp is a
Jenkins element per axis: its spring-damper (K_g, C_g) in series with a slider. The spring
acts on the elastic twist theta - sigma (sigma: what has slipped, a state); the couple is the
spring-damper's G_lin kept inside the cone, G = G_lin tanh(g) / g with g = |G_lin / cap| (the
spring-damper while g is small, the cone's edge beyond); the slider moves so that the damper
makes up the difference, sigma' = (G - G_lin) / C_g. A slip therefore leaves the twist where it
went. docs/models.md, "Grasp".
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from berthcli.models import JIT
from berthcli.models import extended as ext
from berthcli.models.jaws_layout import (
    CONE,
    FRIC,
    JAW,
    LOCK,
    SD,
    SIGMA,
    TORSION,
    TURN,
    WIDTH,
    S,
)

# Small functions of the right-hand side's inner loop, inlined into their callers (numba's IR):
# called across modules they cost the stand-in's right-hand side 35 % (benchmarks/README.md)
INLINE = {"inline": "always", **JIT}


@njit(**INLINE)
def within_cone(gx, gy, gz, cap_x, cap_yz):
    """The couple (gx, gy, gz) inside the pads' cone of caps (cap_x, cap_yz, cap_yz):
    G tanh(g) / g, g = |G / cap|; about y and z unlimited when ``cap_yz`` is 0 (point jaws,
    no width to carry a couple on)."""
    g2 = (gx / cap_x) ** 2
    if cap_yz > 0.0:
        g2 += (gy / cap_yz) ** 2 + (gz / cap_yz) ** 2
    g = math.sqrt(g2)
    f = math.tanh(g) / g if g > 1e-8 else 1.0
    if cap_yz > 0.0:
        return gx * f, gy * f, gz * f
    return gx * f, gy, gz


@njit(**INLINE)
def slip_rate(carried, linear, damping):
    """The slider's rate sigma' = (G - G_lin) / C_g on one axis: what the cone does not carry
    moves the slider; an axis without damping keeps no memory (0)."""
    return (carried - linear) / damping if damping > 0.0 else 0.0


@njit(**INLINE)
def open_slip_rates(y, p):
    """The slider's rates of a grasp whose jaws are still open (before its capture): it slips
    freely, sigma' the twist's own rate (w3 - w2 and the jaws' turn, :func:`grasp_turn`), so
    that the couple from the capture on acts on the twist since the capture, as the pads close
    on the bar where it is then. Zero without a cone (no slider)."""
    if not has_cone(p):
        return 0.0, 0.0, 0.0
    wy, wz = grasp_turn(y, p, SD)
    return (y[ext.W3] - y[ext.W2], y[ext.W3 + 1] - y[ext.W2 + 1] + wy,
            y[ext.W3 + 2] - y[ext.W2 + 2] + wz)


@njit(**INLINE)
def pad_lever(p, jj, s):
    """Jaw jj's friction levers (y, z) turned by its closing s, u(s) = u + u' s: the hinge
    moment of unit pad friction forces per unit s, and the contact point's tangential motion
    relative to the gripper per unit s' (:attr:`berthcli.models.gripper.Jaw.turn`)."""
    j = JAW[jj]
    return p[j + FRIC] + p[j + TURN] * s, p[j + FRIC + 1] + p[j + TURN + 1] * s


@njit(**INLINE)
def pad_shift(p, jj, s):
    """How far jaw jj's contact point has moved along y, z relative to the gripper at the
    closing s: the integral of :func:`pad_lever`, u s + u' s^2 / 2."""
    j = JAW[jj]
    return (s * (p[j + FRIC] + 0.5 * p[j + TURN] * s),
            s * (p[j + FRIC + 1] + 0.5 * p[j + TURN + 1] * s))


@njit(**INLINE)
def lever_bias(p, rate_sx, rate_dx):
    """The contact point's acceleration (y, z) from the levers' turn at the jaws' rates s',
    sum_j u'_j s_j'^2 / 2: what holds a stuck contact point still while the jaws swing."""
    sx, dx = JAW[0], JAW[1]
    a, b = rate_sx * rate_sx, rate_dx * rate_dx
    return (0.5 * p[sx + TURN] * a + 0.5 * p[dx + TURN] * b,
            0.5 * p[sx + TURN + 1] * a + 0.5 * p[dx + TURN + 1] * b)


@njit(**INLINE)
def has_cone(p):
    """Whether the grasp's couple is in the pads' cone, with its slip sigma as states."""
    return p[TORSION] > 0.0 and p[CONE] > 0.5


@njit(**INLINE)
def grasp_turn(y, p, base):
    """The grasp's relative rotation (y, z) from the jaws alone: the pads' contact points moved
    (:func:`pad_shift`) differ across the bar's width w, (-(dz_dx - dz_sx), dy_dx - dy_sx) / w;
    ``base`` S for the rotation, SD for its rate (u(s) s'); zero without a width."""
    if p[WIDTH] <= 0.0:
        return 0.0, 0.0
    if base == S:
        ys, zs = pad_shift(p, 0, y[S])
        yd, zd = pad_shift(p, 1, y[S + 1])
    else:
        us, vs = pad_lever(p, 0, y[S])
        ud, vd = pad_lever(p, 1, y[S + 1])
        ys, zs, yd, zd = us * y[SD], vs * y[SD], ud * y[SD + 1], vd * y[SD + 1]
    return -(zd - zs) / p[WIDTH], (yd - ys) / p[WIDTH]


@njit(**INLINE)
def grasp_couple(y, p, n_total):
    """The grasp's rotational spring-damper (:func:`extended.grasp_torque`) on the relative
    rotation of end-effector and target, the jaws' share of it (:func:`grasp_turn`) included,
    and with ``TORSION`` = mu_t > 0 less the slip sigma, then the couple the pads carry of it:
    within their friction cone (:func:`within_cone`, caps mu_t N and mu_d N w / 2; N the
    clamps' total normal force), or with ``CONE`` = 0 the torsion alone limited, mu_t N
    tanh(G_x / mu_t N), without memory. Returns (G_x, G_y, G_z, G_lin,x, G_lin,y, G_lin,z)."""
    ty, tz = grasp_turn(y, p, S)
    wy, wz = grasp_turn(y, p, SD)
    gx, gy, gz = ext.grasp_torque(y, p)
    gy -= p[ext.KG + 1] * ty + p[ext.CG + 1] * wy
    gz -= p[ext.KG + 2] * tz + p[ext.CG + 2] * wz
    if p[TORSION] <= 0.0:
        return gx, gy, gz, gx, gy, gz
    if p[CONE] < 0.5:
        cap = p[TORSION] * n_total
        return cap * np.tanh(gx / cap), gy, gz, gx, gy, gz
    gx += p[ext.KG] * y[SIGMA]
    gy += p[ext.KG + 1] * y[SIGMA + 1]
    gz += p[ext.KG + 2] * y[SIGMA + 2]
    cx, cy, cz = within_cone(gx, gy, gz, p[TORSION] * n_total,
                             p[ext.MUD] * n_total * p[WIDTH] / 2.0)
    return cx, cy, cz, gx, gy, gz


@njit(**INLINE)
def grasp_torque(y, p, n_total):
    """The couple the pads carry on the end-effector (:func:`grasp_couple`)."""
    return grasp_couple(y, p, n_total)[:3]


@njit(**INLINE)
def slip_rates(y, p, n_total, dy):
    """dy[SIGMA:SIGMA + 3], the grasp's slip (:func:`slip_rate`; 0 without a cone)."""
    if not has_cone(p) or p[LOCK] > 0.5:
        dy[SIGMA] = dy[SIGMA + 1] = dy[SIGMA + 2] = 0.0
        return
    g = grasp_couple(y, p, n_total)
    for a in range(3):
        dy[SIGMA + a] = slip_rate(g[a], g[3 + a], p[ext.CG + a])


@njit(**INLINE)
def grasp_jaw_forces(y, p, gy, gz):
    """The generalised forces on (s_sx, s_dx) of the grasp's couple (gy, gz): the couple's
    virtual work over the jaws' share of the grasp's rotation (levers at the jaws' turn)."""
    if p[WIDTH] <= 0.0:
        return 0.0, 0.0
    us, vs = pad_lever(p, 0, y[S])
    ud, vd = pad_lever(p, 1, y[S + 1])
    return (gy * vs - gz * us) / p[WIDTH], (-gy * vd + gz * ud) / p[WIDTH]
