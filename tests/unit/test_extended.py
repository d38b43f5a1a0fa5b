"""The extended LPM of docs/models.md: reduction to eq. (7), conservation, the contact compliance,
the kernel's accuracy, and parameter recovery."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from berthcli.fit.calibrate import calibrate, fit_quality
from berthcli.fit.metrics import objective_weights, weighted_cost
from berthcli.integrate.solvers import solve
from berthcli.io.config import load_scenario
from berthcli.io.mjcf import read_geometry
from berthcli.io.traces import read_trace
from berthcli.models import extended as ext
from berthcli.models import paper as lpm
from berthcli.models.extended import extended_vector
from berthcli.models.params import BREAKAWAY, SLIP, STICK, ExtendedArm, Geometry
from berthcli.multibody import MODEL_XML
from berthcli.simulation import setup, to_trace, trace_states

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = load_scenario(ROOT / "configs/paper_1mms.toml")
MB = read_trace(ROOT / "reference_data/mb_1mms.csv")
ARM = ExtendedArm.of(K_t=(8e4, 2.5e5, 6e4), C_t=(300.0, 2.0e3, 900.0),
                     K_r=(1.2e4, 3.0e3, 6.0e3), C_r=(40.0, 5.0, 60.0))


def to_extended(y18: np.ndarray) -> np.ndarray:
    """An 18-state of eq. (7) as a 36-state with no rotation."""
    y = np.zeros(36)
    y[0:9] = y18[0:9]
    y[18:27] = y18[9:18]
    return y


def reduced_params():
    """Extended parameters with zero offsets and X_n off, and the matching paper parameters."""
    lp = SCENARIO.lpm_params().with_arm((1e5, 2e5, 3e4), (1e5, 20.0, 1.33e3))
    arm = ExtendedArm.of(K_t=lp.k_arm, C_t=lp.c_arm, K_r=(1e3, 1e3, 1e3), C_r=(1.0, 1.0, 1.0))
    return extended_vector(lp, Geometry.zero((1500.0, 500.0, 14.0)), arm, net_normal=False), lp


@pytest.mark.parametrize("mode", [STICK, SLIP, BREAKAWAY])
def test_zero_offsets_and_no_net_force_give_the_paper_right_hand_side(mode):
    pe, lp = reduced_params()
    rng = np.random.default_rng(mode)
    for _ in range(20):
        y18 = rng.normal(scale=1e-5, size=18)
        y18[9:] *= 100.0
        d18 = np.empty(18)
        lpm.rhs(y18, lp.as_array(), mode, 300.0, d18)
        d36 = np.empty(36)
        ext.rhs(to_extended(y18), pe, mode, 300.0, 7.0, d36)
        np.testing.assert_allclose(d36[ext.CHANNELS], d18, rtol=1e-12, atol=1e-20)
        # zero offsets: no force has a lever arm, and no rotation stretches K_r: no spin-up
        np.testing.assert_array_equal(d36[ext.W1:ext.W1 + 9], 0.0)


def test_zero_offsets_and_no_net_force_give_the_paper_trajectories():
    """Same fixed-step RK4 on both models, through slip and stick: equal to 1e-12."""
    pe, lp = reduced_params()
    run = setup(SCENARIO, MB, lp)
    prob = run.problem
    y_paper = solve(prob, "rk4").y
    ext_prob = replace(prob, p=pe, y0=to_extended(prob.y0), model="extended")
    y_ext = solve(ext_prob, "rk4").y
    span = np.ptp(y_paper, axis=0)
    err = np.abs(trace_states(ext_prob, y_ext) - y_paper).max(axis=0)
    assert np.all(err <= 1e-12 * np.where(span > 0, span, 1.0))


def test_linear_and_angular_momentum_are_conserved():
    run = setup(SCENARIO, MB, model="extended", extended_arm=ARM)
    res = solve(run.problem, "kernel", rtol=1e-8, atol=1e-12)
    assert res.stats["switches"] >= 1
    lin, ang = ext.momentum(res.y, run.problem.p)
    assert np.abs(lin - lin[0]).max() <= 1e-12 * np.abs(lin[0]).max()
    assert np.abs(ang - ang[0]).max() <= 1e-12 * np.abs(ang[0]).max()


def test_contact_compliance_matches_a_finite_impulse():
    """Apply a small tangential impulse P at the contact: the contact points' relative velocity
    changes by W P, W the compliance whose inverse the model precomputes."""
    p = extended_vector(SCENARIO.lpm_params(), read_geometry(MODEL_XML), ARM)
    wa, wb, wd = ext.contact_compliance(p)
    w = np.linalg.inv(np.array([[wa, wb], [wb, wd]]))
    for py, pz in ((1e-3, 0.0), (0.0, 1e-3), (7e-4, -4e-4)):
        y = np.zeros(36)
        v0 = np.array(ext.contact_velocity(y, p))
        ext._apply_contact_impulse(y, p, py, pz)
        dv = np.array(ext.contact_velocity(y, p)) - v0
        np.testing.assert_allclose(dv[1:], w @ [py, pz], rtol=1e-12)
    # the effective target mass at the grapple point in z is far below 500 kg (docs/models.md)
    g = read_geometry(MODEL_XML)
    m_eff_z = 1.0 / (1.0 / 500.0 + g.r2[1] ** 2 / g.inertia_target[0])
    assert 120.0 < m_eff_z < 135.0


def test_geometry_is_read_from_the_mjcf():
    g = SCENARIO.geometry
    assert g.masses == (1500.0, 500.0, 14.0)
    assert g.r2 == pytest.approx((0.0, -0.70, 0.0))  # grapple point 0.70 m from the COM
    assert g.inertia_target == (83.333, 83.333, 83.333)
    # the jaw line sits ahead of the end-effector's centre of mass, the wrist behind it
    assert g.r3[1] > 0.1 > 0.0 > g.a3[1]


@pytest.fixture(scope="module")
def extended_reference():
    """An extended-model trace at known parameters: fixed-step RK4 at 0.25 us."""
    run = setup(SCENARIO, MB, model="extended", extended_arm=ARM)
    return run, solve(run.problem, "rk4").y


def test_kernel_cost_at_the_true_parameters_is_tiny(extended_reference):
    run, ref = extended_reference
    y = solve(run.problem, "kernel", SCENARIO.solver.rtol, SCENARIO.solver.atol,
              SCENARIO.solver.max_step).y
    ref18 = trace_states(run.problem, ref)
    w = objective_weights(ref18, "variance", "all")
    assert weighted_cost(trace_states(run.problem, y), ref18, w) < 1e-8


def test_kernel_batch_equals_single_runs(extended_reference):
    from berthcli.integrate import driver

    run, _ = extended_reference
    prob = run.problem
    rng = np.random.default_rng(3)
    batch = np.repeat(prob.p[None, :], 4, axis=0)
    batch[:, ext.KT:ext.CR + 3] *= rng.uniform(0.5, 2.0, size=(4, 12))
    out, _, status = driver.run_batch(batch, prob.y0, prob.t, prob.pen_t, prob.pen_d,
                                      prob.pen_r, model="extended")
    assert np.all(status == 0)
    for row, y in zip(batch, out, strict=True):
        single, _ = driver.run(row, prob.y0, prob.t, prob.pen_t, prob.pen_d, prob.pen_r,
                               model="extended")
        np.testing.assert_array_equal(y, single)


def test_calibration_recovers_the_identifiable_parameters(tmp_path):
    """Recover the 12 arm parameters from an extended-model trace; the identifiable ones (a
    standard error of log10 p below 0.01 for 0.1 % noise per channel, from the Fisher
    information at the truth) within 5 %. With the arm at the wrist (docs/models.md); at the
    bundled scenarios' arm_centre the long lever couples K_t and K_r, and this seed's swarm
    and polish end in a local minimum (cost 4e-9, K_r,y 6 % off)."""
    scenario = replace(SCENARIO, geometry=read_geometry(MODEL_XML))  # arm_site "wrist"
    run = setup(scenario, MB, model="extended", extended_arm=ARM)
    ref = solve(run.problem, "rk4").y
    path = tmp_path / "ext.csv"
    to_trace(run, ref, {"generator": "tests: extended rk4"}).write(path)
    trace = read_trace(path)
    cal = calibrate(scenario, [trace], model="extended", seed=3)
    assert np.nanmean(fit_quality(scenario, trace, cal)[:9]) >= 0.9999
    truth = np.array([ARM.named()[n] for n in cal.space.names])  # K_t, C_t, K_r, C_r x y z
    identifiable = standard_errors(run, trace.state_matrix(), truth) < 0.01
    assert identifiable.sum() >= 6
    np.testing.assert_allclose(cal.values[identifiable], truth[identifiable], rtol=0.05)


def standard_errors(run, ref: np.ndarray, truth: np.ndarray, noise: float = 1e-3) -> np.ndarray:
    """Standard error of log10 of each arm parameter if every channel carried white noise of
    ``noise`` times its standard deviation: sqrt(diag((J^T J)^-1)) sigma, J the Jacobian of the
    variance-normalised residuals by central differences."""
    from berthcli.integrate import driver

    prob = run.problem
    n = ref.shape[0]
    w = objective_weights(ref, "variance", "all")
    cols = np.arange(ext.KT, ext.CR + 3)
    d = 1e-3
    batch = np.repeat(prob.p[None, :], 24, axis=0)
    for i in range(12):
        batch[2 * i, cols[i]] = truth[i] * 10**d
        batch[2 * i + 1, cols[i]] = truth[i] * 10**-d
    out, _, _ = driver.run_batch(batch, prob.y0, prob.t, prob.pen_t, prob.pen_d, prob.pen_r,
                                 1e-9, 1e-13, model="extended")
    r = ((trace_states(prob, out) - ref) * np.sqrt(w / n)).reshape(24, -1)
    jac = ((r[0::2] - r[1::2]) / (2 * d)).T
    sigma2 = noise**2 / w.size / n  # the noise in the residuals' units
    return np.sqrt(np.diag(np.linalg.inv(jac.T @ jac)) * sigma2)


def test_stick_map_steps_equal_the_general_steps(extended_reference):
    """In stick the kernel steps whole sample intervals by the precomputed linear map of its
    Dormand-Prince step. With an output time inside every interval the map cannot be used;
    both runs take the same steps, so they agree to rounding at the common times."""
    from berthcli.integrate import driver

    run, _ = extended_reference
    prob = run.problem
    tol = (SCENARIO.solver.rtol, SCENARIO.solver.atol, SCENARIO.solver.max_step)
    y_map, s_map = driver.run(prob.p, prob.y0, prob.t, prob.pen_t, prob.pen_d, prob.pen_r, *tol,
                              model="extended")
    t_fine = np.sort(np.concatenate([prob.t, 0.5 * (prob.t[1:] + prob.t[:-1])]))
    y_gen, s_gen = driver.run(prob.p, prob.y0, t_fine, prob.pen_t, prob.pen_d, prob.pen_r, *tol,
                              model="extended")
    assert s_map["steps"] == s_gen["steps"] and s_map["switches"] == s_gen["switches"]
    assert s_map["rhs_evaluations"] < 0.6 * s_gen["rhs_evaluations"]  # the map was used
    span = np.ptp(y_gen[::2], axis=0)
    err = np.abs(y_map - y_gen[::2]).max(axis=0)
    assert np.all(err <= 1e-10 * np.where(span > 0, span, 1.0))


@pytest.mark.parametrize("kind", ["diagonal", "matrix"])
def test_every_declared_group_travels_by_name_from_the_file_to_the_vector(tmp_path, kind):
    """A parameter is declared once (params.EXTENDED): a parameter file's [extended] section
    is read into the arm, written back, and packed into the model's vector by group name,
    and the calibration searches the field of that name; nothing lists the groups again."""
    from berthcli.fit.space import extended_space
    from berthcli.io.config import ExtendedSettings
    from berthcli.io.param_files import load_params, write_params
    from berthcli.models.params import EXTENDED

    groups = {k: [float(100 * j + i + 1) for i in range(len(g.members))]
              for j, (k, g) in enumerate(EXTENDED.items())
              if g.arm in (kind, "grasp") or g.arm == "diagonal"}
    arm = ExtendedArm.of(**groups)
    assert arm.matrix == (kind == "matrix") and arm.grasp
    path = tmp_path / "arm.toml"
    write_params(path, {"extended": arm.sections()})
    read = load_params(path).extended
    assert read.sections() == arm.sections()
    geometry = replace(read_geometry(MODEL_XML), arm_stiffness=(1.0,) * 36,
                       arm_damping=(1.0,) * 36)
    p = extended_vector(SCENARIO.lpm_params(), geometry, read)
    in_use = read.groups()
    for key in in_use:
        start = ext.OFFSETS[key]
        assert p[start : start + len(EXTENDED[key].members)].tolist() == groups[key]
    bounds = dict.fromkeys(in_use, (1.0, 2.0))
    space = extended_space(ExtendedSettings(read, True, bounds, True, grasp=True))
    assert [p[c] for c in space.columns] == [read[n].value for n in space.names]
    assert {n.split(",")[0] for n in space.names} == set(in_use)
