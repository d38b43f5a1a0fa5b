"""The LPM composed of bodies and couplings (berthcli/models/assembly.py, docs/models.md
"Assembly"): the bundled composition is the extended model, and two servicers on one target
conserve momentum and hold both grasps' stick jointly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from berthcli.integrate import assembled
from berthcli.integrate.scipy_adapter import Modes, integrate_modes
from berthcli.io.config import load_scenario
from berthcli.io.traces import read_trace
from berthcli.models import extended as ext
from berthcli.models.assembly import (
    ArmCoupling,
    Assembly,
    Body,
    GraspCoupling,
    compose,
    from_extended,
    servicer_of_extended,
)
from berthcli.models.params import BREAKAWAY, SLIP, STICK, ExtendedArm
from berthcli.simulation import setup
from tests.conftest import assert_bundle_is_reference

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = load_scenario(ROOT / "configs/paper_1mms.toml")
FREE = load_scenario(ROOT / "configs/free_running.toml")
MB = read_trace(ROOT / "reference_data/mb_1mms.csv")
ARM = ExtendedArm.of(K_t=(8e4, 2.5e5, 6e4), C_t=(300.0, 2.0e3, 900.0),
                     K_r=(1.2e4, 3.0e3, 6.0e3), C_r=(40.0, 5.0, 60.0),
                     K_g=(1e3, 2e3, 3e3), C_g=(4.0, 5.0, 6.0))
MATRIX = ExtendedArm.of(K_scale=(0.8, 1.2, 0.5, 1.5, 0.9, 1.1),
                        C_scale=(1.0, 0.7, 1.3, 0.6, 1.0, 2.0), K_g=(1e3, 2e3, 3e3),
                        C_g=(4.0, 5.0, 6.0))


def extended_problem(arm: ExtendedArm = ARM):
    """The extended model on the bundled 1 mm/s trace, its clamps from the trace."""
    scenario = FREE if arm.matrix else SCENARIO  # the matrix arm's prior is the MJCF's
    return setup(scenario, MB, model="extended", extended_arm=arm,
                 penetration="trace").problem


def random_states(rng: np.random.Generator, n: int, size: int) -> np.ndarray:
    y = rng.normal(scale=1e-5, size=(n, size))
    y[:, size // 2:] *= 100.0
    return y


@pytest.mark.parametrize("arm", [ARM, MATRIX], ids=["diagonal", "matrix"])
@pytest.mark.parametrize("mode", [STICK, SLIP, BREAKAWAY])
def test_the_bundled_composition_is_the_extended_right_hand_side(arm, mode):
    p = extended_problem(arm).p
    a = from_extended(p)
    for y in random_states(np.random.default_rng(mode), 20, 36):
        dy = np.empty(36)
        req = ext.rhs(y, p, mode, 300.0, 7.0, dy)
        dy_a, req_a = a.rhs(y, np.array([mode]), np.array([300.0]), np.array([7.0]))
        np.testing.assert_allclose(dy_a, dy, rtol=1e-12, atol=1e-13 * np.abs(dy).max())
        np.testing.assert_allclose(req_a[0], req, rtol=1e-12, atol=1e-13 * np.abs(req).max())


def test_the_bundled_composition_resets_and_picks_modes_as_the_extended_model():
    p = extended_problem().p
    a = from_extended(p)
    for y in random_states(np.random.default_rng(7), 20, 36):
        y_ext, y_asm = y.copy(), y.copy()
        mode = ext.enter_band(y_ext, p, 30.0, 7.0)
        modes = a.enter_band(y_asm, np.array([SLIP]), [0], np.array([30.0]), np.array([7.0]))
        assert modes[0] == mode
        np.testing.assert_allclose(y_asm, y_ext, rtol=1e-12, atol=1e-14)
        l0, h0 = a.momentum(y)
        l1, h1 = a.momentum(y_asm)  # the reset is an internal impulse
        np.testing.assert_allclose(l1, l0, atol=1e-12 * np.abs(l0).max())
        np.testing.assert_allclose(h1, h0, atol=1e-12 * np.abs(h0).max())


def test_the_bundled_composition_runs_as_the_extended_model():
    """One scipy solver on both, through the slip-to-stick switch: the switch at the same
    instant and the runs apart by what the solver's tolerance leaves (as the extended model's
    compiled kernel is apart from the same solver on it)."""
    import scipy.integrate

    pr = extended_problem()
    t = pr.t[:51]  # 5 ms: the slip ends 0.13 ms after t0
    tol = {"rtol": 1e-10, "atol": 1e-13}
    ref = integrate_modes(scipy.integrate.DOP853,
                          Modes(ext.BUNDLE, pr.p, pr.y0, pr.pen_t, pr.pen_d, pr.pen_r),
                          pr.y0, t, **tol)
    law = ext.BUNDLE.clamp_law(pr.p)
    run = assembled.simulate(from_extended(pr.p), [(*law, pr.pen_t, pr.pen_d, pr.pen_r)],
                             pr.y0, t, **tol)
    assert len(run.switches) == len(ref.switches) >= 1
    for (t_a, *modes_a), (t_e, *modes_e) in zip(run.switches, ref.switches, strict=True):
        assert modes_a == modes_e
        assert abs(t_a - t_e) < 1e-12
    err = np.abs(run.y - ref.y).max(axis=0)
    assert err[:18].max() < 5e-13  # m, rad (measured 4.9e-14)
    assert err[18:].max() < 1e-9  # m/s, rad/s (measured 1.1e-10; 1.8e-8 at rtol 1e-9)


# -- two servicers on one target -----------------------------------------------------------
FLIP = np.diag([-1.0, -1.0, 1.0])  # servicer b faces servicer a: its clamp normal is -x


def cooperative(mu_s: float = 0.5) -> Assembly:
    """Servicers a (y < 0) and b (y > 0), each with an arm and a grasp on the target's two
    bars, 0.7 m either side of its centre; couplings' points coincide at t0."""
    r_a, r_b = np.array([0.0, -0.7, 0.0]), np.array([0.0, 0.7, 0.0])
    ee_a, ee_b = np.array([0.0, 0.13, 0.0]), np.array([0.0, -0.11, 0.02])
    wrist_a, wrist_b = np.array([0.0, -0.12, 0.0]), np.array([0.05, 0.15, 0.0])
    base_a, base_b = np.array([0.0, 1.05, 0.0]), np.array([0.0, -0.95, 0.1])
    c_ee_a, c_ee_b = r_a - ee_a, r_b - ee_b
    bodies = [Body("servicer_a", 1500.0, np.array([1000.0, 1000.0, 1000.0]),
                   c_ee_a + wrist_a - base_a),
              Body("servicer_b", 1200.0, np.array([700.0, 800.0, 900.0]),
                   c_ee_b + wrist_b - base_b),
              Body("target", 500.0, np.array([83.3, 83.3, 83.3])),
              Body("ee_a", 14.0, np.array([0.05, 0.04, 0.06]), c_ee_a),
              Body("ee_b", 12.0, np.array([0.04, 0.05, 0.05]), c_ee_b)]
    k = np.diag([8e4, 2.5e5, 6e4, 1.2e4, 3.0e3, 6.0e3])
    c = np.diag([300.0, 2.0e3, 900.0, 40.0, 5.0, 60.0])
    k_b = 0.5 * (k + np.roll(k, 1, axis=1) * 0.1)
    k_b = 0.5 * (k_b + k_b.T)
    arms = [ArmCoupling("a", 0, base_a, 3, wrist_a, k, c),
            ArmCoupling("b", 1, base_b, 4, wrist_b, k_b, 0.8 * c)]
    grasps = [GraspCoupling("a", 3, ee_a, 2, r_a, mu_s, 0.3, 1e-5, K_g=np.array([1e3, 2e3, 3e3]),
                            C_g=np.array([4.0, 5.0, 6.0])),
              GraspCoupling("b", 4, ee_b, 2, r_b, mu_s, 0.3, 1e-5, K_g=np.array([8e2, 1e3, 2e3]),
                            C_g=np.array([3.0, 4.0, 5.0]), axes=FLIP)]
    return Assembly(bodies, arms, grasps)


def clamp_tables(t: np.ndarray, phase: float) -> tuple:
    """A 150 N preload per clamp with a small oscillation of each clamp's penetration: any
    internal forcing, for the conservation tests."""
    k = 3.3e7
    wobble = 2e-7 * np.sin(2 * np.pi * 200.0 * t + phase)
    pen = np.column_stack([150.0 / k + wobble, 150.0 / k - 0.5 * wobble])
    rate = np.gradient(pen, t, axis=0)
    return (k, 2.0, k, 2.0, t, pen, rate)


def initial_state(a: Assembly) -> np.ndarray:
    """Every body moving: servicers approach the target at a few mm/s, the end-effectors
    slipping on the bars."""
    y = np.zeros(a.n_state)
    v = {0: (1e-3, 2e-3, 1e-3), 1: (-1e-3, -2.5e-3, 5e-4), 2: (2e-4, 1e-4, -3e-4),
         3: (-2e-3, 1e-3, -1e-3), 4: (1e-3, -1e-3, 2e-3)}
    for b, vel in v.items():
        a.u(y, b)[:] = vel
    a.w(y, 2)[:] = (1e-4, -2e-4, 5e-5)
    return y


def test_two_grasps_stuck_together_keep_both_contacts_still():
    """The joint stick solve: with both grasps stuck the tangential relative accelerations of
    both contacts are zero, and neither grasp's alone would give that."""
    a = cooperative()
    rng = np.random.default_rng(3)
    for y in random_states(rng, 10, a.n_state):
        dy, req = a.rhs(y, np.array([STICK, STICK]), np.array([300.0, 280.0]),
                        np.array([5.0, -3.0]))
        acc = dy[a.n_state // 2:]
        for i in range(2):
            tangential = a._jac[i][1:] @ acc
            assert np.abs(tangential).max() < 1e-10 * np.abs(acc).max()
        assert np.abs(req).min() > 0.0


@pytest.fixture(scope="module")
def two_servicers():
    """Two servicers over 5 ms (both grasps slip, then stick, within it): the composition, its
    clamps, start state, times, and the reference form's run (scipy DOP853, rtol 1e-9)."""
    a = cooperative(mu_s=0.35)
    t = np.linspace(0.0, 0.005, 51)
    clamps = [clamp_tables(t, 0.0), clamp_tables(t, 1.0)]
    y0 = initial_state(a)
    return a, clamps, y0, t, assembled.simulate(a, clamps, y0, t, rtol=1e-9, atol=1e-13)


def assert_momentum_kept(a: Assembly, rows: np.ndarray) -> None:
    lin0, ang0 = a.momentum(rows[0])
    for y in rows[1:]:
        lin, ang = a.momentum(y)
        np.testing.assert_allclose(lin, lin0, atol=1e-12 * np.abs(lin0).max())
        np.testing.assert_allclose(ang, ang0, atol=1e-12 * np.abs(ang0).max())


def test_two_servicers_conserve_momentum_through_their_switches(two_servicers):
    a, _, _, _, run = two_servicers
    modes = {tuple(assembled.decode(m, 2)) for _, m, _ in run.switches}
    assert len(run.switches) >= 2 and len(modes) >= 2  # both grasps switch
    assert_momentum_kept(a, run.y)
    final = assembled.decode(run.switches[-1][2], 2)
    for i in np.flatnonzero(final == STICK):  # a grasp that ends stuck is still
        assert np.abs(a.contact_velocity(run.y[-1], i)[1:]).max() < 1e-5


def test_mode_codes_round_trip():
    for modes in ([STICK, STICK], [SLIP, BREAKAWAY], [BREAKAWAY, SLIP, STICK]):
        assert list(assembled.decode(assembled.encode(modes), len(modes))) == modes
    assert assembled.encode([STICK, STICK]) == STICK  # all stuck is the stick mode


def test_two_servicers_turned_half_a_turn_apart_move_as_mirror_images():
    """The bundled servicer and its copy turned 180 degrees about z on the target's far side
    (its offsets turned, its grasp frame FLIP): started as mirror images, they stay mirror
    images, and the target, pulled equally from both sides, does not move in x or y."""
    p = extended_problem().p
    turned = p.copy()
    for start in (ext.B1, ext.A3, ext.R3, ext.R2):
        turned[start : start + 3] = FLIP @ p[start : start + 3]
    a = compose([servicer_of_extended(p, "a"), servicer_of_extended(turned, "b", FLIP)],
                float(p[ext.M2]), p[ext.I2 : ext.I2 + 3])
    assert [b.name for b in a.bodies] == ["servicer_a", "servicer_b", "target", "ee_a", "ee_b"]
    y0 = np.zeros(a.n_state)
    for body, vel, spin in ((0, (1e-3, 2e-3, 1e-3), (0.0, 0.0, 1e-4)),
                            (3, (-2e-3, 1e-3, -1e-3), (2e-4, -1e-4, 3e-4))):
        a.u(y0, body)[:], a.w(y0, body)[:] = vel, spin
        a.u(y0, body + 1)[:], a.w(y0, body + 1)[:] = FLIP @ vel, FLIP @ spin
    a.u(y0, 2)[:] = (0.0, 0.0, 3e-4)
    t = np.linspace(0.0, 0.005, 51)
    table = clamp_tables(t, 0.0)
    run = assembled.simulate(a, [table, table], y0, t, rtol=1e-10, atol=1e-14)
    assert len(run.switches) >= 1
    scale = np.abs(run.y).max()
    for y in run.y:
        for block in (a.q, a.th, a.u, a.w):
            for first in (0, 3):  # servicer a and b, ee_a and ee_b
                np.testing.assert_allclose(block(y, first + 1), FLIP @ block(y, first),
                                           atol=1e-12 * scale)
            assert np.abs(block(y, 2)[:2]).max() < 1e-12 * scale  # the target's x and y


# -- the compiled bundle (models/assembly_kernel.py) ---------------------------------------
def compiled_run(a: Assembly, clamps: list[tuple], y0: np.ndarray, t: np.ndarray, **tol):
    from berthcli.integrate import driver

    bundle, p, pen_t, pen_d, pen_r = assembled.compiled_inputs(a, clamps, t[0])
    return driver.run(p, y0, t, pen_t, pen_d, pen_r, model=bundle, **tol)


def test_the_compiled_right_hand_side_and_switches_are_the_reference_forms():
    from berthcli.models import assembly_kernel as ak

    a = cooperative()
    t = np.linspace(0.0, 0.02, 201)
    clamps = [clamp_tables(t, 0.0), clamp_tables(t, 1.0)]
    bundle, p, *_ = assembled.compiled_inputs(a, clamps, 0.0)
    system = assembled.AssembledSystem(a, clamps)
    aux = np.zeros(bundle.n_aux)
    for y in random_states(np.random.default_rng(5), 4, a.n_state):
        assert_bundle_is_reference(bundle, p, aux, system, y, 0.0123)
    assert ak.bundle(5, 2) is bundle  # one bundle per size


def test_the_compiled_two_servicer_run_is_the_reference_run(two_servicers):
    a, clamps, y0, t, ref = two_servicers
    y, stats = compiled_run(a, clamps, y0, t, rtol=1e-9, atol=1e-13)
    assert stats["switches"] == len(ref.switches) >= 2
    err = np.abs(y - ref.y).max(axis=0)
    half = a.n_state // 2
    assert err[:half].max() < 5e-11 and err[half:].max() < 5e-7  # measured 5.8e-12, 4.8e-8
    assert_momentum_kept(a, y)


@pytest.mark.parametrize("arm", [ARM, MATRIX], ids=["diagonal", "matrix"])
def test_the_compiled_bundled_composition_is_the_extended_kernels_run(arm):
    """Through the one driver: the same steps, rejections and switches as the extended
    model's own bundle, and the same states to 1e-14 of each block's size (positions,
    rotations, velocities, rates) against its steps without the stick map (the composition has
    none); its stick map is the same step as a precomputed linear map, 5e-12 from those."""
    from berthcli.integrate import driver

    pr = extended_problem(arm)
    law = ext.BUNDLE.clamp_law(pr.p)
    unmapped = ext.BUNDLE._replace(linear_stick=False, name="extended_unmapped")
    for tol in ({"rtol": 1e-6, "atol": 1e-10}, {"rtol": 1e-9, "atol": 1e-13}):
        y, stats = compiled_run(from_extended(pr.p), [(*law, pr.pen_t, pr.pen_d, pr.pen_r)],
                                pr.y0, pr.t, **tol)
        for model, bar in ((unmapped, 1e-14), ("extended", 1e-11)):
            ref, ref_stats = driver.run(pr.p, pr.y0, pr.t, pr.pen_t, pr.pen_d, pr.pen_r,
                                        model=model, **tol)
            for key in ("steps", "rejected", "switches"):
                assert stats[key] == ref_stats[key]
            for block in range(4):
                cols = slice(9 * block, 9 * block + 9)
                size = np.abs(ref[:, cols]).max()
                assert np.abs(y[:, cols] - ref[:, cols]).max() <= bar * size
