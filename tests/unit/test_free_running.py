"""The free-running clamps (penetration = "model"): the jaws as hinged bodies on the
end-effector, the normal forces and X_n from the model's own state."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from berthcli.integrate.solvers import solve
from berthcli.io.columns import CLAMP_COLUMNS
from berthcli.io.config import load_scenario
from berthcli.io.param_files import load_params
from berthcli.io.traces import Trace, read_trace
from berthcli.models import jaws as jm
from berthcli.simulation import free_running, setup, to_trace, trace_states

ROOT = Path(__file__).resolve().parents[2]
BASE = load_scenario(ROOT / "configs/paper_1mms.toml")
FREE = replace(BASE, contact=replace(BASE.contact, penetration="model"))
JOINT = FREE.with_params(load_params(ROOT / "configs/calibrated_extended_joint.toml"))
PAPER = FREE.with_params(load_params(ROOT / "configs/calibrated_1mms.toml"))
# the friction levers following the jaws' turn ([friction] levers, docs/models.md)
TURNED = replace(JOINT, friction=replace(JOINT.friction, levers="turned"))
MB1 = read_trace(ROOT / "reference_data/mb_1mms.csv")
MB3 = read_trace(ROOT / "reference_data/mb_3mms.csv")
TOL = {"rtol": 1e-6, "atol": 1e-10}


def variance_cost(sim: np.ndarray, ref: np.ndarray) -> float:
    var = ref.var(axis=0)
    keep = var > 1e-30
    return float(np.mean(((sim - ref) ** 2).mean(axis=0)[keep] / var[keep]))


@pytest.mark.parametrize(("scenario", "model"), [(JOINT, "extended"), (PAPER, "paper")])
def test_nothing_is_read_from_the_trace_after_its_first_sample(scenario, model):
    scrambled = {c: v.copy() for c, v in MB3.data.items()}
    rng = np.random.default_rng(16)
    for c in CLAMP_COLUMNS:
        scrambled[c][1:] = np.abs(rng.normal(1.0, 0.5, scrambled[c].size - 1)) * scrambled[c][0]
    other = Trace(scrambled, MB3.meta, MB3.path)
    runs = [setup(scenario, tr, model=model) for tr in (MB3, other)]
    ys = [solve(r.problem, "kernel", **TOL).y for r in runs]
    np.testing.assert_array_equal(ys[0], ys[1])
    a, b = (to_trace(r, y, {}) for r, y in zip(runs, ys, strict=True))
    for c in a.data:
        np.testing.assert_array_equal(a.data[c], b.data[c])


@pytest.mark.parametrize("scenario", [JOINT, TURNED], ids=["pose", "turned"])
@pytest.mark.parametrize("trace", [MB1, MB3], ids=["1mms", "3mms"])
def test_linear_and_angular_momentum_are_conserved(trace, scenario):
    prob = setup(scenario, trace, model="extended").problem
    res = solve(prob, "kernel", **TOL)
    assert res.stats["switches"] >= 1  # it goes through stick-slip switches (stick resets)
    lin, ang = jm.momentum(res.y, prob.p)
    assert np.abs(lin - lin[0]).max() <= 1e-12 * np.abs(lin[0]).max()
    assert np.abs(ang - ang[0]).max() <= 1e-12 * np.abs(lin[0]).max()  # about the contact
    # the jaws did move, and the clamp forces and X_n vary: they are predicted, not held
    force = to_trace(setup(JOINT, trace, model="extended"), res.y, {}).normal_forces()
    assert np.ptp(res.y[:, jm.S]) > 1e-9 and np.ptp(force[:, 0] - force[:, 1]) > 0.01


def test_with_the_jaws_locked_it_is_the_hold_source():
    hold = replace(JOINT, contact=replace(JOINT.contact, penetration="hold"))
    ref = setup(hold, MB1, model="extended")
    y_hold = solve(ref.problem, "kernel", **TOL).y
    f0 = ref.problem.pen_d[0] * np.array([JOINT.contact.k_sx, JOINT.contact.k_dx])
    locked = free_running(JOINT, JOINT.lpm_params(), "extended", None,
                          np.concatenate([np.zeros(9), MB1.velocities()[0]]), MB1.t,
                          tuple(f0), locked=True)
    y_lock = solve(locked, "kernel", **TOL).y
    a, b = trace_states(ref.problem, y_hold), trace_states(locked, y_lock)
    span = np.ptp(a, axis=0)
    ok = span > 0
    assert np.all(np.abs(a - b).max(axis=0)[ok] <= 1e-5 * span[ok])


@pytest.mark.parametrize(("scenario", "model"), [(JOINT, "extended"), (PAPER, "paper"),
                                                 (TURNED, "extended")])
def test_the_kernel_agrees_with_fine_rk4(scenario, model):
    """The stiff pad mode (sqrt(k L^2 / I_h) = 1.4e4 1/s) under the kernel's error control,
    against RK4 at 25 ns: the variance-normalised cost of the 18 trace channels."""
    prob = setup(scenario, MB3, model=model).problem
    res = solve(prob, "kernel", **TOL)
    from berthcli.integrate.reference import rk4_reference

    ref, switches = rk4_reference(prob.p, prob.y0, prob.t, prob.pen_t, prob.pen_d, prob.pen_r,
                                  h_max=2.5e-8, model="jaws")
    assert res.stats["switches"] == switches
    assert variance_cost(trace_states(prob, res.y), trace_states(prob, ref)) < 1e-8


@pytest.mark.parametrize(("jj", "clamp"), list(enumerate(jm.CLAMPS)))
def test_the_pads_closing_is_mujocos_rolling_sphere_to_second_order(jj, clamp):
    """h(s) = s + rho s^2 / (2 L^2): the sphere pad's contact point along its closing direction
    as its jaw turns by s / L, against MuJoCo's kinematics of berthing.xml (a point pad, h = s,
    misses by rho phi^2 / 2 = 1 um at 0.02 rad)."""
    mujoco = pytest.importorskip("mujoco")
    from berthcli.multibody import MODEL_XML

    model = mujoco.MjModel.from_xml_path(str(MODEL_XML))
    data = mujoco.MjData(model)
    joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"jaw_{clamp}")
    pad = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"pad_{clamp}")
    jaw = FREE.geometry.jaws[jj]
    radius = float(model.geom_size[pad, 0])
    assert jaw.pad_radius == radius == 0.005 and jaw.lever == pytest.approx(0.08)

    def contact_x(phi: float) -> float:
        data.qpos[:] = model.qpos0
        data.qpos[model.jnt_qposadr[joint]] = phi
        mujoco.mj_kinematics(model, data)
        frame = data.xmat[model.body_parentid[model.jnt_bodyid[joint]]].reshape(3, 3)
        assert np.allclose(frame, np.eye(3))  # the gripper's axes are the clamp's
        return float(data.geom_xpos[pad, 0] + jaw.closing * radius)

    p = np.zeros(jm.N_PARAMS)
    p[jm.JAW[jj] + jm.LEVER], p[jm.JAW[jj] + jm.CURL] = jaw.lever, jaw.curl
    for phi in (-0.02, -0.01, 0.01, 0.02):
        moved = jaw.closing * (contact_x(phi) - contact_x(0.0))
        s = jaw.lever * phi
        closing, ratio = jm.pad_closing(p, jj, s)
        assert abs(closing - moved) < 0.17 * jaw.lever * abs(phi) ** 3  # third order: L phi^3/6
        assert abs(s - moved) > 0.8 * radius * phi**2 / 2  # what a point pad misses
        assert ratio == pytest.approx(1.0 + radius * phi / jaw.lever)
