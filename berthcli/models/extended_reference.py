"""The extended LPM in plain numpy with named vectors: a statement, to read beside
docs/models.md, of what the compiled :mod:`berthcli.models.extended` computes.

The paper's eq. (7) treats the end-effector and the target as points whose clamp normal forces
cancel. The extended model adds what the multibody traces show and the paper leaves out (its
Section 3.6 neglects rotations): the net clamp force X_n, the end-effector's and the target's
small rotations, the arm acting at one point of the end-effector with translational and
rotational spring-dampers, and friction at the contact point. With zero offsets and X_n off
it is eq. (7) (:mod:`berthcli.models.paper_reference`);
``tests/unit/test_reference_models.py`` holds the compiled model equal to this one, and this
one to the paper's in that limit.

Symbols, SI units, world axes at t0 (x the clamp normal, y and z tangential); small rotations,
so every offset keeps its t0 direction (the equations are linearised about the t0 pose):

- bodies 1 chaser, 2 target, 3 end-effector: masses m_i (kg), diagonal inertias I_i
  (kg m^2, about each body's centre of mass);
- q_i, th_i: displacement (m) and small rotation (rad) of body i; u_i, w_i their rates;
- b1: chaser COM -> the arm's action point; a3: end-effector COM -> the same point (the two
  coincide at t0); r3: end-effector COM -> contact point; r2: target COM -> contact point (m);
- K_t, C_t (N/m, N s/m) and K_r, C_r (N m/rad, N m s/rad): the arm's diagonal translational
  and rotational spring-dampers at its action point;
- N = F_p,sx + F_p,dx and X_n = F_p,sx - F_p,dx (N), from eq. (2).

The 36-state of :mod:`berthcli.models.extended`::

    y = [q1, q2, q3, th1, th2, th3, u1, u2, u3, w1, w2, w3]        (x y z each)

Friction modes, switch functions and the band logic are the paper's
(:mod:`berthcli.models.paper_reference`), applied to the contact points' relative velocity.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from berthcli.models.paper_reference import (
    Y,
    Z,
    band_mode,
    friction_force,
    slip_speed,
    switch_functions,
    switch_outcome,
)
from berthcli.models.params import SLIP, STICK

E_X = np.array([1.0, 0.0, 0.0])


@dataclass(frozen=True)
class ExtendedParams:
    """The extended model's parameters under their names (3-vectors are x, y, z)."""

    m1: float
    m2: float
    m3: float
    I1: np.ndarray  # kg m^2, diagonal
    I2: np.ndarray
    I3: np.ndarray
    b1: np.ndarray  # m, chaser COM -> arm action point
    a3: np.ndarray  # m, end-effector COM -> arm action point
    r3: np.ndarray  # m, end-effector COM -> contact point
    r2: np.ndarray  # m, target COM -> contact point
    K_t: np.ndarray  # N/m
    C_t: np.ndarray  # N s/m
    K_r: np.ndarray  # N m/rad
    C_r: np.ndarray  # N m s/rad
    k_sx: float
    c_sx: float
    k_dx: float
    c_dx: float
    mu_s: float
    mu_d: float
    eps_v: float
    slip_axes: str  # "yz" | "xyz"
    net_normal: bool  # apply X_n

    @staticmethod
    def from_vector(p: np.ndarray) -> ExtendedParams:
        """Read the compiled model's parameter vector (the layout of
        :mod:`berthcli.models.extended`, made by its :func:`extended_vector`)."""
        from berthcli.models import extended as layout  # the layout is defined there, once

        p = np.asarray(p, dtype=np.float64)

        def vec(i: int) -> np.ndarray:
            return p[i : i + 3].copy()

        return ExtendedParams(
            m1=p[layout.M1], m2=p[layout.M2], m3=p[layout.M3],
            I1=vec(layout.I1), I2=vec(layout.I2), I3=vec(layout.I3),
            b1=vec(layout.B1), a3=vec(layout.A3), r3=vec(layout.R3), r2=vec(layout.R2),
            K_t=vec(layout.KT), C_t=vec(layout.CT), K_r=vec(layout.KR), C_r=vec(layout.CR),
            k_sx=p[layout.KSX], c_sx=p[layout.CSX], k_dx=p[layout.KDX], c_dx=p[layout.CDX],
            mu_s=p[layout.MUS], mu_d=p[layout.MUD], eps_v=p[layout.EPSV],
            slip_axes="xyz" if p[layout.XYZ] > 0.5 else "yz", net_normal=p[layout.NETX] > 0.5,
        )  # fmt: skip


class State(NamedTuple):
    q1: np.ndarray
    q2: np.ndarray
    q3: np.ndarray
    th1: np.ndarray
    th2: np.ndarray
    th3: np.ndarray
    u1: np.ndarray
    u2: np.ndarray
    u3: np.ndarray
    w1: np.ndarray
    w2: np.ndarray
    w3: np.ndarray


def unpack(y: np.ndarray) -> State:
    y = np.asarray(y, dtype=np.float64)
    return State(*(y[3 * i : 3 * i + 3].copy() for i in range(12)))


def pack(s: State) -> np.ndarray:
    return np.concatenate(s)


def skew(r: np.ndarray) -> np.ndarray:
    """[r]x, the matrix of r x (.)."""
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


# --------------------------------------------------------------------------------------------
# Forces
# --------------------------------------------------------------------------------------------
def arm_loads(s: State, params: ExtendedParams) -> tuple[np.ndarray, np.ndarray]:
    """The arm's force F_w and moment tau_r on the end-effector at the action point (N, N m);
    the chaser receives -F_w at b1 and -tau_r.

    F_w = -K_t dp - C_t dv with dp = (q3 + th3 x a3) - (q1 + th1 x b1) and dv its rate
    (u3 + w3 x a3) - (u1 + w1 x b1): eq. (1) at the action point.
    tau_r = -K_r (th3 - th1) - C_r (w3 - w1).
    """
    dp = (s.q3 + np.cross(s.th3, params.a3)) - (s.q1 + np.cross(s.th1, params.b1))
    dv = (s.u3 + np.cross(s.w3, params.a3)) - (s.u1 + np.cross(s.w1, params.b1))
    F_w = -params.K_t * dp - params.C_t * dv
    tau_r = -params.K_r * (s.th3 - s.th1) - params.C_r * (s.w3 - s.w1)
    return F_w, tau_r


def net_normal_force(params: ExtendedParams, n_diff: float) -> float:
    """X_n = F_p,sx - F_p,dx (N), when the model applies it (else 0): on the target along +x
    at the contact point, on the end-effector along -x there."""
    return n_diff if params.net_normal else 0.0


def contact_velocity(y: np.ndarray, params: ExtendedParams) -> np.ndarray:
    """v_c = (u3 + w3 x r3) - (u2 + w2 x r2): the velocity of the end-effector's contact point
    relative to the target's (m/s), eq. (5) at the contact point.

    Summed left to right as the compiled model does: inside the stick band v_c is a small
    difference of velocities up to 1e3 times larger, and another order of the same sum rounds
    differently, which the direction of slip friction, v_t / |v_t|, would show.
    """
    s = unpack(y)
    return s.u3 + np.cross(s.w3, params.r3) - s.u2 - np.cross(s.w2, params.r2)


def compliance(params: ExtendedParams) -> np.ndarray:
    """W (3 x 3, 1/kg): the contact points' relative acceleration per unit force pair (f on the
    end-effector at r3, -f on the target at r2),

        W = (1/m3 + 1/m2) E - [r3]x I3^-1 [r3]x - [r2]x I2^-1 [r2]x.

    Its tangential (y, z) block W_t gives the stick force and the stick reset.
    """
    W = (1.0 / params.m3 + 1.0 / params.m2) * np.eye(3)
    for r, inertia in ((params.r3, params.I3), (params.r2, params.I2)):
        W -= skew(r) @ np.diag(1.0 / inertia) @ skew(r)
    return W


def tangential_compliance(params: ExtendedParams) -> np.ndarray:
    """W_t, the (y, z) block of :func:`compliance`."""
    return compliance(params)[1:, 1:]


# --------------------------------------------------------------------------------------------
# Equations of motion
# --------------------------------------------------------------------------------------------
class Accelerations(NamedTuple):
    """Body accelerations (m/s^2, rad/s^2) and the stick force F_req (N, y and z)."""

    a1: np.ndarray
    a2: np.ndarray
    a3: np.ndarray
    alpha1: np.ndarray
    alpha2: np.ndarray
    alpha3: np.ndarray
    F_req: np.ndarray


def accelerations(y: np.ndarray, params: ExtendedParams, mode: int, n_total: float,
                  n_diff: float) -> Accelerations:
    """Newton-Euler for the three bodies in ``mode``, total normal force N = ``n_total`` and
    clamp force difference ``n_diff`` = F_p,sx - F_p,dx::

        m1 a1 = -F_w                    I1 alpha1 = -(b1 x F_w) - tau_r
        m3 a3 = F_w - X_n e_x + F_f     I3 alpha3 = a3 x F_w + tau_r + r3 x (-X_n e_x + F_f)
        m2 a2 = X_n e_x - F_f           I2 alpha2 = r2 x (X_n e_x - F_f)

    with F_f = (0, F_f,y, F_f,z) the friction on the end-effector at the contact point
    (:func:`berthcli.models.paper_reference.friction_force` of the contact velocity, eq. 3-6).
    The stick force F_req = -W_t^-1 a_c,t, where a_c,t is the (y, z) relative acceleration of
    the contact points without friction, (a3 + alpha3 x r3) - (a2 + alpha2 x r2): the friction
    that keeps them together.
    """
    s = unpack(y)
    p = params
    F_w, tau_r = arm_loads(s, p)
    X = net_normal_force(p, n_diff) * E_X  # on the target; -X on the end-effector
    # without friction
    a1 = -F_w / p.m1
    alpha1 = (-np.cross(p.b1, F_w) - tau_r) / p.I1
    a3_free = (F_w - X) / p.m3
    alpha3_free = (np.cross(p.a3, F_w) + tau_r + np.cross(p.r3, -X)) / p.I3
    a2_free = X / p.m2
    alpha2_free = np.cross(p.r2, X) / p.I2
    a_c = (a3_free + np.cross(alpha3_free, p.r3)) - (a2_free + np.cross(alpha2_free, p.r2))
    F_req = -np.linalg.solve(tangential_compliance(p), a_c[[Y, Z]])
    F_f = friction_force(mode, contact_velocity(y, p), F_req, n_total, p.mu_d, p.slip_axes)
    f = np.array([0.0, F_f[0], F_f[1]])  # on the end-effector at r3; -f on the target at r2
    return Accelerations(
        a1=a1,
        a2=a2_free - f / p.m2,
        a3=a3_free + f / p.m3,
        alpha1=alpha1,
        alpha2=alpha2_free + np.cross(p.r2, -f) / p.I2,
        alpha3=alpha3_free + np.cross(p.r3, f) / p.I3,
        F_req=F_req,
    )


def rhs(y: np.ndarray, params: ExtendedParams, mode: int, n_total: float,
        n_diff: float) -> np.ndarray:
    """dy/dt of the 36-state: (u1, u2, u3, w1, w2, w3, a1, a2, a3, alpha1, alpha2, alpha3)."""
    s = unpack(y)
    acc = accelerations(y, params, mode, n_total, n_diff)
    return np.concatenate([s.u1, s.u2, s.u3, s.w1, s.w2, s.w3, acc.a1, acc.a2, acc.a3,
                           acc.alpha1, acc.alpha2, acc.alpha3])


def stick_force(y: np.ndarray, params: ExtendedParams, n_diff: float) -> np.ndarray:
    """F_req (y, z) at the state ``y`` (it does not depend on the mode or on N)."""
    return accelerations(y, params, STICK, 0.0, n_diff).F_req


def switch_values(mode: int, y: np.ndarray, params: ExtendedParams, n_total: float,
                  n_diff: float, v0: np.ndarray) -> tuple[float, float]:
    """The paper's switch functions of ``mode`` on the contact velocity; ``v0`` is
    :func:`contact_velocity` at the start of the step."""
    return switch_functions(mode, contact_velocity(y, params), stick_force(y, params, n_diff),
                            n_total, params.mu_s, params.eps_v, params.slip_axes, v0)


def stick_reset(y: np.ndarray, params: ExtendedParams) -> np.ndarray:
    """The state after the stick reset: the impulse J = -W_t^-1 v_c,t on the end-effector at
    r3 and -J on the target at r2, translation and rotation, which sets the contact points'
    tangential relative velocity to zero and conserves linear and angular momentum."""
    s = unpack(y)
    p = params
    J_t = -np.linalg.solve(tangential_compliance(p), contact_velocity(y, p)[[Y, Z]])
    J = np.array([0.0, J_t[0], J_t[1]])
    s = s._replace(u3=s.u3 + J / p.m3, u2=s.u2 - J / p.m2,
                   w3=s.w3 + np.cross(p.r3, J) / p.I3, w2=s.w2 + np.cross(p.r2, -J) / p.I2)
    return pack(s)


def enter_band(y: np.ndarray, params: ExtendedParams, n_total: float,
               n_diff: float) -> tuple[int, np.ndarray]:
    """Stick reset, then the mode in the band: (mode, new state)."""
    y = stick_reset(y, params)
    return band_mode(contact_velocity(y, params), stick_force(y, params, n_diff), n_total,
                     params.mu_s, params.eps_v, params.slip_axes), y


def next_mode(mode: int, y: np.ndarray, params: ExtendedParams, n_total: float, n_diff: float,
              v0: np.ndarray) -> tuple[int, np.ndarray]:
    """(mode, state) after a switch of ``mode`` at ``y``."""
    new = switch_outcome(mode, *switch_values(mode, y, params, n_total, n_diff, v0))
    if new is None:
        return enter_band(y, params, n_total, n_diff)
    return new, np.array(y, dtype=float)


def initial_mode(y: np.ndarray, params: ExtendedParams, n_total: float,
                 n_diff: float) -> tuple[int, np.ndarray]:
    """(mode, state) at the start of a run: SLIP outside the band, else the band entry."""
    if slip_speed(contact_velocity(y, params), params.slip_axes) > params.eps_v:
        return SLIP, np.array(y, dtype=float)
    return enter_band(y, params, n_total, n_diff)
