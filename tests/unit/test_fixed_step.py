"""The fixed-step scheme of the free-running model (--solver fixed, berth realtime): accuracy
against the adaptive kernel, the stiff pad mode's stability limit, momentum."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from berthcli import api
from berthcli.integrate import fixed
from berthcli.models import jaws as jm
from berthcli.realtime import accuracy

ROOT = Path(__file__).resolve().parents[2]
LONG = sorted((ROOT / "reference_data").glob("mb_*_long.csv"))


def problem(free_params, model, trace):
    return api.free_running(trace=trace, params=free_params[model], model=model).setup.problem


@pytest.mark.parametrize("trace", LONG, ids=lambda p: p.stem)
@pytest.mark.parametrize("model", ["paper", "extended"])
def test_the_default_stays_within_a_micrometre_of_the_adaptive_kernel(free_params, model, trace):
    """Positions and deformation coordinates over 0.5 s at 1 ms / 10 substeps (a slip substep
    whose stages reverse the slip velocity enters the band: without that test the slip
    chattered over the band and the error was 2.8e-4 m)."""
    acc = accuracy(problem(free_params, model, trace), fixed.DEFAULT_STEP,
                   fixed.DEFAULT_SUBSTEPS)
    assert acc.window_s == pytest.approx(0.5)
    assert acc.position_m <= 1e-6 and acc.deformation_m <= 1e-6


def test_a_substep_past_rk4s_stability_limit_for_the_pad_mode_fails(free_params):
    """4 substeps of 1 ms: h * sqrt(k L^2 / I_h) = 3.5 > 2.83, RK4's limit on the imaginary
    axis; 8 substeps (1.8) are accurate."""
    prob = problem(free_params, "extended", LONG[0])
    rate = jm.stiffest_rate(prob.p)[1]
    assert 2.83 < 1e-3 / 4 * rate and 1e-3 / 8 * rate < 2.83
    assert accuracy(prob, 1e-3, 4).max_m > 1e-4
    assert accuracy(prob, 1e-3, 8).max_m < 1e-6


def test_linear_and_angular_momentum_are_conserved(free_params):
    prob = problem(free_params, "extended", LONG[1])
    y, stats = fixed.run(prob.p, prob.y0, prob.t, 1e-3, 10)
    assert stats["switches"] >= 1 and stats["steps"] == 500
    lin, ang = jm.momentum(y, prob.p)
    assert np.abs(lin - lin[0]).max() <= 1e-12 * np.abs(lin[0]).max()
    assert np.abs(ang - ang[0]).max() <= 1e-12 * np.abs(lin[0]).max()


def test_whole_steps_are_the_one_step_function_and_a_remainder_is_a_short_last_step(
        free_params):
    """run_fixed's state at a communication point is advance()'s, bit for bit (what a rig
    steps); a span of 2.5 steps is two steps and a half one."""
    prob = problem(free_params, "paper", LONG[0])
    t = prob.t[0] + np.array([0.0, 1e-3, 2e-3, 2.5e-3])
    y, stats = fixed.run(prob.p, prob.y0, t, 1e-3, 10)
    assert stats["steps"] == 3
    state = prob.y0.copy()
    k1 = np.empty(state.size)
    work = np.empty((4, state.size))
    scheme = fixed.scheme(prob.model)
    p, aux = scheme.prepared(prob.p, prob.y0)
    mode = scheme.start(state, p, aux, k1)
    for i in (1, 2):
        mode = scheme.advance(state, k1, p, aux, mode, (i - 1) * 1e-3, 1e-3, 10, work)
        np.testing.assert_array_equal(y[i], state)
    scheme.advance(state, k1, p, aux, mode, 2 * 1e-3, (t[3] - t[0]) - 2e-3, 10, work)
    np.testing.assert_array_equal(y[3], state)


def test_a_diverged_fixed_run_names_the_rate_its_substep_is_beyond():
    """The foreign stand-in damps the grasp's rotation hard (C_g ~ 8e4 N m s/rad on an
    end-effector of 0.04-0.15 kg m^2, fine for the adaptive kernel): at 1 kHz and 10 RK4
    substeps the step is far beyond that rate's stability limit, and the failure says which
    rate, and by how much, instead of only that the run diverged."""
    import re

    from berthcli.errors import ComputationError
    from berthcli.integrate.solvers import solve

    prob = api.free_running(trace=ROOT / "reference_data/foreign_b_long.csv",
                            scenario=ROOT / "configs/foreign.toml",
                            params=ROOT / "configs/calibrated_foreign.toml",
                            model="extended").setup.problem
    name, rate = jm.stiffest_rate(prob.p)
    assert name.startswith("C_g,") and rate * 1e-4 > 2.8
    with pytest.raises(ComputationError, match=re.escape(name) + r" = \S+ 1/s, is \S+ \(RK4 "
                       r"is stable below about 2\.8\): more --substeps"):
        solve(prob, "fixed")
