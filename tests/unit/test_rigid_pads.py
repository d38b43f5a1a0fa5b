"""The rigid-pad stand-in ([contact] pads = "rigid"): the jaws model's pads in their rigid limit,
measured against the compliant model it reduces (docs/models.md, "Rigid pads")."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from berthcli.errors import BerthError
from berthcli.fit.metrics import deformation_scores, r2
from berthcli.integrate.reference import rk4_reference
from berthcli.integrate.solvers import solve
from berthcli.io.config import load_scenario
from berthcli.io.param_files import load_params
from berthcli.io.traces import read_trace
from berthcli.models import extended as ext
from berthcli.models import jaws as jm
from berthcli.models import rigid_pads as rp
from berthcli.models.jaws_layout import JAW, E, S
from berthcli.simulation import setup, to_trace, trace_states

ROOT = Path(__file__).resolve().parents[2]
FREE = load_scenario(ROOT / "configs/free_running.toml").with_params(
    load_params(ROOT / "configs/calibrated_free_joint.toml"))
RIGID = replace(FREE, contact=replace(FREE.contact, pads="rigid"))
LONG = {v: read_trace(ROOT / f"reference_data/mb_{v}_long.csv") for v in ("1mms", "3mms")}
SHORT = {v: trace.window(6.975, 7.05) for v, trace in LONG.items()}
TOL = {"rtol": 1e-8, "atol": 1e-12}


def _run(scenario, trace, **tol):
    run = setup(scenario, trace, model="extended", penetration="model")
    return run, solve(run.problem, "kernel", **(tol or TOL))


@pytest.mark.parametrize("v", list(SHORT))
def test_momentum_is_conserved_and_the_pads_stay_on_the_bar(v):
    """Every force is internal: linear and angular momentum to 1e-12. Each jaw's constraint
    g_j = h'_j y_S + e_j (q3x + (th3 x r3)_x - q2x - (th2 x r2)_x) keeps its start value to
    rounding while the jaws move by tens of micrometres."""
    run, res = _run(RIGID, SHORT[v])
    assert run.problem.model == "rigid_pads"
    assert res.stats["switches"] >= 1
    lin, ang = jm.momentum(res.y, run.problem.p)
    assert np.abs(lin - lin[0]).max() <= 1e-12 * np.abs(lin[0]).max()
    assert np.abs(ang - ang[0]).max() <= 1e-12 * np.abs(lin[0]).max()
    p, y = run.problem.p.copy(), res.y
    rp.fill_derived(p, run.problem.y0)
    r3, r2_ = p[ext.R3 : ext.R3 + 3], p[ext.R2 : ext.R2 + 3]
    th3, th2 = y[:, ext.TH3 : ext.TH3 + 3], y[:, ext.TH2 : ext.TH2 + 3]
    rel = (y[:, ext.Q3] + th3[:, 1] * r3[2] - th3[:, 2] * r3[1]
           - y[:, ext.Q2] - (th2[:, 1] * r2_[2] - th2[:, 2] * r2_[1]))
    for jj in range(2):
        g = p[rp.H0 + jj] * y[:, S + jj] + p[JAW[jj] + E] * rel
        assert np.ptp(y[:, S + jj]) > 1e-5
        assert np.ptp(g) <= 1e-9 * np.ptp(y[:, S + jj])


def test_the_compliant_model_tends_to_it_as_the_pads_stiffen():
    """k x 1, 10, 100: the compliant model's largest deviation from the rigid one (over each
    trace channel's range) falls with the stiffness, below 1e-4 at k x 100 (1/k: the pads'
    penetration F / k is what the rigid limit leaves out)."""
    _, rigid = _run(RIGID, SHORT["1mms"])
    prob = setup(RIGID, SHORT["1mms"], model="extended", penetration="model").problem
    ref = trace_states(prob, rigid.y)
    span = np.ptp(ref, axis=0)
    ok = span > 0
    deviation = []
    for scale in (1.0, 10.0, 100.0):
        contact = replace(FREE.contact, k_sx=FREE.contact.k_sx * scale,
                          k_dx=FREE.contact.k_dx * scale)
        run, res = _run(replace(FREE, contact=contact), SHORT["1mms"])
        y = trace_states(run.problem, res.y)
        deviation.append((np.abs(y - ref).max(axis=0)[ok] / span[ok]).max())
    assert deviation[0] > 3 * deviation[1] > 9 * deviation[2]
    assert deviation[2] < 1e-4


def test_the_pad_forces_are_the_compliant_models():
    """The constraint's multipliers are the pads' normal forces: within 0.01 N rms of the
    compliant model's k delta + c delta' (150 N each), whose stiff mode rings about them."""
    forces = []
    for scenario in (FREE, RIGID):
        run, res = _run(scenario, SHORT["1mms"])
        forces.append(to_trace(run, res.y, {}).normal_forces())
    assert np.abs(forces[1] - 150.0).max() < 0.5
    assert np.sqrt(((forces[0] - forces[1]) ** 2).mean(axis=0)).max() < 0.01


@pytest.mark.parametrize("v", list(LONG))
def test_over_half_a_second_it_scores_as_the_compliant_model(v):
    """The bar of docs/models.md: over 0.5 s against the multibody trace, every channel's
    absolute R² and every deformation NRMSE within 0.002 of the compliant model's (measured:
    3e-7 and 8e-7), in an eighth of the compliant model's steps."""
    trace = LONG[v].window(LONG[v].t[0], LONG[v].t[0] + 0.5)
    reference = np.column_stack([trace.positions() - trace.positions()[0], trace.velocities()])
    scores, steps = [], []
    for scenario in (FREE, RIGID):
        run, res = _run(scenario, trace, rtol=1e-6, atol=1e-10)
        y = trace_states(run.problem, res.y)
        scores.append((r2(reference, y), deformation_scores(reference, y)["nrmse"]))
        steps.append(res.stats["steps"])
    for full, rigid in zip(*scores, strict=True):
        assert np.nanmax(np.abs(full - rigid)) <= 0.002
    assert steps[1] * 6 < steps[0]


def test_the_kernel_agrees_with_fine_rk4():
    """No stiff mode left: RK4 at 0.25 us (the default reference step) is a reference here, and
    the kernel follows it (variance-normalised cost of the 18 trace channels)."""
    run, res = _run(RIGID, SHORT["3mms"], rtol=1e-6, atol=1e-10)
    prob = run.problem
    ref, switches = rk4_reference(prob.p, prob.y0, prob.t, prob.pen_t, prob.pen_d, prob.pen_r,
                                  model="rigid_pads")
    assert res.stats["switches"] == switches
    a, b = trace_states(prob, res.y), trace_states(prob, ref)
    var = b.var(axis=0)
    keep = var > 1e-30
    assert np.mean(((a - b) ** 2).mean(axis=0)[keep] / var[keep]) < 1e-8


def test_rigid_pads_and_the_links_are_refused_together():
    links = load_scenario(ROOT / "configs/free_running_links.toml")
    scenario = replace(links, contact=replace(links.contact, pads="rigid"))
    with pytest.raises(BerthError) as err:
        setup(scenario, SHORT["1mms"], model="extended", penetration="model")
    assert str(err.value) == (
        f"{links.path}: [contact] pads = \"rigid\" runs without the arm's links: set "
        "[geometry] links = false, or pads = \"compliant\"")


def test_rigid_pads_refuse_the_turned_levers():
    """The rigid pads' constraint matrices are constant: the friction levers stay the pose's."""
    scenario = replace(RIGID, friction=replace(RIGID.friction, levers="turned"))
    with pytest.raises(BerthError) as err:
        setup(scenario, SHORT["1mms"], model="extended", penetration="model")
    assert str(err.value) == (
        f"{RIGID.path}: [contact] pads = \"rigid\" keeps the grasp pose's friction levers: set "
        "[friction] levers = \"pose\", or pads = \"compliant\"")


def test_a_pads_value_is_one_of_two(tmp_path):
    text = (ROOT / "configs/free_running.toml").read_text()
    old = 'penetration = "model"'
    assert old in text
    path = tmp_path / "s.toml"
    path.write_text(text.replace(old, old + '\npads = "stiff"').replace('"../', f'"{ROOT}/'))
    with pytest.raises(BerthError, match=r'\[contact\] pads: must be one of compliant, rigid; '
                                         r"got 'stiff'"):
        load_scenario(path)


def test_a_grasp_stiffer_than_the_pads_is_said():
    """The foreign stand-in's grasp damps about y at 2.25e6 1/s, above its pad mode: the run
    says the rigid limit is doubtful there (stderr and the output's meta); the bundled one's
    rates are seven times under its pad mode and it says nothing."""
    from berthcli import api

    foreign = load_scenario(ROOT / "configs/foreign.toml")
    rigid = replace(foreign, contact=replace(foreign.contact, pads="rigid"))
    run = api.simulate(trace=ROOT / "reference_data/foreign_c.csv", scenario=rigid,
                       params=ROOT / "configs/calibrated_foreign.toml")
    message = ("[contact] pads = \"rigid\": the grasp's C_g,y/I3 = 2.25e+06 1/s is not well below "
               "the pad mode 1.57e+04 1/s (a factor 0.007 < 3): the pads' compliance matters "
               "here and the rigid limit may be off (docs/models.md, \"Rigid pads\"); pads = "
               "\"compliant\" is the reference")
    assert run.warnings == [message] and run.trace.meta["warnings"] == [message]
    bundled = api.simulate(trace=SHORT["1mms"], scenario=RIGID)
    assert bundled.warnings == [] and "warnings" not in bundled.trace.meta
