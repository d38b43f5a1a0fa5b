"""Pieces of the cooperative mission: the held clamps each grasp reads, the reduced berthing
model's closed-form solution against an ODE solver, and the re-aimed arm reaching a moving goal."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from berthcli.integrate.assembled import force_tables
from berthcli.mission.coop import held_clamps, retarget
from berthcli.mission.coop_berthing import Stack
from berthcli.mission.coop_config import load_coop_mission
from berthcli.mission.dynamics import Quintic, bounded_move
from berthcli.models.contact import interp

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def cfg():
    return load_coop_mission(REPO / "configs" / "mission_coop.toml")


def test_held_clamps_give_the_preload_from_the_capture_on(cfg):
    law = cfg.model.law
    (t, n, x), = force_tables([held_clamps(law, 150.0, 2.0, 1.0, 5.0)])
    for tt in (1.0, 1.5, 2.0 - 1e-9):
        assert interp(tt, t, n) == 0.0 and interp(tt, t, x) == 0.0
    for tt in (2.0, 3.0, 5.0, 9.0):
        assert interp(tt, t, n) == pytest.approx(300.0, rel=1e-15)  # F_pre on each clamp
        assert abs(interp(tt, t, x)) <= 1e-12  # X_n = F_sx - F_dx = 0
    (t, n, x), = force_tables([held_clamps(law, 80.0, 0.5, 1.0, 5.0)])  # captured before t0
    assert interp(1.0, t, n) == pytest.approx(160.0, rel=1e-15)


def test_the_reduced_model_is_solved_exactly(cfg):
    """Stack.advance (the augmented matrix exponential) against DOP853 on Stack.rhs over a move
    and the rest after it, from a deflected, moving start; momentum kept to rounding."""
    rng = np.random.default_rng(7)
    stack = Stack(cfg, rng.normal(0.0, 1e-4, (2, 3)))
    y0 = np.concatenate([np.zeros(9), rng.normal(0.0, 1e-3, 9)])
    zero = np.zeros(3)
    stack.moves.append((Quintic.fit(0.0, 8.0, zero, zero, zero, [0.0, -0.5, 0.1], zero, zero),
                        Quintic.fit(0.0, 8.0, zero, zero, zero, [0.2, 0.4, 0.0], zero, zero)))
    t = np.linspace(0.0, 12.0, 49)
    y = [y0]
    for a, b in zip(t, t[1:], strict=False):
        y.append(stack.advance(y[-1], float(a), float(b)))
    y = np.array(y)
    move = solve_ivp(stack.rhs, (0.0, 8.0), y0, method="DOP853", rtol=1e-12, atol=1e-15,
                     t_eval=t[t <= 8.0]).y.T  # restarted at the knot, where the jerk jumps
    rest = solve_ivp(stack.rhs, (8.0, 12.0), move[-1], method="DOP853", rtol=1e-12, atol=1e-15,
                     t_eval=t[t > 8.0]).y.T
    ref = np.vstack([move, rest])
    assert np.abs(y - ref).max() <= 1e-9 * np.abs(ref).max()
    common = stack.mass @ np.vstack([np.eye(3)] * 3)  # total momentum: common translation
    p = y[:, 9:] @ common
    assert np.abs(p - p[0]).max() <= 1e-14 * np.abs(y[:, 9:] @ stack.mass).sum(axis=1).max()


def test_a_re_aimed_arm_reaches_its_moving_grapple_point(cfg):
    """The second arm re-aimed mid-move onto a target drifting at 0.1 mm/s: it arrives on the
    grapple point with the target's velocity plus the capture velocity, within its bounds."""
    from berthcli.mission.coop import Track
    from berthcli.mission.dynamics import Hold
    from berthcli.mission.relative_motion import make_propagator

    f = cfg.flights[1]
    orbit = cfg.orbit.orbit()
    r_s = np.array([5.5, 0.0, 0.0])
    hold = Hold("hcw", orbit, 10.0, r_s)
    R = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    s_l, g_l = R @ np.asarray(f.ee_stowed), R @ np.asarray(f.grapple_point)
    v_cap = R @ np.asarray(f.arm.capture_velocity)
    move = bounded_move(10.0, s_l, np.zeros(3), lambda _t: (g_l - r_s, v_cap, np.zeros(3)),
                        f.arm.max_speed, f.arm.max_accel)
    tr = Track(f, make_propagator("hcw", orbit), np.array([0.0, 10.0]), np.zeros((2, 6)),
               10.0, hold, move, s_l)
    drift = np.array([1e-4, -5e-5, 2e-5])

    def target(t):
        return drift * (t - 20.0), drift, np.zeros(3)

    out = retarget(tr, 20.0, target)
    assert out.early is move and out.move.t0 == 20.0
    assert out.t_cap == move.t1  # arriving when the planned move did (within its bounds)
    s, e = out.at(out.t_cap)
    assert np.allclose(e[:3], target(out.t_cap)[0] + g_l, rtol=0, atol=1e-12)
    assert np.allclose(e[3:] - drift, v_cap, rtol=0, atol=1e-12)
    assert np.allclose(out.at(19.0)[1], tr.at(19.0)[1], rtol=0, atol=0)  # unchanged before
    v_peak, a_peak = out.move.peaks()
    assert v_peak <= f.arm.max_speed * (1 + 1e-9) and a_peak <= f.arm.max_accel * (1 + 1e-9)
