"""The extended model's matrix arm (the multibody arm's 6 x 6 stiffness and damping scaled per
degree of freedom), the grasp's rotational spring-damper, and their calibration over a long
window (docs/models.md, docs/validation.md)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from berthcli.errors import BerthError
from berthcli.fit.calibrate import calibrate
from berthcli.integrate.solvers import solve
from berthcli.io.config import load_scenario
from berthcli.io.param_files import load_params
from berthcli.io.traces import read_trace
from berthcli.models import jaws as jm
from berthcli.models.params import ExtendedArm
from berthcli.simulation import setup, to_trace

ROOT = Path(__file__).resolve().parents[2]
FREE = load_scenario(ROOT / "configs/free_running.toml")
MB3 = read_trace(ROOT / "reference_data/mb_3mms.csv")
TOL = {"rtol": 1e-10, "atol": 1e-14}
DIAGONAL = ExtendedArm.of(K_t=(8e4, 2.5e5, 6e4), C_t=(300.0, 2.0e3, 900.0),
                          K_r=(1.2e4, 3.0e3, 6.0e3), C_r=(40.0, 5.0, 60.0))


def test_the_multibody_prior_is_read_from_the_mjcf():
    k0 = np.reshape(FREE.geometry.arm_stiffness, (6, 6))
    c0 = np.reshape(FREE.geometry.arm_damping, (6, 6))
    for m in (k0, c0):  # J^-T K_q J^-1: symmetric, positive definite
        np.testing.assert_allclose(m, m.T, rtol=1e-9, atol=1e-9 * np.abs(m).max())
        assert np.linalg.eigvalsh(m).min() > 0.0


def test_a_diagonal_prior_scaled_is_the_diagonal_arm():
    """With K0 = diag(K_t, K_r) / s and C0 likewise, scales s give back the diagonal arm: the
    two arm formulations agree to rounding along a run through stick-slip switches."""
    s = np.array([0.5, 2.0, 4.0, 0.25, 3.0, 1.5])
    k = np.concatenate([DIAGONAL.vector("K_t"), DIAGONAL.vector("K_r")])
    c = np.concatenate([DIAGONAL.vector("C_t"), DIAGONAL.vector("C_r")])
    geometry = replace(FREE.geometry, arm_stiffness=tuple(np.diag(k / s).ravel()),
                       arm_damping=tuple(np.diag(c / s[::-1]).ravel()))
    scenario = replace(FREE, geometry=geometry)
    matrix = DIAGONAL.with_groups(K_scale=s, C_scale=s[::-1])
    runs = [setup(scenario, MB3, model="extended", extended_arm=arm) for arm in (DIAGONAL, matrix)]
    ys = [solve(r.problem, "kernel", **TOL).y for r in runs]
    assert ys[0].shape == ys[1].shape and np.ptp(ys[0][:, jm.S]) > 1e-9  # the jaws move
    np.testing.assert_allclose(ys[1][:, :18], ys[0][:, :18], rtol=0, atol=1e-12)


def test_the_grasp_conserves_momentum_and_resists_relative_rotation():
    params = load_params(ROOT / "configs/calibrated_free_joint.toml")
    arm = params.extended
    assert arm.matrix and arm.grasp
    scenario = FREE.with_params(params)
    prob = setup(scenario, MB3, model="extended").problem
    res = solve(prob, "kernel", rtol=1e-8, atol=1e-12)
    lin, ang = jm.momentum(res.y, prob.p)
    assert np.abs(lin - lin[0]).max() <= 1e-12 * np.abs(lin[0]).max()
    assert np.abs(ang - ang[0]).max() <= 1e-12 * np.abs(lin[0]).max()
    # without the grasp the end-effector turns further relative to the target
    loose = setup(scenario, MB3, model="extended",
                  extended_arm=arm.with_groups(K_g=(0.0,) * 3, C_g=(0.0,) * 3)).problem
    y_loose = solve(loose, "kernel", rtol=1e-8, atol=1e-12).y
    th = slice(15, 18)  # th3 - th2: the ee's rotation relative to the target
    def turn(y):
        return np.abs(y[:, th] - y[:, 12:15]).max()
    assert turn(y_loose) > 2.0 * turn(res.y)


def test_a_matrix_arm_without_the_multibody_prior_is_refused(tmp_path):
    text = (ROOT / "configs/free_running.toml").read_text()
    start = text.index("[geometry]")
    explicit = ('[geometry]\ninertia_chaser = [1.0, 1.0, 1.0]\ninertia_target = [1.0, 1.0, 1.0]\n'
                'inertia_ee = [1.0, 1.0, 1.0]\nb1 = [0.0, 0.0, 0.0]\na3 = [0.0, 0.0, 0.0]\n'
                'r3 = [0.0, 0.0, 0.0]\nr2 = [0.0, 0.0, 0.0]\n\n')
    path = tmp_path / "s.toml"
    path.write_text(text[:start] + explicit + text[text.index("[extended]"):]
                    .replace('"../reference_data', f'"{ROOT}/reference_data'))
    with pytest.raises(BerthError, match=r"\[extended\] arm: \"matrix\" needs the multibody arm"):
        load_scenario(path)


def test_free_running_calibration_recovers_the_arm(tmp_path):
    """A free-running trace made by the paper model with a known arm: the swarm, running the
    same free-running model, finds that arm again (this once ran the batch with the wrong
    model and a free-running calibration could not work)."""
    scenario = replace(FREE, model="paper")
    truth = scenario.lpm_params().with_arm((1.2e5, 1.6e5, 4.0e4), (9.0e4, 3.0e4, 5.0e4))
    run = setup(scenario, MB3, truth, model="paper")
    path = tmp_path / "free.csv"
    to_trace(run, solve(run.problem, "rk4").y, {"generator": "tests: free-running rk4"}).write(
        path)
    cal = calibrate(scenario, [read_trace(path)], model="paper", iterations=200, seed=4)
    arm = cal.parameters.group("arm")
    np.testing.assert_allclose(arm["k"][1:], (1.6e5, 4.0e4), rtol=0.02)
    np.testing.assert_allclose(arm["c"], (9.0e4, 3.0e4, 5.0e4), rtol=0.02)
    # k_RX is not pinned by these 25 ms: the end-effector starts carried with the chaser and
    # both jaws hold one preload, so little excites the arm along x (the cost at k_RX +-5 %
    # differs from the truth's 2.9e-13 by 3e-14); the fit need only be as good as the truth's
    assert cal.cost < 1e-12
