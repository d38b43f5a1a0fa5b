"""The links model ([geometry] links = true): the free-running stand-in with the arm's links as
bodies that follow the gripper's pose through the six-hinge chain."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from berthcli.integrate.solvers import solve
from berthcli.io.config import load_scenario
from berthcli.io.mjcf import read_geometry
from berthcli.io.model_spec import MODEL_XML
from berthcli.io.traces import read_trace
from berthcli.models import links as lm
from berthcli.simulation import setup, trace_states

ROOT = Path(__file__).resolve().parents[2]
FREE = load_scenario(ROOT / "configs/free_running.toml")
LINKS = replace(FREE, geometry=read_geometry(MODEL_XML, arm_site="arm_centre", links=True))
MB1 = read_trace(ROOT / "reference_data/mb_1mms_long.csv").window(6.975, 7.05)
MB3 = read_trace(ROOT / "reference_data/mb_3mms_long.csv").window(6.975, 7.05)
TOL = {"rtol": 1e-8, "atol": 1e-12}


def test_the_links_shape_is_mujocos_kinematics():
    """A gripper displacement d (translation at the arm point, rotation) gives joint angles
    J^-1 d; MuJoCo's forward kinematics at those angles moves each link's centre of mass and
    frame as the shape S_b d says (to first order)."""
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_path(str(MODEL_XML))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geometry = LINKS.geometry
    gripper = model.body("gripper").id
    arm_point = data.subtree_com[model.body("upper_arm").id] + np.asarray(geometry.a3)
    names = ("upper_arm", "forearm", "wrist")
    assert [link.mass for link in geometry.links] == [model.body(n).mass[0] for n in names]
    com0 = {n: data.xipos[model.body(n).id].copy() for n in names}
    rot0 = {n: data.xmat[model.body(n).id].reshape(3, 3).copy() for n in names}
    arm_joints = [j for j in range(model.njnt)  # the six hinges, the last one the gripper's
                  if model.jnt_bodyid[j] in [model.body(n).id for n in (*names, "gripper")]]
    assert len(arm_joints) == 6
    rng = np.random.default_rng(7)
    for _ in range(3):
        d = rng.normal(size=6) * 1e-7
        # the joint angles that put the gripper's arm point at d: solve with MuJoCo's Jacobian
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jac(model, data, jacp, jacr, arm_point, gripper)
        dofs = [model.jnt_dofadr[j] for j in arm_joints]
        theta = np.linalg.solve(np.vstack([jacp[:, dofs], jacr[:, dofs]]), d)
        moved = mujoco.MjData(model)
        moved.qpos[:] = data.qpos
        for j, th in zip(arm_joints, theta, strict=True):
            moved.qpos[model.jnt_qposadr[j]] += th
        mujoco.mj_forward(model, moved)
        for n, link in zip(names, geometry.links, strict=True):
            shape = np.asarray(link.shape).reshape(6, 6)
            shift = moved.xipos[model.body(n).id] - com0[n]
            turn = moved.xmat[model.body(n).id].reshape(3, 3) @ rot0[n].T
            spin = np.array([turn[2, 1] - turn[1, 2], turn[0, 2] - turn[2, 0],
                             turn[1, 0] - turn[0, 1]]) / 2
            np.testing.assert_allclose(shift, shape[:3] @ d, rtol=1e-5, atol=1e-13)
            np.testing.assert_allclose(spin, shape[3:] @ d, rtol=1e-5, atol=1e-12)


@pytest.mark.parametrize("trace", [MB1, MB3], ids=["1mms", "3mms"])
def test_linear_and_angular_momentum_are_conserved(trace):
    prob = setup(LINKS, trace, model="extended", penetration="model").problem
    assert prob.model == "links"
    res = solve(prob, "kernel", **TOL)
    assert res.stats["switches"] >= 1
    lin, ang = lm.momentum(res.y, prob.p)
    assert np.abs(lin - lin[0]).max() <= 1e-12 * np.abs(lin[0]).max()
    assert np.abs(ang - ang[0]).max() <= 1e-12 * np.abs(lin[0]).max()


def test_massless_links_are_the_stand_in():
    """Links of zero mass change nothing: the run is the lumped stand-in's."""
    massless = tuple(replace(link, mass=0.0, inertia=(0.0, 0.0, 0.0))
                     for link in LINKS.geometry.links)
    scenario = replace(LINKS, geometry=replace(LINKS.geometry, links=massless))
    runs = [setup(s, MB3, model="extended", penetration="model") for s in (scenario, FREE)]
    assert [r.problem.model for r in runs] == ["links", "jaws"]
    np.testing.assert_allclose(runs[0].problem.y0, runs[1].problem.y0, rtol=0, atol=1e-15)
    results = [solve(r.problem, "kernel", **TOL) for r in runs]
    assert results[0].stats == results[1].stats  # the same steps, switches and resets
    ys = [trace_states(r.problem, res.y) for r, res in zip(runs, results, strict=True)]
    scale = np.abs(ys[1]).max(axis=0)
    assert np.all(np.abs(ys[0] - ys[1]) <= 1e-12 * scale)


def test_the_recorded_centre_of_mass_starts_as_the_trace():
    """At t0 the model's whole end-effector is where the trace's is, moving as it does."""
    run = setup(LINKS, MB3, model="extended", penetration="model")
    first = trace_states(run.problem, run.problem.y0[None, :])[0]
    np.testing.assert_allclose(first[6:9], 0.0, atol=1e-15)
    want = np.array([MB3.data[f"ee_{v}"][0] for v in ("vx", "vy", "vz")])
    np.testing.assert_allclose(first[15:18], want, rtol=1e-12, atol=1e-15)
