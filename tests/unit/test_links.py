"""The links model ([geometry] links = true): the free-running stand-in with the arm's links as
bodies that follow the gripper's pose through the six-hinge chain."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from berthcli.integrate.solvers import solve
from berthcli.io.config import load_scenario
from berthcli.io.mjcf import read_geometry
from berthcli.io.model_spec import FOREIGN_XML, MODEL_XML
from berthcli.io.traces import read_trace
from berthcli.models import jaws as jm
from berthcli.models import links as lm
from berthcli.models.extended import extended_vector
from berthcli.models.params import ExtendedArm, LPMParams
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
        shapes = lm.link_shapes(geometry.hinges, geometry.links, geometry.a3)
        for n, shape in zip(names, shapes, strict=True):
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


@pytest.mark.parametrize("levers", ["pose", "turned"])
def test_massless_links_are_the_stand_in(levers):
    """Links of zero mass change nothing: the run is the lumped stand-in's (with the friction
    levers of the grasp pose, and following the jaws' turn)."""
    massless = tuple(replace(link, mass=0.0, inertia=(0.0, 0.0, 0.0))
                     for link in LINKS.geometry.links)
    scenario = replace(LINKS, geometry=replace(LINKS.geometry, links=massless))
    pair = [replace(s, friction=replace(s.friction, levers=levers)) for s in (scenario, FREE)]
    runs = [setup(s, MB3, model="extended", penetration="model") for s in pair]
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


# the two shipped MJCFs with the names [geometry] gives them (configs/foreign_links.toml)
MJCFS = {
    "bundled": (MODEL_XML, dict(arm_site="arm_centre")),
    "foreign": (FOREIGN_XML, dict(
        chaser="servicer", target="client", ee_root="link_1", rigid_root="hand",
        arm_site="wrist_point", contact_site="handrail_mid", jaws=("finger_left", "finger_right"),
        pads=("tip_left", "tip_right"))),
}


def _against_mujoco(which: str):
    """The links model's vector for an MJCF, and MuJoCo's view of the same bodies: its mass
    matrix, the map of the LPM's generalised velocities (u1 u2 u3 w1 w2 w3, jaws at rest) to
    MuJoCo's qvel, and the DOFs of the chaser's free joint and of the arm's hinges."""
    mujoco = pytest.importorskip("mujoco")
    xml, names = MJCFS[which]
    g = read_geometry(xml, **names, links=True)
    lpm = LPMParams.of(*g.masses, (1e5,) * 3, (1e2,) * 3, 3e7, 2.0, 3e7, 2.0)
    arm = ExtendedArm.of(K_t=(1e5,) * 3, C_t=(1e2,) * 3, K_r=(1e4,) * 3, C_r=(10.0,) * 3)
    p = lm.links_vector(jm.jaws_vector(extended_vector(lpm, g, arm), g.jaws, (100.0, 100.0)),
                        g.hinges, g.links)
    model = mujoco.MjModel.from_xml_path(str(xml))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    body = {n: model.body(n).id for n in (names.get("chaser", "chaser"),
                                         names.get("target", "target"))}
    chain, b = [], model.body(names.get("rigid_root", "gripper")).id
    while not chain or chain[-1] != model.body(names.get("ee_root", "upper_arm")).id:
        chain.append(b)
        b = model.body_parentid[b]
    hinges = [j for j in range(model.njnt)
              if model.jnt_bodyid[j] in chain and model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    point = data.subtree_com[chain[-1]] + np.asarray(g.a3)
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jac(model, data, jacp, jacr, point, chain[0])
    arm_dofs = [model.jnt_dofadr[j] for j in hinges]
    jac = np.vstack([jacp[:, arm_dofs], jacr[:, arm_dofs]])
    free = {n: model.jnt_dofadr[[j for j in range(model.njnt) if model.jnt_bodyid[j] == i][0]]
            for n, i in body.items()}

    def qvel(v: np.ndarray) -> np.ndarray:
        u1, u2, u3, w1, w2, w3 = (v[3 * i : 3 * i + 3] for i in range(6))
        q = np.zeros(model.nv)
        for (n, i), u, w in zip(body.items(), (u1, u2), (w1, w2), strict=True):
            origin_velocity = u + np.cross(w, data.xpos[i] - data.xipos[i])
            q[free[n] : free[n] + 3], q[free[n] + 3 : free[n] + 6] = origin_velocity, w
        deflection = np.concatenate([u3 + np.cross(w3, g.a3) - u1 - np.cross(w1, g.b1), w3 - w1])
        q[arm_dofs] = np.linalg.solve(jac, deflection)
        return q

    stiffness = np.zeros(model.nv)
    stiffness[arm_dofs] = model.jnt_stiffness[hinges]
    chaser_dofs = list(range(free[next(iter(body))], free[next(iter(body))] + 6))
    return p, g, mass, qvel, chaser_dofs + arm_dofs, stiffness


@pytest.mark.parametrize("which", list(MJCFS))
def test_the_mass_matrix_is_mujocos(which):
    """The kinetic energy of the chaser, arm, gripper and target: 1/2 v M v of the links model
    equals MuJoCo's 1/2 qdot M_q qdot for the same motion (polarised: translation-translation
    and translation-rotation exactly; rotation-rotation within the diagonal inertias berth
    keeps, the gripper's off-diagonal terms dropped)."""
    p, _, mass, qvel, _, _ = _against_mujoco(which)
    m = p[lm.MASS : lm.MASS + 400].reshape(20, 20)
    rng = np.random.default_rng(3)

    def motion(part: str) -> np.ndarray:
        v = np.zeros(20)
        for start in ((0, 3, 6) if part == "translation" else (9, 12, 15)):
            v[start : start + 3] = rng.normal(size=3)
        return v

    for a, b, rtol in (("translation", "translation", 1e-12), ("translation", "rotation", 1e-9),
                       ("rotation", "rotation", 1e-4)):
        for _ in range(3):
            va, vb = motion(a), motion(b)
            assert va @ m @ vb == pytest.approx(qvel(va) @ mass @ qvel(vb), rel=rtol)


@pytest.mark.parametrize("which", list(MJCFS))
def test_the_arms_free_modes_are_mujocos(which):
    """Chaser, arm and gripper without contact, jaws locked: the six elastic modes of the links
    model are MuJoCo's (its hinge springs on its mass matrix) within 3 %; the lumped stand-in's
    (links translating with the gripper) are not on the foreign arm (30 % low)."""
    from scipy.linalg import eigh

    p, g, mass, _, dofs, stiffness = _against_mujoco(which)
    reference = np.sqrt(np.abs(eigh(np.diag(stiffness[dofs]), mass[np.ix_(dofs, dofs)],
                                    eigvals_only=True)))[6:]
    modes = lm.arm_modes(g)  # what berth inspect prints
    np.testing.assert_allclose(modes["links"], reference, rtol=0.03)
    if which == "foreign":
        assert np.max(np.abs(np.divide(modes["lumped"], reference) - 1.0)) > 0.25
    # the same modes from the links model's own 20 x 20 mass matrix (the jaws' rows aside)
    rigid = list(lm._Z)
    deflection = lm._deflection_map(np.asarray(g.a3), np.asarray(g.b1))
    k = deflection.T @ np.reshape(g.arm_stiffness, (6, 6)) @ deflection
    m = p[lm.MASS : lm.MASS + 400].reshape(20, 20)[np.ix_(rigid, rigid)]
    np.testing.assert_allclose(np.sqrt(np.abs(eigh(k, m, eigvals_only=True)))[6:],
                               modes["links"], rtol=1e-9)


def test_explicit_links_are_the_mjcfs(tmp_path):
    """configs/foreign_links.toml gives the hinges and links as numbers, as a user without the
    MJCF would; read from foreign.xml by name (``mjcf = "foreign"``) the model is the same."""
    explicit = load_scenario(ROOT / "configs/foreign_links.toml")
    text = (ROOT / "configs/foreign_links.toml").read_text()
    head, rest = text.split("\n[geometry]", 1)
    tail = rest[rest.index("\n[extended]"):]
    names = ('mjcf = "foreign"\nchaser_body = "servicer"\ntarget_body = "client"\n'
             'ee_root = "link_1"\nrigid_root = "hand"\narm_site = "centre"\n'
             'contact_site = "handrail_mid"\njaw_sx = "finger_left"\njaw_dx = "finger_right"\n'
             'pad_sx = "tip_left"\npad_dx = "tip_right"\nee_point = "hand"\nlinks = true\n')
    tail = re.sub(r"\n(K0|C0) = \[\n.*?\n\]", "", tail, flags=re.S)
    from_mjcf = tmp_path / "from_mjcf.toml"
    from_mjcf.write_text((head + "\n[geometry]\n" + names + tail).replace('"../', f'"{ROOT}/'))
    read = load_scenario(from_mjcf)
    trace = read_trace(ROOT / "reference_data/foreign_b.csv")
    a, b = (setup(s, trace, model="extended", penetration="model").problem
            for s in (explicit, read))
    assert a.model == b.model == "links"
    np.testing.assert_allclose(a.p, b.p, rtol=1e-9, atol=1e-12 * np.abs(a.p).max())
    np.testing.assert_allclose(a.y0, b.y0, rtol=1e-9, atol=1e-15)


def test_the_rig_scheme_runs_the_links_model_as_the_kernel():
    """The fixed-step scheme (RK4 substeps at the rig's 1 kHz, compiled from the same bundle)
    follows the adaptive kernel on the links model: positions within 2e-8 m over 75 ms (6e-9)."""
    prob = setup(LINKS, MB1, model="extended", penetration="model").problem
    kernel = trace_states(prob, solve(prob, "kernel", **TOL).y)
    fixed = trace_states(prob, solve(prob, "fixed", step=1e-3, substeps=10).y)
    assert np.abs(fixed[:, :9] - kernel[:, :9]).max() < 2e-8
    assert np.abs(kernel[-1, 6:9] - kernel[0, 6:9]).max() > 1e-5  # it moved
