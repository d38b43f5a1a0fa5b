"""The fixed-step scheme (berthcli/integrate/fixed.py) on the composed LPM with free-running
grasps (docs/models.md, "Assembly"): one grasp is the jaws model's fixed run, two servicers
stay near the adaptive driver's run, converge at RK4's order between switches and keep their
momentum."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from berthcli.api.coop_fixed import REFERENCE_ATOL
from berthcli.fit import coop
from berthcli.integrate import assembled, driver, fixed
from berthcli.io.config import load_scenario
from berthcli.io.coop_model import load_coop_model
from berthcli.io.param_files import load_params
from berthcli.io.traces import read_trace
from berthcli.models.assembly import from_jaws
from berthcli.simulation import setup

ROOT = Path(__file__).resolve().parents[2]
BASE = load_scenario(ROOT / "configs/paper_1mms.toml")
JOINT = replace(BASE, contact=replace(BASE.contact, penetration="model")).with_params(
    load_params(ROOT / "configs/calibrated_extended_joint.toml"))
TURNED = replace(JOINT, friction=replace(JOINT.friction, levers="turned"))  # docs/models.md
COOP = load_coop_model(ROOT / "configs/coop.toml").free_running()


@pytest.mark.parametrize(("case", "jaw_rates", "scenario"),
                         [("1mms", 1e-12, JOINT), ("3mms", 1e-11, JOINT),
                          ("1mms", 2e-12, TURNED)], ids=["1mms", "3mms", "1mms-turned"])
def test_one_free_running_grasp_is_the_jaws_models_fixed_run(case, jaw_rates, scenario):
    """The bundled composition with jaws (from_jaws) and jaws.BUNDLE at 1 ms / 10 substeps
    over 0.5 s: the same switch at the same substep, each block within 1e-12 of its size
    (measured 1.6e-14 u, 6.9e-14 w on 1 mm/s), the jaws' rates within ``jaw_rates`` (7.6e-13,
    6.0e-12 on 3 mm/s and 1.04e-12 with the levers turned: the pad mode's 1.4e4 1/s amplifies
    the rounding)."""
    pr = setup(scenario, read_trace(ROOT / f"reference_data/mb_{case}_long.csv"),
               model="extended").problem
    bundle, p, *_ = assembled.compiled_inputs(from_jaws(pr.p), [None], pr.t[0], pr.pen_t)
    y, stats = fixed.run(p, pr.y0, pr.t, 1e-3, 10, model=bundle)
    ref, ref_stats = fixed.run(pr.p, pr.y0, pr.t, 1e-3, 10, model="jaws")
    assert stats == ref_stats and stats["switches"] >= 1
    for cols, bound in [*((slice(9 * b, 9 * b + 9), 1e-12) for b in range(4)),
                        (slice(36, 38), 1e-12), (slice(38, 40), jaw_rates)]:
        size = np.abs(ref[:, cols]).max()
        assert np.abs(y[:, cols] - ref[:, cols]).max() <= bound * size
    np.testing.assert_array_equal(y[:, 40:], 0.0)  # no cone: sigma stays


@pytest.fixture(scope="module")
def coop_c():
    """configs/coop.toml free-running on coop_c's first 0.5 s (b captured at 0.25 s): the
    case, the assembly, the compiled inputs and the adaptive driver's run at rtol 1e-10."""
    run = coop.case_of(COOP, read_trace(ROOT / "reference_data/coop_c_long.csv"), 0.5)
    a = coop.assembly_of(COOP, run.captures)
    bundle, p, pen_t, pen_d, pen_r = coop.compiled_inputs(a, run)
    ref, stats = driver.run(p, run.y0, run.t, pen_t, pen_d, pen_r, rtol=1e-10, atol=REFERENCE_ATOL,
                            max_step=COOP.max_step, model=bundle)
    return run, a, bundle, p, ref, stats


def deformations(model, bodies, channels):
    """Each coupling's deformation (arm tip - root, grasp target - ee), (n, 3 per coupling)."""
    out = []
    for _, body, base in coop.couplings(model):
        i, j = bodies.index(body), bodies.index(base)
        out.append(channels[:, 3 * i : 3 * i + 3] - channels[:, 3 * j : 3 * j + 3])
    return np.hstack(out)


def test_two_servicers_free_running_stay_near_the_adaptive_run(coop_c):
    """1 ms / 10 substeps over 0.5 s, b's capture (its actuators' 150 N step) at 0.25 s inside
    it: the same two switches as the adaptive driver, the recorded points and the couplings'
    deformations within 1e-6 m at the communication points (measured 1.4e-7 m). From 5
    substeps the run is stable, at 4 it diverges: stiffest_rate's estimate (C_g,x / I of a's
    grasp, 3.1e4 1/s, h rate = 3.1 at 10) is above the composition's true fastest rate."""
    run, a, bundle, p, ref, stats = coop_c
    y, st = fixed.run(p, run.y0, run.t, 1e-3, 10, model=bundle)
    assert st["switches"] == stats["switches"] == 2
    comm = slice(0, None, 10)  # the trace's 0.1 ms samples at every 1 ms step
    got, want = a.channels(y[comm]), a.channels(ref[comm])
    nb = a.n_bodies
    assert np.abs(got[:, : 3 * nb] - want[:, : 3 * nb]).max() <= 1e-6
    bodies = [b.name for b in a.bodies]
    assert np.abs(deformations(COOP, bodies, got) - deformations(COOP, bodies, want)).max() <= 1e-6
    assert np.isfinite(fixed.run(p, run.y0, run.t, 1e-3, 5, model=bundle)[0]).all()
    assert not np.isfinite(fixed.run(p, run.y0, run.t, 1e-3, 4, model=bundle)[0]).all()


def test_between_switches_the_composition_converges_at_rk4s_order(coop_c):
    """From the adaptive run's state at 0.3 s (both grasps captured and stuck, no switch in the
    next 0.1 s), 20, 40 and 80 substeps of 1 ms against 1280: the largest error of any state
    relative to its size falls about 16x per halving (measured 19.6 and 17.8, order 4.3 and
    4.2, approaching 4 from above: at 10 substeps the grasps' cone slip is not yet
    asymptotic, 25x). Over the whole 0.5 s the switches, resolved to one substep, set the
    error instead."""
    run, _, _, _, ref, _ = coop_c
    a = coop.assembly_of(COOP)  # b captured before the window
    k = 3000  # t = 0.3 s
    t = run.t[k] + 1e-3 * np.arange(101)
    bundle, p, *_ = assembled.compiled_inputs(a, [None, None], t[0], t[[0, -1]])
    runs = {}
    for sub in (20, 40, 80, 1280):
        runs[sub], st = fixed.run(p, ref[k], t, 1e-3, sub, model=bundle)
        assert st["switches"] == 0
    size = np.abs(runs[1280]).max(axis=0)
    size[size == 0.0] = 1.0
    err = [(np.abs(runs[sub] - runs[1280]).max(axis=0) / size).max() for sub in (20, 40, 80)]
    assert 15.0 < err[0] / err[1] < 21.0 and 15.0 < err[1] / err[2] < 21.0


def test_the_free_composition_keeps_its_momentum_through_the_fixed_run(coop_c):
    """No external force: through both switches and b's capture the linear and angular
    momentum stay to rounding, 1e-12 of the largest component at every communication point
    (measured 5.3e-15 and 6.2e-15)."""
    run, a, bundle, p, _, _ = coop_c
    y, st = fixed.run(p, run.y0, run.t, 1e-3, 10, model=bundle)
    assert st["switches"] >= 2
    lin0, ang0 = a.momentum(y[0])
    for row in y[::10]:
        lin, ang = a.momentum(row)
        np.testing.assert_allclose(lin, lin0, rtol=0, atol=1e-12 * np.abs(lin0).max())
        np.testing.assert_allclose(ang, ang0, rtol=0, atol=1e-12 * np.abs(ang0).max())


def test_the_rig_loop_is_the_grid_run_with_a_capture_inside_a_substep():
    """advance() from Python (what a rig calls, tau = k * step) is run_fixed's state at every
    communication point, bit for bit, with b's capture at 1.55 ms: inside a substep, where
    the actuator's step is resolved to that substep; the capture shows (b's clamp forces are
    117 and 111 N at 2 ms, against 3e-4 N still open with a capture at 10 ms)."""
    run = coop.case_of(COOP, read_trace(ROOT / "reference_data/coop_c_long.csv"), 0.003)
    forces = []
    for capture in (1.55e-3, 1e-2):
        a = coop.assembly_of(COOP, {"a": 0.0, "b": capture})
        bundle, p, *_ = assembled.compiled_inputs(a, [None, None], run.t[0], run.t[[0, -1]])
        t = run.t[0] + 1e-3 * np.arange(4)
        y, _ = fixed.run(p, run.y0, t, 1e-3, 10, model=bundle)
        forces.append(a.jaw_channels(y, 1)[0])
        scheme = fixed.scheme(bundle)
        pp, aux = scheme.prepared(p, run.y0)
        state, k1, work = run.y0.copy(), np.empty(run.y0.size), np.empty((4, run.y0.size))
        mode = scheme.start(state, pp, aux, k1)
        for k in range(3):
            mode = scheme.advance(state, k1, pp, aux, mode, k * 1e-3, 1e-3, 10, work)
            np.testing.assert_array_equal(y[k + 1], state)
    assert np.abs(forces[0] - forces[1]).max() > 1.0
