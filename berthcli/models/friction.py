"""Karnopp stick-slip friction at the clamps, eq. (3)-(6), as modes and switches (docs/models.md).

Shared by the paper's LPM and the extended LPM: a model supplies the ee-target relative velocity
at the contact (vx, vy, vz; y and z tangential, x the clamp normal) and F_req = (fry, frz), the
tangential clamp force on the end-effector that would keep the contact stuck; everything below
is scalar arithmetic.

Modes, each with a smooth right-hand side:

- ``STICK``: relative tangential velocity exactly zero; the clamps carry F_req, eq. (3) bounds it
  by mu_s N (N = F_p,sx + F_p,dx).
- ``SLIP``: s > eps_v; kinetic friction -mu_d N v_t / s, eq. (4) (s over the slip axes, eq. 6).
- ``BREAKAWAY``: leaving stick, s <= eps_v and |F_req| > mu_s N; the clamps slip along F_req with
  magnitude mu_d N until s reaches eps_v.

Switches (a switch is due where one of a mode's two functions falls to zero):

- STICK: |F_req| reaches mu_s N -> BREAKAWAY; (slip_axes "xyz") |v_x| leaves the band -> SLIP.
- BREAKAWAY: s reaches eps_v -> SLIP; |F_req| falls back below mu_s N -> stick reset.
- SLIP: s falls to eps_v, or the slip velocity reverses within a step -> stick reset.

The stick reset (an internal impulse that sets the relative tangential velocity to zero,
conserving momentum) is the model's; after it :func:`band_mode` picks the mode.
"""

from __future__ import annotations

import math

from numba import njit

from berthcli.models import JIT
from berthcli.models.params import BREAKAWAY, SLIP, STICK


@njit(**JIT)
def friction_force(mode, vx, vy, vz, fry, frz, mu_d, n_total, xyz):
    """Total clamp friction (y, z) on the end-effector in ``mode``, eq. (3)-(6)."""
    if mode == STICK:
        return fry, frz
    if mode == BREAKAWAY:
        mag = math.sqrt(fry * fry + frz * frz)
        if mag == 0.0:
            return 0.0, 0.0
        scale = mu_d * n_total / mag
        return scale * fry, scale * frz
    s2 = vy * vy + vz * vz
    if xyz:
        s2 += vx * vx
    if s2 == 0.0:
        return 0.0, 0.0
    scale = -mu_d * n_total / math.sqrt(s2)
    return scale * vy, scale * vz


@njit(**JIT)
def outside_band(vx, vy, vz, eps_v, xyz):
    """s > eps_v, with s over the slip axes (eq. 6 as printed includes x)."""
    s2 = vy * vy + vz * vz
    if xyz:
        s2 += vx * vx
    return s2 > eps_v * eps_v


@njit(**JIT)
def switch_functions(mode, vx, vy, vz, fry, frz, mu_s, eps_v, xyz, n_total, v0x, v0y, v0z):
    """The two switch functions of ``mode``, dimensionless; (v0x, v0y, v0z) is the relative
    velocity at the start of the step, for the reversal test of slip.

    The reversal test is taken over the slip axes, as the slip speed s is: with ``xyz`` and a
    normal relative velocity outside the band, the tangential velocity passing through zero is
    no discontinuity (the friction -mu_d N v_t / s is smooth there), so only a reversal of the
    whole slip velocity, which passes s through the band, counts.
    """
    eps2 = eps_v * eps_v
    cap = mu_s * n_total
    margin = cap * cap - (fry * fry + frz * frz)  # (mu_s N)^2 - |F_req|^2
    s2 = vy * vy + vz * vz
    if xyz:
        s2 += vx * vx
    if mode == STICK:
        g2 = (eps2 - vx * vx) / eps2 if xyz else 1.0
        return margin / (1.0 + abs(margin)), g2
    if mode == BREAKAWAY:
        return (eps2 - s2) / eps2, -margin / (1.0 + abs(margin))
    dot = vy * v0y + vz * v0z
    ref2 = v0y * v0y + v0z * v0z
    if xyz:
        dot += vx * v0x
        ref2 += v0x * v0x
    return (s2 - eps2) / eps2, dot / (ref2 + eps2)


@njit(**JIT)
def next_mode(mode, g1, g2):
    """(new mode, reset) after a switch of ``mode``, decided by the function that fell to zero.

    ``reset`` asks the caller for the stick reset, then :func:`band_mode` (new mode is -1).
    """
    if mode == STICK:
        return (BREAKAWAY if g1 <= g2 else SLIP), False
    if mode == BREAKAWAY and g1 <= g2:
        return SLIP, False
    return -1, True


@njit(**JIT)
def band_mode(vx, fry, frz, mu_s, eps_v, xyz, n_total):
    """Mode once the tangential relative velocity has been reset to zero in the band."""
    if xyz and vx * vx > eps_v * eps_v:
        return SLIP
    cap = mu_s * n_total
    if cap * cap - (fry * fry + frz * frz) > 0.0:
        return STICK
    return BREAKAWAY
