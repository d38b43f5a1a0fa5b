"""The paper's LPM, eq. (1)-(7), in plain numpy with the paper's symbols: a statement to read
beside Ferrauto et al., IAC 2025, Section 3, of what the compiled model computes.

Nothing here is fast and no solver uses it. The compiled model (:mod:`berthcli.models.paper` and
the friction law of :mod:`berthcli.models.friction`) is held equal to these functions by
``tests/unit/test_reference_models.py``; the equations, symbols and switch logic are explained in
``docs/models.md``.

Symbols, SI units. Bodies as in eq. (7) and Section 4.1: 1 the chaser (m1), 2 the target (m2),
3 the arm with its end-effector lumped (m3). Axes: x the clamp normal (the jaws squeeze along
x), y and z tangential to the contact. q_i is the displacement of body i from its position at
first contact t0 (m), u_i = dq_i/dt (m/s); each is a 3-vector (x, y, z).

The 18-state of :mod:`berthcli.models.paper`::

    y = [q1, q2, q3, u1, u2, u3]        (x y z each)

Friction is piecewise smooth: a *mode* (``STICK``, ``SLIP``, ``BREAKAWAY``) selects its smooth
law, and the solvers switch mode where a switch function falls to zero (docs/models.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from berthcli.models import params as layout
from berthcli.models.params import BREAKAWAY, SLIP, STICK

Y, Z = 1, 2  # the tangential axes


@dataclass(frozen=True)
class PaperParams:
    """The parameters of eq. (1)-(7) under the paper's names."""

    m1: float  # kg, chaser
    m2: float  # kg, target
    m3: float  # kg, arm + end-effector
    k_R: np.ndarray  # N/m, (k_RX, k_RY, k_RZ), eq. (1), Tables 4 and 6
    c_R: np.ndarray  # N s/m, (c_RX, c_RY, c_RZ)
    k_sx: float  # N/m, left clamp, eq. (2), Table 5
    c_sx: float  # N s/m
    k_dx: float  # N/m, right clamp
    c_dx: float  # N s/m
    mu_s: float  # static friction coefficient, eq. (3)
    mu_d: float  # dynamic friction coefficient, eq. (4)
    eps_v: float  # m/s, the slip-velocity threshold of Section 3.4
    slip_axes: str  # "yz" (tangential plane) or "xyz" (eq. (6) as printed)

    @staticmethod
    def from_vector(p: np.ndarray) -> PaperParams:
        """Read the compiled model's parameter vector (layout of :mod:`berthcli.models.params`)."""
        p = np.asarray(p, dtype=np.float64)
        return PaperParams(
            m1=p[layout.M1], m2=p[layout.M2], m3=p[layout.M3],
            k_R=p[[layout.KX, layout.KY, layout.KZ]], c_R=p[[layout.CX, layout.CY, layout.CZ]],
            k_sx=p[layout.KSX], c_sx=p[layout.CSX], k_dx=p[layout.KDX], c_dx=p[layout.CDX],
            mu_s=p[layout.MUS], mu_d=p[layout.MUD], eps_v=p[layout.EPSV],
            slip_axes="xyz" if p[layout.XYZ] > 0.5 else "yz",
        )  # fmt: skip


def unpack(y: np.ndarray) -> tuple[np.ndarray, ...]:
    """(q1, q2, q3, u1, u2, u3) of an 18-state."""
    y = np.asarray(y, dtype=np.float64)
    return tuple(y[3 * i : 3 * i + 3] for i in range(6))


# --------------------------------------------------------------------------------------------
# Forces
# --------------------------------------------------------------------------------------------
def arm_force(q1: np.ndarray, q3: np.ndarray, u1: np.ndarray, u3: np.ndarray,
              k_R: np.ndarray, c_R: np.ndarray) -> np.ndarray:
    """Eq. (1): F_R,i = -k_R,i (q1,i - q3,i) - c_R,i (u1,i - u3,i), i = x, y, z (N).

    The spring-damper force of the arm on the chaser; the end-effector receives -F_R.
    """
    return -k_R * (q1 - q3) - c_R * (u1 - u3)


def normal_force(k: float, c: float, delta, delta_dot):
    """Eq. (2), as a magnitude (eq. (10)): F_p = max(0, k delta + c delta_dot) (N).

    Eq. (2) prints F_p = -k delta - c delta_dot, the force opposing the penetration delta (m)
    at the rate delta_dot (m/s); the model uses its magnitude, clipped at zero so that a clamp
    never pulls. The two clamps' normal forces act along x and cancel inside the gripper
    (Section 2): in eq. (7) they enter only through friction.
    """
    return np.maximum(0.0, k * np.asarray(delta) + c * np.asarray(delta_dot))


def clamp_normal_forces(params: PaperParams, delta_sx, delta_dx, rate_sx, rate_dx):
    """Eq. (2) for both clamps: (F_p,sx, F_p,dx) (N) from their penetrations and rates."""
    return (normal_force(params.k_sx, params.c_sx, delta_sx, rate_sx),
            normal_force(params.k_dx, params.c_dx, delta_dx, rate_dx))


# --------------------------------------------------------------------------------------------
# Friction, eq. (3)-(6), in modes (Karnopp)
# --------------------------------------------------------------------------------------------
def static_limit(mu_s: float, N: float) -> float:
    """Eq. (3): F_static = mu_s F_p, the largest friction force the clamps can hold (N), with
    F_p the total normal force N = F_p,sx + F_p,dx."""
    return mu_s * N


def relative_velocity(u2: np.ndarray, u3: np.ndarray) -> np.ndarray:
    """Eq. (5): v_rel = u3 - u2 (x, y, z), the end-effector's velocity relative to the target
    (m/s); the paper prints its y and z components."""
    return u3 - u2


def slip_speed(v_rel: np.ndarray, slip_axes: str) -> float:
    """Eq. (6): v_slip = |v_rel| over the slip axes (m/s): (y, z) for ``"yz"``, the tangential
    plane; (x, y, z) for ``"xyz"``, eq. (6) exactly as printed."""
    axes = v_rel if slip_axes == "xyz" else v_rel[[Y, Z]]
    return float(np.sqrt(np.sum(axes**2)))


def stick_force(F_arm_t: np.ndarray, m2: float, m3: float) -> np.ndarray:
    """Karnopp's stick force: F_req = -(m2 / (m2 + m3)) F_arm,t (N, y and z).

    F_arm,t is the tangential arm force on the end-effector, -F_R of eq. (1) in y and z. With
    friction F_f on the end-effector and -F_f on the target (eq. 7), their tangential
    accelerations (F_arm,t + F_f)/m3 and -F_f/m2 are equal exactly when F_f = F_req: the
    friction that keeps a stuck contact stuck.
    """
    return -(m2 / (m2 + m3)) * F_arm_t


def friction_force(mode: int, v_rel: np.ndarray, F_req: np.ndarray, N: float, mu_d: float,
                   slip_axes: str) -> np.ndarray:
    """Total clamp friction on the end-effector, F_f = F_a,sx + F_a,dx (N, y and z), in ``mode``.

    - ``STICK``: F_f = F_req, which eq. (3) bounds by mu_s N (the bound is a switch, below);
    - ``SLIP``: eq. (4), F_f = -mu_d N v_t / v_slip, with v_t = (v_rel,y, v_rel,z) and v_slip
      of eq. (6); zero if v_slip = 0;
    - ``BREAKAWAY`` (leaving stick, v_slip still within eps_v): the clamps slip along F_req,
      F_f = mu_d N F_req / |F_req|; zero if F_req = 0.

    Each clamp j carries its own share, -mu_d F_p,j v_t / v_slip in slip; only the total enters
    eq. (7).
    """
    if mode == STICK:
        return np.array(F_req, dtype=np.float64)
    if mode == BREAKAWAY:
        size = np.hypot(*F_req)
        return np.zeros(2) if size == 0.0 else mu_d * N * np.asarray(F_req) / size
    s = slip_speed(v_rel, slip_axes)
    return np.zeros(2) if s == 0.0 else -mu_d * N * v_rel[[Y, Z]] / s


# --------------------------------------------------------------------------------------------
# Switches between the modes
# --------------------------------------------------------------------------------------------
def switch_functions(mode: int, v_rel: np.ndarray, F_req: np.ndarray, N: float, mu_s: float,
                     eps_v: float, slip_axes: str, v0: np.ndarray) -> tuple[float, float]:
    """The two switch functions (g1, g2) of ``mode``, dimensionless: a switch is due where one
    falls to zero. ``v0`` is v_rel at the start of the step (the reversal test of slip).

    With margin = (mu_s N)^2 - |F_req|^2 (eq. (3) with room to spare when positive) and
    s = v_slip of eq. (6):

    - ``STICK``: g1 = margin / (1 + |margin|) (static friction exhausted: BREAKAWAY);
      g2 = (eps_v^2 - v_rel,x^2) / eps_v^2 for ``"xyz"`` (the normal velocity leaves the band:
      SLIP), else 1;
    - ``BREAKAWAY``: g1 = (eps_v^2 - s^2) / eps_v^2 (s reaches eps_v: SLIP);
      g2 = -margin / (1 + |margin|) (F_req back within mu_s N: stick reset);
    - ``SLIP``: g1 = (s^2 - eps_v^2) / eps_v^2 (s falls to eps_v: stick reset);
      g2 = (v_rel . v0) / (|v0|^2 + eps_v^2) over the slip axes (the slip velocity reversed
      within the step, jumping the band: stick reset).
    """
    eps2 = eps_v * eps_v
    cap = static_limit(mu_s, N)
    margin = cap * cap - (F_req[0] * F_req[0] + F_req[1] * F_req[1])
    s2 = slip_speed(v_rel, slip_axes) ** 2
    if mode == STICK:
        g2 = (eps2 - v_rel[0] ** 2) / eps2 if slip_axes == "xyz" else 1.0
        return margin / (1.0 + abs(margin)), g2
    if mode == BREAKAWAY:
        return (eps2 - s2) / eps2, -margin / (1.0 + abs(margin))
    axes = [0, Y, Z] if slip_axes == "xyz" else [Y, Z]
    v, w = np.asarray(v_rel)[axes], np.asarray(v0)[axes]
    return (s2 - eps2) / eps2, float(v @ w) / (float(w @ w) + eps2)


def band_mode(v_rel: np.ndarray, F_req: np.ndarray, N: float, mu_s: float, eps_v: float,
              slip_axes: str) -> int:
    """The mode once the tangential relative velocity is zero (after the stick reset): SLIP if
    ``"xyz"`` and |v_rel,x| > eps_v; else STICK if |F_req| < mu_s N (eq. 3); else BREAKAWAY."""
    if slip_axes == "xyz" and v_rel[0] ** 2 > eps_v**2:
        return SLIP
    cap = static_limit(mu_s, N)
    return STICK if cap * cap - (F_req[0] ** 2 + F_req[1] ** 2) > 0.0 else BREAKAWAY


def switch_outcome(mode: int, g1: float, g2: float) -> int | None:
    """The mode a switch of ``mode`` leads to, decided by the function that fell first
    (the smaller); None means: apply the stick reset, then :func:`band_mode`.

    STICK: g1 -> BREAKAWAY, g2 -> SLIP. BREAKAWAY: g1 -> SLIP, g2 -> reset. SLIP: reset.
    """
    if mode == STICK:
        return BREAKAWAY if g1 <= g2 else SLIP
    if mode == BREAKAWAY and g1 <= g2:
        return SLIP
    return None


# --------------------------------------------------------------------------------------------
# Equations of motion, eq. (7)
# --------------------------------------------------------------------------------------------
def required_stick_force(y: np.ndarray, params: PaperParams) -> np.ndarray:
    """F_req (y, z) at the state ``y``: :func:`stick_force` of the arm's tangential force."""
    q1, _, q3, u1, _, u3 = unpack(y)
    F_arm = -arm_force(q1, q3, u1, u3, params.k_R, params.c_R)  # on the end-effector
    return stick_force(F_arm[[Y, Z]], params.m2, params.m3)


def accelerations(y: np.ndarray, params: PaperParams, mode: int,
                  N: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (7): (q1'', q2'', q3'') (m/s^2) in ``mode`` with total normal force N (N)::

        m1 q1'' = F_R
        m3 q3'' = -F_R + (0, F_f,y, F_f,z)
        m2 q2'' = (0, -F_f,y, -F_f,z)        (the target's x velocity stays constant)

    F_R of eq. (1), F_f of :func:`friction_force` (eq. 3-6).
    """
    m1, m2, m3 = params.m1, params.m2, params.m3
    q1, q2, q3, u1, u2, u3 = unpack(y)
    F_R = arm_force(q1, q3, u1, u3, params.k_R, params.c_R)
    v_rel = relative_velocity(u2, u3)
    F_f = friction_force(mode, v_rel, stick_force(-F_R[[Y, Z]], m2, m3), N, params.mu_d,
                         params.slip_axes)
    F_f3 = np.array([0.0, F_f[0], F_f[1]])  # friction on the end-effector, -F_f3 on the target
    return F_R / m1, -F_f3 / m2, (-F_R + F_f3) / m3


def rhs(y: np.ndarray, params: PaperParams, mode: int, n_total: float) -> np.ndarray:
    """dy/dt of the 18-state: (u1, u2, u3, q1'', q2'', q3''), eq. (7), in ``mode`` with total
    normal force ``n_total`` = F_p,sx + F_p,dx (N)."""
    _, _, _, u1, u2, u3 = unpack(y)
    return np.concatenate([u1, u2, u3, *accelerations(y, params, mode, n_total)])


def switch_values(mode: int, y: np.ndarray, params: PaperParams, n_total: float,
                  v0: np.ndarray) -> tuple[float, float]:
    """:func:`switch_functions` of ``mode`` at the 18-state ``y``; ``v0`` is v_rel, eq. (5),
    at the start of the step."""
    _, _, _, _, u2, u3 = unpack(y)
    return switch_functions(mode, relative_velocity(u2, u3), required_stick_force(y, params),
                            n_total, params.mu_s, params.eps_v, params.slip_axes, v0)


def stick_reset(y: np.ndarray, params: PaperParams) -> np.ndarray:
    """The state after the stick reset: an internal impulse J between end-effector and target
    sets their tangential relative velocity v_t to zero and conserves m2 u2 + m3 u3.

    J = m2 m3 / (m2 + m3) v_t on the target, -J on the end-effector:
    u2,t += m3/(m2 + m3) v_t, u3,t -= m2/(m2 + m3) v_t. Positions and the x velocities are
    unchanged. Entered at |v_t| <= eps_v, so |J| <= m2 m3/(m2 + m3) eps_v.
    """
    q1, q2, q3, u1, u2, u3 = (v.copy() for v in unpack(y))
    m2, m3 = params.m2, params.m3
    v_t = relative_velocity(u2, u3)[[Y, Z]]
    u2[[Y, Z]] += m3 / (m2 + m3) * v_t
    u3[[Y, Z]] += -m2 / (m2 + m3) * v_t
    return np.concatenate([q1, q2, q3, u1, u2, u3])


def enter_band(y: np.ndarray, params: PaperParams, n_total: float) -> tuple[int, np.ndarray]:
    """Stick reset, then the mode in the band (:func:`band_mode`): (mode, new state)."""
    y = stick_reset(y, params)
    _, _, _, _, u2, u3 = unpack(y)
    return band_mode(relative_velocity(u2, u3), required_stick_force(y, params), n_total,
                     params.mu_s, params.eps_v, params.slip_axes), y


def next_mode(mode: int, y: np.ndarray, params: PaperParams, n_total: float,
              v0: np.ndarray) -> tuple[int, np.ndarray]:
    """(mode, state) after a switch of ``mode`` at ``y``: :func:`switch_outcome`, with the
    stick reset where it asks for one."""
    new = switch_outcome(mode, *switch_values(mode, y, params, n_total, v0))
    return enter_band(y, params, n_total) if new is None else (new, np.array(y, dtype=float))


def initial_mode(y: np.ndarray, params: PaperParams, n_total: float) -> tuple[int, np.ndarray]:
    """(mode, state) at the start of a run: SLIP outside the band, else the band entry."""
    _, _, _, _, u2, u3 = unpack(y)
    if slip_speed(relative_velocity(u2, u3), params.slip_axes) > params.eps_v:
        return SLIP, np.array(y, dtype=float)
    return enter_band(y, params, n_total)
