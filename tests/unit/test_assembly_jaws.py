"""Free-running grasps of the composed LPM (berthcli/models/assembly_jaws.py, docs/models.md
"Assembly"): the bundled composition with jaws is the free-running model (berthcli/models/
jaws.py), and two servicers with jaws conserve momentum through their switches."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from berthcli.integrate import assembled
from berthcli.integrate.scipy_adapter import Modes, integrate_modes
from berthcli.io.config import load_scenario
from berthcli.io.param_files import load_params
from berthcli.io.traces import read_trace
from berthcli.models import extended as ext
from berthcli.models import jaws as jm
from berthcli.models.assembly import compose, from_jaws, servicer_of_extended
from berthcli.models.params import BREAKAWAY, SLIP, STICK
from berthcli.simulation import setup
from tests.conftest import assert_bundle_is_reference

ROOT = Path(__file__).resolve().parents[2]
BASE = load_scenario(ROOT / "configs/paper_1mms.toml")
FREE = replace(BASE, contact=replace(BASE.contact, penetration="model"))
JOINT = FREE.with_params(load_params(ROOT / "configs/calibrated_extended_joint.toml"))
# the friction levers following the jaws' turn ([friction] levers, docs/models.md)
TURNED = replace(JOINT, friction=replace(JOINT.friction, levers="turned"))
MB1 = read_trace(ROOT / "reference_data/mb_1mms.csv")
FLIP = np.diag([-1.0, -1.0, 1.0])  # servicer b faces servicer a: its clamp normal is -x


@pytest.fixture(scope="module")
def problem():
    """The free-running model on the bundled 1 mm/s case (as tests/unit/test_free_running.py)."""
    return setup(JOINT, MB1, model="extended").problem


@pytest.fixture(scope="module")
def turned():
    """The same with the friction levers turned by the jaws (u' = -1/l along y, u = 0)."""
    return setup(TURNED, MB1, model="extended").problem


def either(request, levers: str):
    """The bundled problem with the grasp pose's friction levers or the turned ones."""
    return request.getfixturevalue("problem" if levers == "pose" else "turned")


def grasp_limits(p: np.ndarray, limit: str) -> np.ndarray:
    """The bundled vector (no torsional limit), or with mu_t = 4 mm in the pads' cone (the
    slip sigma as states) or about x alone."""
    if limit == "none":
        return p
    q = p.copy()
    q[jm.TORSION], q[jm.CONE] = 0.004, 1.0 if limit == "cone" else 0.0
    return q


def random_states(rng: np.random.Generator, y0: np.ndarray, n: int) -> np.ndarray:
    """States about the start: displacements ~1 um, velocities and the jaws' rates ~0.1 mm/s,
    a slip sigma ~1e-5 rad."""
    y = y0 + rng.normal(scale=1e-6, size=(n, y0.size))
    y[:, 18:36] += rng.normal(scale=1e-4, size=(n, 18))
    y[:, jm.SD : jm.SD + 2] += rng.normal(scale=1e-4, size=(n, 2))
    y[:, jm.SIGMA :] = rng.normal(scale=1e-5, size=(n, 3))
    return y


@pytest.mark.parametrize("limit", ["none", "cone", "torsion"])
@pytest.mark.parametrize("mode", [STICK, SLIP, BREAKAWAY])
def test_the_bundled_composition_with_jaws_is_the_free_running_model(problem, limit, mode):
    """Right-hand side (43 states) and the two switch functions, to 1e-12."""
    p = grasp_limits(problem.p, limit)
    a = from_jaws(p)
    assert a.n_state == jm.N_STATE
    for y in random_states(np.random.default_rng(mode), problem.y0, 20):
        assert_as_the_model(a, p, y, mode)


def assert_as_the_model(a, p, y, mode):
    """The composition's right-hand side and switch functions at ``y`` are the one-grasp
    free-running model's, to 1e-12."""
    v0 = np.array([1e-5, 2e-5, -1e-5])
    dy = np.empty(jm.N_STATE)
    jm.rhs(y, p, mode, dy)
    dy_a, _ = a.rhs(y, np.array([mode]), np.zeros(1), np.zeros(1))
    np.testing.assert_allclose(dy_a, dy, rtol=1e-12, atol=1e-13 * np.abs(dy).max())
    g = np.array(jm.switch_values(mode, y, p, *v0))
    g_a = a.switch_values(np.array([mode]), y, np.zeros(1), np.zeros(1), v0[None])[0]
    np.testing.assert_allclose(g_a, g, rtol=1e-12, atol=1e-13 * np.abs(g).max())


def test_the_bundled_composition_with_jaws_resets_and_picks_modes_as_the_model(problem):
    """The stick reset (the jaws respond through the coupled mass matrix) and the band's mode;
    the momentum is the jaws model's, and the reset keeps it."""
    p = problem.p
    a = from_jaws(p)
    for y in random_states(np.random.default_rng(7), problem.y0, 20):
        y_jaws, y_asm = y.copy(), y.copy()
        mode = jm.enter_band(y_jaws, p)
        modes = a.enter_band(y_asm, np.array([SLIP]), [0], np.zeros(1), np.zeros(1))
        assert modes[0] == mode
        np.testing.assert_allclose(y_asm, y_jaws, rtol=1e-12, atol=1e-14)
        for state in (y, y_asm):
            lin, ang = jm.momentum(state[None], p)
            lin_a, ang_a = a.momentum(state)
            np.testing.assert_allclose(lin_a, lin[0], rtol=1e-12, atol=1e-15)
            moved = ang[0] + np.cross(p[ext.R2 : ext.R2 + 3], lin[0])
            np.testing.assert_allclose(ang_a, moved, rtol=1e-12, atol=1e-15)
        for before, after in zip(a.momentum(y), a.momentum(y_asm), strict=True):
            np.testing.assert_allclose(after, before, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("levers", ["pose", "turned"])
def test_the_bundled_composition_with_jaws_runs_as_the_free_running_model(request, levers):
    """One scipy solver (DOP853) on both over 5 ms, through the slip-to-stick switch: the same
    steps and switch, and the states apart by what the solver's arithmetic leaves (measured:
    2e-19 m, 3e-16 m/s, the jaws' rates 1.8e-15 m/s of 4e-3)."""
    import scipy.integrate

    pr = either(request, levers)
    t = pr.t[:51]
    tol = {"rtol": 1e-10, "atol": 1e-13}
    ref = integrate_modes(scipy.integrate.DOP853,
                          Modes(jm.BUNDLE, pr.p, pr.y0, pr.pen_t, pr.pen_d, pr.pen_r),
                          pr.y0, t, **tol)
    run = assembled.simulate(from_jaws(pr.p), [None], pr.y0, t, **tol)
    assert run.stats["steps"] == ref.stats["steps"]
    assert len(run.switches) == len(ref.switches) >= 1
    for (t_a, *modes_a), (t_j, *modes_j) in zip(run.switches, ref.switches, strict=True):
        assert modes_a == modes_j
        assert abs(t_a - t_j) < 1e-12
    for cols in (slice(0, 18), slice(18, 36), slice(36, 38), slice(38, 40)):
        size = np.abs(ref.y[:, cols]).max()
        assert np.abs(run.y[:, cols] - ref.y[:, cols]).max() <= 1e-12 * size


# -- two servicers with free-running grasps ------------------------------------------------
def two_servicers(p: np.ndarray, capture_b: float):
    """The bundled servicer (a) and its copy turned half a turn about z on the target's far
    side (b, grasp frame FLIP), both grasps with the bundled jaws; b's jaws close at
    ``capture_b`` (s after t0)."""
    turned = p.copy()
    for start in (ext.B1, ext.A3, ext.R3, ext.R2):
        turned[start : start + 3] = FLIP @ p[start : start + 3]

    def jawed(s, capture):
        return replace(s, grasp=replace(s.grasp, net_normal=True, jaws=p.copy(),
                                        capture=capture))

    return compose([jawed(servicer_of_extended(p, "a"), 0.0),
                    jawed(servicer_of_extended(turned, "b", FLIP), capture_b)],
                   float(p[ext.M2]), p[ext.I2 : ext.I2 + 3])


def moving_start(a) -> np.ndarray:
    """Every body moving (servicers approach the target at a few mm/s, the end-effectors slip
    on the bars), the jaws at rest at their preload's equilibrium."""
    y0 = np.zeros(a.n_state)
    v = {0: (1e-3, 2e-3, 1e-3), 1: (-1e-3, -2.5e-3, 5e-4), 2: (2e-4, 1e-4, -3e-4),
         3: (-2e-3, 1e-3, -1e-3), 4: (1e-3, -1e-3, 2e-3)}
    for b, vel in v.items():
        a.u(y0, b)[:] = vel
    a.w(y0, 2)[:], a.w(y0, 3)[:] = (1e-4, -2e-4, 5e-5), (3e-4, -1e-4, 2e-4)
    return y0


@pytest.fixture(scope="module")
def two_jawed(problem):
    """Two servicers with jaws over 5 ms (b's close at 1 ms): the composition, its start, times
    and the reference form's run (scipy DOP853, rtol 1e-9)."""
    a = two_servicers(problem.p, 1e-3)
    y0 = moving_start(a)
    t = np.linspace(0.0, 0.005, 51)
    return a, y0, t, assembled.simulate(a, [None, None], y0, t, rtol=1e-9, atol=1e-13)


def assert_momentum_kept(a, rows: np.ndarray) -> None:
    lin0, ang0 = a.momentum(rows[0])
    for y in rows[1:]:
        lin, ang = a.momentum(y)
        np.testing.assert_allclose(lin, lin0, atol=1e-12 * np.abs(lin0).max())
        np.testing.assert_allclose(ang, ang0, atol=1e-12 * np.abs(ang0).max())


def test_two_servicers_with_jaws_conserve_momentum_through_their_switches(two_jawed):
    """Every body moving; b's jaws open under the pads' push until their actuators close them
    at 1 ms: both grasps stick and slip, the jaws move, and the momentum stays (measured
    3.8e-15 and 1.9e-15 of the largest component)."""
    a, _, _, run = two_jawed
    assert a.n_state == 12 * 5 + 2 * 7
    codes = [(m0, m1) for _, m0, m1 in run.switches]
    for g in range(2):  # each grasp changes its mode
        assert any(assembled.decode(m0, 2)[g] != assembled.decode(m1, 2)[g] for m0, m1 in codes)
    assert np.ptp(run.y[:, 60:64], axis=0).min() > 1e-6  # every jaw moves (m)
    assert a.jaw_clamps(run.y[10], 1) == (0.0, 0.0)  # b's pads open before its capture
    assert_momentum_kept(a, run.y)


# -- the compiled bundle (models/assembly_kernel.py) ---------------------------------------
@pytest.mark.parametrize("limit", ["none", "cone"])
def test_the_compiled_right_hand_side_with_jaws_is_the_reference_forms(problem, limit):
    """Two servicers with jaws, every pair of modes, before and after b's capture."""
    from berthcli.models import assembly_kernel as ak

    a = two_servicers(grasp_limits(problem.p, limit), 1e-3)
    bundle, p, *_ = assembled.compiled_inputs(a, [None, None], 0.0)
    assert ak.bundle(5, 2, 2) is bundle and bundle.n_state == a.n_state
    system = assembled.AssembledSystem(a, [None, None])
    aux = np.zeros(bundle.n_aux)
    rng = np.random.default_rng(5)
    for _ in range(4):
        y = rng.normal(scale=1e-6, size=a.n_state)
        y[30:60] *= 100.0
        y[64:68] *= 100.0
        y[68:] = rng.normal(scale=1e-5, size=6)
        for tau in (5e-4, 0.0123):  # before and after b's capture
            assert_bundle_is_reference(bundle, p, aux, system, y, tau)
    watched = np.isfinite(bundle.tolerances(p, 1e-10)[68:])
    assert watched.all() == (limit == "cone") and watched.any() == (limit == "cone")


@pytest.mark.parametrize("levers", ["pose", "turned"])
def test_the_compiled_bundled_composition_with_jaws_is_the_jaws_kernels_run(request, levers):
    """Through the one driver, the bundled composition with jaws (the driver's table [t0, t1]
    as the free-running model's) and jaws.BUNDLE take the same steps, rejections and switch,
    with the same tolerances and rate estimate; the states agree to 1e-12 of each block's size
    (positions, rotations, velocities, rates, the jaws' s and s'; measured at most 7.9e-13,
    the jaws' rates, 2e-15 the positions)."""
    from berthcli.integrate import driver

    pr = either(request, levers)
    a = from_jaws(pr.p)
    bundle, p, pen_t, pen_d, pen_r = assembled.compiled_inputs(a, [None], pr.t[0], pr.pen_t)
    np.testing.assert_array_equal(bundle.tolerances(p, 1e-10),
                                  jm.absolute_tolerances(pr.p, 1e-10))
    assert bundle.stiffest_rate(p)[1] == jm.stiffest_rate(pr.p)[1]  # the pad mode
    for tol in ({"rtol": 1e-6, "atol": 1e-10}, {"rtol": 1e-9, "atol": 1e-13}):
        y, stats = driver.run(p, pr.y0, pr.t, pen_t, pen_d, pen_r, model=bundle, **tol)
        ref, ref_stats = driver.run(pr.p, pr.y0, pr.t, pr.pen_t, pr.pen_d, pr.pen_r,
                                    model="jaws", **tol)
        for key in ("steps", "rejected", "switches"):
            assert stats[key] == ref_stats[key]
        for cols in (*(slice(9 * b, 9 * b + 9) for b in range(4)), slice(36, 38),
                     slice(38, 40)):
            size = np.abs(ref[:, cols]).max()
            assert np.abs(y[:, cols] - ref[:, cols]).max() <= 1e-12 * size
        np.testing.assert_array_equal(y[:, 40:], 0.0)  # no cone: sigma stays


def test_the_compiled_two_servicers_with_jaws_run_is_the_reference_run(problem, two_jawed):
    """The driver (Dormand-Prince 5(4)) against scipy's DOP853 on the reference form, both at
    rtol 1e-9: the same switches; measured 6.5e-12 m, 5.9e-8 m/s (of 0.06), the jaws' rates
    5e-7 m/s (of 0.3: b's jaws close hard at their capture); momentum kept."""
    from berthcli.integrate import driver

    a, y0, t, ref = two_jawed
    bundle, p, pen_t, pen_d, pen_r = assembled.compiled_inputs(a, [None, None], 0.0, t[[0, -1]])
    y, stats = driver.run(p, y0, t, pen_t, pen_d, pen_r, model=bundle, rtol=1e-9, atol=1e-13)
    assert stats["switches"] == len(ref.switches) >= 2
    err = np.abs(y - ref.y).max(axis=0)
    assert err[:30].max() < 5e-11 and err[60:64].max() < 5e-10  # m, rad
    assert err[30:60].max() < 5e-7 and err[64:68].max() < 5e-6  # m/s, rad/s
    assert_momentum_kept(a, y)


def test_a_grasp_with_jaws_needs_no_table_and_a_proper_frame(problem):
    a = from_jaws(problem.p)
    with pytest.raises(ValueError, match="a table with jaws, or none without"):
        assembled.AssembledSystem(a, [(1.0, 0.0, 1.0, 0.0, np.zeros(2), np.zeros((2, 2)),
                                       np.zeros((2, 2)))])
    s = servicer_of_extended(problem.p)
    mirrored = replace(s, grasp=replace(s.grasp, jaws=problem.p, axes=np.diag([-1.0, 1, 1])))
    with pytest.raises(ValueError, match="not a right-handed orthonormal frame"):
        compose([mirrored], 500.0, np.ones(3))


# -- the cooperative scenario free-running (configs/coop.toml, penetration = "model") -------
def coop_free(case: str, duration: float, scramble: bool = False):
    """configs/coop.toml free-running on the bundled case's trace: (model, case, assembly,
    states); ``scramble``: every clamp channel after the first sample replaced by noise."""
    from berthcli.fit import coop
    from berthcli.integrate import driver
    from berthcli.io.coop_model import load_coop_model
    from berthcli.io.traces import Trace

    model = load_coop_model(ROOT / "configs/coop.toml").free_running()
    tr = read_trace(ROOT / f"reference_data/coop_{case}_long.csv")
    if scramble:
        data = {c: v.copy() for c, v in tr.data.items()}
        rng = np.random.default_rng(16)
        for c in data:
            if c.startswith(("fn_", "pen_")):
                data[c][1:] = rng.normal(1.0, 0.5, data[c].size - 1) * (abs(data[c][0]) + 1e-6)
        tr = Trace(data, tr.meta, tr.path)
    run = coop.case_of(model, tr, duration)
    a = coop.assembly_of(model, run.captures)
    bundle, p, pen_t, pen_d, pen_r = coop.compiled_inputs(a, run)
    y, _ = driver.run(p, run.y0, run.t, pen_t, pen_d, pen_r, rtol=model.rtol, atol=model.atol,
                      max_step=model.max_step, model=bundle)
    return model, run, a, y


def test_the_bundled_composition_with_jaws_records_the_whole_end_effector(problem):
    """Its channels are the jaws model's 18 (the ee's the whole end-effector's centre of mass,
    which the jaws move), exactly."""
    a = from_jaws(problem.p)
    ys = random_states(np.random.default_rng(3), problem.y0, 5)
    np.testing.assert_array_equal(a.channels(ys), jm.channels(problem.p, ys))


@pytest.mark.parametrize("case", ["a", "b"])
def test_free_running_starts_where_the_trace_does(case):
    """At t0 every recorded point is at its place moving as the trace's first sample, and each
    grasp's pads have the first sample's penetrations and rates (B's in case b: touching,
    open, before its capture)."""
    from berthcli.fit import coop
    from berthcli.io.coop_model import load_coop_model

    model = load_coop_model(ROOT / "configs/coop.toml").free_running()
    tr = read_trace(ROOT / f"reference_data/coop_{case}_long.csv")
    run = coop.case_of(model, tr, 0.025)
    a = coop.assembly_of(model, run.captures)
    nb = a.n_bodies
    channels = a.channels(run.y0[None])[0]
    assert np.abs(channels[: 3 * nb]).max() < 1e-18  # m
    np.testing.assert_allclose(channels[3 * nb :], run.reference[0, 3 * nb :], rtol=0,
                               atol=1e-15)  # m/s, of 2.5e-3
    for i, s in enumerate(model.servicers):
        _, pen, rate = a.jaw_channels(run.y0[None], i)
        first = tr.grasp_channels(s.grasp)
        np.testing.assert_allclose(pen[0], first["pen"][0], rtol=0, atol=1e-15)  # of 4.8e-6
        np.testing.assert_allclose(rate[0], first["pen_rate"][0], rtol=0, atol=1e-15)


def test_free_running_reads_no_clamp_channel_after_the_first_sample():
    _, _, a, y = coop_free("a", 0.025)
    _, _, _, y_scrambled = coop_free("a", 0.025, scramble=True)
    np.testing.assert_array_equal(y, y_scrambled)
    assert np.ptp(y[:, 60:64], axis=0).min() > 1e-8  # the jaws move (m)
    assert_momentum_kept(a, y)


def test_a_grasp_captured_later_closes_as_the_multibody_one():
    """coop_c: B's jaws are free (no actuator torque) until its capture at 0.25 s, then close
    on the bar with the 150 N preload; the model's own clamp forces follow MuJoCo's: below
    0.1 N before (measured 0.024 N, MuJoCo's 0.031 N: the bar pushes a free jaw), within 6 N
    1 ms after the capture (a 150 N step; measured 4.7 N with the grasps' cone and the
    free-running calibration, 2.4 N before) and within 1 N from 2 ms after to 0.5 s."""
    _, run, a, y = coop_free("c", 0.5)
    assert run.captures["b"] == pytest.approx(0.25)
    force = a.jaw_channels(y, 1)[0]
    ref = read_trace(ROOT / "reference_data/coop_c_long.csv").grasp_channels("b")["fn"]
    ref = ref[: run.t.size]
    t = run.t - run.t[0]
    before, soon, after = t < 0.25, np.isclose(t, 0.251), t >= 0.252
    assert np.abs(force[before]).max() < 0.1 and np.abs(ref[before]).max() < 0.1
    assert np.abs(force[soon] - ref[soon]).max() < 6.0
    assert np.abs(force[after] - ref[after]).max() < 1.0


def test_an_open_grasp_slips_freely_so_its_couple_starts_at_the_capture():
    """coop_c: until B's capture (0.25 s) its jaws are open and carry no couple, so its slider
    follows the twist (sigma_x equals the ee's rotation about the clamp normal relative to the
    target's, to 1e-9 of it: measured ~2e-4 rad by 0.25 s); from the capture on the couple acts
    on the twist since then, as the pads close on the bar where it is (docs/models.md)."""
    model, run, a, y = coop_free("c", 0.3)
    nb, nj = a.n_bodies, a.n_jawed
    names = [b.name for b in a.bodies]
    axes = np.asarray(next(s for s in model.servicers if s.name == "b").axes)

    def rotation(body):
        i = names.index(body)
        return y[:, 3 * nb + 3 * i : 3 * nb + 3 * i + 3] @ axes.T  # in B's grasp frame

    twist = (rotation("ee_b") - rotation("target"))[:, 0]
    sigma = y[:, 12 * nb + 4 * nj + 3]  # grasp b's slip about x
    t = run.t - run.t[0]
    open_ = t < 0.25
    assert np.abs(twist[open_]).max() > 1e-5
    assert np.abs(sigma[open_] - twist[open_]).max() <= 1e-9 * np.abs(twist[open_]).max()
    at = np.argmax(t >= 0.25)  # the capture: the elastic twist starts from (nearly) zero
    assert abs(twist[at] - sigma[at]) <= 1e-3 * abs(twist[at])


# -- the jaws swung: the friction levers turned, u(s) = u + u' s (models/grasp.py) ----------
SWING = 4e-4  # m of closing, as MuJoCo's coop_c swings servicer A's jaws (~5 mrad)


def pad_gap(x: float, a, y: np.ndarray, i: int, jj: int, pen: float) -> float:
    """Grasp i's jaw jj's penetration with its closing at x, less ``pen``."""
    trial = y.copy()
    s = a.jaw_state(y, i)
    s[jj] = x
    a.set_jaws(trial, i, s[:2], s[2:4])
    return a.jaw_channels(trial[None], i)[1][0, jj] - pen


def swung(a, y: np.ndarray) -> np.ndarray:
    """``y`` with every grasp's ee moved SWING along its clamp normal relative to the target
    (towards sx) and its jaws closed on the bar there: s_sx ~ +SWING, s_dx ~ -SWING, each pad's
    penetration (so its force) as in ``y``, solved jaw by jaw."""
    from scipy.optimize import brentq

    out = y.copy()
    for i, g in enumerate(a.grasps):
        pen = a.jaw_channels(y[None], i)[1][0]
        a.q(out, g.ee)[:] += np.asarray(g.axes, float).T @ np.array([-SWING, 0.0, 0.0])
        for jj in range(2):
            s = a.jaw_state(out, i)
            s[jj] = brentq(pad_gap, s[jj] - 4 * SWING, s[jj] + 4 * SWING,
                           args=(a, out, i, jj, pen[jj]), xtol=1e-16)
            a.set_jaws(out, i, s[:2], s[2:4])
    return out


def swinging_start(a) -> np.ndarray:
    """The two servicers moving (:func:`moving_start`), their jaws swung and swinging (s' ~3
    mm/s, opposite, as the bundled start's), then stopped on the bars (both grasps' joint
    stick reset)."""
    y = swung(a, moving_start(a))
    for i in range(2):
        a.set_jaws(y, i, a.jaw_state(y, i)[:2], np.array([3e-3, -2e-3]) * (1 - 2 * i))
    return a.stick_reset(y, [0, 1])


def test_swung_jaws_turn_the_levers_of_the_one_grasp_model(turned):
    """At s ~ 4e-4 (the bundled jaws' levers u are 0, their turn u' = -1/l: the turned lever
    is the whole term) the bundled composition's right-hand side and switch functions are
    the free-running model's, to 1e-12, in every mode."""
    p = turned.p
    a = from_jaws(p)
    base = swung(a, turned.y0)
    assert np.abs(np.abs(base[jm.S : jm.S + 2]) - SWING).max() < 0.1 * SWING
    for mode in (STICK, SLIP, BREAKAWAY):
        for y in random_states(np.random.default_rng(11 + mode), base, 5):
            y[jm.S : jm.S + 2] = base[jm.S : jm.S + 2]
            assert_as_the_model(a, p, y, mode)


def test_a_stuck_grasp_stays_still_while_its_jaws_swing(turned):
    """Both grasps stuck, their jaws swung and swinging (s' up to 0.1 m/s): each contact
    point's tangential velocity J(s) v stays at what the solver leaves (< 1e-12 m/s; measured
    3.5e-16) over 2 ms, where the levers at the grasp pose (the constant Jacobian) would
    read up to 5.6e-4 m/s (the turned levers' u(s) s' / 2, and the bias u' s'^2 / 2 that
    holds it still); the momentum is kept."""
    import scipy.integrate

    a = two_servicers(turned.p, 0.0)
    y0 = swinging_start(a)
    t = np.linspace(0.0, 0.002, 21)
    modes = np.array([STICK, STICK])
    run = scipy.integrate.solve_ivp(
        lambda _, y: a.rhs(y, modes, np.zeros(2), np.zeros(2), 0.001)[0], (0.0, t[-1]), y0,
        method="DOP853", t_eval=t, rtol=1e-11, atol=1e-14)
    assert run.success
    ys = run.y.T
    for i in range(2):
        still = np.array([a.contact_velocity(y, i)[1:] for y in ys])
        fixed_levers = np.array([a._jac[i][1:] @ a.velocities(y) for y in ys])
        assert np.abs(fixed_levers).max() > 5e-6  # m/s: what the turned levers carry
        assert np.abs(still).max() < 1e-12
        assert np.ptp(ys[:, 60 + 2 * i : 62 + 2 * i], axis=0).min() > 1e-7  # m: they swing
    assert_momentum_kept(a, ys)


def test_the_compiled_bundle_turns_the_levers_as_the_reference_form(turned):
    """At swung jaws (two servicers, both captured): the compiled right-hand side and switch
    function in every pair of modes, and the joint stick reset, are the reference form's."""
    from berthcli.models import assembly_kernel as ak

    a = two_servicers(turned.p, 0.0)
    bundle, p, *_ = assembled.compiled_inputs(a, [None, None], 0.0)
    system = assembled.AssembledSystem(a, [None, None])
    aux = np.zeros(bundle.n_aux)
    base = swinging_start(a)
    rng = np.random.default_rng(17)
    for _ in range(3):
        y = base.copy()
        y[30:60] += rng.normal(scale=1e-4, size=30)
        y[64:68] += rng.normal(scale=2e-3, size=4)
        assert_bundle_is_reference(bundle, p, aux, system, y, 0.001)
        stopped = y.copy()
        ak._stop(stopped, p, aux, 3, 0)
        np.testing.assert_allclose(stopped, a.stick_reset(y, [0, 1]), rtol=1e-12, atol=1e-16)
        for i in range(2):
            assert np.abs(a.contact_velocity(stopped, i)[1:]).max() < 1e-16
