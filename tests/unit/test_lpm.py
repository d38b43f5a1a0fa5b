"""The LPM of eq. (7) and every solver: physics (momentum, analytic solutions, stick and slip)
and numerics (agreement with a fine fixed-step RK4, convergence order, batch = single)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from berthcli.integrate import driver, implicit
from berthcli.integrate.reference import rk4_reference
from berthcli.integrate.scipy_adapter import Modes, integrate_modes
from berthcli.integrate.solvers import SOLVERS, Problem, solve
from berthcli.io.config import load_scenario
from berthcli.io.param_files import load_params
from berthcli.io.traces import read_trace
from berthcli.models import paper
from berthcli.models.contact import hold_penetration
from berthcli.models.params import SLIP, LPMParams, arm_batch
from berthcli.simulation import setup

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = load_scenario(ROOT / "configs/paper_1mms.toml")
RECOVERY = read_trace(ROOT / "reference_data/lpm_recovery.csv")
MASSES = np.array([1500.0, 500.0, 14.0])
TOL = {"rtol": 1e-6, "atol": 1e-10}


def recovery_problem(params: LPMParams | None = None) -> Problem:
    """The paper's 1 mm/s case following the penetrations of the LPM-made recovery trace."""
    if params is None:
        sc = SCENARIO.with_params(load_params(ROOT / "configs/lpm_recovery_params.toml"))
        params = sc.lpm_params()
    return setup(SCENARIO, RECOVERY, params).problem


def momentum(y: np.ndarray) -> np.ndarray:
    """m1 u1 + m2 u2 + m3 u3 per axis, (n, 3)."""
    return np.einsum("b,nba->na", MASSES, y[:, 9:].reshape(-1, 3, 3))


def variance_cost(sim: np.ndarray, ref: np.ndarray) -> float:
    """Mean over channels of MSE / variance (channels with no variance left out)."""
    var = ref.var(axis=0)
    keep = var > 1e-30
    return float(np.mean(((sim - ref) ** 2).mean(axis=0)[keep] / var[keep]))


@pytest.fixture(scope="module")
def reference_solution():
    prob = recovery_problem()
    return prob, rk4_reference(prob.p, prob.y0, prob.t, prob.pen_t, prob.pen_d, prob.pen_r)[0]


# --------------------------------------------------------------------------------------------
# conservation and closed-form solutions
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("solver", list(SOLVERS))
def test_momentum_is_conserved_and_target_x_velocity_constant(solver, reference_solution):
    prob, _ = reference_solution
    res = solve(prob, solver, **TOL)
    mom = momentum(res.y)
    scale = np.abs(mom[0]).max()
    assert np.abs(mom - mom[0]).max() <= 1e-9 * scale
    np.testing.assert_allclose(res.y[:, 12], prob.y0[12], rtol=1e-12)  # m2 x2" = 0, eq. (7)
    assert res.stats["switches"] >= 1  # the case goes through slip into stick


def two_mass_oscillator(p: LPMParams, y0: np.ndarray, t: np.ndarray, axis: int) -> np.ndarray:
    """Chaser-ee relative displacement along ``axis`` by the matrix exponential, independently
    of the model code: m1 x1'' = -k (x1 - x3) - c (u1 - u3) = -m3 x3''."""
    k, c = p.k_arm[axis], p.c_arm[axis]
    mu = p.m_chaser * p.m_ee / (p.m_chaser + p.m_ee)
    a = np.array([[0.0, 1.0], [-k / mu, -c / mu]])
    z0 = np.array([y0[axis] - y0[6 + axis], y0[9 + axis] - y0[15 + axis]])
    return np.array([(expm(a * (ti - t[0])) @ z0)[0] for ti in t])


@pytest.mark.parametrize("solver", list(SOLVERS))
def test_without_friction_each_axis_is_the_damped_two_mass_oscillator(solver):
    params = SCENARIO.lpm_params().changed(
        k_arm=(1e5, 2e5, 3e4), c_arm=(1e5, 20.0, 1.33e3), mu_s=0.0, mu_d=0.0, k_sx=0.0,
        c_sx=0.0, k_dx=0.0, c_dx=0.0)
    prob = setup(SCENARIO, None, params).problem
    res = solve(prob, solver, rtol=1e-9, atol=1e-13)
    for axis in range(3):
        rel = res.y[:, axis] - res.y[:, 6 + axis]
        exact = two_mass_oscillator(params, prob.y0, prob.t, axis)
        assert np.abs(rel - exact).max() <= 1e-5 * np.abs(exact).max(), (solver, axis)


def test_stick_ee_and_target_move_together_once_inside_the_band():
    params = SCENARIO.lpm_params().changed(mu_s=50.0)
    prob = setup(SCENARIO, None, params).problem
    y = solve(prob, "kernel", **TOL).y
    vrel = y[:, 15:18] - y[:, 12:15]
    s = np.hypot(vrel[:, 1], vrel[:, 2])
    inside = np.argmax(s <= params.eps_v)
    assert 0 < inside < len(s) - 10
    assert np.abs(vrel[inside:, 1:]).max() < 1e-15  # exactly together, no drift in the band


def test_slip_relative_speed_falls_at_mu_d_times_normal_force():
    """Arm forces zero: d|v_t|/dt = -mu_d (F_sx + F_dx) (1/m2 + 1/m3) until the band."""
    p = SCENARIO.lpm_params().changed(k_arm=(0.0, 0.0, 0.0), c_arm=(0.0, 0.0, 0.0))
    prob = setup(SCENARIO, None, p).problem
    y = solve(prob, "kernel", **TOL).y
    s = np.hypot(y[:, 16] - y[:, 13], y[:, 17] - y[:, 14])
    n_total = p.k_sx * SCENARIO.contact.hold_sx + p.k_dx * SCENARIO.contact.hold_dx
    rate = p.mu_d * n_total * (1 / p.m_target + 1 / p.m_ee)
    t = prob.t - prob.t[0]
    slipping = s > p.eps_v
    expected = s[0] - rate * t[slipping]
    assert slipping.sum() >= 3
    np.testing.assert_allclose(s[slipping], expected, rtol=0, atol=1e-12)
    assert np.all(s[~slipping] == 0.0)


def test_xyz_slip_axes_differ_from_yz_exactly_where_the_normal_velocity_is_nonzero():
    base = SCENARIO.lpm_params()
    v = np.array(SCENARIO.velocities, dtype=float)
    # (a) no normal relative velocity ever: no x arm force, ee moving along x with the target
    v_same = v.copy()
    v_same[2, 0] = v_same[1, 0]
    sc = replace(SCENARIO, velocities=tuple(map(tuple, v_same)))
    free_x = base.with_arm((0.0, *base.k_arm[1:]), (0.0, *base.c_arm[1:]))
    ya = solve(setup(sc, None, free_x).problem, "kernel", **TOL).y
    yb = solve(setup(sc, None, free_x.changed(slip_axes="xyz")).problem, "kernel", **TOL).y
    assert np.abs(ya[:, 15] - ya[:, 12]).max() < 1e-17  # zero up to rounding
    np.testing.assert_allclose(ya, yb, rtol=1e-12, atol=1e-18)
    # (b) a normal relative velocity: in slip, friction stays tangential, -mu_d N v_t / s, with
    # s = |v_t| for "yz" and s = |v_rel| (eq. (6) as printed) for "xyz" (docs/models.md, Slip
    # axes): the "xyz" force is |v_t| / |v_rel| of the "yz" one; the arm is off to isolate it
    free = base.with_arm((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    y = np.zeros(18)
    y[12:15] = (0.0, 1e-3, 0.0)  # target
    y[15:18] = (3e-3, 5e-3, -2e-3)  # end-effector: v_rel = (3, 4, -2) mm/s
    v = y[15:18] - y[12:15]
    n_total = 300.0
    acc = {}
    for axes in ("yz", "xyz"):
        dy = np.empty(18)
        paper.rhs(y, free.changed(slip_axes=axes).as_array(), SLIP, n_total, dy)
        acc[axes] = dy[12:15] * free.m_target  # the friction force on the target
    friction = free.mu_d * n_total
    np.testing.assert_allclose(acc["yz"], [0.0, *(friction * v[1:] / np.hypot(*v[1:]))],
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(acc["xyz"], [0.0, *(friction * v[1:] / np.linalg.norm(v))],
                               rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------------------------
# numerics
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["ode23t", "ode23tb"])
def test_project_implicit_methods_are_second_order(method):
    """Fixed steps h, h/2, h/4 on the linear (frictionless) LPM: the error falls by 4 each."""
    params = SCENARIO.lpm_params().changed(
        k_arm=(2e5, 1e5, 5e4), c_arm=(50.0, 20.0, 10.0), mu_s=0.0, mu_d=0.0)
    t = np.linspace(0.0, 0.02, 11)
    y0 = np.zeros(18)
    y0[9:] = np.ravel(SCENARIO.velocities)
    pen = hold_penetration(t[0], t[-1], (4e-6, 4e-6))
    exact = np.array([expm_lpm(params, y0, ti) for ti in t])
    errors = []
    for h in (2e-4, 1e-4, 5e-5):
        system = Modes(paper.BUNDLE, params.as_array(), y0, *pen)
        y = integrate_modes(implicit.METHODS[method], system, y0, t, rtol=1e-6, atol=1e-10,
                            jacobian=True, fixed_step=h).y
        errors.append(np.abs(y - exact).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - 2.0) < 0.1), orders


def expm_lpm(p: LPMParams, y0: np.ndarray, t: float) -> np.ndarray:
    """Exact solution of the frictionless LPM by the matrix exponential of its 18 x 18 system."""
    a = np.zeros((18, 18))
    a[:9, 9:] = np.eye(9)
    for ax in range(3):
        k, c = p.k_arm[ax], p.c_arm[ax]
        for row, sign, m in ((9 + ax, -1.0, p.m_chaser), (15 + ax, 1.0, p.m_ee)):
            a[row, ax] += sign * k / m
            a[row, 6 + ax] -= sign * k / m
            a[row, 9 + ax] += sign * c / m
            a[row, 15 + ax] -= sign * c / m
    return expm(a * t) @ y0


@pytest.mark.parametrize("solver", list(SOLVERS))
def test_every_solver_agrees_with_fine_rk4_on_the_paper_case(solver, reference_solution):
    prob, ref = reference_solution
    y = solve(prob, solver, **TOL).y
    span = np.ptp(ref, axis=0)
    err = np.abs(y - ref).max(axis=0)
    pos, vel = slice(0, 9), slice(9, 18)
    ok = span > 0
    assert np.all(err[pos][ok[pos]] <= 1e-3 * span[pos][ok[pos]]), solver
    assert np.all(err[vel][ok[vel]] <= 1e-2 * span[vel][ok[vel]]), solver


def test_kernel_cost_at_the_true_parameters_of_an_lpm_trace_is_tiny():
    """docs/models.md: the bar is the cost at the true parameters, against fixed-step RK4 (the trace
    reference_data/lpm_recovery.csv was made by RK4 at 0.25 us)."""
    prob = recovery_problem()
    y = solve(prob, "kernel", **TOL).y
    assert variance_cost(y, RECOVERY.state_matrix()) < 1e-8


def test_kernel_batch_equals_single_runs_for_every_parameter_set():
    prob = recovery_problem()
    rng = np.random.default_rng(7)
    arm = rng.uniform(0.0, 2e5, size=(12, 6))
    batch = arm_batch(SCENARIO.lpm_params(), arm)
    out, _, status = driver.run_batch(batch, prob.y0, prob.t, prob.pen_t, prob.pen_d, prob.pen_r)
    assert np.all(status == 0)
    for row, y in zip(batch, out, strict=True):
        single, _ = driver.run(row, prob.y0, prob.t, prob.pen_t, prob.pen_d, prob.pen_r)
        np.testing.assert_array_equal(y, single)


def test_recovery_trace_is_reproduced_by_another_integrator_from_its_recorded_parameters():
    # the trace was written by fixed-step RK4 at 0.25 us; the event-located Dormand-Prince
    # kernel at tight tolerances, a different method, reproduces it to its truncation error
    assert RECOVERY.meta["solver"] == "rk4"
    meta = RECOVERY.meta["params"]
    params = SCENARIO.lpm_params().with_arm(meta["arm"]["k"], meta["arm"]["c"])
    prob = setup(SCENARIO, RECOVERY, params).problem
    y = solve(prob, "kernel", rtol=1e-9, atol=1e-13).y
    error = np.abs(y - RECOVERY.state_matrix())
    assert error[:, :9].max() < 1e-11  # m, against displacements of 2.4e-5 m
    assert error[:, 9:].max() < 1e-9  # m/s


# --------------------------------------------------------------------------------------------
# stick-slip cycles and slip_axes "xyz" on every solver, against RK4
# --------------------------------------------------------------------------------------------
def cycles_problem() -> Problem:
    """A case with several stick -> breakaway -> slip cycles: a stiff y arm (2e6 N/m) swings the
    ee against weak clamps (5e-6 m held at k = 1.5e6 N/m: 7.5 N each)."""
    p = SCENARIO.lpm_params().changed(k_arm=(1e5, 2e6, 3e4), c_arm=(1e3, 5e2, 1e3),
                                      k_sx=1.5e6, c_sx=0.0, k_dx=1.5e6, c_dx=0.0)
    y0 = np.zeros(18)
    y0[9:12] = (9.2e-4, 1.25e-3, 2e-4)
    y0[12:15] = SCENARIO.velocities[1]
    y0[15:18] = (-2.5e-3, 2.5e-4, 8.8e-4)
    t = np.linspace(0.0, 0.025, 251)
    return Problem(p.as_array(), y0, t, *hold_penetration(t[0], t[-1], (5e-6, 5e-6)))


def xyz_problem() -> Problem:
    """The shipped 1 mm/s calibration along its MuJoCo trace, with slip_axes = "xyz"."""
    sc = SCENARIO.with_params(load_params(ROOT / "configs/calibrated_1mms.toml"))
    sc = replace(sc, friction=replace(sc.friction, slip_axes="xyz"))
    return setup(sc, read_trace(ROOT / "reference_data/mb_1mms.csv")).problem


@pytest.fixture(scope="module")
def rk4_cases():
    return {name: (prob, solve(prob, "rk4"))
            for name, prob in (("cycles", cycles_problem()), ("xyz", xyz_problem()))}


def test_the_cycles_case_goes_through_breakaway_into_slip_and_sticks_again():
    prob = cycles_problem()
    system = Modes(paper.BUNDLE, prob.p, prob.y0, prob.pen_t, prob.pen_d, prob.pen_r)
    run = integrate_modes(implicit.Trapezoid, system, prob.y0, prob.t, rtol=1e-6, atol=1e-10,
                          jacobian=True)
    modes = [(a, b) for _, a, b in run.switches]
    assert modes.count((0, 2)) >= 2  # stick -> breakaway, twice or more
    assert modes.count((2, 1)) >= 2  # breakaway -> slip
    assert modes.count((1, 0)) >= 2  # slip -> stick (band entry)


@pytest.mark.parametrize("case", ["cycles", "xyz"])
@pytest.mark.parametrize("solver", list(SOLVERS))
def test_every_solver_sees_rk4s_switches_and_agrees_with_it(solver, case, rk4_cases):
    """The scipy solvers once lost the breakaway -> slip switch (2 switches of 6, 186 % of a
    channel's range off) or crashed; with slip_axes "xyz" the reversal test cascaded (RK4:
    39 249 resets in 100 000 steps, the kernel aborted)."""
    prob, ref = rk4_cases[case]
    res = solve(prob, solver, **TOL)
    assert res.stats["switches"] == ref.stats["switches"] <= 10
    span = np.ptp(ref.y, axis=0)
    err = np.abs(res.y - ref.y).max(axis=0)
    ok = span > 0
    assert np.all(err[:9][ok[:9]] <= 2e-3 * span[:9][ok[:9]]), solver
    assert np.all(err[9:][ok[9:]] <= 2e-2 * span[9:][ok[9:]]), solver
